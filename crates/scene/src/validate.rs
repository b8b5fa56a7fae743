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

use crate::accessor::{accessor_known, component_size, element_layout};
use crate::image::{check_encoded, image_bytes};
use crate::import::{Context, SUPPORTED_EXTENSIONS};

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

/// The kind of glTF object at `path` (segments of its JSON pointer), for extension placement.
fn kind(path: &[String]) -> String {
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
fn allowed_kinds(ext: &str) -> Option<&'static [&'static str]> {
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
fn walk(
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

fn extensions(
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

/// The media type of a `data:` URI's payload, or why its header is malformed
/// (RFC 2397: `data:[<mediatype>][;<parameter>]*[;base64],<data>`).
fn data_uri_mime(rest: &str) -> Result<&str, String> {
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

fn array<'v>(value: &'v Value, key: &str) -> &'v [Value] {
    value
        .get(key)
        .and_then(Value::as_array)
        .map_or(&[], Vec::as_slice)
}

fn uint(v: &Value, key: &str) -> Option<u64> {
    v.get(key).and_then(Value::as_f64).map(|f| f as u64)
}

/// Every buffer loads, has `byteLength >= 1` and as many bytes as it declares.
fn buffers(cx: &mut Context<'_>, value: &Value) {
    for (i, b) in array(value, "buffers").iter().enumerate() {
        let p = format!("/buffers/{i}");
        let Some(declared) = uint(b, "byteLength") else {
            cx.warnings.push(&p, "buffer has no byteLength");
            continue;
        };
        if declared == 0 {
            cx.warnings
                .push(&p, "byteLength is 0; a buffer holds at least one byte");
        }
        if let Some(uri) = b.get("uri").and_then(Value::as_str)
            && let Some(rest) = uri.strip_prefix("data:")
        {
            let mime = data_uri_mime(rest).unwrap_or_else(|m| {
                cx.warnings.push(format!("{p}/uri"), m);
                "application/octet-stream"
            });
            if !matches!(mime, "application/octet-stream" | "application/gltf-buffer") {
                cx.warnings.push(
                        format!("{p}/uri"),
                        format!("data URI type {mime:?} is not application/octet-stream or application/gltf-buffer"),
                    );
            }
        }
        let loaded = cx.buffers[i].is_some();
        match cx.buffer(i) {
            Ok(data) => {
                let len = data.len() as u64;
                let glb = b.get("uri").is_none();
                // The BIN chunk may pad the buffer with up to 3 bytes.
                if (glb && len > declared + 3) || (!glb && len != declared) {
                    cx.warnings.push(
                        &p,
                        format!("byteLength is {declared} but the data has {len} bytes"),
                    );
                }
            }
            Err(e) if !loaded => cx.warnings.push(
                &p,
                format!("{}; nothing Kiln bakes reads from this buffer", e.message()),
            ),
            Err(_) => {}
        }
    }
}

/// Every buffer view fits in its buffer and has a legal `byteStride`.
fn buffer_views(cx: &mut Context<'_>, value: &Value) {
    let buffers = array(value, "buffers");
    for (i, v) in array(value, "bufferViews").iter().enumerate() {
        let p = format!("/bufferViews/{i}");
        let (offset, length) = (uint(v, "byteOffset").unwrap_or(0), uint(v, "byteLength"));
        if length == Some(0) {
            cx.warnings
                .push(&p, "byteLength is 0; a buffer view holds at least one byte");
        }
        let buffer_len = uint(v, "buffer")
            .and_then(|b| buffers.get(b as usize))
            .and_then(|b| uint(b, "byteLength"));
        if let (Some(l), Some(bl)) = (length, buffer_len)
            && offset + l > bl
        {
            cx.warnings.push(
                &p,
                format!("{l} bytes at offset {offset} reach past the buffer's {bl} bytes"),
            );
        }
        if let Some(stride) = uint(v, "byteStride") {
            if stride % 4 != 0 || !(4..=252).contains(&stride) {
                cx.warnings.push(
                    format!("{p}/byteStride"),
                    format!("byteStride {stride} is not a multiple of 4 in 4..=252"),
                );
            }
            if length.is_some_and(|l| stride > l) {
                cx.warnings.push(
                    format!("{p}/byteStride"),
                    format!("byteStride {stride} is larger than the view's byteLength"),
                );
            }
            if uint(v, "target") == Some(34963) {
                cx.warnings.push(
                    format!("{p}/byteStride"),
                    "an index buffer view (target 34963) must not have a byteStride",
                );
            }
        }
    }
}

/// Accessor layout (alignment, stride, fit), sparse counts, float values and `min`/`max`.
fn accessors(cx: &mut Context<'_>, value: &Value) {
    let views = array(value, "bufferViews");
    let doc = cx.doc;
    for acc in doc.accessors() {
        let i = acc.index();
        let p = format!("/accessors/{i}");
        if !accessor_known(doc, i) {
            cx.warnings.push(
                &p,
                "unknown type or componentType: the accessor cannot be read",
            );
            continue;
        }
        let cs = component_size(acc.data_type());
        let (layout, elem) = element_layout(acc.dimensions(), cs);
        let mut readable = true;
        let json = &value["accessors"][i];
        if acc.view().is_none() && json.get("byteOffset").is_some() {
            cx.warnings.push(
                format!("{p}/byteOffset"),
                "byteOffset is set but there is no bufferView",
            );
        }
        if acc.normalized()
            && matches!(
                acc.data_type(),
                gltf::accessor::DataType::F32 | gltf::accessor::DataType::U32
            )
        {
            cx.warnings.push(
                format!("{p}/normalized"),
                "only 8- and 16-bit integer accessors can be normalized; read as not normalized",
            );
        }
        if let Some(view) = acc.view() {
            let vj = &views[view.index()];
            let offset = acc.offset();
            if offset % cs != 0 || (view.offset() + offset) % cs != 0 {
                cx.warnings.push(&p, format!("byteOffset {offset} (plus the view's {}) is not a multiple of the component size {cs}", view.offset()));
            }
            let stride = uint(vj, "byteStride").map_or(elem, |s| s as usize);
            if stride < elem {
                cx.warnings.push(
                    &p,
                    format!(
                        "the view's byteStride {stride} is smaller than the element size {elem}"
                    ),
                );
                readable = false;
            }
            let count = acc.count();
            // The last element ends after its last component (no column padding after it).
            let extent = layout.last().map_or(0, |l| l + cs);
            let need = count.checked_sub(1).map_or(0, |c| {
                c.saturating_mul(stride).saturating_add(offset + extent)
            });
            if need > view.length() {
                cx.warnings.push(
                    &p,
                    format!(
                        "{count} elements need {need} bytes but the view has {}",
                        view.length()
                    ),
                );
                readable = false;
            }
        }
        if let Some(sparse) = acc.sparse() {
            if sparse.count() > acc.count() {
                cx.warnings.push(
                    format!("{p}/sparse/count"),
                    format!(
                        "sparse count {} is larger than count {}",
                        sparse.count(),
                        acc.count()
                    ),
                );
                readable = false;
            }
            for (what, view) in [
                ("indices", sparse.indices().view()),
                ("values", sparse.values().view()),
            ] {
                if views[view.index()].get("byteStride").is_some() {
                    cx.warnings.push(
                        format!("{p}/sparse/{what}"),
                        "a sparse accessor's buffer view must not have a byteStride",
                    );
                }
            }
        }
        // An accessor without bufferView or sparse is zeros by definition; its min/max are
        // not checked (the Khronos validator does not either).
        if !readable || (acc.view().is_none() && acc.sparse().is_none()) {
            continue;
        }
        let Ok(data) = cx.read_raw(&acc) else {
            continue;
        };
        let n = layout.len();
        if data.iter().any(|x| !x.is_finite()) {
            cx.warnings
                .push(&p, "the data holds NaN or infinite floats");
            continue;
        }
        for (key, pick) in [("min", f64::min as fn(f64, f64) -> f64), ("max", f64::max)] {
            let Some(declared) = json.get(key).and_then(Value::as_array) else {
                continue;
            };
            if declared.len() != n {
                cx.warnings.push(
                    format!("{p}/{key}"),
                    format!(
                        "{key} has {} entries; the type has {n} components",
                        declared.len()
                    ),
                );
                continue;
            }
            if data.is_empty() {
                continue;
            }
            for (c, d) in declared.iter().enumerate() {
                let actual = data.iter().skip(c).step_by(n).copied().fold(data[c], pick);
                let d = d.as_f64().unwrap_or(f64::NAN);
                // Float data is compared in f32, the precision it is stored in.
                let same = if acc.data_type() == gltf::accessor::DataType::F32 {
                    d as f32 == actual as f32
                } else {
                    d == actual
                };
                if !same {
                    cx.warnings.push(
                        format!("{p}/{key}/{c}"),
                        format!("declared {key} {d} does not match the data's {key} {actual}"),
                    );
                }
            }
        }
    }
}

/// Buffer view targets match their use, and shared vertex views have a byteStride.
fn primitives(cx: &mut Context<'_>, value: &Value) {
    let accessors = array(value, "accessors");
    let views = array(value, "bufferViews");
    let view_of = |a: u64| {
        accessors
            .get(a as usize)
            .and_then(|a| uint(a, "bufferView"))
    };
    let mut vertex_views = BTreeMap::<u64, std::collections::BTreeSet<u64>>::new();
    for (m, mesh) in array(value, "meshes").iter().enumerate() {
        for (k, prim) in array(mesh, "primitives").iter().enumerate() {
            let pp = format!("/meshes/{m}/primitives/{k}");
            if let Some(v) = uint(prim, "indices").and_then(view_of)
                && views
                    .get(v as usize)
                    .and_then(|v| uint(v, "target"))
                    .is_some_and(|t| t != 34963)
            {
                cx.warnings.push(
                        format!("{pp}/indices"),
                        format!("indices use /bufferViews/{v}, whose target is not ELEMENT_ARRAY_BUFFER (34963)"),
                    );
            }
            let attrs = prim.get("attributes").and_then(Value::as_object);
            for (name, a) in attrs.into_iter().flatten() {
                let Some(a) = a.as_u64() else { continue };
                let Some(v) = view_of(a) else { continue };
                vertex_views.entry(v).or_default().insert(a);
                if views
                    .get(v as usize)
                    .and_then(|v| uint(v, "target"))
                    .is_some_and(|t| t != 34962)
                {
                    cx.warnings.push(
                        format!("{pp}/attributes/{name}"),
                        format!("the attribute uses /bufferViews/{v}, whose target is not ARRAY_BUFFER (34962)"),
                    );
                }
            }
        }
    }
    for (v, accs) in vertex_views {
        let stride = views.get(v as usize).and_then(|x| x.get("byteStride"));
        if accs.len() > 1 && stride.is_none() {
            cx.warnings.push(
                format!("/bufferViews/{v}"),
                format!(
                    "{} vertex attribute accessors share this view, so it must define byteStride",
                    accs.len()
                ),
            );
        }
    }
}

/// Mesh primitives: attribute formats and counts, indices, morph targets, texture coordinates
/// the materials need, and the data rules for indices, colours and normals.
fn meshes(cx: &mut Context<'_>, value: &Value, used: &[&str]) {
    use gltf::accessor::{DataType, Dimensions};
    let doc = cx.doc;
    let required = array(value, "extensionsRequired");
    let quantization_required = required.iter().any(|e| e == "KHR_mesh_quantization");
    let mut quantized_at = None;
    let materials = array(value, "materials");
    for mesh in doc.meshes() {
        let mut targets_counts = Vec::new();
        for prim in mesh.primitives() {
            let pp = format!("/meshes/{}/primitives/{}", mesh.index(), prim.index());
            let attrs = &doc.as_json().meshes[mesh.index()].primitives[prim.index()].attributes;
            let mut count = None;
            let mut texcoords = 0;
            let (mut joints, mut weights) = (0, 0);
            for (sem, index) in attrs {
                let gltf::json::validation::Checked::Valid(sem) = sem else {
                    continue;
                };
                let name = sem.to_string();
                let ap = format!("{pp}/attributes/{name}");
                if !accessor_known(doc, index.value()) {
                    continue;
                }
                let Some(acc) = doc.accessors().nth(index.value()) else {
                    continue;
                };
                match *count.get_or_insert(acc.count()) {
                    c if c != acc.count() => cx.warnings.push(
                        &ap,
                        format!(
                            "{} elements, but the primitive's other attributes have {c}",
                            acc.count()
                        ),
                    ),
                    _ => {}
                }
                let t = acc.data_type();
                if t == DataType::U32 {
                    cx.warnings
                        .push(&ap, "vertex attributes cannot be unsigned int");
                }
                match sem {
                    gltf::Semantic::TexCoords(n) => texcoords = texcoords.max(n + 1),
                    gltf::Semantic::Joints(_) => joints += 1,
                    gltf::Semantic::Weights(_) => weights += 1,
                    _ => {}
                }
                let float_only = matches!(
                    sem,
                    gltf::Semantic::Positions | gltf::Semantic::Normals | gltf::Semantic::Tangents
                );
                if float_only && t != DataType::F32 {
                    quantized_at.get_or_insert(ap.clone());
                }
                let data_rule = matches!(
                    sem,
                    gltf::Semantic::Normals | gltf::Semantic::Tangents | gltf::Semantic::Colors(_)
                ) && t == DataType::F32
                    && (acc.view().is_some() || acc.sparse().is_some());
                if !data_rule {
                    continue;
                }
                let Ok(data) = cx.read_raw(&acc) else {
                    continue;
                };
                let n = data.len() / acc.count().max(1);
                match sem {
                    gltf::Semantic::Colors(_) => {
                        if data.iter().any(|c| !(0.0..=1.0).contains(c)) {
                            cx.warnings.push(&ap, "colour components outside [0, 1]");
                        }
                    }
                    _ => {
                        // Unit length within 4e-4, the Khronos validator's tolerance; tangent w = +-1.
                        let bad_len = data.chunks_exact(n.max(1)).any(|v| {
                            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                            (l - 1.0).abs() > 4e-4
                        });
                        if bad_len && n >= 3 {
                            cx.warnings.push(&ap, "vectors are not of unit length");
                        }
                        if n == 4 && data.chunks_exact(4).any(|v| v[3].abs() != 1.0) {
                            cx.warnings
                                .push(&ap, "tangent w (handedness) is not 1 or -1");
                        }
                    }
                }
            }
            if joints != weights {
                cx.warnings.push(
                    &pp,
                    format!("{joints} JOINTS_n but {weights} WEIGHTS_n attribute sets"),
                );
            }
            if let Some(pos) = prim.get(&gltf::Semantic::Positions)
                && (pos.min().is_none() || pos.max().is_none())
            {
                cx.warnings.push(
                    format!("{pp}/attributes/POSITION"),
                    "the POSITION accessor must declare min and max",
                );
            }
            let need = prim
                .material()
                .index()
                .and_then(|m| materials.get(m))
                .map_or(0, texcoords_needed);
            if need > texcoords {
                cx.warnings.push(
                    &pp,
                    format!("its material samples TEXCOORD_{} but the primitive has {texcoords} texture coordinate set(s)", need - 1),
                );
            }
            let json_prim = &doc.as_json().meshes[mesh.index()].primitives[prim.index()];
            let targets = json_prim.targets.as_deref().unwrap_or_default();
            targets_counts.push(targets.len());
            for (k, t) in targets.iter().enumerate() {
                for (name, index, base) in [
                    ("POSITION", t.positions, gltf::Semantic::Positions),
                    ("NORMAL", t.normals, gltf::Semantic::Normals),
                    ("TANGENT", t.tangents, gltf::Semantic::Tangents),
                ] {
                    let Some(acc) = index.and_then(|i| doc.accessors().nth(i.value())) else {
                        continue;
                    };
                    let tp = format!("{pp}/targets/{k}/{name}");
                    if prim.get(&base).is_none() {
                        cx.warnings.push(
                            &tp,
                            format!("the primitive has no {name} for this target to displace"),
                        );
                    }
                    if count.is_some_and(|c| c != acc.count()) {
                        cx.warnings.push(
                            &tp,
                            "the target's count differs from the primitive's attributes",
                        );
                    }
                    if name == "POSITION" && (acc.min().is_none() || acc.max().is_none()) {
                        cx.warnings
                            .push(&tp, "a POSITION target accessor must declare min and max");
                    }
                }
            }
            if let Some(idx) = prim.indices() {
                let ip = format!("{pp}/indices");
                if !accessor_known(doc, idx.index()) {
                    continue;
                }
                let t = idx.data_type();
                if idx.dimensions() != Dimensions::Scalar
                    || !matches!(t, DataType::U8 | DataType::U16 | DataType::U32)
                {
                    cx.warnings
                        .push(&ip, "indices must be unsigned byte, short or int scalars");
                    continue;
                }
                if idx.view().is_none() && idx.sparse().is_none() {
                    continue;
                }
                let restart = match t {
                    DataType::U8 => 255.0,
                    DataType::U16 => 65535.0,
                    _ => 4294967295.0,
                };
                let Ok(data) = cx.read_raw(&idx) else {
                    continue;
                };
                if data.contains(&restart) {
                    cx.warnings.push(
                        &ip,
                        format!(
                            "index {restart} is the primitive restart value, which glTF forbids"
                        ),
                    );
                }
                if let Some(n) = count
                    && let Some(bad) = data.iter().find(|&&i| i >= n as f64 && i != restart)
                {
                    cx.warnings
                        .push(&ip, format!("index {bad} is past the {n} vertices"));
                }
            }
        }
        if targets_counts.windows(2).any(|w| w[0] != w[1]) {
            cx.warnings.push(
                format!("/meshes/{}", mesh.index()),
                "the primitives have different numbers of morph targets",
            );
        }
        let weights = mesh.weights().map_or(0, <[f32]>::len);
        if weights > 0 && targets_counts.first().is_some_and(|&t| t != weights) {
            cx.warnings.push(
                format!("/meshes/{}/weights", mesh.index()),
                format!("{weights} weights for {} morph targets", targets_counts[0]),
            );
        }
    }
    if let Some(at) = quantized_at
        && (!used.contains(&"KHR_mesh_quantization") || !quantization_required)
    {
        cx.warnings.push(
                at,
                "a non-float POSITION, NORMAL or TANGENT needs KHR_mesh_quantization in extensionsUsed and extensionsRequired",
            );
    }
}

/// How many TEXCOORD sets the textures of material JSON `m` sample: one more than the largest
/// `texCoord` of any `*Texture` object in it, core or extension, KHR_texture_transform's override
/// included.
fn texcoords_needed(m: &Value) -> u32 {
    let mut need = 0;
    let mut stack = vec![m];
    while let Some(v) = stack.pop() {
        let Some(o) = v.as_object() else { continue };
        for (k, x) in o {
            if k.ends_with("Texture") {
                for p in ["/texCoord", "/extensions/KHR_texture_transform/texCoord"] {
                    if let Some(t) = x.pointer(p).and_then(Value::as_u64) {
                        need = need.max(t as u32 + 1);
                    }
                }
            }
            if k != "extras" {
                stack.push(x);
            }
        }
    }
    need
}

/// Images have one source, a MIME type Kiln or a declared extension knows, and decodable data.
fn images(cx: &mut Context<'_>, value: &Value, used: &[&str]) {
    let views = array(value, "bufferViews");
    let mut known = vec!["image/png", "image/jpeg"];
    for (ext, mime) in [
        ("EXT_texture_webp", "image/webp"),
        ("KHR_texture_basisu", "image/ktx2"),
        ("EXT_texture_avif", "image/avif"),
    ] {
        if used.contains(&ext) {
            known.push(mime);
        }
    }
    for (i, img) in array(value, "images").iter().enumerate() {
        let p = format!("/images/{i}");
        let (uri, view) = (
            img.get("uri").and_then(Value::as_str),
            uint(img, "bufferView"),
        );
        if uri.is_some() == view.is_some() {
            cx.warnings.push(
                &p,
                "an image has exactly one of uri and bufferView: ignored",
            );
            continue;
        }
        let mut mime = img
            .get("mimeType")
            .and_then(Value::as_str)
            .map(str::to_owned);
        if let Some(v) = view {
            if mime.is_none() {
                cx.warnings
                    .push(&p, "an image in a buffer view needs a mimeType");
            }
            if views
                .get(v as usize)
                .is_some_and(|v| v.get("byteStride").is_some())
            {
                cx.warnings
                    .push(&p, "an image's buffer view must not have a byteStride");
            }
        }
        if let Some(rest) = uri.and_then(|u| u.strip_prefix("data:")) {
            match data_uri_mime(rest) {
                Ok(m) => mime = Some(m.to_owned()),
                Err(m) => cx.warnings.push(format!("{p}/uri"), m),
            }
        }
        let mime_known = mime.as_deref().is_none_or(|m| known.contains(&m));
        if !mime_known {
            cx.warnings.push(
                &p,
                format!("MIME type {mime:?} is not one of {known:?} (declare the extension that provides it)"),
            );
        }
        if cx.decoded_images.contains(&i) {
            continue;
        }
        let is_extension_format = mime
            .as_deref()
            .is_some_and(|m| m != "image/png" && m != "image/jpeg");
        match image_bytes(cx, i) {
            Ok((bytes, _)) if !is_extension_format => {
                // A WebP (or KTX2, AVIF) image is fine where its extension is declared.
                let by_extension = sniff(&bytes).is_some_and(|m| known.contains(&m));
                if let (false, Err(m)) = (by_extension, check_encoded(&bytes)) {
                    cx.warnings.push(
                        &p,
                        format!(
                            "the image cannot be decoded ({m}); no material Kiln bakes uses it"
                        ),
                    );
                }
            }
            Ok(_) => {}
            Err(e) => cx.warnings.push(
                &p,
                format!("{}; no material Kiln bakes uses this image", e.message()),
            ),
        }
    }
}

/// The MIME type of image data in a format an extension provides, by its signature.
fn sniff(bytes: &[u8]) -> Option<&'static str> {
    if bytes.len() >= 12 && &bytes[..4] == b"RIFF" && &bytes[8..12] == b"WEBP" {
        Some("image/webp")
    } else if bytes.starts_with(b"\xABKTX 20\xBB") {
        Some("image/ktx2")
    } else if bytes.len() >= 12 && &bytes[4..12] == b"ftypavif" {
        Some("image/avif")
    } else {
        None
    }
}

/// Camera projections are well defined (glTF 2.0, 5.12-5.14).
fn cameras(cx: &mut Context<'_>, value: &Value) {
    for (i, c) in array(value, "cameras").iter().enumerate() {
        let p = format!("/cameras/{i}");
        let num = |o: &Value, k: &str| o.get(k).and_then(Value::as_f64);
        if c.get("perspective").is_some() && c.get("orthographic").is_some() {
            cx.warnings.push(
                &p,
                "a camera has one of perspective and orthographic, not both",
            );
        }
        let mut bad = Vec::new();
        if let Some(o) = c.get("perspective") {
            let (near, far) = (num(o, "znear").unwrap_or(0.0), num(o, "zfar"));
            if far.is_some_and(|f| f <= near) {
                bad.push("zfar must be greater than znear");
            }
            if near <= 0.0 {
                bad.push("znear must be positive");
            }
            if num(o, "yfov").is_none_or(|y| y <= 0.0)
                || num(o, "aspectRatio").is_some_and(|a| a <= 0.0)
            {
                bad.push("yfov and aspectRatio must be positive");
            }
        }
        if let Some(o) = c.get("orthographic") {
            let (near, far) = (
                num(o, "znear").unwrap_or(0.0),
                num(o, "zfar").unwrap_or(0.0),
            );
            if far <= near || near < 0.0 {
                bad.push("zfar must be greater than znear, and znear not negative");
            }
            if num(o, "xmag") == Some(0.0) || num(o, "ymag") == Some(0.0) {
                bad.push("xmag and ymag must not be zero");
            }
        }
        if !bad.is_empty() {
            cx.warnings
                .push(&p, format!("{}; Kiln does not use cameras", bad.join("; ")));
        }
    }
}

/// The node graph is a forest: one parent at most, no cycles, scenes list root nodes only.
fn nodes(cx: &mut Context<'_>, value: &Value) {
    let nodes = array(value, "nodes");
    let mut parents = vec![0usize; nodes.len()];
    for n in nodes {
        for c in array(n, "children").iter().filter_map(Value::as_u64) {
            if let Some(p) = parents.get_mut(c as usize) {
                *p += 1;
            }
        }
    }
    for (i, &p) in parents.iter().enumerate() {
        if p > 1 {
            cx.warnings.push(
                format!("/nodes/{i}"),
                format!("the node has {p} parents; glTF nodes form a tree (one parent at most)"),
            );
        }
    }
    // Nodes not reachable from a parentless node lie on, or under, a cycle.
    let mut reached = vec![false; nodes.len()];
    let mut stack: Vec<usize> = (0..nodes.len()).filter(|&i| parents[i] == 0).collect();
    while let Some(i) = stack.pop() {
        if std::mem::replace(&mut reached[i], true) {
            continue;
        }
        stack.extend(
            array(&nodes[i], "children")
                .iter()
                .filter_map(Value::as_u64)
                .map(|c| c as usize)
                .filter(|&c| c < nodes.len()),
        );
    }
    if let Some(i) = reached.iter().position(|r| !r) {
        cx.warnings.push(
            format!("/nodes/{i}"),
            "the node is part of (or below) a cycle of children",
        );
    }
    for (s, scene) in array(value, "scenes").iter().enumerate() {
        for (k, n) in array(scene, "nodes").iter().enumerate() {
            if n.as_u64()
                .and_then(|n| parents.get(n as usize))
                .is_some_and(|&p| p > 0)
            {
                cx.warnings.push(
                    format!("/scenes/{s}/nodes/{k}"),
                    "a scene lists a node that is another node's child; it must list root nodes",
                );
            }
        }
    }
}

/// KHR_lights_punctual: known types, `0 <= innerConeAngle < outerConeAngle <= pi/2`.
fn lights(cx: &mut Context<'_>, value: &Value) {
    let Some(lights) = value
        .pointer("/extensions/KHR_lights_punctual/lights")
        .and_then(Value::as_array)
    else {
        return;
    };
    for (i, l) in lights.iter().enumerate() {
        let p = format!("/extensions/KHR_lights_punctual/lights/{i}");
        match l.get("type").and_then(Value::as_str) {
            Some("directional" | "point") => {}
            Some("spot") => {
                let inner = l
                    .pointer("/spot/innerConeAngle")
                    .and_then(Value::as_f64)
                    .unwrap_or(0.0);
                let outer = l
                    .pointer("/spot/outerConeAngle")
                    .and_then(Value::as_f64)
                    .unwrap_or(std::f64::consts::FRAC_PI_4);
                if !(0.0 <= inner && inner < outer && outer <= std::f64::consts::FRAC_PI_2) {
                    cx.warnings.push(
                        format!("{p}/spot"),
                        format!("cone angles inner {inner}, outer {outer} break 0 <= inner < outer <= pi/2; a baked light clamps them"),
                    );
                }
            }
            other => cx.warnings.push(
                format!("{p}/type"),
                format!(
                    "light type {} is unknown: the light is ignored",
                    other.map_or("(missing)".to_owned(), |t| format!("{t:?}"))
                ),
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use base64::Engine as _;

    use crate::{ErrorKind, LevelSettings};

    fn b64(bytes: &[u8]) -> String {
        base64::engine::general_purpose::STANDARD.encode(bytes)
    }

    fn floats(v: &[f32]) -> String {
        let bytes: Vec<u8> = v.iter().flat_map(|f| f.to_le_bytes()).collect();
        format!("data:application/octet-stream;base64,{}", b64(&bytes))
    }

    /// Imports `body` (the members of a glTF root after `asset`) and returns its warnings.
    fn warnings(body: &str) -> Vec<String> {
        let json = format!(r#"{{"asset":{{"version":"2.0"}}{body}}}"#);
        match crate::import_bytes(
            json.as_bytes(),
            Path::new("t.gltf"),
            LevelSettings::default(),
        ) {
            Ok(s) => s.warnings.iter().map(ToString::to_string).collect(),
            Err(e) => panic!("{e}"),
        }
    }

    /// Whether a warning about `pointer` contains `text`.
    fn has(w: &[String], pointer: &str, text: &str) -> bool {
        w.iter()
            .any(|w| w.starts_with(&format!("{pointer}: ")) && w.contains(text))
    }

    #[test]
    fn empty_arrays_are_reported_at_their_pointer() {
        let w = warnings(r#","nodes":[],"scenes":[{"nodes":[]}]"#);
        assert!(has(&w, "/nodes", "empty array"), "{w:?}");
        assert!(has(&w, "/scenes/0/nodes", "empty array"), "{w:?}");
    }

    #[test]
    fn extension_objects_are_checked() {
        let w = warnings(
            r#","extensionsUsed":["KHR_materials_unlit","KHR_materials_unlit"],
            "samplers":[{"extensions":{"KHR_materials_unlit":{}}}],
            "extensions":{"KHR_other":42}"#,
        );
        // Unlit extends materials, not samplers.
        assert!(
            has(
                &w,
                "/samplers/0/extensions/KHR_materials_unlit",
                "does not apply to a sampler"
            ),
            "{w:?}"
        );
        assert!(
            has(&w, "/extensions/KHR_other", "must be a JSON object"),
            "{w:?}"
        );
        assert!(
            has(
                &w,
                "/extensions/KHR_other",
                "not declared in extensionsUsed"
            ),
            "{w:?}"
        );
        assert!(has(&w, "/extensionsUsed/1", "listed twice"), "{w:?}");
        // An extension Kiln does not implement is named once.
        assert!(has(&w, "/extensions/KHR_other", "ignored by Kiln"), "{w:?}");
    }

    #[test]
    fn unused_broken_buffers_warn_and_used_ones_fail() {
        let w = warnings(
            r#","buffers":[{"uri":"missing.bin","byteLength":4},
                {"uri":"data:text/plain;base64,AAAA","byteLength":4},
                {"uri":"data:application/octet-stream;base64,AAAAAA==","byteLength":2}]"#,
        );
        assert!(has(&w, "/buffers/0", "cannot read"), "{w:?}");
        assert!(has(&w, "/buffers/1/uri", "text/plain"), "{w:?}");
        // 4 decoded bytes for a declared 2.
        assert!(
            has(&w, "/buffers/2", "byteLength is 2 but the data has 4"),
            "{w:?}"
        );
        let json = r#"{"asset":{"version":"2.0"},"buffers":[{"uri":"missing.bin","byteLength":12}],
            "bufferViews":[{"buffer":0,"byteLength":12}],
            "accessors":[{"bufferView":0,"componentType":5126,"count":1,"type":"VEC3","min":[0,0,0],"max":[0,0,0]}],
            "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}]}"#;
        let e = crate::import_bytes(
            json.as_bytes(),
            Path::new("t.gltf"),
            LevelSettings::default(),
        )
        .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Io);
        assert!(e.to_string().starts_with("t.gltf at /buffers/0/uri"), "{e}");
    }

    #[test]
    fn buffer_view_strides_are_checked() {
        let w = warnings(&format!(
            r#","buffers":[{{"uri":"{}","byteLength":8}}],
            "bufferViews":[{{"buffer":0,"byteLength":8,"byteStride":6}},
                {{"buffer":0,"byteLength":8,"byteStride":4,"target":34963}},
                {{"buffer":0,"byteLength":2,"byteStride":4}},
                {{"buffer":0,"byteOffset":4,"byteLength":8}}]"#,
            floats(&[0.0, 0.0])
        ));
        assert!(
            has(&w, "/bufferViews/0/byteStride", "multiple of 4"),
            "{w:?}"
        );
        assert!(
            has(&w, "/bufferViews/1/byteStride", "index buffer view"),
            "{w:?}"
        );
        assert!(
            has(&w, "/bufferViews/2/byteStride", "larger than the view"),
            "{w:?}"
        );
        assert!(has(&w, "/bufferViews/3", "reach past the buffer"), "{w:?}");
    }

    #[test]
    fn accessor_data_is_checked_against_min_max_and_layout() {
        let w = warnings(&format!(
            r#","buffers":[{{"uri":"{}","byteLength":16}}],
            "bufferViews":[{{"buffer":0,"byteLength":16}}],
            "accessors":[
                {{"bufferView":0,"componentType":5126,"count":3,"type":"SCALAR","min":[0],"max":[3]}},
                {{"bufferView":0,"byteOffset":12,"componentType":5126,"count":1,"type":"SCALAR"}},
                {{"bufferView":0,"byteOffset":2,"componentType":5126,"count":1,"type":"SCALAR"}},
                {{"bufferView":0,"componentType":5126,"count":5,"type":"SCALAR"}},
                {{"componentType":5126,"count":1,"type":"SCALAR","byteOffset":4}},
                {{"bufferView":0,"componentType":5126,"count":1,"type":"SCALAR","normalized":true}}]"#,
            floats(&[0.0, 1.0, 2.0, f32::NAN])
        ));
        // The data's maximum is 2, not the declared 3; its minimum 0 matches.
        assert!(
            has(
                &w,
                "/accessors/0/max/0",
                "declared max 3 does not match the data's max 2"
            ),
            "{w:?}"
        );
        assert!(
            !w.iter().any(|w| w.starts_with("/accessors/0/min")),
            "{w:?}"
        );
        assert!(has(&w, "/accessors/1", "NaN"), "{w:?}");
        assert!(
            has(&w, "/accessors/2", "not a multiple of the component size 4"),
            "{w:?}"
        );
        // 5 floats need 20 bytes; the view has 16.
        assert!(
            has(&w, "/accessors/3", "need 20 bytes but the view has 16"),
            "{w:?}"
        );
        assert!(has(&w, "/accessors/4/byteOffset", "no bufferView"), "{w:?}");
        assert!(
            has(&w, "/accessors/5/normalized", "can be normalized"),
            "{w:?}"
        );
    }

    #[test]
    fn images_are_checked_even_when_unused() {
        let png_head = b64(b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR");
        let w = warnings(&format!(
            r#","images":[{{"uri":"data:image/gif;base64,R0lG"}},
                {{"uri":"data:image/png;base64,{png_head}"}},
                {{"bufferView":0}}, {{}}],
            "buffers":[{{"uri":"data:application/octet-stream;base64,AAAAAA==","byteLength":4}}],
            "bufferViews":[{{"buffer":0,"byteLength":4}}]"#
        ));
        assert!(has(&w, "/images/0", "image/gif"), "{w:?}");
        assert!(has(&w, "/images/1", "cannot be decoded"), "{w:?}");
        assert!(has(&w, "/images/2", "needs a mimeType"), "{w:?}");
        assert!(
            has(&w, "/images/3", "exactly one of uri and bufferView"),
            "{w:?}"
        );
    }

    #[test]
    fn cameras_nodes_and_lights_are_checked() {
        let w = warnings(
            r#","extensionsUsed":["KHR_lights_punctual"],
            "extensions":{"KHR_lights_punctual":{"lights":[{"type":"spherical"},
                {"type":"spot","spot":{"innerConeAngle":1.0,"outerConeAngle":0.5}}]}},
            "cameras":[{"type":"perspective","perspective":{"yfov":1,"znear":2,"zfar":1}}],
            "nodes":[{"children":[2]},{"children":[2]},{},{"children":[4]},{"children":[3]},
                {"extensions":{"KHR_lights_punctual":{"light":0}}}],
            "scenes":[{"nodes":[0,2,5]}]"#,
        );
        assert!(
            has(&w, "/cameras/0", "zfar must be greater than znear"),
            "{w:?}"
        );
        assert!(has(&w, "/nodes/2", "2 parents"), "{w:?}");
        assert!(has(&w, "/nodes/3", "cycle"), "{w:?}");
        assert!(has(&w, "/scenes/0/nodes/1", "root nodes"), "{w:?}");
        assert!(
            has(
                &w,
                "/extensions/KHR_lights_punctual/lights/0/type",
                "unknown"
            ),
            "{w:?}"
        );
        assert!(
            has(
                &w,
                "/extensions/KHR_lights_punctual/lights/1/spot",
                "cone angles"
            ),
            "{w:?}"
        );
    }

    #[test]
    fn unknown_light_types_are_ignored_not_fatal() {
        let json = r#"{"asset":{"version":"2.0"},"extensionsUsed":["KHR_lights_punctual"],
            "extensions":{"KHR_lights_punctual":{"lights":[{"type":"spherical"},{"type":"point"}]}},
            "nodes":[{"extensions":{"KHR_lights_punctual":{"light":0}}},
                     {"extensions":{"KHR_lights_punctual":{"light":1}}}]}"#;
        let s = crate::import_bytes(
            json.as_bytes(),
            Path::new("t.gltf"),
            LevelSettings::default(),
        )
        .unwrap();
        // Only the point light is imported.
        assert_eq!(s.lights.len(), 1);
    }

    #[test]
    fn placeholder_buffers_skip_their_primitives() {
        // A buffer without uri in a .gltf has no data (allowed, e.g. as a fallback buffer).
        let json = r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":36}],
            "bufferViews":[{"buffer":0,"byteLength":36}],
            "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
            "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}]}"#;
        let s = crate::import_bytes(
            json.as_bytes(),
            Path::new("t.gltf"),
            LevelSettings::default(),
        )
        .unwrap();
        assert!(s.nodes.is_empty());
        assert!(
            s.warnings.iter().any(|w| w.message.contains("no data")),
            "{:?}",
            s.warnings
        );
    }

    #[test]
    fn plain_data_uris_are_percent_decoded() {
        // "%00%00%80%3F" is the f32 1.0 little-endian; no warning about its length.
        let w = warnings(
            r#","buffers":[{"uri":"data:application/octet-stream,%00%00%80%3F","byteLength":4}]"#,
        );
        assert!(!w.iter().any(|w| w.starts_with("/buffers/0")), "{w:?}");
    }

    #[test]
    fn mesh_primitives_are_checked_even_when_unused() {
        // Three vertices; indices 0, 1, 7 (7 is past the end) and 255, the u8 restart value.
        let w = warnings(&format!(
            r#","buffers":[{{"uri":"{}","byteLength":40}},
                {{"uri":"data:application/octet-stream;base64,{}","byteLength":4}}],
            "bufferViews":[{{"buffer":0,"byteLength":36}},{{"buffer":1,"byteLength":4}},
                {{"buffer":0,"byteOffset":36,"byteLength":4}}],
            "accessors":[
                {{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[2,0,0]}},
                {{"bufferView":1,"componentType":5121,"count":4,"type":"SCALAR"}},
                {{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}},
                {{"bufferView":2,"componentType":5126,"count":1,"type":"SCALAR"}}],
            "materials":[{{"emissiveTexture":{{"index":0,"texCoord":1}}}}],
            "textures":[{{}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":2,"COLOR_0":3}},"indices":1,"material":0}}]}}]"#,
            floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 1.5]),
            b64(&[0, 1, 7, 255])
        ));
        let p = "/meshes/0/primitives/0";
        assert!(
            has(
                &w,
                &format!("{p}/indices"),
                "index 7 is past the 3 vertices"
            ),
            "{w:?}"
        );
        assert!(
            has(&w, &format!("{p}/indices"), "primitive restart"),
            "{w:?}"
        );
        // The normals are the positions: (0,0,0) and (2,0,0) are not unit vectors.
        assert!(
            has(&w, &format!("{p}/attributes/NORMAL"), "unit length"),
            "{w:?}"
        );
        // One colour element against three positions, and 1.5 is out of [0, 1].
        assert!(
            has(&w, &format!("{p}/attributes/COLOR_0"), "1 elements, but"),
            "{w:?}"
        );
        assert!(
            has(&w, &format!("{p}/attributes/COLOR_0"), "outside [0, 1]"),
            "{w:?}"
        );
        assert!(
            has(&w, p, "samples TEXCOORD_1 but the primitive has 0"),
            "{w:?}"
        );
    }

    #[test]
    fn truncated_png_is_detected_without_decoding() {
        // A PNG signature and an IHDR chunk header that promises 13 bytes it does not have.
        let e = crate::image::check_encoded(b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR\0\0").unwrap_err();
        assert!(e.contains("runs past the end"), "{e}");
        assert!(crate::image::check_encoded(b"GIF89a").is_err());
    }
}
