//! `kiln bake`: import, lay out, rasterize, bake every page, write the layers and the manifest.
//!
//! Output contract (`OUT/`): `manifest.json` (see [`proto::Manifest`]), and per page
//! `OUT/<id>/sh.exr` (32-bit float, 27 channels `c0.R c0.G c0.B ... c8.B`: L2 SH of incoming
//! radiance), `OUT/<id>/coverage.exr` (channel `Y`: 1 for valid texels), and the projection's
//! `ambient.exr` and `directional.exr` (R G B A, A = coverage) and `direction.exr` (X Y Z, unit
//! vectors in glTF world space). Every file is written
//! by temp file and rename, and the manifest last, so an interrupted bake never leaves a manifest
//! that names missing or partial files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context as _, bail};
use proto::{LayerFile, LightmapEntry, Manifest};

/// Quality presets of `--preset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// Seconds: for the first look after a save.
    Preview,
    /// Minutes: iteration.
    Draft,
    /// Converged: what ships.
    Final,
}

/// What `kiln bake` was asked to do.
#[derive(Debug, Clone)]
pub struct BakeRequest {
    /// The level file.
    pub scene: PathBuf,
    /// The output folder.
    pub out: PathBuf,
    /// The quality preset.
    pub preset: Preset,
    /// Overrides the maximum samples per texel.
    pub samples: Option<u32>,
    /// Overrides the bounce count.
    pub bounces: Option<u32>,
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

/// The channel names of the `sh` layer, in the contract's order.
pub fn sh_channels() -> Vec<String> {
    (0..9)
        .flat_map(|c| ["R", "G", "B"].map(|ch| format!("c{c}.{ch}")))
        .collect()
}

fn settings_for(req: &BakeRequest, level: &scene::Scene) -> anyhow::Result<bake::BakeSettings> {
    let base = match req.preset {
        Preset::Preview => bake::BakeSettings::preview(),
        Preset::Draft => bake::BakeSettings::draft(),
        Preset::Final => bake::BakeSettings::final_quality(),
    };
    let mut s = bake::BakeSettings::from_stage_table(base, level.settings.stages.get("bake"))
        .with_context(|| {
            format!(
                "{}: [bake]",
                scene::settings::sidecar_path(&req.scene).display()
            )
        })?;
    if let Some(n) = req.samples {
        if n == 0 {
            bail!("--samples must be at least 1");
        }
        s.max_samples = n;
        s.min_samples = s.min_samples.min(n);
    }
    if let Some(b) = req.bounces {
        s.bounces = b;
    }
    Ok(s)
}

fn load_sky(req: &BakeRequest, level: &scene::Scene) -> anyhow::Result<bake::Sky> {
    let dir = req.scene.parent().unwrap_or(Path::new(".")).to_path_buf();
    let sidecar = scene::settings::sidecar_path(&req.scene);
    bake::Sky::from_stage_table(level.settings.stages.get("sky"), |file| {
        let path = dir.join(file);
        let img = formats::read_sky_rgb(&path, &formats::ReadLimits::default())
            .map_err(|e| e.to_string())?;
        let texels = img
            .data
            .chunks_exact(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        Ok((img.width as u32, img.height as u32, texels))
    })
    .with_context(|| format!("{}: [sky]", sidecar.display()))
}

fn write_layer(
    out: &Path,
    id: &str,
    name: &str,
    image: &formats::Image,
    options: &formats::ExrOptions,
) -> anyhow::Result<LayerFile> {
    let bytes = formats::exr_to_bytes(image, options)?;
    let rel = format!("{id}/{name}.exr");
    let path = out.join(&rel);
    std::fs::create_dir_all(path.parent().expect("has a parent"))
        .with_context(|| format!("cannot create {}", out.join(id).display()))?;
    formats::write_atomic(&path, &bytes)?;
    Ok(LayerFile {
        file: rel,
        blake3: blake3::hash(&bytes).to_hex().to_string(),
        bytes: bytes.len() as u64,
    })
}

/// The key of one page's bake: BLAKE3 over everything the baked SH depends on (the bake's
/// version, the level digest (geometry, materials, lights, layout, `[bake]` and `[sky]`
/// settings), the page, the effective bake settings and the sky's decoded radiance).
fn bake_key(
    scene_digest: &str,
    page_index: usize,
    page: &scene::Page,
    s: &bake::BakeSettings,
    sky_key: &str,
) -> String {
    let mut h = blake3::Hasher::new();
    h.update(b"kiln.bake.page");
    h.update(&bake::VERSION.to_le_bytes());
    h.update(scene_digest.as_bytes());
    h.update(&(page_index as u64).to_le_bytes());
    h.update(&(page.id.len() as u64).to_le_bytes());
    h.update(page.id.as_bytes());
    for v in [
        page.width,
        page.height,
        s.min_samples,
        s.max_samples,
        s.bounces,
        s.russian_roulette_after,
    ] {
        h.update(&v.to_le_bytes());
    }
    h.update(&s.seed.to_le_bytes());
    h.update(&s.error_target.to_bits().to_le_bytes());
    h.update(sky_key.as_bytes());
    h.finalize().to_hex().to_string()
}

/// BLAKE3 of the sky's decoded radiance and parameters.
fn sky_key(sky: &bake::Sky) -> String {
    let mut h = blake3::Hasher::new();
    match sky {
        bake::Sky::Constant(c) => {
            h.update(b"constant");
            for x in c {
                h.update(&x.to_bits().to_le_bytes());
            }
        }
        bake::Sky::LatLong {
            width,
            height,
            texels,
            rotation_degrees,
            intensity,
        } => {
            h.update(b"latlong");
            for v in [
                *width,
                *height,
                rotation_degrees.to_bits(),
                intensity.to_bits(),
            ] {
                h.update(&v.to_le_bytes());
            }
            for x in texels.iter().flatten() {
                h.update(&x.to_bits().to_le_bytes());
            }
        }
    }
    h.finalize().to_hex().to_string()
}

/// A page's SH (27 floats per texel), validity and bake stats, read back from an earlier bake.
type ReusedBake = (
    Vec<f32>,
    Vec<bool>,
    serde_json::Map<String, serde_json::Value>,
);

/// The SH and validity of a page from an earlier bake in `out`, if its manifest lists the same
/// bake key and both files still hash to what it recorded. Anything else means a fresh bake.
fn reuse_bake(
    out: &Path,
    previous: Option<&Manifest>,
    id: &str,
    key: &str,
    texels: usize,
) -> Option<ReusedBake> {
    let entry = previous?.lightmaps.iter().find(|l| l.id == id)?;
    if entry.stats.get("bake_key")?.as_str()? != key {
        return None;
    }
    let read = |layer: &str, channels: &[&str]| -> Option<Vec<f32>> {
        let file = entry.layers.get(layer)?;
        let path = out.join(&file.file);
        let bytes = std::fs::read(&path).ok()?;
        if blake3::hash(&bytes).to_hex().as_str() != file.blake3 {
            return None;
        }
        let image = formats::exr_from_bytes(
            &bytes,
            formats::Channels::Named(channels),
            &formats::ReadLimits::default(),
        )
        .ok()?;
        (image.data.len() == texels * channels.len()).then_some(image.data)
    };
    let names = sh_channels();
    let sh = read("sh", &names.iter().map(String::as_str).collect::<Vec<_>>())?;
    let valid = read("coverage", &["Y"])?
        .iter()
        .map(|&c| c == 1.0)
        .collect();
    Some((sh, valid, entry.stats.clone()))
}

/// A page between projection and stitching: what is written so far and what the writer needs.
struct ProjectedPage {
    layers: BTreeMap<String, LayerFile>,
    stats: serde_json::Map<String, serde_json::Value>,
    valid: Vec<bool>,
    normals: Vec<glam::Vec3>,
}

/// Runs a bake and returns its manifest (already written to `OUT/manifest.json`).
///
/// A page whose bake key matches the one recorded in an existing `OUT/manifest.json`, and whose
/// `sh` and `coverage` files are intact, is not baked again: only the stages after the bake run
/// (so changing `[project]` settings re-projects without rebaking). Its stats say
/// `"bake_reused": true`.
pub fn bake(req: &BakeRequest) -> anyhow::Result<Manifest> {
    let t0 = Instant::now();
    let mut timings = BTreeMap::new();
    let level = scene::import(&req.scene)?;
    for w in &level.warnings {
        eprintln!("warning: {w}");
    }
    let digest = scene::digest(&level);
    timings.insert("import".to_owned(), t0.elapsed().as_secs_f64());

    let t = Instant::now();
    let layout = scene::layout(&level);
    for w in &layout.warnings {
        eprintln!("warning: {w}");
    }
    layout
        .validate(
            level.settings.layout.max_page_size,
            level.settings.layout.padding,
        )
        .map_err(|e| anyhow::anyhow!("internal: layout invariant broken: {e}"))?;
    timings.insert("layout".to_owned(), t.elapsed().as_secs_f64());

    let settings = settings_for(req, &level)?;
    let sky = load_sky(req, &level)?;
    let threads = req
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()?;

    let t = Instant::now();
    let rasters: Vec<texel::PageRaster> = pool.install(|| {
        use rayon::prelude::*;
        (0..layout.pages.len())
            .into_par_iter()
            .map(|p| texel::rasterize_page(&level, &layout, p))
            .collect()
    });
    timings.insert("raster".to_owned(), t.elapsed().as_secs_f64());

    let t = Instant::now();
    let sky_key = sky_key(&sky);
    let bake_scene = pool.install(|| bake::BakeScene::new(&level, sky))?;
    timings.insert("trace_build".to_owned(), t.elapsed().as_secs_f64());

    let previous: Option<Manifest> = std::fs::read(req.out.join("manifest.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let total: u64 = rasters.iter().map(|r| r.covered_texels() as u64).sum();
    let bar = crate::progress::Bar::new(req.progress, total, "baking texels");
    let mut lightmaps = Vec::new();
    let (mut bake_secs, mut write_secs, mut project_secs) = (0.0, 0.0, 0.0);
    let project_settings =
        lightmap::ProjectSettings::from_stage_table(level.settings.stages.get("project"))
            .with_context(|| {
                format!(
                    "{}: [project]",
                    scene::settings::sidecar_path(&req.scene).display()
                )
            })?;
    let mut done_before = 0u64;
    let mut pages: Vec<ProjectedPage> = Vec::new();
    let mut all_projected: Vec<lightmap::Projected> = Vec::new();
    for (p, (page, raster)) in layout.pages.iter().zip(&rasters).enumerate() {
        let t = Instant::now();
        let key = bake_key(&digest.level, p, page, &settings, &sky_key);
        let texels = (page.width * page.height) as usize;
        let (sh_data, valid, mut stats) =
            match reuse_bake(&req.out, previous.as_ref(), &page.id, &key, texels) {
                Some((sh, valid, mut stats)) => {
                    stats.insert("bake_reused".to_owned(), true.into());
                    (sh, valid, stats)
                }
                None => {
                    let report = |done: u64, _total: u64| bar.set(done_before + done);
                    let baked = pool.install(|| {
                        bake::bake_page(&bake_scene, raster, p as u32, &settings, &report)
                    });
                    let s = &baked.stats;
                    let stats = serde_json::json!({
                        "charts": page.charts,
                        "covered_texels": s.covered_texels,
                        "invalid_texels": s.invalid_texels,
                        "samples_mean": s.samples_mean,
                        "samples_max": s.samples_max,
                        "rays_traced": s.rays_traced,
                        "bake_seconds": s.bake_seconds,
                        "bake_key": key,
                        "bake_reused": false,
                    });
                    let serde_json::Value::Object(stats) = stats else {
                        unreachable!("a JSON object literal")
                    };
                    (baked.sh, baked.valid, stats)
                }
            };
        done_before += raster.covered_texels() as u64;
        bar.set(done_before);
        bake_secs += t.elapsed().as_secs_f64();

        let t = Instant::now();
        let (w, h) = (page.width as usize, page.height as usize);
        let channels = sh_channels();
        let names: Vec<&str> = channels.iter().map(String::as_str).collect();
        let sh = formats::Image::from_data(w, h, &names, sh_data)?;
        let coverage = formats::Image::from_data(
            w,
            h,
            &["Y"],
            valid.iter().map(|&v| if v { 1.0 } else { 0.0 }).collect(),
        )?;
        let mut layers = BTreeMap::new();
        layers.insert(
            "sh".to_owned(),
            write_layer(&req.out, &page.id, "sh", &sh, &formats::ExrOptions::f32())?,
        );
        layers.insert(
            "coverage".to_owned(),
            write_layer(
                &req.out,
                &page.id,
                "coverage",
                &coverage,
                &formats::ExrOptions::f32(),
            )?,
        );
        write_secs += t.elapsed().as_secs_f64();

        // Projection to ambient + directional light: its own step with its own settings.
        let t = Instant::now();
        let frame = lightmap::TexelFrame::from_raster(raster, &valid);
        let projected = pool.install(|| lightmap::project(&sh.data, &frame, &project_settings))?;
        project_secs += t.elapsed().as_secs_f64();
        stats.insert("project_seconds".to_owned(), projected.stats.seconds.into());
        stats.insert(
            "project_bounded_channels".to_owned(),
            projected.stats.bounded_channels.into(),
        );
        stats.insert(
            "project_degenerate_texels".to_owned(),
            projected.stats.degenerate_texels.into(),
        );
        pages.push(ProjectedPage {
            layers,
            stats,
            valid,
            normals: frame.normals,
        });
        all_projected.push(projected);
    }
    bar.finish();

    // Seam stitching over every page at once (a seam may join two pages).
    let t = Instant::now();
    let stitch_settings = crate::stitching::settings(&level, &req.scene)?;
    let seams = stitch::find_seams(&level, &layout, &stitch_settings);
    let stitched = pool.install(|| {
        crate::stitching::stitch_projected(&mut all_projected, &seams, &stitch_settings)
    })?;
    timings.insert("stitch".to_owned(), t.elapsed().as_secs_f64());

    for (((page, mut done), projected), stitch_stats) in layout
        .pages
        .iter()
        .zip(pages)
        .zip(&all_projected)
        .zip(stitched.pages)
    {
        let t = Instant::now();
        let (w, h) = (page.width as usize, page.height as usize);
        let texels = w * h;
        let valid = &done.valid;
        let cov = |i: usize| if valid[i] { 1.0 } else { 0.0 };
        let rgba = |v: &[[f32; 3]]| {
            v.iter()
                .enumerate()
                .flat_map(|(i, c)| [c[0], c[1], c[2], cov(i)])
                .collect::<Vec<f32>>()
        };
        let ambient =
            formats::Image::from_data(w, h, &["R", "G", "B", "A"], rgba(&projected.ambient))?;
        let directional =
            formats::Image::from_data(w, h, &["R", "G", "B", "A"], rgba(&projected.directional))?;
        let direction = formats::Image::from_data(
            w,
            h,
            &["X", "Y", "Z"],
            projected
                .direction
                .iter()
                .flat_map(|d| d.to_array())
                .collect(),
        )?;
        for (name, image) in [
            ("ambient", &ambient),
            ("directional", &directional),
            ("direction", &direction),
        ] {
            done.layers.insert(
                name.to_owned(),
                write_layer(&req.out, &page.id, name, image, &formats::ExrOptions::f32())?,
            );
        }
        // A thumbnail for editors: the runtime model's irradiance at each texel's normal.
        let preview: Vec<f32> = (0..texels)
            .flat_map(|i| {
                let cos = done.normals[i].dot(projected.direction[i]).max(0.0);
                let (a, d) = (projected.ambient[i], projected.directional[i]);
                [a[0] + d[0] * cos, a[1] + d[1] * cos, a[2] + d[2] * cos]
            })
            .collect();
        let preview = formats::Image::from_data(w, h, &["R", "G", "B"], preview)?;
        let png = formats::png_preview_to_bytes(
            &preview,
            &["R", "G", "B"],
            &formats::PreviewSettings::default(),
        )?;
        let rel = format!("{}/preview.png", page.id);
        formats::write_atomic(req.out.join(&rel), &png)?;
        done.layers.insert(
            "preview".to_owned(),
            LayerFile {
                file: rel,
                blake3: blake3::hash(&png).to_hex().to_string(),
                bytes: png.len() as u64,
            },
        );
        write_secs += t.elapsed().as_secs_f64();
        done.stats
            .insert("stitch".to_owned(), serde_json::Value::Object(stitch_stats));
        lightmaps.push(LightmapEntry {
            id: page.id.clone(),
            width: page.width,
            height: page.height,
            layers: done.layers,
            stats: done.stats,
        });
    }
    timings.insert("bake".to_owned(), bake_secs);
    timings.insert("write".to_owned(), write_secs);
    timings.insert("project".to_owned(), project_secs);
    let nodes_layout = crate::inspect::nodes_layout(&level, &layout);
    timings.insert("total".to_owned(), t0.elapsed().as_secs_f64());
    let manifest = Manifest {
        scene: req.scene.display().to_string(),
        scene_digest: digest.level,
        lightmaps,
        nodes_layout,
        timings,
    };
    std::fs::create_dir_all(&req.out)
        .with_context(|| format!("cannot create {}", req.out.display()))?;
    formats::write_atomic(
        req.out.join("manifest.json"),
        &serde_json::to_vec_pretty(&manifest)?,
    )?;
    Ok(manifest)
}
