//! Issue 15, the build farm, end to end with real processes: a `nats-server` with JetStream
//! (installed by `support/nats.rs`), a `kiln serve` daemon as the CAS, `kiln worker`s and `kiln
//! bake --farm`.

#[path = "support/nats.rs"]
mod nats;

use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nats::NatsServer;

const TIMEOUT: Duration = Duration::from_secs(240);

fn kiln() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kiln"))
}

/// A child process whose stdout and stderr lines are collected; killed on drop.
struct Proc {
    child: Child,
    lines: Arc<Mutex<Vec<String>>>,
    errors: Arc<Mutex<Vec<String>>>,
}

/// Collects the lines of `r` into a shared list.
fn collect(r: impl std::io::Read + Send + 'static) -> Arc<Mutex<Vec<String>>> {
    let lines = Arc::new(Mutex::new(Vec::new()));
    let l = lines.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(r).lines().map_while(Result::ok) {
            l.lock().unwrap().push(line);
        }
    });
    lines
}

impl Proc {
    fn spawn(cmd: &mut Command) -> Proc {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let lines = collect(child.stdout.take().unwrap());
        let errors = collect(child.stderr.take().unwrap());
        Proc {
            child,
            lines,
            errors,
        }
    }

    fn lines(&self) -> Vec<String> {
        self.lines.lock().unwrap().clone()
    }

    /// Waits for a line starting with `prefix`; returns it.
    fn wait_line(&self, prefix: &str) -> String {
        let start = Instant::now();
        loop {
            if let Some(l) = self.lines().into_iter().find(|l| l.starts_with(prefix)) {
                return l;
            }
            assert!(
                start.elapsed() < TIMEOUT,
                "no line {prefix:?}: {:?}\nstderr: {:?}",
                self.lines(),
                self.errors.lock().unwrap()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A daemon over an empty project: the farm's CAS. Its base URL.
fn daemon(project: &Path) -> (Proc, String) {
    std::fs::create_dir_all(project).unwrap();
    serve(project, &[])
}

/// `kiln serve PROJECT` on a free loopback port at one thread with `args`; its base URL.
fn serve(project: &Path, args: &[&str]) -> (Proc, String) {
    let d = Proc::spawn(
        kiln()
            .arg("serve")
            .arg(project)
            .args(["--addr", "127.0.0.1:0", "--threads", "1"])
            .args(args),
    );
    let line = d.wait_line("listening on ");
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap()
        .to_owned();
    (d, format!("http://{addr}"))
}

fn worker(nats: &str, cas: &str, name: &str, args: &[&str]) -> Proc {
    let w = Proc::spawn(
        kiln()
            .args(["worker", "--nats", nats, "--cas", cas, "--threads", "1"])
            .args(["--name", name])
            .args(args),
    );
    w.wait_line("worker ");
    w
}

/// The example Cornell box, its bake cut into many small tiles.
fn level(dir: &Path, samples: u32) -> PathBuf {
    kiln::example::write_project(dir).unwrap();
    std::fs::write(
        dir.join("cornell.kiln.toml"),
        format!(
            "[layout]\npage_size = 128\n[bake]\nsamples = {samples}\nbounces = 1\n\
             tile_texels = 512\n[sky]\nradiance = [0.1, 0.1, 0.1]\n"
        ),
    )
    .unwrap();
    dir.join("cornell.gltf")
}

fn bake(scene: &Path, out: &Path, cache: &Path, farm: Option<(&str, &str)>, extra: &[&str]) {
    let mut cmd = kiln();
    cmd.arg("bake")
        .arg(scene)
        .arg("-o")
        .arg(out)
        .arg("--cache")
        .arg(cache)
        .args(["--threads", "1"]);
    if let Some((nats, cas)) = farm {
        cmd.args(["--farm", nats, "--cas", cas]);
    }
    let run = cmd.args(extra).output().unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// The manifest without its timings (`timings`, and every `*_seconds` stat: `bake_seconds`,
/// `project_seconds`, `encode_seconds`, which differ between any two bakes) and without the
/// level's path (each bake reads its own copy).
fn manifest(out: &Path) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|k, _| k != "timings" && !k.ends_with("seconds"));
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert!(m["timings"].is_object());
    strip(&mut m);
    m
}

/// The JSON pointers where `a` and `b` differ.
fn differences(a: &serde_json::Value, b: &serde_json::Value, at: &str, out: &mut Vec<String>) {
    match (a, b) {
        (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
            for k in x.keys().chain(y.keys()) {
                let (p, q) = (&x.get(k), &y.get(k));
                match (p, q) {
                    (Some(p), Some(q)) => differences(p, q, &format!("{at}/{k}"), out),
                    _ => out.push(format!("{at}/{k}: {p:?} against {q:?}")),
                }
            }
        }
        (serde_json::Value::Array(x), serde_json::Value::Array(y)) if x.len() == y.len() => {
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                differences(p, q, &format!("{at}/{i}"), out);
            }
        }
        _ if a != b => out.push(format!("{at}: {a} against {b}")),
        _ => {}
    }
}

/// Asserts that the manifests in `a` and `b` agree but for timings.
fn same_manifest(a: &Path, b: &Path) {
    let mut d = Vec::new();
    differences(&manifest(a), &manifest(b), "", &mut d);
    d.dedup();
    assert!(d.is_empty(), "the manifests differ at:\n{}", d.join("\n"));
}

/// Every file under `dir` (relative path, bytes), sorted.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n != "manifest.json") {
                v.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    v.sort();
    v
}

fn done_lines(w: &Proc) -> Vec<String> {
    w.lines()
        .into_iter()
        .filter(|l| l.starts_with("done "))
        .collect()
}

/// A level baked by 2 workers gives the same manifest (but for timings) and the same layer
/// bytes as `kiln bake` locally; both workers ran jobs and each farm job ran once; a second farm
/// bake of the same level is answered by the coordinator's store and publishes nothing.
#[test]
fn two_workers_bake_a_level_bit_identical_to_a_local_bake() {
    let dir = tempfile::tempdir().unwrap();
    let scene = level(&dir.path().join("level"), 16);
    let local = dir.path().join("local");
    bake(&scene, &local, &dir.path().join("cache-local"), None, &[]);

    let server = NatsServer::start();
    let (_daemon, cas) = daemon(&dir.path().join("cas"));
    let w1 = worker(&server.url, &cas, "w1", &[]);
    let w2 = worker(&server.url, &cas, "w2", &[]);
    let farm = dir.path().join("farm");
    let cache = dir.path().join("cache-farm");
    bake(&scene, &farm, &cache, Some((&server.url, &cas)), &[]);
    same_manifest(&local, &farm);
    let (a, b) = (files(&local), files(&farm));
    assert!(
        a.len() >= 6,
        "{:?}",
        a.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((p, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{} differs", p.display());
    }
    let (d1, d2) = (done_lines(&w1), done_lines(&w2));
    assert!(!d1.is_empty() && !d2.is_empty(), "w1 {d1:?}\nw2 {d2:?}");
    let mut keys: Vec<&str> = d1
        .iter()
        .chain(&d2)
        .map(|l| l.split(' ').nth(2).unwrap())
        .collect();
    let n = keys.len();
    keys.sort_unstable();
    keys.dedup();
    assert_eq!(keys.len(), n, "a job ran twice");
    assert!(
        d1.iter()
            .chain(&d2)
            .any(|l| l.starts_with("done bake_tile ")),
        "{d1:?}"
    );

    // Again: the coordinator's store answers every job; nothing reaches the workers.
    bake(
        &scene,
        &dir.path().join("farm2"),
        &cache,
        Some((&server.url, &cas)),
        &[],
    );
    // Same layers; every page's bake now comes from the cache (`bake_reused`).
    assert!(files(&local) == files(&dir.path().join("farm2")));
    let again = manifest(&dir.path().join("farm2"));
    assert!(
        again["lightmaps"]
            .as_array()
            .unwrap()
            .iter()
            .all(|l| l["stats"]["bake_reused"] == true),
        "{again}"
    );
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(done_lines(&w1).len() + done_lines(&w2).len(), n);
}

/// A job that always fails (its description is not in the CAS) ends after `max_deliver`
/// deliveries with its error recorded; publishing it twice under its key queues it once.
#[test]
fn a_failing_job_ends_after_max_deliver_and_a_duplicate_publish_is_dropped() {
    let server = NatsServer::start();
    let dir = tempfile::tempdir().unwrap();
    let (_daemon, cas) = daemon(&dir.path().join("cas"));
    let opts = kiln::farm::FarmOptions {
        nats: server.url.clone(),
        nats_creds: None,
        cas: cas.clone(),
        token_file: None,
        queue: kiln::farm::QueueSettings {
            ack_wait: Duration::from_secs(2),
            max_deliver: 3,
            ..Default::default()
        },
    };
    let missing = cas::Digest::of(b"a description nobody stored");
    let key = cas::Digest::of(b"some job").to_hex();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let queue = rt
        .block_on(kiln::farm::Queue::connect(&opts, "test"))
        .unwrap();
    rt.block_on(queue.consumer(&opts.queue)).unwrap();
    let message = serde_json::to_vec(&kiln::farm::JobMessage {
        key: key.clone(),
        kind: "bake_tile".into(),
        label: "test".into(),
        description: missing,
    })
    .unwrap();
    let publish = || {
        rt.block_on(async {
            queue
                .js
                .send_publish(
                    kiln::farm::subject("bake_tile"),
                    async_nats::jetstream::message::PublishMessage::build()
                        .payload(message.clone().into())
                        .message_id(&key),
                )
                .await
                .unwrap()
                .await
                .unwrap()
        })
    };
    assert!(!publish().duplicate);
    assert!(publish().duplicate, "the server kept a second copy");

    let w = worker(
        &server.url,
        &cas,
        "w1",
        &["--ack-wait", "2", "--max-deliver", "3"],
    );
    let start = Instant::now();
    let c = loop {
        if let Some(c) = rt.block_on(queue.completion(&key)).unwrap()
            && c.status == kiln::farm::CompletionStatus::Failed
        {
            break c;
        }
        assert!(
            start.elapsed() < TIMEOUT,
            "no final failure: {:?}",
            w.lines()
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(c.attempt, 3);
    let error = c.error.unwrap();
    assert!(error.contains(&missing.to_hex()), "{error}");
    // No further delivery: the job left the queue.
    std::thread::sleep(Duration::from_secs(3));
    let starts = w.lines().iter().filter(|l| l.starts_with("start ")).count();
    assert_eq!(starts, 3, "{:?}", w.lines());
    let info = rt
        .block_on(async { queue.stream.get_info().await })
        .unwrap();
    assert_eq!(info.state.messages, 0);
}

/// A worker killed (SIGKILL) while it bakes a tile: the tile is redelivered after `ack_wait`,
/// done once by the other worker, and the level's output matches a local bake; the
/// coordinator's cache verifies clean.
#[test]
fn a_killed_workers_tile_is_redelivered_and_the_bake_completes() {
    let dir = tempfile::tempdir().unwrap();
    let scene = level(&dir.path().join("level"), 64);
    let local = dir.path().join("local");
    bake(&scene, &local, &dir.path().join("cache-local"), None, &[]);

    let server = NatsServer::start();
    let (_daemon, cas) = daemon(&dir.path().join("cas"));
    let settings = ["--ack-wait", "2"];
    let mut victim = worker(&server.url, &cas, "victim", &settings);
    let farm = dir.path().join("farm");
    let cache = dir.path().join("cache-farm");
    let (nats, cas2) = (server.url.clone(), cas.clone());
    let (scene2, farm2, cache2) = (scene.clone(), farm.clone(), cache.clone());
    let baking = std::thread::spawn(move || {
        bake(&scene2, &farm2, &cache2, Some((&nats, &cas2)), &settings);
    });
    let line = victim.wait_line("start bake_tile ");
    let key = line.split(' ').nth(2).unwrap().to_owned();
    victim.child.kill().unwrap();
    victim.child.wait().unwrap();
    let survivor = worker(&server.url, &cas, "survivor", &settings);
    baking.join().unwrap();
    same_manifest(&local, &farm);
    let done: Vec<String> = done_lines(&survivor)
        .into_iter()
        .filter(|l| l.contains(&key))
        .collect();
    assert_eq!(done.len(), 1, "{:?}", survivor.lines());
    assert!(
        !victim
            .lines()
            .iter()
            .any(|l| l.starts_with("done ") && l.contains(&key)),
        "{:?}",
        victim.lines()
    );
    let store = cas::Store::open(&cache).unwrap();
    let k: cas::Digest = key.parse().unwrap();
    assert!(store.get_action(&k).unwrap().is_some());
    verify_clean(&cache);
}

/// Asserts that `kiln cache verify` finds the store at `cache` clean.
fn verify_clean(cache: &Path) {
    let verify = kiln()
        .args(["cache", "verify", "--cache"])
        .arg(cache)
        .output()
        .unwrap();
    assert!(
        verify.status.success(),
        "{}",
        String::from_utf8_lossy(&verify.stdout)
    );
}

/// A daemon baking on the farm (`kiln serve --farm`), its base URL.
fn farm_daemon(project: &Path, nats: &str, args: &[&str]) -> (Proc, String) {
    serve(project, &[&["--farm", nats], args].concat())
}

fn get_json(url: &str) -> serde_json::Value {
    reqwest::blocking::get(url).unwrap().json().unwrap()
}

/// The level's summary once it is ready at final quality.
fn wait_final(base: &str, daemon: &Proc) -> serde_json::Value {
    let start = Instant::now();
    loop {
        let list = get_json(&format!("{base}/v1/levels"));
        let summary = &list["levels"][0];
        assert_ne!(summary["status"], "failed", "{summary}");
        if summary["status"] == "ready" && summary["quality"] == "final" {
            return summary.clone();
        }
        assert!(
            start.elapsed() < TIMEOUT,
            "not final: {list}\n{:?}",
            daemon.errors.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The layers (name to BLAKE3) of a manifest's pages.
fn layers(manifest: &serde_json::Value) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = manifest["lightmaps"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|l| {
            let id = l["id"].as_str().unwrap().to_owned();
            l["layers"]
                .as_object()
                .unwrap()
                .iter()
                .map(move |(name, f)| {
                    (
                        format!("{id}/{name}"),
                        f["blake3"].as_str().unwrap().to_owned(),
                    )
                })
                .collect::<Vec<_>>()
        })
        .collect();
    v.sort();
    v
}

/// `kiln serve --farm` with a worker in its own process and one inside the daemon
/// (`--local-workers 1`): the level is published at final with the layers of a local `kiln
/// bake --preset final`; both workers ran jobs; `/v1/jobs`, the events and `/metrics` name them.
#[test]
fn the_daemon_bakes_on_the_farm_with_local_and_remote_workers() {
    let dir = tempfile::tempdir().unwrap();
    let scene = level(&dir.path().join("level"), 16);
    let local = dir.path().join("local");
    bake(
        &scene,
        &local,
        &dir.path().join("cache-local"),
        None,
        &["--preset", "final"],
    );
    let local_manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(local.join("manifest.json")).unwrap()).unwrap();

    let server = NatsServer::start();
    let project = dir.path().join("project");
    level(&project, 16);
    let (daemon, base) = farm_daemon(&project, &server.url, &["--local-workers", "1"]);
    let remote = worker(&server.url, &base, "remote", &[]);
    wait_final(&base, &daemon);
    let published = get_json(&format!("{base}/v1/levels/cornell.gltf"));
    assert_eq!(layers(&published), layers(&local_manifest));

    let jobs = get_json(&format!("{base}/v1/jobs"));
    let workers: std::collections::BTreeSet<String> = jobs["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|j| j["worker"].as_str().map(str::to_owned))
        .collect();
    assert!(
        workers.contains("remote") && workers.iter().any(|w| w.ends_with("-local0")),
        "{workers:?}"
    );
    assert!(!done_lines(&remote).is_empty(), "{:?}", remote.lines());
    let metrics = reqwest::blocking::get(format!("{base}/metrics"))
        .unwrap()
        .text()
        .unwrap();
    assert!(
        metrics.contains("kiln_farm_worker_jobs_total{worker=\"remote\"}")
            && metrics.contains("# TYPE kiln_farm_queue_jobs gauge")
            && metrics.contains("kiln_farm_idle_workers 2"),
        "{metrics}"
    );
    // The events replayed from the start: a job's assignment names its worker.
    let events = sse_backlog(&base);
    assert!(
        events.contains("event: job_assigned") && events.contains("\"worker\":\"remote\""),
        "{events}"
    );
}

/// The event stream's retained events (`Last-Event-ID: 0`), read for a second.
fn sse_backlog(base: &str) -> String {
    use std::io::{Read as _, Write as _};
    let addr = base.strip_prefix("http://").unwrap();
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(
        s,
        "GET /v1/events HTTP/1.1\r\nHost: {addr}\r\nLast-Event-ID: 0\r\nAccept: text/event-stream\r\n\r\n"
    )
    .unwrap();
    s.set_read_timeout(Some(Duration::from_secs(1))).unwrap();
    let mut out = Vec::new();
    let mut buf = [0u8; 65536];
    while let Ok(n) = s.read(&mut buf) {
        if n == 0 {
            break;
        }
        out.extend_from_slice(&buf[..n]);
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// A save that supersedes a farm bake withdraws the stale generation's queued jobs: with no
/// worker up, the first bake's jobs wait in the queue; after the sidecar changes (a new layout,
/// so every later job has a new key), a worker runs only the new generation's jobs, and the
/// level publishes with the new settings.
#[test]
fn a_superseded_farm_bake_withdraws_its_queued_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let server = NatsServer::start();
    let project = dir.path().join("project");
    level(&project, 16);
    let (daemon, base) = farm_daemon(&project, &server.url, &[]);
    let jobs = |state: &str| -> std::collections::BTreeSet<String> {
        get_json(&format!("{base}/v1/jobs"))["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|j| j["kind"] != "level" && j["state"] == state)
            .map(|j| j["key"].as_str().unwrap().to_owned())
            .collect()
    };
    let start = Instant::now();
    // Published to the farm, nobody to run them: they stay running.
    let old = loop {
        let t = jobs("running");
        if !t.is_empty() {
            break t;
        }
        assert!(
            start.elapsed() < TIMEOUT,
            "{:?}",
            daemon.errors.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    std::fs::write(
        project.join("cornell.kiln.toml"),
        "[layout]\npage_size = 256\n[bake]\nsamples = 8\nbounces = 1\ntile_texels = 512\n\
         [sky]\nradiance = [0.1, 0.1, 0.1]\n",
    )
    .unwrap();
    let start = Instant::now();
    while !old.iter().all(|k| jobs("cancelled").contains(k)) {
        assert!(start.elapsed() < TIMEOUT, "the old jobs were not cancelled");
        std::thread::sleep(Duration::from_millis(100));
    }
    let w = worker(&server.url, &base, "late", &[]);
    wait_final(&base, &daemon);
    let ran: std::collections::BTreeSet<String> = w
        .lines()
        .iter()
        .filter(|l| l.starts_with("start "))
        .map(|l| l.split(' ').nth(2).unwrap().to_owned())
        .collect();
    let stale: Vec<&String> = old.intersection(&ran).collect();
    assert!(
        stale.is_empty(),
        "stale jobs ran: {stale:?}\n{:?}",
        w.lines()
    );
    assert!(ran.len() >= 2, "{:?}", w.lines());
    let published = get_json(&format!("{base}/v1/levels/cornell.gltf"));
    let most = published["lightmaps"][0]["stats"]["samples_max"].as_f64();
    assert!(most.is_some_and(|n| n <= 8.0), "{published}");
}

/// Copies the blobs of store `from` (not its action records) to a new store `to`, every blob
/// file with a byte flipped in its middle: a worker's disk gone bad.
fn corrupt_copy(from: &Path, to: &Path) -> usize {
    let mut n = 0;
    let mut stack = vec![from.join("objects")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(from).unwrap();
            if p.is_dir() {
                std::fs::create_dir_all(to.join(rel)).unwrap();
                stack.push(p);
            } else {
                let mut bytes = std::fs::read(&p).unwrap();
                // Past the 24-byte header, in the zstd frame.
                let mid = 24 + (bytes.len() - 24) / 2;
                bytes[mid] ^= 0x5a;
                std::fs::write(to.join(rel), bytes).unwrap();
                n += 1;
            }
        }
    }
    n
}

/// A worker whose own copies of the inputs are corrupt refuses them (its job fails, naming the
/// blob) and never stores a bad output; the job completes on another worker, the bake matches
/// a local one and the daemon's CAS verifies clean.
#[test]
fn a_worker_with_corrupt_inputs_refuses_them_and_the_job_completes_elsewhere() {
    let dir = tempfile::tempdir().unwrap();
    let scene = level(&dir.path().join("level"), 16);
    let local = dir.path().join("local");
    let local_cache = dir.path().join("cache-local");
    bake(&scene, &local, &local_cache, None, &[]);
    let bad_cache = dir.path().join("cache-bad");
    cas::Store::open(&bad_cache).unwrap();
    assert!(corrupt_copy(&local_cache, &bad_cache) > 10);

    let server = NatsServer::start();
    let cas_project = dir.path().join("cas");
    let (_daemon, cas) = daemon(&cas_project);
    let bad_cache_arg = bad_cache.to_str().unwrap();
    let bad = worker(
        &server.url,
        &cas,
        "bad",
        &["--cache", bad_cache_arg, "--max-jobs", "1"],
    );
    let farm = dir.path().join("farm");
    let (nats, cas2, scene2, farm2) =
        (server.url.clone(), cas.clone(), scene.clone(), farm.clone());
    let cache = dir.path().join("cache-farm");
    let cache2 = cache.clone();
    let baking =
        std::thread::spawn(move || bake(&scene2, &farm2, &cache2, Some((&nats, &cas2)), &[]));
    let failed = bad.wait_line("failed ");
    let key = failed.split(' ').nth(2).unwrap().to_owned();
    let good = worker(&server.url, &cas, "good", &[]);
    baking.join().unwrap();
    same_manifest(&local, &farm);
    assert!(
        done_lines(&good).iter().any(|l| l.contains(&key)),
        "{:?}",
        good.lines()
    );
    assert!(done_lines(&bad).is_empty(), "{:?}", bad.lines());
    let errors = bad.errors.lock().unwrap().join("\n");
    assert!(errors.contains("corrupt"), "{errors}");
    verify_clean(&cas_project.join(".kiln/cache"));
    verify_clean(&cache);
}

/// The NATS server killed in the middle of a farm bake and started again 3 s later (same port,
/// same store): the bake completes once it is back, with a local bake's output. (While it is
/// down the worker's reports and the coordinator's publishes fail and are retried, and the
/// results watch may end.)
#[test]
fn a_farm_bake_survives_a_nats_server_restart() {
    let dir = tempfile::tempdir().unwrap();
    let scene = level(&dir.path().join("level"), 64);
    let local = dir.path().join("local");
    bake(&scene, &local, &dir.path().join("cache-local"), None, &[]);

    let mut server = NatsServer::start();
    let (_daemon, cas) = daemon(&dir.path().join("cas"));
    let w = worker(&server.url, &cas, "w1", &[]);
    let farm = dir.path().join("farm");
    let (nats, cas2, scene2, farm2) =
        (server.url.clone(), cas.clone(), scene.clone(), farm.clone());
    let cache = dir.path().join("cache-farm");
    let baking =
        std::thread::spawn(move || bake(&scene2, &farm2, &cache, Some((&nats, &cas2)), &[]));
    w.wait_line("done bake_tile ");
    server.restart_after(Duration::from_secs(3));
    let before = done_lines(&w).len();
    baking.join().unwrap();
    same_manifest(&local, &farm);
    assert!(done_lines(&w).len() > before, "{:?}", w.lines());
}

/// The batch build on the farm: two levels in one `kiln bake --farm`, each into `OUT/<stem>/`
/// with the bytes of its own local bake, and one summary of the farm's work.
#[test]
fn a_batch_of_levels_bakes_on_the_farm_like_each_level_locally() {
    let dir = tempfile::tempdir().unwrap();
    let first = level(&dir.path().join("one"), 16);
    let second_dir = dir.path().join("two");
    let cornell = level(&second_dir, 8);
    let second = second_dir.join("hall.gltf");
    std::fs::rename(&cornell, &second).unwrap();
    std::fs::rename(
        second_dir.join("cornell.kiln.toml"),
        second_dir.join("hall.kiln.toml"),
    )
    .unwrap();
    let locals = [dir.path().join("local-one"), dir.path().join("local-two")];
    bake(&first, &locals[0], &dir.path().join("c1"), None, &[]);
    bake(&second, &locals[1], &dir.path().join("c2"), None, &[]);

    let server = NatsServer::start();
    let (_daemon, cas) = daemon(&dir.path().join("cas"));
    let _w1 = worker(&server.url, &cas, "w1", &[]);
    let _w2 = worker(&server.url, &cas, "w2", &[]);
    let out = dir.path().join("nightly");
    let run = kiln()
        .arg("bake")
        .arg(&first)
        .arg(&second)
        .arg("-o")
        .arg(&out)
        .args(["--threads", "1", "--farm", &server.url, "--cas", &cas])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("farm: ") && stderr.contains("worker w"),
        "{stderr}"
    );
    for (local, stem) in locals.iter().zip(["cornell", "hall"]) {
        let farm = out.join(stem);
        same_manifest(local, &farm);
        assert!(files(local) == files(&farm), "{stem} differs");
    }
}
