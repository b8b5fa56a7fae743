//! Test support: a small deterministic baker and a harness running a real daemon on
//! `127.0.0.1:0` over a temporary project folder.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use daemon::{BakeContext, BakeError, BakeErrorKind, Baker, Config, EventState, JobEvent, Quality};

/// A level starting with these bytes does not parse: the test baker's `dependencies` fails.
pub const BROKEN: &[u8] = b"BROKEN";

/// Page size of the test baker's single page.
pub const SIZE: u32 = 64;

/// A baker whose "lightmap" is BLAKE3's extendable output over the level's inputs: real blobs,
/// different for any change of the level or its sidecar, identical for identical inputs.
#[derive(Default)]
pub struct TestBaker {
    /// How long a bake takes (polling cancellation every 5 ms).
    pub delay: Duration,
    /// Bakes started: (scene digest, quality).
    pub started: Mutex<Vec<(String, Quality)>>,
    /// Bakes that saw `is_cancelled()` and stopped.
    pub cancelled: AtomicUsize,
}

impl TestBaker {
    pub fn with_delay(delay: Duration) -> Self {
        Self {
            delay,
            ..Self::default()
        }
    }

    pub fn bakes(&self) -> usize {
        self.started.lock().unwrap().len()
    }

    fn sidecar(level: &Path) -> PathBuf {
        let stem = level
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("level");
        level.with_file_name(format!("{stem}.kiln.toml"))
    }
}

fn io(e: impl std::fmt::Display) -> BakeError {
    BakeError::new(BakeErrorKind::Io, e.to_string())
}

impl Baker for TestBaker {
    fn dependencies(&self, level: &Path) -> Result<Vec<PathBuf>, BakeError> {
        let mut deps = vec![Self::sidecar(level)];
        let bytes = std::fs::read(level).map_err(io)?;
        if bytes.starts_with(BROKEN) {
            return Err(BakeError::new(
                BakeErrorKind::InvalidLevel,
                "the level does not parse",
            ));
        }
        if let Ok(json) = serde_json::from_slice::<serde_json::Value>(&bytes) {
            for list in ["buffers", "images"] {
                for item in json[list].as_array().into_iter().flatten() {
                    if let Some(uri) = item["uri"].as_str().filter(|u| !u.starts_with("data:")) {
                        deps.push(PathBuf::from(uri));
                    }
                }
            }
        }
        Ok(deps)
    }

    fn bake(
        &self,
        level: &Path,
        quality: Quality,
        store: &cas::Store,
        ctx: &BakeContext,
    ) -> Result<proto::Manifest, BakeError> {
        let bytes = std::fs::read(level).map_err(io)?;
        let scene_digest = blake3::hash(&bytes).to_hex().to_string();
        self.started
            .lock()
            .unwrap()
            .push((scene_digest.clone(), quality));
        let key = format!("raster-{scene_digest}-{}", quality.as_str());
        let job = |state| {
            ctx.job(JobEvent {
                key: key.clone(),
                kind: "raster".into(),
                label: "raster page 0".into(),
                state,
            })
        };
        job(EventState::Started);
        let start = Instant::now();
        while start.elapsed() < self.delay {
            if ctx.is_cancelled() {
                self.cancelled.fetch_add(1, Ordering::SeqCst);
                job(EventState::Cancelled);
                return Err(BakeError::cancelled());
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        job(EventState::Progress(0.5));
        let sidecar = std::fs::read(Self::sidecar(level)).unwrap_or_default();
        let mut hasher = blake3::Hasher::new();
        hasher
            .update(&bytes)
            .update(&sidecar)
            .update(quality.as_str().as_bytes());
        let mut sh = vec![0u8; (SIZE * SIZE) as usize];
        hasher.finalize_xof().fill(&mut sh);
        let coverage: Vec<u8> = (0..SIZE * SIZE).map(|i| (i % 7) as u8).collect();
        let mut layers = std::collections::BTreeMap::new();
        for (name, data) in [("sh", &sh), ("coverage", &coverage)] {
            let digest = store.put(data).map_err(io)?;
            layers.insert(
                name.to_string(),
                proto::LayerFile {
                    file: format!("page0/{name}.bin"),
                    blake3: digest.to_hex(),
                    bytes: data.len() as u64,
                },
            );
        }
        job(EventState::Finished { cache_hit: false });
        Ok(proto::Manifest {
            scene: level.file_name().unwrap().to_string_lossy().into_owned(),
            scene_digest,
            lightmaps: vec![proto::LightmapEntry {
                id: "page0".into(),
                width: SIZE,
                height: SIZE,
                layers,
                stats: Default::default(),
            }],
            nodes_layout: vec![],
            timings: Default::default(),
            occlusion_volumes: vec![],
            lightmap_uvs: None,
        })
    }

    fn texel(
        &self,
        _level: &Path,
        manifest: &proto::Manifest,
        store: &cas::Store,
        lightmap: &str,
        x: u32,
        y: u32,
    ) -> Result<serde_json::Value, BakeError> {
        let page = manifest
            .lightmaps
            .iter()
            .find(|p| p.id == lightmap)
            .ok_or_else(|| {
                BakeError::new(BakeErrorKind::NotFound, format!("no page {lightmap}"))
            })?;
        if x >= page.width || y >= page.height {
            return Err(BakeError::new(
                BakeErrorKind::NotFound,
                "texel outside the page",
            ));
        }
        let digest = page.layers["sh"].blake3.parse().map_err(io)?;
        let i = (y * page.width + x) as u64;
        let value = store.get_range(&digest, i, 1).map_err(io)?;
        Ok(serde_json::json!({ "lightmap": lightmap, "x": x, "y": y, "sh": value[0] }))
    }

    /// The `coverage` layer as one channel `Y` (each byte as a whole number, exact in half
    /// floats); `sh` is no image.
    fn pixels(
        &self,
        store: &cas::Store,
        name: &str,
        file: &proto::LayerFile,
        width: u32,
        height: u32,
    ) -> Result<Vec<u8>, BakeError> {
        if name != "coverage" {
            return Err(BakeError::new(
                BakeErrorKind::InvalidLevel,
                format!("layer {name} is not an image"),
            ));
        }
        let digest = file.blake3.parse().map_err(io)?;
        let bytes = store.get(&digest).map_err(io)?;
        let halves: Vec<u16> = bytes.iter().map(|&b| half_of_small(b)).collect();
        proto::pixels::encode(width, height, &["Y"], &halves).map_err(io)
    }
}

/// The binary16 pattern of a whole number below 256.
pub fn half_of_small(n: u8) -> u16 {
    if n == 0 {
        return 0;
    }
    let e = 7 - n.leading_zeros() as u16; // floor(log2 n)
    let mantissa = ((n as u16) << (10 - e)) & 0x3ff;
    ((e + 15) << 10) | mantissa
}

/// A running daemon over a temporary project.
pub struct Harness {
    pub project: tempfile::TempDir,
    pub server: Option<daemon::RunningServer>,
    pub base: String,
    pub client: reqwest::Client,
    pub baker: Arc<TestBaker>,
}

pub const TOKEN: &str = "s3cret-token";

pub fn config(project: &Path) -> Config {
    let mut config = Config::new(project);
    config.addr = "127.0.0.1:0".parse().unwrap();
    config.debounce = Duration::from_millis(50);
    config.workers = 2;
    config.token = Some(TOKEN.into());
    config
}

impl Harness {
    pub async fn start(baker: TestBaker) -> Self {
        let project = tempfile::tempdir().unwrap();
        Self::start_in(project, baker, |_| {}).await
    }

    pub async fn start_in(
        project: tempfile::TempDir,
        baker: TestBaker,
        tweak: impl FnOnce(&mut Config),
    ) -> Self {
        let baker = Arc::new(baker);
        let mut config = config(project.path());
        tweak(&mut config);
        let server = daemon::start(config, baker.clone()).await.unwrap();
        let base = format!("http://{}", server.local_addr());
        Self {
            project,
            server: Some(server),
            base,
            client: reqwest::Client::new(),
            baker,
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.client.get(self.url(path)).send().await.unwrap()
    }

    pub async fn json(&self, path: &str) -> serde_json::Value {
        let r = self.get(path).await;
        assert!(r.status().is_success(), "GET {path}: {}", r.status());
        r.json().await.unwrap()
    }

    /// Writes a file in the project (the way a plain editor save does). A file that does not
    /// exist yet is created by rename, so the startup rescan never hashes it half-written (that
    /// race would rightly bake twice and make bake counts timing-dependent).
    pub fn write(&self, rel: &str, bytes: &[u8]) {
        let path = self.project.path().join(rel);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        if path.exists() {
            std::fs::write(path, bytes).unwrap();
        } else {
            let tmp = self.project.path().join(".kiln-test-create.tmp");
            std::fs::write(&tmp, bytes).unwrap();
            std::fs::rename(tmp, path).unwrap();
        }
    }

    /// Saves the way many editors do: write a temp file, rename it over the target.
    pub fn write_atomic(&self, rel: &str, bytes: &[u8]) {
        let path = self.project.path().join(rel);
        let tmp = path.with_extension("gltf.tmp");
        std::fs::write(&tmp, bytes).unwrap();
        std::fs::rename(tmp, path).unwrap();
    }

    /// Waits until level `id` serves a final manifest whose scene digest is BLAKE3 of
    /// `level_bytes`; returns the manifest and its digest header.
    pub async fn published(&self, id: &str, level_bytes: &[u8]) -> (proto::Manifest, String) {
        let want = blake3::hash(level_bytes).to_hex().to_string();
        wait_for(&format!("final manifest of {id}"), || async {
            let r = self.get(&format!("/v1/levels/{id}")).await;
            if r.status() != 200 || r.headers()["x-kiln-quality"] != "final" {
                return None;
            }
            let digest = r.headers()["x-kiln-manifest-digest"]
                .to_str()
                .unwrap()
                .to_string();
            let m: proto::Manifest = r.json().await.unwrap();
            (m.scene_digest == want).then_some((m, digest))
        })
        .await
    }

    pub async fn metric(&self, name: &str) -> f64 {
        let text = self.get("/metrics").await.text().await.unwrap();
        metric_value(&text, name).unwrap_or_else(|| panic!("{name} missing from:\n{text}"))
    }

    pub async fn stop(mut self) -> tempfile::TempDir {
        self.server.take().unwrap().shutdown().await.unwrap();
        self.project
    }
}

/// The value of the sample line `name value` in Prometheus text.
pub fn metric_value(text: &str, name: &str) -> Option<f64> {
    text.lines()
        .find_map(|l| l.strip_prefix(name).and_then(|rest| rest.strip_prefix(' ')))
        .and_then(|v| v.trim().parse().ok())
}

/// Polls `f` every 20 ms until it returns `Some`, panicking after 10 s.
pub async fn wait_for<T, F, Fut>(what: &str, mut f: F) -> T
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Option<T>>,
{
    let start = Instant::now();
    loop {
        if let Some(v) = f().await {
            return v;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "timed out waiting for {what}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Reads SSE frames from `response` until `stop` says so; returns `(id, event, data)` triples.
pub async fn read_events(
    response: &mut reqwest::Response,
    mut stop: impl FnMut(&[(Option<u64>, String, serde_json::Value)]) -> bool,
) -> Vec<(Option<u64>, String, serde_json::Value)> {
    let mut buf = String::new();
    let mut out = Vec::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    while !stop(&out) {
        let chunk = tokio::time::timeout_at(deadline, response.chunk())
            .await
            .expect("timed out reading events")
            .unwrap()
            .expect("event stream ended");
        buf.push_str(std::str::from_utf8(&chunk).unwrap());
        while let Some(end) = buf.find("\n\n") {
            let frame: String = buf.drain(..end + 2).collect();
            let (mut id, mut name, mut data) = (None, String::new(), String::new());
            for line in frame.lines() {
                if let Some(v) = line.strip_prefix("id:") {
                    id = v.trim().parse().ok();
                } else if let Some(v) = line.strip_prefix("event:") {
                    name = v.trim().to_string();
                } else if let Some(v) = line.strip_prefix("data:") {
                    data.push_str(v.trim());
                }
            }
            if !data.is_empty() {
                out.push((id, name, serde_json::from_str(&data).unwrap()));
            }
        }
    }
    out
}
