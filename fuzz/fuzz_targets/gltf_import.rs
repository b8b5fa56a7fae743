//! glTF/GLB import, as `kiln bake` and the daemon run it: `scene::import_bytes` on any bytes,
//! then, for a level that imports, what the bake does next with it (atlas layout, content
//! digests, seam search).
//!
//! Property: no input panics; every failure is a `scene::Error`.
//!
//! The level sits in an empty temporary folder of its own, and `import_bytes` confines every URI
//! to that folder's tree (`scene::files`, item 1 of issue 17): relative URIs name missing files,
//! and absolute or `../` URIs (`/dev/zero`, `/proc/self/fd/0`, `%2E%2E/...`, JSON `\/` escapes
//! alike) are refused with `ErrorKind::Outside` before the file they name is looked up. So no input is
//! filtered: any device or process path the fuzzer spells exercises the confinement
//! code, and one that got through would show up as an out-of-memory or timeout report.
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

fuzz_target!(|data: &[u8]| {
    let Ok(level) = scene::import_bytes(data, level_path(), scene::LevelSettings::default()) else {
        return;
    };
    let layout = atlas::layout(&level);
    let _ = scene::digest(&level);
    let _ = stitch::find_seams(&level, &layout, &stitch::StitchSettings::default());
});
