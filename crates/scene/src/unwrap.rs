//! Lightmap UVs generated for nodes that have none (`[import] generate_lightmap_uvs`).
//!
//! A receiving node without usable lightmap UVs (`"missing"`, the default), or every receiving
//! node (`"always"`), is unwrapped with [`uvunwrap`] right after import, before the layout:
//! segmentation into charts (region growing within a normal cone), parameterization (planar
//! projection or LSCM refined by ARAP, split and retried until no triangle flips or overlaps),
//! and packing of the charts into one atlas. `"never"` keeps the file's UVs only, and a node
//! without them casts light but is not baked (a warning says so).
//!
//! # Space, density and the node's region
//!
//! The unwrap runs on the mesh's own (glTF mesh-space) positions, so every instance of a mesh
//! with the same geometry gets the same UVs, as a game storing one `TEXCOORD_1` per mesh needs;
//! instances are unwrapped once (nodes are grouped by a BLAKE3 key of their mesh-space
//! positions and triangles in the file's winding, and by `extras.kiln.resolution`). A mirrored
//! instance shares them too: its UV triangles then wind against its world-space triangles. The
//! result is a `W x H` texel atlas, whose UVs are normalized by its longer side:
//!
//! ```text
//! S = max(W, H),   uv1 = uv_uvunwrap * (W / S, H / S)   in [0, 1]^2
//! ```
//!
//! The layout (crate `atlas`) then maps `uv1` into the node's region by `texel = uv1 * k + o`
//! with `k = t * sqrt(world_area / uv_area)` texels per UV unit (rounded up to a multiple of 4),
//! the region being the `W x H` part of the UV square the charts use (not the whole square). The
//! atlas is packed at the density the region will have, so that uvunwrap's padding and 4x4
//! blocks, counted in texels, are the padding and blocks of the baked page:
//!
//! - no `resolution`: uvunwrap's fixed density `d = min_i(t_i * s_i)` texels per mesh unit over
//!   the instances `i` (their density `t_i`, texels per world unit, times their mesh-to-world
//!   scale `s_i = sqrt(world_area_i / mesh_area)`). Charts then cover `world_area * t^2` texels, so
//!   `uv_area = world_area * t^2 / S^2` and the layout picks `k = S` (rounded up to a multiple
//!   of 4) for the smallest instance, more for larger ones: every instance gets at least the
//!   padding. When `S` would pass `[layout] page_size` (where the layout clamps), the atlas is
//!   packed at the density that fits `page_size` instead (uvunwrap's automatic density).
//! - `resolution = r`: the atlas is packed at automatic density into `r x r`, the region's size.
//!
//! # Padding: why [`PADDING`] = 2
//!
//! uvunwrap keeps charts at least `2 * padding` texels apart (each chart's conservative raster
//! dilated by `padding`), and `padding` from the atlas edges. Bilinear filtering at a point in a
//! chart reads the 2x2 texels around it: texels the chart covers, or the one-texel ring around
//! them that the bake fills by dilation. So two charts need a gap of 2 texels (padding 1) for
//! neither's ring to hold the other's texels. Padding 2 gives a gap of 4: one texel of ring on
//! each side, plus one on each side for the two conservative rasterizers (uvunwrap's and
//! `texel::rasterize_page`) rounding a texel the edge only grazes differently, and for the region
//! rounding down by float error. Mipmaps would need more (2^level); lightmaps are sampled at
//! level 0.
//!
//! # 4x4 blocks: `block_align`
//!
//! Charts are packed with uvunwrap's `block_align`: each chart with its padding takes whole 4x4
//! blocks, and no two charts share a block, so BC6H never fits one block's endpoints to the
//! light of two unrelated charts (the layout keeps the region's blocks on the UV square's, so
//! this holds in the page for the instance with `k = S`; a larger instance's charts are
//! stretched over more blocks and may share one at their rims, where seam stitching and block
//! re-stitching see both). The cost is the rounding of small charts up to whole blocks.
//!
//! # Re-indexing
//!
//! Vertices on chart seams are split: uvunwrap keeps the triangles and their order and returns
//! each new vertex's `xref`, the node vertex it came from. Every per-vertex attribute
//! (positions, normals, material UVs, [`Node::sources`]) is copied through `xref`, and
//! `Node::indices` is replaced (triangle `k` stays triangle `k`, so per-triangle materials and the
//! scene's triangle numbering are unchanged). Nodes carry no tangents.
//!
//! # Determinism
//!
//! uvunwrap gives bit-identical output for the same input on any thread count; built without its
//! `direct-solver` feature (faer's runtime-selected SIMD kernels) its result depends only on
//! IEEE-754 arithmetic, so it is also the same on other CPUs. Groups are unwrapped in scene
//! order. The generated UVs are part of each node's digest ([`crate::digest()`] hashes decoded
//! content), with the vertex sources of generated nodes and the setting itself.
//!
//! # Output for the game: `lightmap_uvs.json`
//!
//! A game needs the generated UVs to sample the lightmap. [`generated_uvs`] gives them per node,
//! in the glTF's own numbering (serialized as JSON by `kiln bake` beside the manifest):
//!
//! ```text
//! {
//!   "format": "kiln.lightmap_uvs.v1",
//!   "nodes": [{
//!     "node": 0,            // index into the manifest's nodes (the scene's mesh instances)
//!     "name": "Cube",       // the glTF node's name
//!     "gltf_node": 3,       // glTF node index
//!     "gltf_mesh": 1,       // glTF mesh index
//!     "primitives": [{
//!       "primitive": 0,     // index in the glTF mesh's primitives
//!       "vertex_count": 26,
//!       "xref": [..],       // vertex_count glTF vertex indices: copy every attribute from them
//!       "indices": [..],    // triangle list (mode TRIANGLES) over the new vertices, the file's
//!                           // winding; strips and fans come as lists, zero-area and non-finite
//!                           // triangles (which cover no pixel) are absent
//!       "uvs": [[u, v], ..] // vertex_count lightmap UVs in [0, 1]^2 of the node's region
//!     }]
//!   }]
//! }
//! ```
//!
//! The atlas coordinate is `uv * scale + offset` with the node's `scale_offset` from the
//! manifest's `nodes_layout` (`v` grows down the image, as glTF's `TEXCOORD_n`). Instances of one
//! mesh list the same `xref`, `indices` and `uvs` and differ only in their region. Nodes whose
//! UVs come from the file are not listed.
//!
//! ```
//! let dir = tempfile::tempdir().unwrap();
//! let mut prim = scene::procedural::hard_box();
//! prim.uv1 = None;
//! let mut b = scene::procedural::GltfBuilder::default();
//! let mesh = b.add_mesh("box", prim);
//! b.nodes.push(scene::procedural::NodeSpec::mesh("box", mesh));
//! b.write(&dir.path().join("box.gltf")).unwrap();
//! let level = scene::import(&dir.path().join("box.gltf")).unwrap();
//! assert!(level.nodes[0].generated_lightmap_uvs);
//! assert!(level.nodes[0].lightmap_uvs.is_some());
//! let uvs = scene::unwrap::generated_uvs(&level);
//! assert_eq!(uvs.nodes[0].primitives[0].indices.len(), 36);
//! ```
//!
//! References: B. Lévy, S. Petitjean, N. Ray, J. Maillot, "Least Squares Conformal Maps for
//! Automatic Texture Atlas Generation", SIGGRAPH 2002; L. Liu, L. Zhang, Y. Xu, C. Gotsman,
//! S. Gortler, "A Local/Global Approach to Mesh Parameterization", SGP 2008 (ARAP);
//! J. Young, xatlas (<https://github.com/jpcy/xatlas>).

use std::collections::BTreeMap;

use glam::{Vec2, Vec3};
use serde::Serialize;

use crate::error::Warnings;
use crate::model::{Node, Scene};
use crate::settings::{GenerateLightmapUvs, LevelSettings};

/// Empty texels around each chart in a generated atlas; charts are at least twice this apart
/// (why 2: the module doc).
pub const PADDING: u32 = 2;

/// The `format` of [`GeneratedUvs`].
pub const FORMAT: &str = "kiln.lightmap_uvs.v1";

/// The smallest side given to uvunwrap's automatic density (it needs more than `2 * PADDING`).
const MIN_AUTO_SIDE: u32 = 8;

/// The fraction of an atlas that charts are assumed to fill when guessing, before packing,
/// whether a fixed density would pass the page size.
const ASSUMED_UTILIZATION: f64 = 0.5;

/// How densely one group of nodes is unwrapped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Density {
    /// Texels per mesh-space unit.
    PerUnit(f32),
    /// The atlas side, in texels (a node's `extras.kiln.resolution`).
    Side(u32),
}

/// One mesh unwrapped: the new vertices (by the input vertex each came from), the triangles over
/// them, and their lightmap UVs in `[0, 1]^2`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unwrapped {
    /// For each new vertex, the input vertex it copies.
    pub xref: Vec<u32>,
    /// The input's triangles, in order, over the new vertices.
    pub indices: Vec<[u32; 3]>,
    /// One lightmap UV per new vertex, square-normalized (see the module doc).
    pub uvs: Vec<Vec2>,
    /// Charts in the atlas.
    pub charts: u32,
    /// The atlas side `S` in texels at the packing density.
    pub side: u32,
    /// uvunwrap's utilization: chart surface over atlas texels (of `W x H`, not `S x S`).
    pub utilization: f32,
}

/// Unwraps one mesh: `positions` in mesh space, `indices` its triangles, packed at `density`
/// into an atlas of at most `max_side` texels a side. Pure and deterministic.
pub fn unwrap_mesh(
    positions: &[Vec3],
    indices: &[[u32; 3]],
    density: Density,
    max_side: u32,
) -> Result<Unwrapped, String> {
    let positions: Vec<[f32; 3]> = positions.iter().map(|p| p.to_array()).collect();
    let flat: Vec<u32> = indices.iter().flatten().copied().collect();
    let mesh = uvunwrap::MeshInput::new(&positions, &flat);
    let run = |density| {
        uvunwrap::generate(
            &[mesh],
            &uvunwrap::Options {
                padding: PADDING,
                density,
                block_align: true,
                ..Default::default()
            },
        )
        .map_err(|e| e.to_string())
    };
    // block_align needs a page side that is a multiple of 4.
    let auto = |side: u32| uvunwrap::Density::Auto {
        page_size: side.max(MIN_AUTO_SIDE).div_ceil(4) * 4,
    };
    let atlas = match density {
        Density::Side(r) => run(auto(r.min(max_side)))?,
        Density::PerUnit(d) => {
            if !(d.is_finite() && d > 0.0) {
                return Err(format!("texel density {d} per mesh unit is not positive"));
            }
            let area: f64 = indices
                .iter()
                .map(|t| {
                    let [a, b, c] =
                        t.map(|i| glam::DVec3::from_array(positions[i as usize].map(f64::from)));
                    (b - a).cross(c - a).length() * 0.5
                })
                .sum();
            let estimate = d as f64 * (area / ASSUMED_UTILIZATION).sqrt();
            if estimate > max_side as f64 {
                run(auto(max_side))?
            } else {
                let fixed = run(uvunwrap::Density::Fixed {
                    texels_per_unit: d,
                    page_size: None,
                })?;
                if fixed.width.max(fixed.height) > max_side {
                    run(auto(max_side))?
                } else {
                    fixed
                }
            }
        }
    };
    if atlas.page_count != 1 {
        return Err(format!(
            "its {} charts need {} atlas pages of {} texels: too many for one lightmap region",
            atlas.chart_count, atlas.page_count, atlas.width
        ));
    }
    let side = atlas.width.max(atlas.height);
    let (su, sv) = (
        atlas.width as f32 / side as f32,
        atlas.height as f32 / side as f32,
    );
    let out = &atlas.meshes[0];
    Ok(Unwrapped {
        xref: out.vertices.iter().map(|v| v.xref).collect(),
        indices: out
            .indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
        uvs: out
            .vertices
            .iter()
            .map(|v| Vec2::new(v.uv[0] * su, v.uv[1] * sv))
            .collect(),
        charts: atlas.chart_count,
        side,
        utilization: atlas.utilization,
    })
}

/// Whether `node` gets generated UVs under `mode`.
fn wanted(node: &Node, mode: GenerateLightmapUvs) -> bool {
    node.settings.receive
        && match mode {
            GenerateLightmapUvs::Never => false,
            GenerateLightmapUvs::Missing => node.lightmap_uvs.is_none(),
            GenerateLightmapUvs::Always => true,
        }
}

/// The BLAKE3 key of a node's mesh-space geometry: nodes with equal keys share one unwrap.
fn geometry_key(local: &[Vec3], indices: &[[u32; 3]]) -> [u8; 32] {
    let mut h = blake3::Hasher::new();
    h.update(b"kiln.unwrap.geometry.v1");
    h.update(&(local.len() as u64).to_le_bytes());
    for p in local {
        for x in p.to_array() {
            h.update(&x.to_bits().to_le_bytes());
        }
    }
    h.update(&(indices.len() as u64).to_le_bytes());
    for t in indices {
        for i in t {
            h.update(&i.to_le_bytes());
        }
    }
    *h.finalize().as_bytes()
}

fn surface_area(positions: &[Vec3], indices: &[[u32; 3]]) -> f64 {
    indices
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| positions[i as usize].as_dvec3());
            (b - a).cross(c - a).length() * 0.5
        })
        .sum()
}

/// Generates lightmap UVs for the nodes `settings` asks for; `local[i]` is node `i`'s vertex
/// positions in mesh space. A node whose unwrap fails keeps what it had, with a warning.
pub(crate) fn generate(
    nodes: &mut [Node],
    local: &[Vec<Vec3>],
    settings: &LevelSettings,
    warnings: &mut Warnings,
) {
    let mode = settings.import.generate_lightmap_uvs;
    let layout = &settings.layout;
    // Groups in order of their first node; BTreeMap only finds a group, never orders output.
    let mut group_of: BTreeMap<([u8; 32], Option<u32>), usize> = BTreeMap::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, node) in nodes.iter().enumerate() {
        if !wanted(node, mode) {
            continue;
        }
        let key = (
            geometry_key(&local[i], &file_winding(node)),
            node.settings.resolution,
        );
        let g = *group_of.entry(key).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[g].push(i);
    }
    for members in groups {
        let first = members[0];
        let density = match nodes[first].settings.resolution {
            Some(r) => Density::Side(r),
            None => {
                let mesh_area = surface_area(&local[first], &nodes[first].indices);
                let d = members
                    .iter()
                    .map(|&m| {
                        let n = &nodes[m];
                        let t = n.settings.texels_per_unit.unwrap_or(layout.texels_per_unit);
                        let s = (surface_area(&n.positions, &n.indices) / mesh_area).sqrt();
                        t as f64 * s
                    })
                    .fold(f64::INFINITY, f64::min);
                Density::PerUnit(d as f32)
            }
        };
        match unwrap_mesh(
            &local[first],
            &file_winding(&nodes[first]),
            density,
            layout.page_size,
        ) {
            Ok(u) => {
                for &m in &members {
                    apply(&mut nodes[m], &u);
                }
            }
            Err(e) => {
                for &m in &members {
                    let n = &nodes[m];
                    let keeps = if n.lightmap_uvs.is_some() {
                        "the file's lightmap UVs are kept"
                    } else {
                        "the node casts light but is not baked"
                    };
                    warnings.push(
                        format!("node {:?}", n.name),
                        format!("lightmap UV generation failed ({e}): {keeps}"),
                    );
                }
            }
        }
    }
}

/// A node's triangles in the file's winding: a mirrored instance shares its mesh's unwrap (and so
/// its UV triangles wind the other way than its world-space triangles, as mirrored artist UVs do).
fn file_winding(node: &Node) -> Vec<[u32; 3]> {
    node.indices
        .iter()
        .map(|&[a, b, c]| if node.mirrored { [a, c, b] } else { [a, b, c] })
        .collect()
}

/// Re-indexes `node` through `u.xref` and gives it the generated UVs.
fn apply(node: &mut Node, u: &Unwrapped) {
    fn through<T: Copy>(xref: &[u32], v: &[T]) -> Vec<T> {
        xref.iter().map(|&x| v[x as usize]).collect()
    }
    node.positions = through(&u.xref, &node.positions);
    node.normals = through(&u.xref, &node.normals);
    node.sources = through(&u.xref, &node.sources);
    node.material_uvs = node.material_uvs.as_deref().map(|v| through(&u.xref, v));
    node.indices = u.indices.clone();
    if node.mirrored {
        for t in &mut node.indices {
            t.swap(1, 2);
        }
    }
    node.lightmap_uvs = Some(u.uvs.clone());
    node.generated_lightmap_uvs = true;
}

/// Every node's generated lightmap UVs, in the glTF's numbering (`lightmap_uvs.json`; the
/// format is in the module doc).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GeneratedUvs {
    /// [`FORMAT`].
    pub format: String,
    /// Nodes with generated UVs, in scene order.
    pub nodes: Vec<NodeUvs>,
}

/// One node's generated UVs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NodeUvs {
    /// Index into `Scene::nodes` (and the manifest's nodes).
    pub node: usize,
    /// The node's name.
    pub name: String,
    /// glTF node index.
    pub gltf_node: usize,
    /// glTF mesh index.
    pub gltf_mesh: usize,
    /// One entry per primitive with triangles, by primitive index.
    pub primitives: Vec<PrimitiveUvs>,
}

/// One primitive's re-indexed vertices, triangles and UVs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrimitiveUvs {
    /// Index in the glTF mesh's primitives.
    pub primitive: u32,
    /// Number of new vertices (the length of `xref` and `uvs`).
    pub vertex_count: u32,
    /// For each new vertex, the glTF vertex whose attributes it copies.
    pub xref: Vec<u32>,
    /// Triangle list over the new vertices, in the file's winding.
    pub indices: Vec<u32>,
    /// Lightmap UV per new vertex, in `[0, 1]^2` of the node's region.
    pub uvs: Vec<[f32; 2]>,
}

/// The generated UVs of every node of `scene` that has them. Pure: the caller writes them.
pub fn generated_uvs(scene: &Scene) -> GeneratedUvs {
    let nodes = scene
        .nodes
        .iter()
        .enumerate()
        .filter(|(_, n)| n.generated_lightmap_uvs)
        .map(|(i, n)| NodeUvs {
            node: i,
            name: n.name.clone(),
            gltf_node: n.gltf_index,
            gltf_mesh: n.mesh_index,
            primitives: node_primitives(n),
        })
        .collect();
    GeneratedUvs {
        format: FORMAT.to_owned(),
        nodes,
    }
}

fn node_primitives(n: &Node) -> Vec<PrimitiveUvs> {
    let uvs = n.lightmap_uvs.as_deref().unwrap_or_default();
    /// New vertex of a primitive by (glTF vertex, UV bits): node vertices split only for flat
    /// normals merge back.
    type Slots = BTreeMap<(u32, [u32; 2]), u32>;
    let mut prims: BTreeMap<u32, (Slots, PrimitiveUvs)> = BTreeMap::new();
    for t in file_winding(n) {
        let primitive = n.sources[t[0] as usize].primitive;
        let (slots, p) = prims.entry(primitive).or_insert_with(|| {
            (
                Slots::new(),
                PrimitiveUvs {
                    primitive,
                    vertex_count: 0,
                    xref: Vec::new(),
                    indices: Vec::new(),
                    uvs: Vec::new(),
                },
            )
        });
        let corners = t.map(|v| {
            let src = n.sources[v as usize];
            debug_assert_eq!(
                src.primitive, primitive,
                "a triangle's corners share a primitive"
            );
            let uv = uvs[v as usize];
            *slots
                .entry((src.vertex, [uv.x.to_bits(), uv.y.to_bits()]))
                .or_insert_with(|| {
                    p.xref.push(src.vertex);
                    p.uvs.push(uv.to_array());
                    p.vertex_count += 1;
                    p.vertex_count - 1
                })
        });
        p.indices.extend(corners);
    }
    prims.into_values().map(|(_, p)| p).collect()
}
