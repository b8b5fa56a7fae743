//! Import errors and warnings: each names the file and the offending object.

use std::fmt;
use std::path::{Path, PathBuf};

/// An error that stops the import of a level.
///
/// The message names the file and, where there is one, the JSON pointer into the glTF document
/// (`/meshes/0/primitives/1/attributes/POSITION`) or the node, so that an artist can find and fix
/// the problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    kind: ErrorKind,
    file: PathBuf,
    pointer: Option<String>,
    message: String,
}

/// What went wrong.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// A file could not be read (missing, unreadable): the scene, a buffer, an image or a sidecar.
    Io,
    /// The file is not valid JSON, not a valid GLB container, or breaks the glTF schema.
    Malformed,
    /// A glTF object refers to data that does not exist or does not fit (an accessor past the end
    /// of its buffer view, an index past the end of its vertices).
    OutOfBounds,
    /// The file requires a glTF extension Kiln does not implement.
    UnsupportedExtension,
    /// A declared size would need more memory than Kiln allows for one object.
    TooLarge,
    /// The sidecar settings file or an `extras.kiln` block is invalid.
    Settings,
    /// A file the level names lies outside the folder it may read from, or is a symbolic link
    /// that is not followed (see [`crate::files`]); nothing of it was read.
    Outside,
}

impl Error {
    pub(crate) fn new(kind: ErrorKind, file: &Path, message: impl Into<String>) -> Self {
        Error {
            kind,
            file: file.to_path_buf(),
            pointer: None,
            message: message.into(),
        }
    }

    /// Names the object the error is about. The innermost object wins; outer ones are added to
    /// the message as the path that led there ("via /meshes/0/primitives/0/attributes/POSITION").
    pub(crate) fn at(mut self, pointer: impl Into<String>) -> Self {
        let pointer = pointer.into();
        match &self.pointer {
            None => self.pointer = Some(pointer),
            Some(inner) if *inner != pointer => {
                self.message = format!("{} (via {pointer})", self.message)
            }
            Some(_) => {}
        }
        self
    }

    /// What went wrong.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The file the error is in.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// The JSON pointer of the offending glTF object, when there is one.
    pub fn pointer(&self) -> Option<&str> {
        self.pointer.as_deref()
    }

    /// The message without file or pointer.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(p) = &self.pointer {
            write!(f, " at {p}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for Error {}

/// A problem that does not stop the import; the affected object is skipped or defaulted, and the
/// warning says which and how.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub struct Warning {
    /// The JSON pointer or node name the warning is about.
    pub subject: String,
    /// What was found and what Kiln did about it.
    pub message: String,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.subject, self.message)
    }
}

/// Collects warnings during import.
#[derive(Debug, Default)]
pub(crate) struct Warnings(pub Vec<Warning>);

impl Warnings {
    pub fn push(&mut self, subject: impl Into<String>, message: impl Into<String>) {
        self.0.push(Warning {
            subject: subject.into(),
            message: message.into(),
        });
    }
}
