//! `kiln bake SCENE... -o OUT` with more than one level: the batch build (a project's nightly
//! run, on a farm or on this machine).
//!
//! Each level bakes into `OUT/<stem>/`, exactly what `kiln bake LEVEL -o OUT/<stem>` writes
//! there (so two levels may not share a file stem). On a farm the levels' graphs run at once on
//! one connection, [`LEVELS_AT_ONCE`] at a time by default (their front jobs one level at a time here,
//! every other job on the workers), so the queue does not drain between levels; locally they
//! bake one after another. A level that fails does not stop the others: the command fails at
//! the end naming each failed level. One progress bar (the jobs of every level, or the levels
//! locally) and one summary.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::bail;
use serde::Serialize;

use crate::bake::BakeRequest;
use crate::farm::build::FarmSummary;
use crate::farm::coordinator::Farm;

/// A level of a farm batch, done: its outcome and what the farm did for it.
type Finished = (LevelOutcome, Option<FarmSummary>);

/// Levels whose graphs run on the farm at once, by default (`--levels-at-once`). Every level
/// ends in its whole-level stitch and restitch, a few jobs wide, so a farm of many workers
/// needs many levels in flight: the simulation of 200 levels on 128 workers (BENCH.md 8b) gives
/// 7:52 with 8 at a time, 5:05 with 32, 4:38 with 64 and 4:22 with all; each level in flight
/// holds its loaded scene here.
pub const LEVELS_AT_ONCE: usize = 32;

/// Jobs in flight per level of a batch (a single level's build has
/// [`crate::farm::coordinator::IN_FLIGHT`]).
pub const IN_FLIGHT_PER_LEVEL: usize = 64;

/// One level of a batch.
#[derive(Debug, Clone, Serialize)]
pub struct LevelOutcome {
    /// The level file, as given.
    pub scene: String,
    /// Its output folder.
    pub out: String,
    /// Pages written (when it baked).
    pub lightmaps: usize,
    /// Wall seconds of its load, run and write.
    pub seconds: f64,
    /// Why it failed, when it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// What a batch did.
#[derive(Debug, Clone, Serialize)]
pub struct BatchOutcome {
    /// Each level, in the order given.
    pub levels: Vec<LevelOutcome>,
    /// The farm's totals over every level (farm builds only; `seconds` is the batch's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub farm: Option<FarmSummary>,
    /// Wall seconds of the whole batch.
    pub seconds: f64,
}

impl BatchOutcome {
    /// An error naming every failed level, if any failed.
    pub fn check(&self) -> anyhow::Result<()> {
        let failed: Vec<String> = self
            .levels
            .iter()
            .filter_map(|l| l.error.as_ref().map(|e| format!("{}: {e}", l.scene)))
            .collect();
        if !failed.is_empty() {
            bail!(
                "{} of {} levels failed:\n{}",
                failed.len(),
                self.levels.len(),
                failed.join("\n")
            );
        }
        Ok(())
    }
}

/// The output folder of each level: `out/<file stem>`, refused when two levels share a stem.
pub fn output_folders(scenes: &[PathBuf], out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut seen: std::collections::BTreeMap<String, &Path> = Default::default();
    let mut folders = Vec::with_capacity(scenes.len());
    for scene in scenes {
        let Some(stem) = scene.file_stem().and_then(|s| s.to_str()) else {
            bail!("{}: a level file needs a name", scene.display());
        };
        if let Some(other) = seen.insert(stem.to_owned(), scene) {
            bail!(
                "levels {} and {} would both write {}: bake them in separate runs",
                other.display(),
                scene.display(),
                out.join(stem).display()
            );
        }
        folders.push(out.join(stem));
    }
    Ok(folders)
}

/// Bakes every level of `scenes` as `base` asks (its `scene` and `out` are replaced per level),
/// on `farm` when given.
pub fn bake_levels(
    scenes: &[PathBuf],
    base: &BakeRequest,
    farm: Option<&crate::farm::FarmOptions>,
    levels_at_once: usize,
) -> anyhow::Result<BatchOutcome> {
    let t0 = Instant::now();
    let folders = output_folders(scenes, &base.out)?;
    let request = |i: usize| BakeRequest {
        scene: scenes[i].clone(),
        out: folders[i].clone(),
        progress: false,
        ..base.clone()
    };
    let outcome = |i: usize, t: Instant, r: anyhow::Result<proto::Manifest>| LevelOutcome {
        scene: scenes[i].display().to_string(),
        out: folders[i].display().to_string(),
        lightmaps: r.as_ref().map_or(0, |m| m.lightmaps.len()),
        seconds: t.elapsed().as_secs_f64(),
        error: r.err().map(|e| format!("{e:#}")),
    };
    let Some(opts) = farm else {
        let bar = crate::progress::Bar::new(base.progress, scenes.len() as u64, "levels");
        let levels = (0..scenes.len())
            .map(|i| {
                let t = Instant::now();
                let r = crate::bake::bake_on(&request(i), None);
                bar.set(i as u64 + 1);
                outcome(i, t, r)
            })
            .collect();
        bar.finish();
        return Ok(BatchOutcome {
            levels,
            farm: None,
            seconds: t0.elapsed().as_secs_f64(),
        });
    };
    let farm = Farm::for_bake(opts)?;
    let bar = crate::progress::Bar::new(base.progress, 0, "farm jobs");
    let on_finished = || bar.inc();
    // The front jobs run here, on every core: one level's at a time.
    let loading = Mutex::new(());
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Finished>>> = Mutex::new(vec![None; scenes.len()]);
    std::thread::scope(|s| {
        for _ in 0..levels_at_once.clamp(1, scenes.len()) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= scenes.len() {
                        return;
                    }
                    let t = Instant::now();
                    let req = request(i);
                    let mut summary = None;
                    let r = (|| {
                        let (level, store, load_seconds) = {
                            let _one = loading.lock().unwrap_or_else(|e| e.into_inner());
                            let t = Instant::now();
                            let (level, store) = crate::bake::load(&req)?;
                            (level, store, t.elapsed().as_secs_f64())
                        };
                        let plan = crate::plan::plan(&level);
                        bar.grow(plan.graph.len() as u64);
                        let (manifest, s) = crate::farm::build::run_level(
                            &farm,
                            &level,
                            &plan,
                            &store,
                            &on_finished,
                            IN_FLIGHT_PER_LEVEL,
                            t,
                        )?;
                        summary = Some(s);
                        crate::bake::write_out(&req, manifest, &store, load_seconds, t)
                    })();
                    let o = outcome(i, t, r);
                    results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some((o, summary));
                }
            });
        }
    });
    bar.finish();
    let mut total = FarmSummary::default();
    let mut levels = Vec::with_capacity(scenes.len());
    for (o, s) in results
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .flatten()
    {
        if let Some(s) = &s {
            total.add(s);
        }
        levels.push(o);
    }
    let seconds = t0.elapsed().as_secs_f64();
    total.seconds = seconds;
    Ok(BatchOutcome {
        levels,
        farm: Some(total),
        seconds,
    })
}
