//! The imported level as plain data: what the bake needs, and nothing of glTF.

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::Warning;
use crate::settings::{LevelSettings, NodeSettings};

/// A level, imported: every mesh instance in world space, its materials, textures and lights.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Every node of the scene that has a mesh, in scene traversal order (depth first, children in
    /// file order). Each is an instance with its own world-space geometry and lightmap region.
    pub nodes: Vec<Node>,
    /// Materials referenced by `Node::materials`. The last entry is the glTF default material.
    pub materials: Vec<Material>,
    /// Decoded textures referenced by materials.
    pub textures: Vec<Texture>,
    /// Punctual lights placed by nodes.
    pub lights: Vec<Light>,
    /// How many distinct glTF meshes the nodes instantiate.
    pub mesh_count: usize,
    /// Level settings (the sidecar `<stem>.kiln.toml`, or defaults).
    pub settings: LevelSettings,
    /// Problems that did not stop the import, in the order found.
    pub warnings: Vec<Warning>,
    /// Every file the import read: the level itself, its sidecar if present, and the external
    /// buffers and images its URIs name (sorted, no duplicates). Saving any of them changes the
    /// level; `import_bytes` lists only the files behind URIs.
    pub files: Vec<std::path::PathBuf>,
}

impl Scene {
    /// Total triangle count over all nodes.
    pub fn triangle_count(&self) -> usize {
        self.nodes.iter().map(|n| n.indices.len()).sum()
    }

    /// The scene-wide id of each node's first triangle: node `n`'s triangle `k` is
    /// `triangle_offsets()[n] + k`. Every stage (raster, trace, bake) numbers triangles this way.
    pub fn triangle_offsets(&self) -> Vec<u32> {
        let mut acc = 0u32;
        self.nodes
            .iter()
            .map(|n| {
                let first = acc;
                acc += n.indices.len() as u32;
                first
            })
            .collect()
    }

    /// Axis-aligned bounds of every vertex of every node, or `None` for an empty scene.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self.nodes.iter().flat_map(|n| n.positions.iter().copied());
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }
}

/// One mesh instance, in world space.
///
/// Triangles are counter-clockwise when seen from their front side, also for nodes whose world
/// transform mirrors (negative determinant): the importer flips their winding.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// The glTF node's name, or `node<index>` when it has none.
    pub name: String,
    /// Index of the glTF node.
    pub gltf_index: usize,
    /// Index of the glTF mesh it instantiates.
    pub mesh_index: usize,
    /// World-space vertex positions.
    pub positions: Vec<Vec3>,
    /// World-space unit shading normals, one per vertex (flat normals when the file has none).
    pub normals: Vec<Vec3>,
    /// Lightmap UVs (`TEXCOORD_1` by default), one per vertex; `None` when the mesh has none.
    pub lightmap_uvs: Option<Vec<Vec2>>,
    /// Material UVs (`TEXCOORD_0`), one per vertex, when the mesh has them.
    pub material_uvs: Option<Vec<Vec2>>,
    /// Triangles as vertex indices.
    pub indices: Vec<[u32; 3]>,
    /// Material index per triangle, into `Scene::materials`.
    pub materials: Vec<u32>,
    /// Per-node settings from `extras.kiln`.
    pub settings: NodeSettings,
}

/// How a material's alpha is used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum AlphaMode {
    /// Alpha is ignored: the surface is opaque.
    Opaque,
    /// Alpha below the cutoff makes the surface invisible (rays pass).
    Mask {
        /// The alpha cutoff (glTF default 0.5).
        cutoff: f32,
    },
    /// Blended transparency. The bake treats it as opaque and warns.
    Blend,
}

/// A reference to a texture with the UV set it is sampled with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TextureRef {
    /// Index into `Scene::textures`.
    pub texture: u32,
    /// Which `TEXCOORD_n` set samples it (`KHR_texture_transform`'s `texCoord` when it sets one).
    pub tex_coord: u32,
    /// `KHR_texture_transform` as the 2x3 matrix `[a, b, c, d, e, f]` applied to the UV:
    /// `u' = a u + b v + c`, `v' = d u + e v + f`; the identity without the extension.
    pub transform: [f32; 6],
}

impl TextureRef {
    /// No transform.
    pub const IDENTITY: [f32; 6] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

    /// The matrix of `KHR_texture_transform` (translation * rotation * scale, the spec's order):
    /// `u' = sx cos(r) u + sy sin(r) v + ox`, `v' = -sx sin(r) u + sy cos(r) v + oy`.
    pub fn transform_matrix(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> [f32; 6] {
        let (s, c) = rotation.sin_cos();
        [
            scale[0] * c,
            scale[1] * s,
            offset[0],
            -scale[0] * s,
            scale[1] * c,
            offset[1],
        ]
    }

    /// `uv` through [`Self::transform`]: where the texture is sampled.
    pub fn apply(&self, uv: glam::Vec2) -> glam::Vec2 {
        let m = &self.transform;
        glam::Vec2::new(
            m[0] * uv.x + m[1] * uv.y + m[2],
            m[3] * uv.x + m[4] * uv.y + m[5],
        )
    }
}

/// The parts of a glTF material that affect baked lighting.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// The glTF material name, for messages.
    pub name: String,
    /// Linear RGBA base colour factor.
    pub base_color: [f32; 4],
    /// Base colour texture (sRGB decoded to linear at import), multiplied by `base_color`.
    pub base_color_texture: Option<TextureRef>,
    /// Alpha mode and cutoff.
    pub alpha_mode: AlphaMode,
    /// Whether back faces are front faces too.
    pub double_sided: bool,
    /// Linear emitted radiance factor, `emissiveFactor * KHR_materials_emissive_strength`.
    pub emissive: [f32; 3],
    /// Emissive texture (sRGB decoded), multiplied by `emissive`.
    pub emissive_texture: Option<TextureRef>,
}

impl Material {
    /// The glTF default material: white, opaque, single-sided, not emissive.
    pub fn gltf_default() -> Self {
        Material {
            name: "default".into(),
            base_color: [1.0; 4],
            base_color_texture: None,
            alpha_mode: AlphaMode::Opaque,
            double_sided: false,
            emissive: [0.0; 3],
            emissive_texture: None,
        }
    }
}

/// Texture addressing along one axis, as glTF samplers define it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wrap {
    /// Clamp to the edge texel.
    Clamp,
    /// Repeat.
    Repeat,
    /// Mirrored repeat.
    Mirror,
}

/// A decoded texture: linear RGBA in `[0, 1]`, row 0 is `v = 0` (the image's first row).
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// Row-major linear RGBA texels.
    pub texels: Vec<[f32; 4]>,
    /// Addressing along u and v.
    pub wrap: [Wrap; 2],
}

impl Texture {
    /// Bilinear sample at `uv` with the texture's wrap modes (GPU convention:
    /// `x = u * width - 0.5`).
    pub fn sample(&self, uv: Vec2) -> [f32; 4] {
        let fetch = |x: i64, y: i64| {
            let x = wrap_index(x, self.width as i64, self.wrap[0]);
            let y = wrap_index(y, self.height as i64, self.wrap[1]);
            self.texels[(y * self.width as i64 + x) as usize]
        };
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        if !x.is_finite() || !y.is_finite() {
            return fetch(0, 0);
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let (a, b, c, d) = (
            fetch(x0, y0),
            fetch(x0 + 1, y0),
            fetch(x0, y0 + 1),
            fetch(x0 + 1, y0 + 1),
        );
        std::array::from_fn(|i| {
            let top = a[i] + (b[i] - a[i]) * fx;
            let bottom = c[i] + (d[i] - c[i]) * fx;
            top + (bottom - top) * fy
        })
    }
}

fn wrap_index(i: i64, n: i64, wrap: Wrap) -> i64 {
    match wrap {
        Wrap::Clamp => i.clamp(0, n - 1),
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::Mirror => {
            let period = 2 * n;
            let m = i.rem_euclid(period);
            if m < n { m } else { period - 1 - m }
        }
    }
}

/// Whether a light's direct contribution is in the lightmap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LightMode {
    /// Direct and indirect light are baked.
    #[default]
    Baked,
    /// Only the bounced light is baked; the runtime adds the direct part.
    Indirect,
}

/// The kind of a punctual light, with its shape parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    /// Infinitely far; `intensity` is illuminance in lux (lm/m^2).
    Directional {
        /// Angular radius of the light's disc in radians (the sun: 0.27 degrees).
        angular_radius: f32,
    },
    /// `intensity` is luminous intensity in candela (lm/sr).
    Point,
    /// A point light limited to a cone; `intensity` in candela.
    Spot {
        /// Angle from the axis where falloff starts, radians.
        inner_cone_angle: f32,
        /// Angle from the axis where the light reaches zero, radians.
        outer_cone_angle: f32,
    },
}

/// A `KHR_lights_punctual` light, placed in world space.
#[derive(Debug, Clone, PartialEq)]
pub struct Light {
    /// Name of the light (the glTF light's name, else the node's name).
    pub name: String,
    /// Shape.
    pub kind: LightKind,
    /// Linear RGB colour.
    pub color: [f32; 3],
    /// Intensity in the extension's units (lux for directional, candela otherwise).
    pub intensity: f32,
    /// Range past which the light is zero (`None`: infinite).
    pub range: Option<f32>,
    /// World position (unused for directional lights).
    pub position: Vec3,
    /// Unit world direction the light points in (the node's -Z).
    pub direction: Vec3,
    /// Baked or indirect-only.
    pub mode: LightMode,
}
