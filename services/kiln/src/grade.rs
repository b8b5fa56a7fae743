//! `kiln grade`: colour grading LUTs (crate `grade`).
//!
//! - `kiln grade identity -o STRIP.png --size N`: the identity strip (`N^2 x N`) to paste into a
//!   screenshot before grading it.
//! - `kiln grade extract GRADED.png -o LUT.cube [--size N] [--strip X,Y]`: the classic straight
//!   extraction from the graded strip at `X,Y`.
//! - `kiln grade fit --source SRC.png --target GRADED.png [--pair SRC GRADED]... [--strip X,Y]
//!   [--size 33] [--storage rgba8|rgb10a2|rgba16f] [--smoothness S] -o LUT.cube`: the
//!   least-squares fit over every pixel of every pair; writes `LUT.cube`, the strip `LUT.png`,
//!   the volumes `LUT.dds` and `LUT.ktx2` in the storage format, and the report `LUT.json`
//!   (per pair: the fit's error in 8-bit codes and, with `--strip`, the straight extraction's).

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use clap::Subcommand;
use grade::{FitSettings, Pairs, Storage};
use serde_json::{Value, json};

/// `kiln grade` subcommands.
#[derive(Debug, Subcommand)]
pub enum GradeAction {
    /// Write the identity strip (N*N x N pixels, 8-bit sRGB PNG) to paste into a screenshot.
    Identity {
        /// The PNG to write.
        #[arg(short = 'o', long = "out")]
        out: PathBuf,
        /// LUT entries per axis.
        #[arg(long, default_value_t = 33)]
        size: usize,
    },
    /// Read the LUT back from a graded screenshot's identity strip (the classic workflow).
    Extract {
        /// The graded screenshot (8-bit PNG).
        graded: PathBuf,
        /// The `.cube` file to write.
        #[arg(short = 'o', long = "out")]
        out: PathBuf,
        /// LUT entries per axis (the strip's size).
        #[arg(long, default_value_t = 33)]
        size: usize,
        /// The strip's top-left corner in the image.
        #[arg(long, default_value = "0,0", value_parser = parse_xy)]
        strip: [u32; 2],
    },
    /// Fit the LUT that makes the game's rendering of the sources match the graded targets.
    Fit {
        /// A source screenshot (8-bit PNG), with `--target`.
        #[arg(long, requires = "target")]
        source: Option<PathBuf>,
        /// The source graded in the editor (same size), with `--source`.
        #[arg(long, requires = "source")]
        target: Option<PathBuf>,
        /// More source and graded pairs: `--pair SRC GRADED`, repeatable; one fit for all.
        #[arg(long, num_args = 2, value_names = ["SRC", "GRADED"], action = clap::ArgAction::Append)]
        pair: Vec<PathBuf>,
        /// Where the identity strip is in the first pair (for the report's comparison with
        /// straight extraction; its pixels are fitted like any other).
        #[arg(long, value_parser = parse_xy)]
        strip: Option<[u32; 2]>,
        /// LUT entries per axis.
        #[arg(long, default_value_t = 33)]
        size: usize,
        /// How the game stores the LUT.
        #[arg(long, default_value = "rgba8", value_parser = parse_storage)]
        storage: Storage,
        /// Weight of the smoothness (Laplacian) term against the mean pixels per entry.
        #[arg(long, default_value_t = FitSettings::new(33, Storage::Rgba8).smoothness)]
        smoothness: f64,
        /// The `.cube` file; `.png`, `.dds`, `.ktx2` and `.json` beside it share its stem.
        #[arg(short = 'o', long = "out")]
        out: PathBuf,
        /// Print the report on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// Parses `X,Y`.
pub fn parse_xy(s: &str) -> Result<[u32; 2], String> {
    let (x, y) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: give the position as X,Y"))?;
    let p = |t: &str| {
        t.trim()
            .parse::<u32>()
            .map_err(|_| format!("{s:?}: X and Y must be non-negative integers"))
    };
    Ok([p(x)?, p(y)?])
}

fn parse_storage(s: &str) -> Result<Storage, String> {
    Storage::from_name(s).ok_or_else(|| format!("{s:?}: storage is rgba8, rgb10a2 or rgba16f"))
}

fn check_size(size: usize) -> anyhow::Result<()> {
    if !grade::SIZE_RANGE.contains(&size) {
        bail!(
            "--size {size}: the LUT size must be in {}..={}",
            grade::SIZE_RANGE.start(),
            grade::SIZE_RANGE.end()
        );
    }
    Ok(())
}

/// Runs a `kiln grade` subcommand.
pub fn run(action: GradeAction) -> anyhow::Result<()> {
    match action {
        GradeAction::Identity { out, size } => {
            check_size(size)?;
            let strip = grade::identity_strip(size)?;
            grade::write_png(&out, &strip)?;
            eprintln!(
                "wrote {} ({}x{})",
                out.display(),
                strip.width(),
                strip.height()
            );
            Ok(())
        }
        GradeAction::Extract {
            graded,
            out,
            size,
            strip,
        } => {
            check_size(size)?;
            let image = grade::read_png(&graded)?;
            let lut =
                grade::extract(&image, size, strip[0], strip[1]).map_err(|e| e.at(&graded))?;
            let comments = vec![format!(
                "kiln grade extract: straight extraction from {} at {},{}",
                graded.display(),
                strip[0],
                strip[1]
            )];
            grade::write_cube(&out, &lut, &comments)?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
        GradeAction::Fit {
            source,
            target,
            pair,
            strip,
            size,
            storage,
            smoothness,
            out,
            json,
        } => {
            let mut pairs: Vec<(PathBuf, PathBuf)> = Vec::new();
            if let (Some(s), Some(t)) = (source, target) {
                pairs.push((s, t));
            }
            for p in pair.chunks_exact(2) {
                pairs.push((p[0].clone(), p[1].clone()));
            }
            let report = fit_command(&FitRequest {
                pairs,
                strip,
                size,
                storage,
                smoothness,
                out,
            })?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                for p in report["pairs"].as_array().into_iter().flatten() {
                    let f = &p["fit"];
                    eprint!(
                        "{}: fit mean {:.3} codes, max {}, {:.4}% off by more than one",
                        p["target"].as_str().unwrap_or_default(),
                        f["mean_codes"].as_f64().unwrap_or(0.0),
                        f["max_codes"],
                        100.0 * f["off_by_more_than_one"].as_f64().unwrap_or(0.0)
                    );
                    let e = &p["extraction"];
                    if e.is_object() {
                        eprint!(
                            "; extraction mean {:.3}, max {}, {:.4}%",
                            e["mean_codes"].as_f64().unwrap_or(0.0),
                            e["max_codes"],
                            100.0 * e["off_by_more_than_one"].as_f64().unwrap_or(0.0)
                        );
                    }
                    eprintln!();
                }
                for f in report["files"].as_object().into_iter().flatten() {
                    eprintln!("wrote {}", f.1.as_str().unwrap_or_default());
                }
            }
            Ok(())
        }
    }
}

/// What `kiln grade fit` was asked to do.
#[derive(Debug, Clone)]
pub struct FitRequest {
    /// (source, graded target) PNGs.
    pub pairs: Vec<(PathBuf, PathBuf)>,
    /// The identity strip's corner in the first pair, for the comparison.
    pub strip: Option<[u32; 2]>,
    /// LUT size.
    pub size: usize,
    /// Storage format.
    pub storage: Storage,
    /// Smoothness weight.
    pub smoothness: f64,
    /// The `.cube` output; the other files share its stem.
    pub out: PathBuf,
}

/// Fits, writes the files and the report (`STEM.json`), and returns the report.
pub fn fit_command(req: &FitRequest) -> anyhow::Result<Value> {
    check_size(req.size)?;
    if req.pairs.is_empty() {
        bail!("nothing to fit: give --source SRC --target GRADED, or --pair SRC GRADED");
    }
    let mut images = Vec::with_capacity(req.pairs.len());
    let mut all = Pairs::new();
    for (s, t) in &req.pairs {
        let source = grade::read_png(s)?;
        let target = grade::read_png(t)?;
        all.add_pair(&source, &target)
            .with_context(|| format!("{} and {}", s.display(), t.display()))?;
        images.push((source, target));
    }
    let mut settings = FitSettings::new(req.size, req.storage);
    settings.smoothness = req.smoothness;
    let fitted = grade::fit(&all, &settings)?;
    let extracted = match req.strip {
        Some([x, y]) => Some(
            grade::extract(&images[0].1, req.size, x, y)
                .map_err(|e| e.at(&req.pairs[0].1))?
                .quantized(req.storage),
        ),
        None => None,
    };
    let pairs: Vec<Value> = req
        .pairs
        .iter()
        .zip(&images)
        .map(|((sp, tp), (s, t))| {
            json!({
                "source": sp.display().to_string(),
                "target": tp.display().to_string(),
                "fit": grade::code_error(&fitted.lut, s, t),
                "extraction": extracted.as_ref().map(|e| grade::code_error(e, s, t)),
            })
        })
        .collect();
    let comments = vec![
        format!(
            "kiln grade fit: {} pixels in {} pairs, storage {}, smoothness {}",
            fitted.stats.pixels,
            req.pairs.len(),
            req.storage.name(),
            req.smoothness
        ),
        format!(
            "values are what {} holds; input: sRGB code / 255",
            req.storage.name()
        ),
    ];
    let written = grade::write_all(&req.out, &fitted.lut, req.storage, &comments)?;
    let report_path = req.out.with_extension("json");
    let report = json!({
        "size": req.size,
        "storage": req.storage,
        "smoothness": req.smoothness,
        "strip": req.strip,
        "pairs": pairs,
        "stats": fitted.stats,
        "files": {
            "cube": path_string(&written.cube),
            "png": path_string(&written.png),
            "dds": path_string(&written.dds),
            "ktx2": path_string(&written.ktx2),
            "report": path_string(&report_path),
        },
    });
    formats::write_atomic(
        &report_path,
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    Ok(report)
}

fn path_string(p: &Path) -> String {
    p.display().to_string()
}
