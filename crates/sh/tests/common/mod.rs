//! Shared helpers for the integration tests: a seeded RNG and synthetic radiance.
#![allow(dead_code)]

use glam::Vec3;
use proptest::prelude::Rng as _;
use proptest::test_runner::{RngAlgorithm, TestRng};
use sh::{Sh9, ShRgb};

/// A deterministic RNG (ChaCha from proptest with a fixed seed).
pub struct Rng(TestRng);

impl Rng {
    pub fn new(seed: u8) -> Self {
        Self(TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]))
    }

    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    pub fn range(&mut self, a: f64, b: f64) -> f32 {
        (a + (b - a) * self.f64()) as f32
    }

    /// Uniform on the sphere.
    pub fn dir(&mut self) -> Vec3 {
        let z = 2.0 * self.f64() - 1.0;
        let phi = std::f64::consts::TAU * self.f64();
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32)
    }

    pub fn rgb(&mut self, a: f64, b: f64) -> [f32; 3] {
        [self.range(a, b), self.range(a, b), self.range(a, b)]
    }

    /// Plausible radiance: a coloured uniform sky, one to three positive caps of random size and
    /// colour, sometimes a delta "sun".
    pub fn radiance(&mut self) -> ShRgb {
        let mut sh = ShRgb::ZERO;
        let sky = self.rgb(0.0, 0.3);
        let k = (4.0 * std::f32::consts::PI).sqrt();
        sh.coeffs[0] = sky.map(|v| v * k);
        let lobes = 1 + (self.f64() * 3.0) as usize;
        for _ in 0..lobes {
            let cap = Sh9::cap(self.dir(), self.range(0.1, 1.5)).unwrap();
            sh = sh.add(&ShRgb::from_lobe(&cap, self.rgb(0.1, 2.0)));
        }
        if self.f64() < 0.5 {
            sh = sh.add(&ShRgb::project_direction(self.dir(), self.rgb(0.5, 5.0)).unwrap());
        }
        sh
    }

    /// Arbitrary coefficients in [-1, 1] with a positive L0 (may ring negative).
    pub fn wild(&mut self) -> ShRgb {
        let mut sh = ShRgb::ZERO;
        for k in 0..9 {
            sh.coeffs[k] = self.rgb(-1.0, 1.0);
        }
        sh.coeffs[0] = self.rgb(0.5, 3.0);
        sh
    }
}

/// Brute-force least squares of a + b max(n . L, 0) to E(n) on the equal-area hemisphere grid of
/// `sh::metrics` (no bounds), per channel: (a, b).
pub fn brute_force_hemisphere(sh: &ShRgb, normal: Vec3, l: Vec3, res: usize) -> [(f64, f64); 3] {
    let grid = sh::metrics::hemisphere_grid(normal, res);
    let mut out = [(0.0, 0.0); 3];
    for (c, slot) in out.iter_mut().enumerate() {
        let (mut s0, mut s1, mut s2, mut r0, mut r1) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &n in &grid {
            let h = n.dot(l).max(0.0) as f64;
            let e = sh.eval_irradiance(n)[c] as f64;
            s0 += 1.0;
            s1 += h;
            s2 += h * h;
            r0 += e;
            r1 += e * h;
        }
        let det = s0 * s2 - s1 * s1;
        *slot = ((s2 * r0 - s1 * r1) / det, (s0 * r1 - s1 * r0) / det);
    }
    out
}
