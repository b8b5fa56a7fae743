//! `KHR_draco_mesh_compression`: a primitive whose attributes and indices are one Draco stream
//! in a buffer view. The stream is decoded with `draco-core` (limits on points, faces and bytes
//! from Kiln's accessor limit); the extension's `attributes` map each glTF semantic to a Draco
//! attribute id; values follow the accessor's type (a normalized integer accessor is scaled to
//! `[0, 1]` or `[-1, 1]` as glTF defines). Faces become the primitive's triangle list.

use draco_core::{DecodeLimits, DecoderBuffer, Mesh, MeshDecoder};
use gltf::accessor::DataType;
use serde_json::Value;

use crate::accessor::MAX_ACCESSOR_COUNT;
use crate::context::Context;
use crate::error::{Error, ErrorKind};

/// A decoded primitive: per point, the attributes the bake reads; the triangles' point indices.
pub(crate) struct Decoded {
    pub(crate) positions: Vec<[f32; 3]>,
    pub(crate) normals: Option<Vec<[f32; 3]>>,
    pub(crate) material_uv: Option<Vec<[f32; 2]>>,
    pub(crate) lightmap_uv: Option<Vec<[f32; 2]>>,
    pub(crate) indices: Vec<u32>,
}

/// Decodes the Draco stream of `prim` (its extension object `ext`, JSON pointer `pp`), reading
/// `TEXCOORD_<uv_set>` as the lightmap UVs. A broken stream or map is an error naming the
/// extension's pointer.
pub(crate) fn decode(
    prim: &gltf::Primitive<'_>,
    ext: &Value,
    pp: &str,
    uv_set: u32,
    cx: &mut Context<'_>,
) -> Result<Decoded, Error> {
    let ep = format!("{pp}/extensions/KHR_draco_mesh_compression");
    let path = cx.path.clone();
    let err = |what: String, at: &str| Error::new(ErrorKind::Malformed, &path, what).at(at);
    let view = ext
        .get("bufferView")
        .and_then(Value::as_u64)
        .and_then(|i| cx.doc.views().nth(i as usize))
        .ok_or_else(|| err("bufferView is not a buffer view index".into(), &ep))?;
    let bytes = cx.view_bytes(&view)?.to_vec();
    let limit = MAX_ACCESSOR_COUNT as u64;
    let mut buffer = DecoderBuffer::new(&bytes).with_limits(
        DecodeLimits::default()
            .with_max_points(limit)
            .with_max_faces(limit),
    );
    let mut mesh = Mesh::new();
    // The decoder is a third party's: a panic on a hostile stream is caught and reported as
    // this primitive's error, so that it cannot take the process down.
    let decoded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        MeshDecoder::new().decode(&mut buffer, &mut mesh)
    }))
    .map_err(|_| err("the Draco decoder failed on this stream".into(), &ep))?;
    decoded.map_err(|e| err(format!("the Draco stream does not decode: {e}"), &ep))?;
    let n = mesh.num_points();
    let attributes = ext.get("attributes").and_then(Value::as_object);
    let read = |name: &str, components: usize| -> Result<Option<Vec<f32>>, Error> {
        let Some(id) = attributes.and_then(|a| a.get(name)) else {
            return Ok(None);
        };
        let at = format!("{ep}/attributes/{name}");
        let attr = id
            .as_u64()
            .and_then(|id| u32::try_from(id).ok())
            .and_then(|id| mesh.attribute_by_unique_id(id))
            .ok_or_else(|| err(format!("attribute id {id} is not in the Draco stream"), &at))?;
        if (attr.num_components() as usize) < components {
            return Err(err(
                format!(
                    "the Draco attribute has {} components, {name} needs {components}",
                    attr.num_components()
                ),
                &at,
            ));
        }
        let mut v = attr.read_f32s(n, components);
        // The accessor says how the values read: a normalized integer type is scaled.
        let accessor = prim
            .attributes()
            .find(|(s, _)| s.to_string() == name)
            .map(|(_, a)| a);
        if let Some(acc) = accessor.filter(|a| a.normalized()) {
            let scale = match acc.data_type() {
                DataType::U8 => 1.0 / 255.0,
                DataType::U16 => 1.0 / 65535.0,
                DataType::I8 => 1.0 / 127.0,
                DataType::I16 => 1.0 / 32767.0,
                _ => 1.0,
            };
            for x in &mut v {
                *x = (*x * scale).max(-1.0);
            }
        }
        if let Some(bad) = v.iter().position(|x| !x.is_finite()) {
            return Err(err(
                format!("{name} of point {} is not finite", bad / components),
                &at,
            ));
        }
        Ok(Some(v))
    };
    let pairs = |v: Vec<f32>| v.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let triples = |v: Vec<f32>| v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let positions: Vec<[f32; 3]> = read("POSITION", 3)?
        .map(triples)
        .ok_or_else(|| err("the extension maps no POSITION attribute".into(), &ep))?;
    let normals = read("NORMAL", 3)?.map(triples);
    let material_uv = read("TEXCOORD_0", 2)?.map(pairs);
    let lightmap_uv = read(&format!("TEXCOORD_{uv_set}"), 2)?.map(pairs);
    let mut indices = Vec::with_capacity(mesh.num_faces() * 3);
    for f in mesh.faces() {
        for p in f {
            if p.0 as usize >= n {
                return Err(err(
                    format!("a face names point {}, past the {n} points", p.0),
                    &ep,
                ));
            }
            indices.push(p.0);
        }
    }
    Ok(Decoded {
        positions,
        normals,
        material_uv,
        lightmap_uv,
        indices,
    })
}
