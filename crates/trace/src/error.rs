//! The crate's error type.

use std::fmt;

/// What went wrong, for callers that branch on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The scene has more triangles than a `u32` triangle index can name.
    TooManyTriangles,
    /// A ray has a non-finite origin or direction, a zero direction, or a `t_min` that is
    /// negative or not finite.
    InvalidRay,
    /// A batch query was given an output slice whose length differs from the ray slice.
    LengthMismatch,
    /// A built scene broke one of its invariants (reported by [`crate::Scene::validate`]).
    BrokenInvariant,
}

/// An error from this crate: a kind to branch on and a message saying what to fix.
#[derive(Clone, Debug, PartialEq, Eq)]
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

    /// What went wrong.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The human-readable message (also the `Display` output).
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
