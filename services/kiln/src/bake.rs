//! `kiln bake`: the level's job graph run once, then its layers and manifest written out.
//!
//! Output contract (`OUT/`): `manifest.json` (see [`proto::Manifest`]), and per page
//! `OUT/<id>/sh.exr` (32-bit float, 27 channels `c0.R c0.G c0.B ... c8.B`: L2 SH of incoming
//! radiance), `OUT/<id>/coverage.exr` (channel `Y`: 1 for valid texels),
//! `OUT/<id>/irradiance.exr` (32-bit float, R G B A: the irradiance at each texel's normal with
//! the exact cosine, from the same samples as the SH; A = coverage), and the projection's
//! `ambient.exr` and `directional.exr` (R G B A, A = coverage) and `direction.exr` (X Y Z, unit
//! vectors in glTF world space). Every file is written
//! by temp file and rename, and the manifest last, so an interrupted bake never leaves a manifest
//! that names missing or partial files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context as _, bail};
use pipeline::{JobStatus, RunReport};
use proto::{LayerFile, LightmapEntry, Manifest};
use serde_json::{Value, json};

use crate::layer::Layer;
use crate::level::{BakeOptions, Level};
use crate::plan::TileProgress;
pub use crate::preset::Preset;

/// What `kiln bake` was asked to do.
#[derive(Debug, Clone)]
pub struct BakeRequest {
    /// The level file.
    pub scene: PathBuf,
    /// The output folder.
    pub out: PathBuf,
    /// The quality preset.
    pub preset: Preset,
    /// Overrides the maximum samples per texel.
    pub samples: Option<u32>,
    /// Overrides the bounce count.
    pub bounces: Option<u32>,
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// The cache folder (default: `.kiln/cache` beside the level).
    pub cache: Option<PathBuf>,
    /// Where the level's files may be.
    pub confine: crate::level::Confine,
}

/// The channel names of the `sh` layer, in the contract's order.
pub fn sh_channels() -> Vec<String> {
    crate::runner::sh_channels()
}

/// A level's graph run once: the manifest (layer files relative to an output folder, every
/// layer's bytes in `store` under its `blake3`) and the run's report.
pub fn run_level(
    level: &Level,
    store: &cas::Store,
    control: &pipeline::RunControl,
    events: &dyn pipeline::EventSink,
    progress: &(dyn Fn(TileProgress) + Sync),
) -> anyhow::Result<(Manifest, RunReport)> {
    let t0 = Instant::now();
    let plan = crate::plan::plan(level);
    let tile_of: BTreeMap<pipeline::JobId, usize> = plan
        .tiles
        .iter()
        .flatten()
        .enumerate()
        .map(|(i, &id)| (id, i))
        .collect();
    let tiles = tile_of.len();
    let on_tile = |id: pipeline::JobId, done: u64, total: u64| {
        if let Some(&tile) = tile_of.get(&id) {
            progress(TileProgress {
                tile,
                tiles,
                done,
                total,
            });
        }
    };
    let runner = level.runner(store, &on_tile);
    let executor = pipeline::LocalExecutor::new(level.pool.current_num_threads().clamp(1, 4));
    run_plan(level, store, &plan, &executor, &runner, control, events, t0)
}

/// A level's planned graph run by `executor` with `runner` (the local runner, or the farm's,
/// which sends each job to a worker), then its manifest assembled as [`run_level`] returns it.
/// The action cache is `store`'s either way, so a job the store answers is never run or sent.
#[allow(clippy::too_many_arguments)]
pub fn run_plan(
    level: &Level,
    store: &cas::Store,
    plan: &crate::plan::Plan,
    executor: &dyn pipeline::Executor,
    runner: &dyn pipeline::Runner,
    control: &pipeline::RunControl,
    events: &dyn pipeline::EventSink,
    t0: Instant,
) -> anyhow::Result<(Manifest, RunReport)> {
    let cache = crate::cache::StoreCache { store };
    let report = executor
        .execute(&plan.graph, runner, &cache, control, events)
        .map_err(|e| anyhow::anyhow!("internal: {}", e.message()))?;
    if report.cancelled {
        bail!("{}: the bake was cancelled", level.path.display());
    }
    let failures = report.failures();
    if !failures.is_empty() {
        bail!("{}: {}", level.path.display(), failures.join("; "));
    }
    let outcome = |id: pipeline::JobId| &report.jobs[id.index()];
    let mut timings = BTreeMap::new();
    // The front jobs ran while the level loaded; here they were cache hits.
    for o in report
        .jobs
        .iter()
        .chain(&level.front.jobs)
        .filter(|o| o.status == JobStatus::Executed)
    {
        *timings.entry(o.kind.as_str().to_owned()).or_insert(0.0) += o.seconds;
    }
    // Per page: the stitch job's stats, or why it was not scheduled.
    let stitch_pages: Result<Vec<Value>, Vec<_>> = match plan.stitch {
        Ok(id) => Ok(outcome(id)
            .stats
            .get("pages")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default()),
        Err(why) => Err(crate::stitching::not_scheduled(&level.seams, why)),
    };
    let restitch = plan.restitch.map(|id| outcome(id).stats.clone());
    // The texels each page's stitching reads (the `seam_texels` layer: the texel query's seam
    // membership, without importing the level again).
    let seam_texels = crate::stitching::seam_texels(&level.seams, &level.stitch);
    let published = Published {
        level,
        store,
        plan,
        report: &report,
        stitch_pages,
        restitch,
        seam_texels,
    };
    let lightmaps = (level.layout.pages.iter().enumerate())
        .map(|(p, page)| published.lightmap(p, page))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let occlusion_volumes = published.occlusion_volumes()?;
    let lightmap_uvs = match crate::lightmap_uvs::to_bytes(&level.scene)? {
        Some(bytes) => Some(LayerFile {
            file: crate::lightmap_uvs::FILE_NAME.to_owned(),
            blake3: store.put(&bytes)?.to_hex(),
            bytes: bytes.len() as u64,
        }),
        None => None,
    };
    timings.insert("run".to_owned(), t0.elapsed().as_secs_f64());
    let manifest = Manifest {
        lightmap_uvs,
        occlusion_volumes,
        scene: level.path.display().to_string(),
        scene_digest: level.digests.level.clone(),
        lightmaps,
        nodes_layout: crate::inspect::nodes_layout(&level.scene, &level.layout),
        timings,
    };
    Ok((manifest, report))
}

/// What a finished run publishes, read from its outcomes: one manifest entry per page and per
/// occlusion volume.
struct Published<'a> {
    level: &'a Level,
    store: &'a cas::Store,
    plan: &'a crate::plan::Plan,
    report: &'a RunReport,
    /// Per page: the stitch job's stats, or why it was not scheduled.
    stitch_pages: Result<Vec<Value>, Vec<serde_json::Map<String, Value>>>,
    /// The re-stitch job's stats, or why it was not scheduled.
    restitch: Result<serde_json::Map<String, Value>, &'static str>,
    /// The texels each page's stitching reads.
    seam_texels: Vec<Vec<(u32, u32)>>,
}

impl Published<'_> {
    fn outcome(&self, id: pipeline::JobId) -> &pipeline::JobOutcome {
        &self.report.jobs[id.index()]
    }

    /// Page `p`'s manifest entry: its stats (bake, projection, stitch, compression, re-stitch)
    /// and its layers.
    fn lightmap(&self, p: usize, page: &atlas::Page) -> anyhow::Result<LightmapEntry> {
        let (plan, store) = (self.plan, self.store);
        let outcome = |id| self.outcome(id);
        let stitch_pages = &self.stitch_pages;
        let restitch = &self.restitch;
        let seam_texels = &self.seam_texels;
        let bake = outcome(plan.bake[p]);
        let mut stats = bake.stats.clone();
        // The page's bake time: its tiles' and their merge's (0 for what came from the cache).
        let seconds: f64 = plan.tiles[p]
            .iter()
            .chain([&plan.bake[p]])
            .map(|&id| outcome(id))
            .filter(|o| o.status == JobStatus::Executed)
            // A fold from +0: `sum` of no floats is -0, which the manifest would print.
            .fold(0.0, |sum, o| sum + o.seconds);
        stats.insert("bake_seconds".into(), seconds.into());
        stats.insert(
            "bake_key".into(),
            bake.key.map(|k| k.to_hex()).unwrap_or_default().into(),
        );
        stats.insert(
            "bake_reused".into(),
            (bake.status == JobStatus::CacheHit).into(),
        );
        // How much of the page the charts cover (the layout's packing, issue 16).
        let covered = stats.get("covered_texels").and_then(Value::as_f64);
        if let Some(c) = covered {
            let texels = f64::from(page.width) * f64::from(page.height);
            stats.insert("utilization".into(), (c / texels.max(1.0)).into());
        }
        stats.extend(outcome(plan.project[p]).stats.clone());
        let stitch = match &stitch_pages {
            Ok(pages) => pages.get(p).cloned().unwrap_or(Value::Null),
            Err(u) => u.get(p).cloned().map_or(Value::Null, Value::Object),
        };
        stats.insert("stitch".into(), stitch);
        if let Some(&c) = plan.compress.get(p) {
            stats.insert("compress".into(), Value::Object(outcome(c).stats.clone()));
        }
        let restitch = match &restitch {
            Ok(r) => Value::Object(r.clone()),
            Err(why) => json!({"scheduled": false, "reason": why}),
        };
        stats.insert("restitch".into(), restitch);
        let mut layers = BTreeMap::new();
        let mut add = |layer: Layer, digest: &cas::Digest| -> anyhow::Result<()> {
            layers.insert(
                layer.name().to_owned(),
                LayerFile {
                    file: format!("{}/{}", page.id, layer.file()),
                    blake3: digest.to_hex(),
                    bytes: store.len_of(digest)?,
                },
            );
            Ok(())
        };
        add(Layer::Sh, &bake.outputs["radiance"])?;
        add(Layer::Coverage, &bake.outputs["coverage"])?;
        add(Layer::Irradiance, &bake.outputs["irradiance"])?;
        add(Layer::Samples, &bake.outputs["samples"])?;
        let texels = seam_texels.get(p).map_or(&[][..], Vec::as_slice);
        add(
            Layer::SeamTexels,
            &store.put(&crate::stitching::seam_texels_json(
                page.width,
                page.height,
                texels,
            ))?,
        )?;
        for (name, d) in &outcome(plan.package[p]).outputs {
            if name != "manifest" {
                let layer = Layer::from_name(name).ok_or_else(|| {
                    anyhow::anyhow!("internal: package output {name:?} is no layer")
                })?;
                add(layer, d)?;
            }
        }
        Ok(LightmapEntry {
            id: page.id.clone(),
            width: page.width,
            height: page.height,
            layers,
            stats,
        })
    }

    /// The manifest entries of the level's occlusion volumes.
    fn occlusion_volumes(&self) -> anyhow::Result<Vec<proto::OcclusionVolumeEntry>> {
        let (level, store) = (self.level, self.store);
        let mut occlusion_volumes = Vec::new();
        for &(n, id) in &self.plan.volumes {
            let o = self.outcome(id);
            let dir = crate::occlusion::volume_dir(level, n);
            let mut files = BTreeMap::new();
            for (name, digest) in &o.outputs {
                files.insert(
                    name.clone(),
                    LayerFile {
                        file: format!("{dir}/{}", crate::occlusion::volume_file(name)),
                        blake3: digest.to_hex(),
                        bytes: store.len_of(digest)?,
                    },
                );
            }
            occlusion_volumes.push(proto::OcclusionVolumeEntry {
                node: n,
                name: level.scene.nodes[n].name.clone(),
                files,
                stats: o.stats.clone(),
            });
        }
        Ok(occlusion_volumes)
    }
}

/// Writes every layer of `manifest` from `store` into `out` (each by temp file and rename). Write
/// the manifest itself after, so an interrupted write never leaves one naming missing files.
pub fn write_layers(manifest: &Manifest, store: &cas::Store, out: &Path) -> anyhow::Result<()> {
    // `out` itself, even when no layer lands in it (a level with no lightmap UVs bakes no page
    // but still gets its manifest).
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    for (_, layer) in manifest.files() {
        let path = out.join(&layer.file);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let digest: cas::Digest = layer
            .blake3
            .parse()
            .map_err(|e| anyhow::anyhow!("internal: bad digest {}: {e}", layer.blake3))?;
        formats::write_atomic(&path, &store.get(&digest)?)?;
    }
    Ok(())
}

/// Runs a bake and returns its manifest (already written to `OUT/manifest.json`).
///
/// Every job's result is cached by its key in the cache folder, so a second bake of an
/// unchanged level runs nothing, and a changed `[project]` setting re-projects without
/// rebaking (its pages' stats say `"bake_reused": true`).
pub fn bake(req: &BakeRequest) -> anyhow::Result<Manifest> {
    bake_on(req, None)
}

/// [`bake()`], its graph run on the build farm `farm` when given (`kiln bake --farm`): the level
/// is planned and its front jobs run here, every other job on a `kiln worker`; the output is
/// the same bytes (the farm's summary goes to stderr).
pub fn bake_on(
    req: &BakeRequest,
    farm: Option<&crate::farm::FarmOptions>,
) -> anyhow::Result<Manifest> {
    let t0 = Instant::now();
    let (level, store) = load(req)?;
    let load_seconds = t0.elapsed().as_secs_f64();
    // Counts the tiles baked (a tile answered from the cache reports nothing).
    let bar = std::sync::OnceLock::new();
    let finished = Mutex::new(std::collections::BTreeSet::new());
    let progress = |t: TileProgress| {
        let bar = bar.get_or_init(|| {
            crate::progress::Bar::new(req.progress, t.tiles as u64, "baking tiles")
        });
        if t.done == t.total {
            let mut finished = finished.lock().unwrap_or_else(|e| e.into_inner());
            finished.insert(t.tile);
            bar.set(finished.len() as u64);
        }
    };
    let manifest = match farm {
        None => {
            run_level(
                &level,
                &store,
                &pipeline::RunControl::new(),
                &pipeline::NoEvents,
                &progress,
            )?
            .0
        }
        Some(opts) => {
            let farm = crate::farm::coordinator::Farm::for_bake(opts)?;
            let plan = crate::plan::plan(&level);
            let bar = crate::progress::Bar::new(req.progress, plan.graph.len() as u64, "farm jobs");
            let on_finished = || bar.inc();
            let (manifest, summary) = crate::farm::build::run_level(
                &farm,
                &level,
                &plan,
                &store,
                &on_finished,
                crate::farm::coordinator::IN_FLIGHT,
                t0,
            )?;
            bar.finish();
            summary.print();
            manifest
        }
    };
    if let Some(bar) = bar.get() {
        bar.finish();
    }
    write_out(req, manifest, &store, load_seconds, t0)
}

/// The level of `req` loaded (its front jobs run) on its cache, its warnings printed.
pub fn load(req: &BakeRequest) -> anyhow::Result<(Level, cas::Store)> {
    let options = BakeOptions {
        preset: req.preset,
        samples: req.samples,
        bounces: req.bounces,
        threads: req.threads,
        confine: req.confine.clone(),
    };
    let store = crate::cache::open_for_level(&req.scene, req.cache.as_deref())?;
    let level = Level::load(&req.scene, &options, &store)?;
    let light = level.light_warning();
    for w in (level.scene.warnings.iter())
        .chain(&level.layout.warnings)
        .chain(&light)
    {
        eprintln!("warning: {w}");
    }
    Ok((level, store))
}

/// Writes `manifest`'s layers from `store` and then the manifest into `req.out`, with the
/// load, write and total times (from `t0`) in its timings.
pub fn write_out(
    req: &BakeRequest,
    mut manifest: Manifest,
    store: &cas::Store,
    load_seconds: f64,
    t0: Instant,
) -> anyhow::Result<Manifest> {
    manifest.timings.insert("load".to_owned(), load_seconds);
    let t = Instant::now();
    write_layers(&manifest, store, &req.out)?;
    if manifest.lightmap_uvs.is_none() {
        crate::lightmap_uvs::remove_stale(&req.out)?;
    }
    manifest
        .timings
        .insert("write".to_owned(), t.elapsed().as_secs_f64());
    manifest
        .timings
        .insert("total".to_owned(), t0.elapsed().as_secs_f64());
    formats::write_atomic(
        req.out.join("manifest.json"),
        &serde_json::to_vec_pretty(&manifest)?,
    )?;
    Ok(manifest)
}
