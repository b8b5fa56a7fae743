//! glTF 2.0 import: `.gltf` (external or data-URI buffers and images) and `.glb` into [`Scene`].

use std::collections::BTreeMap;
use std::path::Path;

use glam::{DMat4, DVec3};

use crate::context::Context;
use crate::error::{Error, ErrorKind, Warnings};
use crate::files::FileAccess;
use crate::image;
use crate::mesh::{Instance, read_mesh_instance};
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
    warn_ignored(doc, &mut cx);
    let roots = root_nodes(doc, &mut cx);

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
        // One mesh instance per instance of EXT_mesh_gpu_instancing (else the node itself).
        let json = value.pointer(&pointer);
        for (name, world) in crate::instancing::instances(&mut cx, &pointer, json, &name, world)? {
            let instance = Instance {
                name: &name,
                node_index: node.index(),
                world,
                settings: node_settings.clone(),
            };
            if let Some((out, local)) =
                read_mesh_instance(&mesh, instance, &settings, &mut cx, &mut material_of)?
            {
                nodes.push(out);
                local_positions.push(local);
            }
        }
    }

    warn_names_and_overrides(&nodes, &lights, &settings, &mut cx);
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

/// Warns about what the bake ignores: animations and skins.
fn warn_ignored(doc: &gltf::Document, cx: &mut Context<'_>) {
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
}

/// Which nodes to instantiate: the default scene's, else the first scene's, else every root
/// node (with a warning).
fn root_nodes<'a>(doc: &'a gltf::Document, cx: &mut Context<'_>) -> Vec<gltf::Node<'a>> {
    match doc.default_scene().or_else(|| doc.scenes().next()) {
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
    }
}

/// Warns about node names used twice and `[lights]` overrides that match no light.
fn warn_names_and_overrides(
    nodes: &[Node],
    lights: &[Light],
    settings: &LevelSettings,
    cx: &mut Context<'_>,
) {
    let mut names = BTreeMap::<&str, usize>::new();
    for n in nodes {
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
        .filter(|(n, _)| !lights.iter().any(|l| &l.name == *n))
    {
        cx.warnings.push(
            "[lights]",
            format!("override for {name:?} matches no light"),
        );
    }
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
