//! The HTTP edge under hostile clients (issue 17): web pages, too many or too slow connections,
//! expensive requests in bulk, odd authorization headers, long ids, a second daemon and racing
//! uploads. Each test fails on the daemon before issue 17.

mod common;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use common::{TOKEN, TestBaker, wait_for};
use daemon::{BakeContext, BakeError, Baker, Config, Quality};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

const LEVEL: &[u8] = br#"{"asset": {"version": "2.0"}}"#;

/// The test baker, with texel queries that take `delay` and count how many run at once.
#[derive(Default)]
struct SlowTexel {
    inner: TestBaker,
    delay: Duration,
    running: AtomicUsize,
    most: AtomicUsize,
}

impl Baker for SlowTexel {
    fn dependencies(&self, level: &Path) -> Result<Vec<PathBuf>, BakeError> {
        self.inner.dependencies(level)
    }

    fn bake(
        &self,
        level: &Path,
        quality: Quality,
        store: &cas::Store,
        ctx: &BakeContext,
    ) -> Result<proto::Manifest, BakeError> {
        self.inner.bake(level, quality, store, ctx)
    }

    fn texel(
        &self,
        level: &Path,
        manifest: &proto::Manifest,
        store: &cas::Store,
        lightmap: &str,
        x: u32,
        y: u32,
    ) -> Result<serde_json::Value, BakeError> {
        let now = self.running.fetch_add(1, Ordering::SeqCst) + 1;
        self.most.fetch_max(now, Ordering::SeqCst);
        std::thread::sleep(self.delay);
        self.running.fetch_sub(1, Ordering::SeqCst);
        self.inner.texel(level, manifest, store, lightmap, x, y)
    }
}

/// A daemon over a temporary project, reached by `reqwest` and by raw sockets.
struct Daemon {
    project: tempfile::TempDir,
    server: daemon::RunningServer,
    client: reqwest::Client,
}

impl Daemon {
    async fn start(baker: Arc<dyn Baker>, tweak: impl FnOnce(&mut Config)) -> Self {
        let project = tempfile::tempdir().unwrap();
        let mut config = common::config(project.path());
        tweak(&mut config);
        let server = daemon::start(config, baker).await.unwrap();
        Self {
            project,
            server,
            client: reqwest::Client::new(),
        }
    }

    fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.server.local_addr())
    }

    fn port(&self) -> u16 {
        self.server.local_addr().port()
    }

    /// Writes `room.gltf` and waits for its final manifest.
    async fn publish_room(&self) {
        let tmp = self.project.path().join(".create.tmp");
        std::fs::write(&tmp, LEVEL).unwrap();
        std::fs::rename(tmp, self.project.path().join("room.gltf")).unwrap();
        wait_for("the final manifest", || async {
            let r = self
                .client
                .get(self.url("/v1/levels/room.gltf"))
                .send()
                .await;
            r.ok()
                .filter(|r| r.status() == 200 && r.headers()["x-kiln-quality"] == "final")
                .map(|_| ())
        })
        .await;
    }

    /// Sends `request` as is on a new connection and reads until the server closes it;
    /// returns the status code (0 when the server closed without answering) and the body.
    async fn raw(&self, request: &str) -> (u16, String) {
        let mut tcp = TcpStream::connect(self.server.local_addr()).await.unwrap();
        // A server that refuses the connection may reset it before the request is written.
        let _ = tcp.write_all(request.as_bytes()).await;
        let mut bytes = Vec::new();
        tokio::time::timeout(Duration::from_secs(5), tcp.read_to_end(&mut bytes))
            .await
            .expect("the server neither answered nor closed within 5 s")
            .ok();
        parse_response(&bytes)
    }

    async fn stop(self) {
        self.server.shutdown().await.unwrap();
    }
}

/// `(status, body)` of a raw HTTP/1.1 response; `(0, "")` for none.
fn parse_response(bytes: &[u8]) -> (u16, String) {
    let text = String::from_utf8_lossy(bytes);
    let status = text
        .strip_prefix("HTTP/1.1 ")
        .and_then(|t| t.get(..3))
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let body = text
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_string())
        .unwrap_or_default();
    (status, body)
}

fn code(body: &str) -> String {
    let v: serde_json::Value = serde_json::from_str(body).unwrap_or_default();
    v["error"]["code"].as_str().unwrap_or_default().to_string()
}

fn blake3_hex(bytes: &[u8]) -> String {
    blake3::hash(bytes).to_hex().to_string()
}

/// DNS rebinding: a page whose domain now points at 127.0.0.1 sends its own name as `Host`.
/// Only the daemon's own names pass: loopback names with the bound port, the bound address,
/// and the configured extra names.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_host_header_must_name_this_daemon() {
    let d = Daemon::start(Arc::new(SlowTexel::default()), |c| {
        c.allowed_hosts = vec!["kiln.lan".into(), "proxy.lan:8443".into()];
    })
    .await;
    let port = d.port();
    let get = |host: String| {
        let d = &d;
        async move {
            d.raw(&format!(
                "GET /v1/levels HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
            ))
            .await
        }
    };
    for host in [
        format!("attacker.example:{port}"),
        format!("localhost:{}", port.wrapping_add(1)),
        "localhost".to_string(),
        format!("127.0.0.1.attacker.example:{port}"),
        "proxy.lan:9999".to_string(),
    ] {
        let (status, body) = get(host.clone()).await;
        assert_eq!(status, 403, "Host {host}: {body}");
        assert_eq!(code(&body), "host_not_allowed", "{host}");
    }
    for host in [
        format!("localhost:{port}"),
        format!("LocalHost:{port}"),
        format!("127.0.0.1:{port}"),
        format!("[::1]:{port}"),
        "kiln.lan".to_string(),
        "kiln.lan:80".to_string(),
        "proxy.lan:8443".to_string(),
    ] {
        let (status, body) = get(host.clone()).await;
        assert_eq!(status, 200, "Host {host}: {body}");
    }
    // An absolute request target names the host too.
    let (status, _) = d
        .raw("GET http://attacker.example/healthz HTTP/1.1\r\nHost: attacker.example\r\nConnection: close\r\n\r\n")
        .await;
    assert_eq!(status, 403);
    d.stop().await;
}

/// Without a token, a page on another site must not be able to start bakes or store blobs: a
/// form-style content type, a foreign or `null` Origin, and a bake POST without
/// `Content-Type: application/json` are all refused with 403; the daemon's own clients pass.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_cross_site_state_changes_are_refused_without_a_token() {
    let d = Daemon::start(Arc::new(SlowTexel::default()), |c| c.token = None).await;
    d.publish_room().await;
    let bake = d.url("/v1/levels/room.gltf/bake");
    let refused = |r: reqwest::Response| async move {
        let status = r.status();
        let body = r.text().await.unwrap();
        assert_eq!(status, 403, "{body}");
        assert_eq!(code(&body), "cross_site", "{body}");
    };
    // The classic CSRF form post: text/plain, which is CORS-safelisted, so no preflight.
    let r = d
        .client
        .post(&bake)
        .header("content-type", "text/plain")
        .header("origin", "http://attacker.example")
        .body(r#"{"quality": "final", "force": true}"#)
        .send()
        .await
        .unwrap();
    refused(r).await;
    // The same without Origin (a browser that omits it), and with no content type at all.
    for content_type in [
        Some("text/plain;charset=UTF-8"),
        Some("application/x-www-form-urlencoded"),
        Some("multipart/form-data; boundary=x"),
        None,
    ] {
        let mut request = d.client.post(&bake).body("{}");
        if let Some(ct) = content_type {
            request = request.header("content-type", ct);
        }
        refused(request.send().await.unwrap()).await;
    }
    // JSON from a foreign or opaque origin.
    for origin in ["http://attacker.example", "null", "http://localhost:1"] {
        let r = d
            .client
            .post(&bake)
            .header("origin", origin)
            .json(&serde_json::json!({}))
            .send()
            .await
            .unwrap();
        refused(r).await;
    }
    let data = b"a blob from a web page".to_vec();
    let put = d.url(&format!("/v1/cas/{}", blake3_hex(&data)));
    let r = d
        .client
        .put(&put)
        .header("content-type", "multipart/form-data; boundary=x")
        .body(data.clone())
        .send()
        .await
        .unwrap();
    refused(r).await;
    let r = d
        .client
        .delete(d.url("/v1/jobs/some-job"))
        .header("origin", "http://attacker.example")
        .send()
        .await
        .unwrap();
    refused(r).await;
    assert_eq!(d.client.get(&put).send().await.unwrap().status(), 404);

    // The daemon's own clients: JSON (empty body fine) from its own origin, or no origin.
    let r = d
        .client
        .post(&bake)
        .header("origin", format!("http://localhost:{}", d.port()))
        .json(&serde_json::json!({"quality": "preview"}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let r = d
        .client
        .post(&bake)
        .header("content-type", "application/json")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let r = d
        .client
        .put(&put)
        .header("content-type", "application/octet-stream")
        .body(data)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    d.stop().await;
}

/// RFC 9110 section 11.1: the authentication scheme is case-insensitive.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_bearer_is_case_insensitive() {
    let d = Daemon::start(Arc::new(SlowTexel::default()), |_| {}).await;
    let data = b"uploaded with a lowercase scheme".to_vec();
    let url = d.url(&format!("/v1/cas/{}", blake3_hex(&data)));
    for (scheme, want) in [("bearer", 201), ("BEARER", 200), ("Bearer", 200)] {
        let r = d
            .client
            .put(&url)
            .header("authorization", format!("{scheme}  {TOKEN}"))
            .body(data.clone())
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), want, "scheme {scheme}");
    }
    // Other schemes and a wrong token are still refused.
    for value in [format!("Basic {TOKEN}"), "bearer nope".to_string()] {
        let r = d
            .client
            .put(&url)
            .header("authorization", value.clone())
            .body(data.clone())
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 401, "{value}");
    }
    d.stop().await;
}

/// Connections past `max_connections` are answered `503` and closed at once (so they cost no
/// descriptor and never queue); the silent connections holding the slots are cut by the header
/// read timeout, after which `/healthz` answers again.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_connections_past_the_limit_are_refused_and_healthz_recovers() {
    let d = Daemon::start(Arc::new(SlowTexel::default()), |c| {
        c.max_connections = 4;
        c.header_read_timeout = Duration::from_millis(1000);
    })
    .await;
    let addr = d.server.local_addr();
    let mut silent = Vec::new();
    for _ in 0..4 {
        silent.push(TcpStream::connect(addr).await.unwrap());
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    let started = Instant::now();
    for _ in 0..16 {
        let (status, body) = d
            .raw("GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
            .await;
        // 503, or a reset that lost it; never a wait.
        assert!(status == 503 || status == 0, "{status} {body}");
        if status == 503 {
            assert_eq!(code(&body), "too_many_connections");
        }
    }
    assert!(
        started.elapsed() < Duration::from_millis(800),
        "{:?}",
        started.elapsed()
    );
    // The silent connections are closed by the server.
    for mut tcp in silent {
        let mut buf = Vec::new();
        tokio::time::timeout(Duration::from_secs(3), tcp.read_to_end(&mut buf))
            .await
            .expect("a silent connection outlived the header read timeout")
            .ok();
    }
    let r = d.client.get(d.url("/healthz")).send().await.unwrap();
    assert_eq!(r.status(), 200);
    d.stop().await;
}

/// A client that sends half a request head is disconnected after `header_read_timeout`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_half_a_header_is_cut_off_after_the_timeout() {
    let d = Daemon::start(Arc::new(SlowTexel::default()), |c| {
        c.header_read_timeout = Duration::from_millis(500);
    })
    .await;
    let mut tcp = TcpStream::connect(d.server.local_addr()).await.unwrap();
    tcp.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
        .await
        .unwrap();
    let started = Instant::now();
    let mut buf = Vec::new();
    tokio::time::timeout(Duration::from_secs(3), tcp.read_to_end(&mut buf))
        .await
        .expect("half a header kept the connection open")
        .ok();
    let waited = started.elapsed();
    assert!(waited >= Duration::from_millis(400), "{waited:?}");
    // Nothing but (at most) an error status came back.
    let (status, _) = parse_response(&buf);
    assert_ne!(status, 200);
    d.stop().await;
}

/// An upload that stops sending gets `408` after `body_read_timeout` instead of holding its
/// connection and spool file forever.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_a_stalled_body_times_out() {
    let d = Daemon::start(Arc::new(SlowTexel::default()), |c| {
        c.body_read_timeout = Duration::from_millis(500);
    })
    .await;
    let mut tcp = TcpStream::connect(d.server.local_addr()).await.unwrap();
    let head = format!(
        "PUT /v1/cas/{} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nAuthorization: Bearer {TOKEN}\r\n\
         Content-Length: 1000\r\n\r\n0123456789",
        "0".repeat(64),
        d.port()
    );
    tcp.write_all(head.as_bytes()).await.unwrap();
    let started = Instant::now();
    let mut buf = Vec::new();
    tokio::time::timeout(Duration::from_secs(3), tcp.read_to_end(&mut buf))
        .await
        .expect("a stalled body was never timed out")
        .ok();
    let (status, body) = parse_response(&buf);
    assert_eq!(status, 408, "{body}");
    assert_eq!(code(&body), "timeout");
    assert!(started.elapsed() >= Duration::from_millis(400));
    d.stop().await;
}

/// Texel queries (each re-imports the level) run at most `expensive_concurrency` at once, the
/// rest wait in the queue, and `/healthz` answers quickly meanwhile.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_texel_queries_run_at_most_the_limit_and_healthz_stays_fast() {
    let baker = Arc::new(SlowTexel {
        delay: Duration::from_millis(200),
        ..SlowTexel::default()
    });
    let d = Daemon::start(baker.clone(), |c| {
        c.expensive_concurrency = 2;
        c.expensive_queue = 16;
    })
    .await;
    d.publish_room().await;
    let url = d.url("/v1/levels/room.gltf/texel?lightmap=page0&x=1&y=1");
    let queries: Vec<_> = (0..10)
        .map(|_| {
            let (client, url) = (d.client.clone(), url.clone());
            tokio::spawn(async move { client.get(url).send().await.unwrap().status() })
        })
        .collect();
    tokio::time::sleep(Duration::from_millis(50)).await;
    let mut slowest = Duration::ZERO;
    for _ in 0..10 {
        let started = Instant::now();
        let r = d.client.get(d.url("/healthz")).send().await.unwrap();
        assert_eq!(r.status(), 200);
        slowest = slowest.max(started.elapsed());
        tokio::time::sleep(Duration::from_millis(30)).await;
    }
    for q in queries {
        assert_eq!(q.await.unwrap(), 200);
    }
    assert_eq!(
        baker.most.load(Ordering::SeqCst),
        2,
        "texel queries at once"
    );
    assert!(
        slowest < Duration::from_millis(150),
        "/healthz took {slowest:?}"
    );
    d.stop().await;
}

/// Past the queue, an expensive request is answered `503` at once with `Retry-After`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_texel_queries_past_the_queue_get_503_with_retry_after() {
    let baker = Arc::new(SlowTexel {
        delay: Duration::from_millis(1000),
        ..SlowTexel::default()
    });
    let d = Daemon::start(baker.clone(), |c| {
        c.expensive_concurrency = 1;
        c.expensive_queue = 1;
    })
    .await;
    d.publish_room().await;
    let url = d.url("/v1/levels/room.gltf/texel?lightmap=page0&x=1&y=1");
    let queries: Vec<_> = (0..6)
        .map(|_| {
            let (client, url) = (d.client.clone(), url.clone());
            tokio::spawn(async move {
                let r = client.get(url).send().await.unwrap();
                let retry = r
                    .headers()
                    .get("retry-after")
                    .map(|v| v.to_str().unwrap().to_string());
                (r.status().as_u16(), retry, r.text().await.unwrap())
            })
        })
        .collect();
    let mut answers = Vec::new();
    for q in queries {
        answers.push(q.await.unwrap());
    }
    let ok = answers.iter().filter(|a| a.0 == 200).count();
    let busy: Vec<_> = answers.iter().filter(|a| a.0 == 503).collect();
    assert_eq!((ok, busy.len()), (2, 4), "{answers:?}");
    for (_, retry, body) in busy {
        assert_eq!(retry.as_deref(), Some("1"));
        assert_eq!(code(body), "busy");
    }
    assert_eq!(baker.most.load(Ordering::SeqCst), 1);
    d.stop().await;
}

/// Ids, digests, job keys and paths from the request are echoed at most 64 characters long.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_error_bodies_truncate_echoed_ids() {
    let d = Daemon::start(Arc::new(SlowTexel::default()), |_| {}).await;
    let long = "a".repeat(5000);
    let requests = [
        d.client.get(d.url(&format!("/v1/levels/{long}"))),
        d.client.get(d.url(&format!("/v1/levels/{long}%2F"))),
        d.client
            .get(d.url(&format!("/v1/levels/{long}/texel?lightmap=p&x=0&y=0"))),
        d.client.get(d.url(&format!("/v1/cas/{long}"))),
        d.client
            .delete(d.url(&format!("/v1/jobs/{long}")))
            .bearer_auth(TOKEN),
        d.client
            .post(d.url(&format!("/v1/levels/{long}/bake")))
            .bearer_auth(TOKEN),
        d.client.get(d.url(&format!("/no/such/{long}"))),
    ];
    for request in requests {
        let r = request.send().await.unwrap();
        let status = r.status();
        assert!(status.is_client_error(), "{status}");
        let body: serde_json::Value = r.json().await.unwrap();
        let message = body["error"]["message"].as_str().unwrap();
        assert!(message.len() < 300, "{status}: {} bytes", message.len());
        assert!(message.contains("aaaa…"), "{message}");
    }
    d.stop().await;
}

/// A second daemon on the same project fails to start, naming the lock file and the pid of
/// the first; once the first has stopped, a new one starts.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_a_second_daemon_on_the_project_is_refused() {
    let project = tempfile::tempdir().unwrap();
    let baker: Arc<dyn Baker> = Arc::new(SlowTexel::default());
    let first = daemon::start(common::config(project.path()), baker.clone())
        .await
        .unwrap();
    let e = daemon::start(common::config(project.path()), baker.clone())
        .await
        .unwrap_err();
    assert_eq!(e.kind(), &daemon::ErrorKind::Locked);
    let message = e.to_string();
    assert!(message.contains("daemon.lock"), "{message}");
    assert!(
        message.contains(&format!("pid {}", std::process::id())),
        "{message}"
    );
    // The first one is unharmed.
    let r = reqwest::get(format!("http://{}/healthz", first.local_addr()))
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    first.shutdown().await.unwrap();
    let again = daemon::start(common::config(project.path()), baker)
        .await
        .unwrap();
    again.shutdown().await.unwrap();
}

/// Eight concurrent uploads of the same bytes: exactly one `201 Created`, seven `200`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_concurrent_puts_of_one_digest_give_one_201() {
    let d = Daemon::start(Arc::new(SlowTexel::default()), |_| {}).await;
    // Big enough that the uploads overlap (hashing and compressing take a while).
    let mut data = vec![0u8; 8 << 20];
    blake3::Hasher::new()
        .update(b"issue 17")
        .finalize_xof()
        .fill(&mut data);
    let url = d.url(&format!("/v1/cas/{}", blake3_hex(&data)));
    let puts: Vec<_> = (0..8)
        .map(|_| {
            let (client, url, data) = (d.client.clone(), url.clone(), data.clone());
            tokio::spawn(async move {
                client
                    .put(url)
                    .bearer_auth(TOKEN)
                    .body(data)
                    .send()
                    .await
                    .unwrap()
                    .status()
                    .as_u16()
            })
        })
        .collect();
    let mut statuses = Vec::new();
    for p in puts {
        statuses.push(p.await.unwrap());
    }
    statuses.sort();
    assert_eq!(statuses, [200, 200, 200, 200, 200, 200, 200, 201]);
    d.stop().await;
}

/// Found by schemathesis (scripts/schemathesis): a bake body that is a JSON array was read as
/// the request object (serde accepts a struct as a sequence), and a method a route does not
/// have was answered 401 or 403 by the token and cross-site checks instead of 405.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_contract_bake_body_is_an_object_and_unknown_methods_are_405() {
    let d = Daemon::start(Arc::new(SlowTexel::default()), |_| {}).await;
    for body in ["[]", "[\"final\", true]", "null", "\"final\""] {
        let r = d
            .client
            .post(d.url("/v1/levels/room.gltf/bake"))
            .bearer_auth(TOKEN)
            .header("content-type", "application/json")
            .body(body)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 400, "body {body}");
    }
    for path in ["/healthz", "/v1/levels", "/v1/levels/room.gltf", "/v1/jobs"] {
        let r = d.client.post(d.url(path)).send().await.unwrap();
        assert_eq!(r.status(), 405, "POST {path}");
    }
    let r = d
        .client
        .delete(d.url(&format!("/v1/cas/{}", "0".repeat(64))))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 405);
    d.stop().await;
}
