//! Benchmarks of the bake.

use bake::{BakeScene, BakeSettings, Sky, bake_page};

fn main() {
    divan::main();
}

fn fixed(samples: u32) -> BakeSettings {
    BakeSettings {
        min_samples: samples,
        max_samples: samples,
        bounces: 3,
        seed: 0,
        error_target: 0.0,
        russian_roulette_after: 2,
        stop_black_texels: false,
        denoise: bake::DenoiseSettings::OFF,
    }
}

/// A whole page of the Cornell box (5 walls at 16^2, two boxes, an emissive patch) at 16
/// samples per texel, 3 bounces: the integrator's end-to-end cost per page, dominated by
/// closest-hit and shadow rays with MIS emitter sampling.
#[divan::bench(sample_count = 10)]
fn cornell_page_16spp(bencher: divan::Bencher) {
    let level = fixtures::import(&fixtures::cornell_box(16)).unwrap();
    let layout = atlas::layout(&level);
    let raster = texel::rasterize_page(&level, &layout, 0);
    let scene = BakeScene::new(&level, Sky::Constant([0.0; 3])).unwrap();
    let s = fixed(16);
    bencher.bench(|| bake_page(&scene, &raster, 0, &s, &|_, _| {}));
}

/// Preparing the courtyard level (BVH build, emitter CDF, attributes): the fixed cost paid
/// once per level before any page is baked.
#[divan::bench(sample_count = 10)]
fn courtyard_prepare(bencher: divan::Bencher) {
    let level = fixtures::import(&fixtures::courtyard(4, 64)).unwrap();
    bencher.bench(|| BakeScene::new(&level, Sky::Constant([0.3; 3])).unwrap());
}
