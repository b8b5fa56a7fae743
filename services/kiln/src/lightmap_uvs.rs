//! `OUT/lightmap_uvs.json`: the lightmap UVs Kiln generated, written beside the manifest.
//!
//! A game cannot sample a lightmap without the UVs it was baked with: where a node's mesh had no
//! `TEXCOORD_1` (or `[import] generate_lightmap_uvs = "always"`), those UVs are Kiln's. This file
//! holds them per node in the glTF's own numbering (primitive, `xref` to the glTF vertices, a
//! re-indexed triangle list, one UV per new vertex); the format is [`scene::unwrap`]'s module
//! doc. UVs are in `[0, 1]` of the node's region: the atlas coordinate is
//! `uv * scale + offset` with the node's `scale_offset` from the manifest's `nodes_layout`.
//! Nothing is written when no node has generated UVs.

use std::path::{Path, PathBuf};

use anyhow::Context as _;

/// The file's name in `OUT/`.
pub const FILE_NAME: &str = "lightmap_uvs.json";

/// Writes `out/lightmap_uvs.json` (by temp file and rename) when some node of `scene` has
/// generated lightmap UVs, and returns its path; returns `None` and writes nothing otherwise
/// (a stale file from an earlier bake is removed, so the folder never holds UVs the manifest
/// was not baked with).
pub fn write(scene: &scene::Scene, out: &Path) -> anyhow::Result<Option<PathBuf>> {
    let path = out.join(FILE_NAME);
    let uvs = scene::unwrap::generated_uvs(scene);
    if uvs.nodes.is_empty() {
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(e).with_context(|| format!("cannot remove {}", path.display()));
            }
            _ => return Ok(None),
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    formats::write_atomic(&path, &serde_json::to_vec(&uvs)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(Some(path))
}
