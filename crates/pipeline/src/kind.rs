//! Job kinds: one per pipeline stage, each with a version and a stable name.
//!
//! # Versions
//!
//! A kind's version is part of every job key of that kind (see [`crate::key`]). Whoever changes
//! what a stage writes for the same inputs (a new filter, a fixed bug, another file layout) bumps
//! that stage's `*_VERSION` constant, so every cached result of the old code becomes a miss.
//! Stages downstream need no bump: their inputs' digests change, or, if the new code happens to
//! write the same bytes, they stay hits (early cutoff).
//!
//! # Outputs
//!
//! Each kind declares the output names every job of that kind writes ([`JobKind::outputs`]).
//! A job whose outputs depend on its inputs (stitch writes one result per page) lists further
//! names in [`crate::JobSpec::outputs`]. Inputs of later jobs may only name declared outputs; this
//! is checked by [`crate::Graph::validate`].

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{Error, ErrorKind};

/// Version of the [`JobKind::Import`] stage (glTF to the internal scene). 2: the job reads
/// the level's files from its input blobs and writes the scene and the sky as artifacts
/// (issue 14). 3: the scene's `[layout] page_size` (was `max_page_size`) and generated charts on
/// whole 4x4 blocks (issue 16).
pub const IMPORT_VERSION: u32 = 3;
/// Version of the [`JobKind::Layout`] stage (the lightmap atlas of a scene). 2: a region is the
/// rectangle of its node's charts with its own texel map, MaxRects-packed (issue 16).
pub const LAYOUT_VERSION: u32 = 2;
/// Version of the [`JobKind::Raster`] stage (one page's texels and sample points). 2: each
/// sample point carries its triangle's corners in the texel's square (`footprint`), where the
/// bake spreads its samples (issue 12).
pub const RASTER_VERSION: u32 = 2;
/// Version of the [`JobKind::Seams`] stage (a level's seam edges).
pub const SEAMS_VERSION: u32 = 1;
/// Version of the [`JobKind::NodeMesh`] stage (one node's world-space triangles).
pub const NODE_MESH_VERSION: u32 = 1;
/// Version of the [`JobKind::BakeTile`] stage (path tracing one tile of a lightmap page; the
/// integrator's own version, `bake::VERSION`, is a parameter of every tile job as well).
pub const BAKE_TILE_VERSION: u32 = 1;
/// Version of the [`JobKind::Bake`] stage (a lightmap page's layers; since the tiles, merged
/// from its tiles), and of the integrator's output for given inputs (`bake::VERSION` is this
/// constant, a parameter of every tile job): bump it whenever the baked values or layers change.
/// 2: the job also writes `irradiance` (the exact-cosine irradiance at each texel's normal,
/// issue 12), and adaptive sampling stops on `E_N`'s batch-means standard error at its 99%
/// bound, a texel that has seen no light never stopping early (issue 12, step 5). 3: and
/// `light`, each texel's dominant baked light (issue 12, step 2). 4: the gather draws from a
/// defensive mixture of cosine and uniform directions, and a texel's samples start all over
/// its area instead of at its centroid (issues 12 and 13). 5: and `samples`, each texel's
/// sample count and the standard error of its `E_N` (issue 18). 6: with `stop_black_texels`
/// (the `preview` preset's), a texel all of whose first `min_samples` samples are black stops
/// there (issue 16, item 6).
pub const BAKE_VERSION: u32 = 6;
/// Version of the [`JobKind::Project`] stage (filter and project one page to the stored basis).
/// 2: the fit holds the bake's irradiance at the normal (`[project] anchor`, issue 12). 3: the
/// dominant baked light is kept exact in the pair (`[project] lights`, issue 12, step 2).
pub const PROJECT_VERSION: u32 = 3;
/// Version of the [`JobKind::Stitch`] stage (seam least squares over all pages of a level).
/// 2: the `stitched` stats blob leaves out timings, so its bytes depend on the inputs alone.
pub const STITCH_VERSION: u32 = 2;
/// Version of the [`JobKind::Compress`] stage (BCn encoding of one page).
pub const COMPRESS_VERSION: u32 = 1;
/// Version of the [`JobKind::Restitch`] stage (seam fix-up after compression, all pages).
/// 2: the refinement holds the pages' RMSLE within `max_rmsle_rise` (5%) of plain compression
/// (issue 12, step 6). 3: the `restitched` stats blob leaves out timings. 4: when the
/// continuous solution alone spends more than that budget, the refinement also starts from the
/// encoder's blocks and the lower objective is kept (issue 16, item 4); the stats name the
/// start and count clamped and reverted blocks.
pub const RESTITCH_VERSION: u32 = 4;
/// Version of the [`JobKind::Package`] stage (the level manifest and its layers). 2: and
/// `frame`, each texel's position and normal (issue 18).
pub const PACKAGE_VERSION: u32 = 2;
/// Version of the [`JobKind::OcclusionTable`] stage (the shared occluder table), also written in
/// the table's JSON description (`occlusion::TABLE_VERSION` is this constant). Bump it whenever
/// the same parameters would give other bytes (a change of estimator, layout or encoding).
pub const OCCLUSION_TABLE_VERSION: u32 = 1;
/// Version of the [`JobKind::OcclusionVolume`] stage (one flagged node's occlusion volume), also
/// written in the volume's JSON header (`occlusion::VOLUME_VERSION` is this constant). Bump it on
/// any change of the volume's output bytes.
pub const OCCLUSION_VOLUME_VERSION: u32 = 1;
/// Version of the [`JobKind::Grade`] stage (a colour grading LUT fitted to image pairs).
pub const GRADE_VERSION: u32 = 1;

/// One stage of the pipeline. The granularity of a job of each kind is in its doc line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    /// Read a glTF level and its buffers, images and sidecar settings into the internal scene.
    Import,
    /// Lay out a scene's lightmap atlas pages.
    Layout,
    /// Rasterize one lightmap page into texels and sample points.
    Raster,
    /// Find the seams of a laid-out scene.
    Seams,
    /// Take one node's world-space triangles out of a scene.
    NodeMesh,
    /// Bake one tile of a lightmap page: a band of its texel rows (`bake::tile`).
    BakeTile,
    /// Merge a lightmap page's tiles into the page's layers.
    Bake,
    /// Filter and project one baked page.
    Project,
    /// Stitch the seams of all pages of a level at once.
    Stitch,
    /// Compress one page.
    Compress,
    /// Re-stitch all pages after compression.
    Restitch,
    /// Write the level package (manifest and layers).
    Package,
    /// Build the occlusion table of a level.
    OcclusionTable,
    /// Build the occlusion volume of one flagged node.
    OcclusionVolume,
    /// Fit one colour grading LUT to its source and graded image pairs.
    Grade,
}

impl JobKind {
    /// Every kind, in pipeline order.
    pub const ALL: [JobKind; 15] = [
        JobKind::Import,
        JobKind::Layout,
        JobKind::Raster,
        JobKind::Seams,
        JobKind::NodeMesh,
        JobKind::BakeTile,
        JobKind::Bake,
        JobKind::Project,
        JobKind::Stitch,
        JobKind::Compress,
        JobKind::Restitch,
        JobKind::Package,
        JobKind::OcclusionTable,
        JobKind::OcclusionVolume,
        JobKind::Grade,
    ];

    /// Stable name, used in job keys, metrics labels and JSON. Never change one: it is hashed
    /// into every key of the kind.
    pub const fn as_str(self) -> &'static str {
        match self {
            JobKind::Import => "import",
            JobKind::Layout => "layout",
            JobKind::Raster => "raster",
            JobKind::Seams => "seams",
            JobKind::NodeMesh => "node_mesh",
            JobKind::BakeTile => "bake_tile",
            JobKind::Bake => "bake",
            JobKind::Project => "project",
            JobKind::Stitch => "stitch",
            JobKind::Compress => "compress",
            JobKind::Restitch => "restitch",
            JobKind::Package => "package",
            JobKind::OcclusionTable => "occlusion_table",
            JobKind::OcclusionVolume => "occlusion_volume",
            JobKind::Grade => "grade",
        }
    }

    /// The kind's version constant (`BAKE_VERSION` for [`JobKind::Bake`], and so on).
    pub const fn version(self) -> u32 {
        match self {
            JobKind::Import => IMPORT_VERSION,
            JobKind::Layout => LAYOUT_VERSION,
            JobKind::Raster => RASTER_VERSION,
            JobKind::Seams => SEAMS_VERSION,
            JobKind::NodeMesh => NODE_MESH_VERSION,
            JobKind::BakeTile => BAKE_TILE_VERSION,
            JobKind::Bake => BAKE_VERSION,
            JobKind::Project => PROJECT_VERSION,
            JobKind::Stitch => STITCH_VERSION,
            JobKind::Compress => COMPRESS_VERSION,
            JobKind::Restitch => RESTITCH_VERSION,
            JobKind::Package => PACKAGE_VERSION,
            JobKind::OcclusionTable => OCCLUSION_TABLE_VERSION,
            JobKind::OcclusionVolume => OCCLUSION_VOLUME_VERSION,
            JobKind::Grade => GRADE_VERSION,
        }
    }

    /// Output names every job of this kind writes. Jobs may declare more in
    /// [`crate::JobSpec::outputs`] (for example one output per page of a stitch).
    pub const fn outputs(self) -> &'static [&'static str] {
        match self {
            JobKind::Import => &["scene", "sky"],
            JobKind::Layout => &["layout"],
            JobKind::Raster => &["raster"],
            JobKind::Seams => &["seams"],
            JobKind::NodeMesh => &["mesh"],
            JobKind::BakeTile => &["tile"],
            JobKind::Bake => &["radiance"],
            JobKind::Project => &["projected"],
            JobKind::Stitch => &["stitched"],
            JobKind::Compress => &["compressed"],
            JobKind::Restitch => &["restitched"],
            JobKind::Package => &["manifest"],
            JobKind::OcclusionTable => &["table"],
            JobKind::OcclusionVolume => &["volume"],
            JobKind::Grade => &["lut"],
        }
    }
}

impl fmt::Display for JobKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for JobKind {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        JobKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = JobKind::ALL.iter().map(|k| k.as_str()).collect();
                Error::new(
                    ErrorKind::UnknownKind,
                    format!(
                        "unknown job kind {s:?}; expected one of {}",
                        names.join(", ")
                    ),
                )
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Names are distinct and round-trip through `FromStr` and serde (the JSON string is the
    /// `as_str` name, which the daemon's API and metrics rely on).
    #[test]
    fn names_round_trip() {
        for kind in JobKind::ALL {
            assert_eq!(kind.as_str().parse::<JobKind>().unwrap(), kind);
            let json = serde_json::to_string(&kind).unwrap();
            assert_eq!(json, format!("\"{}\"", kind.as_str()));
            assert_eq!(serde_json::from_str::<JobKind>(&json).unwrap(), kind);
            assert!(kind.version() >= 1);
            assert!(!kind.outputs().is_empty());
        }
        let mut names: Vec<&str> = JobKind::ALL.iter().map(|k| k.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), JobKind::ALL.len());
        assert!("bogus".parse::<JobKind>().is_err());
    }
}
