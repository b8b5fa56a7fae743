//! The crate's error type: an [`Error`] with an [`ErrorKind`], a message that says what to fix
//! and where, and (when known) the digest and file involved.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use crate::Digest;

/// What went wrong, for callers that react differently (an HTTP layer maps `NotFound` to 404 and
/// `InvalidRange` to 416, a scheduler treats `Corrupt` as a cache miss and reruns the job).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A file system operation failed (permissions, full disk, a folder that cannot be created).
    Io,
    /// A stored blob or action record failed verification (wrong hash, bad header, undecodable);
    /// it has been moved to the store's `quarantine/` folder and will not be served again.
    Corrupt,
    /// The requested blob is not in the store.
    NotFound,
    /// A digest string is not exactly 64 lowercase hex digits.
    InvalidDigest,
    /// The store folder was written with a layout version this build does not understand.
    UnsupportedLayout,
    /// An action record names an output blob that is not in the store.
    MissingOutput,
    /// Bytes offered under an expected digest hash to a different digest.
    DigestMismatch,
    /// A byte range lies outside the blob.
    InvalidRange,
    /// An option passed by the caller is out of range (for example a zstd level).
    InvalidOption,
}

/// An error from the store. `Display` gives a message meant for the person running Kiln.
#[derive(Debug)]
pub struct Error {
    kind: ErrorKind,
    message: String,
    digest: Option<Digest>,
    path: Option<PathBuf>,
    source: Option<io::Error>,
}

/// Shorthand for results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
            digest: None,
            path: None,
            source: None,
        }
    }

    pub(crate) fn io(what: impl fmt::Display, path: &Path, source: io::Error) -> Self {
        Self {
            kind: ErrorKind::Io,
            message: format!("{what} {}: {source}", path.display()),
            digest: None,
            path: Some(path.to_path_buf()),
            source: Some(source),
        }
    }

    pub(crate) fn with_digest(mut self, digest: Digest) -> Self {
        self.digest = Some(digest);
        self
    }

    pub(crate) fn with_path(mut self, path: &Path) -> Self {
        self.path = Some(path.to_path_buf());
        self
    }

    /// What kind of failure this is.
    pub fn kind(&self) -> &ErrorKind {
        &self.kind
    }

    /// The blob or action key concerned, when there is one.
    pub fn digest(&self) -> Option<Digest> {
        self.digest
    }

    /// The file concerned, when there is one (for `Corrupt`, where the file was found).
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source.as_ref().map(|e| e as _)
    }
}

impl From<digest::ParseDigestError> for Error {
    /// A digest string that does not parse is [`ErrorKind::InvalidDigest`].
    fn from(e: digest::ParseDigestError) -> Self {
        Self::new(ErrorKind::InvalidDigest, e.to_string())
    }
}

impl From<Error> for io::Error {
    /// Wraps the error for `Read` implementations; `NotFound` keeps its io kind.
    fn from(e: Error) -> Self {
        let kind = match e.kind {
            ErrorKind::NotFound => io::ErrorKind::NotFound,
            ErrorKind::Corrupt | ErrorKind::DigestMismatch => io::ErrorKind::InvalidData,
            _ => io::ErrorKind::Other,
        };
        io::Error::new(kind, e)
    }
}
