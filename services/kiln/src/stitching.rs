//! The stitch step: least-squares seam stitching of the projected layers (`kiln bake`) or of
//! any map (`kiln stitch`).
//!
//! The step is scheduled only when it has work: `[stitch] enabled = false` or a level without
//! seams leaves the layers exactly as projected, and the stats say why. The solve spans every
//! page at once (a seam may join two pages), so the solver's numbers (points, unknowns, errors,
//! seconds) are the level's; each lightmap also gets the count of seam edges that touch it.

use std::path::Path;

use anyhow::Context as _;
use serde_json::{Map, Value, json};

/// The `[stitch]` settings of `level` (read from the sidecar beside `scene_path`).
pub fn settings(
    level: &scene::LevelSettings,
    scene_path: &Path,
) -> anyhow::Result<stitch::StitchSettings> {
    stitch::StitchSettings::from_stage_table(level.stages.get("stitch"))
        .map_err(|e| anyhow::anyhow!("{}", e.message))
        .with_context(|| {
            format!(
                "{}: [stitch]",
                scene::settings::sidecar_path(scene_path).display()
            )
        })
}

/// What the stitch step did to a level, as each lightmap's `stats.stitch` object.
#[derive(Debug, Clone, Default)]
pub struct StitchReport {
    /// Per page: the `stitch` stats object.
    pub pages: Vec<Map<String, Value>>,
    /// Seconds of the whole step.
    pub seconds: f64,
}

/// Seam edges with at least one side on each page, by page index.
pub fn edges_per_page(seams: &stitch::Seams) -> Vec<usize> {
    let mut counts = vec![0usize; seams.page_sizes.len()];
    for e in &seams.edges {
        counts[e.a.page] += 1;
        if e.b.page != e.a.page {
            counts[e.b.page] += 1;
        }
    }
    counts
}

/// The format name of a `seam_texels` layer.
pub const SEAM_TEXELS_FORMAT: &str = "kiln.seam-texels/1";

/// Per page, the texels that stitching points read (bilinear footprint weight > 0, either
/// side) with how many points read each, sorted by texel index (`y * width + x`). A point
/// whose two sides both read a texel counts once.
pub fn seam_texels(
    seams: &stitch::Seams,
    settings: &stitch::StitchSettings,
) -> Vec<Vec<(u32, u32)>> {
    let mut counts: Vec<std::collections::BTreeMap<u32, u32>> =
        vec![Default::default(); seams.page_sizes.len()];
    for p in stitch::stitching_points(seams, settings) {
        let mut read: Vec<(usize, u32)> =
            p.a.iter()
                .filter(|&&(_, w)| w > 0.0)
                .map(|&(t, _)| (p.page_a, t))
                .chain(
                    p.b.iter()
                        .filter(|&&(_, w)| w > 0.0)
                        .map(|&(t, _)| (p.page_b, t)),
                )
                .collect();
        read.sort_unstable();
        read.dedup();
        for (page, t) in read {
            if let Some(c) = counts.get_mut(page) {
                *c.entry(t).or_insert(0) += 1;
            }
        }
    }
    counts
        .into_iter()
        .map(|c| c.into_iter().collect())
        .collect()
}

/// The `seam_texels` layer of one page (`OUT/<id>/seam_texels.json`): which texels stitching
/// reads, for the texel query and for tools that draw seams:
///
/// ```json
/// {"format": "kiln.seam-texels/1", "width": 64, "height": 64,
///  "texels": [[130, 2], [131, 4]]}
/// ```
///
/// `texels`: `[index, points]` pairs sorted by `index = y * width + x`, `points` >= 1 the
/// stitching points whose footprints read that texel; texels not listed are read by none.
pub fn seam_texels_json(width: u32, height: u32, texels: &[(u32, u32)]) -> Vec<u8> {
    let doc = json!({
        "format": SEAM_TEXELS_FORMAT,
        "width": width,
        "height": height,
        "texels": texels.iter().map(|&(t, n)| [t, n]).collect::<Vec<_>>(),
    });
    serde_json::to_vec(&doc).expect("JSON values serialize")
}

/// A decoded `seam_texels` layer.
#[derive(Debug, Clone, PartialEq)]
pub struct SeamTexels {
    /// Page width in texels.
    pub width: u32,
    /// `(index, points)` sorted by index.
    pub texels: Vec<(u32, u32)>,
}

impl SeamTexels {
    /// Parses a `seam_texels` layer; errors name what is wrong.
    pub fn parse(bytes: &[u8]) -> anyhow::Result<Self> {
        let doc: Value = serde_json::from_slice(bytes).context("seam_texels layer")?;
        let format = doc.get("format").and_then(Value::as_str);
        anyhow::ensure!(
            format == Some(SEAM_TEXELS_FORMAT),
            "seam_texels layer: format {format:?}, expected {SEAM_TEXELS_FORMAT:?}"
        );
        let width = doc
            .get("width")
            .and_then(Value::as_u64)
            .and_then(|w| u32::try_from(w).ok())
            .context("seam_texels layer: /width is not a texel count")?;
        let list = doc
            .get("texels")
            .and_then(Value::as_array)
            .context("seam_texels layer: /texels is not an array")?;
        let mut texels = Vec::with_capacity(list.len());
        for (k, pair) in list.iter().enumerate() {
            let field = |i: usize| {
                pair.get(i)
                    .and_then(Value::as_u64)
                    .and_then(|v| u32::try_from(v).ok())
            };
            match (field(0), field(1)) {
                (Some(t), Some(n)) => texels.push((t, n)),
                _ => anyhow::bail!("seam_texels layer: /texels/{k} is not [index, points]"),
            }
        }
        anyhow::ensure!(
            texels.windows(2).all(|w| w[0].0 < w[1].0),
            "seam_texels layer: texels are not sorted by index"
        );
        Ok(Self { width, texels })
    }

    /// How many stitching points read texel `(x, y)` (0: none).
    pub fn points(&self, x: u32, y: u32) -> u32 {
        let t = y as u64 * self.width as u64 + x as u64;
        self.texels
            .binary_search_by(|&(i, _)| (i as u64).cmp(&t))
            .map_or(0, |k| self.texels[k].1)
    }
}

/// The per-page `stitch` stats of a level whose stitch step is not scheduled, and why.
pub fn not_scheduled(seams: &stitch::Seams, reason: &str) -> Vec<Map<String, Value>> {
    edges_per_page(seams)
        .iter()
        .map(|&n| {
            crate::runner::obj(json!({
                "scheduled": false,
                "reason": reason,
                "seam_edges": n,
                "level_seam_edges": seams.edges.len(),
            }))
        })
        .collect()
}

fn stats_json(s: &stitch::StitchStats) -> Value {
    json!({
        "error_before": s.error_before,
        "error_after": s.error_after,
        "deviation": s.deviation,
        "solve_seconds": s.solve_seconds,
        "components": s.components,
        "cholesky_components": s.cholesky_components,
        "cg_components": s.cg_components,
        "cg_iterations": s.cg_iterations,
        "factor_bytes": s.factor_bytes,
    })
}

/// One RGB-like layer of every page as stitch page maps.
fn to_maps(
    pages: &[lightmap::Projected],
    sizes: &[[u32; 2]],
    get: impl Fn(&lightmap::Projected) -> Vec<f32>,
) -> Vec<stitch::PageMap> {
    pages
        .iter()
        .zip(sizes)
        .map(|(p, s)| stitch::PageMap {
            width: s[0],
            height: s[1],
            channels: 3,
            data: get(p),
        })
        .collect()
}

/// Stitches the `ambient`, `directional` and `direction` layers of every page in place
/// (`projected[i]` is page `i` of `seams`). Colours are clamped to `>= 0` after the solve (a
/// least-squares fit may undershoot next to a strong discontinuity; the count is reported) and
/// directions that moved are renormalized. Called only when the step is scheduled
/// (the plan decides, `crate::plan::Plan::stitch`; `stitch::stitch` itself is a no-op otherwise).
pub fn stitch_projected(
    projected: &mut [lightmap::Projected],
    seams: &stitch::Seams,
    settings: &stitch::StitchSettings,
) -> anyhow::Result<StitchReport> {
    let t = std::time::Instant::now();
    let per_page = edges_per_page(seams);
    let sizes = &seams.page_sizes;
    let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let mut layers = Map::new();
    let mut clamped = 0u64;
    let mut renormalized = 0u64;
    let mut solver = None;
    for layer in ["ambient", "directional", "direction"] {
        let mut maps = match layer {
            "ambient" => to_maps(projected, sizes, |p| flat(&p.ambient)),
            "directional" => to_maps(projected, sizes, |p| flat(&p.directional)),
            _ => to_maps(projected, sizes, |p| {
                p.direction.iter().flat_map(|d| d.to_array()).collect()
            }),
        };
        let stats = stitch::stitch(&mut maps, seams, settings)
            .map_err(|e| anyhow::anyhow!("stitching the {layer} layer: {}", e.message))?;
        if layer == "direction" {
            for (p, m) in maps.iter_mut().enumerate() {
                let touched = stats.touched_on(p);
                renormalized += touched.len() as u64;
                stitch::renormalize_directions(m, touched)
                    .map_err(|e| anyhow::anyhow!("renormalizing directions: {}", e.message))?;
            }
        }
        layers.insert(layer.to_owned(), stats_json(&stats));
        for (p, m) in projected.iter_mut().zip(&maps) {
            let texels = m.data.chunks_exact(3).map(|c| [c[0], c[1], c[2]]);
            match layer {
                "direction" => {
                    for (d, c) in p.direction.iter_mut().zip(texels) {
                        *d = glam::Vec3::from_array(c);
                    }
                }
                _ => {
                    let dst = if layer == "ambient" {
                        &mut p.ambient
                    } else {
                        &mut p.directional
                    };
                    for (d, c) in dst.iter_mut().zip(texels) {
                        *d = c.map(|x| {
                            if x < 0.0 {
                                clamped += 1;
                                0.0
                            } else {
                                x
                            }
                        });
                    }
                }
            }
        }
        solver.get_or_insert(stats);
    }
    let solver = solver.unwrap_or_default();
    let pages = per_page
        .iter()
        .map(|&n| {
            crate::runner::obj(json!({
                "scheduled": true,
                "solve_scope": "level",
                "seam_edges": n,
                "level_seam_edges": seams.edges.len(),
                "points": solver.points,
                "unknowns": solver.unknowns,
                "strength": settings.strength,
                "clamped_negative": clamped,
                "renormalized_directions": renormalized,
                "layers": layers,
            }))
        })
        .collect();
    Ok(StitchReport {
        pages,
        seconds: t.elapsed().as_secs_f64(),
    })
}

/// The layers whose seams the `seam_error` layer measures, by name in its channels.
pub const SEAM_ERROR_LAYERS: [&str; 2] = ["ambient", "directional"];

/// The stages of the `seam_error` layer, in pipeline order: the projection (before stitching),
/// the stitch step's output, plain BC6H compression, and the re-stitched BC6H blocks (both as
/// the GPU decodes them).
pub const SEAM_ERROR_STAGES: [&str; 4] = ["projected", "stitched", "compressed", "restitched"];

/// Per page, the `seam_error` channels of one layer at several stages: channel
/// `<layer>.<stage>` holds each texel's seam error (`stitch::texel_errors` of
/// `stitch::point_errors`), every stage relative to `stitch::seam_norm` of `reference` (the
/// stitched map), so that the stages of a layer compare directly.
pub fn seam_error_channels(
    points: &[stitch::StitchPoint],
    page_sizes: &[[u32; 2]],
    layer: &str,
    reference: &[stitch::PageMap],
    stages: &[(&str, &[stitch::PageMap])],
) -> Vec<Vec<(String, Vec<f32>)>> {
    let norm = stitch::seam_norm(points, reference);
    let mut pages: Vec<Vec<(String, Vec<f32>)>> = vec![Vec::new(); page_sizes.len()];
    for (stage, maps) in stages {
        let errors = stitch::point_errors(points, maps, norm);
        for (p, texels) in stitch::texel_errors(points, &errors, page_sizes)
            .into_iter()
            .enumerate()
        {
            pages[p].push((format!("{layer}.{stage}"), texels));
        }
    }
    pages
}

/// The RGB maps of one layer of every page (`ambient` or `directional`), for the seam errors.
pub fn layer_maps(
    pages: &[lightmap::Projected],
    sizes: &[[u32; 2]],
    layer: &str,
) -> Vec<stitch::PageMap> {
    let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    to_maps(pages, sizes, |p| {
        flat(if layer == "ambient" {
            &p.ambient
        } else {
            &p.directional
        })
    })
}

/// One page's seam error channels as a half-float EXR (the artifact between the stitch or
/// restitch job and the package job, and the `seam_error` layer itself).
pub fn seam_error_exr(
    width: u32,
    height: u32,
    channels: &[(String, Vec<f32>)],
) -> anyhow::Result<Vec<u8>> {
    let n = width as usize * height as usize;
    let names: Vec<&str> = channels.iter().map(|(c, _)| c.as_str()).collect();
    let data: Vec<f32> = (0..n)
        .flat_map(|t| channels.iter().map(move |(_, v)| v[t]))
        .collect();
    let img = formats::Image::from_data(width as usize, height as usize, &names, data)?;
    Ok(formats::exr_to_bytes(&img, &formats::ExrOptions::f16())?)
}

/// What `kiln stitch` was asked to do.
#[derive(Debug, Clone)]
pub struct StitchMapRequest {
    /// The map to stitch (any channel count; a channel named `A` is coverage and kept as is).
    pub map: std::path::PathBuf,
    /// The level whose seams apply.
    pub scene: std::path::PathBuf,
    /// The lightmap (page id) the map belongs to.
    pub lightmap: String,
    /// Where to write the stitched map.
    pub out: std::path::PathBuf,
    /// Where the level's files may be.
    pub confine: crate::level::Confine,
    /// The cache folder (default: `.kiln/cache` beside the level).
    pub cache: Option<std::path::PathBuf>,
}

/// Stitches a map that came from elsewhere along the seams of one lightmap of a level, and
/// writes it (32-bit float EXR, same channels; a map whose channels are `X Y Z` is a direction
/// map and its stitched texels are renormalized). Seams whose other side is on another page are
/// left out: only this page's texels are known. The sidecar's `[stitch]` settings apply, except
/// `enabled` (asking for it is enabling it). Returns the stats as JSON.
pub fn stitch_map(req: &StitchMapRequest) -> anyhow::Result<Value> {
    let (store, _temporary) = crate::cache::open_for_reading(&req.scene, req.cache.as_deref())?;
    let options = crate::level::BakeOptions {
        preset: crate::preset::Preset::Draft,
        samples: None,
        bounces: None,
        threads: None,
        confine: req.confine.clone(),
    };
    let level = crate::level::Level::load(&req.scene, &options, &store)?;
    let layout = &*level.layout;
    let Some(page) = layout.pages.iter().position(|p| p.id == req.lightmap) else {
        let ids: Vec<&str> = layout.pages.iter().map(|p| p.id.as_str()).collect();
        anyhow::bail!(
            "{}: no lightmap {:?} (the level has {})",
            req.scene.display(),
            req.lightmap,
            ids.join(", ")
        );
    };
    let (w, h) = (layout.pages[page].width, layout.pages[page].height);
    let image = formats::read_exr(
        &req.map,
        formats::Channels::All,
        &formats::ReadLimits::default(),
    )?;
    if (image.width, image.height) != (w as usize, h as usize) {
        anyhow::bail!(
            "{}: the map is {}x{} but lightmap {:?} of {} is {w}x{h}",
            req.map.display(),
            image.width,
            image.height,
            req.lightmap,
            req.scene.display()
        );
    }
    let mut settings = settings(&level.settings, &req.scene)?;
    settings.enabled = true;
    // The level's seams job's (seam detection does not depend on `enabled`).
    let all = &*level.seams;
    let mut seams = stitch::Seams {
        page_sizes: vec![[w, h]],
        edges: Vec::new(),
    };
    let mut other_page = 0usize;
    for e in &all.edges {
        match (e.a.page == page, e.b.page == page) {
            (true, true) => {
                let mut e = *e;
                e.a.page = 0;
                e.b.page = 0;
                seams.edges.push(e);
            }
            (false, false) => {}
            _ => other_page += 1,
        }
    }
    let stitched: Vec<usize> = (0..image.channels.len())
        .filter(|&c| image.channels[c] != "A")
        .collect();
    let n = image.channels.len();
    let mut map = stitch::PageMap {
        width: w,
        height: h,
        channels: stitched.len() as u32,
        data: image
            .data
            .chunks_exact(n)
            .flat_map(|px| stitched.iter().map(|&c| px[c]))
            .collect(),
    };
    let stats = stitch::stitch(std::slice::from_mut(&mut map), &seams, &settings).map_err(|e| {
        match e.kind {
            stitch::ErrorKind::NonFinite { x, y, .. } => anyhow::anyhow!(
                "{}: texel ({x}, {y}) is not finite (NaN or infinite): {}",
                req.map.display(),
                e.message
            ),
            _ => anyhow::anyhow!("{}: {}", req.map.display(), e.message),
        }
    })?;
    // A direction map (channels X, Y, Z, as the bake writes it) stays unit length.
    let names: Vec<&str> = stitched
        .iter()
        .map(|&c| image.channels[c].as_str())
        .collect();
    let direction = names == ["X", "Y", "Z"];
    if direction {
        stitch::renormalize_directions(&mut map, stats.touched_on(0))
            .map_err(|e| anyhow::anyhow!("{}: {}", req.map.display(), e.message))?;
    }
    let mut out = image.clone();
    for (px, src) in out
        .data
        .chunks_exact_mut(n)
        .zip(map.data.chunks_exact(stitched.len().max(1)))
    {
        for (&c, &v) in stitched.iter().zip(src) {
            px[c] = v;
        }
    }
    if let Some(dir) = req.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    formats::write_atomic(
        &req.out,
        &formats::exr_to_bytes(&out, &formats::ExrOptions::f32())?,
    )?;
    Ok(json!({
        "map": req.map.display().to_string(),
        "lightmap": req.lightmap,
        "out": req.out.display().to_string(),
        "channels": stitched.iter().map(|&c| image.channels[c].clone()).collect::<Vec<_>>(),
        "seam_edges": seams.edges.len(),
        "seam_edges_to_other_pages": other_page,
        "renormalized_directions": direction,
        "points": stats.points,
        "unknowns": stats.unknowns,
        "error_before": stats.error_before,
        "error_after": stats.error_after,
        "deviation": stats.deviation,
        "solve_seconds": stats.solve_seconds,
    }))
}
