//! The crate's error type: a struct with a kind and a message that says what to fix.

use std::fmt;

/// What went wrong, coarsely; [`Error`] carries the detailed message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A table axis is malformed (zero cells, non-finite or reversed range, range outside its domain).
    InvalidAxis,
    /// A cone half-angle is outside (0, pi], not finite, or the list is empty or not increasing.
    InvalidConeAngle,
    /// A table's value array does not have the length its axes imply, or holds a value outside [0, 1].
    InvalidTable,
    /// Monte Carlo settings are unusable (target error not positive and finite, or a zero sample count).
    InvalidSettings,
    /// An occluder has a non-finite centre, a non-positive radius or a non-normalizable rotation.
    InvalidOccluder,
    /// A shading input (position, normal, light direction, colours) is not finite or a direction is zero.
    InvalidShadingInput,
    /// Occlusion-volume settings are unusable (resolution 0 or above 256, negative or non-finite
    /// margin, zero or too many rays per voxel).
    InvalidVolumeSettings,
    /// The geometry of an occlusion volume is unusable: no triangles, or none that is finite and
    /// non-degenerate.
    InvalidGeometry,
    /// An [`crate::OcclusionVolume`] breaks its invariants (voxel count, bounds, non-finite or
    /// out-of-range voxel data).
    InvalidVolume,
    /// Encoding an output file (DDS, KTX2, EXR, JSON) failed; the message carries the writer's.
    Encode,
}

/// An error from this crate: a [`ErrorKind`] plus a message naming the offending value.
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

    /// The kind of error, for callers that branch on it.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The human-readable message (also what `Display` prints).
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

/// Shorthand used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;
