//! Checks a careful importer makes on every object of the file, used by the bake or not.
//!
//! The import itself fails on broken data that the bake would use (a missing buffer behind a
//! mesh, an accessor past its view). This pass runs after it, over the whole document, and
//! reports what is wrong with the rest as [`crate::Warning`]s: subject = the JSON pointer,
//! message = what is wrong and what Kiln did (nothing: the object is not used). It follows the
//! glTF 2.0 spec's "MUST" rules that concern data, not the whole Khronos validator.
//!
//! Why warnings and not errors? An artist's file with an unused broken buffer still bakes
//! correctly; the warning tells them what to clean up.

use std::collections::BTreeMap;

use serde_json::Value;

use crate::context::{Context, SUPPORTED_EXTENSIONS};

mod accessors;
mod buffers;
mod extensions;
mod images;
mod meshes;
mod nodes;
#[cfg(test)]
mod tests;

use accessors::accessors;
use buffers::{buffer_views, buffers};
use extensions::walk;
use images::images;
use meshes::{meshes, primitives};
use nodes::{cameras, lights, nodes};

/// Runs every check, appending warnings to `cx.warnings`.
pub(crate) fn check(cx: &mut Context<'_>, value: &Value) {
    let used: Vec<&str> = value
        .get("extensionsUsed")
        .and_then(Value::as_array)
        .map(|a| a.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    for key in ["extensionsUsed", "extensionsRequired"] {
        let list = array(value, key);
        for (i, e) in list.iter().enumerate() {
            if list[..i].contains(e) {
                cx.warnings
                    .push(format!("/{key}/{i}"), format!("{e} is listed twice"));
            }
        }
    }
    let mut ext_seen = BTreeMap::<String, (usize, String)>::new();
    walk(value, &mut Vec::new(), &used, &mut ext_seen, cx);
    for (name, (n, first)) in &ext_seen {
        if !SUPPORTED_EXTENSIONS.contains(&name.as_str()) {
            cx.warnings.push(
                first,
                format!("extension {name} ({n} object(s)) is ignored by Kiln: the bake uses the core glTF data"),
            );
        }
    }
    buffers(cx, value);
    buffer_views(cx, value);
    accessors(cx, value);
    primitives(cx, value);
    meshes(cx, value, &used);
    images(cx, value, &used);
    cameras(cx, value);
    nodes(cx, value);
    lights(cx, value);
    if let Some(mats) = value.get("materials").and_then(Value::as_array) {
        for (i, m) in mats.iter().enumerate() {
            let p = "/extensions/KHR_materials_emissive_strength/emissiveStrength";
            if let Some(s) = m.pointer(p).and_then(Value::as_f64).filter(|s| *s < 0.0) {
                cx.warnings.push(
                    format!("/materials/{i}{p}"),
                    format!("emissiveStrength {s} is negative: the emission is clamped to 0"),
                );
            }
        }
    }
}

/// The media type of a `data:` URI's payload, or why its header is malformed
/// (RFC 2397: `data:[<mediatype>][;<parameter>]*[;base64],<data>`).
pub(super) fn data_uri_mime(rest: &str) -> Result<&str, String> {
    let header = rest
        .split_once(',')
        .map(|(h, _)| h)
        .ok_or("data URI has no ','")?;
    let mut parts = header.split(';');
    let mime = parts.next().unwrap_or_default();
    if parts.any(str::is_empty) {
        return Err(format!("data URI header {header:?} has an empty parameter"));
    }
    Ok(mime)
}

pub(super) fn array<'v>(value: &'v Value, key: &str) -> &'v [Value] {
    value
        .get(key)
        .and_then(Value::as_array)
        .map_or(&[], Vec::as_slice)
}

pub(super) fn uint(v: &Value, key: &str) -> Option<u64> {
    v.get(key).and_then(Value::as_f64).map(|f| f as u64)
}
