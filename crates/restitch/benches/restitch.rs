//! Benchmark of re-stitching BC6H pages on the block endpoints.

use divan::Bencher;
use restitch::RestitchSettings;

#[path = "../tests/common/mod.rs"]
mod common;
use common::{pillars_seam_scene, seam_scene};

fn main() {
    divan::main();
}

/// One `restitch_bc6h` call on the cut-cylinder seam scene (stitched, then compressed with
/// `basic`) at each page resolution: what a bake spends per colour map on re-stitching, and how
/// it grows with the number of seam blocks (about `resolution / 2` of them).
#[divan::bench(args = [32, 64, 128], sample_count = 10)]
fn restitch_cylinder(bencher: Bencher, resolution: u32) {
    let scene = seam_scene(resolution, 16, 4);
    bencher.bench(|| scene.restitch(&RestitchSettings::default()));
}

/// One `restitch_bc6h` call on a page of `count` cut cylinders (32 texels each): seam blocks in
/// `count` independent components, which the sweeps refine in parallel (issue 13, item 5); run
/// with `RAYON_NUM_THREADS=1` and `2` to see the scaling.
#[divan::bench(args = [2, 8], sample_count = 10)]
fn restitch_pillars(bencher: Bencher, count: u32) {
    let scene = pillars_seam_scene(count, 32);
    bencher.bench(|| scene.restitch(&RestitchSettings::default()));
}
