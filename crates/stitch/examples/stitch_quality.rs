//! Prints the stitcher's quality tables (committed as QUALITY.md):
//!
//! `CARGO_TARGET_DIR=/work/targets/stitch cargo run --release -p stitch --example stitch_quality`
//!
//! (a) solve time and memory against the number of unknowns (about 10^3 to 10^6) on a
//! synthetic atlas with many seams joined into one component, sparse Cholesky against the CG
//! fallback (forced with `max_factor_bytes = 0`); (b) seam error after against strength, on the
//! synthetic atlas and on a baked cut cylinder (27-channel SH); (c) the time at about 30k
//! unknowns, against the ~1.5 s of a dense-order Cholesky quoted in the issue, phase by phase.

use std::time::Instant;

use bake::{BakeScene, BakeSettings, Sky, bake_page};
use scene::procedural::{GltfBuilder, NodeSpec, cut_cylinder};
use stitch::{
    PageMap, Seams, StitchPhases, StitchSettings, StitchStats, find_seams, stitch, stitch_timed,
};

#[path = "common/synthetic.rs"]
mod synthetic;
use synthetic::{synthetic, synthetic_map};

fn status_kib(field: &str) -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with(field))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Runs `f` and returns its result with the peak resident memory it added (MiB), from VmHWM
/// after resetting the high-water mark (`/proc/self/clear_refs` = 5).
fn with_peak<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    let base = status_kib("VmRSS:");
    let out = f();
    let peak = status_kib("VmHWM:");
    (out, peak.saturating_sub(base) as f64 / 1024.0)
}

fn run(seams: &Seams, map: &PageMap, settings: &StitchSettings) -> (StitchStats, f64, f64) {
    let mut maps = vec![map.clone()];
    let t = Instant::now();
    let (st, peak) = with_peak(|| stitch(&mut maps, seams, settings).expect("stitch"));
    (st, t.elapsed().as_secs_f64(), peak)
}

fn scaling() {
    println!("## (a) Solve time and memory against unknowns\n");
    println!(
        "Synthetic atlas, one component, 3 channels, default strength 0.1. `factor MiB` is the \
         estimated Cholesky memory (values plus numeric scratch) from the symbolic factorization; \
         `peak MiB` the resident-memory high-water mark added by the whole `stitch` call. CG: \
         Jacobi preconditioner, warm start, relative residual 1e-10.\n"
    );
    println!(
        "| page | unknowns | points | solver | seconds | factor MiB | peak MiB | CG iters | error after/before |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for size in [64u32, 200, 352, 640, 2048] {
        let seams = synthetic(size);
        let map = synthetic_map(size);
        for (name, budget) in [("Cholesky", 2u64 << 30), ("CG", 0)] {
            let settings = StitchSettings {
                max_factor_bytes: budget,
                ..Default::default()
            };
            let (st, secs, peak) = run(&seams, &map, &settings);
            println!(
                "| {size}^2 | {} | {} | {name} | {secs:.3} | {:.1} | {peak:.0} | {} | {:.2e} |",
                st.unknowns,
                st.points,
                st.factor_bytes as f64 / (1 << 20) as f64,
                st.cg_iterations,
                st.error_after / st.error_before
            );
        }
    }
    println!();
}

fn strength_synthetic() {
    println!("## (b1) Seam error after against strength, synthetic atlas 640^2\n");
    println!(
        "| strength | unknowns | seconds | error before | error after | after/before | deviation |"
    );
    println!("|---|---|---|---|---|---|---|");
    let seams = synthetic(640);
    let map = synthetic_map(640);
    for strength in [0.01, 0.03, 0.1, 0.3, 1.0, 3.0] {
        let settings = StitchSettings {
            strength,
            ..Default::default()
        };
        let (st, secs, _) = run(&seams, &map, &settings);
        println!(
            "| {strength} | {} | {secs:.3} | {:.4} | {:.2e} | {:.2e} | {:.4} |",
            st.unknowns,
            st.error_before,
            st.error_after,
            st.error_after / st.error_before,
            st.deviation
        );
    }
    println!();
}

fn strength_baked() {
    let res = 128;
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("cyl", cut_cylinder(64, 16));
    b.nodes.push(NodeSpec::mesh("cyl", m).resolution(res));
    let level = fixtures::import(&b).expect("import");
    let layout = atlas::layout(&level);
    let scene = BakeScene::new(&level, Sky::Constant([1.0, 0.8, 0.6])).expect("bake scene");
    let settings = BakeSettings {
        min_samples: 16,
        max_samples: 16,
        ..BakeSettings::preview()
    };
    let t = Instant::now();
    let maps: Vec<PageMap> = (0..layout.pages.len())
        .map(|p| {
            let raster = texel::rasterize_page(&level, &layout, p);
            let page = bake_page(&scene, &raster, p as u32, &settings, &|_, _| {});
            PageMap {
                width: layout.pages[p].width,
                height: layout.pages[p].height,
                channels: 27,
                data: page.sh,
            }
        })
        .collect();
    let bake_secs = t.elapsed().as_secs_f64();
    let seams = find_seams(&level, &layout, &StitchSettings::default());
    println!(
        "## (b2) Seam error after against strength, baked cut cylinder\n\n\
         Cut cylinder 64 x 16 quads at resolution {res}, constant sky (1, 0.8, 0.6), 16 samples \
         per texel (baked in {bake_secs:.2} s), all 27 SH floats stitched; {} seam edges.\n",
        seams.edges.len()
    );
    println!(
        "| strength | points | unknowns | seconds | error before | error after | after/before | deviation |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for strength in [0.01, 0.03, 0.1, 0.3, 1.0, 3.0] {
        let mut m = maps.clone();
        let s = StitchSettings {
            strength,
            ..Default::default()
        };
        let st = stitch(&mut m, &seams, &s).expect("stitch");
        println!(
            "| {strength} | {} | {} | {:.4} | {:.4} | {:.2e} | {:.2e} | {:.4} |",
            st.points,
            st.unknowns,
            st.solve_seconds,
            st.error_before,
            st.error_after,
            st.error_after / st.error_before,
            st.deviation
        );
    }
    println!();
}

fn thirty_k() {
    let seams = synthetic(352);
    let map = synthetic_map(352);
    let settings = StitchSettings::default();
    // Best of 15 (the first run pays page faults, and the shared machine's load comes and
    // goes); the phases are those of the best run.
    let mut best = (f64::INFINITY, StitchPhases::default());
    let mut unknowns = 0;
    for _ in 0..15 {
        let mut maps = vec![map.clone()];
        let t = Instant::now();
        let (st, ph) = stitch_timed(&mut maps, &seams, &settings).expect("stitch");
        let secs = t.elapsed().as_secs_f64();
        if secs < best.0 {
            best = (secs, ph);
        }
        unknowns = st.unknowns;
    }
    let (best, ph) = best;
    println!("## (c) Against the dense-order baseline\n");
    println!(
        "At {unknowns} unknowns (one component, 3 channels) the whole stitch takes {:.1} ms \
         (best of 15), against about 1.5 s for a Cholesky without fill-reducing ordering on this \
         kind of machine: {:.0}x faster. Where the time goes in that run \
         (`stitch::stitch_timed`; the per-component phases are summed over components):\n",
        best * 1e3,
        1.5 / best
    );
    println!("| phase | ms |");
    println!("|---|---|");
    let rows: [(&str, f64); 14] = [
        ("stitching points", ph.points),
        ("unknown numbering", ph.numbering),
        ("seam rows", ph.rows),
        ("gather input", ph.gather),
        ("components", ph.components),
        ("assembly", ph.assembly),
        ("fill-reducing ordering (COLAMD)", ph.ordering),
        ("symbolic factorization", ph.symbolic),
        ("numeric factorization", ph.numeric),
        ("solve", ph.solve),
        ("per-component section (wall)", ph.components_wall),
        ("error evaluation", ph.error),
        ("write-back", ph.write_back),
        ("total", ph.total),
    ];
    for (name, s) in rows {
        println!("| {name} | {:.2} |", s * 1e3);
    }
    println!();
}

fn main() {
    println!("# Stitch quality: time, memory and error\n");
    println!(
        "Generated by `CARGO_TARGET_DIR=/work/targets/stitch cargo run --release -p stitch \
         --example stitch_quality` on the shared 2-core machine (timings are wall clock and \
         vary with its load). Errors are DESIGN.md section 7's seam error (RMS of the two \
         sides' difference over stitching points and channels, over the mean seam texel \
         value).\n"
    );
    scaling();
    strength_synthetic();
    strength_baked();
    thirty_k();
}
