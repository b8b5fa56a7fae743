//! The crate's error type.

use std::fmt;

/// What went wrong, for callers that branch on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A `[bake]` setting has the wrong type or an out-of-range value.
    InvalidSetting,
    /// The `[sky]` section is malformed, or the sky image has the wrong size or bad texels.
    InvalidSky,
    /// The sky image named by `[sky] exr` could not be loaded.
    SkyLoad,
    /// The imported scene breaks an invariant the bake relies on (index out of range, ...).
    InvalidScene,
    /// A light has a non-finite or negative intensity, colour or shape parameter.
    InvalidLight,
    /// Building the ray-tracing acceleration structure failed.
    Trace,
    /// A bake tile blob is damaged, or a page's tiles do not cover it exactly once.
    InvalidTile,
}

/// An error from this crate: a kind to branch on and a message saying what to fix and where.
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
