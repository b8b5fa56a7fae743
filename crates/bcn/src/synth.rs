//! Synthetic, deterministic test images shaped like baked lightmaps, for tests, the quality
//! table and benchmarks.
//!
//! - [`lightmap`]: smooth gradients (a sky term varying across the map), a few hard shadow
//!   edges (straight lines where the sun term drops to zero), and HDR highlights (small bright
//!   spots up to about 400), all non-negative.
//! - [`direction_field`]: unit vectors that rotate smoothly over the whole sphere, with hard
//!   edges along the same shadow lines (where the dominant light switches from sun to sky).
//!
//! No randomness: every value is a closed-form function of the texel position.

/// The shadow lines as `(a, b, c)`: texel `(u, v)` in `[0, 1]^2` is shadowed where
/// `a u + b v > c`, intersected pairwise to make a few polygonal shadows.
const SHADOWS: [([f32; 3], [f32; 3]); 3] = [
    ([1.0, 0.3, 0.55], [-0.2, 1.0, 0.5]),
    ([-1.0, 0.8, -0.1], [0.1, -1.0, -0.35]),
    ([0.7, -0.7, 0.25], [0.6, 0.6, 1.3]),
];

fn in_shadow(u: f32, v: f32) -> bool {
    SHADOWS
        .iter()
        .any(|(p, q)| p[0] * u + p[1] * v > p[2] && q[0] * u + q[1] * v > q[2])
}

/// A `width x height` row-major RGB lightmap: sky gradient + sun with hard shadows + highlights.
pub fn lightmap(width: usize, height: usize) -> Vec<[f32; 3]> {
    let spots = [
        (0.2f32, 0.7f32, 400.0f32),
        (0.75, 0.2, 120.0),
        (0.5, 0.5, 40.0),
    ];
    let mut out = Vec::with_capacity(width * height);
    for y in 0..height {
        for x in 0..width {
            let u = (x as f32 + 0.5) / width as f32;
            let v = (y as f32 + 0.5) / height as f32;
            let sky = [
                0.05 + 0.25 * u,
                0.08 + 0.2 * v,
                0.2 + 0.3 * (1.0 - u) * v + 0.1 * (6.0 * u).sin().abs(),
            ];
            let sun = if in_shadow(u, v) {
                0.0
            } else {
                2.5 + 1.5 * (3.0 * u + 2.0 * v).cos()
            };
            let mut hot = 0.0;
            for (sx, sy, peak) in spots {
                let d2 = (u - sx).powi(2) + (v - sy).powi(2);
                hot += peak * (-d2 * 4000.0).exp();
            }
            out.push([
                sky[0] + sun * 1.0 + hot,
                sky[1] + sun * 0.9 + hot * 0.8,
                sky[2] + sun * 0.7 + hot * 0.6,
            ]);
        }
    }
    out
}

/// A `width x height` row-major field of unit vectors over the whole sphere, smooth except
/// along the shadow edges of [`lightmap`].
pub fn direction_field(width: usize, height: usize) -> Vec<[f32; 3]> {
    let mut out = Vec::with_capacity(width * height);
    for y in 0..height {
        for x in 0..width {
            let u = (x as f32 + 0.5) / width as f32;
            let v = (y as f32 + 0.5) / height as f32;
            let (theta, phi) = if in_shadow(u, v) {
                // Sky-dominated: a gently varying direction near the zenith.
                (0.3 + 0.2 * u, 1.0 + 2.0 * v)
            } else {
                // Sun-dominated: sweeps the whole sphere, both hemispheres.
                (0.2 + 2.8 * v, 6.2 * u + 0.5 * (4.0 * v).sin())
            };
            out.push([
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ]);
        }
    }
    out
}
