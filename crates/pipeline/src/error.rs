//! Errors of graph construction, validation, keying and execution.

use std::fmt;

/// What went wrong, for callers that branch on it. The message in [`Error`] says where and how to
/// fix it (it names the job by id, kind and label).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A job input names a job id that is not earlier in the graph (out of range, itself, or later).
    ForwardReference,
    /// A job input asks for an output name that the producing job neither declares by its kind
    /// nor lists in its spec's extra outputs.
    UnknownOutput,
    /// Two inputs of one job share a name.
    DuplicateInputName,
    /// A job declares one output name twice (or repeats one of its kind's own outputs).
    DuplicateOutputName,
    /// Two jobs have the same kind, label, parameters, inputs and outputs.
    DuplicateJob,
    /// A parameter, input or output name is empty.
    EmptyName,
    /// [`crate::JobSpec::key`] was given a number of resolved digests different from the number
    /// of inputs.
    ResolvedCount,
    /// A resolved digest for a blob input differs from the digest written in the input itself.
    ResolvedMismatch,
    /// A job id passed to a graph query or to `prune` does not exist in the graph.
    UnknownJob,
    /// A job kind name is not one of [`crate::JobKind::as_str`]'s names.
    UnknownKind,
    /// The executor itself failed (not a job): for example, it could not start a worker.
    Executor,
}

/// Error of this crate: a [`ErrorKind`] and a message saying what to fix and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Error {
    kind: ErrorKind,
    message: String,
}

impl Error {
    /// Builds an error of `kind` with a message for the user.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }

    /// What went wrong.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The message (also the `Display` form).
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

/// Error returned by [`crate::Executor::execute`]: the same [`Error`] type (an invalid graph is
/// [`ErrorKind::ForwardReference`] and friends; an executor fault is [`ErrorKind::Executor`]).
/// Job failures are not errors of the run: they are listed in the [`crate::RunReport`].
pub type ExecError = Error;

/// Result alias of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Failure of one job, returned by a [`crate::Runner`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JobError {
    message: String,
    cancelled: bool,
}

impl JobError {
    /// The job failed; `message` says why (it ends up in the run report and the events).
    pub fn failed(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
            cancelled: false,
        }
    }

    /// The job stopped early because [`crate::JobContext::is_cancelled`] became true.
    pub fn cancelled() -> Self {
        Self {
            message: "cancelled".to_owned(),
            cancelled: true,
        }
    }

    /// Whether the job stopped because the run was cancelled (rather than failed).
    pub fn is_cancelled(&self) -> bool {
        self.cancelled
    }

    /// Why the job failed.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for JobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for JobError {}
