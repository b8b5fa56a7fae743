//! Prints QUALITY.md: fit speed (texels per second) and reconstruction error over the hemisphere
//! of normals for ambient only, L1 SH, and the ambient + directional fit (hemisphere and sphere
//! domains, with and without direction refinement), on synthetic sun-lit and interior texels.
//!
//! Run: `cargo run --release -p sh --example sh_quality > crates/sh/QUALITY.md`

use glam::Vec3;
use proptest::prelude::Rng as _;
use proptest::test_runner::{RngAlgorithm, TestRng};
use sh::metrics::hemisphere_grid;
use sh::{AmbientDirectional, FitDomain, Fitter, Refinement, Sh9, ShRgb, dominant_direction};
use std::hint::black_box;
use std::time::Instant;

struct Rng(TestRng);

impl Rng {
    fn f32(&mut self) -> f32 {
        ((self.0.next_u64() >> 40) as f32) / (1u64 << 24) as f32
    }
    fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.f32()
    }
    fn dir(&mut self) -> Vec3 {
        let z = 2.0 * self.f32() - 1.0;
        let phi = std::f32::consts::TAU * self.f32();
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
    /// A normal in the upper hemisphere (floors, slopes and walls).
    fn up_normal(&mut self) -> Vec3 {
        let d = self.dir();
        Vec3::new(d.x, d.y.abs(), d.z)
    }
}

/// Sun-lit texel: a sun (delta, radiance-weighted solid angle ~ 20 irradiance units) from a
/// random elevation, a blue sky on the upper hemisphere minus an occluder cap, and a dim
/// ground bounce.
fn sun_lit(rng: &mut Rng) -> (ShRgb, Vec3) {
    let elev = rng.range(0.15, 1.4);
    let az = rng.range(0.0, std::f32::consts::TAU);
    let sun_dir = Vec3::new(elev.cos() * az.cos(), elev.sin(), elev.cos() * az.sin());
    let sun = ShRgb::project_direction(sun_dir, [20.0, 18.0, 15.0]).unwrap();
    let sky = ShRgb::from_lobe(
        &Sh9::cap(Vec3::Y, std::f32::consts::FRAC_PI_2).unwrap(),
        [0.3, 0.5, 0.9],
    );
    let occ_dir = Vec3::new(
        rng.range(-1.0, 1.0),
        rng.range(0.3, 1.0),
        rng.range(-1.0, 1.0),
    );
    let occ = ShRgb::from_lobe(
        &Sh9::cap(occ_dir, rng.range(0.1, 0.6)).unwrap(),
        [-0.3, -0.5, -0.9],
    );
    let ground = ShRgb::from_lobe(
        &Sh9::cap(-Vec3::Y, std::f32::consts::FRAC_PI_2).unwrap(),
        [0.15, 0.12, 0.1],
    );
    let sh = sun.add(&sky).add(&occ).add(&ground);
    (sh, rng.up_normal())
}

/// Interior texel: three broad coloured lobes (bounce light from walls, a window).
fn interior(rng: &mut Rng) -> (ShRgb, Vec3) {
    let mut sh = ShRgb::ZERO;
    for _ in 0..3 {
        let cap = Sh9::cap(rng.dir(), rng.range(0.4, 1.3)).unwrap();
        sh = sh.add(&ShRgb::from_lobe(
            &cap,
            [
                rng.range(0.1, 1.5),
                rng.range(0.1, 1.5),
                rng.range(0.1, 1.5),
            ],
        ));
    }
    (sh, rng.dir())
}

/// Accumulates sum (model - E)^2 and sum E^2 over the hemisphere grids of many texels.
#[derive(Default, Clone, Copy)]
struct Err2 {
    num: f64,
    den: f64,
}

impl Err2 {
    fn add(&mut self, e: [f32; 3], m: [f32; 3]) {
        for c in 0..3 {
            self.num += (m[c] as f64 - e[c] as f64).powi(2);
            self.den += (e[c] as f64).powi(2);
        }
    }
    fn rel(&self) -> f64 {
        (self.num / self.den).sqrt()
    }
}

const METHODS: [&str; 6] = [
    "ambient only (hemisphere mean)",
    "L1 SH (E0 + E1)",
    "A+D, sphere fit, L1 direction",
    "A+D, hemisphere fit, L1 direction",
    "A+D, hemisphere fit, refined (fast)",
    "A+D, hemisphere fit, refined (standard)",
];

fn errors(texels: &[(ShRgb, Vec3)], fitter: &Fitter) -> [f64; 6] {
    let mut acc = [Err2::default(); 6];
    for (sh, n) in texels {
        let l = dominant_direction(sh, *n);
        let hemi = fitter.fit(sh, *n, l, FitDomain::Hemisphere);
        let sphere = fitter.fit(sh, *n, l, FitDomain::Sphere);
        let refine = |r: Refinement| {
            let lr = fitter.refine_direction(sh, *n, l, FitDomain::Hemisphere, r);
            fitter.fit(sh, *n, lr, FitDomain::Hemisphere)
        };
        let fast = refine(Refinement::fast());
        let standard = refine(Refinement::standard());
        let grid = hemisphere_grid(*n, 48);
        let e: Vec<[f32; 3]> = grid.iter().map(|&m| sh.eval_irradiance(m)).collect();
        let mean: [f32; 3] = std::array::from_fn(|c| {
            (e.iter().map(|v| v[c] as f64).sum::<f64>() / e.len() as f64) as f32
        });
        let ambient_only = AmbientDirectional {
            ambient: mean,
            directional: [0.0; 3],
            direction: l,
        };
        for (m, e) in grid.iter().zip(&e) {
            let bands = sh.irradiance_bands(*m);
            acc[0].add(*e, ambient_only.eval(*m));
            acc[1].add(*e, bands.map(|b| b.e0 + b.e1));
            acc[2].add(*e, sphere.eval(*m));
            acc[3].add(*e, hemi.eval(*m));
            acc[4].add(*e, fast.eval(*m));
            acc[5].add(*e, standard.eval(*m));
        }
    }
    acc.map(|a| a.rel())
}

/// A timing row: name, texels, the per-texel work.
type Row<'a> = (
    &'a str,
    &'a [(ShRgb, Vec3)],
    Box<dyn Fn(&ShRgb, Vec3) -> AmbientDirectional + 'a>,
);

/// Texels per second of `f` over the texels (best of 3 passes).
fn rate(texels: &[(ShRgb, Vec3)], mut f: impl FnMut(&ShRgb, Vec3) -> AmbientDirectional) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        for (sh, n) in texels {
            black_box(f(black_box(sh), *n));
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    texels.len() as f64 / best
}

fn main() {
    let mut rng = Rng(TestRng::from_seed(RngAlgorithm::ChaCha, &[42; 32]));
    let sun: Vec<_> = (0..256).map(|_| sun_lit(&mut rng)).collect();
    let inside: Vec<_> = (0..256).map(|_| interior(&mut rng)).collect();
    let fitter = Fitter::new();

    println!("# `sh` fit quality and speed\n");
    println!(
        "Generated by `cargo run --release -p sh --example sh_quality > crates/sh/QUALITY.md`"
    );
    println!(
        "(single thread; synthetic texels from a fixed seed; see `examples/sh_quality.rs`).\n"
    );
    println!(
        "Error: relative RMS `sqrt(sum (I - E)^2 / sum E^2)` of each representation against the SH"
    );
    println!(
        "irradiance E(n), RGB, over an equal-area grid of 4608 normals on each texel's hemisphere,"
    );
    println!(
        "pooled over 256 texels per case. Sun-lit: a sun (delta) at a random elevation, a blue sky"
    );
    println!(
        "(upper hemisphere minus an occluder cap) and a dim ground bounce, normals in the upper"
    );
    println!(
        "hemisphere. Interior: three broad coloured caps (half-angles 0.4-1.3 rad), random normals.\n"
    );
    let es = errors(&sun, &fitter);
    let ei = errors(&inside, &fitter);
    println!("| representation | sun-lit error | interior error |");
    println!("|---|---:|---:|");
    for (i, name) in METHODS.iter().enumerate() {
        println!("| {name} | {:.4} | {:.4} |", es[i], ei[i]);
    }

    let all: Vec<_> = sun.iter().chain(&inside).copied().collect();
    let mut many = Vec::with_capacity(all.len() * 40);
    for _ in 0..40 {
        many.extend_from_slice(&all);
    }
    let few: Vec<_> = all.iter().copied().cycle().take(4096).collect();
    println!(
        "\nSpeed: texels per second on one thread, including the dominant direction, best of 3"
    );
    println!(
        "passes ({} texels for plain fits, {} with refinement). Lune rule {q} x {q} (beta x phi),",
        many.len(),
        few.len(),
        q = fitter.order()
    );
    println!("evaluated separably (O(Q) per fit). Timings come from a shared 2-core machine under");
    println!("load from other builds: compare rows of one run, not across runs.\n");
    println!("| fit | texels/s |");
    println!("|---|---:|");
    let rows: [Row; 5] = [
        (
            "sphere domain",
            &many,
            Box::new(|s: &ShRgb, n| fitter.fit_dominant(s, n, FitDomain::Sphere, None).value),
        ),
        (
            "hemisphere domain",
            &many,
            Box::new(|s: &ShRgb, n| fitter.fit_dominant(s, n, FitDomain::Hemisphere, None).value),
        ),
        (
            "sphere domain, refined (fast)",
            &few,
            Box::new(|s: &ShRgb, n| {
                fitter
                    .fit_dominant(s, n, FitDomain::Sphere, Some(Refinement::fast()))
                    .value
            }),
        ),
        (
            "hemisphere domain, refined (fast)",
            &few,
            Box::new(|s: &ShRgb, n| {
                fitter
                    .fit_dominant(s, n, FitDomain::Hemisphere, Some(Refinement::fast()))
                    .value
            }),
        ),
        (
            "hemisphere domain, refined (standard)",
            &few,
            Box::new(|s: &ShRgb, n| {
                fitter
                    .fit_dominant(s, n, FitDomain::Hemisphere, Some(Refinement::standard()))
                    .value
            }),
        ),
    ];
    for (name, texels, f) in rows {
        println!("| {name} | {:.3e} |", rate(texels, f));
    }
}
