//! Canonical content digests: BLAKE3 over what affects lighting, independent of how it was saved.
//!
//! The encoding is of the imported data, never of file bytes, so JSON key order, whitespace,
//! `.gltf` against `.glb`, data URIs against external files, and index buffers against unindexed
//! triangles with the same corners all give the same digest.
//!
//! ```text
//! node digest  = BLAKE3("kiln.node.v1" | per triangle: 3 x (position, normal, lightmap uv,
//!                material uv) | material digest per triangle | node settings
//!                [| for generated lightmap UVs: mirrored, per corner its glTF primitive and vertex])
//! level digest = BLAKE3("kiln.level.v1" | layout and import settings | lighting sections of the
//!                sidecar | node digests in scene order | lights)
//! ```
//!
//! Every value is written little-endian with a length prefix for sequences and strings; floats by
//! their bits after mapping `-0.0` to `0.0`. Triangles are written by their corner values, not by
//! index, so that the same triangles indexed differently hash the same. Names are not hashed:
//! renaming a node does not change its lighting. (The manifest that lists names is keyed by later
//! stages separately.)

use crate::model::{
    AlphaMode, Light, LightKind, LightMode, Material, Node, Scene, Texture, TextureRef, Wrap,
};

/// A BLAKE3 digest as 64 lowercase hex characters.
pub type DigestHex = String;

/// Streams canonical values into BLAKE3.
struct Canon(blake3::Hasher);

impl Canon {
    fn new(domain: &str) -> Self {
        let mut c = Canon(blake3::Hasher::new());
        c.str(domain);
        c
    }
    fn u32(&mut self, v: u32) {
        self.0.update(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.update(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        let v = if v == 0.0 { 0.0 } else { v };
        self.0.update(&v.to_bits().to_le_bytes());
    }
    fn f32s(&mut self, v: &[f32]) {
        for &x in v {
            self.f32(x);
        }
    }
    fn bool(&mut self, v: bool) {
        self.0.update(&[v as u8]);
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.0.update(s.as_bytes());
    }
    fn opt<T>(&mut self, v: Option<T>, f: impl FnOnce(&mut Self, T)) {
        self.bool(v.is_some());
        if let Some(v) = v {
            f(self, v);
        }
    }
    fn finish(self) -> DigestHex {
        self.0.finalize().to_hex().to_string()
    }
}

/// The digest of one texture's decoded texels and addressing.
pub fn texture_digest(t: &Texture) -> DigestHex {
    let mut c = Canon::new("kiln.texture.v1");
    c.u32(t.width);
    c.u32(t.height);
    for w in t.wrap {
        c.u32(match w {
            Wrap::Clamp => 0,
            Wrap::Repeat => 1,
            Wrap::Mirror => 2,
        });
    }
    for p in &t.texels {
        c.f32s(p);
    }
    c.finish()
}

/// The digest of a material, including the texels of its textures.
pub fn material_digest(m: &Material, textures: &[Texture]) -> DigestHex {
    let mut c = Canon::new("kiln.material.v2");
    c.f32s(&m.base_color);
    let tex = |c: &mut Canon, r: Option<TextureRef>| {
        c.opt(r, |c, r| {
            c.u32(r.tex_coord);
            c.f32s(&r.transform);
            c.str(&texture_digest(&textures[r.texture as usize]));
        })
    };
    tex(&mut c, m.base_color_texture);
    match m.alpha_mode {
        AlphaMode::Opaque => c.u32(0),
        AlphaMode::Mask { cutoff } => {
            c.u32(1);
            c.f32(cutoff);
        }
        AlphaMode::Blend => c.u32(2),
    }
    c.bool(m.double_sided);
    c.f32s(&m.emissive);
    tex(&mut c, m.emissive_texture);
    c.finish()
}

/// The digest of one node: its world-space triangles, their materials and its settings.
pub fn node_digest(n: &Node, material_digests: &[DigestHex]) -> DigestHex {
    let mut c = Canon::new("kiln.node.v1");
    c.u64(n.indices.len() as u64);
    for (t, &m) in n.indices.iter().zip(&n.materials) {
        for &i in t {
            let i = i as usize;
            c.f32s(&n.positions[i].to_array());
            c.f32s(&n.normals[i].to_array());
            c.opt(n.lightmap_uvs.as_ref(), |c, uv| c.f32s(&uv[i].to_array()));
            c.opt(n.material_uvs.as_ref(), |c, uv| c.f32s(&uv[i].to_array()));
        }
        c.str(&material_digests[m as usize]);
    }
    // Settings through their JSON form: serde_json writes struct fields in declaration order.
    c.str(&serde_json::to_string(&n.settings).expect("settings serialize"));
    // Generated UVs go out to the game in the glTF's numbering (`unwrap::generated_uvs`): for
    // those nodes, where each corner came from is content too.
    if n.generated_lightmap_uvs {
        c.str("generated lightmap uvs");
        c.bool(n.mirrored);
        for t in &n.indices {
            for &i in t {
                let s = n.sources[i as usize];
                c.u32(s.primitive);
                c.u32(s.vertex);
            }
        }
    }
    c.finish()
}

fn light_digest(c: &mut Canon, l: &Light) {
    match l.kind {
        LightKind::Directional { angular_radius } => {
            c.u32(0);
            c.f32(angular_radius);
        }
        LightKind::Point => c.u32(1),
        LightKind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } => {
            c.u32(2);
            c.f32(inner_cone_angle);
            c.f32(outer_cone_angle);
        }
    }
    c.f32s(&l.color);
    c.f32(l.intensity);
    c.opt(l.range, |c, r| c.f32(r));
    c.f32s(&l.position.to_array());
    c.f32s(&l.direction.to_array());
    c.u32(match l.mode {
        LightMode::Baked => 0,
        LightMode::Indirect => 1,
    });
}

/// Canonical text of a TOML value: keys sorted (toml's tables are ordered maps), no whitespace.
fn canonical_toml(v: &toml::Value) -> String {
    serde_json::to_string(v).expect("TOML values serialize to JSON")
}

/// Per-node digests (in `scene.nodes` order) and the level digest.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SceneDigests {
    /// The digest of the whole level.
    pub level: DigestHex,
    /// One digest per node.
    pub nodes: Vec<DigestHex>,
}

/// Computes every digest of `scene`.
pub fn digest(scene: &Scene) -> SceneDigests {
    digest_with(scene, &scene.settings)
}

/// Every digest of `scene` under level settings `s` (a scene whose own settings lack the
/// sidecar's stage sections, as in the import job's artifact).
pub fn digest_with(scene: &Scene, s: &crate::settings::LevelSettings) -> SceneDigests {
    let materials: Vec<DigestHex> = scene
        .materials
        .iter()
        .map(|m| material_digest(m, &scene.textures))
        .collect();
    let nodes: Vec<DigestHex> = scene
        .nodes
        .iter()
        .map(|n| node_digest(n, &materials))
        .collect();
    let mut c = Canon::new("kiln.level.v1");
    c.str(&serde_json::to_string(&s.import).expect("serialize"));
    c.str(&serde_json::to_string(&s.layout).expect("serialize"));
    for section in crate::settings::LIGHTING_SECTIONS {
        c.opt(s.stages.get(*section), |c, v| c.str(&canonical_toml(v)));
    }
    c.u64(nodes.len() as u64);
    for d in &nodes {
        c.str(d);
    }
    c.u64(scene.lights.len() as u64);
    for l in &scene.lights {
        light_digest(&mut c, l);
    }
    SceneDigests {
        level: c.finish(),
        nodes,
    }
}
