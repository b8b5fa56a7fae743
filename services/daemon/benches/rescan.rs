//! Benchmarks of the daemon's file-side work.

use std::path::PathBuf;

use daemon::level;

fn main() {
    divan::main();
}

/// A project of `n` levels (64 KiB each, a quarter of them in a sub-folder) with one 256 KiB
/// buffer each.
fn project(n: usize) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().canonicalize().unwrap();
    std::fs::create_dir_all(root.join("sub")).unwrap();
    for i in 0..n {
        let folder = if i % 4 == 0 {
            root.join("sub")
        } else {
            root.clone()
        };
        let level: Vec<u8> = (0..64 * 1024).map(|j| (i * 31 + j) as u8).collect();
        std::fs::write(folder.join(format!("level{i}.gltf")), &level).unwrap();
        std::fs::write(
            folder.join(format!("level{i}.bin")),
            vec![i as u8; 256 * 1024],
        )
        .unwrap();
    }
    (dir, root)
}

/// A no-op rescan of 100 levels: walk the project and re-hash every level with its buffer and
/// (absent) sidecar, which is what the daemon does at start and after lost watcher events when
/// nothing changed. Its cost bounds how long a restart takes before the daemon is idle.
#[divan::bench(sample_count = 20)]
fn noop_rescan_100_levels(bencher: divan::Bencher) {
    let (_dir, root) = project(100);
    bencher.bench_local(|| {
        let levels = level::scan_levels(&root, false).unwrap();
        let mut digests = Vec::with_capacity(levels.len());
        for l in &levels {
            let deps = vec![
                l.clone(),
                l.with_extension("bin"),
                l.with_extension("kiln.toml"),
            ];
            digests.push(level::inputs_digest(&root, &deps, u64::MAX).unwrap().0);
        }
        divan::black_box(digests)
    });
}
