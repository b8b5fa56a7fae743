//! Issue 18: the dashboard's routes. `GET /` and `/ui/{file}` serve the embedded page under a
//! strict Content-Security-Policy with revalidation by ETag; `GET /v1/pixels/{blake3}` serves a
//! published layer through `Baker::pixels` with immutable caching, and nothing else; jobs carry
//! their measured run time. (The page itself is driven in a real browser by
//! `scripts/dashboard/run.sh`.)

mod common;

use common::{Harness, TestBaker, half_of_small};

const LEVEL: &[u8] = br#"{"asset": {"version": "2.0"}}"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_18_the_page_is_embedded_under_a_strict_csp() {
    let h = Harness::start(TestBaker::default()).await;
    let r = h.get("/").await;
    assert_eq!(r.status(), 200);
    let headers = r.headers().clone();
    let csp = headers["content-security-policy"].to_str().unwrap();
    for part in [
        "default-src 'none'",
        "script-src 'self'",
        "style-src 'self'",
        "connect-src 'self'",
        "frame-ancestors 'none'",
    ] {
        assert!(csp.contains(part), "{csp}");
    }
    assert!(!csp.contains("unsafe"), "{csp}");
    assert_eq!(headers["x-content-type-options"], "nosniff");
    assert!(
        headers["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/html")
    );
    let html = r.text().await.unwrap();
    assert!(html.contains(r#"<script type="module" src="/ui/app.js"></script>"#));

    // Each module, with a JavaScript type (module scripts need one) and the same headers.
    for file in [
        "app.js",
        "api.js",
        "viewer.js",
        "tonemap.js",
        "levels.js",
        "jobs.js",
        "texel.js",
        "health.js",
    ] {
        let r = h.get(&format!("/ui/{file}")).await;
        assert_eq!(r.status(), 200, "{file}");
        assert!(
            r.headers()["content-type"]
                .to_str()
                .unwrap()
                .starts_with("text/javascript")
        );
        assert_eq!(
            r.headers()["content-security-policy"].to_str().unwrap(),
            csp
        );
        let etag = r.headers()["etag"].to_str().unwrap().to_string();
        let again = h
            .client
            .get(h.url(&format!("/ui/{file}")))
            .header("If-None-Match", &etag)
            .send()
            .await
            .unwrap();
        assert_eq!(again.status(), 304, "{file}");
    }
    let r = h.get("/ui/../Cargo.toml").await;
    assert_eq!(r.status(), 404);
    let r = h.get("/ui/secret.js").await;
    assert_eq!(r.status(), 404);
    assert_eq!(
        r.json::<serde_json::Value>().await.unwrap()["error"]["code"],
        "not_found"
    );
    h.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_18_pixels_of_published_layers_only_immutable_by_digest() {
    let h = Harness::start(TestBaker::default()).await;
    h.write("room.gltf", LEVEL);
    let (manifest, _) = h.published("room.gltf", LEVEL).await;
    let page = &manifest.lightmaps[0];
    let coverage = &page.layers["coverage"];

    let r = h.get(&format!("/v1/pixels/{}", coverage.blake3)).await;
    assert_eq!(r.status(), 200);
    let etag = r.headers()["etag"].to_str().unwrap().to_string();
    assert_eq!(etag, format!("\"kiln.pixels/1:{}\"", coverage.blake3));
    assert_eq!(r.headers()["cache-control"], daemon_immutable());
    assert_eq!(r.headers()["x-kiln-pixels"], "kiln.pixels/1");
    let body = r.bytes().await.unwrap();
    let px = proto::pixels::decode(&body).unwrap();
    assert_eq!((px.width, px.height), (page.width, page.height));
    assert_eq!(px.channels, vec!["Y".to_string()]);
    let raw = h
        .get(&format!("/v1/cas/{}", coverage.blake3))
        .await
        .bytes()
        .await
        .unwrap();
    let want: Vec<u16> = raw.iter().map(|&b| half_of_small(b)).collect();
    assert_eq!(px.halves, want);

    let again = h
        .client
        .get(h.url(&format!("/v1/pixels/{}", coverage.blake3)))
        .header("If-None-Match", &etag)
        .send()
        .await
        .unwrap();
    assert_eq!(again.status(), 304);

    // With `Accept-Encoding: zstd`: the same bytes zstd-compressed, under their own ETag.
    let url = h.url(&format!("/v1/pixels/{}", coverage.blake3));
    let get = |encoding: &'static str, tag: Option<String>| {
        let mut r = h.client.get(&url).header("Accept-Encoding", encoding);
        if let Some(tag) = tag {
            r = r.header("If-None-Match", tag);
        }
        r.send()
    };
    let z = get("gzip, zstd", None).await.unwrap();
    assert_eq!(z.status(), 200);
    assert_eq!(z.headers()["content-encoding"], "zstd");
    assert_eq!(z.headers()["vary"], "Accept-Encoding");
    let zetag = z.headers()["etag"].to_str().unwrap().to_string();
    assert_eq!(zetag, format!("\"kiln.pixels/1:{}:zstd\"", coverage.blake3));
    let compressed = z.bytes().await.unwrap();
    assert_eq!(zstd::decode_all(&compressed[..]).unwrap(), body);
    assert_eq!(
        get("zstd", Some(zetag.clone())).await.unwrap().status(),
        304
    );
    // The identity ETag does not revalidate the compressed representation, nor zstd;q=0 ask for it.
    assert_eq!(get("zstd", Some(etag.clone())).await.unwrap().status(), 200);
    let plain = get("zstd;q=0", None).await.unwrap();
    assert!(plain.headers().get("content-encoding").is_none());
    assert_eq!(plain.bytes().await.unwrap(), body);

    // A layer that is no image, a digest no published layer has, and no digest at all.
    let sh = &page.layers["sh"];
    let r = h.get(&format!("/v1/pixels/{}", sh.blake3)).await;
    assert_eq!(r.status(), 422);
    assert_eq!(
        r.json::<serde_json::Value>().await.unwrap()["error"]["code"],
        "not_an_image"
    );
    let manifest_blob = h.json("/v1/levels").await["levels"][0]["manifest_digest"]
        .as_str()
        .unwrap()
        .to_string();
    let r = h.get(&format!("/v1/pixels/{manifest_blob}")).await;
    assert_eq!(r.status(), 404, "a CAS blob that is no published layer");
    assert_eq!(h.get("/v1/pixels/xyz").await.status(), 400);
    h.stop().await;
}

/// Jobs report the seconds they ran (the dashboard's ETA input), and /metrics the cache's
/// blob count and eviction counters.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_18_jobs_carry_their_run_time_and_metrics_their_evictions() {
    let h = Harness::start(TestBaker::with_delay(std::time::Duration::from_millis(150))).await;
    h.write("room.gltf", LEVEL);
    h.published("room.gltf", LEVEL).await;
    let jobs = h.json("/v1/jobs").await;
    let ran: Vec<f64> = jobs["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|j| j["state"] == "finished" && j["cache_hit"] == false)
        .filter_map(|j| j["elapsed_s"].as_f64())
        .collect();
    assert!(!ran.is_empty(), "{jobs}");
    assert!(ran.iter().all(|&s| (0.0..60.0).contains(&s)), "{ran:?}");
    assert!(ran.iter().any(|&s| s >= 0.1), "a 150 ms bake ran {ran:?}");
    for name in [
        "kiln_cache_blobs",
        "kiln_cache_evictions_total",
        "kiln_cache_evicted_blobs_total",
        "kiln_cache_evicted_bytes_total",
    ] {
        h.metric(name).await;
    }
    assert!(h.metric("kiln_cache_blobs").await >= 2.0);
    h.stop().await;
}

fn daemon_immutable() -> &'static str {
    "public, max-age=31536000, immutable"
}
