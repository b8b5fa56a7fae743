//! The crate's error type: a kind to match on, the file it concerns and a message saying what to fix.

use std::fmt;
use std::path::{Path, PathBuf};

/// What went wrong, coarse enough to match on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The operating system refused a read, write, create or rename.
    Io,
    /// An image or texture handed to a writer is inconsistent (sizes, names, data length).
    InvalidInput,
    /// A file being read does not start with the magic bytes of its format.
    BadMagic,
    /// A file being read ends before the data its header declares.
    Truncated,
    /// A file being read is structurally wrong (bad header field, failed decompression).
    Malformed,
    /// A file declares more pixels or samples than the caller's read limits allow.
    TooLarge,
    /// A channel the caller asked for is not in the file.
    MissingChannel,
    /// The file uses a feature this crate does not read (several layers, subsampling, deep data).
    Unsupported,
    /// An encoder library failed while producing bytes.
    Encode,
}

/// An error from reading or writing a file format.
///
/// The message names the file (when there is one) and what is wrong, e.g.
/// `"bake/sh.exr: channel 'c4.G' is not in the file (it has: c0.B, c0.G, ...)"`.
#[derive(Debug)]
pub struct Error {
    kind: ErrorKind,
    path: Option<PathBuf>,
    message: String,
    source: Option<Box<dyn std::error::Error + Send + Sync + 'static>>,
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
            source: None,
        }
    }

    /// The same error with the underlying cause attached (shown by `source()`).
    pub fn with_source(mut self, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        self.source = Some(Box::new(source));
        self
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

    /// The file concerned, when the operation had one.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The message without the path.
    pub fn message(&self) -> &str {
        &self.message
    }

    pub(crate) fn io(what: &str, path: &Path, err: std::io::Error) -> Self {
        let message = format!("{what} failed: {err}");
        Self::new(ErrorKind::Io, message).at(path).with_source(err)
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

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source
            .as_deref()
            .map(|e| e as &(dyn std::error::Error + 'static))
    }
}
