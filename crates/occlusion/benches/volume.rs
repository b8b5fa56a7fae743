//! Benchmarks of the occlusion-volume precompute, the volume lookup and the table files.

use divan::Bencher;
use glam::Vec3;
use occlusion::mesh::icosphere;
use occlusion::{
    Axis, ConeSphereTable, TableSettings, VolumeSettings, build_volume, table_files, volume_files,
};

fn main() {
    divan::main();
}

/// Build time of an 8^3 volume around a 1280-face sphere against rays per voxel: the cost of
/// convergence (the error side is printed by the `occlusion_quality` example). Time per voxel is
/// this divided by 512.
#[divan::bench(args = [64, 256, 1024], sample_count = 5, sample_size = 1)]
fn build_volume_8(bencher: Bencher, rays: u32) {
    let mesh = icosphere(Vec3::ZERO, 1.0, 3);
    let settings = VolumeSettings {
        resolution: 8,
        margin: 1.0,
        rays_per_voxel: rays,
        seed: 1,
    };
    bencher.bench(|| build_volume(&mesh, &settings).map(|v| v.voxels.len()));
}

/// One trilinear lookup: the per-pixel cost of a volume in the runtime reference.
#[divan::bench]
fn lookup(bencher: Bencher) {
    let mesh = icosphere(Vec3::ZERO, 1.0, 2);
    let settings = VolumeSettings {
        resolution: 8,
        margin: 1.0,
        rays_per_voxel: 16,
        seed: 1,
    };
    let Ok(volume) = build_volume(&mesh, &settings) else {
        return;
    };
    let p = Vec3::new(1.3, -0.7, 0.4);
    bencher.bench(|| volume.lookup(divan::black_box(p)));
}

/// Encoding a 16^3 volume (two Rgba16Float textures as DDS and KTX2, plus JSON): the writer's
/// share of a volume job.
#[divan::bench]
fn encode_volume_16(bencher: Bencher) {
    let mesh = icosphere(Vec3::ZERO, 1.0, 1);
    let settings = VolumeSettings {
        resolution: 16,
        margin: 0.5,
        rays_per_voxel: 4,
        seed: 1,
    };
    let Ok(volume) = build_volume(&mesh, &settings) else {
        return;
    };
    bencher.bench(|| volume_files(&volume).map(|f| f.json.len()));
}

/// Encoding a 4 x 16 x 32 table as DDS, KTX2, EXR and JSON: the writer's share of a table job.
#[divan::bench]
fn encode_table(bencher: Bencher) {
    let Ok(build) = ConeSphereTable::build(
        &[0.1, 0.25, 0.5, 1.0],
        Axis::default_theta(16),
        Axis::default_phi(32),
        &TableSettings {
            target_standard_error: 0.05,
            seed: 1,
        },
    ) else {
        return;
    };
    bencher.bench(|| table_files(&build.table).map(|f| f.exr.len()));
}
