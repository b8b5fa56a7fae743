//! What one job is: its kind, a label for humans, parameters and inputs.

use std::fmt;

use digest::Digest;
use serde::{Deserialize, Serialize};

use crate::kind::JobKind;
use crate::params::Params;

/// Index of a job in its [`crate::Graph`] (the order jobs were added). Inputs may only name
/// earlier ids, so the id order is a topological order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct JobId(pub u32);

impl JobId {
    /// The id as an index into [`crate::Graph::jobs`].
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl fmt::Display for JobId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "#{}", self.0)
    }
}

/// One input of a job, under a name the runner looks it up by.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(tag = "from", rename_all = "snake_case")]
pub enum Input {
    /// An external file or blob, already content-hashed (a glTF, a buffer, a sidecar setting).
    Blob {
        /// Name of the input in the job.
        name: String,
        /// Digest of the blob's bytes.
        digest: Digest,
    },
    /// An output of an earlier job of the same graph. Its digest is known once that job is done.
    Job {
        /// Name of the input in the job.
        name: String,
        /// The producing job (earlier in the graph).
        job: JobId,
        /// Which of its outputs.
        output: String,
    },
}

impl Input {
    /// The input's name in its job.
    pub fn name(&self) -> &str {
        match self {
            Input::Blob { name, .. } | Input::Job { name, .. } => name,
        }
    }
}

/// Where to find an output of a job: `(job, output name)`. Used by [`crate::Graph::prune`].
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct OutputRef {
    /// The producing job.
    pub job: JobId,
    /// The output name.
    pub output: String,
}

/// What one job does, fully: the kind (and so its version), a label for humans, parameters and
/// inputs. Two specs with the same kind, parameters, extra outputs and resolved input digests get
/// the same [`crate::JobKey`]; the label is not hashed (two pages with identical content share one
/// cached result).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct JobSpec {
    /// The stage.
    pub kind: JobKind,
    /// For humans, logs and the API: a page id (`"level1/page3"`), a node name. Not hashed.
    pub label: String,
    /// Parameters, in canonical form.
    pub params: Params,
    /// Inputs, in the order they are hashed.
    pub inputs: Vec<Input>,
    /// Output names beyond the kind's own ([`JobKind::outputs`]), such as one per page of a
    /// stitch. Hashed, in this order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<String>,
}

impl JobSpec {
    /// A job of `kind` labelled `label`, with no parameters, inputs or extra outputs.
    pub fn new(kind: JobKind, label: impl Into<String>) -> Self {
        Self {
            kind,
            label: label.into(),
            params: Params::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
        }
    }

    /// Replaces the parameters.
    pub fn with_params(mut self, params: Params) -> Self {
        self.params = params;
        self
    }

    /// Adds an external blob input.
    pub fn with_blob(mut self, name: impl Into<String>, digest: Digest) -> Self {
        self.inputs.push(Input::Blob {
            name: name.into(),
            digest,
        });
        self
    }

    /// Adds an input that is output `output` of the earlier job `job`.
    pub fn with_input(
        mut self,
        name: impl Into<String>,
        job: JobId,
        output: impl Into<String>,
    ) -> Self {
        self.inputs.push(Input::Job {
            name: name.into(),
            job,
            output: output.into(),
        });
        self
    }

    /// Declares one more output name (beyond the kind's own).
    pub fn with_output(mut self, name: impl Into<String>) -> Self {
        self.outputs.push(name.into());
        self
    }

    /// Every output name this job declares: the kind's, then the spec's extras.
    pub fn declared_outputs(&self) -> impl Iterator<Item = &str> {
        self.kind
            .outputs()
            .iter()
            .copied()
            .chain(self.outputs.iter().map(String::as_str))
    }

    /// Whether this job declares output `name`.
    pub fn declares_output(&self, name: &str) -> bool {
        self.declared_outputs().any(|o| o == name)
    }

    /// `kind "label"`, the way messages name a job.
    pub fn describe(&self) -> String {
        format!("{} {:?}", self.kind, self.label)
    }
}
