//! The daemon end to end: a real `kiln serve` on port 0 over a temp project, driven over HTTP
//! as an editor would, with the real pipeline behind it.

use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use scene::procedural::{GltfBuilder, NodeSpec, material};
use serde_json::Value;

const TIMEOUT: Duration = Duration::from_secs(240);

struct Daemon {
    child: Child,
    base: String,
}

impl Daemon {
    fn start(project: &Path) -> Daemon {
        Self::start_with(project, &[])
    }

    fn start_with(project: &Path, args: &[&str]) -> Daemon {
        let mut child = Command::new(env!("CARGO_BIN_EXE_kiln"))
            .arg("serve")
            .arg(project)
            .args(["--addr", "127.0.0.1:0", "--threads", "2"])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let addr = line
            .trim()
            .strip_prefix("listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .to_owned();
        Daemon {
            child,
            base: format!("http://{addr}"),
        }
    }

    fn get(&self, path: &str) -> reqwest::blocking::Response {
        reqwest::blocking::get(format!("{}{path}", self.base)).unwrap()
    }

    fn json(&self, path: &str) -> Value {
        self.get(path).json().unwrap()
    }

    /// The first level's summary once its published manifest differs from `old` and is final.
    fn wait_published(&self, old: Option<&str>) -> Value {
        let start = Instant::now();
        loop {
            let list = self.json("/v1/levels");
            if let Some(l) = list["levels"].get(0) {
                let digest = l["manifest_digest"].as_str();
                assert_ne!(l["status"], "failed", "bake failed: {l}");
                if l["status"] == "ready"
                    && l["quality"] == "final"
                    && digest.is_some()
                    && digest != old
                {
                    return l.clone();
                }
            }
            assert!(start.elapsed() < TIMEOUT, "no new manifest: {list}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// `kiln_jobs_executed_total` by kind.
    fn executed(&self) -> std::collections::BTreeMap<String, f64> {
        let text = self.get("/metrics").text().unwrap();
        text.lines()
            .filter_map(|l| {
                let rest = l.strip_prefix("kiln_jobs_executed_total{kind=\"")?;
                let (kind, value) = rest.split_once("\"}")?;
                Some((kind.to_owned(), value.trim().parse().ok()?))
            })
            .collect()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A cut cylinder (one seam) with a material of colour `base`, lit by a sky; small bakes.
fn write_level(dir: &Path, base: [f32; 3], samples: u32) -> PathBuf {
    let mut b = GltfBuilder::default();
    b.materials.push(material("paint", base, [0.0; 3], true));
    let mut prim = scene::procedural::cut_cylinder(32, 8);
    prim.material = Some(0);
    let m = b.add_mesh("cylinder", prim);
    b.nodes.push(NodeSpec::mesh("cylinder", m).resolution(32));
    let path = dir.join("level.gltf");
    std::fs::write(&path, b.to_gltf_embedded()).unwrap();
    std::fs::write(
        dir.join("level.kiln.toml"),
        format!(
            "[sky]\nradiance = [0.8, 0.9, 1.0]\n[bake]\nsamples = {samples}\nbounces = 1\n\
             [compress]\nquality = \"very_fast\"\n"
        ),
    )
    .unwrap();
    path
}

/// Save, fetch, re-save, change a stitch setting, change a material: the manifest appears,
/// artifacts hash to their digests with 304 and 206, an identical save runs nothing, a stitch
/// setting reruns stitching but not the bake, and a material change reruns the bake.
#[test]
fn save_fetch_and_incremental_rebakes() {
    let dir = tempfile::tempdir().unwrap();
    let level = write_level(dir.path(), [0.7, 0.7, 0.7], 8);
    let d = Daemon::start(dir.path());
    let summary = d.wait_published(None);
    let id = summary["id"].as_str().unwrap().to_owned();
    let manifest = d.json(&format!("/v1/levels/{id}"));
    let page = &manifest["lightmaps"][0];
    assert_eq!(page["stats"]["stitch"]["scheduled"], true, "{page}");
    let digest = page["layers"]["ambient_bc6h"]["blake3"].as_str().unwrap();
    let bytes = d.get(&format!("/v1/cas/{digest}")).bytes().unwrap();
    assert_eq!(blake3::hash(&bytes).to_hex().as_str(), digest);
    let client = reqwest::blocking::Client::new();
    let url = format!("{}/v1/cas/{digest}", d.base);
    let not_modified = client
        .get(&url)
        .header("If-None-Match", format!("\"{digest}\""))
        .send()
        .unwrap();
    assert_eq!(not_modified.status(), 304);
    let partial = client
        .get(&url)
        .header("Range", "bytes=4-13")
        .send()
        .unwrap();
    assert_eq!(partial.status(), 206);
    assert_eq!(&partial.bytes().unwrap()[..], &bytes[4..14]);

    // What a texel holds at each stage, and whether a seam reads it: the texel at the cut
    // (atlas u = offset_u, the chart's u = 0) is in the seam's footprints.
    let lm = page["id"].as_str().unwrap();
    let so = &manifest["nodes_layout"][0]["scale_offset"];
    let (w, h) = (
        page["width"].as_f64().unwrap(),
        page["height"].as_f64().unwrap(),
    );
    let x = (so[2].as_f64().unwrap() * w).round() as u32;
    let y = ((so[3].as_f64().unwrap() + 0.25 * so[1].as_f64().unwrap()) * h) as u32;
    let texel = d.json(&format!("/v1/levels/{id}/texel?lightmap={lm}&x={x}&y={y}"));
    for stage in [
        "sh",
        "coverage",
        "ambient",
        "directional",
        "direction",
        "ambient_bc6h_exr",
    ] {
        assert!(texel["stages"][stage].is_object(), "{stage}: {texel}");
    }
    assert_eq!(texel["seam"]["member"], true, "{texel}");
    let far = d.json(&format!(
        "/v1/levels/{id}/texel?lightmap={lm}&x={}&y={y}",
        x + 8
    ));
    assert_eq!(far["seam"]["member"], false, "{far}");

    // The same bytes saved again: events are hints, the content did not change.
    let before = d.executed();
    assert!(
        before.get("bake").copied().unwrap_or(0.0) >= 1.0,
        "{before:?}"
    );
    std::fs::write(&level, std::fs::read(&level).unwrap()).unwrap();
    std::thread::sleep(Duration::from_secs(3));
    assert_eq!(d.executed(), before, "an identical save ran jobs");

    // Only a stitch setting: the bake is a cache hit, stitching reruns.
    let sidecar = dir.path().join("level.kiln.toml");
    let mut text = std::fs::read_to_string(&sidecar).unwrap();
    text.push_str("[stitch]\nstrength = 0.2\n");
    std::fs::write(&sidecar, text).unwrap();
    let after_stitch = d.wait_published(summary["manifest_digest"].as_str());
    let m = d.executed();
    assert_eq!(m.get("bake"), before.get("bake"), "{before:?} -> {m:?}");
    // Not even a tile: the scene artifact holds no stage section of the sidecar.
    assert_eq!(
        m.get("bake_tile"),
        before.get("bake_tile"),
        "{before:?} -> {m:?}"
    );
    assert_eq!(
        m.get("project"),
        before.get("project"),
        "{before:?} -> {m:?}"
    );
    assert!(
        m.get("stitch") > before.get("stitch"),
        "{before:?} -> {m:?}"
    );

    // A material: the bake's tiles rerun. (The outside of a convex cylinder sees only the
    // sky, so its light does not depend on its albedo: the tiles give the same bytes and the
    // merge is a cache hit, early cutoff through content addressing.)
    write_level(dir.path(), [0.2, 0.5, 0.9], 8);
    d.wait_published(after_stitch["manifest_digest"].as_str());
    let m2 = d.executed();
    assert!(m2.get("bake_tile") > m.get("bake_tile"), "{m:?} -> {m2:?}");
}

/// `kiln cache verify` of the project's cache exits 0 and reports it clean.
fn assert_cache_clean(project: &Path) {
    let verify = Command::new(env!("CARGO_BIN_EXE_kiln"))
        .args(["cache", "verify", "--cache"])
        .arg(project.join(".kiln").join("cache"))
        .output()
        .unwrap();
    let report: Value = serde_json::from_slice(&verify.stdout).unwrap();
    assert!(verify.status.success(), "{report}");
    assert_eq!(report["clean"], true, "{report}");
}

/// SIGKILL in the middle of a bake, restart: the cache verifies clean and the level completes.
#[test]
fn sigkill_during_a_bake_leaves_a_clean_cache() {
    let dir = tempfile::tempdir().unwrap();
    write_level(dir.path(), [0.7, 0.7, 0.7], 512);
    let d = Daemon::start(dir.path());
    wait_bake_running(&d);
    drop(d); // SIGKILL: `Child::kill` on Unix.

    assert_cache_clean(dir.path());

    // Lower the cost so the restarted bake finishes quickly.
    write_level(dir.path(), [0.7, 0.7, 0.7], 8);
    let d = Daemon::start(dir.path());
    d.wait_published(None);
}

/// [`write_level`] at 4096 samples per texel with no early stop: a bake of many seconds.
fn write_slow_level(dir: &Path) {
    write_level(dir, [0.7, 0.7, 0.7], 4096);
    let sidecar = dir.join("level.kiln.toml");
    let text = std::fs::read_to_string(&sidecar).unwrap();
    std::fs::write(
        &sidecar,
        text.replace("[bake]\n", "[bake]\nerror_target = 1e-9\n"),
    )
    .unwrap();
}

/// Polls `/v1/jobs` until a page's bake tile job runs (where the bake's time goes); returns its
/// key.
fn wait_bake_running(d: &Daemon) -> String {
    let start = Instant::now();
    loop {
        let jobs = d.json("/v1/jobs");
        let running = jobs["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|j| j["kind"] == "bake_tile" && j["state"] == "running")
            .map(|j| j["key"].as_str().unwrap().to_owned());
        if let Some(key) = running {
            return key;
        }
        assert!(start.elapsed() < TIMEOUT, "no bake started: {jobs}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Issue 17: `ln -s /etc/passwd p/leak.kiln.toml`. The sidecar is never read (links are not
/// followed by the daemon), so its first line cannot reach the unauthenticated level list, and
/// no absolute server path appears there either.
#[cfg(unix)]
#[test]
fn issue_17_a_symlinked_sidecar_is_never_read_or_served() {
    let outside = tempfile::tempdir().unwrap();
    let passwd = outside.path().join("passwd");
    std::fs::write(&passwd, "root:x:0:0:root:/root:/bin/bash\n").unwrap();
    let dir = tempfile::tempdir().unwrap();
    write_level(dir.path(), [0.7, 0.7, 0.7], 8);
    let sidecar = dir.path().join("level.kiln.toml");
    std::fs::remove_file(&sidecar).unwrap();
    std::os::unix::fs::symlink(&passwd, &sidecar).unwrap();
    let d = Daemon::start(dir.path());
    let start = Instant::now();
    let level = loop {
        let list = d.json("/v1/levels");
        if let Some(l) = list["levels"].get(0)
            && l["status"] == "failed"
        {
            break l.clone();
        }
        assert!(start.elapsed() < TIMEOUT, "level did not fail: {list}");
        std::thread::sleep(Duration::from_millis(50));
    };
    let error = level["error"].as_str().unwrap();
    assert!(error.contains("symbolic link"), "{error}");
    assert!(!error.contains("root:"), "{error}");
    let root = dir.path().canonicalize().unwrap();
    assert!(!error.contains(root.to_str().unwrap()), "{error}");
}

/// Issue 17: a newer save cancels the stale bake inside its texel loop (it used to run to the
/// end: the last preview came 24 s late), and the manifest names the scene relative to the
/// project, not by the server's absolute path.
#[test]
fn issue_17_a_newer_save_stops_the_stale_bake_mid_page() {
    let dir = tempfile::tempdir().unwrap();
    write_slow_level(dir.path());
    let d = Daemon::start(dir.path());
    let stale = wait_bake_running(&d);
    write_level(dir.path(), [0.2, 0.5, 0.9], 8);
    let level = d.wait_published(None);
    assert_eq!(level["path"], "level.gltf");
    let manifest = d.json("/v1/levels/level.gltf");
    assert_eq!(manifest["scene"], "level.gltf");
    let jobs = d.json("/v1/jobs");
    let job = jobs["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|j| j["key"] == stale.as_str())
        .unwrap_or_else(|| panic!("stale job {stale} missing: {jobs}"));
    assert_eq!(job["state"], "cancelled", "{job}");
    assert!(job["progress"].as_f64().unwrap() < 1.0, "{job}");
}

/// Issue 17: SIGTERM in the middle of a long bake: the daemon exits promptly (it took 19 s;
/// the bound here is loose for loaded CI machines, the note gives the measured time) and the
/// cache verifies clean.
#[cfg(unix)]
#[test]
fn issue_17_sigterm_during_a_bake_exits_promptly_with_a_clean_cache() {
    let dir = tempfile::tempdir().unwrap();
    write_slow_level(dir.path());
    let mut d = Daemon::start(dir.path());
    wait_bake_running(&d);
    let start = Instant::now();
    let status = Command::new("kill")
        .args(["-TERM", &d.child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    loop {
        if let Some(exit) = d.child.try_wait().unwrap() {
            assert!(exit.success(), "{exit:?}");
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "still running 10 s after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_cache_clean(dir.path());
}

/// Issue 17: `--allow-host` adds a name the `Host` header may carry (a studio's DNS name for
/// the build box); any other name is refused (DNS rebinding), localhost still works.
#[test]
fn issue_17_allow_host_names_the_hosts_the_daemon_answers() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start_with(dir.path(), &["--allow-host", "kiln.studio.lan"]);
    let client = reqwest::blocking::Client::new();
    let status = |host: &str| {
        client
            .get(format!("{}/healthz", d.base))
            .header("host", host)
            .send()
            .unwrap()
            .status()
            .as_u16()
    };
    assert_eq!(status("kiln.studio.lan"), 200);
    assert_eq!(status("kiln.studio.lan:7777"), 200);
    assert_eq!(status("attacker.example"), 403);
    assert_eq!(d.get("/healthz").status(), 200);
}

/// Issue 20: log lines carry no ANSI colour codes when stderr is not a terminal (a file, a CI
/// capture): here stderr is a pipe and the daemon's info lines must be plain text.
#[test]
fn logs_to_a_pipe_have_no_colour_codes() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_kiln"))
        .arg("serve")
        .arg(dir.path())
        .args(["--addr", "127.0.0.1:0"])
        .env("RUST_LOG", "info")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    assert!(line.starts_with("listening on"), "{line:?}");
    std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("kiln daemon listening"), "{stderr}");
    assert!(!stderr.contains('\u{1b}'), "{stderr:?}");
}

impl Daemon {
    /// Grade `id`'s summary once it is `ready` with a published digest other than `old`.
    fn wait_grade(&self, id: &str, old: Option<&str>) -> Value {
        self.wait_grade_until(id, |g| {
            assert_ne!(g["status"], "failed", "grade fit failed: {g}");
            g["status"] == "ready"
                && g["manifest_digest"].is_string()
                && g["manifest_digest"].as_str() != old
        })
    }

    /// Grade `id`'s summary once `done` holds for it.
    fn wait_grade_until(&self, id: &str, done: impl Fn(&Value) -> bool) -> Value {
        let start = Instant::now();
        loop {
            let list = self.json("/v1/grades");
            let found = list["grades"]
                .as_array()
                .into_iter()
                .flatten()
                .find(|g| g["id"] == id);
            if let Some(g) = found
                && done(g)
            {
                return g.clone();
            }
            assert!(start.elapsed() < TIMEOUT, "grade {id} not there: {list}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// A blob's bytes, checked against its digest.
    fn blob(&self, digest: &str) -> Vec<u8> {
        let bytes = self
            .get(&format!("/v1/cas/{digest}"))
            .bytes()
            .unwrap()
            .to_vec();
        assert_eq!(blake3::hash(&bytes).to_hex().as_str(), digest);
        bytes
    }
}

/// The grade of the daemon test: gamma 0.8 on every channel, then a hue rotation that cycles
/// the channels a third of the way (r' = 2/3 r + 1/3 g, and so on), at `n` lattice points,
/// unquantized.
fn gamma_cycle(n: usize) -> grade::Lut {
    let s = (n - 1) as f32;
    grade::Lut::from_fn(n, |r, g, b| {
        let u = [r, g, b].map(|i| (i as f32 / s).powf(0.8));
        [0, 1, 2].map(|c| (2.0 * u[c] + u[(c + 1) % 3]) / 3.0)
    })
    .unwrap()
}

/// Issue 19, the daemon's part: a project holding `looks/warm.grade.toml` (size 17, RGBA8, one
/// pair: a screenshot covering the colour cube on a 40-code grid, and its grade made through
/// the runtime model from the known LUT [`gamma_cycle`] at 17 points) is fitted and published
/// without a request. The `.cube` downloaded by digest parses and reproduces the graded image
/// to within one code on all but a thousandth of the pixels (the grade crate's test measures
/// none at 17 points for its grade), its mean error is the one the report gives, and every
/// entry (each is reached by pixels here) is within 2.25 codes of the known LUT (the fit's
/// continuous entries within 0.75, the polish moving a stored entry at most 1.5 further).
/// Editing the toml's size refits (a 9-point `.cube`); setting it back is the pipeline's cached
/// `grade` job (no fit runs, the same digest is published). Changing an image refits. A grade
/// naming an image outside the project and one naming a missing image are listed as failed
/// with the file and key in the message; the missing one is fitted once the image appears;
/// the daemon keeps serving throughout.
#[test]
fn issue_19_the_daemon_fits_and_serves_grade_files() {
    let dir = tempfile::tempdir().unwrap();
    let project = dir.path().join("project");
    for sub in ["looks", "shots"] {
        std::fs::create_dir_all(project.join(sub)).unwrap();
    }
    let n = 17;
    let source = grade::Rgb8Image::from_fn(400, 160, |x, y| {
        let i = (y * 400 + x) as usize;
        [i % 40, (i / 40) % 40, i / 1600].map(|k| grade::lattice_code(k, 40))
    });
    let known = gamma_cycle(n);
    let target = source.graded(&known);
    grade::write_png(project.join("shots/hall.png"), &source).unwrap();
    grade::write_png(project.join("shots/hall.graded.png"), &target).unwrap();
    // A real image beside the project: a grade naming it must not read it.
    grade::write_png(dir.path().join("outside.png"), &source).unwrap();
    let warm = project.join("looks/warm.grade.toml");
    let warm_toml = |size: usize| {
        format!(
            "size = {size}\nstorage = \"rgba8\"\n\n[[pair]]\nsource = \"../shots/hall.png\"\n\
             target = \"../shots/hall.graded.png\"\n"
        )
    };
    std::fs::write(&warm, warm_toml(17)).unwrap();
    std::fs::write(
        project.join("looks/escape.grade.toml"),
        "[[pair]]\nsource = \"../../outside.png\"\ntarget = \"../shots/hall.graded.png\"\n",
    )
    .unwrap();
    std::fs::write(
        project.join("missing.grade.toml"),
        "size = 9\n[[pair]]\nsource = \"shots/hall.png\"\ntarget = \"shots/later.png\"\n",
    )
    .unwrap();

    let d = Daemon::start(&project);
    let g = d.wait_grade("looks~warm.grade.toml", None);
    let first_digest = g["manifest_digest"].as_str().unwrap().to_owned();
    let published = &g["published"];
    assert_eq!(g["path"], "looks/warm.grade.toml");
    assert_eq!(published["size"], 17);
    assert_eq!(published["storage"], "rgba8");
    assert_eq!(published["pairs"][0]["source"], "shots/hall.png");
    assert_eq!(published["pairs"][0]["target"], "shots/hall.graded.png");
    for (name, file) in [
        ("cube", "warm.cube"),
        ("strip", "warm.png"),
        ("dds", "warm.dds"),
        ("ktx2", "warm.ktx2"),
        ("report", "warm.json"),
    ] {
        assert_eq!(published["files"][name]["file"], file, "{published}");
    }
    // The grade's own route serves the same manifest, tagged with its digest.
    let one = d.get("/v1/grades/looks~warm.grade.toml");
    assert_eq!(
        one.headers()["etag"].to_str().unwrap(),
        format!("\"{first_digest}\"")
    );
    assert_eq!(&one.json::<Value>().unwrap(), published);
    let stored: Value = serde_json::from_slice(&d.blob(&first_digest)).unwrap();
    assert_eq!(&stored, published);

    // The LUT against the analytic answer.
    let cube = d.blob(published["files"]["cube"]["blake3"].as_str().unwrap());
    let lut = grade::parse_cube(std::str::from_utf8(&cube).unwrap()).unwrap();
    assert_eq!(lut.size(), n);
    let error = grade::code_error(&lut, &source, &target);
    assert!(
        error.off_by_more_than_one < 1e-3 && error.max_codes <= 2,
        "{error:?}"
    );
    let reported = published["pairs"][0]["fit"]["mean_codes"].as_f64().unwrap();
    assert!(
        (error.mean_codes - reported).abs() < 1e-9,
        "{error:?} {reported}"
    );
    let worst = lut
        .entries()
        .iter()
        .zip(known.entries())
        .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs() * 255.0))
        .fold(0f32, f32::max);
    assert!(
        worst <= 2.25,
        "an entry is {worst} codes from the known LUT"
    );
    let report: Value =
        serde_json::from_slice(&d.blob(published["files"]["report"]["blake3"].as_str().unwrap()))
            .unwrap();
    assert_eq!(report["size"], 17);

    // Bad grade files: failed, with the file and the key, nothing read outside the project.
    let escape = d.wait_grade_until("looks~escape.grade.toml", |g| g["status"] == "failed");
    let message = escape["error"].as_str().unwrap();
    assert!(
        message.contains("looks/escape.grade.toml")
            && message.contains("pair[0].source = \"../../outside.png\"")
            && message.contains("outside the project"),
        "{message}"
    );
    assert!(!message.contains(dir.path().to_str().unwrap()), "{message}");
    assert!(escape["published"].is_null());
    let missing = d.wait_grade_until("missing.grade.toml", |g| g["status"] == "failed");
    let message = missing["error"].as_str().unwrap();
    assert!(
        message.contains("missing.grade.toml")
            && message.contains("pair[0].target = \"shots/later.png\""),
        "{message}"
    );
    assert_eq!(
        d.get("/v1/grades/looks~escape.grade.toml")
            .status()
            .as_u16(),
        404
    );

    // Editing the toml refits; going back is the cached `grade` job.
    let fits = |d: &Daemon| d.executed().get("grade").copied().unwrap_or(0.0);
    let fits_before = fits(&d);
    std::fs::write(&warm, warm_toml(9)).unwrap();
    let g9 = d.wait_grade("looks~warm.grade.toml", Some(&first_digest));
    assert_eq!(g9["published"]["size"], 9);
    let cube9 = d.blob(g9["published"]["files"]["cube"]["blake3"].as_str().unwrap());
    assert_eq!(
        grade::parse_cube(std::str::from_utf8(&cube9).unwrap())
            .unwrap()
            .size(),
        9
    );
    assert_eq!(fits(&d), fits_before + 1.0);
    std::fs::write(&warm, warm_toml(17)).unwrap();
    let back = d.wait_grade("looks~warm.grade.toml", g9["manifest_digest"].as_str());
    assert_eq!(back["manifest_digest"], first_digest.as_str());
    assert_eq!(
        fits(&d),
        fits_before + 1.0,
        "the 17-point fit was not cached"
    );

    // An image is a dependency: regrading the target refits.
    let identity = source.clone();
    grade::write_png(project.join("shots/hall.graded.png"), &identity).unwrap();
    let regraded = d.wait_grade("looks~warm.grade.toml", Some(&first_digest));
    let lut = grade::parse_cube(
        std::str::from_utf8(
            &d.blob(
                regraded["published"]["files"]["cube"]["blake3"]
                    .as_str()
                    .unwrap(),
            ),
        )
        .unwrap(),
    )
    .unwrap();
    let error = grade::code_error(&lut, &source, &identity);
    assert!(error.off_by_more_than_one < 1e-3, "{error:?}");

    // The missing image appears: that grade is fitted.
    grade::write_png(project.join("shots/later.png"), &target).unwrap();
    let fixed = d.wait_grade_until("missing.grade.toml", |g| {
        g["inputs_digest"] != missing["inputs_digest"]
            && g["status"] != "queued"
            && g["status"] != "baking"
    });
    assert_eq!(fixed["status"], "ready", "{fixed}");
    assert_eq!(fixed["published"]["size"], 9);
    assert!(fixed.get("error").is_none_or(Value::is_null), "{fixed}");
    assert_eq!(d.get("/healthz").status(), 200);

    // A restart serves the published grades at once, from `.kiln/grades/`, and fits nothing:
    // their inputs are unchanged (the failed one is checked again and fails again).
    let before = d.json("/v1/grades");
    drop(d);
    let d = Daemon::start(&project);
    let digest_of = |list: &Value, id: &str| {
        list["grades"]
            .as_array()
            .into_iter()
            .flatten()
            .find(|g| g["id"] == id)
            .map(|g| g["manifest_digest"].clone())
    };
    let after = d.json("/v1/grades");
    for id in ["looks~warm.grade.toml", "missing.grade.toml"] {
        assert_eq!(
            digest_of(&after, id),
            digest_of(&before, id),
            "{id}: {after}"
        );
    }
    d.wait_grade_until("looks~escape.grade.toml", |g| g["status"] == "failed");
    std::thread::sleep(Duration::from_millis(500));
    let after = d.json("/v1/grades");
    for id in ["looks~warm.grade.toml", "missing.grade.toml"] {
        assert_eq!(
            digest_of(&after, id),
            digest_of(&before, id),
            "{id}: {after}"
        );
    }
    assert_eq!(d.executed().get("grade_file"), None, "a grade was refitted");
}
