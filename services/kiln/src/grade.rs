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
//!   (per pair: the fit's error in 8-bit codes and CIEDE2000 and, with `--strip`, the straight
//!   extraction's).
//!   The fit is a [`JobKind::Grade`] job in the content-addressed cache (`--cache`), keyed by
//!   the decoded pixels of every pair and the settings: an unchanged fit is a cache hit.

use std::path::{Path, PathBuf};

use std::collections::BTreeMap;

use anyhow::{Context as _, bail};
use cas::Digest;
use clap::Subcommand;
use grade::{FitSettings, Pairs, Rgb8Image, Storage};
use pipeline::{Graph, JobContext, JobError, JobKind, JobResult, JobSpec, Params};
use serde_json::{Value, json};

use crate::runner::{fail, obj};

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
        /// The cache folder (default: `./.kiln/cache`): the fit is a job keyed by the pairs'
        /// decoded pixels and the settings, so an unchanged fit is a cache hit.
        #[arg(long)]
        cache: Option<PathBuf>,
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
            cache,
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
                cache: cache.unwrap_or_else(|| crate::cache::default_dir(Path::new("."))),
            })?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                for p in report["pairs"].as_array().into_iter().flatten() {
                    let f = &p["fit"];
                    eprint!(
                        "{}: fit mean {:.3} codes, max {}, {:.4}% off by more than one, \
                         mean dE00 {:.3}",
                        p["target"].as_str().unwrap_or_default(),
                        f["mean_codes"].as_f64().unwrap_or(0.0),
                        f["max_codes"],
                        100.0 * f["off_by_more_than_one"].as_f64().unwrap_or(0.0),
                        f["mean_de2000"].as_f64().unwrap_or(0.0)
                    );
                    let e = &p["extraction"];
                    if e.is_object() {
                        eprint!(
                            "; extraction mean {:.3}, max {}, {:.4}%, mean dE00 {:.3}",
                            e["mean_codes"].as_f64().unwrap_or(0.0),
                            e["max_codes"],
                            100.0 * e["off_by_more_than_one"].as_f64().unwrap_or(0.0),
                            e["mean_de2000"].as_f64().unwrap_or(0.0)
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
    /// The cache folder.
    pub cache: PathBuf,
}

/// The outputs of a grade job besides the kind's own `lut` (the `.cube` text), with the
/// extension each is written under.
pub const OUTPUTS: [(&str, &str); 4] = [
    ("strip", "png"),
    ("dds", "dds"),
    ("ktx2", "ktx2"),
    ("report", "json"),
];

/// A decoded image as a job input: `RGB8`, width and height (u32 LE), then the pixels. The key
/// hashes decoded pixels, so re-encoding a PNG (other compression, metadata) is a cache hit.
fn image_blob(img: &Rgb8Image) -> Vec<u8> {
    let mut out = Vec::with_capacity(12 + img.data().len());
    out.extend_from_slice(b"RGB8");
    out.extend_from_slice(&img.width().to_le_bytes());
    out.extend_from_slice(&img.height().to_le_bytes());
    out.extend_from_slice(img.data());
    out
}

fn image_from_blob(bytes: &[u8]) -> Result<Rgb8Image, String> {
    if bytes.len() < 12 || &bytes[..4] != b"RGB8" {
        return Err("not an RGB8 image blob".into());
    }
    let w = u32::from_le_bytes(bytes[4..8].try_into().unwrap_or_default());
    let h = u32::from_le_bytes(bytes[8..12].try_into().unwrap_or_default());
    Rgb8Image::new(w, h, bytes[12..].to_vec()).map_err(|e| e.to_string())
}

/// The grade job's work: decode the pairs, fit, compare with extraction, encode the files.
fn fit_runner(
    store: &cas::Store,
) -> impl Fn(&JobSpec, &BTreeMap<String, Digest>, &JobContext<'_>) -> Result<JobResult, JobError>
+ Sync
+ '_ {
    move |job, inputs, _ctx| {
        let p = &job.params;
        let count = p.get_u64("pairs").unwrap_or(0) as usize;
        let size = p.get_u64("size").unwrap_or(0) as usize;
        let storage = p
            .get_str("storage")
            .and_then(Storage::from_name)
            .ok_or_else(|| fail("internal: grade job without a storage"))?;
        let image = |name: String| -> Result<Rgb8Image, JobError> {
            let digest = inputs
                .get(&name)
                .ok_or_else(|| fail(format!("internal: input {name} missing")))?;
            image_from_blob(&store.get(digest).map_err(fail)?).map_err(fail)
        };
        let mut images = Vec::with_capacity(count);
        let mut pairs = Pairs::new();
        for i in 0..count {
            let (s, t) = (image(format!("source{i}"))?, image(format!("target{i}"))?);
            pairs.add_pair(&s, &t).map_err(fail)?;
            images.push((s, t));
        }
        let mut settings = FitSettings::new(size, storage);
        settings.smoothness = p.get_f64("smoothness").unwrap_or(settings.smoothness);
        let fitted = grade::fit(&pairs, &settings).map_err(fail)?;
        let extracted = match (p.get_u64("strip_x"), p.get_u64("strip_y")) {
            (Some(x), Some(y)) => Some(
                grade::extract(&images[0].1, size, x as u32, y as u32)
                    .map_err(fail)?
                    .quantized(storage),
            ),
            _ => None,
        };
        let per_pair: Vec<Value> = images
            .iter()
            .map(|(s, t)| {
                json!({
                    "fit": grade::code_error(&fitted.lut, s, t),
                    "extraction": extracted.as_ref().map(|e| grade::code_error(e, s, t)),
                })
            })
            .collect();
        let comments = vec![
            format!(
                "kiln grade fit: {} pixels in {count} pairs, storage {}, smoothness {}",
                fitted.stats.pixels,
                storage.name(),
                settings.smoothness
            ),
            format!(
                "values are what {} holds; input: sRGB code / 255",
                storage.name()
            ),
        ];
        let report = json!({
            "size": size,
            "storage": storage,
            "smoothness": settings.smoothness,
            "pairs": per_pair,
            "stats": fitted.stats,
        });
        let files: [(&str, Vec<u8>); 5] = [
            (
                "lut",
                grade::cube_to_string(&fitted.lut, &comments).into_bytes(),
            ),
            (
                "strip",
                grade::image::strip_png_bytes(&fitted.lut, storage).map_err(fail)?,
            ),
            (
                "dds",
                grade::write::dds_to_bytes(&fitted.lut, storage).map_err(fail)?,
            ),
            (
                "ktx2",
                grade::write::ktx2_to_bytes(&fitted.lut, storage).map_err(fail)?,
            ),
            ("report", serde_json::to_vec_pretty(&report).map_err(fail)?),
        ];
        let mut r = JobResult::default();
        for (name, bytes) in files {
            r.outputs
                .insert(name.to_owned(), store.put(&bytes).map_err(fail)?);
        }
        r.stats = obj(json!({
            "pixels": fitted.stats.pixels,
            "distinct_pixels": fitted.stats.distinct_pixels,
        }));
        Ok(r)
    }
}

/// One fit as a [`JobKind::Grade`] job: the decoded pairs and the settings. `kiln grade fit`
/// and the daemon (a `*.grade.toml` file: [`crate::grade_file`]) both run it through
/// [`run_fit`], so the two share one cache entry for the same pixels and settings.
#[derive(Debug, Clone)]
pub struct FitJob<'a> {
    /// (source, graded target) images, already checked to be the same size.
    pub images: &'a [(Rgb8Image, Rgb8Image)],
    /// LUT size (checked against [`grade::SIZE_RANGE`]).
    pub size: usize,
    /// Storage format.
    pub storage: Storage,
    /// Smoothness weight (finite, `>= 0`).
    pub smoothness: f64,
    /// The identity strip's corner in the first pair's target (inside it), for the report.
    pub strip: Option<[u32; 2]>,
    /// The job's label in events.
    pub label: String,
}

/// What a fit job left in the store.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    /// Output digests: `lut` (the `.cube` text), `strip`, `dds`, `ktx2`, `report`.
    pub outputs: BTreeMap<String, Digest>,
    /// The job's report (`size`, `storage`, `smoothness`, `pairs` [{fit, extraction}], `stats`).
    pub report: Value,
    /// Whether the action cache answered without fitting.
    pub cache_hit: bool,
    /// The job's key.
    pub key: Option<pipeline::JobKey>,
}

/// Runs `job` as the one job of a graph against `store`'s action cache, under `control`,
/// reporting to `events`: a cache hit when the same decoded pixels and settings were fitted
/// before.
pub fn run_fit(
    store: &cas::Store,
    job: &FitJob<'_>,
    control: &pipeline::RunControl,
    events: &dyn pipeline::EventSink,
) -> anyhow::Result<FitOutcome> {
    let mut params = Params::new()
        .with_u64("pairs", job.images.len() as u64)
        .with_u64("size", job.size as u64)
        .with_str("storage", job.storage.name())
        .with_f64("smoothness", job.smoothness)
        .with_u64("grade_version", u64::from(grade::VERSION));
    if let Some([x, y]) = job.strip {
        params = params
            .with_u64("strip_x", x.into())
            .with_u64("strip_y", y.into());
    }
    let mut spec = JobSpec::new(JobKind::Grade, job.label.clone()).with_params(params);
    for (name, _) in OUTPUTS {
        spec = spec.with_output(name);
    }
    for (i, (source, target)) in job.images.iter().enumerate() {
        spec = spec
            .with_blob(format!("source{i}"), store.put(&image_blob(source))?)
            .with_blob(format!("target{i}"), store.put(&image_blob(target))?);
    }
    let mut g = Graph::new();
    let id = g.add(spec);
    let report = crate::cache::run_cached_with(&g, &fit_runner(store), store, control, events)?;
    let outcome = &report.jobs[id.index()];
    let digest = outcome
        .outputs
        .get("report")
        .ok_or_else(|| anyhow::anyhow!("internal: the grade job left no report"))?;
    Ok(FitOutcome {
        report: serde_json::from_slice(&store.get(digest)?)?,
        outputs: outcome.outputs.clone(),
        cache_hit: outcome.status == pipeline::JobStatus::CacheHit,
        key: outcome.key,
    })
}

/// Fits as a cached [`JobKind::Grade`] job (keyed by the decoded pixels of every pair and the
/// settings), writes `STEM.cube`, `STEM.png`, `STEM.dds`, `STEM.ktx2` and the report
/// `STEM.json`, and returns the report (with the files, the key and whether it was a cache hit).
pub fn fit_command(req: &FitRequest) -> anyhow::Result<Value> {
    check_size(req.size)?;
    if req.pairs.is_empty() {
        bail!("nothing to fit: give --source SRC --target GRADED, or --pair SRC GRADED");
    }
    if !(req.smoothness.is_finite() && req.smoothness >= 0.0) {
        bail!("--smoothness {}: must be finite and >= 0", req.smoothness);
    }
    let store = cas::Store::open(&req.cache)
        .with_context(|| format!("cannot open the cache at {}", req.cache.display()))?;
    let mut images = Vec::with_capacity(req.pairs.len());
    for (s, t) in &req.pairs {
        let source = grade::read_png(s)?;
        let target = grade::read_png(t)?;
        Pairs::new()
            .add_pair(&source, &target)
            .with_context(|| format!("{} and {}", s.display(), t.display()))?;
        images.push((source, target));
    }
    // A strip out of bounds is the user's mistake: say so with the file before the job runs.
    if let Some([x, y]) = req.strip {
        grade::extract(&images[0].1, req.size, x, y).map_err(|e| e.at(&req.pairs[0].1))?;
    }
    let job = FitJob {
        images: &images,
        size: req.size,
        storage: req.storage,
        smoothness: req.smoothness,
        strip: req.strip,
        label: format!("grade {}", req.out.display()),
    };
    let outcome = run_fit(
        &store,
        &job,
        &pipeline::RunControl::new(),
        &pipeline::NoEvents,
    )?;
    let mut files = serde_json::Map::new();
    let mut write = |name: &str, path: PathBuf| -> anyhow::Result<()> {
        formats::write_atomic(&path, &store.get(&outcome.outputs[name])?)?;
        files.insert(name.to_owned(), Value::String(path_string(&path)));
        Ok(())
    };
    write("lut", req.out.clone())?;
    for (name, ext) in OUTPUTS.iter().filter(|(name, _)| *name != "report") {
        write(name, req.out.with_extension(ext))?;
    }
    let report_path = req.out.with_extension("json");
    files.insert("report".into(), Value::String(path_string(&report_path)));
    let mut result = outcome.report;
    for (p, (s, t)) in result["pairs"]
        .as_array_mut()
        .into_iter()
        .flatten()
        .zip(&req.pairs)
    {
        p["source"] = Value::String(path_string(s));
        p["target"] = Value::String(path_string(t));
    }
    result["strip"] = json!(req.strip);
    result["files"] = Value::Object(files);
    result["cache_hit"] = json!(outcome.cache_hit);
    result["key"] = json!(outcome.key.map(|k| k.to_hex()));
    // The report on disk is the job's, with the paths and the cache outcome added.
    formats::write_atomic(
        &report_path,
        serde_json::to_string_pretty(&result)?.as_bytes(),
    )?;
    Ok(result)
}

fn path_string(p: &Path) -> String {
    p.display().to_string()
}
