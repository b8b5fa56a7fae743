//! Re-stitching a baked level, setting by setting (issue 16, item 4): where the seam error goes
//! on a level with hundreds of seam blocks, and why.
//!
//! ```text
//! restitch_level LEVEL.gltf OUT [--quality very_fast|fast|basic|slow|very_slow] [--only 'RUN;...']
//!     [--layer ambient|directional]
//! ```
//!
//! Reads the level (its sidecar's `[layout]` and `[stitch]` apply) and the stitched `ambient`
//! (or `--layer`) layer of each page from `kiln bake`'s output folder `OUT` (`OUT/<page>/ambient.exr`),
//! compresses every page with the ISPC encoder at the given quality (default `basic`), and
//! re-stitches with the presets and with one setting changed at a time. Prints one markdown row
//! per run: seam error of the stitched source, of plain compression and re-stitched (RMS over
//! stitching points, `restitch`'s definition), the ratio to the stitched error (the issue's
//! target is at most 1.5), RMSLE rise, the block counts, the objective `J` of the kept start
//! and of the other (when both were refined), and a digest of the re-stitched blocks
//! (`DefaultHasher`, fixed keys: two runs that print the same digest wrote the same bytes). `--only 'preview;final'` runs only the
//! runs of those names (for profiling one of them).

use std::hash::{DefaultHasher, Hash, Hasher};
use std::path::{Path, PathBuf};
use std::time::Instant;

use bcn::CompressedPage;
use bcn::encode::{Quality, encode_bc6h};
use restitch::RestitchSettings;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(level), Some(out)) = (args.first(), args.get(1)) else {
        eprintln!("usage: restitch_level LEVEL.gltf OUT [--quality NAME]");
        std::process::exit(2);
    };
    let quality = match args
        .iter()
        .position(|a| a == "--quality")
        .map(|i| args[i + 1].as_str())
    {
        None | Some("basic") => Quality::basic(),
        Some("very_fast") => Quality::very_fast(),
        Some("fast") => Quality::fast(),
        Some("slow") => Quality::slow(),
        Some("very_slow") => Quality::very_slow(),
        Some(other) => panic!("unknown quality {other:?}"),
    };
    let layer = args
        .iter()
        .position(|a| a == "--layer")
        .map_or("ambient", |i| args[i + 1].as_str());
    let scene = scene::import(Path::new(level)).expect("the level imports");
    let layout = atlas::layout(&scene);
    let stitch_settings =
        stitch::StitchSettings::from_stage_table(scene.settings.stages.get("stitch"))
            .expect("[stitch] settings");
    let seams = stitch::find_seams(&scene, &layout, &stitch_settings);
    let mut source = Vec::new();
    let mut plain = Vec::new();
    for page in &layout.pages {
        let path: PathBuf = Path::new(out).join(&page.id).join(format!("{layer}.exr"));
        let img = formats::read_exr(
            &path,
            formats::Channels::Named(&["R", "G", "B"]),
            &formats::ReadLimits::default(),
        )
        .expect("the page's ambient layer reads");
        let rgb: Vec<[f32; 3]> = img
            .data
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let (blocks, _) = encode_bc6h(&rgb, img.width, img.height, quality).expect("encodes");
        plain.push(CompressedPage {
            width: img.width as u32,
            height: img.height as u32,
            blocks,
        });
        source.push(stitch::PageMap {
            width: img.width as u32,
            height: img.height as u32,
            channels: 3,
            data: img.data,
        });
    }
    println!(
        "{level}: {} pages, {} seam edges, compressed with `{}`\n",
        layout.pages.len(),
        seams.edges.len(),
        quality.name
    );
    println!(
        "| run | ms | seam stitched | seam plain | seam restitched | restitched / stitched | RMSLE rise | seam blocks | changed | re-encoded | clamped | reverted | start | J | other start's J | continuous | digest |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let final_q = RestitchSettings::final_quality();
    let runs: Vec<(&str, RestitchSettings)> = vec![
        ("preview", RestitchSettings::preview()),
        ("final", final_q),
        (
            "final, no RMSLE bound",
            RestitchSettings {
                max_rmsle_rise: f64::INFINITY,
                ..final_q
            },
        ),
        (
            "final, RMSLE bound 0.5",
            RestitchSettings {
                max_rmsle_rise: 0.5,
                ..final_q
            },
        ),
        (
            "final, source weight 0.05",
            RestitchSettings {
                source_weight: 0.05,
                ..final_q
            },
        ),
        (
            "final, 4 sweeps",
            RestitchSettings {
                search_sweeps: 4,
                ..final_q
            },
        ),
        (
            "final, restarts at slow",
            RestitchSettings {
                reencode_quality: Quality::slow(),
                ..final_q
            },
        ),
        (
            "final, restarts at basic",
            RestitchSettings {
                reencode_quality: Quality::basic(),
                ..final_q
            },
        ),
        (
            "final, no continuous solve",
            RestitchSettings {
                iterations: 0,
                ..final_q
            },
        ),
    ];
    let only: Option<Vec<&str>> = args
        .iter()
        .position(|a| a == "--only")
        .map(|i| args[i + 1].split(';').collect());
    for (name, settings) in runs {
        if only.as_ref().is_some_and(|o| !o.contains(&name)) {
            continue;
        }
        let mut pages = plain.clone();
        let t = Instant::now();
        let s = restitch::restitch_bc6h(&mut pages, &source, &seams, &stitch_settings, &settings)
            .expect("re-stitches");
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let mut hasher = DefaultHasher::new();
        for page in &pages {
            page.blocks.hash(&mut hasher);
        }
        println!(
            "| {name} | {ms:.0} | {:.5} | {:.5} | {:.5} | {:.2} | {:+.1}% | {} | {} | {} | {} | {} | {} | {:.5} | {} | {} | {:016x} |",
            s.seam_error_source,
            s.seam_error_plain,
            s.seam_error_restitched,
            s.seam_error_restitched / s.seam_error_source,
            100.0 * (s.rmsle_restitched / s.rmsle_plain - 1.0),
            s.seam_blocks,
            s.blocks_changed,
            s.blocks_reencoded,
            s.blocks_clamped,
            s.blocks_reverted,
            s.start.name(),
            s.objective_restitched,
            s.objective_other_start
                .map_or("-".to_owned(), |j| format!("{j:.5}")),
            s.continuous_fallback.as_deref().unwrap_or("ran"),
            hasher.finish(),
        );
    }
}
