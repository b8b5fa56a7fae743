//! The watcher's cheap dependency scan, `scene::dependencies`: GLB split and JSON only, run on
//! every file event. The bytes are written to a level file first, since the scan reads a path.
//! Every URI goes through the confinement rule's lexical check (`scene::files`, no file named by a
//! URI is opened), so absolute and `../` URIs are `ErrorKind::Outside` errors; no input is
//! filtered.
//!
//! Property: no input panics; every failure is a `scene::Error`; a scan that succeeds lists the
//! level itself, sorted and without duplicates.
#![no_main]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

fn level_path() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("kiln-fuzz-deps-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temporary folder");
        dir.join("level.glb")
    })
}

fuzz_target!(|data: &[u8]| {
    let path = level_path();
    std::fs::write(path, data).expect("write the level");
    if let Ok(files) = scene::dependencies(path) {
        assert!(
            files.contains(&path.to_path_buf()),
            "the level itself is listed"
        );
        assert!(
            files.windows(2).all(|w| w[0] < w[1]),
            "sorted, no duplicates"
        );
    }
});
