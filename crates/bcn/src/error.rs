//! The crate's error type: a kind to match on and a message that says what to fix.

use std::fmt;

/// What went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A BC6H block uses one of the four reserved mode values (5-bit `10011`, `10111`, `11011`,
    /// `11111`); such blocks decode to zero and cannot be parsed into a [`crate::bc6h::Bc6hBlock`].
    ReservedMode,
    /// An endpoint lies outside the range a mode can store at its precision.
    EndpointOutOfRange,
    /// A transformed (delta) endpoint differs from the base endpoint by more than the mode's
    /// delta bits can hold.
    DeltaOutOfRange,
    /// A texel index is too large for the mode's index width, or an anchor index has its top bit
    /// set where the format stores it with one bit less.
    IndexOutOfRange,
    /// A partition number is not in 0..32, or was given for a one-region mode.
    PartitionOutOfRange,
    /// Image dimensions and the pixel buffer do not agree, or a dimension is zero.
    ImageSize,
    /// A byte buffer is not a whole number of blocks for the given image size.
    BlockBuffer,
    /// A `[compress]` setting has an unknown key, a wrong type or a bad value.
    Settings,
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

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, Error>;
