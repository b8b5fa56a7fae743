//! One mesh instance of the level: a glTF mesh under a node's world transform, read into a
//! [`Node`] in world space.
//!
//! Per primitive, in order: its attributes and indices are read and checked against each other
//! ([`read_primitive`]), turned into triangles with the winding the transform keeps
//! ([`triangles`]), cleared of triangles with non-finite or degenerate positions
//! ([`drop_bad_triangles`]), and appended to the node ([`append`]): with normals, vertices shared
//! as the primitive shares them; without, flat normals (glTF: "client implementations MUST
//! calculate flat normals"), three vertices per triangle. Then the node as a whole is checked
//! ([`finish`]): lightmap and material UVs all primitives agree on, the warnings of what was
//! dropped, and whether the node is baked.

use glam::{DMat3, DMat4, DVec3, Vec2, Vec3};
use gltf::mesh::Mode;

use crate::context::Context;
use crate::error::{Error, ErrorKind};
use crate::model::*;
use crate::settings::{GenerateLightmapUvs, LevelSettings, NodeSettings};

/// What the import needs of a node besides its mesh.
pub(crate) struct Instance<'a> {
    /// The node's name.
    pub name: &'a str,
    /// The node's index in the glTF.
    pub node_index: usize,
    /// Object to world.
    pub world: DMat4,
    /// Its sidecar and `extras` settings.
    pub settings: NodeSettings,
}

/// Reads `mesh` as the node `instance`; `None` when no valid triangle is left (a warning says
/// why). Also returns the mesh-space positions of the node's vertices, in the same order (for
/// lightmap UV generation, which must not depend on the instance's transform).
pub(crate) fn read_mesh_instance(
    mesh: &gltf::Mesh<'_>,
    instance: Instance<'_>,
    level: &LevelSettings,
    cx: &mut Context<'_>,
    material_of: &mut dyn FnMut(gltf::Material<'_>, &mut Context<'_>) -> Result<u32, Error>,
) -> Result<Option<(Node, Vec<Vec3>)>, Error> {
    let world = instance.world;
    let normal_matrix = DMat3::from_mat4(world).inverse().transpose();
    let mirrored = DMat3::from_mat4(world).determinant() < 0.0;
    let uv_set = level.import.lightmap_uv_set;
    let mut out = Node {
        name: instance.name.to_owned(),
        gltf_index: instance.node_index,
        mesh_index: mesh.index(),
        positions: Vec::new(),
        normals: Vec::new(),
        lightmap_uvs: Some(Vec::new()),
        material_uvs: Some(Vec::new()),
        indices: Vec::new(),
        materials: Vec::new(),
        settings: instance.settings,
        sources: Vec::new(),
        mirrored,
        generated_lightmap_uvs: false,
    };
    let mut local: Vec<Vec3> = Vec::new();
    let mut counts = Counts::default();
    for prim in mesh.primitives() {
        let Some(data) = read_primitive(&prim, mesh.index(), uv_set, cx)? else {
            continue;
        };
        let mut tris = triangles(prim.mode(), &data.indices, mirrored);
        let material = material_of(prim.material(), cx)?;
        let world_pos: Vec<Vec3> = data
            .positions
            .iter()
            .map(|p| {
                world
                    .transform_point3(DVec3::from_array(p.map(f64::from)))
                    .as_vec3()
            })
            .collect();
        counts.had_triangles |= !tris.is_empty();
        let (nonfinite, degenerate) = drop_bad_triangles(&mut tris, &world_pos);
        counts.dropped_nonfinite += nonfinite;
        counts.dropped_degenerate += degenerate;
        if tris.is_empty() {
            continue;
        }
        if data.lightmap_uv.is_none() {
            counts.missing_uv_prims += 1;
        }
        let bad_normals = append(
            &mut out,
            &mut local,
            &data,
            &tris,
            &world_pos,
            (material, prim.index() as u32),
            normal_matrix,
        );
        if bad_normals > 0 {
            cx.warnings.push(
                &data.pointer,
                format!("{bad_normals} zero or non-finite normal(s) replaced by the face normal"),
            );
        }
    }
    Ok(finish(out, &counts, level, cx).map(|node| (node, local)))
}

/// What a node's primitives dropped or lacked, for its warnings.
#[derive(Default)]
struct Counts {
    dropped_nonfinite: usize,
    dropped_degenerate: usize,
    missing_uv_prims: usize,
    had_triangles: bool,
}

/// One primitive's attributes, each checked to have one element per position.
struct Primitive {
    /// Its JSON pointer, `/meshes/M/primitives/P`.
    pointer: String,
    positions: Vec<[f32; 3]>,
    lightmap_uv: Option<Vec<[f32; 2]>>,
    material_uv: Option<Vec<[f32; 2]>>,
    normals: Option<Vec<[f32; 3]>>,
    /// Indices as the primitive lists them (its own `0..n` when it has none), all `< n`.
    indices: Vec<u32>,
}

/// Reads one primitive; `None` (with a warning) when it is not triangles, has no `POSITION`, or
/// names a buffer without data. A broken attribute is an error naming its pointer.
fn read_primitive(
    prim: &gltf::Primitive<'_>,
    mesh_index: usize,
    uv_set: u32,
    cx: &mut Context<'_>,
) -> Result<Option<Primitive>, Error> {
    let pp = format!("/meshes/{mesh_index}/primitives/{}", prim.index());
    if !matches!(
        prim.mode(),
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        cx.warnings.push(
            &pp,
            format!("primitive mode {:?} is not triangles: skipped", prim.mode()),
        );
        return Ok(None);
    }
    if let Some(ext) = prim.extension_value("KHR_draco_mesh_compression") {
        // The accessors describe the decoded data but hold none: the stream does.
        let d = crate::draco::decode(prim, ext, &pp, uv_set, cx)?;
        return Ok(Some(Primitive {
            pointer: pp,
            positions: d.positions,
            lightmap_uv: d.lightmap_uv,
            material_uv: d.material_uv,
            normals: d.normals,
            indices: d.indices,
        }));
    }
    let used = [
        prim.get(&gltf::Semantic::Positions),
        prim.get(&gltf::Semantic::Normals),
        prim.get(&gltf::Semantic::TexCoords(0)),
        prim.get(&gltf::Semantic::TexCoords(uv_set)),
        prim.indices(),
    ];
    if let Some(acc) = used.iter().flatten().find(|a| !cx.has_data(a)) {
        cx.warnings.push(
            &pp,
            format!(
                "accessor /accessors/{} lies in a buffer with no data (no uri, and no GLB binary chunk): primitive skipped",
                acc.index()
            ),
        );
        return Ok(None);
    }
    if prim.morph_targets().len() > 0 {
        cx.warnings
            .push(&pp, "morph targets ignored: the base geometry is baked");
    }
    let Some(pos_acc) = prim.get(&gltf::Semantic::Positions) else {
        cx.warnings.push(&pp, "primitive has no POSITION: skipped");
        return Ok(None);
    };
    let positions: Vec<[f32; 3]> = cx
        .read_floats(&pos_acc)
        .map_err(|e| e.at(format!("{pp}/attributes/POSITION")))?;
    let n = positions.len();
    let lightmap_uv = read_attribute(
        prim,
        gltf::Semantic::TexCoords(uv_set),
        &format!("TEXCOORD_{uv_set}"),
        (&pp, n),
        cx,
    )?;
    let material_uv = read_attribute(
        prim,
        gltf::Semantic::TexCoords(0),
        "TEXCOORD_0",
        (&pp, n),
        cx,
    )?;
    let normals = read_attribute(prim, gltf::Semantic::Normals, "NORMAL", (&pp, n), cx)?;
    let indices: Vec<u32> = match prim.indices() {
        Some(acc) => {
            let idx = cx
                .read_indices(&acc)
                .map_err(|e| e.at(format!("{pp}/indices")))?;
            if let Some(&bad) = idx.iter().find(|&&i| i as usize >= n) {
                return Err(Error::new(
                    ErrorKind::OutOfBounds,
                    &cx.path,
                    format!("index {bad} is past the {n} vertices"),
                )
                .at(format!("{pp}/indices")));
            }
            idx
        }
        None => (0..n as u32).collect(),
    };
    Ok(Some(Primitive {
        pointer: pp,
        positions,
        lightmap_uv,
        material_uv,
        normals,
        indices,
    }))
}

/// The attribute `semantic` (named `label` in errors) of a primitive whose `POSITION` has `n`
/// elements, at pointer `pp`; `None` when the primitive has none.
fn read_attribute<const N: usize>(
    prim: &gltf::Primitive<'_>,
    semantic: gltf::Semantic,
    label: &str,
    (pp, n): (&str, usize),
    cx: &mut Context<'_>,
) -> Result<Option<Vec<[f32; N]>>, Error> {
    let Some(acc) = prim.get(&semantic) else {
        return Ok(None);
    };
    let v: Vec<[f32; N]> = cx
        .read_floats(&acc)
        .map_err(|e| e.at(format!("{pp}/attributes/{label}")))?;
    if v.len() != n {
        return Err(Error::new(
            ErrorKind::Malformed,
            &cx.path,
            format!("{label} has {} elements but POSITION has {n}", v.len()),
        )
        .at(format!("{pp}/attributes/{label}")));
    }
    Ok(Some(v))
}

/// The triangles of a primitive of `mode` (triangles, strip or fan), wound back to
/// counter-clockwise when the world transform mirrors.
fn triangles(mode: Mode, indices: &[u32], mirrored: bool) -> Vec<[u32; 3]> {
    let mut tris: Vec<[u32; 3]> = match mode {
        Mode::Triangles => indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
        Mode::TriangleStrip => (2..indices.len())
            .map(|i| {
                if i % 2 == 0 {
                    [indices[i - 2], indices[i - 1], indices[i]]
                } else {
                    [indices[i - 1], indices[i - 2], indices[i]]
                }
            })
            .collect(),
        _ => (2..indices.len())
            .map(|i| [indices[i - 1], indices[i], indices[0]])
            .collect(),
    };
    if mirrored {
        for t in &mut tris {
            t.swap(1, 2);
        }
    }
    tris
}

/// Removes the triangles with a NaN or infinite world position, and the degenerate ones (area
/// below `1e-12` of their longest edge squared). Returns how many of each it removed.
fn drop_bad_triangles(tris: &mut Vec<[u32; 3]>, world_pos: &[Vec3]) -> (usize, usize) {
    let (mut nonfinite, mut degenerate) = (0, 0);
    tris.retain(|t| {
        let [a, b, c] = t.map(|i| world_pos[i as usize]);
        if !(a.is_finite() && b.is_finite() && c.is_finite()) {
            nonfinite += 1;
            return false;
        }
        let area2 = (b - a).as_dvec3().cross((c - a).as_dvec3()).length();
        let scale = (b - a).length().max((c - a).length()).max((c - b).length()) as f64;
        if area2 <= 1e-12 * scale * scale || area2 == 0.0 {
            degenerate += 1;
            return false;
        }
        true
    });
    (nonfinite, degenerate)
}

/// Appends a primitive's triangles `tris` (of material and primitive index `material`) to
/// `out`, and the mesh-space positions of the new vertices to `local`. Returns how many vertex
/// normals were zero or non-finite and replaced by their face's normal.
fn append(
    out: &mut Node,
    local: &mut Vec<Vec3>,
    data: &Primitive,
    tris: &[[u32; 3]],
    world_pos: &[Vec3],
    (material, primitive): (u32, u32),
    normal_matrix: DMat3,
) -> usize {
    if data.lightmap_uv.is_none() {
        out.lightmap_uvs = None;
    }
    if data.material_uv.is_none() {
        out.material_uvs = None;
    }
    let base_uv =
        |uv: &Option<Vec<[f32; 2]>>, i: u32| uv.as_ref().map(|v| Vec2::from_array(v[i as usize]));
    let mut push_vertex = |out: &mut Node, i: u32, normal: Vec3| {
        out.positions.push(world_pos[i as usize]);
        local.push(Vec3::from_array(data.positions[i as usize]));
        out.sources.push(VertexSource {
            primitive,
            vertex: i,
        });
        out.normals.push(normal);
        if let (Some(dst), Some(uv)) = (out.lightmap_uvs.as_mut(), base_uv(&data.lightmap_uv, i)) {
            dst.push(uv);
        }
        if let (Some(dst), Some(uv)) = (out.material_uvs.as_mut(), base_uv(&data.material_uv, i)) {
            dst.push(uv);
        }
    };
    let Some(normals) = &data.normals else {
        for t in tris {
            let face = face_normal(t.map(|i| world_pos[i as usize]));
            let start = out.positions.len() as u32;
            for &i in t {
                push_vertex(out, i, face);
            }
            out.indices.push([start, start + 1, start + 2]);
            out.materials.push(material);
        }
        return 0;
    };
    let transform_normal = |v: [f32; 3]| {
        (normal_matrix * DVec3::from_array(v.map(f64::from)))
            .as_vec3()
            .normalize_or_zero()
    };
    let mut remap = vec![u32::MAX; data.positions.len()];
    let mut bad_normals = 0;
    for t in tris {
        let face = face_normal(t.map(|i| world_pos[i as usize]));
        let mut out_t = [0u32; 3];
        for (k, &i) in t.iter().enumerate() {
            if remap[i as usize] == u32::MAX {
                let mut nrm = transform_normal(normals[i as usize]);
                if nrm == Vec3::ZERO || !nrm.is_finite() {
                    nrm = face;
                    bad_normals += 1;
                }
                remap[i as usize] = out.positions.len() as u32;
                push_vertex(out, i, nrm);
            }
            out_t[k] = remap[i as usize];
        }
        out.indices.push(out_t);
        out.materials.push(material);
    }
    bad_normals
}

/// The node once all its primitives are in: UV sets that not every primitive has are dropped,
/// the warnings of what was dropped are given, and `None` when no triangle is left.
fn finish(
    mut out: Node,
    counts: &Counts,
    level: &LevelSettings,
    cx: &mut Context<'_>,
) -> Option<Node> {
    let uv_set = level.import.lightmap_uv_set;
    // A node whose primitives disagree on having lightmap UVs has none usable.
    if out
        .lightmap_uvs
        .as_ref()
        .is_some_and(|v| v.len() != out.positions.len())
    {
        out.lightmap_uvs = None;
    }
    if out
        .material_uvs
        .as_ref()
        .is_some_and(|v| v.len() != out.positions.len())
    {
        out.material_uvs = None;
    }
    let subject = format!("node {:?}", out.name);
    if counts.dropped_nonfinite > 0 {
        cx.warnings.push(
            &subject,
            format!(
                "{} triangle(s) with NaN or infinite positions dropped",
                counts.dropped_nonfinite
            ),
        );
    }
    if counts.dropped_degenerate > 0 {
        cx.warnings.push(
            &subject,
            format!(
                "{} degenerate (zero-area) triangle(s) dropped",
                counts.dropped_degenerate
            ),
        );
    }
    if out.indices.is_empty() {
        if counts.had_triangles {
            cx.warnings
                .push(&subject, "no valid triangles left: node skipped");
        }
        return None;
    }
    let generate = level.import.generate_lightmap_uvs;
    if out.lightmap_uvs.is_none() && out.settings.receive && generate == GenerateLightmapUvs::Never
    {
        let detail = if counts.missing_uv_prims > 0 {
            format!("{} primitive(s) have", counts.missing_uv_prims)
        } else {
            "its primitives have".to_owned()
        };
        cx.warnings.push(&subject, format!("no lightmap UVs (TEXCOORD_{uv_set}): {detail} none, so the node casts light but is not baked ([import] generate_lightmap_uvs = \"never\")"));
    }
    if let Some(uvs) = &out.lightmap_uvs
        && uvs.iter().any(|uv| !uv.is_finite())
    {
        let what = match generate {
            GenerateLightmapUvs::Never => "the node is not baked",
            _ => "lightmap UVs are generated instead",
        };
        cx.warnings.push(
            &subject,
            format!("TEXCOORD_{uv_set} has NaN or infinite values: {what}"),
        );
        out.lightmap_uvs = None;
    }
    Some(out)
}

fn face_normal([a, b, c]: [Vec3; 3]) -> Vec3 {
    (b - a).cross(c - a).normalize_or(Vec3::Y)
}
