//! Kiln against Blender Cycles, texel for texel at each texel's own normal (issue 12, step 4).
//!
//! `scripts/cycles/run.sh` builds the scenes in Blender, bakes the Cycles references and runs
//! this; see `crates/bake/CYCLES.md` for the table and the exact Cycles settings. Two modes:
//!
//! ```text
//! cycles_compare layout LEVEL.gltf          # JSON: every node's Kiln region (size, page, x, y)
//! cycles_compare compare REF_DIR SCENE...   # the table, markdown on stdout
//! cycles_compare curve REF_DIR SCENE... [--samples 64,256,1024] [--bake 'KEY = VALUE']...
//!                                           # time against error at fixed sample counts
//! ```
//!
//! Why one long file: it is a benchmark that reads top to bottom, and its three modes share the
//! region layout, the reading of the Cycles bakes and the error measures; an example has no
//! module tree of its own without a folder, which would hide it from `cargo run --example`'s
//! listing of one file per benchmark.
//!
//! `curve` bakes each scene at the `final` preset's 5 bounces with a fixed sample count per
//! texel (`[bake] samples = N`, `min_samples = N`, `error_target = 0`: no adaptive stop), and
//! prints Kiln's `E_N` and pair errors and CPU seconds beside Cycles' at 16 to 1024 samples,
//! then Kiln's CPU time to each Cycles error, interpolated on the log-log curve (error against
//! CPU seconds; marked `~` where it is extrapolated past the most accurate point along the last
//! segment, `<=` where Cycles' error is above that of Kiln's cheapest point, whose seconds are
//! then an upper bound). `--bake` adds a line
//! to the `[bake]` section of every run (`denoise_radius = 0` for the raw estimator).
//!
//! `compare` reads, per scene, `REF_DIR/SCENE/SCENE.gltf` (the level Blender exported, with its
//! sidecar) and the Cycles bakes beside it: `seed1`, `seed2` (the reference, twice), `s16`,
//! `s64`, `s256`, `s1024` and `position`, each a folder of `<node>.f32` images (RGB f32,
//! row-major, row 0 = glTF `v = 0`, exactly the node's Kiln region size) and `bake.json` (sample
//! count, seed, seconds of the bake call alone). A DIFFUSE bake (direct + indirect, no colour)
//! holds `E / pi`; the reference is `pi` times the mean of the two seeds.
//!
//! Then it bakes the level with Kiln (`kiln::bake::bake`, the function behind `kiln bake`: same
//! sidecar, a fresh cache so nothing is reused, the same thread count as Cycles) at the
//! `preview` and `final` presets and measures, at each compared texel's normal `N` (the
//! area-weighted mean shading normal of its sample points, `lightmap::TexelFrame`):
//!
//! ```text
//! SH     sum_k A_l(k) c_k Y_k(N)              (A = pi, 2 pi / 3, pi / 4: L2 irradiance of sh.exr)
//! E_N    the irradiance layer
//! pair   ambient + directional * max(N . direction, 0)   (the layers a game samples, float)
//! error  sqrt( sum (value - ref)^2 / sum ref^2 )          (relative RMS, RGB, pooled over nodes)
//! ```
//!
//! Compared texels: Kiln-valid texels whose 8 neighbours are valid texels of the same chart.
//! That skips chart borders, where the two footprints differ: Kiln spreads a texel's samples
//! over the covered part of the texel's central half (`bake::footprint`; the whole texel
//! where that half is not covered), Cycles 3.4 over the central half too (its jitter is the
//! filter offset times Blender's differentials, which are half a pixel's) but folded back into
//! the texel's one triangle (`bake_clamp_mirror_repeat` in
//! `kernel/integrator/init_from_bake.h`); and every texel of a chart narrower than 3 texels.
//! Inside a chart the two footprints are the same.
//!
//! The texel mapping is checked, not assumed: the `position` bake (Cycles' POSITION, Blender
//! axes, converted to glTF's `(x, z, -y)`) must land on the mean position of Kiln's sample
//! points of the same texel; the check prints the distance in texels, also for the rows read
//! unflipped (which must fail), and the sun's direction and the light and material values
//! Kiln imported.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;

use anyhow::{Context as _, bail, ensure};
use glam::{DVec3, Vec3};
use kiln::bake::{BakeRequest, Preset};
use kiln::level::{BakeOptions, Confine, Level};
use serde_json::{Value, json};

const USAGE: &str = "usage: cycles_compare layout LEVEL.gltf\n       \
                     cycles_compare compare REF_DIR SCENE... [--threads N]\n       \
                     cycles_compare curve REF_DIR SCENE... [--threads N] [--samples A,B,..] \
                     [--bake 'KEY = VALUE']...";

/// The second seed of Kiln's final bake (the first is the default, 0).
const KILN_SEED: u64 = 7;

/// Cycles' sample counts compared against Kiln, with the folder each is in.
const CYCLES_RUNS: [(u32, &str); 4] = [(16, "s16"), (64, "s64"), (256, "s256"), (1024, "s1024")];

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("layout") if args.len() == 2 => {
            let cache = tempfile::tempdir()?;
            let store = cas::Store::open(cache.path())?;
            let level = load(Path::new(&args[1]), Preset::Final, 1, &store)?;
            println!("{}", serde_json::to_string_pretty(&layout_json(&level))?);
            Ok(())
        }
        Some("compare") if args.len() >= 3 => {
            let mut threads = 2;
            let mut scenes = Vec::new();
            let mut it = args[2..].iter();
            while let Some(a) = it.next() {
                if a == "--threads" {
                    threads = it.next().context(USAGE)?.parse()?;
                } else {
                    scenes.push(a.clone());
                }
            }
            compare(Path::new(&args[1]), &scenes, threads)
        }
        Some("curve") if args.len() >= 3 => {
            let (mut threads, mut samples) = (2, vec![64u32, 256, 1024]);
            let (mut scenes, mut extra) = (Vec::new(), String::new());
            let mut it = args[2..].iter();
            while let Some(a) = it.next() {
                match a.as_str() {
                    "--threads" => threads = it.next().context(USAGE)?.parse()?,
                    "--samples" => {
                        samples = it
                            .next()
                            .context(USAGE)?
                            .split(',')
                            .map(str::parse)
                            .collect::<Result<_, _>>()?
                    }
                    "--bake" => {
                        extra.push('\n');
                        extra.push_str(it.next().context(USAGE)?);
                    }
                    _ => scenes.push(a.clone()),
                }
            }
            curve(Path::new(&args[1]), &scenes, threads, &samples, &extra)
        }
        _ => bail!("{USAGE}"),
    }
}

fn load(path: &Path, preset: Preset, threads: usize, store: &cas::Store) -> anyhow::Result<Level> {
    let options = BakeOptions {
        preset,
        samples: None,
        bounces: None,
        threads: Some(threads),
        confine: Confine::LevelFolder,
    };
    Level::load(path, &options, store)
}

/// The texels along a side of a node's UV square (what Cycles bakes the node's image at): the
/// region's density, a whole number at the densities these scenes use.
fn uv_square(r: &atlas::Region) -> usize {
    assert!(
        r.scale.fract() == 0.0,
        "a region of {} texels per UV unit",
        r.scale
    );
    r.scale as usize
}

/// Every baked node's region, by node name (names must be unique: Blender's object names).
fn layout_json(level: &Level) -> Value {
    let mut nodes = serde_json::Map::new();
    for (n, region) in level.layout.regions.iter().enumerate() {
        let Some(r) = region else { continue };
        let page = &level.layout.pages[r.page];
        nodes.insert(
            level.scene.nodes[n].name.clone(),
            json!({"node": n, "page": page.id, "x": r.x, "y": r.y, "size": uv_square(r),
                   "scale_offset": r.scale_offset}),
        );
    }
    let file = level
        .path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned());
    json!({"level": file, "nodes": nodes})
}

/// One Cycles bake: per node name its RGB image in Kiln's row order, and its `bake.json`.
struct CyclesBake {
    images: BTreeMap<String, Vec<[f32; 3]>>,
    meta: Value,
}

impl CyclesBake {
    fn read(dir: &Path) -> anyhow::Result<Self> {
        let meta: Value = serde_json::from_slice(
            &std::fs::read(dir.join("bake.json"))
                .with_context(|| format!("cannot read {}/bake.json", dir.display()))?,
        )?;
        let mut images = BTreeMap::new();
        for (name, o) in meta["objects"].as_object().context("bake.json: objects")? {
            let (w, h) = (
                o["width"].as_u64().unwrap_or(0),
                o["height"].as_u64().unwrap_or(0),
            );
            let bytes = std::fs::read(dir.join(format!("{name}.f32")))?;
            ensure!(
                bytes.len() as u64 == w * h * 12,
                "{}/{name}.f32: {} bytes, want {w} x {h} x 3 floats",
                dir.display(),
                bytes.len()
            );
            let px = bytes
                .chunks_exact(12)
                .map(|c| {
                    std::array::from_fn(|i| {
                        f32::from_le_bytes(c[i * 4..i * 4 + 4].try_into().unwrap())
                    })
                })
                .collect();
            images.insert(name.clone(), px);
        }
        Ok(Self { images, meta })
    }

    fn seconds(&self) -> f64 {
        self.meta["seconds"].as_f64().unwrap_or(f64::NAN)
    }

    fn cpu_seconds(&self) -> f64 {
        self.meta["cpu_seconds"].as_f64().unwrap_or(f64::NAN)
    }

    fn load(&self) -> String {
        self.meta["loadavg_after"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(Value::as_str)
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .unwrap_or_default()
    }
}

/// A compared texel: its node, the texel in the node's region (Kiln order), the page texel.
struct Texel {
    node: String,
    region_texel: usize,
    page: usize,
    page_texel: usize,
    normal: Vec3,
    position: Vec3,
}

/// The texels compared in a scene: interior texels of every node's charts.
fn compared_texels(level: &Level, valid: &[Vec<bool>]) -> Vec<Texel> {
    let mut out = Vec::new();
    for (n, region) in level.layout.regions.iter().enumerate() {
        let Some(r) = region else { continue };
        let raster = texel::rasterize_page(&level.scene, &level.layout, r.page);
        let frame = lightmap::TexelFrame::from_raster(&raster, &valid[r.page]);
        let (w, h) = (raster.width as i64, raster.height as i64);
        let k = uv_square(r) as i64;
        let [x0, y0, x1, y1] = r.bounds().map(i64::from);
        for y in y0..y1 {
            for x in x0..x1 {
                // The texel of the node's UV square (the Cycles image) this page texel is.
                let (a, b) = (x - r.offset[0] as i64, y - r.offset[1] as i64);
                let t = (y * w + x) as usize;
                if !frame.valid[t] {
                    continue;
                }
                let interior = (-1..=1).all(|dy| {
                    (-1..=1).all(|dx| {
                        let (u, v) = (x + dx, y + dy);
                        (0..w).contains(&u) && (0..h).contains(&v) && {
                            let s = (v * w + u) as usize;
                            frame.valid[s] && frame.chart[s] == frame.chart[t]
                        }
                    })
                });
                if !interior {
                    continue;
                }
                // A valid texel has sample points.
                let position = raster
                    .mean_position(x as u32, y as u32)
                    .unwrap_or(Vec3::ZERO);
                out.push(Texel {
                    node: level.scene.nodes[n].name.clone(),
                    region_texel: (b * k + a) as usize,
                    page: r.page,
                    page_texel: t,
                    normal: frame.normals[t],
                    position,
                });
            }
        }
    }
    out
}

/// Relative RMS error `sqrt(sum (a - b)^2 / sum b^2)` over RGB.
fn rel_rms(pairs: impl Iterator<Item = ([f32; 3], [f32; 3])>) -> f64 {
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (a, b) in pairs {
        for c in 0..3 {
            num += (a[c] as f64 - b[c] as f64).powi(2);
            den += (b[c] as f64).powi(2);
        }
    }
    (num / den.max(1e-300)).sqrt()
}

/// The L2 irradiance at `n` of 27 SH floats (`c0.R c0.G c0.B ... c8.B`, the sh layer's order,
/// the basis of `crates/sh/src/basis.rs`, the convolution of `sh::irradiance::CONVOLUTION`).
fn sh_irradiance(c: &[f32], n: Vec3) -> [f32; 3] {
    let (x, y, z) = (n.x as f64, n.y as f64, n.z as f64);
    let basis = [
        0.282_094_791_773_878_14,
        0.488_602_511_902_919_9 * y,
        0.488_602_511_902_919_9 * z,
        0.488_602_511_902_919_9 * x,
        1.092_548_430_592_079_2 * x * y,
        1.092_548_430_592_079_2 * y * z,
        0.315_391_565_252_520_04 * (3.0 * z * z - 1.0),
        1.092_548_430_592_079_2 * x * z,
        0.546_274_215_296_039_6 * (x * x - y * y),
    ];
    let band = [
        PI,
        2.0 * PI / 3.0,
        2.0 * PI / 3.0,
        2.0 * PI / 3.0,
        PI / 4.0,
        PI / 4.0,
        PI / 4.0,
        PI / 4.0,
        PI / 4.0,
    ];
    std::array::from_fn(|ch| {
        (0..9)
            .map(|k| band[k] * basis[k] * c[k * 3 + ch] as f64)
            .sum::<f64>() as f32
    })
}

fn read_layer(
    out: &Path,
    manifest: &proto::Manifest,
    page: usize,
    layer: &str,
    channels: &[&str],
) -> anyhow::Result<Vec<f32>> {
    let entry = &manifest.lightmaps[page];
    let file = &entry
        .layers
        .get(layer)
        .with_context(|| format!("no {layer} layer"))?
        .file;
    let img = formats::read_exr(
        out.join(file),
        formats::Channels::Named(channels),
        &formats::ReadLimits::default(),
    )?;
    ensure!(
        img.width == entry.width as usize && img.height == entry.height as usize,
        "{file}: {}x{}, the page is {}x{}",
        img.width,
        img.height,
        entry.width,
        entry.height
    );
    Ok(img.data)
}

/// The layers of one page of a Kiln bake: sh (27 floats), irradiance, ambient, directional
/// (RGB) and direction (XYZ) per texel.
struct PageLayers {
    sh: Vec<f32>,
    irradiance: Vec<f32>,
    ambient: Vec<f32>,
    directional: Vec<f32>,
    direction: Vec<f32>,
}

/// One Kiln bake of a scene: its times, load, valid flags and layers per page.
struct KilnRun {
    preset: Preset,
    bake_seconds: f64,
    total_seconds: f64,
    /// CPU seconds of the whole run (all threads).
    cpu_seconds: f64,
    /// Mean samples per covered texel (the pages' `samples_mean`, weighted by covered texels).
    samples_mean: f64,
    load: String,
    /// Per page, the valid flags (the coverage layer).
    valid: Vec<Vec<bool>>,
    pages: Vec<PageLayers>,
}

/// The three values at each compared texel's normal.
struct AtNormal {
    sh: Vec<[f32; 3]>,
    e_n: Vec<[f32; 3]>,
    pair: Vec<[f32; 3]>,
}

/// CPU seconds this process has used, all threads (`/proc/self/stat` utime + stime, in the
/// kernel's 100 Hz clock ticks): a time that a busy machine changes less than the wall clock.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest
        .split_whitespace()
        .skip(11)
        .take(2)
        .filter_map(|x| x.parse().ok())
        .collect();
    f.iter().sum::<f64>() / 100.0
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// `kiln bake LEVEL -o TMP --preset P --threads N` with a fresh cache, its layers read back.
///
/// With `bake`, the level is baked from a copy whose sidecar ends with `[bake]` and these lines
/// (the levels here have no `[bake]` section): `seed = 7` for Kiln's own noise from two seeds,
/// `samples = N` and `error_target = 0` for the fixed-sample curve.
fn kiln_run(
    level_path: &Path,
    preset: Preset,
    threads: usize,
    bake: Option<&str>,
) -> anyhow::Result<KilnRun> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("out");
    let mut scene = level_path.to_path_buf();
    if let Some(bake) = bake {
        let copy = dir.path().join("level");
        std::fs::create_dir(&copy)?;
        let stem = level_path
            .file_stem()
            .context("level file name")?
            .to_string_lossy();
        let from = level_path.parent().context("level folder")?;
        for f in [format!("{stem}.gltf"), format!("{stem}.bin")] {
            std::fs::copy(from.join(&f), copy.join(&f))?;
        }
        let sidecar = std::fs::read_to_string(from.join(format!("{stem}.kiln.toml")))?;
        ensure!(
            !sidecar.contains("[bake]"),
            "{stem}.kiln.toml has a [bake] section"
        );
        std::fs::write(
            copy.join(format!("{stem}.kiln.toml")),
            format!("{sidecar}\n[bake]\n{bake}\n"),
        )?;
        scene = copy.join(format!("{stem}.gltf"));
    }
    let req = BakeRequest {
        scene,
        out: out.clone(),
        preset,
        samples: None,
        bounces: None,
        threads: Some(threads),
        progress: false,
        cache: Some(dir.path().join("cache")),
        confine: Confine::LevelFolder,
    };
    let cpu0 = cpu_seconds();
    let manifest = kiln::bake::bake(&req)?;
    let cpu = cpu_seconds() - cpu0;
    let load = loadavg();
    let sh_names = kiln::bake::sh_channels();
    let sh_names: Vec<&str> = sh_names.iter().map(String::as_str).collect();
    let mut valid = Vec::new();
    let mut pages = Vec::new();
    for p in 0..manifest.lightmaps.len() {
        let layer = |name: &str, channels: &[&str]| read_layer(&out, &manifest, p, name, channels);
        let cov = layer("coverage", &["Y"])?;
        valid.push(cov.iter().map(|&c| c > 0.5).collect::<Vec<_>>());
        pages.push(PageLayers {
            sh: layer("sh", &sh_names)?,
            irradiance: layer("irradiance", &["R", "G", "B"])?,
            ambient: layer("ambient", &["R", "G", "B"])?,
            directional: layer("directional", &["R", "G", "B"])?,
            direction: layer("direction", &["X", "Y", "Z"])?,
        });
    }
    let timing = |k: &str| manifest.timings.get(k).copied().unwrap_or(f64::NAN);
    let (mut samples, mut covered) = (0.0, 0.0);
    for l in &manifest.lightmaps {
        let stat = |k: &str| l.stats.get(k).and_then(Value::as_f64).unwrap_or(0.0);
        samples += stat("samples_mean") * stat("covered_texels");
        covered += stat("covered_texels");
    }
    Ok(KilnRun {
        preset,
        // The page's tile jobs and their merge (tiles that ran side by side add up).
        bake_seconds: timing("bake_tile") + timing("bake"),
        total_seconds: timing("total"),
        cpu_seconds: cpu,
        samples_mean: samples / covered,
        load,
        valid,
        pages,
    })
}

impl KilnRun {
    fn at_normal(&self, texels: &[Texel]) -> anyhow::Result<AtNormal> {
        let (mut sh, mut e_n, mut pair) = (Vec::new(), Vec::new(), Vec::new());
        for t in texels {
            let l = &self.pages[t.page];
            let i = t.page_texel;
            ensure!(
                self.valid[t.page][i],
                "texel {i} of page {} is not valid at {}",
                t.page,
                self.preset.name()
            );
            let rgb = |v: &[f32]| [v[i * 3], v[i * 3 + 1], v[i * 3 + 2]];
            sh.push(sh_irradiance(&l.sh[i * 27..i * 27 + 27], t.normal));
            e_n.push(rgb(&l.irradiance));
            let d = Vec3::from_array(rgb(&l.direction));
            let cos = t.normal.dot(d).max(0.0);
            let (amb, dir) = (rgb(&l.ambient), rgb(&l.directional));
            pair.push(std::array::from_fn(|c| amb[c] + dir[c] * cos));
        }
        Ok(AtNormal { sh, e_n, pair })
    }
}

/// Pi times the Cycles value (E / pi) of every compared texel.
fn cycles_values(bake: &CyclesBake, texels: &[Texel]) -> anyhow::Result<Vec<[f32; 3]>> {
    texels
        .iter()
        .map(|t| {
            let img = bake
                .images
                .get(&t.node)
                .with_context(|| format!("no Cycles image of node {:?}", t.node))?;
            let v = img
                .get(t.region_texel)
                .context("Cycles image smaller than the region")?;
            Ok(v.map(|x| x * std::f32::consts::PI))
        })
        .collect()
}

/// The mapping check: mean and max distance, in texels, between Cycles' POSITION bake and
/// Kiln's sample positions, for the rows as read (`flip = false`) and flipped once more.
fn position_check(
    bake: &CyclesBake,
    level: &Level,
    texels: &[Texel],
    flip: bool,
) -> anyhow::Result<(f64, f64)> {
    let (mut sum, mut max) = (0.0f64, 0.0f64);
    for t in texels {
        let size = texel_size(level, &t.node);
        let (a, b) = (t.region_texel % size, t.region_texel / size);
        let b = if flip { size - 1 - b } else { b };
        let p = bake.images[&t.node][b * size + a];
        let gltf = Vec3::new(p[0], p[2], -p[1]);
        // One texel's world size: the node's world extent per texel along its UV square.
        let node = level.scene.nodes.iter().find(|n| n.name == t.node).unwrap();
        let pitch = texel_pitch(node, size);
        let d = (gltf - t.position).length() as f64 / pitch;
        sum += d;
        max = max.max(d);
    }
    Ok((sum / texels.len().max(1) as f64, max))
}

/// The UV square side (texels) of the node named `name`.
fn texel_size(level: &Level, name: &str) -> usize {
    let n = level
        .scene
        .nodes
        .iter()
        .position(|n| n.name == name)
        .unwrap();
    uv_square(level.layout.regions[n].as_ref().unwrap())
}

/// World length of one texel of `node` at `size` texels per side: sqrt(world area / UV area) /
/// size.
fn texel_pitch(node: &scene::Node, size: usize) -> f64 {
    let uvs = node.lightmap_uvs.as_ref().unwrap();
    let (mut uv_area, mut world_area) = (0.0f64, 0.0f64);
    for t in &node.indices {
        let [a, b, c] = t.map(|i| uvs[i as usize].as_dvec2());
        uv_area += (b - a).perp_dot(c - a).abs() * 0.5;
        let [p, q, r] = t.map(|i| node.positions[i as usize].as_dvec3());
        world_area += (q - p).cross(r - p).length() * 0.5;
    }
    (world_area / uv_area).sqrt() / size as f64
}

fn signed_pct(x: f64) -> String {
    format!("{:+.2}%", 100.0 * x)
}

fn pct(x: f64) -> String {
    format!("{:.2}%", 100.0 * x)
}

/// One reference scene: its folder, its level file, and the level loaded at `final` (through a
/// cache of its own, kept while the scene is in use).
struct RefScene {
    dir: std::path::PathBuf,
    level_path: std::path::PathBuf,
    level: Level,
    _cache: tempfile::TempDir,
}

impl RefScene {
    fn open(root: &Path, name: &str, threads: usize) -> anyhow::Result<Self> {
        let dir = root.join(name);
        let level_path = dir.join(format!("{name}.gltf"));
        let cache = tempfile::tempdir()?;
        let store = cas::Store::open(cache.path())?;
        let level = load(&level_path, Preset::Final, threads, &store)?;
        Ok(RefScene {
            dir,
            level_path,
            level,
            _cache: cache,
        })
    }
}

/// The mean of two Cycles bakes' values (pi times theirs) at `texels`.
fn mean_of(a: &[[f32; 3]], b: &[[f32; 3]]) -> Vec<[f32; 3]> {
    a.iter()
        .zip(b)
        .map(|(a, b)| std::array::from_fn(|c| 0.5 * (a[c] + b[c])))
        .collect()
}

fn compare(root: &Path, scenes: &[String], threads: usize) -> anyhow::Result<()> {
    let mut noise_rows = Vec::new();
    let mut bias_rows = Vec::new();
    let mut cycles_rows = Vec::new();
    let mut kiln_rows = Vec::new();
    let mut checks = Vec::new();
    for name in scenes {
        let RefScene {
            dir,
            level_path,
            level,
            _cache,
        } = RefScene::open(root, name, threads)?;
        let info: Value = serde_json::from_slice(&std::fs::read(dir.join("scene.json"))?)?;
        // Kiln's final bake decides the compared texels (its valid flags); preview must agree.
        let final_run = kiln_run(&level_path, Preset::Final, threads, None)?;
        let texels = compared_texels(&level, &final_run.valid);
        let preview_run = kiln_run(&level_path, Preset::Preview, threads, None)?;
        let final_seed = kiln_run(
            &level_path,
            Preset::Final,
            threads,
            Some(&format!("seed = {KILN_SEED}")),
        )?;

        let seed1 = CyclesBake::read(&dir.join("seed1"))?;
        let seed2 = CyclesBake::read(&dir.join("seed2"))?;
        let (r1, r2) = (
            cycles_values(&seed1, &texels)?,
            cycles_values(&seed2, &texels)?,
        );
        let reference = mean_of(&r1, &r2);
        // |seed1 - mean| = |seed1 - seed2| / 2: `seeds` is the noise of the mean of the two
        // (each seed's own is sqrt(2) times it), `seed_diff` their difference.
        let seeds = rel_rms(r1.iter().copied().zip(reference.iter().copied()));
        let seed_diff = 2.0 * seeds;
        let err = |v: &[[f32; 3]]| rel_rms(v.iter().copied().zip(reference.iter().copied()));

        let pos = CyclesBake::read(&dir.join("position"))?;
        let (mean_ok, max_ok) = position_check(&pos, &level, &texels, false)?;
        let (mean_bad, max_bad) = position_check(&pos, &level, &texels, true)?;
        let mut check = format!(
            "- **{name}**: {} compared texels of {} valid. Cycles POSITION against Kiln's texel \
             positions: mean {mean_ok:.3} texels, max {max_ok:.3} (rows flipped once more: mean \
             {mean_bad:.1}, max {max_bad:.1}).",
            texels.len(),
            final_run.valid.iter().flatten().filter(|v| **v).count(),
        );
        ensure!(
            max_ok < 0.5,
            "{name}: the texel mapping is off by {max_ok} texels"
        );
        for l in &level.scene.lights {
            let to_sun: Vec<f64> = info["sun"]["to_sun_gltf"]
                .as_array()
                .map(|a| a.iter().filter_map(Value::as_f64).collect())
                .unwrap_or_default();
            let angle = if to_sun.len() == 3 {
                let want = -DVec3::new(to_sun[0], to_sun[1], to_sun[2]).normalize();
                want.dot(l.direction.as_dvec3())
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees()
            } else {
                f64::NAN
            };
            check += &format!(
                " Light {:?}: {:?}, intensity {}, mode {:?}, {:.4} degrees from Blender's sun \
                 direction.",
                l.name, l.kind, l.intensity, l.mode, angle
            );
        }
        let emissive: Vec<String> = level
            .scene
            .materials
            .iter()
            .filter(|m| m.emissive.iter().any(|e| *e > 0.0))
            .map(|m| format!("{} emissive {:?}", m.name, m.emissive))
            .collect();
        if !emissive.is_empty() {
            check += &format!(" Emitters: {}.", emissive.join(", "));
        }
        checks.push(check);

        let time = |b: &CyclesBake| {
            let cpu = b.cpu_seconds();
            // The reference bakes of this commit predate the CPU time in bake.json.
            let cpu = if cpu.is_nan() {
                "-".to_owned()
            } else {
                format!("{cpu:.1} s")
            };
            format!("{:.1} s | {cpu} | {}", b.seconds(), b.load())
        };
        let (f0, f7) = (
            final_run.at_normal(&texels)?,
            final_seed.at_normal(&texels)?,
        );
        let kiln_diff = |a: &[[f32; 3]], b: &[[f32; 3]]| {
            // Against the mean of the two, doubled: the difference relative to the mean.
            let mean: Vec<[f32; 3]> = a
                .iter()
                .zip(b)
                .map(|(x, y)| std::array::from_fn(|c| 0.5 * (x[c] + y[c])))
                .collect();
            2.0 * rel_rms(a.iter().copied().zip(mean.iter().copied()))
        };
        noise_rows.push(vec![
            name.clone(),
            texels.len().to_string(),
            pct(seed_diff),
            pct(seeds),
            format!(
                "{} / {}",
                pct(kiln_diff(&f0.e_n, &f7.e_n)),
                pct(kiln_diff(&f0.pair, &f7.pair))
            ),
            format!("{}; {}", time(&seed1), time(&seed2)).replace(" | ", ", "),
        ]);
        for (n, sub) in CYCLES_RUNS {
            let b = CyclesBake::read(&dir.join(sub))?;
            ensure!(
                b.meta["samples"].as_u64() == Some(n as u64),
                "{sub}: not {n} samples"
            );
            cycles_rows.push(vec![
                name.clone(),
                format!("Cycles {n} spp"),
                pct(err(&cycles_values(&b, &texels)?)),
                time(&b),
            ]);
        }
        // Bias against noise: what of the final E_N's error the two noises do not explain, and
        // the mean level per node (Kiln and Cycles 1024 against the reference).
        let e_final = err(&f0.e_n);
        let (kiln_noise, ref_noise) = (kiln_diff(&f0.e_n, &f7.e_n) / 2f64.sqrt(), seeds);
        let unexplained = (e_final.powi(2) - kiln_noise.powi(2) - ref_noise.powi(2))
            .max(0.0)
            .sqrt();
        let c1024 = cycles_values(&CyclesBake::read(&dir.join("s1024"))?, &texels)?;
        let mut nodes: BTreeMap<&str, [f64; 4]> = BTreeMap::new();
        for (i, t) in texels.iter().enumerate() {
            let e = nodes.entry(t.node.as_str()).or_default();
            let sum = |v: [f32; 3]| v.iter().map(|x| *x as f64).sum::<f64>();
            e[0] += 1.0;
            e[1] += sum(f0.e_n[i]);
            e[2] += sum(c1024[i]);
            e[3] += sum(reference[i]);
        }
        let level_ratio = |k: usize| {
            let (a, r) = nodes
                .values()
                .fold((0.0, 0.0), |(a, r), e| (a + e[k], r + e[3]));
            a / r - 1.0
        };
        // Texels where the reference is smooth: each of the 4 neighbours is compared too and
        // within 5% of it. Elsewhere (a sun's shadow edge inside a chart) both bakers average
        // the same central half of the texel, but the noise of that average is larger.
        let index: BTreeMap<(&str, usize), usize> = texels
            .iter()
            .enumerate()
            .map(|(i, t)| ((t.node.as_str(), t.region_texel), i))
            .collect();
        let lum = |v: [f32; 3]| v.iter().map(|x| *x as f64).sum::<f64>();
        let smooth: Vec<usize> = (0..texels.len())
            .filter(|&i| {
                let t = &texels[i];
                let size = texel_size(&level, &t.node);
                let (a, b) = (t.region_texel % size, t.region_texel / size);
                let r = lum(reference[i]);
                [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .all(|(dx, dy)| {
                        let (u, v) = (a as i64 + dx, b as i64 + dy);
                        (0..size as i64).contains(&u)
                            && (0..size as i64).contains(&v)
                            && index
                                .get(&(t.node.as_str(), v as usize * size + u as usize))
                                .is_some_and(|&j| (lum(reference[j]) - r).abs() <= 0.05 * r)
                    })
            })
            .collect();
        let err_on =
            |v: &[[f32; 3]], set: &[usize]| rel_rms(set.iter().map(|&i| (v[i], reference[i])));
        bias_rows.push(format!(
            "| {name} | all | {} | {} | {} | {} / {} / {} | {} texels: {} (Kiln's noise there {}) |",
            texels.len(),
            signed_pct(level_ratio(1)),
            signed_pct(level_ratio(2)),
            pct(e_final),
            pct(kiln_noise),
            pct(unexplained),
            smooth.len(),
            pct(err_on(&f0.e_n, &smooth)),
            pct(kiln_diff(
                &smooth.iter().map(|&i| f0.e_n[i]).collect::<Vec<_>>(),
                &smooth.iter().map(|&i| f7.e_n[i]).collect::<Vec<_>>()
            ) / 2f64.sqrt()),
        ));
        for (node, e) in &nodes {
            bias_rows.push(format!(
                "| {name} | {node} | {} | {} | {} | | |",
                e[0],
                signed_pct(e[1] / e[3] - 1.0),
                signed_pct(e[2] / e[3] - 1.0)
            ));
        }
        for run in [&preview_run, &final_run] {
            let v = run.at_normal(&texels)?;
            kiln_rows.push(vec![
                name.clone(),
                format!("Kiln {} ({:.0} spp)", run.preset.name(), run.samples_mean),
                pct(err(&v.sh)),
                pct(err(&v.e_n)),
                pct(err(&v.pair)),
                format!("{:.1} s", run.bake_seconds),
                format!("{:.1} s", run.total_seconds),
                format!("{:.1} s", run.cpu_seconds),
                run.load.clone(),
            ]);
        }
    }
    println!("### The references\n");
    println!(
        "| scene | compared texels | Cycles 4096 spp, seed 1 against seed 2 | noise of their mean (the reference) | Kiln final, seed 0 against seed {KILN_SEED}: E_N / pair | reference bakes: wall, CPU, load (seed 1; seed 2) |"
    );
    println!("|---|---|---|---|---|---|");
    for r in &noise_rows {
        println!("| {} |", r.join(" | "));
    }
    println!("\n### Error at the normal against the reference, and time ({threads} threads)\n");
    println!(
        "| scene | baker | SH irradiance | E_N (irradiance layer) | final pair | bake (wall) | whole run (wall) | CPU | load after |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for name in scenes {
        for r in cycles_rows.iter().filter(|r| &r[0] == name) {
            let t: Vec<&str> = r[3].split(" | ").collect();
            println!(
                "| {} | {} | - | {} | - | {} | - | {} | {} |",
                r[0], r[1], r[2], t[0], t[1], t[2]
            );
        }
        for r in kiln_rows.iter().filter(|r| &r[0] == name) {
            println!("| {} |", r.join(" | "));
        }
    }
    println!("\n### Mean level and unexplained error (Kiln final, E_N)\n");
    println!(
        "| scene | node | texels | Kiln final E_N / reference - 1 | Cycles 1024 / reference - 1 | E_N error / Kiln's own noise / unexplained by both noises | E_N error where the reference is smooth |"
    );
    println!("|---|---|---|---|---|---|---|");
    for r in &bias_rows {
        println!("{r}");
    }
    println!("\n### Checks\n");
    for c in &checks {
        println!("{c}");
    }
    Ok(())
}

/// Kiln at fixed sample counts against Cycles at 16 to 1024: the `curve` mode (module doc).
fn curve(
    root: &Path,
    scenes: &[String],
    threads: usize,
    samples: &[u32],
    extra: &str,
) -> anyhow::Result<()> {
    println!("### Time against error at the normal, fixed samples ({threads} threads)\n");
    println!("| scene | baker | E_N error | pair error | CPU | load after |");
    println!("|---|---|---|---|---|---|");
    let mut to_error = Vec::new();
    for name in scenes {
        let RefScene {
            dir,
            level_path,
            level,
            _cache,
        } = RefScene::open(root, name, threads)?;
        let runs = samples
            .iter()
            .map(|n| {
                let bake = format!("samples = {n}\nmin_samples = {n}\nerror_target = 0{extra}");
                kiln_run(&level_path, Preset::Final, threads, Some(&bake)).map(|r| (*n, r))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        // Texels every run marks valid, so each point of the curve is over the same set.
        let mut valid = runs[0].1.valid.clone();
        for (_, r) in &runs[1..] {
            for (page, v) in valid.iter_mut().zip(&r.valid) {
                for (a, b) in page.iter_mut().zip(v) {
                    *a &= *b;
                }
            }
        }
        let texels = compared_texels(&level, &valid);
        let (s1, s2) = (
            CyclesBake::read(&dir.join("seed1"))?,
            CyclesBake::read(&dir.join("seed2"))?,
        );
        let reference = mean_of(&cycles_values(&s1, &texels)?, &cycles_values(&s2, &texels)?);
        let err = |v: &[[f32; 3]]| rel_rms(v.iter().copied().zip(reference.iter().copied()));
        let mut cycles = Vec::new();
        for (n, sub) in CYCLES_RUNS {
            let b = CyclesBake::read(&dir.join(sub))?;
            let e = err(&cycles_values(&b, &texels)?);
            println!(
                "| {name} | Cycles {n} spp | {} | - | {:.1} s | {} |",
                pct(e),
                b.cpu_seconds(),
                b.load()
            );
            cycles.push((n, e, b.cpu_seconds()));
        }
        let mut kiln = Vec::new();
        for (n, r) in &runs {
            let v = r.at_normal(&texels)?;
            let e = err(&v.e_n);
            println!(
                "| {name} | Kiln {n} spp | {} | {} | {:.1} s | {} |",
                pct(e),
                pct(err(&v.pair)),
                r.cpu_seconds,
                r.load
            );
            kiln.push((e, r.cpu_seconds));
        }
        for (n, e, t) in cycles {
            let (k, read) = time_to_error(&kiln, e);
            let mark = match read {
                Read::Interpolated => "",
                Read::Extrapolated => "~",
                Read::AtMost => "<= ",
            };
            to_error.push(format!(
                "| {name} | {n} | {} | {t:.1} s | {mark}{k:.1} s | {mark}{:.2} |",
                pct(e),
                k / t
            ));
        }
    }
    println!("\n### Kiln's CPU time to Cycles' error\n");
    println!(
        "| scene | Cycles spp | Cycles E_N error | Cycles CPU | Kiln CPU to that error | Kiln / Cycles |"
    );
    println!("|---|---|---|---|---|---|");
    for r in &to_error {
        println!("{r}");
    }
    Ok(())
}

/// How [`time_to_error`] read the curve.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Read {
    /// Between two of its points.
    Interpolated,
    /// Past its most accurate point, along the last segment's slope.
    Extrapolated,
    /// Above the error of its cheapest point: that point's seconds, an upper bound (extending
    /// the first segment would predict times below the level's fixed cost).
    AtMost,
}

/// The CPU time at which the curve `points` (error, seconds; in increasing seconds) reaches
/// `error`, interpolated linearly in log error against log seconds, and how it was read.
fn time_to_error(points: &[(f64, f64)], error: f64) -> (f64, Read) {
    let logs: Vec<(f64, f64)> = points.iter().map(|(e, t)| (e.ln(), t.ln())).collect();
    let target = error.ln();
    let at = |a: (f64, f64), b: (f64, f64)| {
        let f = (target - a.0) / (b.0 - a.0);
        (a.1 + f * (b.1 - a.1)).exp()
    };
    match logs.len() {
        0 | 1 => (f64::NAN, Read::Extrapolated),
        n => {
            for w in logs.windows(2) {
                let (hi, lo) = (w[0].0.max(w[1].0), w[0].0.min(w[1].0));
                if (lo..=hi).contains(&target) {
                    return (at(w[0], w[1]), Read::Interpolated);
                }
            }
            if target > logs[0].0 {
                (points[0].1, Read::AtMost)
            } else {
                (at(logs[n - 2], logs[n - 1]), Read::Extrapolated)
            }
        }
    }
}
