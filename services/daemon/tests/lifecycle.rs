//! Issue 17, the daemon's side of a level's life: events for every state change, recovery
//! without a forced bake, symbolic links refused alike at startup and in the watcher, inputs
//! outside the project refused, and size checks before hashing.

mod common;

use std::time::Duration;

use common::{BROKEN, Harness, TestBaker, read_events, wait_for};

const LEVEL: &[u8] = br#"{"asset": {"version": "2.0"}, "buffers": [{"uri": "room.bin"}]}"#;

/// Events named `name` for level `id` (`level` is a string in some events, a summary in
/// `level_changed`).
fn for_level<'a>(
    events: &'a [(Option<u64>, String, serde_json::Value)],
    name: &'a str,
    id: &'a str,
) -> impl Iterator<Item = &'a serde_json::Value> + 'a {
    events
        .iter()
        .filter(move |(_, n, d)| n == name && (d["level"] == id || d["level"]["id"] == id))
        .map(|(_, _, d)| d)
}

/// The error of the first level, once it has failed.
async fn failed_error(h: &Harness) -> String {
    let entry = wait_for("the level to fail", || async {
        let list = h.json("/v1/levels").await;
        let l = list["levels"].get(0)?.clone();
        (l["status"] == "failed").then_some(l)
    })
    .await;
    entry["error"].as_str().unwrap().to_owned()
}

/// A level that stops parsing sends `level_changed` (failed, with the error); put back to its
/// last good bytes it recovers by itself (a cache hit, no forced bake) and says so; removed, it
/// sends `level_removed`. Before, the parse failure and the removal sent nothing, and the
/// reverted level stayed `failed` with the stale error until a forced bake.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_every_state_change_has_an_event_and_a_revert_recovers() {
    let h = Harness::start(TestBaker::default()).await;
    h.write("room.bin", &[1, 2, 3]);
    h.write("room.gltf", LEVEL);
    let (_, good_digest) = h.published("room.gltf", LEVEL).await;
    let bakes = h.baker.bakes();
    let mut live = h.get("/v1/events").await;

    h.write("room.gltf", BROKEN);
    let seen = read_events(&mut live, |e| {
        for_level(e, "level_changed", "room.gltf").any(|d| d["level"]["status"] == "failed")
    })
    .await;
    let failed = for_level(&seen, "level_changed", "room.gltf")
        .find(|d| d["level"]["status"] == "failed")
        .unwrap();
    assert!(
        failed["level"]["error"]
            .as_str()
            .unwrap()
            .contains("does not parse"),
        "{failed}"
    );

    h.write("room.gltf", LEVEL);
    let seen = read_events(&mut live, |e| {
        for_level(e, "level_changed", "room.gltf").any(|d| d["level"]["status"] == "ready")
    })
    .await;
    assert!(for_level(&seen, "level_published", "room.gltf").count() >= 1);
    let list = h.json("/v1/levels").await;
    assert_eq!(list["levels"][0]["status"], "ready");
    assert!(list["levels"][0]["error"].is_null(), "{list}");
    assert_eq!(list["levels"][0]["manifest_digest"], good_digest.as_str());
    // The revert was answered from the cache: no bake ran for it.
    assert_eq!(h.baker.bakes(), bakes);

    std::fs::remove_file(h.project.path().join("room.gltf")).unwrap();
    let seen = read_events(&mut live, |e| {
        for_level(e, "level_removed", "room.gltf").count() > 0
    })
    .await;
    assert_eq!(for_level(&seen, "level_removed", "room.gltf").count(), 1);
    drop(live);
    h.stop().await;
}

/// A symbolic link to a level, made while the daemon runs, is not adopted: the watcher applies
/// the rule the startup scan applies (links refused by default). With `follow_symlinks`, a link
/// inside the project is a level.
#[cfg(unix)]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_a_symlinked_level_is_refused_in_the_watcher_as_at_startup() {
    let h = Harness::start(TestBaker::default()).await;
    h.write("room.bin", &[1, 2, 3]);
    h.write("room.gltf", LEVEL);
    h.published("room.gltf", LEVEL).await;
    std::os::unix::fs::symlink("room.gltf", h.project.path().join("link.gltf")).unwrap();
    // A later real level: once it is published, the link's event was handled before it.
    h.write("later.gltf", LEVEL);
    h.published("later.gltf", LEVEL).await;
    let list = h.json("/v1/levels").await;
    let ids: Vec<&str> = list["levels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["later.gltf", "room.gltf"], "{list}");
    let project = h.stop().await;

    // The same project with links followed: the link is a level at startup.
    let h = Harness::start_in(project, TestBaker::default(), |c| c.follow_symlinks = true).await;
    h.published("link.gltf", LEVEL).await;
    h.stop().await;
}

/// A level whose buffer lies outside the project fails with an error that says so, and the
/// file is never hashed (before, the dependency was silently dropped from the inputs, so
/// editing it never rebaked while the bake still read it).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_an_input_outside_the_project_fails_the_level() {
    let h = Harness::start(TestBaker::default()).await;
    let level = br#"{"asset": {"version": "2.0"}, "buffers": [{"uri": "../../../etc/passwd"}]}"#;
    h.write("leak.gltf", level);
    let error = failed_error(&h).await;
    assert!(error.contains("outside the project"), "{error}");
    assert!(!error.contains("/etc"), "{error}");
    assert_eq!(h.baker.bakes(), 0);
    h.stop().await;
}

/// A 5 GB sparse `.glb` fails from its size, before one byte is hashed (before, the daemon
/// read and hashed all of it: 5.25 GB of memory and 24 s).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn issue_17_a_huge_level_fails_by_its_size() {
    let h = Harness::start_in(tempfile::tempdir().unwrap(), TestBaker::default(), |c| {
        c.max_input_bytes = 1 << 20;
    })
    .await;
    let tmp = h.project.path().join(".huge.tmp");
    let file = std::fs::File::create(&tmp).unwrap();
    file.set_len(5 << 30).unwrap();
    drop(file);
    std::fs::rename(&tmp, h.project.path().join("huge.glb")).unwrap();
    let error = failed_error(&h).await;
    assert!(error.contains("over the limit"), "{error}");
    assert!(error.contains("huge.glb"), "{error}");
    assert!(
        !error.contains(h.project.path().to_str().unwrap()),
        "{error}"
    );
    tokio::time::sleep(Duration::from_millis(10)).await;
    h.stop().await;
}
