//! The crate's error type.

use std::fmt;

/// An error from this crate: what went wrong ([`ErrorKind`]) and a message that says what to fix
/// and where (the setting key, the buffer, the texel).
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    kind: ErrorKind,
    message: String,
}

/// What kind of input was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A buffer had the wrong length for the page (27 SH floats per texel, one entry per texel).
    WrongLength,
    /// The [`crate::TexelFrame`] broke one of its invariants (see `TexelFrame::validate`).
    InvalidFrame,
    /// A setting had the wrong type or a value outside its documented range.
    InvalidSetting,
    /// The `[project]` table held a key this stage does not know.
    UnknownSetting,
}

impl Error {
    pub(crate) fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }

    /// The kind of error.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The message (what was wrong and what to fix).
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}
