//! Benchmarks of the per-texel SH work the bake and the projection stage run millions of times.

use glam::Vec3;
use sh::{FitDomain, Fitter, Refinement, Sh9, ShAccumulator, ShRgb, dominant_direction};
use std::hint::black_box;

fn main() {
    divan::main();
}

/// A sun-and-sky texel with a tilted normal (the L1 direction 50 degrees from the normal, so the
/// lune is a proper sub-region of the hemisphere).
fn texel() -> (ShRgb, Vec3) {
    let sun = ShRgb::project_direction(Vec3::new(0.5, 0.8, 0.3), [20.0, 18.0, 15.0]).unwrap();
    let sky = ShRgb::from_lobe(&Sh9::cap(Vec3::Y, 1.5).unwrap(), [0.3, 0.5, 0.9]);
    (sun.add(&sky), Vec3::new(-0.3, 0.7, 0.2).normalize())
}

/// One hemisphere-domain fit with a given direction: the cost per texel of the default
/// projection stage (moments by the lune rule, three 2x2 KKT solves).
#[divan::bench]
fn fit_hemisphere(bencher: divan::Bencher) {
    let fitter = Fitter::new();
    let (sh, n) = texel();
    let l = dominant_direction(&sh, n);
    bencher.bench_local(|| {
        fitter.fit(
            black_box(&sh),
            black_box(n),
            black_box(l),
            FitDomain::Hemisphere,
        )
    });
}

/// One sphere-domain fit (closed-form moments): the cheapest option, for comparison.
#[divan::bench]
fn fit_sphere(bencher: divan::Bencher) {
    let fitter = Fitter::new();
    let (sh, n) = texel();
    let l = dominant_direction(&sh, n);
    bencher.bench_local(|| {
        fitter.fit(
            black_box(&sh),
            black_box(n),
            black_box(l),
            FitDomain::Sphere,
        )
    });
}

/// Dominant direction plus hemisphere fit with the fast refinement (24 evaluations): what the
/// refinement option costs per texel.
#[divan::bench]
fn fit_hemisphere_refined_fast(bencher: divan::Bencher) {
    let fitter = Fitter::new();
    let (sh, n) = texel();
    bencher.bench_local(|| {
        fitter.fit_dominant(
            black_box(&sh),
            black_box(n),
            FitDomain::Hemisphere,
            Some(Refinement::fast()),
        )
    });
}

/// The luminance-weighted L1 direction alone (run before the spatial filter on every texel).
#[divan::bench]
fn dominant(bencher: divan::Bencher) {
    let (sh, n) = texel();
    bencher.bench_local(|| dominant_direction(black_box(&sh), black_box(n)));
}

/// Adding one radiance sample to the f64 accumulator: the bake does this per path sample.
#[divan::bench]
fn accumulate_sample(bencher: divan::Bencher) {
    let mut acc = ShAccumulator::new();
    let d = Vec3::new(0.3, 0.8, -0.52).normalize();
    bencher.bench_local(|| acc.add(black_box(d), black_box([1.0, 2.0, 3.0]), black_box(2.0)));
}
