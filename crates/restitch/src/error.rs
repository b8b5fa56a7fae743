//! The crate's error type: a kind to match on and a message that says what to fix.

use std::fmt;

/// What went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A re-stitch setting has a bad value.
    Settings,
    /// A compressed page's block buffer is not the whole number of blocks its size needs.
    BlockBuffer,
    /// Compressed pages, source maps and seams disagree (count, size, channels or length), or
    /// the seams are invalid.
    PageMismatch,
    /// The sparse least-squares solve of the re-stitch failed.
    Solve,
    /// The codec refused a page otherwise (`bcn`'s error, its message kept).
    Codec,
}

/// An error from this crate: a [`ErrorKind`] plus a message naming the value and where it came
/// from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    kind: ErrorKind,
    message: String,
}

impl Error {
    pub(crate) fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }

    /// What went wrong, to match on.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The human-readable explanation.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}: {}", self.kind, self.message)
    }
}

impl std::error::Error for Error {}

/// A page the codec refuses: a block buffer of the wrong length keeps its kind, so that the
/// message reads as it did when the re-stitcher lived in `bcn`.
impl From<bcn::Error> for Error {
    fn from(e: bcn::Error) -> Self {
        let kind = match e.kind() {
            bcn::ErrorKind::BlockBuffer => ErrorKind::BlockBuffer,
            _ => ErrorKind::Codec,
        };
        Error::new(kind, e.message())
    }
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, Error>;
