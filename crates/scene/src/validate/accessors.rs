//! Accessors: inside their views, with a known layout, sparse parts in range, and `min`/`max`
//! that match the data.

use serde_json::Value;

use super::{array, uint};
use crate::accessor::{accessor_known, component_size, element_layout};
use crate::context::Context;

/// Accessor layout (alignment, stride, fit), sparse counts, float values and `min`/`max`.
pub(super) fn accessors(cx: &mut Context<'_>, value: &Value) {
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
