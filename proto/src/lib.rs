//! Kiln's wire contract: the serde types that services write and clients read.
//!
//! Only `services/` depend on this crate; libraries in `crates/` know nothing of it. Field names
//! here are public interface (CLI `--json` output, manifests, HTTP bodies): add fields freely,
//! never rename or remove one.
//!
//! Main types: [`InspectReport`] (what `kiln inspect --json` prints), [`LightmapSummary`],
//! [`NodeLayout`], [`Manifest`] (a baked level) and [`GradeManifest`] (a fitted colour grade).
//!
//! Why these dependencies: `serde` and `serde_json` only, the encoding the contract is written
//! in; no runtime, HTTP stack or Kiln crate, so a client (an editor plug-in, the farm, a test)
//! can take the contract without the pipeline (checked in CI).
//!
//! ```
//! let report = proto::InspectReport {
//!     scene: "level.gltf".into(),
//!     digest: "00".repeat(32),
//!     nodes: 1,
//!     meshes: 1,
//!     triangles: 2,
//!     lights: 0,
//!     lightmaps: vec![],
//!     nodes_layout: vec![],
//!     warnings: vec![],
//!     seams: Default::default(),
//!     timings: Default::default(),
//! };
//! let json = serde_json::to_value(&report).unwrap();
//! assert_eq!(json["triangles"], 2);
//! ```

pub mod api;
pub mod pixels;
pub mod stats;

use serde::{Deserialize, Serialize};

/// `kiln inspect --json`: one JSON object describing an imported level and its layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InspectReport {
    /// The scene file as given on the command line.
    pub scene: String,
    /// The level's canonical content digest (BLAKE3, hex).
    pub digest: String,
    /// Mesh instances (nodes with a mesh) in the scene.
    pub nodes: usize,
    /// Distinct meshes they instantiate.
    pub meshes: usize,
    /// Triangles over all instances.
    pub triangles: usize,
    /// Punctual lights.
    pub lights: usize,
    /// Atlas pages.
    pub lightmaps: Vec<LightmapSummary>,
    /// Where each baked node's lightmap region is.
    pub nodes_layout: Vec<NodeLayout>,
    /// Problems that did not stop the import, as human-readable lines.
    pub warnings: Vec<String>,
    /// The level's seams, as the stitch step with the sidecar's `[stitch]` settings finds them.
    #[serde(default)]
    pub seams: SeamSummary,
    /// Seconds per step: `import`, `layout`, `raster`, `seams`.
    #[serde(default)]
    pub timings: std::collections::BTreeMap<String, f64>,
}

/// Seam counts of a level (`kiln inspect`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SeamSummary {
    /// Seam edges in all: mesh edges continuous in 3D whose two sides have different lightmap
    /// UVs and agreeing normals.
    pub edges: usize,
    /// Of those, edges whose two sides are on different pages.
    pub across_pages: usize,
}

/// One atlas page in an inspect report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LightmapSummary {
    /// Page id (names its output folder).
    pub id: String,
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// UV charts in the page.
    pub charts: u32,
    /// Texels some triangle covers: the texels a bake computes.
    pub covered_texels: usize,
    /// `covered_texels` over the page's texels: how tightly the layout packed it.
    #[serde(default)]
    pub utilization: f64,
    /// Seam edges with at least one side on this page (what the stitch step will join).
    #[serde(default)]
    pub seam_edges: usize,
    /// Charts in the page whose node's texel density was lowered to fit a page (a warning
    /// names each such node).
    #[serde(default)]
    pub rescaled_charts: u32,
}

/// A node's place in the atlas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeLayout {
    /// The node's name.
    pub name: String,
    /// Index of the glTF node (names need not be unique).
    pub node: usize,
    /// The page id.
    pub lightmap: String,
    /// `[scale_u, scale_v, offset_u, offset_v]`: `uv_atlas = uv1 * scale + offset`.
    pub scale_offset: [f32; 4],
}

/// `OUT/manifest.json`, written by `kiln bake` (and served by the daemon): what was baked, where
/// each layer's file is, and its digest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The scene file the bake read.
    pub scene: String,
    /// The level's canonical content digest.
    pub scene_digest: String,
    /// One entry per atlas page.
    pub lightmaps: Vec<LightmapEntry>,
    /// Where each baked node's region is.
    pub nodes_layout: Vec<NodeLayout>,
    /// Seconds per job kind, summed over the jobs that ran (`bake_tile`: a page's tiles, which
    /// may run side by side; `bake`: their merge; `project`, ...), and `run`, `load`, `write`,
    /// `total` of the whole command.
    pub timings: std::collections::BTreeMap<String, f64>,
    /// One occlusion volume per node flagged `extras.kiln.occlusion_volume`.
    #[serde(default)]
    pub occlusion_volumes: Vec<OcclusionVolumeEntry>,
    /// The lightmap UVs Kiln generated (`[import] generate_lightmap_uvs`), which a game needs
    /// to sample the pages: `lightmap_uvs.json` (`kiln.lightmap_uvs.v1`). Absent when every
    /// baked node has UVs of its own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lightmap_uvs: Option<LayerFile>,
}

impl Manifest {
    /// Every file the manifest names, with a label for messages (`PAGE/LAYER`,
    /// `occlusion/NODE/FILE`, `lightmap_uvs`): what a baker must have stored, what a daemon
    /// pins against eviction and what `kiln bake` writes.
    pub fn files(&self) -> impl Iterator<Item = (String, &LayerFile)> {
        let pages = self
            .lightmaps
            .iter()
            .flat_map(|p| p.layers.iter().map(|(n, l)| (format!("{}/{n}", p.id), l)));
        let volumes = self.occlusion_volumes.iter().flat_map(|v| {
            v.files
                .iter()
                .map(|(n, l)| (format!("occlusion/{}/{n}", v.node), l))
        });
        let uvs = self
            .lightmap_uvs
            .iter()
            .map(|l| ("lightmap_uvs".to_owned(), l));
        pages.chain(volumes).chain(uvs)
    }
}

/// A flagged node's occlusion volume in a manifest: a low-resolution grid around the node
/// whose voxels hold the occluded cone, the unoccluded direction and the occluded fraction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OcclusionVolumeEntry {
    /// Index of the node in the scene's mesh instances.
    pub node: usize,
    /// The node's name.
    pub name: String,
    /// The files by name: `volume` (JSON header: bounds, resolution, encoding), `cone` and
    /// `unoccluded` (3D RGBA16F DDS), and their `_ktx2` twins.
    pub files: std::collections::BTreeMap<String, LayerFile>,
    /// Build stats (`resolution`, `bounds_min`, `bounds_max`, `rays_per_voxel`, ...).
    pub stats: serde_json::Map<String, serde_json::Value>,
}

/// One baked atlas page in a manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LightmapEntry {
    /// Page id; its files are in `OUT/<id>/`.
    pub id: String,
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// The page's layers by name (`sh`, `coverage`, `irradiance`, `ambient`, ...).
    pub layers: std::collections::BTreeMap<String, LayerFile>,
    /// Per-stage statistics (`covered_texels`, `invalid_texels`, `samples_mean`, ...).
    pub stats: serde_json::Map<String, serde_json::Value>,
}

/// One layer's file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayerFile {
    /// Path relative to the output folder.
    pub file: String,
    /// BLAKE3 of the file's bytes, hex.
    pub blake3: String,
    /// File size in bytes.
    pub bytes: u64,
}

/// A colour grade's published result (`GET /v1/grades/{id}`): what the daemon fitted from one
/// `*.grade.toml` file and where the LUT's files are (by digest, in the CAS).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GradeManifest {
    /// The `.grade.toml` file, relative to the project folder.
    pub grade: String,
    /// LUT entries per axis (`size`).
    pub size: u32,
    /// How the game stores the LUT (`storage`: `rgba8`, `rgb10a2` or `rgba16f`).
    pub storage: String,
    /// Weight of the fit's smoothness term (`smoothness`).
    pub smoothness: f64,
    /// The identity strip's corner in the first pair's target (`strip`), for the comparison
    /// with straight extraction.
    #[serde(default)]
    pub strip: Option<[u32; 2]>,
    /// The source and graded image pairs, in the file's order, with the fit's error on each.
    pub pairs: Vec<GradePair>,
    /// The files by name: `cube` (Adobe Cube 1.0), `strip` (PNG), `dds` and `ktx2` (3D
    /// textures in the storage format), `report` (JSON).
    pub files: std::collections::BTreeMap<String, LayerFile>,
    /// The pipeline's key of the `grade` job that fitted it (BLAKE3, hex).
    pub job_key: String,
}

/// One source and graded pair of a [`GradeManifest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GradePair {
    /// The source screenshot, relative to the project folder.
    pub source: String,
    /// The graded image, relative to the project folder.
    pub target: String,
    /// The fitted LUT's error on this pair through the runtime model (`mean_codes`,
    /// `max_codes`, `off_by_more_than_one`, `mean_de2000`, ...).
    pub fit: serde_json::Map<String, serde_json::Value>,
    /// The same for straight extraction from the strip, when `strip` is given.
    #[serde(default)]
    pub extraction: Option<serde_json::Map<String, serde_json::Value>>,
}

/// One job of a planned graph, as stored in the CAS for `kiln job run KEY` (and the build
/// farm's workers): everything its key is made of, so that a fresh process runs it from the
/// store alone and checks the key before it does. JSON, for example:
///
/// ```json
/// {"format": "kiln.job", "version": 1, "key": "9f…", "kind": "raster", "kind_version": 1,
///  "label": "cornell/lm0", "params": {"page": {"u64": 0}},
///  "inputs": [{"name": "scene", "digest": "3a…"}, {"name": "layout", "digest": "c1…"}],
///  "outputs": []}
/// ```
///
/// `params` is `pipeline::Params`' JSON form (a map of typed values: `{"u64": 3}`,
/// `{"f64": "0.5"}`, `{"str": "…"}`); `inputs` are in the job's own order, each a blob digest
/// (BLAKE3, hex); `outputs` are the names the job declares beyond its kind's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobDescription {
    /// Always `"kiln.job"`.
    pub format: String,
    /// This encoding's version (1).
    pub version: u32,
    /// The job's key (hex).
    pub key: String,
    /// The job kind (`import`, `raster`, `bake_tile`, ...).
    pub kind: String,
    /// The kind's version when the job was planned.
    pub kind_version: u32,
    /// A label for people.
    pub label: String,
    /// The parameters.
    pub params: serde_json::Value,
    /// The inputs, by digest, in the job's order.
    pub inputs: Vec<JobInput>,
    /// Declared outputs beyond the kind's own.
    pub outputs: Vec<String>,
}

/// One input of a [`JobDescription`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct JobInput {
    /// The input's name (a level file's path relative to the level's folder, for an import).
    pub name: String,
    /// BLAKE3 of the blob (hex).
    pub digest: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `files` names every file of a manifest once: page layers, occlusion volume files and the
    /// generated lightmap UVs (what the daemon pins: a file left out could be evicted while
    /// served), and a manifest without UVs has no `lightmap_uvs` key in its JSON.
    #[test]
    fn files_lists_every_file_once() {
        let file = |name: &str| LayerFile {
            file: name.into(),
            blake3: name.into(),
            bytes: 1,
        };
        let mut m = Manifest {
            scene: "s".into(),
            scene_digest: "d".into(),
            lightmaps: vec![LightmapEntry {
                id: "p0".into(),
                width: 1,
                height: 1,
                layers: [("sh".to_owned(), file("p0/sh.exr"))].into(),
                stats: Default::default(),
            }],
            nodes_layout: vec![],
            timings: Default::default(),
            occlusion_volumes: vec![OcclusionVolumeEntry {
                node: 3,
                name: "n".into(),
                files: [("cone".to_owned(), file("occlusion/3-n/cone.dds"))].into(),
                stats: Default::default(),
            }],
            lightmap_uvs: None,
        };
        let json = serde_json::to_value(&m).unwrap();
        assert!(json.get("lightmap_uvs").is_none());
        m.lightmap_uvs = Some(file("lightmap_uvs.json"));
        let names: Vec<(String, String)> = m.files().map(|(n, f)| (n, f.file.clone())).collect();
        assert_eq!(
            names,
            [
                ("p0/sh", "p0/sh.exr"),
                ("occlusion/3/cone", "occlusion/3-n/cone.dds"),
                ("lightmap_uvs", "lightmap_uvs.json"),
            ]
            .map(|(a, b)| (a.to_owned(), b.to_owned()))
        );
        let back: Manifest = serde_json::from_value(serde_json::to_value(&m).unwrap()).unwrap();
        assert_eq!(back, m);
    }
}
