//! `EXT_mesh_gpu_instancing`: a node that draws its mesh many times, each instance with its own
//! translation, rotation and scale. For a lightmap every instance is a mesh instance of its own
//! (its own world transform, its own lightmap region, lit where it stands), so the import
//! expands the node into one instance per element of the extension's accessors.
//!
//! Per the extension: `TRANSLATION` (float VEC3), `ROTATION` (float or normalized signed
//! byte/short VEC4, a unit quaternion `x y z w`) and `SCALE` (float VEC3) accessors, all of one
//! count, each optional (identity when absent); instance `i`'s transform is
//! `node_world * T_i * R_i * S_i`. Instance `i` is named `<node name>#<i>`.

use glam::{DMat4, DQuat, DVec3};
use serde_json::Value;

use crate::context::Context;
use crate::error::{Error, ErrorKind};

/// The most instances one node may expand into.
pub const MAX_INSTANCES: usize = 65_536;

/// The world transforms of the instances of the node at JSON pointer `node_pointer` (its JSON
/// `node_json`, its world transform `world`), with their names: `[(name, world)]` for a node
/// without the extension, one entry per instance with it. Malformed instancing data is an
/// error naming the attribute.
pub(crate) fn instances(
    cx: &mut Context<'_>,
    node_pointer: &str,
    node_json: Option<&Value>,
    name: &str,
    world: DMat4,
) -> Result<Vec<(String, DMat4)>, Error> {
    let ext = "/extensions/EXT_mesh_gpu_instancing/attributes";
    let Some(attrs) = node_json
        .and_then(|n| n.pointer(ext))
        .and_then(Value::as_object)
    else {
        return Ok(vec![(name.to_owned(), world)]);
    };
    let pointer = |a: &str| format!("{node_pointer}{ext}/{a}");
    let (doc, path) = (cx.doc, cx.path.clone());
    let accessor = |a: &str| -> Result<Option<gltf::Accessor<'_>>, Error> {
        let Some(v) = attrs.get(a) else {
            return Ok(None);
        };
        let found = v
            .as_u64()
            .and_then(|i| usize::try_from(i).ok())
            .and_then(|i| doc.accessors().nth(i));
        match found {
            Some(acc) => Ok(Some(acc)),
            None => Err(Error::new(
                ErrorKind::Malformed,
                &path,
                format!("instancing attribute {a} is not an accessor index: {v}"),
            )
            .at(pointer(a))),
        }
    };
    let translation = match accessor("TRANSLATION")? {
        Some(acc) => Some(
            cx.read_floats::<3>(&acc)
                .map_err(|e| e.at(pointer("TRANSLATION")))?,
        ),
        None => None,
    };
    let rotation = match accessor("ROTATION")? {
        Some(acc) => Some(
            cx.read_floats::<4>(&acc)
                .map_err(|e| e.at(pointer("ROTATION")))?,
        ),
        None => None,
    };
    let scale = match accessor("SCALE")? {
        Some(acc) => Some(
            cx.read_floats::<3>(&acc)
                .map_err(|e| e.at(pointer("SCALE")))?,
        ),
        None => None,
    };
    let counts: Vec<(&str, usize)> = [
        ("TRANSLATION", translation.as_ref().map(Vec::len)),
        ("ROTATION", rotation.as_ref().map(Vec::len)),
        ("SCALE", scale.as_ref().map(Vec::len)),
    ]
    .into_iter()
    .filter_map(|(a, n)| n.map(|n| (a, n)))
    .collect();
    let Some(&(_, count)) = counts.first() else {
        return Err(Error::new(
            ErrorKind::Malformed,
            &cx.path,
            "EXT_mesh_gpu_instancing has no TRANSLATION, ROTATION or SCALE attribute",
        )
        .at(format!("{node_pointer}{ext}")));
    };
    if let Some(&(a, n)) = counts.iter().find(|&&(_, n)| n != count) {
        return Err(Error::new(
            ErrorKind::Malformed,
            &cx.path,
            format!(
                "instancing attribute {a} has {n} elements, {} has {count}: all must have one count",
                counts[0].0
            ),
        )
        .at(pointer(a)));
    }
    if count > MAX_INSTANCES {
        return Err(Error::new(
            ErrorKind::TooLarge,
            &cx.path,
            format!("{count} instances is over Kiln's limit of {MAX_INSTANCES} per node"),
        )
        .at(pointer(counts[0].0)));
    }
    let mut out = Vec::with_capacity(count);
    for i in 0..count {
        let t = translation
            .as_ref()
            .map_or(DVec3::ZERO, |v| v[i].map(f64::from).into());
        let r = rotation.as_ref().map_or(DQuat::IDENTITY, |v| {
            let [x, y, z, w] = v[i].map(f64::from);
            DQuat::from_xyzw(x, y, z, w)
        });
        let s = scale
            .as_ref()
            .map_or(DVec3::ONE, |v| v[i].map(f64::from).into());
        let len = r.length();
        if !(len.is_finite() && (len - 1.0).abs() < 1e-2) {
            return Err(Error::new(
                ErrorKind::Malformed,
                &cx.path,
                format!("instance {i}'s rotation is not a unit quaternion (length {len})"),
            )
            .at(pointer("ROTATION")));
        }
        let local = DMat4::from_scale_rotation_translation(s, r / len, t);
        out.push((format!("{name}#{i}"), world * local));
    }
    Ok(out)
}
