//! glTF/GLB import, as `kiln bake` and the daemon run it: `scene::import_bytes` on any bytes,
//! then, for a level that imports, what the bake does next with it (atlas layout, content
//! digests, seam search).
//!
//! Property: no input panics; every failure is a `scene::Error`.
//!
//! The level sits in an empty folder, so relative URIs name missing files. Inputs whose URIs
//! could reach a device or process file (`/dev/zero` would allocate without end, `/dev/stdin`
//! would block) are skipped: confining URIs to the project is item 1 of issue 17, with its own
//! tests; here it would only turn the run into out-of-memory or timeout reports.
#![no_main]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

fn level_path() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("kiln-fuzz-gltf-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temporary folder");
        dir.join("level.gltf")
    })
}

/// Byte patterns that could spell a path into `/dev`, `/proc` or `/sys`, escaped or not.
const SKIPPED: &[&[u8]] = &[
    b"/dev", b"/proc", b"/sys", b"%2f", b"%2F", b"%64", b"%70", b"%73", b"\\/", b"\\u",
];

fuzz_target!(|data: &[u8]| {
    if SKIPPED
        .iter()
        .any(|p| data.windows(p.len()).any(|w| w == *p))
    {
        return;
    }
    let Ok(level) = scene::import_bytes(data, level_path(), scene::LevelSettings::default()) else {
        return;
    };
    let layout = scene::layout(&level);
    let _ = scene::digest(&level);
    let _ = stitch::find_seams(&level, &layout, &stitch::StitchSettings::default());
});
