//! Latency of the texel query (`GET /v1/levels/{id}/texel`), before and after it read the
//! published layers only (issue 14, step 2), in one run on the example project (`kiln example`:
//! the Cornell box; preview bake, 1 thread for the bake).
//!
//! `cargo run --release -p kiln --example texel_query`
//!
//! - "before": what the query did until then, per request: decode every EXR layer of the page
//!   in full, import the level again (`Level::load`: glTF, layout, rasters, seams) and list the
//!   stitching points to find the texel's seam membership.
//! - "after, first": `serve::texel_report` with an empty decoded-layer cache (decodes the
//!   page's layers once).
//! - "after, warm": the same query again with the cache filled (the daemon's steady state).
//!
//! Prints the median and the worst of 20 queries at texels spread over the page, and the
//! imports each path ran (`kiln::level::loads`).

use std::time::Instant;

use kiln::level::{BakeOptions, Confine, Level};
use kiln::preset::Preset;
use kiln::serve::{DecodedLayers, texel_report};

fn median_max(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[v.len() - 1])
}

fn main() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    kiln::example::write_project(dir.path())?;
    let path = dir.path().join("cornell.gltf");
    let options = BakeOptions {
        preset: Preset::Preview,
        samples: None,
        bounces: None,
        threads: Some(1),
        confine: Confine::LevelFolder,
    };
    let store = cas::Store::open(dir.path().join("cas"))?;
    let level = Level::load(&path, &options, &store)?;
    let (manifest, _) = kiln::bake::run_level(
        &level,
        &store,
        &pipeline::RunControl::new(),
        &pipeline::NoEvents,
        &|_| {},
    )?;
    let page = &manifest.lightmaps[0];
    let (w, h) = (page.width, page.height);
    let texels: Vec<(u32, u32)> = (0..20u32).map(|i| ((i * 37) % w, (i * 53) % h)).collect();
    println!(
        "Cornell box, page {} ({w}x{h}, {} layers); 20 queries each",
        page.id,
        page.layers.len()
    );
    println!("| path | median (ms) | worst (ms) | imports |");
    println!("|---|---|---|---|");

    // Before: decode every EXR layer and import the level again, per query.
    let loads = kiln::level::loads();
    let mut times = Vec::new();
    for &(x, y) in &texels {
        let t0 = Instant::now();
        for layer in page.layers.values().filter(|l| l.file.ends_with(".exr")) {
            let bytes = store.get(&layer.blake3.parse()?)?;
            let image = formats::exr_from_bytes(
                &bytes,
                formats::Channels::All,
                &formats::ReadLimits::default(),
            )?;
            std::hint::black_box(image.pixel(x as usize, y as usize));
        }
        let again = Level::load(&path, &options, &store)?;
        let t = y * w + x;
        let hits = stitch::stitching_points(&again.seams, &again.stitch)
            .iter()
            .filter(|p| {
                (p.page_a == 0 && p.a.iter().any(|&(i, wt)| i == t && wt > 0.0))
                    || (p.page_b == 0 && p.b.iter().any(|&(i, wt)| i == t && wt > 0.0))
            })
            .count();
        std::hint::black_box(hits);
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let (m, worst) = median_max(times);
    println!(
        "| before (decode all, re-import) | {m:.2} | {worst:.2} | {} |",
        kiln::level::loads() - loads
    );

    let loads = kiln::level::loads();
    let mut first = Vec::new();
    let mut warm = Vec::new();
    for &(x, y) in &texels {
        let cold = DecodedLayers::default();
        let t0 = Instant::now();
        std::hint::black_box(texel_report(&manifest, &store, &cold, &page.id, x, y)?);
        first.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let cache = DecodedLayers::default();
    texel_report(&manifest, &store, &cache, &page.id, 0, 0)?;
    for &(x, y) in &texels {
        let t0 = Instant::now();
        std::hint::black_box(texel_report(&manifest, &store, &cache, &page.id, x, y)?);
        warm.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let imports = kiln::level::loads() - loads;
    let (m, worst) = median_max(first);
    println!("| after, first (decode once) | {m:.2} | {worst:.2} | {imports} |");
    let (m, worst) = median_max(warm);
    println!("| after, warm | {m:.3} | {worst:.3} | {imports} |");
    Ok(())
}
