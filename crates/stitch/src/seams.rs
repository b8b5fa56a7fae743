//! Seam detection.
//!
//! Definition: a seam edge is a pair of triangle edges (any nodes, any pages) whose endpoints
//! weld to the same two world positions, in either winding, whose lightmap UVs in atlas space
//! differ, and whose shading normals agree at both ends within `normal_angle_degrees`.
//!
//! ```text
//! tol  = 1e-5 * |bounds.max - bounds.min|   (1e-6 when the extent is zero or not finite)
//! weld = round(p / tol)                      (integer grid key, BTreeMap for determinism)
//! uv_atlas = uv1 * scale + offset
//! ```
//!
//! Why welding on a grid? Seam sides come from different vertices (even different meshes) that
//! are meant to coincide; a relative tolerance handles any scene scale, and integer keys make the
//! matching exact and order-independent. Only edges shared by exactly two triangle sides are
//! considered (non-manifold edges are ambiguous and left alone).

use std::collections::BTreeMap;

use glam::{Vec2, Vec3};

use crate::settings::StitchSettings;

/// One side of a seam edge, in atlas UV space.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EdgeSide {
    /// Page index in the layout.
    pub page: usize,
    /// Atlas UV of the first endpoint.
    pub uv0: Vec2,
    /// Atlas UV of the second endpoint.
    pub uv1: Vec2,
}

/// A seam edge: its two sides with matching endpoint order (`a.uv0` and `b.uv0` are the same
/// world point).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SeamEdge {
    /// First side.
    pub a: EdgeSide,
    /// Second side.
    pub b: EdgeSide,
}

/// The seams of a laid-out scene.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Seams {
    /// `[width, height]` of each page, in texels.
    pub page_sizes: Vec<[u32; 2]>,
    /// The seam edges, in a deterministic order (by welded vertex pair).
    pub edges: Vec<SeamEdge>,
}

impl Seams {
    /// Checks that every side names an existing page and has finite UVs.
    pub fn validate(&self) -> Result<(), String> {
        for (i, e) in self.edges.iter().enumerate() {
            for (name, s) in [("a", &e.a), ("b", &e.b)] {
                if s.page >= self.page_sizes.len() {
                    return Err(format!(
                        "seam edge {i} side {name}: page {} out of range ({} pages)",
                        s.page,
                        self.page_sizes.len()
                    ));
                }
                if !(s.uv0.is_finite() && s.uv1.is_finite()) {
                    return Err(format!("seam edge {i} side {name}: UVs are not finite"));
                }
            }
        }
        Ok(())
    }
}

#[derive(Clone, Copy)]
struct Side {
    node: usize,
    /// Vertex at the lower welded id, then at the higher.
    v: [u32; 2],
}

/// Atlas UVs closer than this are the same point (well below a texel of a 16k page).
const UV_EPS: f32 = 1e-6;

/// Finds the seam edges of `scene` as laid out by `layout`.
pub fn find_seams(
    scene: &scene::Scene,
    layout: &atlas::Layout,
    settings: &StitchSettings,
) -> Seams {
    let page_sizes = layout.pages.iter().map(|p| [p.width, p.height]).collect();
    let extent = scene
        .bounds()
        .map(|(lo, hi)| (hi - lo).length())
        .unwrap_or(0.0);
    let tol = if extent.is_finite() && extent > 0.0 {
        1e-5 * extent
    } else {
        1e-6
    };
    let mut weld: BTreeMap<[i64; 3], u32> = BTreeMap::new();
    let mut edges: BTreeMap<(u32, u32), Vec<Side>> = BTreeMap::new();
    for (n, node) in scene.nodes.iter().enumerate() {
        let (Some(Some(_)), Some(uvs)) = (layout.regions.get(n), node.lightmap_uvs.as_ref()) else {
            continue;
        };
        if uvs.len() != node.positions.len() || node.normals.len() != node.positions.len() {
            continue;
        }
        let ids: Vec<u32> = node
            .positions
            .iter()
            .map(|p| {
                let key = (*p / tol).round().as_i64vec3().to_array();
                let next = weld.len() as u32;
                *weld.entry(key).or_insert(next)
            })
            .collect();
        for tri in &node.indices {
            for k in 0..3 {
                let (i0, i1) = (tri[k], tri[(k + 1) % 3]);
                let (Some(&w0), Some(&w1)) = (ids.get(i0 as usize), ids.get(i1 as usize)) else {
                    continue;
                };
                if w0 == w1 {
                    continue;
                }
                let (key, v) = if w0 < w1 {
                    ((w0, w1), [i0, i1])
                } else {
                    ((w1, w0), [i1, i0])
                };
                edges.entry(key).or_default().push(Side { node: n, v });
            }
        }
    }
    let cos_max = settings.normal_angle_degrees.to_radians().cos() as f32;
    let atlas = |s: &Side, k: usize| -> (usize, Vec2, Vec3) {
        let region = layout.regions[s.node].as_ref().expect("filtered above");
        let node = &scene.nodes[s.node];
        let uv = node.lightmap_uvs.as_ref().expect("filtered above")[s.v[k] as usize];
        let so = region.scale_offset;
        let a = uv * Vec2::new(so[0], so[1]) + Vec2::new(so[2], so[3]);
        (region.page, a, node.normals[s.v[k] as usize])
    };
    let mut out = Vec::new();
    for sides in edges.values() {
        let [sa, sb] = sides.as_slice() else { continue };
        let (pa, a0, na0) = atlas(sa, 0);
        let (_, a1, na1) = atlas(sa, 1);
        let (pb, b0, nb0) = atlas(sb, 0);
        let (_, b1, nb1) = atlas(sb, 1);
        let same = pa == pb
            && (a0 - b0).abs().max_element() < UV_EPS
            && (a1 - b1).abs().max_element() < UV_EPS;
        if same {
            continue;
        }
        let agree = |x: Vec3, y: Vec3| x.normalize_or_zero().dot(y.normalize_or_zero()) >= cos_max;
        if !(agree(na0, nb0) && agree(na1, nb1)) {
            continue;
        }
        out.push(SeamEdge {
            a: EdgeSide {
                page: pa,
                uv0: a0,
                uv1: a1,
            },
            b: EdgeSide {
                page: pb,
                uv0: b0,
                uv1: b1,
            },
        });
    }
    Seams {
        page_sizes,
        edges: out,
    }
}
