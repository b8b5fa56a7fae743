//! End-to-end tests: a real daemon on `127.0.0.1:0`, a temporary project, the test baker, and a
//! real HTTP client.

mod common;

use std::time::Duration;

use common::{Harness, TOKEN, TestBaker, metric_value, read_events, wait_for};

const LEVEL: &[u8] = br#"{"asset": {"version": "2.0"}, "buffers": [{"uri": "room.bin"}]}"#;
const LEVEL_V2: &[u8] =
    br#"{"asset": {"version": "2.0"}, "buffers": [{"uri": "room.bin"}], "nodes": []}"#;

fn blake3_hex(bytes: &[u8]) -> String {
    blake3::hash(bytes).to_hex().to_string()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn save_publishes_a_manifest_whose_blobs_hash_to_their_digests() {
    let h = Harness::start(TestBaker::default()).await;
    h.write("room.bin", &[1, 2, 3]);
    h.write("room.gltf", LEVEL);
    let (manifest, manifest_digest) = h.published("room.gltf", LEVEL).await;

    // The listing names the level by path and the same manifest digest.
    let list = h.json("/v1/levels").await;
    let entry = &list["levels"][0];
    assert_eq!(entry["id"], "room.gltf");
    assert_eq!(entry["path"], "room.gltf");
    assert_eq!(entry["status"], "ready");
    assert_eq!(entry["manifest_digest"], manifest_digest.as_str());
    // The manifest itself is a CAS blob.
    let stored: proto::Manifest =
        serde_json::from_value(h.json(&format!("/v1/cas/{manifest_digest}")).await).unwrap();
    assert_eq!(stored, manifest);

    let layer = &manifest.lightmaps[0].layers["sh"];
    let url = format!("/v1/cas/{}", layer.blake3);
    let r = h.get(&url).await;
    assert_eq!(r.status(), 200);
    let etag = r.headers()["etag"].to_str().unwrap().to_string();
    assert_eq!(etag, format!("\"{}\"", layer.blake3));
    assert_eq!(r.headers()["cache-control"], daemon::IMMUTABLE);
    let body = r.bytes().await.unwrap();
    // Content addressing: the bytes hash to the name they were fetched by.
    assert_eq!(blake3_hex(&body), layer.blake3);
    assert_eq!(body.len() as u64, layer.bytes);

    // If-None-Match with the ETag: 304 and no body.
    let r = h
        .client
        .get(h.url(&url))
        .header("if-none-match", &etag)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 304);
    assert!(r.bytes().await.unwrap().is_empty());

    // One range: 206 with exactly bytes 10..=19 and a Content-Range over the full length.
    let r = h
        .client
        .get(h.url(&url))
        .header("range", "bytes=10-19")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 206);
    assert_eq!(
        r.headers()["content-range"],
        format!("bytes 10-19/{}", body.len())
    );
    assert_eq!(&r.bytes().await.unwrap()[..], &body[10..20]);
    // A range past the end: 416 naming the length; several ranges: the whole blob.
    let r = h
        .client
        .get(h.url(&url))
        .header("range", "bytes=99999-")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 416);
    assert_eq!(
        r.headers()["content-range"],
        format!("bytes */{}", body.len())
    );
    let r = h
        .client
        .get(h.url(&url))
        .header("range", "bytes=0-1,4-5")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.bytes().await.unwrap(), body);

    // HEAD: the length and validators, no body.
    let r = h.client.head(h.url(&url)).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-length"], body.len().to_string());
    assert_eq!(r.headers()["etag"], etag.as_str());

    // zstd: the encoded body decodes to the same bytes.
    let r = h
        .client
        .get(h.url(&url))
        .header("accept-encoding", "zstd")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-encoding"], "zstd");
    let encoded = r.bytes().await.unwrap();
    assert_eq!(zstd::decode_all(&encoded[..]).unwrap(), body);

    // Texel query: the sh byte at (3, 2) is byte 2 * 64 + 3 of the layer.
    let t = h
        .json("/v1/levels/room.gltf/texel?lightmap=page0&x=3&y=2")
        .await;
    assert_eq!(t["sh"], body[2 * 64 + 3]);
    let r = h
        .get("/v1/levels/room.gltf/texel?lightmap=page0&x=64&y=0")
        .await;
    assert_eq!(r.status(), 404);
    let r = h
        .get("/v1/levels/room.gltf/texel?lightmap=page0&x=-1&y=0")
        .await;
    assert_eq!(r.status(), 400);
    h.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn identical_resave_runs_nothing_and_a_dependency_change_rebakes() {
    let h = Harness::start(TestBaker::default()).await;
    h.write("room.gltf", LEVEL);
    let (first, _) = h.published("room.gltf", LEVEL).await;
    // Preview then final: two bakes, each reporting one raster job.
    assert_eq!(h.baker.bakes(), 2);
    assert_eq!(
        h.metric("kiln_jobs_executed_total{kind=\"level\"}").await,
        2.0
    );
    assert_eq!(
        h.metric("kiln_jobs_executed_total{kind=\"raster\"}").await,
        2.0
    );
    assert_eq!(h.metric("kiln_cache_hits_total").await, 0.0);
    let jobs_before = h.json("/v1/jobs").await;

    // Same bytes, plainly and by atomic rename; editor noise next to it.
    h.write("room.gltf", LEVEL);
    h.write_atomic("room.gltf", LEVEL);
    h.write("room.gltf~", b"backup");
    h.write(".room.gltf.swp", b"swap");
    h.write("#room.gltf#", b"autosave");
    tokio::time::sleep(Duration::from_millis(600)).await;
    assert_eq!(h.baker.bakes(), 2, "identical bytes must not bake");
    assert_eq!(h.json("/v1/jobs").await, jobs_before);
    assert_eq!(
        h.metric("kiln_jobs_executed_total{kind=\"level\"}").await,
        2.0
    );
    let list = h.json("/v1/levels").await;
    assert_eq!(
        list["levels"].as_array().unwrap().len(),
        1,
        "noise files are not levels"
    );

    // Creating the sidecar changes an input: both passes rerun and the new manifest differs.
    h.write("room.kiln.toml", b"[bake]\nsamples = 64\n");
    wait_for("a rebake after the sidecar change", || async {
        (h.baker.bakes() == 4).then_some(())
    })
    .await;
    let (second, _) = wait_for("the new manifest", || async {
        let (m, d) = h.published("room.gltf", LEVEL).await;
        (m != first).then_some((m, d))
    })
    .await;
    assert_ne!(
        second.lightmaps[0].layers["sh"],
        first.lightmaps[0].layers["sh"]
    );

    // A manual bake of unchanged inputs is answered from the daemon's action cache.
    let r = h
        .client
        .post(h.url("/v1/levels/room.gltf/bake"))
        .bearer_auth(TOKEN)
        .json(&serde_json::json!({"quality": "final"}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    wait_for("a cache hit", || async {
        (h.metric("kiln_cache_hits_total").await == 1.0).then_some(())
    })
    .await;
    assert_eq!(h.baker.bakes(), 4);
    let text = h.get("/metrics").await.text().await.unwrap();
    for name in [
        "kiln_cache_misses_total",
        "kiln_cache_bytes",
        "kiln_queue_depth",
        "kiln_jobs{state=\"finished\"}",
    ] {
        assert!(metric_value(&text, name).is_some(), "{name} in\n{text}");
    }
    assert!(metric_value(&text, "kiln_cache_bytes").unwrap() > 0.0);
    h.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_quick_save_supersedes_the_first() {
    let h = Harness::start(TestBaker::with_delay(Duration::from_millis(400))).await;
    h.write("room.gltf", LEVEL);
    wait_for("the first bake to start", || async {
        (h.baker.bakes() >= 1).then_some(())
    })
    .await;
    h.write("room.gltf", LEVEL_V2);
    let (manifest, _) = h.published("room.gltf", LEVEL_V2).await;
    assert_eq!(manifest.scene_digest, blake3_hex(LEVEL_V2));
    // The first save's bake saw the cancellation and stopped; its job is listed as cancelled.
    assert!(h.baker.cancelled.load(std::sync::atomic::Ordering::SeqCst) >= 1);
    let jobs = h.json("/v1/jobs").await;
    let cancelled = jobs["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|j| j["kind"] == "level" && j["state"] == "cancelled")
        .count();
    assert!(cancelled >= 1, "{jobs:#}");
    // No bake of the first version ever reached the final pass.
    let v1 = blake3_hex(LEVEL);
    let started = h.baker.started.lock().unwrap().clone();
    assert!(
        !started.contains(&(v1, daemon::Quality::Final)),
        "{started:?}"
    );
    h.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_get_their_status_and_the_daemon_keeps_serving() {
    let project = tempfile::tempdir().unwrap();
    let h = Harness::start_in(project, TestBaker::default(), |c| c.max_upload_bytes = 1024).await;
    let code = |v: serde_json::Value| v["error"]["code"].as_str().unwrap().to_string();

    let r = h.get(&format!("/v1/cas/{}", "0".repeat(64))).await;
    assert_eq!(r.status(), 404);
    assert_eq!(code(r.json().await.unwrap()), "not_found");
    let r = h.get("/v1/cas/not-a-digest").await;
    assert_eq!(r.status(), 400);
    assert_eq!(code(r.json().await.unwrap()), "bad_digest");
    let r = h.get(&format!("/v1/cas/{}", "A".repeat(64))).await;
    assert_eq!(r.status(), 400, "uppercase hex is not the canonical form");
    // Traversal: a decoded `/` or `..` path is not an id.
    for path in [
        "/v1/levels/..%2F..%2Fetc%2Fpasswd",
        "/v1/levels/..%2Froom.gltf/texel?lightmap=a&x=0&y=0",
    ] {
        let r = h.get(path).await;
        assert_eq!(r.status(), 400, "{path}");
        assert_eq!(code(r.json().await.unwrap()), "bad_level_id");
    }
    let r = h.get("/v1/levels/nope.gltf").await;
    assert_eq!(r.status(), 404);

    let data = b"uploaded by a farm worker".to_vec();
    let url = h.url(&format!("/v1/cas/{}", blake3_hex(&data)));
    let r = h.client.put(&url).body(data.clone()).send().await.unwrap();
    assert_eq!(r.status(), 401, "missing token");
    assert_eq!(r.headers()["www-authenticate"], "Bearer");
    let r = h
        .client
        .put(&url)
        .bearer_auth("wrong")
        .body(data.clone())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401, "wrong token");
    let r = h
        .client
        .post(h.url("/v1/levels/nope.gltf/bake"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401);
    // Bytes that do not hash to the claimed digest: 422, nothing stored.
    let r = h
        .client
        .put(&url)
        .bearer_auth(TOKEN)
        .body(b"other bytes".to_vec())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    assert_eq!(code(r.json().await.unwrap()), "digest_mismatch");
    assert_eq!(
        h.get(&format!("/v1/cas/{}", blake3_hex(&data)))
            .await
            .status(),
        404
    );
    // Over the 1024-byte limit: 413.
    let big = vec![7u8; 2048];
    let r = h
        .client
        .put(h.url(&format!("/v1/cas/{}", blake3_hex(&big))))
        .bearer_auth(TOKEN)
        .body(big)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 413);
    assert_eq!(code(r.json().await.unwrap()), "too_large");
    // A correct upload: 201, then served back byte for byte.
    let r = h
        .client
        .put(&url)
        .bearer_auth(TOKEN)
        .body(data.clone())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    assert_eq!(
        h.client
            .get(&url)
            .send()
            .await
            .unwrap()
            .bytes()
            .await
            .unwrap(),
        data
    );

    let r = h
        .client
        .delete(h.url("/v1/jobs/nope"))
        .bearer_auth(TOKEN)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    let r = h.get("/v1/nothing-here").await;
    assert_eq!(r.status(), 404);
    assert_eq!(code(r.json().await.unwrap()), "not_found");

    // Still serving.
    assert_eq!(h.json("/healthz").await["status"], "ok");
    h.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn events_announce_publication_and_resume_from_last_event_id() {
    let h = Harness::start(TestBaker::default()).await;
    let mut live = h.get("/v1/events").await;
    assert_eq!(live.headers()["content-type"], "text/event-stream");
    h.write("room.gltf", LEVEL);
    let seen = read_events(&mut live, |events| {
        events
            .iter()
            .any(|(_, name, data)| name == "level_published" && data["quality"] == "final")
    })
    .await;
    // Every job and publication event carries an id, strictly increasing.
    let ids: Vec<u64> = seen.iter().map(|(id, _, _)| id.unwrap()).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "{ids:?}");
    assert!(seen.iter().any(|(_, n, _)| n == "job_started"));
    assert!(seen.iter().any(|(_, n, _)| n == "job_finished"));
    let (published_id, _, data) = seen
        .iter()
        .rev()
        .find(|(_, n, _)| n == "level_published")
        .unwrap();
    assert_eq!(data["level"], "room.gltf");
    drop(live);

    // Resuming from the event before the publication replays exactly it first.
    let before = published_id.unwrap() - 1;
    let mut resumed = h
        .client
        .get(h.url("/v1/events"))
        .header("last-event-id", before.to_string())
        .send()
        .await
        .unwrap();
    let replay = read_events(&mut resumed, |e| !e.is_empty()).await;
    assert_eq!(replay[0].0, *published_id);
    assert_eq!(replay[0].1, "level_published");
    drop(resumed);
    h.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_restart_serves_the_last_published_manifest_without_baking() {
    // The level is in place before the daemon starts: a save racing the startup rescan (an
    // empty file, then its content) would rightly bake twice and publish a newer manifest.
    let project = tempfile::tempdir().unwrap();
    std::fs::write(project.path().join("room.gltf"), LEVEL).unwrap();
    let h = Harness::start_in(project, TestBaker::default(), |_| {}).await;
    let (manifest, digest) = h.published("room.gltf", LEVEL).await;
    let project = h.stop().await;

    let h = Harness::start_in(project, TestBaker::default(), |_| {}).await;
    // Served at once from the pointer file, before any watcher activity.
    let r = h.get("/v1/levels/room.gltf").await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["x-kiln-manifest-digest"], digest.as_str());
    assert_eq!(r.json::<proto::Manifest>().await.unwrap(), manifest);
    // The startup rescan finds the same inputs: nothing bakes.
    tokio::time::sleep(Duration::from_millis(400)).await;
    assert_eq!(h.baker.bakes(), 0);
    // gc pins: the manifest and its layers.
    let store = cas::Store::open(h.project.path().join(".kiln/cache")).unwrap();
    let pins = daemon::pinned_digests(h.project.path(), &store);
    assert!(pins.contains(&digest.parse().unwrap()));
    assert!(pins.contains(&manifest.lightmaps[0].layers["sh"].blake3.parse().unwrap()));
    h.stop().await;
}

/// Background eviction: with a cap of 0 bytes, an unreferenced blob is evicted at the next run
/// while the published manifest and its layers (the pins) stay served.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn background_gc_evicts_only_what_no_manifest_references() {
    let project = tempfile::tempdir().unwrap();
    let h = Harness::start_in(project, TestBaker::default(), |c| {
        c.max_cache_bytes = Some(0);
        c.gc_interval = Duration::from_millis(300);
    })
    .await;
    h.write("room.gltf", LEVEL);
    let (manifest, manifest_digest) = h.published("room.gltf", LEVEL).await;
    let stray = b"a blob no manifest references".to_vec();
    let digest = blake3_hex(&stray);
    let r = h
        .client
        .put(h.url(&format!("/v1/cas/{digest}")))
        .bearer_auth(TOKEN)
        .body(stray)
        .send()
        .await
        .unwrap();
    assert!(r.status().is_success(), "{}", r.status());
    wait_for("the stray blob to be evicted", || async {
        (h.get(&format!("/v1/cas/{digest}")).await.status() == 404).then_some(())
    })
    .await;
    assert_eq!(
        h.get(&format!("/v1/cas/{manifest_digest}")).await.status(),
        200
    );
    for l in &manifest.lightmaps {
        for layer in l.layers.values() {
            let r = h.get(&format!("/v1/cas/{}", layer.blake3)).await;
            assert_eq!(r.status(), 200, "pinned layer {} was evicted", layer.file);
        }
    }
}
