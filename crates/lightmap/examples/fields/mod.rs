//! Synthetic SH pages shared by the quality example, the benchmarks and the tests.
//!
//! - [`sun_scene`]: a flat ground facing +Y under a sun (a delta light) and a blue sky
//!   hemisphere, with a straight shadow edge across the page where the sun is blocked.
//! - [`interior`]: gently bumped normals under three broad lobes (window, lamp, bounce) whose
//!   directions and colours vary smoothly across the page.
//!
//! `noise` adds per-texel Monte Carlo-like noise to the L1 and L2 coefficients, relative to the
//! texel's L0 (uniform in [-noise, noise] times |L0|), from a seeded ChaCha generator: the clean
//! field is returned too, so error can be measured against what a converged bake would give.

#![allow(dead_code)]

use glam::Vec3;
use lightmap::TexelFrame;
use proptest::prelude::RngExt;
use proptest::test_runner::{RngAlgorithm, TestRng};
use sh::{Sh9, ShRgb};

/// A synthetic page: the frame, the noisy SH the projection sees and the clean SH.
pub struct Field {
    /// The page's frame (one chart, all texels valid).
    pub frame: TexelFrame,
    /// 27 floats per texel, with noise.
    pub noisy: Vec<f32>,
    /// 27 floats per texel, without noise.
    pub clean: Vec<f32>,
}

/// The direction of the sun in [`sun_scene`].
pub fn sun_direction() -> Vec3 {
    Vec3::new(0.45, 0.8, 0.35).normalize()
}

/// Sun and sky over flat ground; texels with x + y / 2 < 0.55 w are in shadow.
pub fn sun_scene(w: u32, h: u32, noise: f32, seed: u8) -> Field {
    let frame = TexelFrame::uniform(w, h, Vec3::Y);
    let sun = ShRgb::project_direction(sun_direction(), [6.0, 5.4, 4.6]).expect("unit");
    let sky = ShRgb::from_lobe(
        &Sh9::cap(Vec3::Y, std::f32::consts::FRAC_PI_2).expect("cap"),
        [0.25, 0.4, 0.7],
    );
    let ground = ShRgb::from_lobe(
        &Sh9::cap(-Vec3::Y, std::f32::consts::FRAC_PI_2).expect("cap"),
        [0.12, 0.1, 0.08],
    );
    let base = sky.add(&ground);
    build(frame, noise, seed, |x, y| {
        let lit = x as f32 + 0.5 * y as f32 >= 0.55 * w as f32;
        if lit { base.add(&sun) } else { base }
    })
}

/// Broad lobes varying smoothly across a page with bumped normals.
pub fn interior(w: u32, h: u32, noise: f32, seed: u8) -> Field {
    let mut frame = TexelFrame::uniform(w, h, Vec3::Y);
    for y in 0..h {
        for x in 0..w {
            let (u, v) = (x as f32 / w as f32, y as f32 / h as f32);
            frame.normals[(y * w + x) as usize] =
                Vec3::new(0.25 * (6.0 * u).sin(), 1.0, 0.25 * (5.0 * v).cos()).normalize();
        }
    }
    build(frame, noise, seed, |x, y| {
        let (u, v) = (x as f32 / w as f32, y as f32 / h as f32);
        let window = Vec3::new(1.0 - 1.6 * u, 0.7, 0.4 * v - 0.2).normalize();
        let lamp = Vec3::new(0.3 * v, 1.0, -0.8 + 0.6 * u).normalize();
        let bounce = Vec3::new(-0.2, -1.0, 0.5 * u).normalize();
        let lobe = |axis: Vec3, half: f32, rgb: [f32; 3]| {
            ShRgb::from_lobe(&Sh9::cap(axis, half).expect("cap"), rgb)
        };
        lobe(window, 0.5, [2.0, 2.1, 2.4])
            .add(&lobe(lamp, 0.9, [0.9 + 0.4 * u, 0.7, 0.4]))
            .add(&lobe(bounce, 1.2, [0.15, 0.12 + 0.1 * v, 0.1]))
    })
}

fn build(frame: TexelFrame, noise: f32, seed: u8, f: impl Fn(u32, u32) -> ShRgb) -> Field {
    let mut rng = TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]);
    let (w, h) = (frame.width, frame.height);
    let mut noisy = Vec::with_capacity((w * h) as usize * 27);
    let mut clean = Vec::with_capacity((w * h) as usize * 27);
    for y in 0..h {
        for x in 0..w {
            let s = f(x, y);
            clean.extend_from_slice(&s.to_flat());
            let mut n = s;
            for k in 1..9 {
                for c in 0..3 {
                    let r: f32 = rng.random_range(-1.0f32..1.0);
                    n.coeffs[k][c] += noise * s.coeffs[0][c].abs() * r;
                }
            }
            noisy.extend_from_slice(&n.to_flat());
        }
    }
    Field {
        frame,
        noisy,
        clean,
    }
}

/// Texel `t` of a 27-float-per-texel buffer.
pub fn texel_sh(buf: &[f32], t: usize) -> ShRgb {
    ShRgb::from_slice(&buf[t * 27..(t + 1) * 27]).expect("27 floats")
}
