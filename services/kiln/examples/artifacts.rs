//! Issue 14's artifact benchmark: what decoding a job's artifact costs next to making it again.
//!
//! `cargo run --release -p kiln --example artifacts [LEVEL.gltf ...]`
//!
//! For each level (default: the largest real level we have, `ReciprocatingSaw`, 198,470
//! triangles, with and without generated lightmap UVs; `2CylinderEngine`, 110,336 triangles;
//! the bundled Cornell box), one row per artifact:
//! - `scene`: `scene::import_with` of the glTF (parse, accessors, textures, and lightmap UV
//!   generation where the level has none) against `kiln.scene` encode and decode;
//! - `layout`: `atlas::layout` against `kiln.layout` encode and decode;
//! - `raster`: `texel::rasterize_page` of the largest page against `kiln.raster` encode and
//!   decode.
//!
//! Times are the median of 3 runs on the calling thread (rasterizing on a 1-thread pool),
//! sizes are the artifact's bytes and what the CAS stores of them (zstd).

use std::path::{Path, PathBuf};
use std::time::Instant;

use kiln::artifact::{Codec, LAYOUT, RASTER, SCENE};
use serde::{Serialize, de::DeserializeOwned};

fn median<T>(mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..3 {
        let t = Instant::now();
        let v = f();
        times.push(t.elapsed().as_secs_f64());
        last = Some(v);
    }
    times.sort_by(f64::total_cmp);
    (times[1], last.expect("3 runs"))
}

fn row<T: Serialize + DeserializeOwned>(
    level: &str,
    what: &str,
    codec: Codec,
    make_s: f64,
    value: &T,
    store: &cas::Store,
) -> anyhow::Result<()> {
    let (enc, bytes) = median(|| codec.encode(value).expect("encodes"));
    let (dec, _) = median(|| codec.decode::<T>(&bytes).expect("decodes"));
    let d = store.put(&bytes)?;
    let stored = std::fs::metadata(store.blob_path(&d))?.len();
    println!(
        "| {level} | {what} | {:.1} | {:.1} | {:.1} | {:.0}x | {:.2} | {:.2} |",
        make_s * 1e3,
        enc * 1e3,
        dec * 1e3,
        make_s / dec,
        bytes.len() as f64 / 1e6,
        stored as f64 / 1e6,
    );
    Ok(())
}

/// A copy of the level's folder with `sidecar` beside the level (the shared data is
/// read-only), and the copied level's path.
fn staged(src: &Path, sidecar: &str, into: &Path) -> anyhow::Result<PathBuf> {
    for e in std::fs::read_dir(src.parent().unwrap_or(Path::new(".")))? {
        let e = e?;
        if e.file_type()?.is_file() {
            std::fs::copy(e.path(), into.join(e.file_name()))?;
        }
    }
    let path = into.join(src.file_name().unwrap_or_default());
    std::fs::write(scene::settings::sidecar_path(&path), sidecar)?;
    Ok(path)
}

fn main() -> anyhow::Result<()> {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/gltf/large");
    let args: Vec<String> = std::env::args().skip(1).collect();
    let tmp = tempfile::tempdir()?;
    let cornell = tmp.path().join("cornell");
    kiln::example::write_project(&cornell)?;
    let mut levels: Vec<(String, PathBuf, &str)> = Vec::new();
    if args.is_empty() {
        let saw = data.join("ReciprocatingSaw/ReciprocatingSaw.gltf");
        levels.push((
            "ReciprocatingSaw, no UVs made".into(),
            saw.clone(),
            "[import]\ngenerate_lightmap_uvs = \"never\"\n",
        ));
        levels.push(("ReciprocatingSaw, UVs made".into(), saw, ""));
        levels.push((
            "2CylinderEngine, UVs made".into(),
            data.join("2CylinderEngine/2CylinderEngine.gltf"),
            "",
        ));
    } else {
        for a in &args {
            levels.push((a.clone(), PathBuf::from(a), ""));
        }
    }
    let store = cas::Store::open(tmp.path().join("cas"))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    println!(
        "| level | artifact | make (ms) | encode (ms) | decode (ms) | make / decode | bytes (MB) | stored (MB) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut all: Vec<(String, PathBuf)> = Vec::new();
    for (i, (name, src, sidecar)) in levels.iter().enumerate() {
        let dir = tmp.path().join(format!("level{i}"));
        std::fs::create_dir_all(&dir)?;
        all.push((name.clone(), staged(src, sidecar, &dir)?));
    }
    all.push(("Cornell box".into(), cornell.join("cornell.gltf")));
    for (name, path) in all {
        let (import_s, mut level) = median(|| {
            scene::import_with(
                &path,
                &scene::FileAccess::level_folder(&path).expect("folder"),
            )
            .expect("imports")
        });
        level.files.clear();
        level.settings.stages.clear();
        let name = format!("{name} ({} triangles)", level.triangle_count());
        row(&name, "scene", SCENE, import_s, &level, &store)?;
        let (layout_s, layout) = median(|| atlas::layout(&level));
        row(&name, "layout", LAYOUT, layout_s, &layout, &store)?;
        if let Some(p) = (0..layout.pages.len())
            .max_by_key(|&p| layout.pages[p].width as u64 * layout.pages[p].height as u64)
        {
            let (raster_s, raster) =
                median(|| pool.install(|| texel::rasterize_page(&level, &layout, p)));
            let page = &layout.pages[p];
            let what = format!("raster {}x{}", page.width, page.height);
            row(&name, &what, RASTER, raster_s, &raster, &store)?;
        }
    }
    Ok(())
}
