//! Prints where the time of one `stitch` call goes, phase by phase, at about 30k unknowns:
//!
//! `CARGO_TARGET_DIR=/work/targets/stitch cargo run --release -p stitch --example stitch_phases [LABEL]`
//!
//! The synthetic atlas of `stitch_quality` at 352^2 (35200 unknowns, one component, 3
//! channels, default settings). Each phase is the median over 15 calls (after 2 warm-up calls),
//! in milliseconds, printed as one markdown table row per phase.
//!
//! `... --example stitch_phases -- --against OLD_BINARY TRIALS` compares with another build of
//! this example (say, from the previous commit): it runs the two alternately `TRIALS` times
//! each and prints, per phase, the smallest of each build's medians side by side (the least
//! disturbed measurement on a shared, loaded machine; alternating keeps the load fair).

use stitch::{PageMap, Seams, StitchPhases, StitchSettings, stitch_timed};

#[path = "common/synthetic.rs"]
mod synthetic;

/// The `stitch_quality` synthetic atlas and its map.
fn synthetic(size: u32) -> (Seams, PageMap) {
    (synthetic::synthetic(size), synthetic::synthetic_map(size))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// One row of the table: its name and how to read it from the phases.
type Phase = (&'static str, fn(&StitchPhases) -> f64);

/// Runs `binary LABEL` and parses its `| phase | ms |` rows.
fn phase_rows(binary: &std::path::Path, label: &str) -> Vec<(String, f64)> {
    let out = std::process::Command::new(binary)
        .arg(label)
        .output()
        .expect("run the build to compare");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            let v = cells.get(2)?.parse::<f64>().ok()?;
            Some((cells[1].to_string(), v))
        })
        .collect()
}

/// The `--against` mode: alternate the two builds and keep each phase's smallest median.
fn compare(old: &str, trials: usize) {
    let me = std::env::current_exe().expect("own path");
    let mut names: Vec<String> = Vec::new();
    let mut best: [Vec<Option<f64>>; 2] = [Vec::new(), Vec::new()];
    for _ in 0..trials {
        // The new build first, so the rows follow its phase list.
        for (side, bin) in [(1, me.as_path()), (0, std::path::Path::new(old))] {
            for (name, v) in phase_rows(bin, ["before", "after"][side]) {
                let i = names.iter().position(|n| *n == name).unwrap_or_else(|| {
                    names.push(name.clone());
                    best[0].push(None);
                    best[1].push(None);
                    names.len() - 1
                });
                let b = &mut best[side][i];
                *b = Some(b.map_or(v, |b: f64| b.min(v)));
            }
        }
    }
    println!("| phase | before (ms) | after (ms) |");
    println!("|---|---|---|");
    let cell = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    for (i, name) in names.iter().enumerate() {
        println!("| {name} | {} | {} |", cell(best[0][i]), cell(best[1][i]));
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--against") {
        let old = args.get(2).expect("--against OLD_BINARY TRIALS");
        let trials = args.get(3).and_then(|t| t.parse().ok()).unwrap_or(5);
        compare(old, trials);
        return;
    }
    let label = args.get(1).cloned().unwrap_or_else(|| "this build".into());
    let (seams, map) = synthetic(352);
    let settings = StitchSettings::default();
    let mut runs: Vec<StitchPhases> = Vec::new();
    let mut stats = None;
    for i in 0..17 {
        let mut maps = vec![map.clone()];
        let (st, ph) = stitch_timed(&mut maps, &seams, &settings).expect("stitch");
        if i >= 2 {
            runs.push(ph);
        }
        stats = Some(st);
    }
    let st = stats.expect("ran");
    let col = |f: fn(&StitchPhases) -> f64| median(runs.iter().map(f).collect()) * 1e3;
    println!(
        "{label}: {} unknowns, {} points, {} components, factor {:.2} MiB, error after/before \
         {:.3e}\n",
        st.unknowns,
        st.points,
        st.components,
        st.factor_bytes as f64 / (1 << 20) as f64,
        st.error_after / st.error_before
    );
    println!("| phase | ms ({label}) |");
    println!("|---|---|");
    let phases: [Phase; 14] = [
        ("stitching points", |p| p.points),
        ("unknown numbering", |p| p.numbering),
        ("seam rows", |p| p.rows),
        ("gather input", |p| p.gather),
        ("components", |p| p.components),
        ("assembly", |p| p.assembly),
        ("fill-reducing ordering", |p| p.ordering),
        ("symbolic factorization", |p| p.symbolic),
        ("numeric factorization", |p| p.numeric),
        ("solve", |p| p.solve),
        ("per-component section (wall)", |p| p.components_wall),
        ("error evaluation", |p| p.error),
        ("write-back", |p| p.write_back),
        ("total", |p| p.total),
    ];
    for (name, f) in phases {
        println!("| {name} | {:.3} |", col(f));
    }
}
