//! Mesh primitives and meshes: attributes, indices, modes, morph targets and the texture
//! coordinates their materials sample.

use std::collections::BTreeMap;

use serde_json::Value;

use super::{array, uint};
use crate::accessor::accessor_known;
use crate::context::Context;

/// Buffer view targets match their use, and shared vertex views have a byteStride.
pub(super) fn primitives(cx: &mut Context<'_>, value: &Value) {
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
pub(super) fn meshes(cx: &mut Context<'_>, value: &Value, used: &[&str]) {
    let doc = cx.doc;
    let required = array(value, "extensionsRequired");
    let quantization_required = required.iter().any(|e| e == "KHR_mesh_quantization");
    let mut quantized_at = None;
    let materials = array(value, "materials");
    for mesh in doc.meshes() {
        let targets_counts: Vec<usize> = mesh
            .primitives()
            .map(|prim| primitive(cx, materials, &mesh, &prim, &mut quantized_at))
            .collect();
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

/// What a primitive's attributes say about it, for the checks that follow them.
#[derive(Default)]
struct Attributes {
    /// The element count the first attribute has (the others are checked against it).
    count: Option<usize>,
    /// One more than the largest `TEXCOORD_n`.
    texcoords: u32,
    joints: usize,
    weights: usize,
}

/// One primitive: its attributes, `POSITION` bounds, the texture coordinates its material
/// samples, its morph targets and its indices. Returns its number of morph targets. The first
/// non-float `POSITION`, `NORMAL` or `TANGENT` is recorded in `quantized_at`.
fn primitive(
    cx: &mut Context<'_>,
    materials: &[Value],
    mesh: &gltf::Mesh<'_>,
    prim: &gltf::Primitive<'_>,
    quantized_at: &mut Option<String>,
) -> usize {
    let doc = cx.doc;
    let pp = format!("/meshes/{}/primitives/{}", mesh.index(), prim.index());
    let attrs = &doc.as_json().meshes[mesh.index()].primitives[prim.index()].attributes;
    let mut seen = Attributes::default();
    for (sem, index) in attrs {
        let gltf::json::validation::Checked::Valid(sem) = sem else {
            continue;
        };
        attribute(cx, &pp, sem, index.value(), &mut seen, quantized_at);
    }
    let Attributes {
        count,
        texcoords,
        joints,
        weights,
    } = seen;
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
    let targets = targets(cx, mesh, prim, &pp, count);
    indices(cx, prim, &pp, count);
    targets
}

/// One attribute `sem` (accessor `index`) of the primitive at `pp`: its count against the
/// others, its component type, and for float normals, tangents and colours their values.
fn attribute(
    cx: &mut Context<'_>,
    pp: &str,
    sem: &gltf::Semantic,
    index: usize,
    seen: &mut Attributes,
    quantized_at: &mut Option<String>,
) {
    use gltf::accessor::DataType;
    let doc = cx.doc;
    let count = &mut seen.count;
    let name = sem.to_string();
    let ap = format!("{pp}/attributes/{name}");
    if !accessor_known(doc, index) {
        return;
    }
    let Some(acc) = doc.accessors().nth(index) else {
        return;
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
        gltf::Semantic::TexCoords(n) => seen.texcoords = seen.texcoords.max(n + 1),
        gltf::Semantic::Joints(_) => seen.joints += 1,
        gltf::Semantic::Weights(_) => seen.weights += 1,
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
        return;
    }
    let Ok(data) = cx.read_raw(&acc) else {
        return;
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

/// The morph targets of the primitive at `pp` (whose attributes have `count` elements): each
/// displaces an attribute the primitive has, with as many elements. Returns how many there are.
fn targets(
    cx: &mut Context<'_>,
    mesh: &gltf::Mesh<'_>,
    prim: &gltf::Primitive<'_>,
    pp: &str,
    count: Option<usize>,
) -> usize {
    let doc = cx.doc;
    let json_prim = &doc.as_json().meshes[mesh.index()].primitives[prim.index()];
    let targets = json_prim.targets.as_deref().unwrap_or_default();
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
    targets.len()
}

/// The indices of the primitive at `pp`: unsigned scalars, no primitive restart value, none
/// past the `count` vertices.
fn indices(cx: &mut Context<'_>, prim: &gltf::Primitive<'_>, pp: &str, count: Option<usize>) {
    use gltf::accessor::{DataType, Dimensions};
    let doc = cx.doc;
    if let Some(idx) = prim.indices() {
        let ip = format!("{pp}/indices");
        if !accessor_known(doc, idx.index()) {
            return;
        }
        let t = idx.data_type();
        if idx.dimensions() != Dimensions::Scalar
            || !matches!(t, DataType::U8 | DataType::U16 | DataType::U32)
        {
            cx.warnings
                .push(&ip, "indices must be unsigned byte, short or int scalars");
            return;
        }
        if idx.view().is_none() && idx.sparse().is_none() {
            return;
        }
        let restart = match t {
            DataType::U8 => 255.0,
            DataType::U16 => 65535.0,
            _ => 4294967295.0,
        };
        let Ok(data) = cx.read_raw(&idx) else {
            return;
        };
        if data.contains(&restart) {
            cx.warnings.push(
                &ip,
                format!("index {restart} is the primitive restart value, which glTF forbids"),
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

/// How many TEXCOORD sets the textures of material JSON `m` sample: one more than the largest
/// `texCoord` of any `*Texture` object in it, core or extension, KHR_texture_transform's override
/// included.
pub(super) fn texcoords_needed(m: &Value) -> u32 {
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
