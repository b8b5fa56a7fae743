//! A level loaded for a bake: the imported scene, its layout, its seams and every stage's
//! settings, read once. What is costly and not always needed (page rasters, the ray-tracing
//! scene) is built the first time a job asks for it, so a bake that the cache answers whole
//! builds neither.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context as _, bail};

/// Quality presets of `--preset` (and the daemon's preview and final passes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// Seconds: for the first look after a save.
    Preview,
    /// Minutes: iteration.
    Draft,
    /// Converged: what ships.
    Final,
}

impl Preset {
    /// The lower-case name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Preview => "preview",
            Preset::Draft => "draft",
            Preset::Final => "final",
        }
    }
}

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

/// Everything a level's jobs read, loaded once.
pub struct Level {
    /// The level file.
    pub path: PathBuf,
    /// The imported scene.
    pub scene: scene::Scene,
    /// Its canonical digests.
    pub digests: scene::SceneDigests,
    /// Its atlas layout.
    pub layout: scene::Layout,
    /// Every file the level reads (scene, sidecar, buffers, images, sky), sorted.
    pub files: Vec<PathBuf>,
    /// The quality preset.
    pub preset: Preset,
    /// Effective bake settings (preset, then `[bake]`, then the flags).
    pub bake: bake::BakeSettings,
    /// How each page's bake is cut into tile jobs (`[bake] tile_texels`).
    pub tiles: bake::TileSettings,
    /// BLAKE3 of the sky's decoded radiance and parameters.
    pub sky_key: String,
    sky: bake::Sky,
    /// `[project]` settings.
    pub project: lightmap::ProjectSettings,
    /// `[stitch]` settings.
    pub stitch: stitch::StitchSettings,
    /// The level's seams under those settings.
    pub seams: stitch::Seams,
    /// `[compress]` settings (a preview bake defaults to the fastest preset).
    pub compress: bcn::settings::CompressSettings,
    /// Re-stitch settings: a preview bake skips the ISPC restarts (about 5x faster, seam error
    /// still within the bound in `crates/bcn/QUALITY.md`).
    pub restitch: bcn::restitch::RestitchSettings,
    /// The pool every data-parallel stage runs on.
    pub pool: rayon::ThreadPool,
    rasters: Vec<OnceLock<texel::PageRaster>>,
    bake_scene: OnceLock<Result<bake::BakeScene, String>>,
}

fn sidecar_context(path: &Path, section: &str) -> String {
    format!(
        "{}: [{section}]",
        scene::settings::sidecar_path(path).display()
    )
}

/// Levels loaded by [`Level::load`] in this process (for tests and benchmarks that check what
/// imports: the texel query must not).
static LOADS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// How many times [`Level::load`] ran in this process.
pub fn loads() -> u64 {
    LOADS.load(std::sync::atomic::Ordering::Relaxed)
}

impl Level {
    /// Imports `path` and reads every stage's settings; nothing is baked yet.
    pub fn load(path: &Path, options: &BakeOptions) -> anyhow::Result<Self> {
        LOADS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let access = options.confine.access(path)?;
        let scene = scene::import_with(path, &access)?;
        let layout = scene::layout(&scene);
        layout
            .validate(
                scene.settings.layout.max_page_size,
                scene.settings.layout.padding,
            )
            .map_err(|e| anyhow::anyhow!("internal: layout invariant broken: {e}"))?;
        let digests = scene::digest(&scene);
        let bake = bake_settings(path, &scene, options)?;
        let mut files = scene.files.clone();
        let (sky, sky_file) = load_sky(path, &scene, &access)?;
        files.extend(sky_file);
        files.sort();
        files.dedup();
        let tiles = bake::TileSettings::from_stage_table(scene.settings.stages.get("bake"))
            .with_context(|| sidecar_context(path, "bake"))?;
        let project =
            lightmap::ProjectSettings::from_stage_table(scene.settings.stages.get("project"))
                .with_context(|| sidecar_context(path, "project"))?;
        let stitch = crate::stitching::settings(&scene, path)?;
        let seams = stitch::find_seams(&scene, &layout, &stitch);
        let table = scene.settings.stages.get("compress");
        let mut compress = bcn::settings::CompressSettings::from_stage_table(table)
            .map_err(|e| anyhow::anyhow!("{}", e.message()))
            .with_context(|| sidecar_context(path, "compress"))?;
        let quality_given = table
            .and_then(|t| t.as_table())
            .is_some_and(|t| t.contains_key("quality"));
        if options.preset == Preset::Preview && !quality_given {
            compress.quality = bcn::settings::CompressSettings::preview().quality;
        }
        let mut restitch = bcn::restitch::RestitchSettings::default();
        if options.preset == Preset::Preview {
            restitch.reencode = false;
        }
        let threads = options
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .build()?;
        let rasters = layout.pages.iter().map(|_| OnceLock::new()).collect();
        Ok(Level {
            path: path.to_path_buf(),
            preset: options.preset,
            sky_key: sky_key(&sky),
            sky,
            scene,
            digests,
            layout,
            files,
            bake,
            tiles,
            project,
            stitch,
            seams,
            compress,
            restitch,
            pool,
            rasters,
            bake_scene: OnceLock::new(),
        })
    }

    /// The raster of page `p`, built on first use.
    pub fn raster(&self, p: usize) -> &texel::PageRaster {
        self.rasters[p].get_or_init(|| {
            self.pool
                .install(|| texel::rasterize_page(&self.scene, &self.layout, p))
        })
    }

    /// The ray-tracing scene, built on first use.
    pub fn bake_scene(&self) -> Result<&bake::BakeScene, String> {
        self.bake_scene
            .get_or_init(|| {
                self.pool
                    .install(|| bake::BakeScene::new(&self.scene, self.sky.clone()))
                    .map_err(|e| e.to_string())
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    /// A short name for labels and logs: the file stem.
    pub fn name(&self) -> String {
        self.path
            .file_stem()
            .map_or_else(|| "level".to_owned(), |s| s.to_string_lossy().into_owned())
    }
}

fn bake_settings(
    path: &Path,
    level: &scene::Scene,
    options: &BakeOptions,
) -> anyhow::Result<bake::BakeSettings> {
    let base = match options.preset {
        Preset::Preview => bake::BakeSettings::preview(),
        Preset::Draft => bake::BakeSettings::draft(),
        Preset::Final => bake::BakeSettings::final_quality(),
    };
    let mut s = bake::BakeSettings::from_stage_table(base, level.settings.stages.get("bake"))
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

/// The sky, and the file it came from (if any).
fn load_sky(
    path: &Path,
    level: &scene::Scene,
    access: &scene::FileAccess,
) -> anyhow::Result<(bake::Sky, Option<PathBuf>)> {
    let mut read = None;
    let sky = bake::Sky::from_stage_table(level.settings.stages.get("sky"), |file| {
        let what = format!("[sky] exr = {file:?}");
        let file = access
            .resolve(path, file, &what)
            .map_err(|e| e.message().to_owned())?;
        read = Some(file.clone());
        let bytes = access
            .read(&file, path, &what, false)
            .map_err(|e| e.message().to_owned())?;
        let img = formats::sky_rgb_from_bytes(&bytes, &formats::ReadLimits::default())
            .map_err(|e| format!("{what}: {e}"))?;
        let texels = img
            .data
            .chunks_exact(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        Ok((img.width as u32, img.height as u32, texels))
    })
    .with_context(|| sidecar_context(path, "sky"))?;
    Ok((sky, read))
}

/// BLAKE3 of the sky's decoded radiance and parameters.
fn sky_key(sky: &bake::Sky) -> String {
    let mut h = blake3::Hasher::new();
    match sky {
        bake::Sky::Constant(c) => {
            h.update(b"constant");
            for x in c {
                h.update(&x.to_bits().to_le_bytes());
            }
        }
        bake::Sky::LatLong {
            width,
            height,
            texels,
            rotation_degrees,
            intensity,
        } => {
            h.update(b"latlong");
            for v in [
                *width,
                *height,
                rotation_degrees.to_bits(),
                intensity.to_bits(),
            ] {
                h.update(&v.to_le_bytes());
            }
            for x in texels.iter().flatten() {
                h.update(&x.to_bits().to_le_bytes());
            }
        }
    }
    h.finalize().to_hex().to_string()
}
