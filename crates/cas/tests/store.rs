//! Blob store behaviour: round trips, idempotence, corruption, temp files, layout versions.

mod common;

use std::fs;
use std::io::{Read, Write};
use std::time::{Duration, SystemTime};

use cas::{ErrorKind, GcOptions, Store, StoreOptions};
use common::{noise, smooth_floats};

fn store() -> (tempfile::TempDir, Store) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path().join("cache")).unwrap();
    (dir, store)
}

/// Sizes around the 256 KiB streaming chunk and a multi-MiB blob.
fn samples() -> Vec<Vec<u8>> {
    vec![
        Vec::new(),
        b"x".to_vec(),
        noise(4096, 1),
        noise(256 * 1024, 2),
        noise(256 * 1024 + 1, 3),
        smooth_floats(1 << 20), // 4 MiB, compressible
        noise(3 << 20, 4),      // 3 MiB, incompressible
    ]
}

#[test]
fn put_get_round_trips_and_names_blobs_by_blake3() {
    let (_dir, store) = store();
    for data in samples() {
        let d = store.put(&data).unwrap();
        // The name is BLAKE3 of the uncompressed bytes, whatever the compression.
        assert_eq!(d.as_bytes(), blake3::hash(&data).as_bytes());
        assert!(store.contains(&d));
        assert_eq!(store.len_of(&d).unwrap(), data.len() as u64);
        assert_eq!(store.get(&d).unwrap(), data);
    }
}

#[test]
fn streaming_put_and_read_round_trip_and_match_put() {
    let (dir, store) = store();
    let other = Store::open(dir.path().join("other")).unwrap();
    for (i, data) in samples().into_iter().enumerate() {
        let d = store.put_reader(&data[..]).unwrap();
        assert_eq!(d, cas::Digest::of(&data));
        let mut reader = store.reader(&d).unwrap();
        assert_eq!(reader.len(), data.len() as u64);
        let mut back = Vec::new();
        reader.read_to_end(&mut back).unwrap();
        assert_eq!(back, data);

        // put_file streams a file on disk.
        let path = dir.path().join(format!("input{i}"));
        fs::write(&path, &data).unwrap();
        assert_eq!(store.put_file(&path).unwrap(), d);

        // `put` of the same bytes in another store writes a byte-identical file: the encoder
        // settings depend only on the bytes, not on which API delivered them.
        assert_eq!(other.put(&data).unwrap(), d);
        assert_eq!(
            fs::read(store.blob_path(&d)).unwrap(),
            fs::read(other.blob_path(&d)).unwrap()
        );
    }
}

#[test]
fn blob_file_is_a_plain_zstd_stream_with_the_documented_header() {
    let (_dir, store) = store();
    let data = b"texel ".repeat(5000);
    let d = store.put(&data).unwrap();
    let file = fs::read(store.blob_path(&d)).unwrap();
    // Header: skippable-frame magic 0x184D2A5B, payload 16, "kcas", format 1, length.
    assert_eq!(&file[0..4], &0x184D_2A5Bu32.to_le_bytes());
    assert_eq!(&file[8..12], b"kcas");
    assert_eq!(&file[16..24], &(data.len() as u64).to_le_bytes());
    assert_eq!(zstd::decode_all(&file[..]).unwrap(), data);
    assert!(
        file.len() < data.len() / 20,
        "a repeated word must compress: it is stored with zstd"
    );
}

#[test]
fn get_range_returns_exactly_the_requested_bytes() {
    let (_dir, store) = store();
    let data = noise(700 * 1024, 9);
    let d = store.put(&data).unwrap();
    let n = data.len() as u64;
    // Ranges inside one chunk, across the 256 KiB chunk boundary, empty, and to the very end.
    for (start, len) in [
        (0, 10),
        (262_140, 10),
        (5, 600_000),
        (n, 0),
        (n - 1, 1),
        (0, n),
    ] {
        let got = store.get_range(&d, start, len).unwrap();
        assert_eq!(
            got,
            &data[start as usize..(start + len) as usize],
            "{start}+{len}"
        );
    }
    for (start, len) in [(n, 1), (0, n + 1), (u64::MAX, 2)] {
        let e = store.get_range(&d, start, len).unwrap_err();
        assert_eq!(e.kind(), &ErrorKind::InvalidRange, "{e}");
    }
}

#[test]
fn put_is_idempotent() {
    let (_dir, store) = store();
    let data = noise(10_000, 5);
    let a = store.put(&data).unwrap();
    let first = fs::read(store.blob_path(&a)).unwrap();
    let b = store.put(&data).unwrap();
    let c = store.put_reader(&data[..]).unwrap();
    assert_eq!((a, a), (b, c));
    assert_eq!(fs::read(store.blob_path(&a)).unwrap(), first);
    let stats = store.stats().unwrap();
    assert_eq!(stats.blob_count, 1);
    assert_eq!(stats.uncompressed_bytes, 10_000);
    assert_eq!(
        stats.temp_files, 0,
        "no temp file may be left behind by a put"
    );
}

#[test]
fn missing_blob_is_not_found() {
    let (_dir, store) = store();
    let d = cas::Digest::of(b"never stored");
    assert!(!store.contains(&d));
    assert_eq!(store.get(&d).unwrap_err().kind(), &ErrorKind::NotFound);
    assert_eq!(store.len_of(&d).unwrap_err().kind(), &ErrorKind::NotFound);
    assert_eq!(store.reader(&d).unwrap_err().kind(), &ErrorKind::NotFound);
}

#[test]
fn expected_digest_mismatch_stores_nothing() {
    let (_dir, store) = store();
    let claimed = cas::Digest::of(b"what the worker said");
    let e = store
        .put_reader_expecting(&b"what it sent"[..], &claimed)
        .unwrap_err();
    assert_eq!(e.kind(), &ErrorKind::DigestMismatch);
    assert!(e.to_string().contains(&claimed.to_string()));
    assert!(!store.contains(&claimed));
    assert_eq!(store.stats().unwrap().blob_count, 0);
    store
        .put_reader_expecting(&b"ok"[..], &cas::Digest::of(b"ok"))
        .unwrap();
}

/// Flips one byte of a stored blob file.
fn flip(path: &std::path::Path, offset: usize) {
    let mut bytes = fs::read(path).unwrap();
    bytes[offset] ^= 0x40;
    fs::write(path, bytes).unwrap();
}

#[test]
fn flipped_byte_is_detected_on_get_and_quarantined() {
    let (_dir, store) = store();
    let data = noise(50_000, 6);
    // Flip inside the compressed payload, in the length field of the header, and in the magic.
    for offset in [24 + 25_000, 16, 0] {
        let d = store.put(&data).unwrap();
        let path = store.blob_path(&d);
        flip(&path, offset);
        let e = store.get(&d).unwrap_err();
        assert_eq!(e.kind(), &ErrorKind::Corrupt, "offset {offset}: {e}");
        assert_eq!(e.digest(), Some(d));
        assert_eq!(e.path(), Some(path.as_path()));
        assert!(e.to_string().contains(&d.to_string()) && e.to_string().contains("quarantine"));
        // Never served again: the file moved to quarantine.
        assert!(!store.contains(&d));
        assert_eq!(store.get(&d).unwrap_err().kind(), &ErrorKind::NotFound);
    }
    let stats = store.stats().unwrap();
    assert_eq!((stats.blob_count, stats.quarantined_files), (0, 3));
    // A fresh put heals the store.
    let d = store.put(&data).unwrap();
    assert_eq!(store.get(&d).unwrap(), data);
}

#[test]
fn flipped_byte_fails_the_streaming_reader_and_range_reads() {
    let (_dir, store) = store();
    let data = smooth_floats(300_000);
    let d = store.put(&data).unwrap();
    let len = fs::metadata(store.blob_path(&d)).unwrap().len() as usize;
    flip(&store.blob_path(&d), len / 2);
    let mut out = Vec::new();
    let e = store.reader(&d).unwrap().read_to_end(&mut out).unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
    let inner = e.into_inner().unwrap().downcast::<cas::Error>().unwrap();
    assert_eq!(inner.kind(), &ErrorKind::Corrupt);
    assert!(!store.contains(&d));

    let d = store.put(&data).unwrap();
    flip(&store.blob_path(&d), len / 2);
    assert_eq!(
        store.get_range(&d, 0, 4).unwrap_err().kind(),
        &ErrorKind::Corrupt
    );
}

#[test]
fn verify_reports_corrupt_blobs_in_digest_order_and_quarantines_them() {
    let (_dir, store) = store();
    let digests: Vec<_> = (0..6)
        .map(|i| store.put(&noise(20_000, 100 + i)).unwrap())
        .collect();
    let clean = store.verify().unwrap();
    assert!(clean.is_clean());
    assert_eq!((clean.blobs_checked, clean.bytes_checked), (6, 120_000));

    let mut bad = vec![digests[4], digests[1], digests[3]];
    for d in &bad {
        flip(&store.blob_path(d), 24 + 10_000);
    }
    let report = store.verify().unwrap();
    bad.sort();
    let found: Vec<_> = report.corrupt_blobs.iter().map(|c| c.digest).collect();
    assert_eq!(
        found, bad,
        "corrupt blobs are listed once each, sorted by digest"
    );
    assert!(
        report
            .corrupt_blobs
            .iter()
            .all(|c| c.quarantined_to.as_ref().unwrap().exists())
    );
    assert!(bad.iter().all(|d| !store.contains(d)));
    let again = store.verify().unwrap();
    assert!(again.is_clean());
    assert_eq!(again.blobs_checked, 3);
}

#[test]
fn leftover_temp_file_is_never_read_and_is_cleaned_after_the_grace_period() {
    let (_dir, store) = store();
    let data = noise(1000, 7);
    let d = cas::Digest::of(&data);
    // A crashed writer's temp file, even one that happens to carry a digest's name.
    let tmp = store.root().join("tmp");
    let stale = tmp.join(d.to_hex());
    fs::File::create(&stale)
        .unwrap()
        .write_all(b"partial")
        .unwrap();
    assert!(!store.contains(&d));
    assert_eq!(store.get(&d).unwrap_err().kind(), &ErrorKind::NotFound);
    assert_eq!(store.stats().unwrap().blob_count, 0);
    assert!(store.verify().unwrap().blobs_checked == 0);

    let grace = Duration::from_secs(600);
    let options = GcOptions {
        temp_grace: grace,
        ..GcOptions::default()
    };
    assert_eq!(
        store.gc(&options).unwrap().temps_cleaned,
        0,
        "young temp files are kept"
    );
    assert!(stale.exists());

    let old = SystemTime::now() - 2 * grace;
    fs::File::options()
        .write(true)
        .open(&stale)
        .unwrap()
        .set_modified(old)
        .unwrap();
    let report = store.gc(&options).unwrap();
    assert_eq!((report.temps_cleaned, report.temp_bytes_freed), (1, 7));
    assert!(!stale.exists());
    assert_eq!(store.put(&data).unwrap(), d);
    assert_eq!(store.get(&d).unwrap(), data);
}

#[test]
fn unknown_layout_version_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("cache");
    Store::open(&root).unwrap();
    assert_eq!(
        fs::read_to_string(root.join("LAYOUT")).unwrap(),
        "kiln-cas layout 1\n"
    );
    Store::open(&root).unwrap(); // reopening is fine
    fs::write(root.join("LAYOUT"), "kiln-cas layout 2\n").unwrap();
    let e = Store::open(&root).unwrap_err();
    assert_eq!(e.kind(), &ErrorKind::UnsupportedLayout);
    assert!(e.to_string().contains("layout 2"), "{e}");
    fs::write(root.join("LAYOUT"), "garbage").unwrap();
    assert_eq!(
        Store::open(&root).unwrap_err().kind(),
        &ErrorKind::UnsupportedLayout
    );
}

#[test]
fn invalid_zstd_level_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    for level in [0, 23, i32::MIN] {
        let e = Store::open_with(dir.path(), &StoreOptions { zstd_level: level }).unwrap_err();
        assert_eq!(e.kind(), &ErrorKind::InvalidOption);
    }
    let fast = Store::open_with(dir.path(), &StoreOptions { zstd_level: -1 }).unwrap();
    let d = fast.put(b"fast").unwrap();
    // Another handle with another level reads it: the level is not part of the format.
    assert_eq!(Store::open(dir.path()).unwrap().get(&d).unwrap(), b"fast");
}

#[test]
fn stores_filled_in_different_orders_hold_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let a = Store::open(dir.path().join("a")).unwrap();
    let b = Store::open(dir.path().join("b")).unwrap();
    let blobs: Vec<_> = (0..8).map(|i| noise(1000 * i + 1, i as u64)).collect();
    let da: Vec<_> = blobs.iter().map(|x| a.put(x).unwrap()).collect();
    let db: Vec<_> = blobs.iter().rev().map(|x| b.put(x).unwrap()).collect();
    assert!(da.iter().eq(db.iter().rev()));
    for d in &da {
        assert_eq!(
            fs::read(a.blob_path(d)).unwrap(),
            fs::read(b.blob_path(d)).unwrap()
        );
    }
    assert_eq!(a.stats().unwrap(), b.stats().unwrap());
    assert_eq!(a.verify().unwrap(), b.verify().unwrap());
}
