//! The daemon behind `kiln serve`: watches a project folder, bakes levels when their files
//! change, keeps every artifact in the content-addressed cache ([`cas`]) and serves levels,
//! manifests, blobs, jobs, events and metrics over HTTP; the project's colour grade files
//! (`*.grade.toml`) are fitted and served the same way (module `grades`, `GET /v1/grades`).
//!
//! Main items:
//! - [`Baker`]: the bake pipeline, implemented by the `kiln` binary (contract in its docs);
//!   [`BakeContext`] (cancellation, job reports), [`JobEvent`], [`BakeError`], [`Quality`].
//! - [`Config`]: project folder, address, cache folder, token, workers, and the HTTP edge's
//!   limits (connections, timeouts, expensive requests, allowed hosts).
//! - [`start`] binds `Config::addr` and starts everything, [`start_on`] does so on a listener
//!   the caller bound; both return a [`RunningServer`] (bound address, [`RunningServer::app`]:
//!   the router over its state, shutdown). [`serve`] is the whole daemon as one future that
//!   ends when its shutdown signal does.
//! - [`pinned_digests`]: what the published manifests reference, for `kiln cache gc`.
//!
//! How it works: the watcher (module `watcher`) turns file events into level checks; the
//! scheduler (module `scheduler`) re-hashes a level's inputs and, when they changed, bakes a
//! preview then a final pass on a bounded pool of blocking threads, cancelling the level's
//! stale work; each result is published atomically (the previous manifest is served until the
//! new one is complete) and persisted (manifest JSON in the CAS, a pointer file in
//! `.kiln/levels/`), so a restart serves the last published manifest at once. The HTTP routes
//! are in module `http` and specified in `proto/openapi.yaml`.
//!
//! Why these dependencies: `tokio`, `axum`, `notify` and `tracing` are prescribed (the runtime,
//! the HTTP API, the watcher with `notify-debouncer-full`, the logs); `hyper` and `hyper-util`
//! for the accept loop with a connection limit and a header read timeout that `axum::serve`
//! lacks, `tower-http` for the body idle timeout; `cas` is the store, `formats` the one atomic
//! writer, `proto` the wire types, `pipeline` only for its `EventState`; `serde`, `serde_json`
//! and `blake3` for the bodies and digests; `futures-util` for the SSE and blob streams,
//! `constant_time_eq` for the bearer token, `tempfile` for uploads spooled before they are
//! verified, and `libc` (Unix) for `O_NONBLOCK` when hashing inputs. None of them pulls a new
//! tree: each was already in the workspace's (their lines in `Cargo.toml` say where from).
//!
//! ```
//! use std::path::{Path, PathBuf};
//! use std::sync::Arc;
//! use daemon::{BakeContext, BakeError, BakeErrorKind, Baker, Config, Quality};
//!
//! /// A baker that publishes one page holding the level's bytes.
//! struct CopyBaker;
//! impl Baker for CopyBaker {
//!     fn dependencies(&self, _level: &Path) -> Result<Vec<PathBuf>, BakeError> {
//!         Ok(vec![])
//!     }
//!     fn bake(&self, level: &Path, _q: Quality, store: &cas::Store, _ctx: &BakeContext)
//!         -> Result<proto::Manifest, BakeError> {
//!         let bytes = std::fs::read(level).map_err(|e| BakeError::new(BakeErrorKind::Io, e.to_string()))?;
//!         let digest = store.put(&bytes).map_err(|e| BakeError::new(BakeErrorKind::Io, e.to_string()))?;
//!         let layer = proto::LayerFile { file: "p/raw".into(), blake3: digest.to_hex(), bytes: bytes.len() as u64 };
//!         Ok(proto::Manifest {
//!             scene: level.display().to_string(),
//!             scene_digest: digest.to_hex(),
//!             lightmaps: vec![proto::LightmapEntry {
//!                 id: "p".into(), width: 1, height: 1,
//!                 layers: [("raw".to_string(), layer)].into(), stats: Default::default(),
//!             }],
//!             nodes_layout: vec![],
//!             timings: Default::default(),
//!             occlusion_volumes: vec![],
//!             lightmap_uvs: None,
//!         })
//!     }
//!     fn texel(&self, _: &Path, _: &proto::Manifest, _: &cas::Store, _: &str, _: u32, _: u32)
//!         -> Result<serde_json::Value, BakeError> {
//!         Ok(serde_json::json!({}))
//!     }
//! }
//!
//! # tokio::runtime::Runtime::new().unwrap().block_on(async {
//! let project = tempfile::tempdir().unwrap();
//! std::fs::write(project.path().join("room.gltf"), b"{}").unwrap();
//! let mut config = Config::new(project.path());
//! config.addr = "127.0.0.1:0".parse().unwrap();
//! let server = daemon::start(config, Arc::new(CopyBaker)).await.unwrap();
//! println!("listening on http://{}", server.local_addr());
//! server.shutdown().await.unwrap();
//! # });
//! ```

mod baker;
mod dashboard;
mod error;
mod grades;
mod http;
pub mod level;
mod listener;
mod lockfile;
mod scheduler;
mod state;
mod watcher;

use std::collections::BTreeSet;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use tokio::sync::watch;
use tracing::info;

pub use baker::{BakeContext, BakeError, BakeErrorKind, Baker, JobEvent, Quality};
pub use error::{Error, ErrorKind, Result};
pub use grades::GRADE_JOB_VERSION;
pub use http::{IMMUTABLE, prometheus_escape};
/// The pipeline's vocabulary of a job's life, which [`JobEvent::state`] carries.
pub use pipeline::EventState;
pub use scheduler::BAKE_JOB_VERSION;

use crate::state::{LevelState, Published, Shared, lock};

/// Default listen address: loopback only.
pub const DEFAULT_ADDR: &str = "127.0.0.1:7777";

/// How the daemon runs. Build with [`Config::new`] and set fields.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct Config {
    /// The project folder (levels are the `.gltf`/`.glb` files found recursively in it, colour
    /// grades the `*.grade.toml` files).
    pub project_dir: PathBuf,
    /// Listen address; default [`DEFAULT_ADDR`]. Port 0 picks a free port (see
    /// [`RunningServer::local_addr`]). A non-loopback address requires a token.
    pub addr: SocketAddr,
    /// The cache folder; `None` means `PROJECT/.kiln/cache`.
    pub cache_dir: Option<PathBuf>,
    /// Bearer token required by every state-changing request (`POST`, `PUT`, `DELETE`).
    pub token: Option<String>,
    /// Bakes running at once; 0 means the machine's available parallelism.
    pub workers: usize,
    /// Debounce delay of file events; default 200 ms.
    pub debounce: Duration,
    /// Largest `PUT /v1/cas/{blake3}` body in bytes; default 4 GiB.
    pub max_upload_bytes: u64,
    /// Server-sent events kept for resuming with `Last-Event-ID`; default 1024.
    pub event_buffer: usize,
    /// Size cap of the cache: a background task evicts least recently used entries past it,
    /// never what a published manifest references. Default 32 GiB; `None`: no eviction.
    pub max_cache_bytes: Option<u64>,
    /// How often the background eviction runs (first run at start); default 10 minutes.
    pub gc_interval: Duration,
    /// Whether levels that are symbolic links are adopted (at startup and in the watcher
    /// alike; the link must still resolve inside the project). Default `false`: refused.
    pub follow_symlinks: bool,
    /// Largest file a level may depend on, checked by size before it is hashed; default
    /// 2 GiB (the importer's own limit).
    pub max_input_bytes: u64,
    /// Extra names accepted in the `Host` header (and in `Origin`), besides `localhost`,
    /// `127.0.0.1` and `[::1]` with the bound port and the bound address itself: `NAME` accepts
    /// that name with any port, `NAME:PORT` only that port, `*` any host. Default none. Other
    /// hosts get `403` (a DNS-rebinding page names its own domain; see module `http`).
    pub allowed_hosts: Vec<String>,
    /// Connections served at once; a connection past it is answered `503` and closed.
    /// Default 1024.
    pub max_connections: usize,
    /// Longest wait for a request's head (request line and headers), which is also how long
    /// an idle keep-alive connection stays open; default 10 s.
    pub header_read_timeout: Duration,
    /// Longest wait for the next chunk of a request body (`PUT /v1/cas`, `POST .../bake`)
    /// before the request fails with `408`; default 60 s.
    pub body_read_timeout: Duration,
    /// Expensive requests (texel queries, manual bakes) running at once; default 2.
    pub expensive_concurrency: usize,
    /// Expensive requests waiting for a slot; one more is answered `503` with `Retry-After`.
    /// Default 16.
    pub expensive_queue: usize,
}

impl Config {
    /// Defaults for `project_dir`.
    pub fn new(project_dir: impl Into<PathBuf>) -> Self {
        Self {
            project_dir: project_dir.into(),
            addr: DEFAULT_ADDR
                .parse()
                .unwrap_or_else(|_| SocketAddr::from(([127, 0, 0, 1], 7777))),
            cache_dir: None,
            token: None,
            workers: 0,
            debounce: Duration::from_millis(200),
            max_upload_bytes: 4 << 30,
            event_buffer: 1024,
            max_cache_bytes: Some(32 << 30),
            gc_interval: Duration::from_secs(600),
            follow_symlinks: false,
            max_input_bytes: 2 << 30,
            allowed_hosts: Vec::new(),
            max_connections: 1024,
            header_read_timeout: Duration::from_secs(10),
            body_read_timeout: Duration::from_secs(60),
            expensive_concurrency: 2,
            expensive_queue: 16,
        }
    }

    /// Reads a token file (`kiln serve --token-file F`): its content, surrounding whitespace
    /// trimmed; an empty file is an error.
    pub fn read_token_file(path: &Path) -> Result<String> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            Error::new(
                ErrorKind::Token,
                format!("cannot read token file {}: {e}", path.display()),
            )
        })?;
        let token = text.trim();
        if token.is_empty() {
            return Err(Error::new(
                ErrorKind::Token,
                format!(
                    "token file {} is empty: put the token on one line",
                    path.display()
                ),
            ));
        }
        Ok(token.to_string())
    }
}

/// A started daemon. Dropping it does not stop it; call [`RunningServer::shutdown`].
#[derive(Debug)]
pub struct RunningServer {
    addr: SocketAddr,
    shutdown: watch::Sender<bool>,
    server: tokio::task::JoinHandle<std::io::Result<()>>,
    watcher: tokio::task::JoinHandle<()>,
    shared: Arc<Shared>,
    app: http::App,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared")
            .field("project", &self.project)
            .finish_non_exhaustive()
    }
}

impl RunningServer {
    /// The address actually bound.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The daemon's HTTP routes (every route of `proto/openapi.yaml`, with the Host and token
    /// guards and the request spans) over this daemon's state, as a router of its own: for
    /// `tower::ServiceExt::oneshot` in tests, or to mount under another server. The listener
    /// the daemon was started on keeps serving the same state.
    pub fn app(&self) -> axum::Router {
        http::router(self.app.clone())
    }

    /// Stops watching, cancels running bakes, closes event streams and waits for the HTTP
    /// server to finish its open requests.
    pub async fn shutdown(self) -> Result<()> {
        let _ = self.shutdown.send(true);
        for level in lock(&self.shared.levels).by_id.values() {
            level.cancel.store(true, Ordering::Release);
        }
        for grade in lock(&self.shared.grades).by_id.values() {
            grade.cancel.store(true, Ordering::Release);
        }
        let _ = self.watcher.await;
        match self.server.await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(Error::new(ErrorKind::Server, format!("HTTP server: {e}"))),
            Err(e) => Err(Error::new(
                ErrorKind::Server,
                format!("HTTP server task: {e}"),
            )),
        }
    }

    /// Runs until `signal` completes (for example `tokio::signal::ctrl_c()`), then shuts down.
    pub async fn run_until<F: std::future::Future>(self, signal: F) -> Result<()> {
        signal.await;
        self.shutdown().await
    }
}

/// Starts the daemon on `config.addr`: binds it, then as [`start_on`]. Must be called inside a
/// tokio runtime (multi-threaded). This is what `kiln serve` runs.
pub async fn start(config: Config, baker: Arc<dyn Baker>) -> Result<RunningServer> {
    check_token_for(config.addr, &config)?;
    // Before anything reads or writes `.kiln/`: a second daemon stops here (and binds nothing).
    let (project, lock_file) = lock_project(&config)?;
    let listener = tokio::net::TcpListener::bind(config.addr)
        .await
        .map_err(|e| {
            Error::new(
                ErrorKind::Bind,
                format!("cannot listen on {}: {e}", config.addr),
            )
        })?;
    start_locked(config, baker, listener, project, lock_file).await
}

/// Starts the daemon on a listener the caller bound (a socket handed over by a supervisor, a
/// port picked by a test): opens the cache, loads the published manifests, starts the watcher
/// (whose first act is a full rescan), the HTTP server on `listener` and the background
/// eviction. `config.addr` is not used; the token rule applies to the listener's address.
pub async fn start_on(
    config: Config,
    baker: Arc<dyn Baker>,
    listener: tokio::net::TcpListener,
) -> Result<RunningServer> {
    let addr = bound_addr(&listener)?;
    check_token_for(addr, &config)?;
    let (project, lock_file) = lock_project(&config)?;
    start_locked(config, baker, listener, project, lock_file).await
}

/// Runs the daemon on `listener` until `shutdown` completes, then stops it as
/// [`RunningServer::shutdown`] does: the whole daemon as one future.
pub async fn serve(
    config: Config,
    baker: Arc<dyn Baker>,
    listener: tokio::net::TcpListener,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<()> {
    start_on(config, baker, listener)
        .await?
        .run_until(shutdown)
        .await
}

/// A non-loopback address needs a token (see [`Config::token`]).
fn check_token_for(addr: SocketAddr, config: &Config) -> Result<()> {
    if !addr.ip().is_loopback() && config.token.is_none() {
        return Err(Error::new(
            ErrorKind::Bind,
            format!(
                "refusing to listen on {addr} (not loopback) without a token: pass --token-file"
            ),
        ));
    }
    Ok(())
}

fn bound_addr(listener: &tokio::net::TcpListener) -> Result<SocketAddr> {
    listener
        .local_addr()
        .map_err(|e| Error::new(ErrorKind::Bind, format!("bound address: {e}")))
}

/// The canonical project folder, with its exclusive lock held.
fn lock_project(config: &Config) -> Result<(PathBuf, std::fs::File)> {
    let project = config.project_dir.canonicalize().map_err(|e| {
        Error::new(
            ErrorKind::Project,
            format!("project folder {}: {e}", config.project_dir.display()),
        )
    })?;
    if !project.is_dir() {
        return Err(Error::new(
            ErrorKind::Project,
            format!("{} is not a folder", project.display()),
        ));
    }
    // Before anything reads or writes `.kiln/`: a second daemon stops here.
    let lock_file = lockfile::acquire(&project)?;
    Ok((project, lock_file))
}

/// [`start_on`] once the project is locked.
async fn start_locked(
    config: Config,
    baker: Arc<dyn Baker>,
    listener: tokio::net::TcpListener,
    project: PathBuf,
    lock_file: std::fs::File,
) -> Result<RunningServer> {
    let cache_dir = config
        .cache_dir
        .clone()
        .unwrap_or_else(|| project.join(".kiln").join("cache"));
    let pointers = project.join(".kiln").join("levels");
    let (store, loaded, loaded_grades) = {
        let pointers = pointers.clone();
        tokio::task::spawn_blocking(move || -> Result<_> {
            std::fs::create_dir_all(&pointers).map_err(|e| {
                Error::new(
                    ErrorKind::Io,
                    format!("cannot create {}: {e}", pointers.display()),
                )
            })?;
            let store = cas::Store::open(&cache_dir).map_err(|e| {
                Error::new(
                    ErrorKind::Cache,
                    format!("cache {}: {e}", cache_dir.display()),
                )
            })?;
            let loaded = scheduler::read_pointers(&pointers, &store);
            let grades = grades::read_pointers(&pointers.with_file_name("grades"), &store);
            Ok((store, loaded, grades))
        })
        .await
        .map_err(|e| Error::new(ErrorKind::Io, format!("startup task: {e}")))??
    };
    let workers = if config.workers == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        config.workers
    };
    let mut shared = Shared::new(
        project.clone(),
        pointers,
        store,
        baker,
        config.token.clone(),
        config.max_upload_bytes,
        workers,
        config.event_buffer,
    );
    shared.follow_symlinks = config.follow_symlinks;
    shared.max_input_bytes = config.max_input_bytes;
    let shared = Arc::new(shared);
    grades::load(&shared, loaded_grades);
    {
        let mut levels = lock(&shared.levels);
        for (pointer, manifest, digest) in loaded {
            let Ok(inputs) = pointer.inputs_digest.parse() else {
                continue;
            };
            let abs = project.join(&pointer.path);
            let mut level = LevelState::new(pointer.id.clone(), pointer.path.clone(), abs);
            level.inputs = Some(inputs);
            level.status = if pointer.quality == Quality::Final {
                proto::api::LevelStatus::Ready
            } else {
                proto::api::LevelStatus::Pending
            };
            level.published = Some(Published {
                manifest: Arc::new(manifest),
                manifest_digest: digest,
                quality: pointer.quality,
                inputs,
            });
            levels.by_id.insert(pointer.id, level);
        }
    }
    let addr = bound_addr(&listener)?;
    let (shutdown, shutdown_rx) = watch::channel(false);
    let watcher = watcher::start(shared.clone(), config.debounce, shutdown_rx.clone())?;
    let app = http::App::new(shared.clone(), shutdown_rx.clone(), addr, &config);
    let router = http::router(app.clone());
    let watch_stop = shutdown_rx.clone();
    let limits = listener::Limits {
        max_connections: config.max_connections,
        header_read_timeout: config.header_read_timeout,
    };
    let server = tokio::spawn(listener::serve(
        listener,
        router,
        limits,
        shutdown_rx,
        lock_file,
    ));
    if let Some(max_bytes) = config.max_cache_bytes {
        spawn_gc(
            shared.clone(),
            project.clone(),
            (max_bytes, workers),
            config.gc_interval,
            watch_stop,
        );
    }
    info!(%addr, project = %project.display(), workers, "kiln daemon listening");
    Ok(RunningServer {
        addr,
        shutdown,
        server,
        watcher,
        shared,
        app,
    })
}

/// The background eviction: every `interval`, garbage-collect the store down to `max_bytes`,
/// pinning every digest a published manifest references. It holds every worker permit while
/// it runs, so no bake is in flight (a bake's outputs are pinned only once published) and none
/// starts. Runs on a blocking thread; a failure is logged and retried at the next tick.
fn spawn_gc(
    shared: Arc<Shared>,
    project: PathBuf,
    (max_bytes, workers): (u64, usize),
    interval: Duration,
    mut stop: watch::Receiver<bool>,
) {
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(interval.max(Duration::from_secs(1)));
        loop {
            tokio::select! {
                _ = tick.tick() => {}
                _ = stop.wait_for(|s| *s) => return,
            }
            let permits = u32::try_from(workers.max(1)).unwrap_or(u32::MAX);
            let Ok(held) = shared.pool.clone().acquire_many_owned(permits).await else {
                return;
            };
            let store = shared.store.clone();
            let project = project.clone();
            let result = tokio::task::spawn_blocking(move || {
                let _held = held;
                let pins = pinned_digests(&project, &store);
                store.gc(&cas::GcOptions {
                    max_bytes,
                    pins,
                    ..Default::default()
                })
            })
            .await;
            match result {
                Ok(Ok(r)) => {
                    let m = &shared.metrics;
                    m.eviction_runs
                        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    m.evicted_blobs
                        .fetch_add(r.blobs_removed(), std::sync::atomic::Ordering::Relaxed);
                    m.evicted_bytes
                        .fetch_add(r.bytes_freed, std::sync::atomic::Ordering::Relaxed);
                    info!(
                        blobs_removed = r.blobs_removed(),
                        bytes_freed = r.bytes_freed,
                        bytes_after = r.bytes_after,
                        "cache eviction"
                    )
                }
                Ok(Err(e)) => tracing::warn!(error = %e, "cache eviction failed"),
                Err(e) => tracing::warn!(error = %e, "cache eviction task failed"),
            }
        }
    });
}

/// Every digest the published manifests of `project_dir` reference (each manifest blob and all
/// its layers, each published colour grade and its files), read from the pointer files in
/// `.kiln/levels/` and `.kiln/grades/`: pass them as
/// `cas::GcOptions::pins` so garbage collection never evicts what a level serves.
pub fn pinned_digests(project_dir: &Path, store: &cas::Store) -> BTreeSet<cas::Digest> {
    let mut pins = BTreeSet::new();
    for (_, manifest, digest) in scheduler::read_pointers(&project_dir.join(".kiln/levels"), store)
    {
        pins.insert(digest);
        for (_, file) in manifest.files() {
            if let Ok(d) = file.blake3.parse() {
                pins.insert(d);
            }
        }
    }
    grades::pinned(&project_dir.join(".kiln/grades"), store, &mut pins);
    pins
}

/// Entry points for the fuzz targets in `fuzz/` (issue 17); not an API.
#[doc(hidden)]
pub mod fuzzing {
    use crate::http::{self, RangeSpec};

    /// `Range` parsing: `None` serves the whole blob, `Some(None)` is 416, `Some(Some((a, b)))`
    /// serves bytes `a..=b`.
    pub fn parse_range(value: &str, len: u64) -> Option<Option<(u64, u64)>> {
        match http::parse_range(value, len) {
            RangeSpec::Full => None,
            RangeSpec::Unsatisfiable => Some(None),
            RangeSpec::Single(a, b) => Some(Some((a, b))),
        }
    }

    /// Whether `If-None-Match` header values (those that are valid header bytes) match `etag`.
    pub fn etag_matches(if_none_match: &[&[u8]], etag: &str) -> bool {
        let mut headers = axum::http::HeaderMap::new();
        for value in if_none_match {
            if let Ok(v) = axum::http::HeaderValue::from_bytes(value) {
                headers.append(axum::http::header::IF_NONE_MATCH, v);
            }
        }
        http::etag_matches(&headers, etag)
    }
}
