//! The crate's error type: a kind to match on, the file it concerns and a message saying what to fix.

use std::fmt;
use std::path::{Path, PathBuf};

/// What went wrong, coarse enough to match on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// Reading or writing a file failed (the operating system refused, or `formats` did).
    Io,
    /// A PNG could not be decoded.
    Decode,
    /// A PNG uses something the runtime model has no meaning for: 16 bits per channel, or
    /// alpha that is not fully opaque.
    Unsupported,
    /// A source and its graded target differ in size.
    SizeMismatch,
    /// The identity strip does not fit inside the image at the position given.
    StripOutOfBounds,
    /// A setting is outside its range (LUT size, smoothness, shaper range).
    InvalidSetting,
    /// The fit was given no pixels, or the solver failed.
    Solve,
    /// A `.cube` file is malformed.
    Parse,
}

/// An error from grading: what is wrong, where (the file when there is one), what to fix.
#[derive(Debug)]
pub struct Error {
    kind: ErrorKind,
    path: Option<PathBuf>,
    message: String,
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A new error of `kind` with a message saying what is wrong and what to fix.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            path: None,
            message: message.into(),
        }
    }

    /// The same error, naming the file it concerns (kept if one is already named).
    pub fn at(mut self, path: &Path) -> Self {
        if self.path.is_none() {
            self.path = Some(path.to_path_buf());
        }
        self
    }

    /// What went wrong.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The file concerned, when there is one.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The message without the path.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.path {
            Some(path) => write!(f, "{}: {}", path.display(), self.message),
            None => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for Error {}

impl From<formats::Error> for Error {
    fn from(e: formats::Error) -> Self {
        let mut out = Self::new(ErrorKind::Io, e.message().to_string());
        out.path = e.path().map(Path::to_path_buf);
        out
    }
}
