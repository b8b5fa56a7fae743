//! Issue 19, the daemon's side of colour grade files (`*.grade.toml`): discovery, the inputs
//! the baker names (confined to the project), refits on change, publication, failures in the
//! listing, events and removal, against a test baker whose "fit" is a digest of its inputs.
//! (The real fit, end to end: `services/kiln/tests/serve.rs`.)

mod common;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use daemon::{BakeContext, BakeError, BakeErrorKind, Baker, Quality};

use common::{TestBaker, read_events, wait_for};

/// A test baker with grades only (the tests here have no levels): a grade file lists its
/// images one per line, and its "LUT" is the concatenation of the grade file and those images,
/// stored as the `cube` file.
#[derive(Default)]
struct GradeBaker {
    fits: AtomicUsize,
}

fn io(e: impl std::fmt::Display) -> BakeError {
    BakeError::new(BakeErrorKind::Io, e.to_string())
}

fn no_levels() -> BakeError {
    BakeError::new(BakeErrorKind::Failed, "this test baker bakes no levels")
}

impl GradeBaker {
    fn images(grade: &Path) -> Result<Vec<PathBuf>, BakeError> {
        let text = std::fs::read_to_string(grade).map_err(io)?;
        Ok(text
            .lines()
            .filter(|l| !l.is_empty())
            .map(PathBuf::from)
            .collect())
    }
}

impl Baker for GradeBaker {
    fn dependencies(&self, _: &Path) -> Result<Vec<PathBuf>, BakeError> {
        Err(no_levels())
    }

    fn bake(
        &self,
        _: &Path,
        _: Quality,
        _: &cas::Store,
        _: &BakeContext,
    ) -> Result<proto::Manifest, BakeError> {
        Err(no_levels())
    }

    fn texel(
        &self,
        _: &Path,
        _: &proto::Manifest,
        _: &cas::Store,
        _: &str,
        _: u32,
        _: u32,
    ) -> Result<serde_json::Value, BakeError> {
        Err(no_levels())
    }

    fn grade_dependencies(&self, grade: &Path) -> Result<Vec<PathBuf>, BakeError> {
        Self::images(grade)
    }

    fn grade(
        &self,
        grade: &Path,
        store: &cas::Store,
        _ctx: &BakeContext,
    ) -> Result<proto::GradeManifest, BakeError> {
        self.fits.fetch_add(1, Ordering::SeqCst);
        let mut lut = std::fs::read(grade).map_err(io)?;
        for image in Self::images(grade)? {
            let bytes = std::fs::read(grade.parent().unwrap().join(&image)).map_err(|e| {
                BakeError::new(
                    BakeErrorKind::InvalidLevel,
                    format!("{}: cannot read {}: {e}", grade.display(), image.display()),
                )
            })?;
            lut.extend_from_slice(&bytes);
        }
        let digest = store.put(&lut).map_err(io)?;
        let file = proto::LayerFile {
            file: "lut.cube".into(),
            blake3: digest.to_hex(),
            bytes: lut.len() as u64,
        };
        Ok(proto::GradeManifest {
            grade: grade.file_name().unwrap().to_string_lossy().into_owned(),
            size: 2,
            storage: "rgba8".into(),
            smoothness: 0.0,
            strip: None,
            pairs: vec![],
            files: [("cube".to_string(), file)].into(),
            job_key: String::new(),
        })
    }
}

struct Running {
    project: tempfile::TempDir,
    server: daemon::RunningServer,
    base: String,
    baker: Arc<GradeBaker>,
}

impl Running {
    async fn start(project: tempfile::TempDir) -> Self {
        let baker = Arc::new(GradeBaker::default());
        let server = daemon::start(common::config(project.path()), baker.clone())
            .await
            .unwrap();
        let base = format!("http://{}", server.local_addr());
        Self {
            project,
            server,
            base,
            baker,
        }
    }

    async fn get(&self, path: &str) -> reqwest::Response {
        reqwest::get(format!("{}{path}", self.base)).await.unwrap()
    }

    fn write(&self, rel: &str, bytes: &[u8]) {
        let path = self.project.path().join(rel);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let tmp = path.with_extension("part");
        std::fs::write(&tmp, bytes).unwrap();
        std::fs::rename(&tmp, &path).unwrap();
    }

    /// Grade `id` once `done` holds for its summary.
    async fn grade(
        &self,
        id: &str,
        done: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        wait_for(id, || async {
            let list: serde_json::Value = self.get("/v1/grades").await.json().await.unwrap();
            let g = list["grades"]
                .as_array()?
                .iter()
                .find(|g| g["id"] == id)?
                .clone();
            done(&g).then_some(g)
        })
        .await
    }

    async fn blob(&self, digest: &str) -> Vec<u8> {
        self.get(&format!("/v1/cas/{digest}"))
            .await
            .bytes()
            .await
            .unwrap()
            .to_vec()
    }
}

/// A grade file is fitted and published (`grade_published`, then `grade_changed` to `ready`);
/// its LUT is served by digest; saving one of its images refits; a grade naming an image
/// outside the project fails with that said and nothing fitted; removing a grade file sends
/// `grade_removed` and drops it from the list, while the other grade stays served.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_19_grade_files_are_fitted_refitted_refused_and_removed() {
    let project = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(project.path().join("looks")).unwrap();
    std::fs::write(project.path().join("looks/a.png"), b"A1").unwrap();
    std::fs::write(project.path().join("looks/warm.grade.toml"), b"a.png\n").unwrap();
    let r = Running::start(project).await;
    let ready = |g: &serde_json::Value| g["status"] == "ready";
    let g = r.grade("looks~warm.grade.toml", ready).await;
    assert_eq!(g["path"], "looks/warm.grade.toml");
    let cube = g["published"]["files"]["cube"]["blake3"].as_str().unwrap();
    assert_eq!(r.blob(cube).await, b"a.png\nA1");
    let one: serde_json::Value = r
        .get("/v1/grades/looks~warm.grade.toml")
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(one, g["published"]);
    let stored: serde_json::Value =
        serde_json::from_slice(&r.blob(g["manifest_digest"].as_str().unwrap()).await).unwrap();
    assert_eq!(stored, g["published"]);
    assert_eq!(r.baker.fits.load(Ordering::SeqCst), 1);

    // An image is an input: saving it refits, and the events say so.
    let mut live = r.get("/v1/events").await;
    r.write("looks/a.png", b"A2");
    let seen = read_events(&mut live, |e| {
        e.iter().any(|(_, n, d)| {
            n == "grade_changed"
                && d["grade"]["status"] == "ready"
                && d["grade"]["id"] == "looks~warm.grade.toml"
        })
    })
    .await;
    assert!(
        seen.iter()
            .any(|(_, n, d)| n == "grade_published" && d["grade"] == "looks~warm.grade.toml"),
        "{seen:?}"
    );
    let g = r.grade("looks~warm.grade.toml", ready).await;
    let cube = g["published"]["files"]["cube"]["blake3"].as_str().unwrap();
    assert_eq!(r.blob(cube).await, b"a.png\nA2");
    assert_eq!(r.baker.fits.load(Ordering::SeqCst), 2);

    // An image outside the project: refused by the daemon before the baker reads anything.
    r.write("leak.grade.toml", b"../../../etc/passwd\n");
    let leak = r
        .grade("leak.grade.toml", |g| g["status"] == "failed")
        .await;
    let error = leak["error"].as_str().unwrap();
    assert!(error.contains("outside the project"), "{error}");
    assert!(!error.contains("/etc"), "{error}");
    assert_eq!(r.baker.fits.load(Ordering::SeqCst), 2);
    let missing = r.get("/v1/grades/leak.grade.toml").await;
    assert_eq!(missing.status(), 404);
    let body: serde_json::Value = missing.json().await.unwrap();
    assert_eq!(body["error"]["code"], "not_published");
    assert_eq!(r.get("/v1/grades/nope.grade.toml").await.status(), 404);
    assert_eq!(r.get("/v1/grades/..%2Fx").await.status(), 400);

    // Removal.
    std::fs::remove_file(r.project.path().join("leak.grade.toml")).unwrap();
    let seen = read_events(&mut live, |e| {
        e.iter()
            .any(|(_, n, d)| n == "grade_removed" && d["grade"] == "leak.grade.toml")
    })
    .await;
    assert!(!seen.is_empty());
    let list: serde_json::Value = r.get("/v1/grades").await.json().await.unwrap();
    assert_eq!(list["grades"].as_array().unwrap().len(), 1, "{list}");
    assert_eq!(list["grades"][0]["status"], "ready");
    drop(live);
    r.server.shutdown().await.unwrap();
}

/// A baker without colour grading (the `Baker` defaults): a grade file is listed as failed
/// with a message saying so, and nothing else changes (`TestBaker` has no grades).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_19_a_baker_without_grades_lists_grade_files_as_failed() {
    let h = common::Harness::start(TestBaker::default()).await;
    h.write("warm.grade.toml", b"size = 17\n");
    let g = wait_for("the grade to fail", || async {
        let list = h.json("/v1/grades").await;
        let g = list["grades"].get(0)?.clone();
        (g["status"] == "failed").then_some(g)
    })
    .await;
    let error = g["error"].as_str().unwrap();
    assert!(error.contains("does not fit colour grades"), "{error}");
    assert_eq!(
        h.json("/v1/levels").await["levels"]
            .as_array()
            .unwrap()
            .len(),
        0
    );
    h.stop().await;
}
