//! Deterministic procedural scenes and ray sets, for tests and benchmarks (here and in crates
//! that trace, like the bake).
//!
//! Everything here is a pure function of its arguments: the random numbers come from
//! [`SplitMix64`], a fixed 64-bit integer hash sequence, so a scene is the same on every machine
//! and every version of this crate's dependencies (a `rand` generator may change its stream
//! between releases, which would silently change the benchmark's input).
//!
//! [`RoomScene`] is a closed room with a displaced terrain floor, tessellated spheres and boxes;
//! [`surface_rays`] and [`shadow_rays`] start on its surfaces like a lightmap bake's rays do,
//! in random (incoherent) order.

use glam::Vec3;

use crate::Ray;

/// The SplitMix64 sequence (Steele, Lea, Flood, "Fast splittable pseudorandom number
/// generators", OOPSLA 2014): `state += 0x9e3779b97f4a7c15`, then a fixed 64-bit mix.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A sequence starting from `seed`.
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A uniform `f32` in `[0, 1)` (24 random bits).
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// A uniform `f32` in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next_f32()
    }

    /// A uniform index in `0..n` (`n > 0`; the modulo bias is below `n / 2^64`).
    pub fn index(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// Appends the triangles of a parametric grid `f(s, t)`, `s, t` in `[0, 1]`, with `ns x nt`
/// cells. The front face is the side `df/ds x df/dt` points to.
fn param_grid(out: &mut Vec<[Vec3; 3]>, ns: u32, nt: u32, f: impl Fn(f32, f32) -> Vec3) {
    let p = |i: u32, j: u32| f(i as f32 / ns as f32, j as f32 / nt as f32);
    for j in 0..nt {
        for i in 0..ns {
            let (p00, p10, p01, p11) = (p(i, j), p(i + 1, j), p(i, j + 1), p(i + 1, j + 1));
            out.push([p00, p10, p01]);
            out.push([p10, p11, p01]);
        }
    }
}

/// A planar quad `corner + s a + t b` as a grid, front face along `a x b`.
fn quad(out: &mut Vec<[Vec3; 3]>, corner: Vec3, a: Vec3, b: Vec3, n: u32) {
    param_grid(out, n, n, |s, t| corner + s * a + t * b);
}

/// Height of the terrain floor at `(x, z)`.
fn terrain_height(x: f32, z: f32) -> f32 {
    0.3 * (0.7 * x).sin() * (0.9 * z).cos() + 0.08 * (3.1 * x + 1.0).sin() * (2.7 * z).sin()
}

/// A closed room (walls and ceiling facing in) with a displaced terrain floor, UV spheres
/// (facing out; each has a ring of zero-area triangles at its top pole, which the build drops)
/// and boxes (facing out) standing on the floor. Half extent 10, height 8.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RoomScene {
    /// Floor cells per side (2 triangles each).
    pub floor_cells: u32,
    /// Wall and ceiling cells per side.
    pub wall_cells: u32,
    /// Number of spheres.
    pub spheres: u32,
    /// Segments around each sphere (half as many from pole to pole).
    pub sphere_segments: u32,
    /// Number of boxes.
    pub boxes: u32,
    /// Cells per side of each box face.
    pub box_cells: u32,
    /// Seed of the object placement.
    pub seed: u64,
}

impl RoomScene {
    /// The benchmark scene: 584,160 triangles (180,000 floor, 120,000 walls, ceiling and bottom,
    /// 245,760 sphere, 38,400 box); the build drops the zero-area ones at the sphere poles.
    pub const fn benchmark() -> Self {
        Self {
            floor_cells: 300,
            wall_cells: 100,
            spheres: 60,
            sphere_segments: 64,
            boxes: 200,
            box_cells: 4,
            seed: 1,
        }
    }

    /// A small version (about 4,000 triangles) for tests.
    pub const fn small() -> Self {
        Self {
            floor_cells: 24,
            wall_cells: 8,
            spheres: 6,
            sphere_segments: 16,
            boxes: 10,
            box_cells: 2,
            seed: 7,
        }
    }

    /// The triangles, deterministic in the fields.
    pub fn triangles(&self) -> Vec<[Vec3; 3]> {
        const H: f32 = 10.0;
        const HEIGHT: f32 = 8.0;
        let mut out = Vec::new();
        let mut rng = SplitMix64::new(self.seed);
        // Floor facing +y: s runs along z, t along x (z x x = y).
        param_grid(&mut out, self.floor_cells, self.floor_cells, |s, t| {
            let (x, z) = (-H + 2.0 * H * t, -H + 2.0 * H * s);
            Vec3::new(x, terrain_height(x, z), z)
        });
        let n = self.wall_cells;
        let floor = -1.0;
        let (x, y, z) = (
            Vec3::X * 2.0 * H,
            Vec3::Y * (HEIGHT - floor),
            Vec3::Z * 2.0 * H,
        );
        // Ceiling facing -y, walls facing the room's centre, and a bottom below the terrain
        // facing +y that closes the room (boxes sink partly into the terrain).
        quad(&mut out, Vec3::new(-H, HEIGHT, -H), x, z, n);
        quad(&mut out, Vec3::new(-H, floor, -H), z, x, n);
        quad(&mut out, Vec3::new(-H, floor, -H), y, z, n);
        quad(&mut out, Vec3::new(H, floor, -H), z, y, n);
        quad(&mut out, Vec3::new(-H, floor, -H), x, y, n);
        quad(&mut out, Vec3::new(-H, floor, H), y, x, n);
        for _ in 0..self.spheres {
            let r = rng.range(0.3, 1.2);
            let c = Vec3::new(
                rng.range(-H + r, H - r),
                rng.range(1.0 + r, HEIGHT - r),
                rng.range(-H + r, H - r),
            );
            // s along longitude, t from the top pole down: d/ds x d/dt points out.
            let seg = self.sphere_segments;
            param_grid(&mut out, seg, seg / 2, |s, t| {
                let (phi, theta) = (s * std::f32::consts::TAU, t * std::f32::consts::PI);
                c + r * Vec3::new(
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    theta.sin() * phi.sin(),
                )
            });
        }
        for _ in 0..self.boxes {
            let half = Vec3::new(
                rng.range(0.2, 0.8),
                rng.range(0.2, 1.0),
                rng.range(0.2, 0.8),
            );
            let (px, pz) = (rng.range(-H + 1.0, H - 1.0), rng.range(-H + 1.0, H - 1.0));
            let centre = Vec3::new(px, terrain_height(px, pz) + half.y, pz);
            let (sin, cos) = rng.range(0.0, std::f32::consts::PI).sin_cos();
            let rotate = |v: Vec3| Vec3::new(cos * v.x + sin * v.z, v.y, -sin * v.x + cos * v.z);
            let (ex, ey, ez) = (
                rotate(Vec3::X * 2.0 * half.x),
                Vec3::Y * 2.0 * half.y,
                rotate(Vec3::Z * 2.0 * half.z),
            );
            let lo = centre - 0.5 * (ex + ey + ez);
            let hi = centre + 0.5 * (ex + ey + ez);
            let m = self.box_cells;
            // Each pair of faces: the one at `lo` faces -a x b ... so orient for outward normals.
            quad(&mut out, lo, ez, ey, m); // -x side: z x y = -x
            quad(&mut out, hi, -ey, -ez, m); // +x side: (-y) x (-z) = y x z = +x
            quad(&mut out, lo, ex, ez, m); // -y side: x x z = -y
            quad(&mut out, hi, -ez, -ex, m); // +y side: z x x = +y
            quad(&mut out, lo, ey, ex, m); // -z side: y x x = -z
            quad(&mut out, hi, -ex, -ey, m); // +z side: x x y = +z
        }
        out
    }
}

/// A point on triangle `t` from two uniform numbers, and the triangle's unit normal.
fn sample_triangle(t: &[Vec3; 3], u1: f32, u2: f32) -> Option<(Vec3, Vec3)> {
    let normal = (t[1] - t[0]).cross(t[2] - t[0]).try_normalize()?;
    // Uniform area sampling: b0 = 1 - sqrt(u1), b1 = sqrt(u1) (1 - u2), b2 = sqrt(u1) u2.
    let s = u1.sqrt();
    Some((
        t[0] * (1.0 - s) + t[1] * (s * (1.0 - u2)) + t[2] * (s * u2),
        normal,
    ))
}

/// A unit vector uniform on the hemisphere about `n`.
fn hemisphere(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let z = u1;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (std::f32::consts::TAU * u2).sin_cos();
    let (t, b) = n.any_orthonormal_pair();
    (t * (r * c) + b * (r * s) + n * z).normalize()
}

/// `count` incoherent GI rays: each starts on a uniformly chosen triangle (a uniform point,
/// lifted `1e-3` along the front normal) and goes in a uniform direction of the front
/// hemisphere, with `t_min = 0`. Zero-area triangles are skipped.
pub fn surface_rays(triangles: &[[Vec3; 3]], count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix64::new(seed);
    let mut rays = Vec::with_capacity(count);
    while rays.len() < count && !triangles.is_empty() {
        let t = &triangles[rng.index(triangles.len())];
        let (u1, u2, u3, u4) = (
            rng.next_f32(),
            rng.next_f32(),
            rng.next_f32(),
            rng.next_f32(),
        );
        if let Some((p, n)) = sample_triangle(t, u1, u2) {
            rays.push(Ray::new(p + 1e-3 * n, hemisphere(n, u3, u4)));
        }
    }
    rays
}

/// `count` shadow rays from surface points (as in [`surface_rays`]) to uniform points of the
/// box `light_min..light_max`, with `direction = target - origin`: trace them with
/// `t_max = 1 - 1e-4`. Points facing away from the target are skipped.
pub fn shadow_rays(
    triangles: &[[Vec3; 3]],
    count: usize,
    light_min: Vec3,
    light_max: Vec3,
    seed: u64,
) -> Vec<Ray> {
    let mut rng = SplitMix64::new(seed);
    let mut rays = Vec::with_capacity(count);
    while rays.len() < count && !triangles.is_empty() {
        let t = &triangles[rng.index(triangles.len())];
        let (u1, u2) = (rng.next_f32(), rng.next_f32());
        let target = light_min
            + (light_max - light_min) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        if let Some((p, n)) = sample_triangle(t, u1, u2) {
            let origin = p + 1e-3 * n;
            if (target - origin).dot(n) > 0.0 {
                rays.push(Ray::new(origin, target - origin));
            }
        }
    }
    rays
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The benchmark scene's documented triangle count: floor 300^2 * 2 = 180,000; 6 walls of
    /// 100^2 * 2 = 120,000; 60 spheres of 64 * 32 * 2 = 4,096 = 245,760; 200 boxes of 6 faces of
    /// 4^2 * 2 = 192 = 38,400; 584,160 in all. Checked arithmetically (building it is for the benchmarks).
    #[test]
    fn benchmark_counts() {
        let s = RoomScene::benchmark();
        let count = 2 * s.floor_cells.pow(2)
            + 6 * 2 * s.wall_cells.pow(2)
            + s.spheres * s.sphere_segments * (s.sphere_segments / 2) * 2
            + s.boxes * 6 * 2 * s.box_cells.pow(2);
        assert_eq!(count, 584_160);
        let small = RoomScene::small();
        assert_eq!(
            small.triangles().len(),
            2 * 24 * 24 + 6 * 2 * 64 + 6 * 256 + 10 * 48
        );
    }

    /// Same seed, same bytes; the generator's first output for seed 0 is the published
    /// SplitMix64 reference value 0xe220a8397b1dcdaf.
    #[test]
    fn deterministic() {
        assert_eq!(SplitMix64::new(0).next_u64(), 0xe220_a839_7b1d_cdaf);
        let a = RoomScene::small().triangles();
        assert_eq!(a, RoomScene::small().triangles());
        assert_eq!(surface_rays(&a, 100, 3), surface_rays(&a, 100, 3));
    }

    /// Surface rays leave their triangle's front side: direction . normal > 0.
    #[test]
    fn rays_leave_the_front_side() {
        let tris = RoomScene::small().triangles();
        let mut rng = SplitMix64::new(9);
        for _ in 0..200 {
            let t = &tris[rng.index(tris.len())];
            let Some(n) = (t[1] - t[0]).cross(t[2] - t[0]).try_normalize() else {
                continue;
            };
            let d = hemisphere(n, rng.next_f32(), rng.next_f32());
            assert!(d.dot(n) >= 0.0 && (d.length() - 1.0).abs() < 1e-5);
        }
    }
}
