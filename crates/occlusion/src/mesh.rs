//! Test geometry: a watertight icosphere triangle list, for occlusion volumes of a known
//! analytic answer (a sphere's occluded cone is exactly a cap of half-angle `asin(r / d)`).
//!
//! ```text
//! level 0: the regular icosahedron (12 vertices, 20 faces) inscribed in the sphere
//! level l: every face split into 4 at its edge midpoints, projected onto the sphere: 20 * 4^l faces
//! ```
//!
//! The polyhedron is inscribed, so it lies slightly inside the sphere: at level 3 (1280 faces) its
//! faces' centres are about 0.3% of the radius inside.

use glam::Vec3;
use std::collections::BTreeMap;

/// An icosphere of radius `r` about `c`: the icosahedron subdivided `levels` times, vertices
/// pushed onto the sphere, counter-clockwise seen from outside. Shared vertices are computed once
/// (midpoints cached by edge), so the mesh is watertight. `levels` above 7 (327,680 faces) are
/// treated as 7.
pub fn icosphere(c: Vec3, r: f32, levels: u32) -> Vec<[Vec3; 3]> {
    let levels = levels.min(7);
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut verts: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|v| Vec3::from_array(*v).normalize())
    .collect();
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        let mut next = Vec::with_capacity(faces.len() * 4);
        for f in &faces {
            let mut m = [0usize; 3];
            for e in 0..3 {
                let (a, b) = (f[e], f[(e + 1) % 3]);
                let key = (a.min(b), a.max(b));
                m[e] = *mid.entry(key).or_insert_with(|| {
                    verts.push(((verts[a] + verts[b]) * 0.5).normalize());
                    verts.len() - 1
                });
            }
            next.push([f[0], m[0], m[2]]);
            next.push([f[1], m[1], m[0]]);
            next.push([f[2], m[2], m[1]]);
            next.push([m[0], m[1], m[2]]);
        }
        faces = next;
    }
    faces.iter().map(|f| f.map(|i| c + verts[i] * r)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 20 * 4^l faces; every vertex on the sphere; closed and consistently oriented (each
    /// directed edge appears once and its reverse once); every face normal points outward.
    #[test]
    fn closed_outward_icosphere() {
        let c = Vec3::new(1.0, 2.0, -3.0);
        for level in 0..3 {
            let mesh = icosphere(c, 2.0, level);
            assert_eq!(mesh.len(), 20 * 4usize.pow(level));
            let key = |v: Vec3| v.to_array().map(f32::to_bits);
            let mut edges = BTreeMap::new();
            for t in &mesh {
                for v in t {
                    assert!(((*v - c).length() - 2.0).abs() < 1e-5);
                }
                let n = (t[1] - t[0]).cross(t[2] - t[0]);
                assert!(n.dot((t[0] + t[1] + t[2]) / 3.0 - c) > 0.0);
                for e in 0..3 {
                    *edges.entry((key(t[e]), key(t[(e + 1) % 3]))).or_insert(0) += 1;
                }
            }
            for (&(a, b), &count) in &edges {
                assert_eq!(count, 1);
                assert_eq!(edges.get(&(b, a)), Some(&1));
            }
        }
    }
}
