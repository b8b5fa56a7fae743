//! Least-squares lightmap seam stitching ("Lighting Technology of The Last of Us", SIGGRAPH 2013).
//!
//! A lightmap seam is a mesh edge whose two sides sit at different places of the atlas: the GPU
//! filters each side bilinearly from its own texels, so any difference shows as a visible crack.
//! This crate finds those edges ([`find_seams`]) and nudges the texels under them so both sides
//! agree ([`stitch`]), by a sparse linear least-squares solve.
//!
//! Main types: [`StitchSettings`] (the sidecar's `[stitch]` section), [`Seams`] / [`SeamEdge`] /
//! [`EdgeSide`] (detected seams in atlas UV space), [`PageMap`] (one page of texels, any channel
//! count), [`StitchStats`] (counts, errors, solver use, the texels written) and [`Error`];
//! [`stitch_timed`] also returns [`StitchPhases`], the time of each phase, for profiling.
//! After stitching a `direction` layer, [`renormalize_directions`] restores unit length on the
//! texels the solve wrote ([`StitchStats::touched_on`]).
//!
//! The solve splits the unknowns into the connected components of the seam graph; each gets
//! one faer sparse Cholesky (COLAMD ordering) for all its channels, or, when the factor would
//! exceed `max_factor_bytes` or the factorization fails, Jacobi-preconditioned conjugate
//! gradient warm-started from the input. Components run in parallel (rayon) and are written
//! back in a fixed order: the output bytes do not depend on the thread count.
//!
//! Why these dependencies: `scene` and `atlas` (the imported level and its layout, on which
//! seams are found), `lsq` (the per-component normal equations: assembly, COLAMD, sparse
//! Cholesky within the memory budget, CG past it), `faer` (the `Mat` the solutions come in),
//! `glam` (UVs), `rayon` (components in parallel), `serde` (seams are the `kiln.seams`
//! artifact), `toml` (the sidecar).
//!
//! ```
//! use glam::Vec2;
//! use stitch::{EdgeSide, PageMap, SeamEdge, Seams, StitchSettings, stitch};
//!
//! // One 8x8 page; texels left of the middle are 0, right of it 1. A seam joins the left
//! // column's centre line to the right column's centre line.
//! let data: Vec<f32> = (0..64).map(|i| if i % 8 < 4 { 0.0 } else { 1.0 }).collect();
//! let mut maps = vec![PageMap { width: 8, height: 8, channels: 1, data }];
//! let edge = SeamEdge {
//!     a: EdgeSide { page: 0, uv0: Vec2::new(0.0625, 0.0), uv1: Vec2::new(0.0625, 1.0) },
//!     b: EdgeSide { page: 0, uv0: Vec2::new(0.9375, 0.0), uv1: Vec2::new(0.9375, 1.0) },
//! };
//! let seams = Seams { page_sizes: vec![[8, 8]], edges: vec![edge] };
//! let stats = stitch(&mut maps, &seams, &StitchSettings::default()).unwrap();
//! assert!(stats.error_after < 0.05 * stats.error_before);
//! assert_eq!((stats.components, stats.cholesky_components, stats.cg_components), (1, 1, 0));
//! // The texels the solve wrote, for a caller that post-processes them.
//! assert!(!stats.touched_on(0).is_empty());
//! ```

mod seams;
mod settings;
mod solve;
mod texel_error;

pub use seams::{EdgeSide, SeamEdge, Seams, find_seams};
pub use settings::StitchSettings;
pub use solve::{
    Footprint, PageMap, StitchPhases, StitchPoint, StitchStats, bilinear_footprint,
    renormalize_directions, stitch, stitch_timed, stitching_points,
};
pub use texel_error::{point_errors, seam_norm, seam_norm_with, texel_errors};

use std::fmt;

/// What went wrong, for callers that branch on it.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A `[stitch]` setting has the wrong type or an out-of-range value.
    Settings,
    /// The page maps do not match the seams (count, size, channels or data length).
    PageMismatch,
    /// A texel under a seam footprint is NaN or infinite.
    NonFinite {
        /// Page index.
        page: usize,
        /// Texel column.
        x: u32,
        /// Texel row.
        y: u32,
    },
    /// The solve failed: the CG fallback did not converge (or ran out of memory), or the system
    /// is too large to index.
    Solve,
    /// The seams fail [`Seams::validate`].
    InvalidSeams,
}

/// A stitching error: its kind and a message saying what to fix and where.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    /// What went wrong.
    pub kind: ErrorKind,
    /// What to fix and where.
    pub message: String,
}

impl Error {
    pub(crate) fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Error {
            kind,
            message: message.into(),
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "stitch: {}", self.message)
    }
}

impl std::error::Error for Error {}
