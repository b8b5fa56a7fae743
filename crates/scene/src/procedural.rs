//! Procedural test levels, written as real glTF files.
//!
//! Tests, benchmarks and the bundled example project build their scenes here and write them as
//! `.gltf` (data-URI or external buffer) or `.glb`, so that everything downstream goes through
//! the same importer as an artist's file. Each builder documents the numbers a test can derive
//! by hand (charts, covered texels).

use std::f32::consts::{PI, TAU};
use std::path::Path;

use serde_json::{Value, json};

/// One triangle primitive.
#[derive(Debug, Clone, Default)]
pub struct Primitive {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Vertex normals (omit for flat normals).
    pub normals: Option<Vec<[f32; 3]>>,
    /// Material UVs (`TEXCOORD_0`).
    pub uv0: Option<Vec<[f32; 2]>>,
    /// Lightmap UVs (`TEXCOORD_1`).
    pub uv1: Option<Vec<[f32; 2]>>,
    /// Triangle indices (omit for non-indexed triangles).
    pub indices: Option<Vec<u32>>,
    /// Material index.
    pub material: Option<usize>,
}

/// A node placing a mesh (or a light) in the scene.
#[derive(Debug, Clone)]
pub struct NodeSpec {
    /// Node name.
    pub name: String,
    /// Mesh index, if any.
    pub mesh: Option<usize>,
    /// Light index (`KHR_lights_punctual`), if any.
    pub light: Option<usize>,
    /// Translation.
    pub translation: [f32; 3],
    /// Rotation quaternion (x, y, z, w).
    pub rotation: [f32; 4],
    /// Scale.
    pub scale: [f32; 3],
    /// `extras` (e.g. `{"kiln": {"resolution": 16}}`).
    pub extras: Option<Value>,
}

impl NodeSpec {
    /// A node at the origin placing mesh `mesh`.
    pub fn mesh(name: &str, mesh: usize) -> Self {
        NodeSpec {
            name: name.into(),
            mesh: Some(mesh),
            light: None,
            translation: [0.0; 3],
            rotation: [0.0, 0.0, 0.0, 1.0],
            scale: [1.0; 3],
            extras: None,
        }
    }

    /// Sets `extras.kiln.resolution`.
    pub fn resolution(mut self, r: u32) -> Self {
        self.extras = Some(json!({"kiln": {"resolution": r}}));
        self
    }
}

/// Builds a glTF document from meshes, materials, lights and nodes.
#[derive(Debug, Clone, Default)]
pub struct GltfBuilder {
    /// Meshes, each a list of primitives.
    pub meshes: Vec<(String, Vec<Primitive>)>,
    /// Material JSON objects.
    pub materials: Vec<Value>,
    /// `KHR_lights_punctual` light JSON objects.
    pub lights: Vec<Value>,
    /// Nodes; all are roots of the one scene.
    pub nodes: Vec<NodeSpec>,
}

impl GltfBuilder {
    /// Adds a mesh of one primitive; returns its index.
    pub fn add_mesh(&mut self, name: &str, prim: Primitive) -> usize {
        self.meshes.push((name.into(), vec![prim]));
        self.meshes.len() - 1
    }

    /// The glTF JSON and its binary buffer (buffer 0 has no `uri` yet).
    pub fn build(&self) -> (Value, Vec<u8>) {
        let mut bin: Vec<u8> = Vec::new();
        let mut views = Vec::new();
        let mut accessors = Vec::new();
        let mut push = |bin: &mut Vec<u8>,
                        data: Vec<u8>,
                        count: usize,
                        ty: &str,
                        component: u32,
                        minmax: Option<(Vec<f32>, Vec<f32>)>| {
            while !bin.len().is_multiple_of(4) {
                bin.push(0);
            }
            views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len()}));
            bin.extend_from_slice(&data);
            let mut acc = json!({"bufferView": views.len() - 1, "componentType": component, "count": count, "type": ty});
            if let Some((min, max)) = minmax {
                acc["min"] = json!(min);
                acc["max"] = json!(max);
            }
            accessors.push(acc);
            accessors.len() - 1
        };
        let floats = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
        let mut meshes = Vec::new();
        for (name, prims) in &self.meshes {
            let mut out = Vec::new();
            for p in prims {
                let flat: Vec<f32> = p.positions.iter().flatten().copied().collect();
                let min = (0..3)
                    .map(|c| {
                        p.positions
                            .iter()
                            .map(|v| v[c])
                            .fold(f32::INFINITY, f32::min)
                    })
                    .collect();
                let max = (0..3)
                    .map(|c| {
                        p.positions
                            .iter()
                            .map(|v| v[c])
                            .fold(f32::NEG_INFINITY, f32::max)
                    })
                    .collect();
                let mut attrs = serde_json::Map::new();
                attrs.insert(
                    "POSITION".into(),
                    json!(push(
                        &mut bin,
                        floats(&flat),
                        p.positions.len(),
                        "VEC3",
                        5126,
                        Some((min, max))
                    )),
                );
                if let Some(n) = &p.normals {
                    attrs.insert(
                        "NORMAL".into(),
                        json!(push(
                            &mut bin,
                            floats(&n.concat()),
                            n.len(),
                            "VEC3",
                            5126,
                            None
                        )),
                    );
                }
                if let Some(uv) = &p.uv0 {
                    attrs.insert(
                        "TEXCOORD_0".into(),
                        json!(push(
                            &mut bin,
                            floats(&uv.concat()),
                            uv.len(),
                            "VEC2",
                            5126,
                            None
                        )),
                    );
                }
                if let Some(uv) = &p.uv1 {
                    attrs.insert(
                        "TEXCOORD_1".into(),
                        json!(push(
                            &mut bin,
                            floats(&uv.concat()),
                            uv.len(),
                            "VEC2",
                            5126,
                            None
                        )),
                    );
                }
                let mut prim = json!({"attributes": attrs});
                if let Some(idx) = &p.indices {
                    let data = idx.iter().flat_map(|i| i.to_le_bytes()).collect();
                    prim["indices"] = json!(push(&mut bin, data, idx.len(), "SCALAR", 5125, None));
                }
                if let Some(m) = p.material {
                    prim["material"] = json!(m);
                }
                out.push(prim);
            }
            meshes.push(json!({"name": name, "primitives": out}));
        }
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let nodes: Vec<Value> = self
            .nodes
            .iter()
            .map(|n| {
                let mut v = json!({"name": n.name, "translation": n.translation, "rotation": n.rotation, "scale": n.scale});
                if let Some(m) = n.mesh {
                    v["mesh"] = json!(m);
                }
                if let Some(l) = n.light {
                    v["extensions"] = json!({"KHR_lights_punctual": {"light": l}});
                }
                if let Some(e) = &n.extras {
                    v["extras"] = e.clone();
                }
                v
            })
            .collect();
        let mut root = json!({
            "asset": {"version": "2.0", "generator": "kiln procedural"},
            "scene": 0,
            "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
            "nodes": nodes,
            "meshes": meshes,
            "accessors": accessors,
            "bufferViews": views,
            "buffers": [{"byteLength": bin.len()}],
        });
        if !self.materials.is_empty() {
            root["materials"] = json!(self.materials);
        }
        if !self.lights.is_empty() {
            root["extensionsUsed"] = json!(["KHR_lights_punctual"]);
            root["extensions"] = json!({"KHR_lights_punctual": {"lights": self.lights}});
        }
        (root, bin)
    }

    /// `.gltf` with the buffer as a base64 data URI.
    pub fn to_gltf_embedded(&self) -> Vec<u8> {
        use base64::Engine as _;
        let (mut root, bin) = self.build();
        root["buffers"][0]["uri"] = json!(format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&bin)
        ));
        serde_json::to_vec_pretty(&root).expect("JSON serializes")
    }

    /// `.glb` with the buffer in the binary chunk.
    pub fn to_glb(&self) -> Vec<u8> {
        let (root, bin) = self.build();
        let mut json_bytes = serde_json::to_vec(&root).expect("JSON serializes");
        while json_bytes.len() % 4 != 0 {
            json_bytes.push(b' ');
        }
        let total = 12 + 8 + json_bytes.len() + 8 + bin.len();
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&json_bytes);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
        out
    }

    /// Writes `path` (`.glb` or `.gltf` with an embedded buffer, by extension).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let bytes = if path.extension().is_some_and(|e| e == "glb") {
            self.to_glb()
        } else {
            self.to_gltf_embedded()
        };
        std::fs::write(path, bytes)
    }
}

/// A white material JSON object with the given linear base colour and emission.
pub fn material(name: &str, base: [f32; 3], emissive: [f32; 3], double_sided: bool) -> Value {
    json!({
        "name": name,
        "pbrMetallicRoughness": {"baseColorFactor": [base[0], base[1], base[2], 1.0], "metallicFactor": 0.0},
        "emissiveFactor": emissive,
        "doubleSided": double_sided,
    })
}

/// A unit quad in the XZ plane facing +Y, centred at the origin, lightmap UVs filling `[0, 1]^2`:
/// one chart; at resolution `r`, exactly `r * r` covered texels.
pub fn quad() -> Primitive {
    Primitive {
        positions: vec![
            [-0.5, 0.0, -0.5],
            [0.5, 0.0, -0.5],
            [0.5, 0.0, 0.5],
            [-0.5, 0.0, 0.5],
        ],
        normals: Some(vec![[0.0, 1.0, 0.0]; 4]),
        uv0: Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
        uv1: Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
        // Counter-clockwise seen from +Y: (0,0,-0.5)->(0.5,0,0.5) etc.
        indices: Some(vec![0, 2, 1, 0, 3, 2]),
        material: None,
    }
}

/// An open quad scene: one node "quad" at resolution `r`.
pub fn open_quad(r: u32) -> GltfBuilder {
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("quad", quad());
    b.nodes.push(NodeSpec::mesh("quad", m).resolution(r));
    b
}

/// A unit cube with hard edges (flat normals, 24 vertices) and one lightmap chart per face,
/// laid out on a 3x2 grid of cells; each face's chart spans `[cell + 2/48, cell + 14/48]`, so at
/// resolution 48 every face covers exactly 12 x 12 texels (864 in all, 6 charts).
pub fn hard_box() -> Primitive {
    let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
        ([1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
        ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
        ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    ];
    let mut p = Primitive {
        normals: Some(vec![]),
        uv1: Some(vec![]),
        indices: Some(vec![]),
        ..Default::default()
    };
    for (k, (n, t, b)) in faces.iter().enumerate() {
        let (cx, cy) = ((k % 3) as f32 / 3.0, (k / 3) as f32 / 2.0);
        let base = p.positions.len() as u32;
        for (su, sv) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            let pos = [0, 1, 2].map(|i| 0.5 * n[i] + (su - 0.5) * t[i] + (sv - 0.5) * b[i]);
            p.positions.push(pos);
            p.normals.as_mut().unwrap().push(*n);
            // 12 texels of 48 across, starting 2 texels into the cell; v grows down the image,
            // so the face's +b direction maps to decreasing v.
            let u = cx + (2.0 + 12.0 * su) / 48.0;
            let v = cy + (2.0 + 12.0 * (1.0 - sv)) / 48.0;
            p.uv1.as_mut().unwrap().push([u, v]);
        }
        // t x b = n, so (0, 1, 2) is counter-clockwise seen from outside.
        p.indices
            .as_mut()
            .unwrap()
            .extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    p
}

/// An open cylinder (radius 0.5, height 1, `segments` around) with smooth normals whose lightmap
/// UVs are cut along one vertical line: `u = i / segments` (vertices at `u = 0` and `u = 1` share
/// a position) and `v` in `[0, 0.5]`. One chart; at resolution `r` (a multiple of 2), exactly
/// `r * r / 2` covered texels; one seam of `rings` edges with smooth normals across it.
pub fn cut_cylinder(segments: u32, rings: u32) -> Primitive {
    let mut p = Primitive {
        normals: Some(vec![]),
        uv1: Some(vec![]),
        indices: Some(vec![]),
        ..Default::default()
    };
    for j in 0..=rings {
        for i in 0..=segments {
            let a = TAU * (i % segments) as f32 / segments as f32;
            let (s, c) = a.sin_cos();
            let y = j as f32 / rings as f32 - 0.5;
            p.positions.push([0.5 * c, y, 0.5 * s]);
            p.normals.as_mut().unwrap().push([c, 0.0, s]);
            p.uv1.as_mut().unwrap().push([
                i as f32 / segments as f32,
                0.5 * (1.0 - j as f32 / rings as f32),
            ]);
        }
    }
    let row = segments + 1;
    for j in 0..rings {
        for i in 0..segments {
            let (a, b, c, d) = (
                j * row + i,
                j * row + i + 1,
                (j + 1) * row + i + 1,
                (j + 1) * row + i,
            );
            // Outward-facing: seen from outside, (a, d, c) is counter-clockwise.
            p.indices.as_mut().unwrap().extend([a, d, c, a, c, b]);
        }
    }
    p
}

/// A closed UV sphere of radius 1 with `segments` around and `rings` from pole to pole, normals
/// pointing inward and triangles facing inward (seen from the centre they are counter-clockwise).
/// Lightmap UVs are the lat-long map `u = i / segments`, `v = j / rings`: one chart, and at
/// resolution `segments` with `rings == segments` every texel is one lat-long cell, so all
/// `segments^2` texels are covered.
pub fn inward_sphere(segments: u32, rings: u32) -> Primitive {
    let mut p = Primitive {
        normals: Some(vec![]),
        uv1: Some(vec![]),
        indices: Some(vec![]),
        ..Default::default()
    };
    for j in 0..=rings {
        let theta = PI * j as f32 / rings as f32;
        for i in 0..=segments {
            let phi = TAU * (i % segments) as f32 / segments as f32;
            let d = [
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            ];
            p.positions.push(d);
            p.normals.as_mut().unwrap().push(d.map(|x| -x));
            p.uv1
                .as_mut()
                .unwrap()
                .push([i as f32 / segments as f32, j as f32 / rings as f32]);
        }
    }
    let row = segments + 1;
    for j in 0..rings {
        for i in 0..segments {
            let (a, b, c, d) = (
                j * row + i,
                j * row + i + 1,
                (j + 1) * row + i + 1,
                (j + 1) * row + i,
            );
            // Outward winding would be (a, b, c); inward is the reverse. Skip the degenerate
            // triangle of each quad at the poles.
            if j != 0 {
                p.indices.as_mut().unwrap().extend([a, b, c]);
            }
            if j != rings - 1 {
                p.indices.as_mut().unwrap().extend([a, c, d]);
            }
        }
    }
    // Reverse each triangle to face inward.
    for t in p.indices.as_mut().unwrap().chunks_exact_mut(3) {
        t.swap(1, 2);
    }
    p
}
