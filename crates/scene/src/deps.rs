//! The files a level reads, found cheaply: the level, its sidecar, and the external buffers and
//! images its URIs name, from the JSON alone (no buffer is loaded, nothing is decoded; of a
//! `.glb` only the header and JSON chunk are read). A watcher calls this on every change, so it
//! must stay cheap; [`crate::Scene::files`] is the exact list after an import. URIs resolve
//! under the same confinement rule as the import ([`crate::files`]), so a URI the import would
//! refuse is an error here too, before anything is hashed.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{Error, ErrorKind};
use crate::files::FileAccess;

/// [`dependencies_with`] confined to the level's own folder tree.
pub fn dependencies(path: &Path) -> Result<Vec<PathBuf>, Error> {
    dependencies_with(path, &FileAccess::level_folder(path)?)
}

/// The level file itself, its sidecar (listed even when absent, so that creating it counts as a
/// change), and every relative file URI of `buffers` and `images`, sorted, without duplicates.
/// `data:` URIs are inside the file; URIs with a scheme are not local files and are left out.
/// A URI outside `access`'s root is an [`ErrorKind::Outside`] error naming the URI.
pub fn dependencies_with(path: &Path, access: &FileAccess) -> Result<Vec<PathBuf>, Error> {
    let json = read_json(path, access)?;
    let value: serde_json::Value = serde_json::from_slice(&json)
        .map_err(|e| Error::new(ErrorKind::Malformed, path, format!("invalid JSON: {e}")))?;
    let mut files = vec![path.to_path_buf(), crate::settings::sidecar_path(path)];
    for array in ["buffers", "images"] {
        let Some(items) = value.get(array).and_then(|v| v.as_array()) else {
            continue;
        };
        for (i, item) in items.iter().enumerate() {
            let Some(uri) = item.get("uri").and_then(|u| u.as_str()) else {
                continue;
            };
            if uri.starts_with("data:") || uri.contains("://") {
                continue;
            }
            if let Ok(decoded) = percent_encoding::percent_decode_str(uri).decode_utf8() {
                let file = access
                    .resolve(path, decoded.as_ref(), &format!("URI {uri:?}"))
                    .map_err(|e| e.at(format!("/{array}/{i}/uri")))?;
                files.push(file);
            }
        }
    }
    files.sort();
    files.dedup();
    Ok(files)
}

/// The glTF JSON of the level: the whole `.gltf`, or the first chunk of a `.glb` (header
/// checked first, nothing past the JSON chunk read).
fn read_json(path: &Path, access: &FileAccess) -> Result<Vec<u8>, Error> {
    let (file, len) = access.open(path, path, "the level file", true)?;
    let io = |e: std::io::Error| Error::new(ErrorKind::Io, path, format!("cannot read file: {e}"));
    let mut file = file.take(len);
    let mut head = [0u8; 20];
    let got = read_up_to(&mut file, &mut head).map_err(io)?;
    if got < 4 || &head[..4] != b"glTF" {
        let mut bytes = head[..got].to_vec();
        file.read_to_end(&mut bytes).map_err(io)?;
        return Ok(bytes);
    }
    let malformed = |m: String| {
        Error::new(
            ErrorKind::Malformed,
            path,
            format!("invalid GLB container: {m}"),
        )
    };
    if got < 20 {
        return Err(malformed(format!(
            "the file has {got} bytes; a GLB with a JSON chunk needs at least 20"
        )));
    }
    let json_len = u64::from(u32::from_le_bytes([head[12], head[13], head[14], head[15]]));
    if &head[16..20] != b"JSON" {
        return Err(malformed("the first chunk is not JSON".into()));
    }
    if 20 + json_len > len {
        return Err(malformed(format!(
            "the JSON chunk declares {json_len} bytes but the file has {len}: it is truncated"
        )));
    }
    let mut json = Vec::with_capacity(json_len as usize);
    file.take(json_len).read_to_end(&mut json).map_err(io)?;
    Ok(json)
}

/// Fills `buf` as far as the reader allows; returns the bytes read.
fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}
