//! The crate's error type.

use std::fmt;

/// An error from this crate: what went wrong ([`ErrorKind`]) and a message that says what to fix.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    kind: ErrorKind,
    message: String,
}

/// What kind of input was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A slice of coefficients had the wrong length (9 per channel, 27 for RGB).
    WrongLength,
    /// A direction or axis was zero, NaN or infinite, so it cannot be normalized.
    InvalidDirection,
    /// An angle was NaN or outside its documented range.
    InvalidAngle,
    /// A quadrature order was outside the supported range.
    InvalidOrder,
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
