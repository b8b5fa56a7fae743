//! Determinism, inside-geometry detection and dilation, adaptive sampling.

// Index loops over coefficient k and channel c mirror the coefficient-major layout.
#![allow(clippy::needless_range_loop)]

mod common;

use bake::{BakeScene, BakeSettings, Sky, bake_page};
use common::{add_sun, fixed, level, on_threads, texel_sh};
use glam::Vec3;
use scene::procedural::{GltfBuilder, open_quad};

/// A quad of 16^2 texels with a box of side 0.5 on it.
fn quad_with_box() -> GltfBuilder {
    common::quad_with_box(16, [0.0, 0.25, 0.0], 0.5)
}

/// [`quad_with_box`] with a sun under a blue sky, and adaptive preview settings: every light
/// path of the integrator in play.
fn sunlit_box() -> (common::Level, BakeScene, BakeSettings) {
    let mut b = quad_with_box();
    add_sun(&mut b);
    let lv = level(&b, "quad");
    let scene = BakeScene::new(&lv.scene, Sky::Constant([0.2, 0.3, 0.5])).unwrap();
    let settings = BakeSettings {
        error_target: 0.05,
        ..BakeSettings::preview()
    };
    (lv, scene, settings)
}

fn bits(page: &bake::PageBake) -> Vec<u32> {
    page.sh.iter().map(|v| v.to_bits()).collect()
}

/// The same bytes on 1 and 2 rayon threads, with bounces, a sun and an emitter in play: every
/// random number is a function of (seed, page, texel, sample, dimension) and reductions are
/// per texel, in sample order. A different seed gives different bytes (the test can fail).
#[test]
fn same_bytes_on_any_thread_count() {
    let (lv, scene, settings) = sunlit_box();
    let run = |threads: usize, settings: &BakeSettings| on_threads(threads, &scene, &lv, settings);
    let one = run(1, &settings);
    let two = run(2, &settings);
    assert_eq!(bits(&one), bits(&two));
    assert_eq!(one.valid, two.valid);
    assert_eq!(one.stats.rays_traced, two.stats.rays_traced);
    assert_eq!(one.stats.samples_mean, two.stats.samples_mean);
    let other_seed = run(
        2,
        &BakeSettings {
            seed: 99,
            ..settings
        },
    );
    assert_ne!(bits(&one), bits(&other_seed));
}

/// Texels under the closed box see only its back faces (single-sided, facing out): they are
/// inside geometry, so invalid, and dilation fills them from valid texels of the same chart
/// (non-zero, and no larger than the brightest valid texel). Texels far from the box are valid.
/// Uncovered texels stay 0.
#[test]
fn texel_inside_box_is_invalid_and_dilated() {
    let lv = level(&quad_with_box(), "quad");
    let page = lv.bake(Sky::Constant([1.0; 3]), &fixed(32, 1));
    let w = lv.raster.width as usize;
    let region = lv.layout.regions[0].as_ref().unwrap();
    let at = |x: u32, y: u32| (region.y + y) as usize * w + (region.x + x) as usize;
    // The box covers [-0.25, 0.25]^2: texels 4..12 of 16; the middle ones are surely inside.
    for y in 6..10 {
        for x in 6..10 {
            assert!(
                !page.valid[at(x, y)],
                "texel ({x}, {y}) should be inside the box"
            );
        }
    }
    assert!(page.valid[at(0, 0)] && page.valid[at(15, 15)]);
    assert!(page.stats.invalid_texels >= 16);
    let max_valid = (0..page.valid.len())
        .filter(|&t| page.valid[t])
        .map(|t| page.sh[t * 27])
        .fold(0.0f32, f32::max);
    let middle = page.sh[at(8, 8) * 27];
    assert!(
        middle > 0.0 && middle <= max_valid,
        "{middle} vs {max_valid}"
    );
    for t in 0..page.valid.len() {
        if lv.raster.chart[t] == texel::UNCOVERED {
            assert!(page.sh[t * 27..(t + 1) * 27].iter().all(|&v| v == 0.0));
        }
    }
}

/// Adaptive sampling: on a uniform-sky quad, each round of 16 stratified gather points already
/// estimates pi to a few percent, so every texel stops within 256 samples of a 1024 budget
/// (observed: 224 at most, mean 210; it was 32 to 64 before issue 12 step 5, whose rule asks
/// the round means for the agreement of a 99% confidence bound, see `integrator`); with bounces under Russian roulette and partial occlusion (a closed
/// box on the quad), round means vary and texels keep sampling, some to 512 or more.
#[test]
fn adaptive_sampling_stops_early_only_where_converged() {
    let settings = BakeSettings {
        min_samples: 32,
        max_samples: 1024,
        bounces: 0,
        seed: 3,
        error_target: 0.02,
        russian_roulette_after: 0,
        stop_black_texels: false,
        denoise: bake::DenoiseSettings::OFF,
    };
    let lv = level(&open_quad(8), "quad");
    let calm = lv.bake(Sky::Constant([1.0; 3]), &settings);
    assert!(calm.stats.samples_max <= 256, "{:?}", calm.stats);
    // Stopped texels are still right: within 2.5 times the 2% target of pi.
    for t in 0..64 {
        let e = texel_sh(&calm, t).eval_irradiance(Vec3::Y)[0];
        assert!(
            (e / std::f32::consts::PI - 1.0).abs() < 0.05,
            "texel {t}: {e}"
        );
    }

    // The quad with a closed box on it, lit by the sky through 3 bounces with Russian
    // roulette from the first: partial occlusion near the box and random path lengths.
    let b = quad_with_box();
    let lv = level(&b, "quad");
    let noisy = lv.bake(
        Sky::Constant([1.0; 3]),
        &BakeSettings {
            bounces: 3,
            ..settings
        },
    );
    assert!(noisy.stats.samples_max >= 512, "{:?}", noisy.stats);
    assert!(
        noisy.stats.samples_mean > 1.5 * calm.stats.samples_mean,
        "{:?} vs {:?}",
        noisy.stats,
        calm.stats
    );
    assert!(noisy.stats.samples_max <= 1024);
}

/// Odd input never panics: a raster whose arrays do not match its size bakes as uncovered;
/// zero samples are clamped to one; outputs stay finite.
#[test]
fn odd_input_does_not_panic() {
    let lv = level(&open_quad(4), "quad");
    let scene = BakeScene::new(&lv.scene, Sky::Constant([1.0; 3])).unwrap();
    let mut broken = lv.raster.clone();
    broken.sample_offsets.truncate(3);
    let page = bake_page(&scene, &broken, 0, &BakeSettings::preview(), &|_, _| {});
    assert!(page.stats.covered_texels <= 2);
    let zero = BakeSettings {
        min_samples: 0,
        max_samples: 0,
        error_target: f32::NAN,
        ..BakeSettings::preview()
    };
    let page = bake_page(&scene, &lv.raster, 0, &zero, &|_, _| {});
    assert_eq!(page.stats.samples_max, 1);
    assert!(page.sh.iter().all(|v| v.is_finite()));
    let empty = BakeScene::new(&lv.scene, Sky::Constant([f32::NAN; 3]));
    assert_eq!(empty.unwrap_err().kind(), bake::ErrorKind::InvalidSky);
}

/// Issue 17: cancellation reaches the texel loop. A bake cancelled after 10 texels stops there
/// (each worker finishes at most the texel it is on) and returns nothing, instead of baking the
/// whole page first; the same bake uncancelled covers every texel.
#[test]
fn issue_17_a_cancelled_bake_stops_between_texels() {
    let l = level(&quad_with_box(), "quad");
    let scene = BakeScene::new(&l.scene, Sky::Constant([1.0; 3])).unwrap();
    let settings = BakeSettings::preview();
    let asked = std::sync::atomic::AtomicU64::new(0);
    let baked = std::sync::atomic::AtomicU64::new(0);
    let cancelled = || asked.fetch_add(1, std::sync::atomic::Ordering::SeqCst) >= 10;
    let progress = |d: u64, _| {
        baked.fetch_max(d, std::sync::atomic::Ordering::SeqCst);
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let out = pool.install(|| {
        bake::bake_page_cancellable(
            &scene,
            &l.raster,
            l.page as u32,
            &settings,
            &progress,
            &cancelled,
        )
    });
    assert!(out.is_none());
    let covered = (0..l.raster.width * l.raster.height)
        .filter(|&t| l.raster.chart[t as usize] != texel::UNCOVERED)
        .count() as u64;
    assert!(covered > 100, "{covered}");
    // Progress is reported every 64 texels: a bake that ran on would have reported it.
    assert_eq!(baked.load(std::sync::atomic::Ordering::SeqCst), 0);
    let full = bake::bake_page_cancellable(
        &scene,
        &l.raster,
        l.page as u32,
        &settings,
        &|_, _| {},
        &|| false,
    );
    assert_eq!(full.unwrap().stats.covered_texels, covered);
}

/// A page baked as 1, 2, 7 and 64 tiles (texel ranges of unequal length, merged in any order,
/// each tile through its blob) gives the page of `bake_page` bit for bit, invalid texels'
/// dilation and stats included; the plan's own bands too. Tiles that overlap, leave a gap or
/// come from another page are refused.
#[test]
fn any_tiling_gives_the_same_page() {
    let (lv, scene, settings) = sunlit_box();
    let page = lv.page as u32;
    let whole = bake_page(&scene, &lv.raster, page, &settings, &|_, _| {});
    assert!(
        whole.stats.invalid_texels > 0,
        "the box makes invalid texels to dilate"
    );
    let n = lv.raster.width * lv.raster.height;
    let tile = |r: std::ops::Range<u32>| {
        let t = bake::bake_tile(&scene, &lv.raster, page, &settings, r, &|_, _| {}, &|| {
            false
        })
        .unwrap();
        bake::TileBake::from_bytes(&t.to_bytes()).unwrap()
    };
    let same = |merged: &bake::PageBake, what: &str| {
        assert_eq!(bits(merged), bits(&whole), "{what}");
        assert_eq!(merged.irradiance, whole.irradiance, "{what}");
        assert_eq!(merged.light, whole.light, "{what}");
        assert_eq!(merged.valid, whole.valid, "{what}");
        let clear = |s: bake::PageStats| bake::PageStats {
            bake_seconds: 0.0,
            ..s
        };
        assert_eq!(clear(merged.stats), clear(whole.stats), "{what}");
    };
    for k in [1u32, 2, 7, 64] {
        // Cuts at uneven places: tile i ends at n * ((i + 1)^2) / k^2.
        let cuts: Vec<u32> = (0..=k)
            .map(|i| (u64::from(n) * u64::from(i * i) / u64::from(k * k)) as u32)
            .collect();
        let mut tiles: Vec<bake::TileBake> = cuts.windows(2).map(|c| tile(c[0]..c[1])).collect();
        tiles.reverse();
        let merged = bake::merge_tiles(&lv.raster, page, &tiles, &settings.denoise).unwrap();
        same(&merged, &format!("{k} tiles"));
    }
    let region = lv.layout.regions[0].as_ref().unwrap();
    let bands = bake::plan_tiles(
        lv.raster.width,
        lv.raster.height,
        [(region.x, region.y, region.width, region.height)],
        settings.max_samples,
        &bake::TileSettings { tile_texels: 16 },
    );
    assert!(bands.len() > 2, "{bands:?}");
    let tiles: Vec<_> = bands.into_iter().map(tile).collect();
    same(
        &bake::merge_tiles(&lv.raster, page, &tiles, &settings.denoise).unwrap(),
        "planned bands",
    );
    // Refused: a gap, an overlap, another page.
    let half = n / 2;
    for (what, tiles) in [
        ("gap", vec![tile(0..half - 1), tile(half..n)]),
        ("overlap", vec![tile(0..half + 1), tile(half..n)]),
        ("short", vec![tile(0..half)]),
    ] {
        let e = bake::merge_tiles(&lv.raster, page, &tiles, &settings.denoise).unwrap_err();
        assert_eq!(e.kind(), bake::ErrorKind::InvalidTile, "{what}: {e}");
    }
    let e = bake::merge_tiles(&lv.raster, page + 1, &[tile(0..n)], &settings.denoise).unwrap_err();
    assert!(e.message().contains("of page"), "{e}");
}
