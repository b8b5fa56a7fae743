//! Benchmarks of the occlusion precompute and the runtime reference.

use divan::Bencher;
use glam::Vec3;
use occlusion::{
    Axis, ConeModel, ConeSphereTable, Occluder, RuntimeSettings, ShadingPoint, Sphere,
    TableSettings, attenuate,
};

fn main() {
    divan::main();
}

/// Build time of a 4 x 16 x 32 table against the target standard error: the cost of convergence
/// (samples per cell grow as 1 / target^2). The error side is printed by the `quality` example.
#[divan::bench(args = [0.02, 0.01, 0.005], sample_count = 10, sample_size = 1)]
fn build_table(bencher: Bencher, target: f64) {
    let cones = [0.1f32, 0.25, 0.5, 1.0];
    let settings = TableSettings {
        target_standard_error: target,
        seed: 1,
    };
    bencher.bench(|| {
        ConeSphereTable::build(
            &cones,
            Axis::default_theta(16),
            Axis::default_phi(32),
            &settings,
        )
        .map(|b| b.table)
    });
}

/// One runtime evaluation against 16 spheres through a table lookup: the per-pixel cost of the
/// reference (the GPU does the same arithmetic per pixel and occluder).
#[divan::bench]
fn attenuate_16_spheres(bencher: Bencher) {
    let cones = [0.2f32, 0.35, 0.5];
    let table = ConeSphereTable::build(
        &cones,
        Axis::default_theta(16),
        Axis::default_phi(32),
        &TableSettings::preview(),
    )
    .map(|b| b.table);
    let Ok(table) = table else { return };
    let occluders: Vec<Occluder> = (0..16)
        .filter_map(|i| {
            let f = i as f32;
            Sphere::new(
                Vec3::new(f.sin() * 3.0, f.cos() * 3.0, 1.0 + 0.2 * f),
                0.5 + 0.05 * f,
            )
            .ok()
            .map(Occluder::Sphere)
        })
        .collect();
    let point = ShadingPoint {
        position: Vec3::ZERO,
        normal: Vec3::Z,
        ambient: Vec3::splat(0.3),
        directional: Vec3::ONE,
        direction: Vec3::new(0.3, 0.2, 0.9).normalize(),
    };
    let settings = RuntimeSettings {
        cone_half_angle: 0.35,
    };
    bencher.bench(|| {
        attenuate(
            divan::black_box(&point),
            &occluders,
            &settings,
            ConeModel::Table(&table),
        )
    });
}
