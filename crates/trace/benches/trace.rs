//! Divan benchmarks of BVH build and ray queries on the 584k-triangle procedural room
//! (`trace::procedural::RoomScene::benchmark`). `examples/throughput.rs` prints the same
//! measurements as a table for `QUALITY.md`.
//!
//! `cargo bench -p trace`

use std::sync::LazyLock;

use divan::{Bencher, counter::ItemsCount};
use glam::Vec3;
use rayon::prelude::*;
use trace::{
    BatchOrder, BuildQuality, Ray, Scene, accept_all,
    procedural::{RoomScene, shadow_rays, surface_rays},
};

fn main() {
    divan::main();
}

/// Rays per measured iteration.
const RAYS: usize = 20_000;

static TRIANGLES: LazyLock<Vec<[Vec3; 3]>> = LazyLock::new(|| RoomScene::benchmark().triangles());
static SCENE: LazyLock<Scene> =
    LazyLock::new(|| Scene::build(&TRIANGLES, BuildQuality::default()).expect("builds"));
static GI_RAYS: LazyLock<Vec<Ray>> = LazyLock::new(|| surface_rays(&TRIANGLES, RAYS, 1));
static SHADOW_RAYS: LazyLock<Vec<Ray>> = LazyLock::new(|| {
    shadow_rays(
        &TRIANGLES,
        RAYS,
        Vec3::new(-3.0, 7.5, -3.0),
        Vec3::new(3.0, 7.9, 3.0),
        2,
    )
});

const PRESETS: [&str; 3] = ["fastest", "balanced", "best"];

fn preset(name: &str) -> BuildQuality {
    BuildQuality::all()
        .into_iter()
        .find(|(n, _)| *n == name)
        .expect("preset")
        .1
}

/// BVH build time per preset on the full scene: what a rebuild costs the bake for each quality.
#[divan::bench(args = PRESETS, sample_count = 3, sample_size = 1)]
fn build(bencher: Bencher, name: &str) {
    let quality = preset(name);
    bencher.bench(|| Scene::build(&TRIANGLES, quality).expect("builds"));
}

/// Single-thread incoherent closest-hit rays per preset: the trace-speed side of the build
/// trade-off.
#[divan::bench(args = PRESETS, sample_count = 5, sample_size = 1)]
fn closest_hit_per_preset(bencher: Bencher, name: &str) {
    let scene = Scene::build(&TRIANGLES, preset(name)).expect("builds");
    let rays = &*GI_RAYS;
    bencher.counter(ItemsCount::new(rays.len())).bench(|| {
        rays.iter()
            .filter(|r| scene.closest_hit_opaque(r, f32::INFINITY).is_some())
            .count()
    });
}

const ORDERS: [BatchOrder; 2] = [BatchOrder::Input, BatchOrder::Sorted];

/// Incoherent GI closest hits through the batch API, in input order and sorted: whether
/// sorting pays for itself on random-order rays.
#[divan::bench(args = ORDERS, sample_count = 5, sample_size = 1)]
fn closest_hit_batch(bencher: Bencher, order: BatchOrder) {
    let (scene, rays) = (&*SCENE, &*GI_RAYS);
    let mut out = vec![None; rays.len()];
    bencher
        .counter(ItemsCount::new(rays.len()))
        .bench_local(|| scene.closest_hit_batch(rays, f32::INFINITY, accept_all, order, &mut out));
}

/// Shadow rays (occlusion, stops at the first hit) through the batch API, both orders.
#[divan::bench(args = ORDERS, sample_count = 5, sample_size = 1)]
fn occluded_batch(bencher: Bencher, order: BatchOrder) {
    let (scene, rays) = (&*SCENE, &*SHADOW_RAYS);
    let mut out = vec![false; rays.len()];
    bencher
        .counter(ItemsCount::new(rays.len()))
        .bench_local(|| scene.occluded_batch(rays, 1.0 - 1e-4, accept_all, order, &mut out));
}

/// Closest hits on a local rayon pool of 1 and 2 threads: how the shared `&Scene` scales.
#[divan::bench(args = [1, 2], sample_count = 5, sample_size = 1)]
fn closest_hit_threads(bencher: Bencher, threads: usize) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let (scene, rays) = (&*SCENE, &*GI_RAYS);
    bencher
        .counter(ItemsCount::new(rays.len()))
        .bench_local(|| {
            pool.install(|| {
                rays.par_chunks(256)
                    .map(|chunk| {
                        chunk
                            .iter()
                            .filter(|r| scene.closest_hit_opaque(r, f32::INFINITY).is_some())
                            .count()
                    })
                    .sum::<usize>()
            })
        });
}
