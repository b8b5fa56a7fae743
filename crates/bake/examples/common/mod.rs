//! Helpers shared by the quality examples (`mod common;`; not an example itself): texel
//! normals, the two irradiances at the normal a bake gives, the relative RMS error of
//! DESIGN.md section 7, and a timed bake on a fixed thread count.
#![allow(dead_code)]

use std::time::Instant;

use bake::{BakeScene, BakeSettings, PageBake, bake_page};
use glam::Vec3;

/// Per texel of `raster`: the weighted mean shading normal, `None` where uncovered.
pub fn normals(raster: &texel::PageRaster) -> Vec<Option<Vec3>> {
    (0..raster.chart.len())
        .map(|t| {
            let (x, y) = (t as u32 % raster.width, t as u32 / raster.width);
            let s = raster.samples_of(x, y);
            (!s.is_empty()).then(|| {
                s.iter()
                    .fold(Vec3::ZERO, |a, p| a + p.normal * p.weight)
                    .normalize_or(Vec3::Y)
            })
        })
        .collect()
}

/// The L2 SH's irradiance at `n` of texel `t`.
pub fn sh_irradiance(page: &PageBake, t: usize, n: Vec3) -> [f32; 3] {
    sh::ShRgb::from_slice(&page.sh[t * 27..(t + 1) * 27])
        .unwrap()
        .eval_irradiance(n)
}

/// `E_N` of texel `t` (the `irradiance` layer).
pub fn e_n(page: &PageBake, t: usize) -> [f32; 3] {
    [0, 1, 2].map(|c| page.irradiance[t * 3 + c])
}

/// Relative RMS error `sqrt(sum (a - b)^2 / sum b^2)` over valid texels of `value(t)` against
/// `truth(t)`, RGB.
pub fn error(
    page: &PageBake,
    normals: &[Option<Vec3>],
    value: impl Fn(usize, Vec3) -> [f32; 3],
    truth: impl Fn(usize) -> Option<[f32; 3]>,
) -> f64 {
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (t, n) in normals.iter().enumerate() {
        let (Some(n), true) = (n, page.valid[t]) else {
            continue;
        };
        let Some(b) = truth(t) else { continue };
        let a = value(t, *n);
        for c in 0..3 {
            num += ((a[c] - b[c]) as f64).powi(2);
            den += (b[c] as f64).powi(2);
        }
    }
    (num / den.max(1e-30)).sqrt()
}

/// Fixed `samples` per texel (no adaptive stop), 3 bounces, Russian roulette after 2.
pub fn settings(samples: u32, seed: u64) -> BakeSettings {
    BakeSettings {
        min_samples: samples,
        max_samples: samples,
        bounces: 3,
        russian_roulette_after: 2,
        stop_black_texels: false,
        denoise: bake::DenoiseSettings::OFF,
        seed,
        error_target: 0.0,
    }
}

/// Bakes page 0 on `threads` rayon threads; the page and its wall time.
pub fn bake_timed(
    scene: &BakeScene,
    raster: &texel::PageRaster,
    s: &BakeSettings,
    threads: usize,
) -> (PageBake, f64) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let start = Instant::now();
    let page = pool.install(|| bake_page(scene, raster, 0, s, &|_, _| {}));
    (page, start.elapsed().as_secs_f64())
}
