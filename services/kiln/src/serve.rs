//! `kiln serve`: the daemon (crate `daemon`: watcher, scheduler, HTTP API over the CAS) with
//! Kiln's pipeline behind it. [`KilnBaker`] is the bridge: a daemon bake is the level's job
//! graph run against the daemon's store, with the pipeline's job events forwarded and the
//! daemon's cancellation passed on; a daemon grade fit (a `*.grade.toml` file,
//! [`crate::grade_file`]) is the same cached `grade` job as `kiln grade fit`
//! ([`crate::grade::run_fit`]).
//!
//! With `--farm` (`kiln serve DIR --farm nats://...`) a bake's graph runs on the build farm:
//! its ready jobs are published to the queue ([`crate::farm::coordinator`]) and the daemon's
//! own store is the farm's CAS (workers reach it at `/v1/cas`); `--local-workers N` runs N
//! workers in the daemon's process besides, on the same store. A superseded bake withdraws its
//! queued jobs.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use daemon::{BakeContext, BakeError, BakeErrorKind, JobEvent, Quality};
use serde_json::{Map, Value, json};

use crate::grade_file::GradeFile;
use crate::level::{BakeOptions, Level};
use crate::preset::Preset;

/// The pipeline as the daemon sees it.
#[derive(Debug, Clone, Default)]
pub struct KilnBaker {
    /// Threads per bake (default: all cores).
    pub threads: Option<usize>,
    /// Where levels may read files: the project folder (see `scene::files`).
    pub confine: crate::level::Confine,
    /// Decoded published layers, shared by the texel queries.
    pub decoded: Arc<DecodedLayers>,
    /// Decoded job artifacts (scenes, rasters, ray-tracing scenes), shared by every bake.
    pub artifacts: Arc<crate::artifact::Memo>,
    /// The build farm bakes run on, if any (`--farm`).
    pub farm: Option<Arc<crate::farm::coordinator::Farm>>,
}

/// The memory a daemon keeps decoded job artifacts in: 1 GiB.
pub const ARTIFACT_MEMORY_BYTES: u64 = 1 << 30;

fn invalid(e: impl std::fmt::Display) -> BakeError {
    BakeError::new(BakeErrorKind::InvalidLevel, e.to_string())
}

impl KilnBaker {
    /// A baker for the daemon on `project` (canonical), levels and sidecars that are symbolic
    /// links refused unless `follow_links`.
    pub fn for_project(project: &Path, threads: Option<usize>, follow_links: bool) -> Self {
        KilnBaker {
            threads,
            confine: crate::level::Confine::Project {
                root: project.to_path_buf(),
                follow_links,
            },
            decoded: Arc::default(),
            artifacts: Arc::new(crate::artifact::Memo::new(ARTIFACT_MEMORY_BYTES)),
            farm: None,
        }
    }

    /// `message` with the project's absolute path taken out: what the daemon serves names
    /// files relative to the project, never where the server keeps them.
    fn relative(&self, message: String) -> String {
        match &self.confine {
            crate::level::Confine::Project { root, .. } => {
                let prefix = format!("{}/", root.display());
                message.replace(&prefix, "")
            }
            _ => message,
        }
    }

    /// `path` relative to the project (as given when not inside it).
    fn relative_path(&self, path: &Path) -> String {
        match &self.confine {
            crate::level::Confine::Project { root, .. } => path
                .strip_prefix(root)
                .unwrap_or(path)
                .display()
                .to_string(),
            _ => path.display().to_string(),
        }
    }
}

/// The files a level's bake reads: the level, its sidecar (even when absent), its buffers and
/// images ([`scene::dependencies_with`], from the JSON alone) and the sky map the sidecar names,
/// every one resolved under `confine` (a file the bake would refuse is an error here too).
pub fn level_dependencies(
    level: &Path,
    confine: &crate::level::Confine,
) -> anyhow::Result<Vec<PathBuf>> {
    Ok(crate::level::dependencies(level, &confine.access(level)?)?.0)
}

/// Forwards pipeline events to the daemon.
struct Forward<'a>(&'a BakeContext);

impl pipeline::EventSink for Forward<'_> {
    fn event(&self, e: pipeline::Event) {
        let Some(key) = e.key else {
            // A job that never started (cancelled or skipped before its inputs resolved) has
            // no key and never reached the daemon's job list.
            return;
        };
        self.0.job(JobEvent {
            key: key.to_hex(),
            kind: e.kind.as_str().to_owned(),
            label: e.label,
            state: e.state,
        });
    }
}

impl daemon::Baker for KilnBaker {
    fn dependencies(&self, level: &Path) -> Result<Vec<PathBuf>, BakeError> {
        level_dependencies(level, &self.confine)
            .map_err(|e| invalid(self.relative(format!("{e:#}"))))
    }

    fn bake(
        &self,
        level: &Path,
        quality: Quality,
        store: &cas::Store,
        ctx: &BakeContext,
    ) -> Result<proto::Manifest, BakeError> {
        let preset = match quality {
            Quality::Preview => Preset::Preview,
            _ => Preset::Final,
        };
        let options = BakeOptions {
            preset,
            samples: None,
            bounces: None,
            threads: self.threads,
            confine: self.confine.clone(),
        };
        let loaded = Level::load_with(level, &options, store, self.artifacts.clone())
            .map_err(|e| invalid(self.relative(format!("{e:#}"))))?;
        if ctx.is_cancelled() {
            return Err(BakeError::cancelled());
        }
        let control = pipeline::RunControl::new();
        let result = with_cancellation(ctx, &control, || match &self.farm {
            Some(farm) => {
                crate::farm::build::run_level_on(farm, &loaded, store, &control, &Forward(ctx))
            }
            None => crate::bake::run_level(&loaded, store, &control, &Forward(ctx), &|_| {}),
        });
        match result {
            Ok((mut manifest, _)) => {
                manifest.scene = self.relative_path(level);
                Ok(manifest)
            }
            Err(_) if control.is_cancelled() => Err(BakeError::cancelled()),
            Err(e) => Err(BakeError::new(
                BakeErrorKind::Failed,
                self.relative(format!("{e:#}")),
            )),
        }
    }

    fn texel(
        &self,
        _level: &Path,
        manifest: &proto::Manifest,
        store: &cas::Store,
        lightmap: &str,
        x: u32,
        y: u32,
    ) -> Result<Value, BakeError> {
        texel_report(manifest, store, &self.decoded, lightmap, x, y)
    }

    fn pixels(
        &self,
        store: &cas::Store,
        name: &str,
        file: &proto::LayerFile,
        width: u32,
        height: u32,
    ) -> Result<Vec<u8>, BakeError> {
        pixels_of_layer(store, &self.decoded, name, file, width, height)
    }

    fn grade_dependencies(&self, grade: &Path) -> Result<Vec<PathBuf>, BakeError> {
        let access = self
            .confine
            .access(grade)
            .map_err(|e| invalid(self.relative(format!("{e:#}"))))?;
        GradeFile::load(grade, &access)
            .map(|g| g.images())
            .map_err(|e| invalid(self.relative(format!("{e:#}"))))
    }

    fn grade(
        &self,
        grade: &Path,
        store: &cas::Store,
        ctx: &BakeContext,
    ) -> Result<proto::GradeManifest, BakeError> {
        let bad = |e: anyhow::Error| invalid(self.relative(format!("{e:#}")));
        let access = self.confine.access(grade).map_err(bad)?;
        let file = GradeFile::load(grade, &access).map_err(bad)?;
        let images = file.read_images(&access).map_err(bad)?;
        if ctx.is_cancelled() {
            return Err(BakeError::cancelled());
        }
        let job = crate::grade::FitJob {
            images: &images,
            size: file.size,
            storage: file.storage,
            smoothness: file.smoothness,
            strip: file.strip,
            label: format!("grade {}", self.relative_path(grade)),
        };
        let control = pipeline::RunControl::new();
        let outcome = with_cancellation(ctx, &control, || {
            crate::grade::run_fit(store, &job, &control, &Forward(ctx))
        });
        let outcome = match outcome {
            Ok(o) => o,
            Err(_) if control.is_cancelled() => return Err(BakeError::cancelled()),
            Err(e) => {
                return Err(BakeError::new(
                    BakeErrorKind::Failed,
                    self.relative(format!("{e:#}")),
                ));
            }
        };
        grade_manifest(self, grade, &file, &outcome, store)
    }

    fn metrics(&self) -> String {
        self.farm.as_ref().map(|f| f.metrics()).unwrap_or_default()
    }

    fn cache_salt(&self) -> String {
        // The daemon's whole-level cache key: the pipeline's stage versions decide the bytes.
        let versions: Vec<String> = pipeline::JobKind::ALL
            .iter()
            .map(|k| format!("{}={}", k.as_str(), k.version()))
            .collect();
        format!(
            "kiln {} bake {} {}",
            env!("CARGO_PKG_VERSION"),
            bake::VERSION,
            versions.join(",")
        )
    }
}

/// Runs `work` while a thread polls the daemon's cancellation flag and passes it on to
/// `control` (the pipeline's jobs check that token).
fn with_cancellation<T>(
    ctx: &BakeContext,
    control: &pipeline::RunControl,
    work: impl FnOnce() -> T,
) -> T {
    let done = AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| {
            while !done.load(Ordering::Acquire) {
                if ctx.is_cancelled() {
                    control.cancel();
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
        });
        let r = work();
        done.store(true, Ordering::Release);
        r
    })
}

/// What the daemon publishes for a fitted grade: the settings, the pairs (relative to the
/// project) with their errors from the job's report, and the job's outputs as files named
/// after the grade file (`looks/warm.grade.toml` gives `warm.cube`, `warm.png`, `warm.dds`,
/// `warm.ktx2`, `warm.json`).
fn grade_manifest(
    baker: &KilnBaker,
    grade: &Path,
    file: &GradeFile,
    outcome: &crate::grade::FitOutcome,
    store: &cas::Store,
) -> Result<proto::GradeManifest, BakeError> {
    let name = grade
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("grade.grade.toml");
    let stem = &name[..name.len().saturating_sub(".grade.toml".len())];
    let mut files = std::collections::BTreeMap::new();
    let named = [("cube", "lut", "cube")]
        .into_iter()
        .chain(crate::grade::OUTPUTS.map(|(n, ext)| (n, n, ext)));
    for (public, output, ext) in named {
        let digest = outcome.outputs.get(output).ok_or_else(|| {
            BakeError::new(
                BakeErrorKind::Failed,
                format!("internal: the grade job left no {output}"),
            )
        })?;
        let bytes = store
            .len_of(digest)
            .map_err(|e| BakeError::new(BakeErrorKind::Io, e.to_string()))?;
        files.insert(
            public.to_owned(),
            proto::LayerFile {
                file: format!("{stem}.{ext}"),
                blake3: digest.to_hex(),
                bytes,
            },
        );
    }
    let map = |v: &Value| v.as_object().cloned();
    let pairs = file
        .pairs
        .iter()
        .zip(outcome.report["pairs"].as_array().into_iter().flatten())
        .map(|(p, r)| proto::GradePair {
            source: baker.relative_path(&p.source),
            target: baker.relative_path(&p.target),
            fit: map(&r["fit"]).unwrap_or_default(),
            extraction: map(&r["extraction"]),
        })
        .collect();
    Ok(proto::GradeManifest {
        grade: baker.relative_path(grade),
        size: file.size as u32,
        storage: file.storage.name().to_owned(),
        smoothness: file.smoothness,
        strip: file.strip,
        pairs,
        files,
        job_key: outcome.key.map(|k| k.to_hex()).unwrap_or_default(),
    })
}

/// Decoded layers of published levels, by digest, for the texel query: a page's EXR layers
/// decode once (a 1024-squared `sh.exr` is 113 MB of floats and takes a few hundred
/// milliseconds), and later queries read texels from memory. Bounded by [`Self::CAP_BYTES`]
/// of decoded data, least recently used out first (an [`crate::artifact::Memo`] of its own; a
/// layer larger than the whole bound is decoded for each query); a digest names immutable
/// bytes, so an entry is never stale.
#[derive(Debug)]
pub struct DecodedLayers {
    memo: crate::artifact::Memo,
}

impl Default for DecodedLayers {
    fn default() -> Self {
        DecodedLayers {
            memo: crate::artifact::Memo::new(Self::CAP_BYTES as u64),
        }
    }
}

/// One decoded layer.
#[derive(Debug)]
pub enum Decoded {
    /// An EXR layer.
    Image(formats::Image),
    /// A `seam_texels` layer.
    Seams(crate::stitching::SeamTexels),
}

impl Decoded {
    fn bytes(&self) -> usize {
        match self {
            Decoded::Image(i) => i.data.len() * 4,
            Decoded::Seams(s) => s.texels.len() * 8,
        }
    }
}

impl DecodedLayers {
    /// The EXR layer `digest`, decoded once (every channel).
    fn image(&self, store: &cas::Store, digest: &cas::Digest) -> Result<Arc<Decoded>, BakeError> {
        self.get(store, digest, |b| {
            formats::exr_from_bytes(b, formats::Channels::All, &formats::ReadLimits::default())
                .map(Decoded::Image)
                .map_err(invalid)
        })
    }

    /// Most decoded bytes kept.
    pub const CAP_BYTES: usize = 512 << 20;

    /// The layer `digest` decoded by `decode` from the store's bytes, from memory when it was
    /// decoded before.
    fn get(
        &self,
        store: &cas::Store,
        digest: &cas::Digest,
        decode: impl FnOnce(&[u8]) -> Result<Decoded, BakeError>,
    ) -> Result<Arc<Decoded>, BakeError> {
        if let Some(hit) = self.memo.get::<Decoded>(digest) {
            return Ok(hit);
        }
        let bytes = store
            .get(digest)
            .map_err(|e| BakeError::new(BakeErrorKind::Io, e.to_string()))?;
        let value = Arc::new(decode(&bytes)?);
        self.memo
            .insert(*digest, value.clone(), value.bytes() as u64);
        Ok(value)
    }
}

/// What texel `(x, y)` of page `lightmap` holds at each stage of the published `manifest`: the
/// page's EXR layers at that texel, the page's sample statistics, and its seam membership from
/// the `seam_texels` layer (`null` for a manifest without one). Reads only the published
/// layers from `store`, through `decoded`: the level is not imported.
pub fn texel_report(
    manifest: &proto::Manifest,
    store: &cas::Store,
    decoded: &DecodedLayers,
    lightmap: &str,
    x: u32,
    y: u32,
) -> Result<Value, BakeError> {
    let not_found = |m: String| BakeError::new(BakeErrorKind::NotFound, m);
    let entry = manifest
        .lightmaps
        .iter()
        .find(|l| l.id == lightmap)
        .ok_or_else(|| not_found(format!("no lightmap {lightmap:?} in the manifest")))?;
    if x >= entry.width || y >= entry.height {
        return Err(not_found(format!(
            "texel ({x}, {y}) is outside lightmap {lightmap:?} ({}x{})",
            entry.width, entry.height
        )));
    }
    let mut stages = Map::new();
    let mut seam = Value::Null;
    for (name, layer) in &entry.layers {
        let digest: cas::Digest = layer.blake3.parse().map_err(invalid)?;
        let kind = crate::layer::Layer::from_name(name);
        if kind == Some(crate::layer::Layer::SeamTexels) {
            let d = decoded.get(store, &digest, |b| {
                crate::stitching::SeamTexels::parse(b)
                    .map(Decoded::Seams)
                    .map_err(|e| invalid(format!("{e:#}")))
            })?;
            if let Decoded::Seams(s) = &*d {
                let hits = s.points(x, y);
                seam = json!({"stitching_points": hits, "member": hits > 0, "error": null});
            }
            continue;
        }
        if kind.map(|k| k.container()) != Some(crate::layer::Container::Exr) {
            continue;
        }
        let d = decoded.image(store, &digest)?;
        let Decoded::Image(image) = &*d else {
            continue;
        };
        let px = image
            .pixel(x as usize, y as usize)
            .ok_or_else(|| not_found(format!("texel ({x}, {y}) outside layer {name}")))?;
        let values: Map<String, Value> = image
            .channels
            .iter()
            .zip(px)
            .map(|(c, v)| (c.clone(), json!(v)))
            .collect();
        stages.insert(name.clone(), Value::Object(values));
    }
    // The texel's seam error at each stage, from the `seam_error` layer (levels with seams).
    if let (Some(s), Some(e)) = (seam.as_object_mut(), stages.get("seam_error")) {
        s.insert("error".into(), e.clone());
    }
    let stats = &entry.stats;
    // This texel's own count and error, from the `samples` layer (absent in older manifests).
    let own = |c: &str| stages.get("samples").and_then(|s| s.get(c)).cloned();
    let frame = |p: &str| -> Value {
        let f = stages.get("frame");
        let c = |a: &str| f.and_then(|f| f.get(format!("{p}.{a}"))).cloned();
        match (c("X"), c("Y"), c("Z")) {
            (Some(x), Some(y), Some(z)) => json!([x, y, z]),
            _ => Value::Null,
        }
    };
    Ok(json!({
        "lightmap": lightmap,
        "x": x,
        "y": y,
        "position": frame("P"),
        "normal": frame("N"),
        "samples": {
            "page_mean": stats.get("samples_mean"),
            "page_max": stats.get("samples_max"),
            "texel": own("samples"),
            "relative_error": own("relative_error"),
        },
        "stages": stages,
        "seam": seam,
    }))
}

/// The published layer `name` (`file`) of a `width` x `height` page as `kiln.pixels/1`
/// ([`proto::pixels`]): an EXR layer's channels as they are, rounded to half floats (the
/// nearest binary16; values past 65504 become infinity, as the GPU's RGBA16F would hold
/// them); the `seam_texels` layer as one channel `points`, each texel's count of stitching
/// points (0 off the seams). Decoded through `decoded`, the texel query's cache. Other
/// containers (PNG, DDS, KTX2) are [`BakeErrorKind::InvalidLevel`]: fetch them from the CAS.
pub fn pixels_of_layer(
    store: &cas::Store,
    decoded: &DecodedLayers,
    name: &str,
    file: &proto::LayerFile,
    width: u32,
    height: u32,
) -> Result<Vec<u8>, BakeError> {
    use crate::layer::{Container, Layer};
    let digest: cas::Digest = file.blake3.parse().map_err(invalid)?;
    let encode = |w: u32, h: u32, channels: &[&str], halves: &[u16]| {
        proto::pixels::encode(w, h, channels, halves).map_err(invalid)
    };
    let kind = Layer::from_name(name);
    if kind == Some(Layer::SeamTexels) {
        let d = decoded.get(store, &digest, |b| {
            crate::stitching::SeamTexels::parse(b)
                .map(Decoded::Seams)
                .map_err(|e| invalid(format!("{e:#}")))
        })?;
        let Decoded::Seams(seams) = &*d else {
            return Err(invalid(format!("layer {name} is not a seam list")));
        };
        if seams.width != width {
            return Err(invalid(format!(
                "layer {name} is {} texels wide, its page {width}",
                seams.width
            )));
        }
        let texels = width as usize * height as usize;
        let mut halves = vec![0u16; texels];
        for &(index, points) in &seams.texels {
            if let Some(h) = halves.get_mut(index as usize) {
                *h = half::f16::from_f32(points as f32).to_bits();
            }
        }
        return encode(width, height, &["points"], &halves);
    }
    if kind.map(|k| k.container()) != Some(Container::Exr) {
        return Err(invalid(format!(
            "layer {name} ({}) is not an EXR image; fetch it from /v1/cas/{}",
            file.file, file.blake3
        )));
    }
    let d = decoded.image(store, &digest)?;
    let Decoded::Image(image) = &*d else {
        return Err(invalid(format!("layer {name} is not an image")));
    };
    let (w, h) = (
        u32::try_from(image.width).map_err(invalid)?,
        u32::try_from(image.height).map_err(invalid)?,
    );
    let halves: Vec<u16> = image
        .data
        .iter()
        .map(|&v| half::f16::from_f32(v).to_bits())
        .collect();
    let channels: Vec<&str> = image.channels.iter().map(String::as_str).collect();
    encode(w, h, &channels, &halves)
}

/// What `kiln serve` was asked to do.
#[derive(Debug, Clone)]
pub struct ServeRequest {
    /// The project folder.
    pub project: PathBuf,
    /// Where to listen.
    pub addr: std::net::SocketAddr,
    /// The cache folder (default `PROJECT/.kiln/cache`).
    pub cache: Option<PathBuf>,
    /// A file holding the bearer token for state-changing requests.
    pub token_file: Option<PathBuf>,
    /// Threads per bake.
    pub threads: Option<usize>,
    /// Cache size cap for background eviction (`None`: the daemon's default).
    pub max_cache_bytes: Option<u64>,
    /// Adopt levels and sidecars that are symbolic links (to files inside the project).
    pub follow_symlinks: bool,
    /// Extra names the `Host` header may carry (`daemon::Config::allowed_hosts`).
    pub allow_hosts: Vec<String>,
    /// The build farm to run bakes on (`farm.cas` is unused: the daemon's store is the CAS).
    pub farm: Option<crate::farm::FarmOptions>,
    /// Farm workers to run inside the daemon (with `farm`).
    pub local_workers: usize,
}

/// Runs the daemon until Ctrl-C (or SIGTERM). Prints `listening on ADDR` on stdout once bound.
pub fn serve(req: &ServeRequest) -> anyhow::Result<()> {
    let mut config = daemon::Config::new(&req.project);
    config.addr = req.addr;
    config.cache_dir = req.cache.clone();
    if let Some(cap) = req.max_cache_bytes {
        config.max_cache_bytes = Some(cap);
    }
    if let Some(f) = &req.token_file {
        config.token = Some(daemon::Config::read_token_file(f)?);
    }
    config.follow_symlinks = req.follow_symlinks;
    config.allowed_hosts = req.allow_hosts.clone();
    let root = req
        .project
        .canonicalize()
        .map_err(|e| anyhow::anyhow!("project folder {}: {e}", req.project.display()))?;
    let mut baker = KilnBaker::for_project(&root, req.threads, req.follow_symlinks);
    let stop_workers = Arc::new(AtomicBool::new(false));
    let mut local_workers = Vec::new();
    if let Some(opts) = &req.farm {
        // The daemon's store, opened as the daemon opens it, is the farm's CAS.
        let cache = req
            .cache
            .clone()
            .unwrap_or_else(|| crate::cache::default_dir(&root));
        let store = cas::Store::open(&cache)
            .map_err(|e| anyhow::anyhow!("cache folder {}: {e}", cache.display()))?;
        let farm = crate::farm::coordinator::Farm::connect(
            opts,
            crate::farm::Cas::Dir(store.clone()),
            "kiln serve --farm",
        )?;
        baker.farm = Some(Arc::new(farm));
        let worker = crate::farm::worker::WorkerRequest {
            farm: opts.clone(),
            threads: req.threads,
            name: None,
            cache: None,
            max_jobs: None,
            ready_file: None,
        };
        local_workers = crate::farm::worker::spawn_local(
            &worker,
            req.local_workers,
            &store,
            &baker.artifacts,
            &stop_workers,
        );
    }
    let baker = Arc::new(baker);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let served = runtime.block_on(async move {
        let server = daemon::start(config, baker).await?;
        println!("listening on {}", server.local_addr());
        use std::io::Write as _;
        let _ = std::io::stdout().flush();
        server
            .run_until(async {
                let ctrl_c = tokio::signal::ctrl_c();
                #[cfg(unix)]
                {
                    let mut term =
                        tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
                            .expect("SIGTERM handler");
                    tokio::select! {
                        _ = ctrl_c => {}
                        _ = term.recv() => {}
                    }
                }
                #[cfg(not(unix))]
                {
                    let _ = ctrl_c.await;
                }
            })
            .await?;
        anyhow::Ok(())
    });
    // Bakes see the cancellation between texels and stop within milliseconds; a blocking task
    // that still runs past this bound is abandoned (the cache's writes are atomic, so what it
    // leaves is a temp file `kiln cache gc` removes, never a torn entry).
    runtime.shutdown_timeout(std::time::Duration::from_secs(2));
    // Local workers finish their current job (a job left running is redelivered elsewhere).
    stop_workers.store(true, Ordering::SeqCst);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    for w in local_workers {
        while !w.is_finished() && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }
    served
}
