//! glTF 2.0 import: `.gltf` (external or data-URI buffers and images) and `.glb` into [`Scene`].

use std::collections::BTreeMap;
use std::path::Path;

use glam::{DMat3, DMat4, DVec3, Vec2, Vec3};
use gltf::mesh::Mode;

use crate::context::Context;
use crate::error::{Error, ErrorKind, Warnings};
use crate::files::FileAccess;
use crate::image;
use crate::model::*;
use crate::settings::{LevelSettings, NodeSettings};

/// How deep a node hierarchy may nest before it is taken for a cycle.
const MAX_NODE_DEPTH: usize = 512;

/// Imports the level at `path`, with its sidecar settings (`<stem>.kiln.toml`) if present,
/// reading files only inside the level's own folder tree ([`FileAccess::level_folder`]).
pub fn import(path: &Path) -> Result<Scene, Error> {
    import_with(path, &FileAccess::level_folder(path)?)
}

/// Imports the level at `path`, reading every file (the level, its sidecar, buffers, images)
/// through `access`: the confinement rule and size limits of [`crate::files`].
pub fn import_with(path: &Path, access: &FileAccess) -> Result<Scene, Error> {
    let mut warnings = Warnings::default();
    let settings = LevelSettings::load_with(path, access, &mut warnings)?;
    access.set_max_level_bytes(settings.limits.max_level_bytes);
    let bytes = access.read(path, path, "the level file", true)?;
    let mut scene = import_slice(&bytes, path, settings, warnings, access)?;
    let sidecar = crate::settings::sidecar_path(path);
    scene.files.push(path.to_path_buf());
    if !access.is_absent(&sidecar) {
        scene.files.push(sidecar);
    }
    scene.files.sort();
    scene.files.dedup();
    Ok(scene)
}

/// Imports a level from its bytes; `path` locates relative URIs (confined to its folder, as
/// [`import`] does) and names the file in messages.
pub fn import_bytes(bytes: &[u8], path: &Path, settings: LevelSettings) -> Result<Scene, Error> {
    let access = FileAccess::level_folder(path).unwrap_or_else(|_| FileAccess::nowhere());
    import_slice(bytes, path, settings, Warnings::default(), &access)
}

impl Context<'_> {
    /// Decodes texture `index` once; `None` when its image cannot be used (a warning says why).
    fn texture(
        &mut self,
        info: &gltf::texture::Info<'_>,
        pointer: &str,
    ) -> Result<Option<TextureRef>, Error> {
        let texture = info.texture();
        let index = texture.index();
        if !self.textures.contains_key(&index) {
            let decoded = image::load_texture(self, &texture, pointer)?;
            let slot = decoded.map(|t| {
                self.out_textures.push(t);
                (self.out_textures.len() - 1) as u32
            });
            self.textures.insert(index, slot);
        }
        let (transform, tex_coord) = match info.texture_transform() {
            Some(t) => {
                let m = TextureRef::transform_matrix(t.offset(), t.rotation(), t.scale());
                if m.iter().all(|v| v.is_finite()) {
                    (m, t.tex_coord().unwrap_or(info.tex_coord()))
                } else {
                    self.warnings.push(
                        pointer,
                        "KHR_texture_transform is not finite: the texture is sampled untransformed",
                    );
                    (TextureRef::IDENTITY, info.tex_coord())
                }
            }
            None => (TextureRef::IDENTITY, info.tex_coord()),
        };
        Ok(self.textures[&index].map(|t| TextureRef {
            texture: t,
            tex_coord,
            transform,
        }))
    }
}

fn import_slice(
    bytes: &[u8],
    path: &Path,
    settings: LevelSettings,
    warnings: Warnings,
    access: &FileAccess,
) -> Result<Scene, Error> {
    let mut warnings = warnings;
    let parsed = crate::parse::parse(bytes, path, &mut warnings)?;
    let blob = parsed.blob;
    let value = parsed.value;
    let document = parsed.document;
    let doc = &document;
    let mut cx = Context {
        path: path.to_path_buf(),
        doc,
        blob,
        buffers: vec![None; doc.buffers().len()],
        textures: BTreeMap::new(),
        out_textures: Vec::new(),
        decoded_images: std::collections::BTreeSet::new(),
        warnings,
        files: Default::default(),
        access,
    };
    if doc.animations().len() > 0 {
        cx.warnings.push(
            "/animations",
            format!(
                "{} animation(s) ignored: lightmaps are baked in the rest pose",
                doc.animations().len()
            ),
        );
    }
    if doc.skins().len() > 0 {
        cx.warnings.push(
            "/skins",
            format!(
                "{} skin(s) ignored: skinned meshes are baked in their bind pose",
                doc.skins().len()
            ),
        );
    }

    // Which nodes to instantiate: the default scene, else the first, else every root node.
    let roots: Vec<gltf::Node<'_>> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(s) => s.nodes().collect(),
        None => {
            let mut is_child = vec![false; doc.nodes().len()];
            for n in doc.nodes() {
                for c in n.children() {
                    is_child[c.index()] = true;
                }
            }
            if doc.nodes().len() > 0 {
                cx.warnings.push(
                    "/scenes",
                    "the file has no scene: importing every root node",
                );
            }
            doc.nodes().filter(|n| !is_child[n.index()]).collect()
        }
    };

    let mut materials: Vec<Material> = Vec::new();
    let mut material_slots: BTreeMap<Option<usize>, u32> = BTreeMap::new();
    let mut nodes = Vec::new();
    // Each node's vertex positions in its mesh's own space, for lightmap UV generation.
    let mut local_positions = Vec::new();
    let mut lights = Vec::new();
    let mut meshes_seen = std::collections::BTreeSet::new();
    let mut visited = vec![false; doc.nodes().len()];
    let mut stack: Vec<(gltf::Node<'_>, DMat4, usize)> = roots
        .into_iter()
        .rev()
        .map(|n| (n, DMat4::IDENTITY, 0))
        .collect();
    while let Some((node, parent, depth)) = stack.pop() {
        let pointer = format!("/nodes/{}", node.index());
        if visited[node.index()] {
            cx.warnings.push(&pointer, "node is reached twice (a cycle, or a child of two parents): its second instance is skipped");
            continue;
        }
        visited[node.index()] = true;
        if depth > MAX_NODE_DEPTH {
            return Err(Error::new(
                ErrorKind::Malformed,
                path,
                format!("node hierarchy is deeper than {MAX_NODE_DEPTH}"),
            )
            .at(pointer));
        }
        let local = DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        let world = parent * local;
        for child in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((child, world, depth + 1));
        }
        if !world.is_finite() {
            cx.warnings
                .push(&pointer, "world transform is not finite: node skipped");
            continue;
        }
        let name = node
            .name()
            .map(str::to_owned)
            .unwrap_or_else(|| format!("node{}", node.index()));
        if let Some(light) = node.light().filter(|l| light_type_known(doc, l.index())) {
            lights.push(read_light(&light, &name, world, &settings, &mut cx));
        }
        let Some(mesh) = node.mesh() else { continue };
        let node_settings =
            NodeSettings::from_extras(node.extras().as_ref().map(|r| r.get()), path, &pointer)?;
        meshes_seen.insert(mesh.index());
        let mut material_of = |m: gltf::Material<'_>, cx: &mut Context<'_>| -> Result<u32, Error> {
            if let Some(&slot) = material_slots.get(&m.index()) {
                return Ok(slot);
            }
            let mat = read_material(&m, cx)?;
            materials.push(mat);
            let slot = (materials.len() - 1) as u32;
            material_slots.insert(m.index(), slot);
            Ok(slot)
        };
        if let Some((out, local)) = read_mesh_instance(
            &mesh,
            &name,
            node.index(),
            world,
            node_settings,
            &settings,
            &mut cx,
            &mut material_of,
        )? {
            nodes.push(out);
            local_positions.push(local);
        }
    }

    let mut names = BTreeMap::<&str, usize>::new();
    for n in &nodes {
        *names.entry(n.name.as_str()).or_default() += 1;
    }
    let duplicated: Vec<String> = names
        .iter()
        .filter(|(_, c)| **c > 1)
        .map(|(n, c)| format!("{n:?} ({c} nodes)"))
        .collect();
    if !duplicated.is_empty() {
        cx.warnings.push(
            "/nodes",
            format!(
                "node names are not unique: {}; the layout names them by `gltf_index` too",
                duplicated.join(", ")
            ),
        );
    }
    for (name, _) in settings
        .lights
        .iter()
        .filter(|(n, _)| !lights.iter().any(|l: &Light| &l.name == *n))
    {
        cx.warnings.push(
            "[lights]",
            format!("override for {name:?} matches no light"),
        );
    }
    crate::unwrap::generate(&mut nodes, &local_positions, &settings, &mut cx.warnings);
    crate::validate::check(&mut cx, &value);
    Ok(Scene {
        nodes,
        materials,
        textures: cx.out_textures,
        lights,
        mesh_count: meshes_seen.len(),
        settings,
        warnings: cx.warnings.0,
        files: cx.files.into_inner().into_iter().collect(),
    })
}

fn read_light(
    light: &gltf::khr_lights_punctual::Light<'_>,
    node_name: &str,
    world: DMat4,
    settings: &LevelSettings,
    cx: &mut Context<'_>,
) -> Light {
    let name = light
        .name()
        .map(str::to_owned)
        .unwrap_or_else(|| node_name.to_owned());
    let over = settings
        .lights
        .get(&name)
        .or_else(|| settings.lights.get(node_name))
        .cloned()
        .unwrap_or_default();
    let kind = match light.kind() {
        gltf::khr_lights_punctual::Kind::Directional => LightKind::Directional {
            angular_radius: over.angular_radius_degrees.unwrap_or(0.27).to_radians(),
        },
        gltf::khr_lights_punctual::Kind::Point => LightKind::Point,
        gltf::khr_lights_punctual::Kind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } => {
            let outer = outer_cone_angle.clamp(0.0, std::f32::consts::FRAC_PI_2);
            let inner = inner_cone_angle.clamp(0.0, outer);
            if inner != inner_cone_angle || outer != outer_cone_angle {
                cx.warnings.push(
                    format!("light {name:?}"),
                    "spot cone angles outside 0 <= inner <= outer <= pi/2 were clamped",
                );
            }
            LightKind::Spot {
                inner_cone_angle: inner,
                outer_cone_angle: outer,
            }
        }
    };
    let position = world.transform_point3(DVec3::ZERO).as_vec3();
    let direction = world
        .transform_vector3(DVec3::NEG_Z)
        .normalize_or(DVec3::NEG_Z)
        .as_vec3();
    let mut intensity = light.intensity() * over.intensity_scale.unwrap_or(1.0);
    if !(intensity.is_finite() && intensity >= 0.0) {
        cx.warnings.push(
            format!("light {name:?}"),
            format!("intensity {intensity} is not a finite non-negative number: set to 0"),
        );
        intensity = 0.0;
    }
    Light {
        name,
        kind,
        color: light.color(),
        intensity,
        range: light.range().filter(|r| r.is_finite() && *r > 0.0),
        position,
        direction,
        mode: over.mode.unwrap_or_default(),
    }
}

fn read_material(m: &gltf::Material<'_>, cx: &mut Context<'_>) -> Result<Material, Error> {
    let Some(index) = m.index() else {
        return Ok(Material::gltf_default());
    };
    let pointer = format!("/materials/{index}");
    let pbr = m.pbr_metallic_roughness();
    let base_color_texture = match pbr.base_color_texture() {
        Some(info) => cx.texture(
            &info,
            &format!("{pointer}/pbrMetallicRoughness/baseColorTexture"),
        )?,
        None => None,
    };
    let emissive_texture = match m.emissive_texture() {
        Some(info) => cx.texture(&info, &format!("{pointer}/emissiveTexture"))?,
        None => None,
    };
    let alpha_mode = match m.alpha_mode() {
        gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
        gltf::material::AlphaMode::Mask => AlphaMode::Mask {
            cutoff: m.alpha_cutoff().unwrap_or(0.5),
        },
        gltf::material::AlphaMode::Blend => {
            cx.warnings
                .push(&pointer, "alphaMode BLEND is baked as opaque");
            AlphaMode::Blend
        }
    };
    let strength = m.emissive_strength().unwrap_or(1.0);
    let finite = |v: f32, what: &str, cx: &mut Context<'_>| {
        if v.is_finite() {
            v
        } else {
            cx.warnings
                .push(&pointer, format!("{what} is not finite: set to 0"));
            0.0
        }
    };
    let ef = m.emissive_factor();
    let emissive = [0, 1, 2].map(|i| finite(ef[i] * strength, "emissive", cx).max(0.0));
    let bc = pbr.base_color_factor();
    let base_color = [0, 1, 2, 3].map(|i| finite(bc[i], "baseColorFactor", cx).clamp(0.0, 1.0));
    Ok(Material {
        name: m
            .name()
            .map(str::to_owned)
            .unwrap_or_else(|| format!("material{index}")),
        base_color,
        base_color_texture,
        alpha_mode,
        double_sided: m.double_sided(),
        emissive,
        emissive_texture,
    })
}

/// Reads every triangle primitive of `mesh` into one world-space node with its vertices'
/// positions in mesh space, or `None` when nothing is left to bake or trace.
#[allow(clippy::too_many_arguments)]
fn read_mesh_instance(
    mesh: &gltf::Mesh<'_>,
    name: &str,
    node_index: usize,
    world: DMat4,
    settings: NodeSettings,
    level: &LevelSettings,
    cx: &mut Context<'_>,
    material_of: &mut dyn FnMut(gltf::Material<'_>, &mut Context<'_>) -> Result<u32, Error>,
) -> Result<Option<(Node, Vec<Vec3>)>, Error> {
    let normal_matrix = DMat3::from_mat4(world).inverse().transpose();
    let mirrored = DMat3::from_mat4(world).determinant() < 0.0;
    let uv_set = level.import.lightmap_uv_set;
    let mut out = Node {
        name: name.to_owned(),
        gltf_index: node_index,
        mesh_index: mesh.index(),
        positions: Vec::new(),
        normals: Vec::new(),
        lightmap_uvs: Some(Vec::new()),
        material_uvs: Some(Vec::new()),
        indices: Vec::new(),
        materials: Vec::new(),
        settings,
        sources: Vec::new(),
        mirrored,
        generated_lightmap_uvs: false,
    };
    let mut local: Vec<Vec3> = Vec::new();
    let (mut dropped_nonfinite, mut dropped_degenerate, mut missing_uv_prims) =
        (0usize, 0usize, 0usize);
    let mut had_triangles = false;
    for prim in mesh.primitives() {
        let pp = format!("/meshes/{}/primitives/{}", mesh.index(), prim.index());
        if !matches!(
            prim.mode(),
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            cx.warnings.push(
                &pp,
                format!("primitive mode {:?} is not triangles: skipped", prim.mode()),
            );
            continue;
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
            continue;
        }
        if prim.morph_targets().len() > 0 {
            cx.warnings
                .push(&pp, "morph targets ignored: the base geometry is baked");
        }
        let Some(pos_acc) = prim.get(&gltf::Semantic::Positions) else {
            cx.warnings.push(&pp, "primitive has no POSITION: skipped");
            continue;
        };
        let positions: Vec<[f32; 3]> = cx
            .read_floats(&pos_acc)
            .map_err(|e| e.at(format!("{pp}/attributes/POSITION")))?;
        let n = positions.len();
        let read_attr2 = |cx: &mut Context<'_>,
                          sem: gltf::Semantic,
                          label: &str|
         -> Result<Option<Vec<[f32; 2]>>, Error> {
            match prim.get(&sem) {
                Some(acc) => {
                    let v: Vec<[f32; 2]> = cx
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
                None => Ok(None),
            }
        };
        let lightmap_uv = read_attr2(
            cx,
            gltf::Semantic::TexCoords(uv_set),
            &format!("TEXCOORD_{uv_set}"),
        )?;
        let material_uv = read_attr2(cx, gltf::Semantic::TexCoords(0), "TEXCOORD_0")?;
        let normals = match prim.get(&gltf::Semantic::Normals) {
            Some(acc) => {
                let v: Vec<[f32; 3]> = cx
                    .read_floats(&acc)
                    .map_err(|e| e.at(format!("{pp}/attributes/NORMAL")))?;
                if v.len() != n {
                    return Err(Error::new(
                        ErrorKind::Malformed,
                        &cx.path,
                        format!("NORMAL has {} elements but POSITION has {n}", v.len()),
                    )
                    .at(format!("{pp}/attributes/NORMAL")));
                }
                Some(v)
            }
            None => None,
        };
        let raw_indices: Vec<u32> = match prim.indices() {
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
        let mut tris: Vec<[u32; 3]> = match prim.mode() {
            Mode::Triangles => raw_indices
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
            Mode::TriangleStrip => (2..raw_indices.len())
                .map(|i| {
                    if i % 2 == 0 {
                        [raw_indices[i - 2], raw_indices[i - 1], raw_indices[i]]
                    } else {
                        [raw_indices[i - 1], raw_indices[i - 2], raw_indices[i]]
                    }
                })
                .collect(),
            _ => (2..raw_indices.len())
                .map(|i| [raw_indices[i - 1], raw_indices[i], raw_indices[0]])
                .collect(),
        };
        if mirrored {
            for t in &mut tris {
                t.swap(1, 2);
            }
        }
        let material = material_of(prim.material(), cx)?;
        let world_pos: Vec<Vec3> = positions
            .iter()
            .map(|p| {
                world
                    .transform_point3(DVec3::from_array(p.map(f64::from)))
                    .as_vec3()
            })
            .collect();
        let keep = |t: &[u32; 3]| -> Result<(), bool> {
            let [a, b, c] = t.map(|i| world_pos[i as usize]);
            if !(a.is_finite() && b.is_finite() && c.is_finite()) {
                return Err(true);
            }
            let area2 = (b - a).as_dvec3().cross((c - a).as_dvec3()).length();
            let scale = (b - a).length().max((c - a).length()).max((c - b).length()) as f64;
            if area2 <= 1e-12 * scale * scale || area2 == 0.0 {
                Err(false)
            } else {
                Ok(())
            }
        };
        let before = tris.len();
        tris.retain(|t| match keep(t) {
            Ok(()) => true,
            Err(true) => {
                dropped_nonfinite += 1;
                false
            }
            Err(false) => {
                dropped_degenerate += 1;
                false
            }
        });
        had_triangles |= before > 0;
        if tris.is_empty() {
            continue;
        }
        if lightmap_uv.is_none() {
            missing_uv_prims += 1;
        }
        let transform_normal = |v: [f32; 3]| {
            (normal_matrix * DVec3::from_array(v.map(f64::from)))
                .as_vec3()
                .normalize_or_zero()
        };
        // Append: with normals, shared vertices; without, flat normals (glTF: "client implementations
        // MUST calculate flat normals"), so each triangle gets its own three vertices.
        let base_uv = |uv: &Option<Vec<[f32; 2]>>, i: u32| {
            uv.as_ref().map(|v| Vec2::from_array(v[i as usize]))
        };
        let primitive = prim.index() as u32;
        let push_vertex = |out: &mut Node, local: &mut Vec<Vec3>, i: u32, normal: Vec3| {
            out.positions.push(world_pos[i as usize]);
            local.push(Vec3::from_array(positions[i as usize]));
            out.sources.push(VertexSource {
                primitive,
                vertex: i,
            });
            out.normals.push(normal);
            if let (Some(dst), Some(uv)) = (out.lightmap_uvs.as_mut(), base_uv(&lightmap_uv, i)) {
                dst.push(uv);
            }
            if let (Some(dst), Some(uv)) = (out.material_uvs.as_mut(), base_uv(&material_uv, i)) {
                dst.push(uv);
            }
        };
        if lightmap_uv.is_none() {
            out.lightmap_uvs = None;
        }
        if material_uv.is_none() {
            out.material_uvs = None;
        }
        match &normals {
            Some(normals) => {
                let mut remap = vec![u32::MAX; n];
                let mut bad_normals = 0;
                for t in &tris {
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
                            push_vertex(&mut out, &mut local, i, nrm);
                        }
                        out_t[k] = remap[i as usize];
                    }
                    out.indices.push(out_t);
                    out.materials.push(material);
                }
                if bad_normals > 0 {
                    cx.warnings.push(
                        &pp,
                        format!(
                            "{bad_normals} zero or non-finite normal(s) replaced by the face normal"
                        ),
                    );
                }
            }
            None => {
                for t in &tris {
                    let face = face_normal(t.map(|i| world_pos[i as usize]));
                    let start = out.positions.len() as u32;
                    for &i in t {
                        push_vertex(&mut out, &mut local, i, face);
                    }
                    out.indices.push([start, start + 1, start + 2]);
                    out.materials.push(material);
                }
            }
        }
    }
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
    let subject = format!("node {name:?}");
    if dropped_nonfinite > 0 {
        cx.warnings.push(
            &subject,
            format!("{dropped_nonfinite} triangle(s) with NaN or infinite positions dropped"),
        );
    }
    if dropped_degenerate > 0 {
        cx.warnings.push(
            &subject,
            format!("{dropped_degenerate} degenerate (zero-area) triangle(s) dropped"),
        );
    }
    if out.indices.is_empty() {
        if had_triangles {
            cx.warnings
                .push(&subject, "no valid triangles left: node skipped");
        }
        return Ok(None);
    }
    let generate = level.import.generate_lightmap_uvs;
    if out.lightmap_uvs.is_none()
        && out.settings.receive
        && generate == crate::settings::GenerateLightmapUvs::Never
    {
        let detail = if missing_uv_prims > 0 {
            format!("{missing_uv_prims} primitive(s) have")
        } else {
            "its primitives have".to_owned()
        };
        cx.warnings.push(&subject, format!("no lightmap UVs (TEXCOORD_{uv_set}): {detail} none, so the node casts light but is not baked ([import] generate_lightmap_uvs = \"never\")"));
    }
    if let Some(uvs) = &out.lightmap_uvs
        && uvs.iter().any(|uv| !uv.is_finite())
    {
        let what = match generate {
            crate::settings::GenerateLightmapUvs::Never => "the node is not baked",
            _ => "lightmap UVs are generated instead",
        };
        cx.warnings.push(
            &subject,
            format!("TEXCOORD_{uv_set} has NaN or infinite values: {what}"),
        );
        out.lightmap_uvs = None;
    }
    Ok(Some((out, local)))
}

fn face_normal([a, b, c]: [Vec3; 3]) -> Vec3 {
    (b - a).cross(c - a).normalize_or(Vec3::Y)
}

/// Whether light `index` has a type Kiln knows (the wrapper's `kind()` unwraps it); unknown types
/// are warned about by `validate` and the light is ignored, as KHR_lights_punctual asks.
fn light_type_known(doc: &gltf::Document, index: usize) -> bool {
    doc.as_json()
        .extensions
        .as_ref()
        .and_then(|e| e.khr_lights_punctual.as_ref())
        .and_then(|l| l.lights.get(index))
        .is_some_and(|l| matches!(l.type_, gltf::json::validation::Checked::Valid(_)))
}
