//! Action cache and eviction: records only hit with their outputs, LRU order, pins.

mod common;

use std::collections::BTreeSet;
use std::fs;
use std::path::Path;
use std::time::{Duration, SystemTime};

use cas::{ActionRecord, Digest, ErrorKind, GcOptions, Store};
use common::noise;

fn store() -> (tempfile::TempDir, Store) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path().join("cache")).unwrap();
    (dir, store)
}

fn set_mtime(path: &Path, secs_ago: u64) {
    let t = SystemTime::now() - Duration::from_secs(secs_ago);
    fs::File::open(path).unwrap().set_modified(t).unwrap();
}

fn size(path: &Path) -> u64 {
    fs::metadata(path).unwrap().len()
}

fn record(outputs: &[(&str, Digest)]) -> ActionRecord {
    ActionRecord {
        outputs: outputs.iter().map(|(n, d)| (n.to_string(), *d)).collect(),
        stats: serde_json::json!({ "samples": 256, "rmse": 0.01 }),
        duration_ms: 42,
        created_unix_ms: 1_700_000_000_000,
    }
}

#[test]
fn action_record_round_trips_only_while_its_outputs_exist() {
    let (_dir, store) = store();
    let a = store.put(b"irradiance").unwrap();
    let b = store.put(b"direction").unwrap();
    let key = Digest::of(b"job");
    assert_eq!(store.get_action(&key).unwrap(), None);
    let rec = record(&[("a.exr", a), ("b.exr", b)]);
    store.put_action(&key, &rec).unwrap();
    assert_eq!(store.get_action(&key).unwrap(), Some(rec.clone()));
    // Reopening (another process, a restart) sees the same record.
    let reopened = Store::open(store.root()).unwrap();
    assert_eq!(reopened.get_action(&key).unwrap(), Some(rec));

    // One output gone: the record is a miss, not a half answer.
    fs::remove_file(store.blob_path(&b)).unwrap();
    assert_eq!(store.get_action(&key).unwrap(), None);
    assert_eq!(store.verify().unwrap().dangling_actions, vec![key]);
    // gc drops the dangling record.
    let report = store.gc(&GcOptions::default()).unwrap();
    assert_eq!(report.actions_removed, 1);
    assert_eq!(store.stats().unwrap().action_count, 0);
}

#[test]
fn put_action_refuses_missing_outputs() {
    let (_dir, store) = store();
    let missing = Digest::of(b"not stored");
    let e = store
        .put_action(&Digest::of(b"job"), &record(&[("out", missing)]))
        .unwrap_err();
    assert_eq!(e.kind(), &ErrorKind::MissingOutput);
    assert!(e.to_string().contains("\"out\"") && e.to_string().contains(&missing.to_string()));
    assert_eq!(store.stats().unwrap().action_count, 0);
}

#[test]
fn corrupt_action_record_is_quarantined() {
    let (_dir, store) = store();
    let a = store.put(b"x").unwrap();
    let key = Digest::of(b"job");
    store.put_action(&key, &record(&[("a", a)])).unwrap();
    let path = store
        .root()
        .join("actions")
        .join(&key.to_hex()[..2])
        .join(format!("{key}.json"));
    assert!(path.is_file(), "documented record path");
    let other = Digest::of(b"other job");
    // A record copied under the wrong key, then plain garbage.
    let text = fs::read_to_string(&path).unwrap();
    for bad in [
        text.replace(&key.to_hex(), &other.to_hex()),
        "{not json".to_string(),
    ] {
        fs::write(&path, bad).unwrap();
        let e = store.get_action(&key).unwrap_err();
        assert_eq!(e.kind(), &ErrorKind::Corrupt, "{e}");
        assert!(!path.exists());
        assert_eq!(store.get_action(&key).unwrap(), None);
        store.put_action(&key, &record(&[("a", a)])).unwrap();
    }
}

#[test]
fn action_record_json_is_deterministic() {
    let (_dir, store) = store();
    let a = store.put(b"a").unwrap();
    let b = store.put(b"b").unwrap();
    let key = Digest::of(b"job");
    // Same outputs inserted in a different order serialize to the same bytes (BTreeMap).
    let path = store
        .root()
        .join("actions")
        .join(&key.to_hex()[..2])
        .join(format!("{key}.json"));
    store
        .put_action(&key, &record(&[("z", a), ("m", b)]))
        .unwrap();
    let first = fs::read(&path).unwrap();
    store
        .put_action(&key, &record(&[("m", b), ("z", a)]))
        .unwrap();
    assert_eq!(fs::read(&path).unwrap(), first);
    let text = String::from_utf8(first).unwrap();
    assert!(text.starts_with("{\"format\":1,\"key\":\""), "{text}");
    assert!(text.find("\"m\"").unwrap() < text.find("\"z\"").unwrap());
}

#[test]
fn gc_evicts_least_recently_used_and_get_counts_as_use() {
    let (_dir, store) = store();
    let blobs: Vec<Digest> = (0..3)
        .map(|i| store.put(&noise(10_000, i)).unwrap())
        .collect();
    let [a, b, c] = [blobs[0], blobs[1], blobs[2]];
    // Written long ago in the order a, b, c ...
    set_mtime(&store.blob_path(&a), 300);
    set_mtime(&store.blob_path(&b), 200);
    set_mtime(&store.blob_path(&c), 100);
    // ... then a is read, which makes it the most recently used.
    store.get(&a).unwrap();

    let total = store.stats().unwrap().stored_bytes;
    let cap = total - 1; // one blob must go: the least recently used, b
    // A new handle (as after a restart) sees the same use times: they live on disk.
    let report = Store::open(store.root())
        .unwrap()
        .gc(&GcOptions {
            max_bytes: cap,
            ..GcOptions::default()
        })
        .unwrap();
    assert_eq!(report.removed_blobs, vec![b]);
    assert_eq!(report.bytes_freed, total - report.bytes_after);
    assert!(report.bytes_after <= cap);
    assert!(store.contains(&a) && store.contains(&c) && !store.contains(&b));

    // Every read path records use: after reading c through a range, a is the oldest.
    set_mtime(&store.blob_path(&a), 50);
    set_mtime(&store.blob_path(&c), 60);
    store.get_range(&c, 0, 1).unwrap();
    let report = store.gc(&GcOptions {
        max_bytes: size(&store.blob_path(&c)),
        ..GcOptions::default()
    });
    assert_eq!(report.unwrap().removed_blobs, vec![a]);
}

#[test]
fn gc_under_the_cap_removes_nothing() {
    let (_dir, store) = store();
    for i in 0..4 {
        store.put(&noise(5000, i)).unwrap();
    }
    let before = store.stats().unwrap();
    let report = store.gc(&GcOptions {
        max_bytes: before.stored_bytes,
        ..GcOptions::default()
    });
    let report = report.unwrap();
    assert!(report.removed_blobs.is_empty());
    assert_eq!(
        (report.bytes_freed, report.bytes_after),
        (0, before.stored_bytes)
    );
    assert_eq!(store.stats().unwrap(), before);
}

#[test]
fn pinned_blobs_survive_even_past_the_cap() {
    let (_dir, store) = store();
    let blobs: Vec<Digest> = (0..5)
        .map(|i| store.put(&noise(8000, 10 + i)).unwrap())
        .collect();
    // The pinned blobs are also the least recently used: LRU alone would take them first.
    for (i, d) in blobs.iter().enumerate() {
        set_mtime(&store.blob_path(d), 1000 - 100 * i as u64);
    }
    let pins: BTreeSet<Digest> = [blobs[0], blobs[1]].into();
    let pinned_bytes: u64 = pins.iter().map(|d| size(&store.blob_path(d))).sum();
    let report = store.gc(&GcOptions {
        max_bytes: 0,
        pins: pins.clone(),
        ..GcOptions::default()
    });
    let report = report.unwrap();
    // Everything unpinned goes, oldest first; the pinned bytes alone exceed the cap of 0.
    assert_eq!(report.removed_blobs, blobs[2..].to_vec());
    assert_eq!(
        (report.bytes_after, report.pinned_bytes),
        (pinned_bytes, pinned_bytes)
    );
    assert!(pins.iter().all(|d| store.get(d).is_ok()));
}

#[test]
fn pinning_an_action_key_keeps_the_record_and_its_outputs() {
    let (_dir, store) = store();
    let out1 = store.put(&noise(3000, 20)).unwrap();
    let out2 = store.put(&noise(3000, 21)).unwrap();
    let loose = store.put(&noise(3000, 22)).unwrap();
    let shared = store.put(&noise(3000, 23)).unwrap();
    let pinned_job = Digest::of(b"pinned job");
    let outputs_pinned_job = Digest::of(b"job whose outputs are pinned");
    let doomed_job = Digest::of(b"job using an unpinned blob");
    store
        .put_action(&pinned_job, &record(&[("1", out1), ("2", out2)]))
        .unwrap();
    store
        .put_action(&outputs_pinned_job, &record(&[("s", shared)]))
        .unwrap();
    store
        .put_action(&doomed_job, &record(&[("l", loose), ("s", shared)]))
        .unwrap();

    let pins: BTreeSet<Digest> = [pinned_job, shared].into();
    let report = store
        .gc(&GcOptions {
            max_bytes: 0,
            pins,
            ..GcOptions::default()
        })
        .unwrap();
    assert_eq!(report.removed_blobs, vec![loose]);
    // The doomed record named the evicted blob, so it went with it.
    assert_eq!(report.actions_removed, 1);
    assert!(store.get_action(&pinned_job).unwrap().is_some());
    assert!(store.get_action(&outputs_pinned_job).unwrap().is_some());
    assert_eq!(store.get_action(&doomed_job).unwrap(), None);
    assert_eq!(store.stats().unwrap().action_count, 2);
}

#[test]
fn action_hit_refreshes_its_outputs_for_lru() {
    let (_dir, store) = store();
    let used = store.put(&noise(4000, 30)).unwrap();
    let unused = store.put(&noise(4000, 31)).unwrap();
    let key = Digest::of(b"job");
    store.put_action(&key, &record(&[("o", used)])).unwrap();
    let record_path = store
        .root()
        .join("actions")
        .join(&key.to_hex()[..2])
        .join(format!("{key}.json"));
    set_mtime(&store.blob_path(&used), 500);
    set_mtime(&record_path, 500);
    set_mtime(&store.blob_path(&unused), 400);
    assert!(store.get_action(&key).unwrap().is_some());
    let keep = size(&store.blob_path(&used)) + size(&record_path);
    let report = store
        .gc(&GcOptions {
            max_bytes: keep,
            ..GcOptions::default()
        })
        .unwrap();
    assert_eq!(report.removed_blobs, vec![unused]);
    assert!(store.get_action(&key).unwrap().is_some());
}
