//! Re-stitching BC6H on the block endpoints, on the cut-cylinder seam scene imported through
//! the real glTF path (`tests/common`).

mod common;

use bcn::CompressedPage;
use bcn::encode::{Quality, encode_bc6h};
use common::{
    radiance, seam_scene, seam_scene_with, sun_lit_full_sky_seam_scene, sun_lit_seam_scene,
};
use restitch::ErrorKind;
use restitch::{RestitchSettings, RestitchStats, restitch_bc6h};

/// The issue's acceptance test. Expected: stitching leaves the source nearly continuous
/// (`seam_error_source` small), plain compression reopens the seam, and re-stitching brings it
/// back to at most `max(1.5 x source, 0.002)` (0.002 = 0.2% of the seam's mean value, since the
/// errors are already divided by that mean), below plain; RMSLE rises by at most 10%.
#[test]
fn cylinder_seam_is_restitched() {
    let scene = seam_scene(64, 16, 4);
    assert!(!scene.seams.edges.is_empty());
    let (pages, stats) = scene.restitch(&RestitchSettings::default());
    assert!(stats.seam_blocks > 0 && stats.points > 0, "{stats:?}");
    assert!(
        stats.seam_error_plain > stats.seam_error_source,
        "{stats:?}"
    );
    // Measured (dev build): plain 0.0393, re-stitched 0.0048 (0.12x; the stitched source has
    // 0.0042). The issue's bound itself is `issue_bound_on_cylinder_seam`.
    assert!(
        stats.seam_error_restitched < 0.2 * stats.seam_error_plain,
        "{stats:?}"
    );
    assert!(
        stats.rmsle_restitched <= 1.1 * stats.rmsle_plain,
        "{stats:?}"
    );
    assert!(stats.objective_restitched <= stats.objective_plain);
    assert!(stats.blocks_changed > 0 && stats.blocks_changed <= stats.seam_blocks);
    // Only seam blocks change, and every block still parses and packs to itself.
    let changed = pages[0]
        .blocks
        .chunks_exact(16)
        .zip(scene.plain[0].blocks.chunks_exact(16))
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(changed, stats.blocks_changed);
    for chunk in pages[0].blocks.chunks_exact(16) {
        let b = bcn::bc6h::Bc6hBlock::parse(chunk.try_into().unwrap()).unwrap();
        assert_eq!(b.pack().unwrap(), chunk);
    }
    // The reported restitched seam error is that of the bytes written (verified by decoding).
    let again = restitch_bc6h(
        &mut pages.clone(),
        &scene.source,
        &scene.seams,
        &scene.stitch_settings,
        &RestitchSettings::default(),
    )
    .unwrap();
    assert!((again.seam_error_plain - stats.seam_error_restitched).abs() < 1e-12);
}

/// The issue's acceptance bound on the 64x64 cylinder: re-stitched seam error at most
/// `max(1.5 x source, 0.002)` and below plain compression (0.0390), with RMSLE at most 10%
/// above plain. The index and endpoint descent alone (no ISPC re-encode starts) carries most of
/// the gain (the encoder's fixed indices were the limit): within 2x the source and a sixth of
/// plain. Since the cylinder's page is only as tall as its chart (64 x 32, the chart's last row
/// on the page's edge), the source is 0.00342 and the descent alone 0.00584; when the page
/// was the whole UV square they were 0.00424 and 0.0054 (within 1.5x).
#[test]
fn issue_bound_on_cylinder_seam() {
    let scene = seam_scene(64, 16, 4);
    let (_, stats) = scene.restitch(&RestitchSettings::default());
    let bound = (1.5 * stats.seam_error_source).max(0.002);
    assert!(stats.seam_error_restitched <= bound, "{stats:?}");
    assert!(
        stats.seam_error_restitched < stats.seam_error_plain,
        "{stats:?}"
    );
    assert!(
        stats.rmsle_restitched <= 1.1 * stats.rmsle_plain,
        "{stats:?}"
    );
    assert!(stats.blocks_reencoded > 0 && stats.blocks_reencoded <= stats.blocks_changed);
    let (_, descent_only) = scene.restitch(&RestitchSettings {
        reencode: false,
        ..RestitchSettings::default()
    });
    assert!(
        descent_only.seam_error_restitched <= 2.0 * stats.seam_error_source
            && descent_only.seam_error_restitched < stats.seam_error_plain / 6.0,
        "{descent_only:?}"
    );
    assert!(
        descent_only.rmsle_restitched <= 1.1 * descent_only.rmsle_plain,
        "{descent_only:?}"
    );
}

/// Same inputs, same bytes, on 1 and 2 threads (the channel solves run in parallel).
#[test]
fn restitch_is_deterministic_across_thread_counts() {
    let scene = seam_scene(32, 16, 4);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| scene.restitch(&RestitchSettings::default()).0)
    };
    assert_eq!(run(1), run(2));
}

/// Issue 13, item 5: the sweeps run the independent seam components in parallel (a pillar's
/// seam never reads another's blocks); on a page of six cut cylinders, 1, 2 and 3 threads write
/// the same bytes and stats. Expected quality: what the serial sweep gave before the change
/// (measured with both: seam error 0.0416 plain -> 0.0206 re-stitched, RMSLE +4.9%, under the 5%
/// budget, which binds on these small charts).
#[test]
fn issue_13_parallel_components_give_the_same_bytes_on_any_thread_count() {
    let scene = common::pillars_seam_scene(6, 32);
    assert_eq!(scene.plain.len(), 1, "one page");
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| scene.restitch(&RestitchSettings::default()))
    };
    let (pages, stats) = run(1);
    for threads in [2, 3] {
        let (p, s) = run(threads);
        assert_eq!(p, pages, "{threads} threads");
        assert_eq!(
            RestitchStats { seconds: 0.0, ..s },
            RestitchStats {
                seconds: 0.0,
                ..stats.clone()
            }
        );
    }
    assert!(
        stats.seam_error_restitched < 0.55 * stats.seam_error_plain,
        "{stats:?}"
    );
    assert!(stats.rmsle_restitched <= 1.05 * stats.rmsle_plain * (1.0 + 1e-9));
    assert!(stats.objective_restitched <= stats.objective_plain);
}

/// A map that is already continuous and constant across the cut compresses to exact constant
/// blocks with no seam error: re-stitching has nothing to gain and changes no byte.
#[test]
fn constant_map_is_left_alone() {
    let scene = seam_scene_with(32, 16, 4, Quality::basic(), &|_, _| [0.75, 2.0, 0.125]);
    let (pages, stats) = scene.restitch(&RestitchSettings::default());
    // Zero up to the rounding of the bilinear weights' sum (1 - 1 in f64).
    assert!(stats.seam_error_plain < 1e-12, "{stats:?}");
    assert!(stats.seam_error_restitched < 1e-12, "{stats:?}");
    assert_eq!(stats.blocks_changed, 0);
    assert_eq!(pages, scene.plain);
}

/// Values above 65504, infinities, denormals, zeros and NaN in the source: the encoder clamps
/// them, the re-stitcher sanitizes the same way; results are finite and never worse than plain.
#[test]
fn extreme_source_values_are_defined() {
    let specials = [f32::NAN, 1e6, f32::INFINITY, -3.0, 1e-7, 0.0, 6e-5, 70000.0];
    let fill = move |u: f32, v: f32| {
        let i = ((u * 37.0 + v * 91.0) as usize) % 16;
        if i < specials.len() {
            [
                specials[i],
                radiance(u, v)[1],
                specials[(i + 3) % specials.len()],
            ]
        } else {
            radiance(u, v)
        }
    };
    // The stitcher rejects non-finite texels, so stitch a finite copy and then put the
    // specials back into the compressed-from source.
    let finite = move |u: f32, v: f32| fill(u, v).map(|x| if x.is_finite() { x } else { 0.0 });
    let mut scene = seam_scene_with(32, 16, 4, Quality::fast(), &finite);
    for m in &mut scene.source {
        let w = m.width;
        for (t, px) in m.data.chunks_exact_mut(3).enumerate() {
            let u = ((t as u32 % w) as f32 + 0.5) / w as f32;
            let v = ((t as u32 / w) as f32 + 0.5) / w as f32;
            let f = fill(u, v);
            for c in 0..3 {
                if !f[c].is_finite() {
                    px[c] = f[c];
                }
            }
        }
        let rgb: Vec<[f32; 3]> = m.data.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let (blocks, stats) =
            encode_bc6h(&rgb, m.width as usize, m.height as usize, Quality::fast()).unwrap();
        assert!(stats.clamped.nan > 0 && stats.clamped.too_large > 0);
        scene.plain[0] = CompressedPage {
            width: m.width,
            height: m.height,
            blocks,
        };
    }
    let (pages, stats) = scene.restitch(&RestitchSettings::default());
    for v in [
        stats.seam_error_plain,
        stats.seam_error_restitched,
        stats.rmsle_plain,
        stats.rmsle_restitched,
        stats.objective_restitched,
    ] {
        assert!(v.is_finite(), "{stats:?}");
    }
    assert!(stats.objective_restitched <= stats.objective_plain);
    for t in pages[0].decode().unwrap() {
        assert!(
            t.iter()
                .all(|v| v.is_finite() && *v >= 0.0 && *v <= 65504.0)
        );
    }
}

/// Mismatched inputs are errors, not panics, and leave the pages untouched.
#[test]
fn mismatched_inputs_are_errors() {
    let scene = seam_scene(32, 16, 4);
    let s = RestitchSettings::default();
    let mut pages = scene.plain.clone();
    let e = restitch_bc6h(&mut pages, &[], &scene.seams, &scene.stitch_settings, &s).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::PageMismatch);
    let mut short = scene.plain.clone();
    short[0].blocks.pop();
    let e = restitch_bc6h(
        &mut short,
        &scene.source,
        &scene.seams,
        &scene.stitch_settings,
        &s,
    )
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::BlockBuffer);
    let bad = RestitchSettings {
        source_weight: f64::NAN,
        ..s
    };
    let e = restitch_bc6h(
        &mut pages,
        &scene.source,
        &scene.seams,
        &scene.stitch_settings,
        &bad,
    )
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Settings);
    assert_eq!(pages, scene.plain);
}

/// Issue 12 step 6: on the sun-lit cut cylinder (`common::sun_lit_seam_scene`: sun along
/// (0, -0.4, -1), sky 0.2 to 0.3, 64-texel node, 128-sample noise; the layer that carries the
/// sun, dark on the shadowed side), the objective alone trades the dark texels' log error for
/// seam error: RMSLE +15.2% over plain BC6H (0.02389 -> 0.02752; the issue measured +14% on a
/// bake). With the default bound (`max_rmsle_rise = 0.05`) RMSLE stays within 10% of plain
/// (measured +0.1%, 0.02390) and the seam error is still cut to under a quarter of plain
/// (measured 0.05164 -> 0.00473, 0.09x; 0.01219 without the bound, because the budget steers
/// the refinement rather than undoing it). Deterministic: two runs give the same bytes.
#[test]
fn issue_12_restitch_holds_rmsle_on_a_sun_lit_cylinder() {
    let scene = sun_lit_seam_scene();
    let (_, unbounded) = scene.restitch(&RestitchSettings {
        max_rmsle_rise: f64::INFINITY,
        ..RestitchSettings::default()
    });
    // The issue's rise, reproduced: past the 10% bound without the RMSLE budget.
    assert!(
        unbounded.rmsle_restitched > 1.1 * unbounded.rmsle_plain,
        "{unbounded:?}"
    );
    let (pages, stats) = scene.restitch(&RestitchSettings::default());
    assert!(
        stats.rmsle_restitched <= 1.1 * stats.rmsle_plain,
        "{stats:?}"
    );
    // The budget itself: 5% (to the rounding of the sums).
    assert!(
        stats.rmsle_restitched <= 1.05 * stats.rmsle_plain * (1.0 + 1e-9),
        "{stats:?}"
    );
    assert!(
        stats.seam_error_restitched < 0.25 * stats.seam_error_plain,
        "{stats:?}"
    );
    assert!(
        stats.objective_restitched <= stats.objective_plain,
        "{stats:?}"
    );
    let changed = pages[0]
        .blocks
        .chunks_exact(16)
        .zip(scene.plain[0].blocks.chunks_exact(16))
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(changed, stats.blocks_changed);
    assert!(stats.blocks_changed <= stats.seam_blocks);
    let (again, _) = scene.restitch(&RestitchSettings::default());
    assert_eq!(pages, again);
}

/// Issue 16 item 4: when the continuous solution alone spends more than the RMSLE budget, the
/// refinement also starts from the encoder's blocks and keeps the lower objective. On the
/// sun-lit cylinder the continuous solution overshoots; the encoder's start wins, and the seam
/// error drops to under an eighth of plain (measured 0.0047, 0.09x; the continuous start alone
/// gave 0.0091, 0.18x). The result's objective is never above either start's.
#[test]
fn issue_16_restitch_starts_from_the_encoder_when_the_continuous_solution_overspends() {
    let scene = sun_lit_seam_scene();
    let (_, stats) = scene.restitch(&RestitchSettings::default());
    assert_eq!(stats.start, restitch::Start::Encoder, "{stats:?}");
    assert!(stats.continuous_fallback.is_none(), "{stats:?}");
    assert!(
        stats.seam_error_restitched < 0.125 * stats.seam_error_plain,
        "{stats:?}"
    );
    assert!(
        stats.rmsle_restitched <= 1.05 * stats.rmsle_plain * (1.0 + 1e-9),
        "{stats:?}"
    );
    // No continuous solve at all (the encoder's endpoints quantized back): the same start.
    let (_, encoder) = scene.restitch(&RestitchSettings {
        iterations: 0,
        ..RestitchSettings::default()
    });
    assert!(stats.objective_restitched <= encoder.objective_restitched * (1.0 + 1e-12));
    // Where the continuous solution stays within the budget (no bound at all), it is kept.
    let (_, unbounded) = scene.restitch(&RestitchSettings {
        max_rmsle_rise: f64::INFINITY,
        ..RestitchSettings::default()
    });
    assert_eq!(
        unbounded.start,
        restitch::Start::Continuous,
        "{unbounded:?}"
    );
}

/// Where the budget never binds it changes nothing: on the full-sky variant of the sun-lit
/// cylinder (an ambient-like map, 0.6 to 3.7) the objective alone raises RMSLE about 1.2%, under
/// the 5% budget, and the bounded re-stitch writes the same bytes as the unbounded one.
#[test]
fn rmsle_budget_that_does_not_bind_changes_nothing() {
    let scene = sun_lit_full_sky_seam_scene();
    let (bounded, stats) = scene.restitch(&RestitchSettings::default());
    let (unbounded, _) = scene.restitch(&RestitchSettings {
        max_rmsle_rise: f64::INFINITY,
        ..RestitchSettings::default()
    });
    assert!(
        stats.rmsle_restitched <= 1.05 * stats.rmsle_plain,
        "{stats:?}"
    );
    assert_eq!(stats.blocks_reverted, 0);
    assert_eq!(bounded, unbounded);
}

/// The bound holds whatever the objective asks: with a source weight of 0.04 (which let RMSLE
/// rise 33% to 76% before the bound, QUALITY.md) and with the refinement sweeps off (only the
/// backstop that reverts the blocks whose log error rose most), RMSLE ends at most
/// `max_rmsle_rise` above plain, and the objective never above plain.
#[test]
fn rmsle_bound_holds_for_a_weak_source_weight() {
    let scene = seam_scene(64, 16, 4);
    for (search_sweeps, max_rmsle_rise) in [(2, 0.05), (0, 0.05), (2, 0.0)] {
        let settings = RestitchSettings {
            source_weight: 0.04,
            search_sweeps,
            max_rmsle_rise,
            ..RestitchSettings::default()
        };
        let (_, stats) = scene.restitch(&settings);
        assert!(
            stats.rmsle_restitched <= (1.0 + max_rmsle_rise) * stats.rmsle_plain * (1.0 + 1e-9),
            "{settings:?}: {stats:?}"
        );
        assert!(
            stats.objective_restitched <= stats.objective_plain,
            "{stats:?}"
        );
    }
}

/// Issue 16: a continuous solve that fails numerically (here a source weight of 1e200, whose
/// squares overflow the normal equations to infinity: the factorization or its step is not
/// finite) degrades to the refinement from the encoder's blocks, with the reason in the stats,
/// instead of failing the level; the result still never scores worse than plain compression
/// and the RMSLE bound holds. With the default weight the solve runs (no fallback).
#[test]
fn issue_16_a_failed_continuous_solve_falls_back() {
    let scene = seam_scene(64, 16, 4);
    let (_, fine) = scene.restitch(&RestitchSettings::default());
    assert_eq!(fine.continuous_fallback, None, "{fine:?}");
    let settings = RestitchSettings {
        source_weight: 1e200,
        ..RestitchSettings::default()
    };
    let (_, stats) = scene.restitch(&settings);
    let why = stats.continuous_fallback.as_deref().unwrap_or("");
    assert!(
        why.contains("Cholesky") || why.contains("non-finite"),
        "{stats:?}"
    );
    assert!(
        stats.rmsle_restitched <= 1.05 * stats.rmsle_plain * (1.0 + 1e-9),
        "{stats:?}"
    );
    assert!(
        stats.seam_error_restitched <= stats.seam_error_plain * (1.0 + 1e-9),
        "{stats:?}"
    );
}
