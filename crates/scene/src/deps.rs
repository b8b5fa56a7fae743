//! The files a level reads, found cheaply: the level, its sidecar, and the external buffers and
//! images its URIs name, from the JSON alone (no buffer is loaded, nothing is decoded). A
//! watcher calls this on every change, so it must stay cheap; [`crate::Scene::files`] is the
//! exact list after an import.

use std::path::{Path, PathBuf};

use crate::error::{Error, ErrorKind, Warnings};

/// The level file itself, its sidecar (listed even when absent, so that creating it counts as a
/// change), and every relative file URI of `buffers` and `images`, sorted, without duplicates.
/// `data:` URIs are inside the file; URIs with a scheme are not local files and are left out.
pub fn dependencies(path: &Path) -> Result<Vec<PathBuf>, Error> {
    let bytes = std::fs::read(path)
        .map_err(|e| Error::new(ErrorKind::Io, path, format!("cannot read file: {e}")))?;
    let json: &[u8] = if bytes.starts_with(b"glTF") {
        crate::container::split_glb(&bytes, path, &mut Warnings::default())?.json
    } else {
        &bytes
    };
    let value: serde_json::Value = serde_json::from_slice(json)
        .map_err(|e| Error::new(ErrorKind::Malformed, path, format!("invalid JSON: {e}")))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut files = vec![path.to_path_buf(), crate::settings::sidecar_path(path)];
    for array in ["buffers", "images"] {
        let Some(items) = value.get(array).and_then(|v| v.as_array()) else {
            continue;
        };
        for uri in items.iter().filter_map(|i| i.get("uri")?.as_str()) {
            if uri.starts_with("data:") || uri.contains("://") {
                continue;
            }
            if let Ok(decoded) = percent_encoding::percent_decode_str(uri).decode_utf8() {
                files.push(dir.join(decoded.as_ref()));
            }
        }
    }
    files.sort();
    files.dedup();
    Ok(files)
}
