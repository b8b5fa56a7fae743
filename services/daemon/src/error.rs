//! The crate's error type: an [`Error`] with an [`ErrorKind`] and a message that says what to fix.

use std::fmt;

/// What went wrong when starting or running the daemon.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The project folder is missing or is not a folder.
    Project,
    /// The cache folder could not be opened (see the message for the store's reason).
    Cache,
    /// The listen address could not be bound, or is not loopback while no token is set.
    Bind,
    /// The token file could not be read or is empty.
    Token,
    /// The file watcher could not be started.
    Watcher,
    /// Reading or writing the daemon's own files in `.kiln/` failed.
    Io,
    /// The HTTP server stopped with an error.
    Server,
    /// Another daemon serves the same project: it holds `PROJECT/.kiln/daemon.lock` (the
    /// message names the file and the pid written in it).
    Locked,
}

/// An error from the daemon. `Display` gives a message meant for the person running `kiln serve`.
#[derive(Debug)]
pub struct Error {
    kind: ErrorKind,
    message: String,
}

/// Shorthand for results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }

    /// What kind of failure this is.
    pub fn kind(&self) -> &ErrorKind {
        &self.kind
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}
