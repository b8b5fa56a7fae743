//! Issue 14's tile benchmark: the same page baked as 1 tile and as about 64 tiles, alternately,
//! three rounds, each on a fresh cache; wall and CPU seconds of the whole level's run, the bake
//! jobs' share, and whether every layer's bytes agree.
//!
//! ```text
//! cargo run --release -p kiln --example tile_overhead [-- --threads 2 --samples 256 --tile-texels 256]
//! ```
//!
//! The level is the example Cornell box (one 512-squared page) at the draft preset.

use std::time::Instant;

use kiln::level::{BakeOptions, Confine, Level};
use kiln::preset::Preset;

fn cpu_seconds() -> f64 {
    // utime + stime of this process, from /proc (Linux), in clock ticks of 100 Hz.
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .map_or("", |(_, r)| r)
        .split_whitespace()
        .collect();
    let tick = |i: usize| {
        fields
            .get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (tick(11) + tick(12)) / 100.0
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str, default: usize| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let threads = arg("--threads", 2);
    let samples = arg("--samples", 256) as u32;
    // The box's page has about 20000 texels of regions: 256 covered texels a tile at 256
    // samples cuts it into about 64 tiles.
    let many = arg("--tile-texels", 256) as u64;
    println!(
        "Cornell box, draft preset, {samples} samples, {threads} threads; fresh cache per run"
    );
    println!(
        "| round | tile_texels | tiles | run wall (s) | run CPU (s) | bake jobs (s, summed) | tile blobs (MB) | same bytes as 1 tile |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for round in 1..=3 {
        let mut reference = None;
        // 0: one tile per page.
        for tile_texels in [0u64, many] {
            let dir = tempfile::tempdir()?;
            kiln::example::write_project(dir.path())?;
            std::fs::write(
                dir.path().join("cornell.kiln.toml"),
                format!(
                    "[layout]\npage_size = 512\npadding = 4\n[bake]\nbounces = 4\n\
                     tile_texels = {tile_texels}\n[sky]\nradiance = [0.0, 0.0, 0.0]\n"
                ),
            )?;
            let options = BakeOptions {
                preset: Preset::Draft,
                samples: Some(samples),
                bounces: None,
                threads: Some(threads),
                confine: Confine::LevelFolder,
            };
            let store = cas::Store::open(dir.path().join("cas"))?;
            let level = Level::load(&dir.path().join("cornell.gltf"), &options, &store)?;
            let (cpu0, t0) = (cpu_seconds(), Instant::now());
            let (manifest, report) = kiln::bake::run_level(
                &level,
                &store,
                &pipeline::RunControl::new(),
                &pipeline::NoEvents,
                &|_| {},
            )?;
            let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - cpu0);
            let tiles: Vec<_> = report
                .jobs
                .iter()
                .filter(|o| o.kind == pipeline::JobKind::BakeTile)
                .collect();
            let mut blob_bytes = 0u64;
            for o in &tiles {
                blob_bytes += store.len_of(&o.outputs["tile"])?;
            }
            let bake_jobs: f64 = report
                .jobs
                .iter()
                .filter(|o| {
                    matches!(
                        o.kind,
                        pipeline::JobKind::BakeTile | pipeline::JobKind::Bake
                    )
                })
                .map(|o| o.seconds)
                .sum();
            let layers: Vec<_> = manifest
                .lightmaps
                .iter()
                .flat_map(|l| l.layers.values().map(|f| f.blake3.clone()))
                .collect();
            let same = match &reference {
                None => {
                    reference = Some(layers);
                    "-".to_owned()
                }
                Some(r) => (r == &layers).to_string(),
            };
            println!(
                "| {round} | {tile_texels} | {} | {wall:.2} | {cpu:.2} | {bake_jobs:.2} | {:.1} | {same} |",
                tiles.len(),
                blob_bytes as f64 / 1e6
            );
        }
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!("\nLoad average at the end: {}", load.trim());
    Ok(())
}
