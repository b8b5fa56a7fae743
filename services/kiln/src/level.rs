//! A level loaded for planning: its files in the cache, the front jobs' artifacts (scene,
//! layout, seams) and every stage's settings. Rasters, the ray-tracing scene and everything
//! after are jobs of the plan, so a bake that the cache answers whole builds none of them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context as _, bail};
use cas::Digest;
use pipeline::Executor as _;

use crate::artifact::Memo;
use crate::preset::Preset;

/// How a bake is run, beyond the level's own settings.
#[derive(Debug, Clone)]
pub struct BakeOptions {
    /// The quality preset.
    pub preset: Preset,
    /// Overrides the maximum samples per texel.
    pub samples: Option<u32>,
    /// Overrides the bounce count.
    pub bounces: Option<u32>,
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
    /// Where the level's files may be.
    pub confine: Confine,
}

/// Where a level's files may be: the confinement rule of `scene::files`, as each front end
/// sets it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum Confine {
    /// The level's own folder tree (the CLI's default).
    #[default]
    LevelFolder,
    /// A project folder (the daemon).
    Project {
        /// The project folder.
        root: PathBuf,
        /// Whether the level file and sidecar may be symbolic links (inside the project).
        follow_links: bool,
    },
    /// Anywhere (`--allow-outside`).
    Anywhere,
}

impl Confine {
    /// `LevelFolder`, or `Anywhere` when `allow_outside`.
    pub fn cli(allow_outside: bool) -> Self {
        if allow_outside {
            Confine::Anywhere
        } else {
            Confine::LevelFolder
        }
    }

    /// The file access for the level at `level` under this rule.
    pub fn access(&self, level: &Path) -> anyhow::Result<scene::FileAccess> {
        Ok(match self {
            Confine::LevelFolder => scene::FileAccess::level_folder(level)?,
            Confine::Project { root, follow_links } => {
                scene::FileAccess::within(root)?.follow_links(*follow_links)
            }
            Confine::Anywhere => scene::FileAccess::anywhere(),
        })
    }
}

/// A level ready to plan: its settings and the front jobs' artifacts (the imported scene, the
/// layout and the seams, decoded), which decide how many jobs the plan has.
///
/// Nothing here is made outside the graph: [`Level::load`] stores the level's files in the
/// cache and runs the import, layout and seams jobs ([`crate::plan::front`]) through the action
/// cache, so a level whose files did not change is decoded from the cache, not imported again.
pub struct Level {
    /// The level file.
    pub path: PathBuf,
    /// The level file's name in its folder (the import job's `level` parameter).
    pub level_file: String,
    /// The level's folder as the import names its files (canonical when confined).
    pub base: PathBuf,
    /// The imported scene (the import job's `scene` artifact, whose settings hold no stage
    /// sections: those are in [`Level::settings`]).
    pub scene: Arc<scene::Scene>,
    /// The level's settings, every section of the sidecar.
    pub settings: scene::LevelSettings,
    /// Its canonical digests.
    pub digests: scene::SceneDigests,
    /// Its atlas layout (the layout job's artifact).
    pub layout: Arc<atlas::Layout>,
    /// Every file the level reads that exists (scene, sidecar, buffers, images, sky), sorted.
    pub files: Vec<PathBuf>,
    /// The import job's inputs: each file's name relative to the level's folder, and its
    /// digest (the bytes are in the cache).
    pub inputs: Vec<(String, Digest)>,
    /// The quality preset.
    pub preset: Preset,
    /// Effective bake settings (preset, then `[bake]`, then the flags).
    pub bake: bake::BakeSettings,
    /// How each page's bake is cut into tile jobs (`[bake] tile_texels`).
    pub tiles: bake::TileSettings,
    /// `[project]` settings.
    pub project: lightmap::ProjectSettings,
    /// `[stitch]` settings.
    pub stitch: stitch::StitchSettings,
    /// The level's seams under those settings (the seams job's artifact).
    pub seams: Arc<stitch::Seams>,
    /// `[compress]` settings (a preview bake defaults to the fastest preset).
    pub compress: bcn::settings::CompressSettings,
    /// Re-stitch settings: a preview bake skips the ISPC restarts (about 5x faster, seam error
    /// still within the bound in `crates/bcn/QUALITY.md`).
    pub restitch: restitch::RestitchSettings,
    /// The pool every data-parallel stage runs on.
    pub pool: rayon::ThreadPool,
    /// Decoded artifacts, shared by this level's jobs (and, in the daemon, by every bake).
    pub memo: Arc<Memo>,
    /// What the front jobs did (executed or answered by the cache), with their stats.
    pub front: pipeline::RunReport,
}

impl Level {
    /// A warning when nothing in the level emits light: no punctual light, no emissive
    /// material, and a `[sky]` that is black (no `exr`, and `radiance` absent or zero, or an
    /// `intensity` of zero). Its lightmaps are then black at any sample count: a user who
    /// forgot the sky (the default is black) learns it before the bake, not from the images.
    pub fn light_warning(&self) -> Option<scene::Warning> {
        let scene = &self.scene;
        let emissive = scene
            .materials
            .iter()
            .any(|m| m.emissive.iter().any(|&e| e > 0.0));
        // The sky as the bake reads it; a map counts as lit without being read (a stand-in of
        // one white texel), and an invalid table is the bake's own error, not this warning's.
        let sky = bake::Sky::from_stage_table(self.settings.stages.get("sky"), |_| {
            Ok((1, 1, vec![[1.0; 3]]))
        });
        let sky_lit = match sky {
            Ok(bake::Sky::Constant(c)) => c.iter().any(|&v| v != 0.0),
            Ok(bake::Sky::LatLong { intensity, .. }) => intensity != 0.0,
            Err(_) => true,
        };
        if !scene.lights.is_empty() || emissive || sky_lit {
            return None;
        }
        Some(scene::Warning {
            subject: "[sky]".into(),
            message: "nothing in the level emits light (no punctual lights, no emissive \
                      materials, and the sky is black, its default): every lightmap will be \
                      black; set [sky] radiance = [r, g, b] or exr = \"sky.exr\" in the sidecar"
                .into(),
        })
    }
}

fn sidecar_context(path: &Path, section: &str) -> String {
    format!(
        "{}: [{section}]",
        scene::settings::sidecar_path(path).display()
    )
}

thread_local! {
    /// Levels loaded by [`Level::load`] on this thread (for tests and benchmarks that check
    /// what imports: the texel query must not). Per thread, so that tests running side by side
    /// in one process do not count each other's loads.
    static LOADS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// How many times [`Level::load`] ran on this thread.
pub fn loads() -> u64 {
    LOADS.with(|l| l.get())
}

/// The files a level reads, found cheaply (no import): the level, its sidecar (listed even when
/// absent, so that creating it counts as a change), its buffers and images, and the `[sky] exr`
/// map; sorted, confined by `access`. Also the sidecar's settings, as read.
pub fn dependencies(
    level: &Path,
    access: &scene::FileAccess,
) -> anyhow::Result<(Vec<PathBuf>, scene::LevelSettings)> {
    let mut files = scene::dependencies_with(level, access)?;
    let settings = scene::LevelSettings::load_with(level, access, &mut Vec::new())?;
    if let Some(exr) = settings
        .stages
        .get("sky")
        .and_then(|s| s.get("exr"))
        .and_then(|v| v.as_str())
    {
        files.push(access.resolve(level, exr, &format!("[sky] exr = {exr:?}"))?);
    }
    files.sort();
    files.dedup();
    Ok((files, settings))
}

/// The cached outputs of the front jobs, by job.
fn outputs(
    report: &pipeline::RunReport,
    id: pipeline::JobId,
) -> anyhow::Result<&BTreeMap<String, Digest>> {
    report
        .outputs(id)
        .with_context(|| format!("internal: job {id} has no outputs"))
}

impl Level {
    /// Stores the level's files in `store` and runs (or finds in its action cache) the import,
    /// layout and seams jobs; nothing is baked yet.
    pub fn load(path: &Path, options: &BakeOptions, store: &cas::Store) -> anyhow::Result<Self> {
        Self::load_with(path, options, store, Arc::new(Memo::default()))
    }

    /// [`Level::load`] keeping decoded artifacts in `memo`: a warm daemon's bounded memory,
    /// so that a rebake reuses the scene, rasters and ray-tracing scene that did not change.
    pub fn load_with(
        path: &Path,
        options: &BakeOptions,
        store: &cas::Store,
        memo: Arc<Memo>,
    ) -> anyhow::Result<Self> {
        LOADS.with(|l| l.set(l.get() + 1));
        let access = options.confine.access(path)?;
        let Inputs {
            base,
            level_file,
            files,
            inputs,
            settings,
        } = read_inputs(path, &access, store)?;
        let threads = options
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .build()?;
        let name = path
            .file_stem()
            .map_or_else(|| "level".to_owned(), |s| s.to_string_lossy().into_owned());
        let (front, (scene, layout, seams)) = run_front(
            &name,
            (&level_file, &inputs),
            &settings,
            (store, &pool, &memo, &base),
        )?;
        let digests = scene::digest_with(&scene, &settings);
        let stages = options.preset.stages();
        let bake = bake_settings(path, &settings, options, stages.bake)?;
        let tiles = bake::TileSettings::from_stage_table(settings.stages.get("bake"))
            .with_context(|| sidecar_context(path, "bake"))?;
        let project = lightmap::ProjectSettings::from_stage_table(settings.stages.get("project"))
            .with_context(|| sidecar_context(path, "project"))?;
        let stitch = crate::stitching::settings(&settings, path)?;
        let compress = bcn::settings::CompressSettings::from_stage_table(
            stages.compress,
            settings.stages.get("compress"),
        )
        .map_err(|e| anyhow::anyhow!("{}", e.message()))
        .with_context(|| sidecar_context(path, "compress"))?;
        let restitch = stages.restitch;
        Ok(Level {
            path: path.to_path_buf(),
            level_file,
            base,
            preset: options.preset,
            scene,
            settings,
            digests,
            layout,
            files,
            inputs,
            bake,
            tiles,
            project,
            stitch,
            seams,
            compress,
            restitch,
            pool,
            memo,
            front,
        })
    }

    /// A short name for labels and logs: the file stem.
    pub fn name(&self) -> String {
        self.path
            .file_stem()
            .map_or_else(|| "level".to_owned(), |s| s.to_string_lossy().into_owned())
    }

    /// Every page's raster: the plan's raster jobs run (or found in `store`'s action cache),
    /// their artifacts decoded, with the jobs' outcomes.
    pub fn rasters(
        &self,
        store: &cas::Store,
    ) -> anyhow::Result<(Vec<Arc<texel::PageRaster>>, Vec<pipeline::JobOutcome>)> {
        let plan = crate::plan::plan(self);
        let needed: Vec<pipeline::OutputRef> = plan
            .raster
            .iter()
            .map(|&job| pipeline::OutputRef {
                job,
                output: "raster".into(),
            })
            .collect();
        let pruned = plan
            .graph
            .prune(&needed)
            .map_err(|e| anyhow::anyhow!("internal: {}", e.message()))?;
        let report =
            crate::cache::run_cached(&pruned.graph, &self.runner(store, &|_, _, _| {}), store)
                .with_context(|| self.path.display().to_string())?;
        let mut rasters = Vec::new();
        let mut outcomes = Vec::new();
        for &old in &plan.raster {
            let id = pruned.map[old.index()].context("internal: a pruned raster job")?;
            let d = outputs(&report, id)?["raster"];
            rasters.push(memo_or_store(
                &self.memo,
                store,
                d,
                crate::artifact::RASTER,
            )?);
            outcomes.push(report.jobs[id.index()].clone());
        }
        Ok((rasters, outcomes))
    }

    /// A runner for this level's jobs on `store`.
    pub fn runner<'a>(
        &'a self,
        store: &'a cas::Store,
        progress: &'a (dyn Fn(pipeline::JobId, u64, u64) + Sync),
    ) -> crate::runner::JobRunner<'a> {
        crate::runner::JobRunner {
            store,
            pool: &self.pool,
            memo: &self.memo,
            level_dir: Some(&self.base),
            progress,
        }
    }
}

/// The artifact `d` decoded: from the memo when this process made it, else from the store.
fn memo_or_store<T: serde::de::DeserializeOwned + Send + Sync + 'static>(
    memo: &Memo,
    store: &cas::Store,
    d: Digest,
    codec: crate::artifact::Codec,
) -> anyhow::Result<Arc<T>> {
    memo.get_or_make(d, store.len_of(&d)?, || -> anyhow::Result<T> {
        codec
            .decode(&store.get(&d)?)
            .map_err(|e| anyhow::anyhow!("{} in the cache: {e}", codec.format))
    })
}

fn bake_settings(
    path: &Path,
    level: &scene::LevelSettings,
    options: &BakeOptions,
    base: bake::BakeSettings,
) -> anyhow::Result<bake::BakeSettings> {
    let mut s = bake::BakeSettings::from_stage_table(base, level.stages.get("bake"))
        .with_context(|| sidecar_context(path, "bake"))?;
    if let Some(n) = options.samples {
        if n == 0 {
            bail!("--samples must be at least 1");
        }
        s.max_samples = n;
        s.min_samples = s.min_samples.min(n);
    }
    if let Some(b) = options.bounces {
        s.bounces = b;
    }
    Ok(s)
}

/// A level's files as the bake reads them.
struct Inputs {
    /// The folder names are relative to (canonical when confined).
    base: PathBuf,
    /// The level's file name.
    level_file: String,
    /// Every file it depends on, sorted.
    files: Vec<PathBuf>,
    /// Each file by its name relative to `base`, with its digest in the store, sorted.
    inputs: Vec<(String, Digest)>,
    /// The sidecar's settings, from the bytes stored.
    settings: scene::LevelSettings,
}

/// Reads the level at `path` and every file it depends on through `access` into `store`.
fn read_inputs(
    path: &Path,
    access: &scene::FileAccess,
    store: &cas::Store,
) -> anyhow::Result<Inputs> {
    let (deps, on_disk) = dependencies(path, access)?;
    access.set_max_level_bytes(on_disk.limits.max_level_bytes);
    // Names relative to the level's folder, the way the import resolves them: lexically
    // from the folder the access resolved against (its canonical form when confined).
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let base = if access.root().is_some() {
        dir.canonicalize()
            .with_context(|| format!("cannot resolve {}", dir.display()))?
    } else {
        scene::files::normalize(&std::path::absolute(&dir)?)
    };
    let level_file = path
        .file_name()
        .with_context(|| format!("{}: not a file name", path.display()))?
        .to_string_lossy()
        .into_owned();
    let sidecar = scene::settings::sidecar_path(path);
    let mut files = Vec::new();
    let mut inputs = Vec::new();
    let mut sidecar_bytes = None;
    for f in deps {
        let own = f == path || f == sidecar;
        if own && access.is_absent(&f) {
            continue;
        }
        let name = if f == path {
            level_file.clone()
        } else if f == sidecar {
            sidecar
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        } else {
            let f = scene::files::normalize(&std::path::absolute(&f)?);
            let rel = scene::files::relative_to(&f, &base);
            // Outside the level's tree without confinement (`--allow-outside`): by its
            // absolute path, which a relative one could not name from another machine.
            let climbs = rel.components().next() == Some(std::path::Component::ParentDir);
            if access.root().is_none() && climbs {
                f
            } else {
                rel
            }
            .display()
            .to_string()
        };
        let what = if own {
            name.clone()
        } else {
            format!("{name:?}")
        };
        let bytes = access.read(&f, path, &what, own)?;
        if f == sidecar {
            sidecar_bytes = Some((PathBuf::from(&name), bytes.clone()));
        }
        inputs.push((name, store.put(&bytes)?));
        files.push(f);
    }
    // The settings of the sidecar as stored (the import reads these bytes, not the file
    // again, which may have been saved since).
    let settings = scene::LevelSettings::load_with(
        &base.join(&level_file),
        &scene::FileAccess::in_memory(&base, sidecar_bytes),
        &mut Vec::new(),
    )?;
    inputs.sort();
    files.sort();
    inputs.sort();
    files.sort();
    Ok(Inputs {
        base,
        level_file,
        files,
        inputs,
        settings,
    })
}

/// Runs (or answers from the cache) the level's front jobs, import, layout and seams, and
/// returns their outcomes with the three artifacts decoded.
#[allow(clippy::type_complexity)]
fn run_front(
    name: &str,
    (level_file, inputs): (&str, &[(String, Digest)]),
    settings: &scene::LevelSettings,
    (store, pool, memo, base): (&cas::Store, &rayon::ThreadPool, &Arc<Memo>, &Path),
) -> anyhow::Result<(
    pipeline::RunReport,
    (Arc<scene::Scene>, Arc<atlas::Layout>, Arc<stitch::Seams>),
)> {
    let mut g = pipeline::Graph::new();
    let stitch_section = crate::plan::section_of(settings, "stitch");
    let [import, layout, seams] =
        crate::plan::front(&mut g, name, level_file, inputs, &stitch_section);
    let runner = crate::runner::JobRunner {
        store,
        pool,
        memo,
        level_dir: Some(base),
        progress: &|_, _, _| {},
    };
    let front = pipeline::LocalExecutor::new(1)
        .execute(
            &g,
            &runner,
            &crate::cache::StoreCache { store },
            &pipeline::RunControl::new(),
            &pipeline::NoEvents,
        )
        .map_err(|e| anyhow::anyhow!("internal: {}", e.message()))?;
    for o in &front.jobs {
        if let pipeline::JobStatus::Failed(m) = &o.status {
            bail!("{m}");
        }
    }
    let artifact = |id, output: &str| -> anyhow::Result<Digest> {
        outputs(&front, id)?
            .get(output)
            .copied()
            .with_context(|| format!("internal: job {id} has no output {output}"))
    };
    let scene: Arc<scene::Scene> = memo_or_store(
        memo,
        store,
        artifact(import, "scene")?,
        crate::artifact::SCENE,
    )?;
    let layout: Arc<atlas::Layout> = memo_or_store(
        memo,
        store,
        artifact(layout, "layout")?,
        crate::artifact::LAYOUT,
    )?;
    let seams: Arc<stitch::Seams> = memo_or_store(
        memo,
        store,
        artifact(seams, "seams")?,
        crate::artifact::SEAMS,
    )?;
    Ok((front, (scene, layout, seams)))
}
