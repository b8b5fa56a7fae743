//! The JSON walk: empty arrays anywhere, and extension objects (declared in `extensionsUsed`,
//! placed on an object kind the extension extends).

use std::collections::BTreeMap;

use serde_json::Value;

use crate::context::Context;

/// The kind of glTF object at `path` (segments of its JSON pointer), for extension placement.
pub(super) fn kind(path: &[String]) -> String {
    let singular = |c: &str| -> String {
        match c {
            "meshes" => "mesh".into(),
            "accessors" | "animations" | "buffers" | "bufferViews" | "cameras" | "channels"
            | "images" | "lights" | "materials" | "nodes" | "primitives" | "samplers"
            | "scenes" | "skins" | "textures" | "variants" => c[..c.len() - 1].into(),
            other => other.into(),
        }
    };
    match path {
        [] => "root".into(),
        [.., coll, last] if last.parse::<usize>().is_ok() => singular(coll),
        [.., last] if last.ends_with("Texture") => "textureInfo".into(),
        [.., last] => last.clone(),
    }
}

/// The object kinds each known extension may extend (the extensions' JSON schemas); `None` for an
/// extension Kiln does not know.
pub(super) fn allowed_kinds(ext: &str) -> Option<&'static [&'static str]> {
    Some(match ext {
        "KHR_lights_punctual" => &["root", "node"],
        "KHR_materials_variants" => &["root", "primitive"],
        e if e.starts_with("KHR_materials_") => &["material"],
        "KHR_texture_transform" => &["textureInfo"],
        "EXT_texture_webp" | "KHR_texture_basisu" | "EXT_texture_avif" | "MSFT_texture_dds" => {
            &["texture"]
        }
        "KHR_node_visibility" | "EXT_mesh_gpu_instancing" => &["node"],
        "KHR_animation_pointer" => &["target"],
        "KHR_draco_mesh_compression" => &["primitive"],
        // KHR_mesh_quantization only relaxes accessor types; it has no extension object.
        "KHR_mesh_quantization" => &[],
        _ => return None,
    })
}

/// Walks the JSON: empty arrays (glTF's schema gives every array `minItems: 1`) and extension
/// objects (an object, declared in `extensionsUsed`, on an object kind the extension extends).
pub(super) fn walk(
    v: &Value,
    path: &mut Vec<String>,
    used: &[&str],
    seen: &mut BTreeMap<String, (usize, String)>,
    cx: &mut Context<'_>,
) {
    let pointer = |path: &[String]| format!("/{}", path.join("/"));
    match v {
        Value::Array(a) => {
            if a.is_empty() {
                cx.warnings.push(
                    pointer(path),
                    "empty array: glTF requires at least one element (omit the property instead); ignored",
                );
            }
            for (i, x) in a.iter().enumerate() {
                path.push(i.to_string());
                walk(x, path, used, seen, cx);
                path.pop();
            }
        }
        Value::Object(o) => {
            for (k, x) in o {
                if k == "extras" {
                    continue;
                }
                if k == "extensions" {
                    extensions(x, path, used, seen, cx);
                }
                path.push(k.clone());
                walk(x, path, used, seen, cx);
                path.pop();
            }
        }
        _ => {}
    }
}

pub(super) fn extensions(
    x: &Value,
    path: &[String],
    used: &[&str],
    seen: &mut BTreeMap<String, (usize, String)>,
    cx: &mut Context<'_>,
) {
    let here = format!("/{}", path.join("/"));
    let base = if path.is_empty() {
        String::new()
    } else {
        here.clone()
    };
    let Some(map) = x.as_object() else {
        cx.warnings.push(
            format!("{base}/extensions"),
            "extensions must be an object: ignored",
        );
        return;
    };
    let k = kind(path);
    for (name, ext) in map {
        let p = format!("{base}/extensions/{name}");
        let entry = seen.entry(name.clone()).or_insert((0, p.clone()));
        entry.0 += 1;
        if !ext.is_object() {
            cx.warnings
                .push(&p, "an extension's value must be a JSON object: ignored");
        }
        if !used.contains(&name.as_str()) {
            cx.warnings.push(
                &p,
                format!("extension {name} is not declared in extensionsUsed"),
            );
        }
        if let Some(kinds) = allowed_kinds(name)
            && !kinds.contains(&k.as_str())
        {
            cx.warnings.push(
                &p,
                format!("extension {name} does not apply to a {k} object: ignored"),
            );
        }
    }
}
