//! Several threads and several processes on one store folder.

mod common;

use std::process::Command;

use cas::{Digest, Store};
use common::noise;

/// Blobs every writer puts (so puts of the same blob race) and blobs only writer `id` puts.
fn shared_blobs() -> Vec<Vec<u8>> {
    (0..12)
        .map(|i| noise(1000 + 37_000 * i, 1000 + i as u64))
        .collect()
}

fn own_blobs(id: u64) -> Vec<Vec<u8>> {
    (0..6)
        .map(|i| noise(5000 + 20_000 * i, 2000 + 100 * id + i as u64))
        .collect()
}

/// One writer's work: put shared and own blobs (in an order that depends on `id`, so writers
/// collide on different blobs), reading each back at once.
fn work(root: &std::path::Path, id: u64) {
    let store = Store::open(root).unwrap();
    let mut blobs = shared_blobs();
    let shift = id as usize % blobs.len();
    blobs.rotate_left(shift);
    blobs.extend(own_blobs(id));
    for (i, data) in blobs.iter().enumerate() {
        let d = if i % 2 == 0 {
            store.put(data)
        } else {
            store.put_reader(&data[..])
        }
        .unwrap();
        assert_eq!(d, Digest::of(data));
        assert_eq!(&store.get(&d).unwrap(), data);
    }
}

fn check_consistent(root: &std::path::Path, writers: std::ops::Range<u64>) {
    let store = Store::open(root).unwrap();
    let report = store.verify().unwrap();
    assert!(report.is_clean(), "{report:?}");
    let expected = shared_blobs().len() as u64 + 6 * (writers.end - writers.start);
    assert_eq!(report.blobs_checked, expected);
    let stats = store.stats().unwrap();
    assert_eq!(stats.blob_count, expected);
    assert_eq!(
        stats.temp_files, 0,
        "every temp file was renamed or removed"
    );
    for id in writers {
        for data in shared_blobs().iter().chain(&own_blobs(id)) {
            assert_eq!(&store.get(&Digest::of(data)).unwrap(), data);
        }
    }
}

#[test]
fn threads_with_separate_handles_leave_a_consistent_store() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("cache");
    std::thread::scope(|s| {
        for id in 0..6 {
            let root = &root;
            s.spawn(move || work(root, id));
        }
    });
    check_consistent(&root, 0..6);
}

const CHILD_ENV: &str = "CAS_TEST_CHILD";

/// Runs as the parent normally; when started by itself with `CAS_TEST_CHILD=<root>:<id>` it
/// plays one child writer instead. Two children and the parent write at the same time.
#[test]
fn child_processes_writing_one_folder_leave_a_consistent_store() {
    if let Ok(spec) = std::env::var(CHILD_ENV) {
        let (root, id) = spec.rsplit_once(':').unwrap();
        work(std::path::Path::new(root), id.parse().unwrap());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("cache");
    let exe = std::env::current_exe().unwrap();
    let children: Vec<_> = (1..3)
        .map(|id| {
            Command::new(&exe)
                .args([
                    "--exact",
                    "child_processes_writing_one_folder_leave_a_consistent_store",
                    "--test-threads=1",
                ])
                .env(CHILD_ENV, format!("{}:{id}", root.display()))
                .spawn()
                .unwrap()
        })
        .collect();
    work(&root, 0);
    for mut child in children {
        assert!(child.wait().unwrap().success(), "a child writer failed");
    }
    check_consistent(&root, 0..3);
}
