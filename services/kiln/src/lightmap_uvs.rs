//! `OUT/lightmap_uvs.json`: the lightmap UVs Kiln generated, written beside the manifest.
//!
//! A game cannot sample a lightmap without the UVs it was baked with: where a node's mesh had no
//! `TEXCOORD_1` (or `[import] generate_lightmap_uvs = "always"`), those UVs are Kiln's. This file
//! holds them per node in the glTF's own numbering (primitive, `xref` to the glTF vertices, a
//! re-indexed triangle list, one UV per new vertex); the format is [`scene::unwrap`]'s module
//! doc. UVs are in `[0, 1]` of the node's region: the atlas coordinate is
//! `uv * scale + offset` with the node's `scale_offset` from the manifest's `nodes_layout`.
//! The file is in the manifest (`lightmap_uvs`, by digest, so the daemon serves it too) only
//! when some node has generated UVs.

use std::path::Path;

use anyhow::Context as _;

/// The file's name in `OUT/` (the manifest's `lightmap_uvs`).
pub const FILE_NAME: &str = "lightmap_uvs.json";

/// The file's bytes when some node of `scene` has generated lightmap UVs.
pub fn to_bytes(scene: &scene::Scene) -> anyhow::Result<Option<Vec<u8>>> {
    let uvs = scene::unwrap::generated_uvs(scene);
    if uvs.nodes.is_empty() {
        return Ok(None);
    }
    Ok(Some(serde_json::to_vec(&uvs)?))
}

/// Removes `out/lightmap_uvs.json` left by an earlier bake, for a manifest that names none:
/// the folder never holds UVs the manifest was not baked with.
pub fn remove_stale(out: &Path) -> anyhow::Result<()> {
    let path = out.join(FILE_NAME);
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(e).with_context(|| format!("cannot remove {}", path.display()))
        }
        _ => Ok(()),
    }
}
