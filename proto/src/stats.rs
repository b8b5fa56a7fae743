//! What each job of a level's graph reports: its stats, as typed records.
//!
//! A job's stats are stored in its action record and copied into the manifest (a lightmap's
//! `stats` object holds its bake's, projection's, compression's and re-stitch's). Their JSON
//! field names are public interface like every other type of this crate: add fields freely,
//! never rename or remove one. Timings (`*_seconds`) are stats only, never part of an output.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// `import`: the level read into the scene artifact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImportStats {
    /// Mesh instances.
    pub nodes: usize,
    /// Triangles over all nodes.
    pub triangles: usize,
    /// Files the import read (its input blobs).
    pub files: usize,
    /// Import warnings (in the scene artifact).
    pub warnings: usize,
}

/// `layout`: the atlas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayoutStats {
    /// Lightmap pages.
    pub pages: usize,
    /// Layout warnings (in the layout artifact).
    pub warnings: usize,
}

/// `raster`: one page's texels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RasterStats {
    /// Texels some triangle covers.
    pub covered_texels: u64,
    /// Sample points over all texels.
    pub samples: usize,
}

/// `seams`: the level's seam edges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeamsStats {
    /// Seam edges.
    pub edges: usize,
}

/// `node_mesh`: one node's triangles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeMeshStats {
    /// Triangles.
    pub triangles: usize,
}

/// `bake_tile`: one tile's texels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TileStats {
    /// Covered texels baked.
    pub covered_texels: usize,
    /// Samples over those texels.
    pub samples: u64,
    /// Rays traced.
    pub rays_traced: u64,
}

/// `bake`: a page's tiles merged into its layers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BakeStats {
    /// Charts in the page.
    pub charts: u64,
    /// Covered texels.
    pub covered_texels: u64,
    /// Covered texels whose bake is not valid (no sample landed on a front face).
    pub invalid_texels: u64,
    /// Mean samples per covered texel.
    pub samples_mean: f64,
    /// Most samples a texel took.
    pub samples_max: u32,
    /// Rays traced.
    pub rays_traced: u64,
    /// Tiles merged.
    pub tiles: usize,
    /// Valid texels that the filter across texels (`[bake] denoise_radius`) mixed with a
    /// neighbour.
    #[serde(default)]
    pub denoised_texels: u64,
}

/// The fit's errors at the normal and over the hemisphere (`lightmap::FitErrors`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitErrors {
    /// Mean relative error of the pair at the texel's normal.
    pub normal_error_mean: f64,
    /// Largest of those.
    pub normal_error_max: f64,
    /// Relative RMS error over the hemisphere.
    pub hemisphere_error: f64,
}

/// Texels whose anchor was rejected, by reason.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RejectedAnchors {
    /// All of them.
    pub texels: u64,
    /// The bake's irradiance was negative.
    pub negative_irradiance: u64,
    /// The bake's irradiance was not finite.
    pub non_finite_irradiance: u64,
}

/// The projection's anchor to the bake's irradiance at the normal (`[project] anchor`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnchorStats {
    /// The anchor mode.
    pub anchor: String,
    /// Texels where it was measured.
    pub measured_texels: u64,
    /// Errors of the plain fit.
    pub before: FitErrors,
    /// Errors after the anchor.
    pub after: FitErrors,
    /// Rejected texels.
    pub rejected: RejectedAnchors,
}

/// The dominant baked light kept exact in the pair (`[project] lights`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LightStats {
    /// `exact` or `sh`.
    pub mode: String,
    /// Texels a dominant baked light reaches.
    pub lit_texels: u64,
    /// Texels whose pair carries the light exactly.
    pub exact_texels: u64,
    /// Texels blended between the exact and the fitted pair.
    pub blended_texels: u64,
}

/// `project`: a page's projection to ambient + directional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProjectStats {
    /// Seconds of the projection.
    pub project_seconds: f64,
    /// Channels the non-negativity bound held.
    pub project_bounded_channels: u64,
    /// Texels without a usable frame.
    pub project_degenerate_texels: u64,
    /// The anchor's effect, when on.
    pub project_anchor: Option<AnchorStats>,
    /// The exact lights, when on.
    pub project_lights: Option<LightStats>,
}

/// `compress`: a page's BC6H and BC7 encode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompressStats {
    /// The BC6H preset.
    pub quality: String,
    /// RMSLE of the ambient map's blocks.
    pub ambient_rmsle: f64,
    /// RMSLE of the directional map's blocks.
    pub directional_rmsle: f64,
    /// Channel values clamped into BC6H's range.
    pub clamped_values: u64,
    /// How the direction map is stored.
    pub direction_format: String,
    /// Mean angular error of the direction map, degrees.
    pub direction_mean_degrees: f64,
    /// Largest angular error, degrees.
    pub direction_max_degrees: f64,
    /// Directions that were not unit vectors.
    pub direction_invalid: u64,
    /// Seconds of the encode.
    pub encode_seconds: f64,
}

/// One layer's re-stitch (`restitch::RestitchStats`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RestitchLayerStats {
    /// Seam error of the stitched source.
    pub seam_error_stitched: f64,
    /// Seam error of plain compression.
    pub seam_error_compressed: f64,
    /// Seam error after re-stitching.
    pub seam_error_restitched: f64,
    /// RMSLE of plain compression.
    pub rmsle_compressed: f64,
    /// RMSLE after re-stitching.
    pub rmsle_restitched: f64,
    /// Blocks on a seam.
    pub seam_blocks: usize,
    /// Blocks whose endpoints changed.
    pub blocks_changed: usize,
    /// Blocks encoded again.
    pub blocks_reencoded: usize,
    /// Blocks whose solved endpoints had to be clamped to the mode's range or delta bits.
    #[serde(default)]
    pub blocks_clamped: usize,
    /// Re-stitched blocks put back to the encoder's block to hold the RMSLE bound.
    #[serde(default)]
    pub blocks_reverted: usize,
    /// Why the continuous solve fell back, if it did.
    pub continuous_fallback: Option<String>,
    /// Where the kept blocks' refinement started: `"continuous"` (the quantized continuous
    /// solution) or `"encoder"` (the encoder's blocks: the continuous solution alone spent
    /// more than the RMSLE budget and the encoder's start gave the lower objective, or the
    /// solve failed).
    #[serde(default)]
    pub start: String,
    /// Seconds.
    pub restitch_seconds: f64,
}

/// `restitch`: every page's BC6H blocks re-stitched, per layer (`ambient`, `directional`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RestitchStats {
    /// Per layer.
    pub layers: BTreeMap<String, RestitchLayerStats>,
}

/// `occlusion_volume`: one node's volume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VolumeStats {
    /// The node's index in the scene.
    pub node: u64,
    /// The node's name.
    pub name: String,
    /// Voxels along x, y, z.
    pub resolution: [u32; 3],
    /// World bounds of the grid.
    pub bounds_min: [f32; 3],
    /// World bounds of the grid.
    pub bounds_max: [f32; 3],
    /// Rays per voxel.
    pub rays_per_voxel: u32,
    /// Voxels.
    pub voxels: usize,
}
