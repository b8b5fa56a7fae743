//! Throughput of the blob store on lightmap-like data (smooth f32 with Monte Carlo noise).
//!
//! ```text
//! cargo bench -p cas --bench store
//! ```
//!
//! The store lives in a temp folder on the machine's disk, so `put` includes the two fsyncs
//! (file and folder) a real cache pays.

use std::hint::black_box;

use cas::{Digest, Store, StoreOptions};
use divan::Bencher;
use divan::counter::BytesCount;

fn main() {
    divan::main();
}

/// 4 KiB (a manifest or a small chart), 1 MiB (a preview page), 64 MiB (a final-quality page).
const SIZES: &[usize] = &[4 << 10, 1 << 20, 64 << 20];

/// Smooth irradiance-like f32 values with 2 % deterministic noise, as baked lightmaps look.
fn lightmap(len: usize) -> Vec<u8> {
    let mut state = 7u64;
    (0..len / 4)
        .flat_map(|i| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            let noise = (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
            let smooth = 1.0 + 0.5 * (i as f32 * 0.0007).sin();
            (smooth * (1.0 + 0.04 * noise)).to_le_bytes()
        })
        .collect()
}

fn temp_store(level: i32) -> (tempfile::TempDir, Store) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open_with(dir.path(), &StoreOptions { zstd_level: level }).unwrap();
    (dir, store)
}

/// `put` of a blob that is not yet stored: hash + compress + write + fsync + rename. The blob
/// is deleted before each iteration (untimed) so the idempotent fast path is not measured.
#[divan::bench(args = SIZES, max_time = 3)]
fn put(bencher: Bencher, len: usize) {
    let (_dir, store) = temp_store(cas::DEFAULT_ZSTD_LEVEL);
    let data = lightmap(len);
    let path = store.blob_path(&Digest::of(&data));
    bencher
        .counter(BytesCount::new(len))
        .with_inputs(|| {
            let _ = std::fs::remove_file(&path);
        })
        .bench_local_values(|()| black_box(store.put(&data).unwrap()));
}

/// `put_reader`: the streaming path, same work as `put` in 256 KiB chunks.
#[divan::bench(args = SIZES, max_time = 3)]
fn put_reader(bencher: Bencher, len: usize) {
    let (_dir, store) = temp_store(cas::DEFAULT_ZSTD_LEVEL);
    let data = lightmap(len);
    let path = store.blob_path(&Digest::of(&data));
    bencher
        .counter(BytesCount::new(len))
        .with_inputs(|| {
            let _ = std::fs::remove_file(&path);
        })
        .bench_local_values(|()| black_box(store.put_reader(&data[..]).unwrap()));
}

/// `put` of a blob already present: one hash and one stat (the cache-hit path of a job).
#[divan::bench(args = SIZES, max_time = 3)]
fn put_existing(bencher: Bencher, len: usize) {
    let (_dir, store) = temp_store(cas::DEFAULT_ZSTD_LEVEL);
    let data = lightmap(len);
    store.put(&data).unwrap();
    bencher
        .counter(BytesCount::new(len))
        .bench_local(|| black_box(store.put(&data).unwrap()));
}

/// `get`: read + decompress + re-hash (verification is always on).
#[divan::bench(args = SIZES, max_time = 3)]
fn get(bencher: Bencher, len: usize) {
    let (_dir, store) = temp_store(cas::DEFAULT_ZSTD_LEVEL);
    let d = store.put(&lightmap(len)).unwrap();
    bencher
        .counter(BytesCount::new(len))
        .bench_local(|| black_box(store.get(&d).unwrap()));
}

/// `put` of 1 MiB at several zstd levels: the write-side cost of the level choice.
#[divan::bench(args = [-1, 1, 3, 6, 9], max_time = 3)]
fn put_1mib_at_level(bencher: Bencher, level: i32) {
    let (_dir, store) = temp_store(level);
    let data = lightmap(1 << 20);
    let path = store.blob_path(&Digest::of(&data));
    bencher
        .counter(BytesCount::new(data.len()))
        .with_inputs(|| {
            let _ = std::fs::remove_file(&path);
        })
        .bench_local_values(|()| black_box(store.put(&data).unwrap()));
}
