//! A level's job graph and the runner that does each job's work.
//!
//! [`plan`] turns a loaded [`Level`] into a [`pipeline::Graph`]:
//!
//! ```text
//! import ─┬─ bake_tile(page, rows)* ── bake(page) ── project(page) ─┬─ stitch(level) ─┬─ compress(page) ─┬─ restitch(level) ─┬─ package(page)
//!         └──────────────────────────────────────────────────────────┴─────────────────┴──────────────────┴───────────────────┘
//! ```
//!
//! A page's bake is its tile jobs, bands of its texel rows cut by `bake::plan_tiles` from the
//! layout's regions and `[bake] tile_texels`, and a `bake` job that merges them into the page's
//! layers; any tiling merges into the same bytes (`bake::tile`), so a changed `tile_texels`
//! reruns the tiles and nothing downstream of the merge.
//!
//! Stages a level does not need are not added: no stitch job without seams or with
//! `[stitch] enabled = false`, no compress job with `[compress] enabled = false`, no restitch job
//! without seams or with `restitch = false`, no occlusion volume job without a flagged node. Every job's parameters are the settings that
//! change its output (the raw sidecar section in canonical JSON, or the effective numbers), so a
//! changed setting reruns its stage and, through content addressing, only what its new output
//! changes.
//!
//! Blobs between jobs (all in the CAS, named by BLAKE3 of their bytes):
//! - `import/scene`: JSON `{"level", "nodes"}`, the canonical content digests;
//! - `bake_tile/tile`: one tile's texels, the `kiln.bake-tile` binary blob of `bake::tile`;
//! - `bake/radiance`, `bake/coverage`, `bake/irradiance`: the `sh`, `coverage` and `irradiance`
//!   layers' EXR files (the project job reads all three: `irradiance` is its fit's anchor, so
//!   `[project] anchor` re-projects without rebaking);
//! - `project/projected`, `stitch/p<i>`: EXR, channels `ambient.{R,G,B}`, `directional.{R,G,B}`,
//!   `direction.{X,Y,Z}` (32-bit float);
//! - `compress/compressed`, `compress/directional`: raw BC6H_UF16 blocks of the ambient and
//!   directional maps; `compress/direction`: raw BC7 blocks; `restitch/a<i>`, `restitch/d<i>`:
//!   the re-stitched BC6H blocks; `stitch/stitched` and `restitch/restitched`: their stats JSON;
//! - `package/<layer>`: the files of the manifest's layers; `package/manifest`: their names;
//! - `occlusion_volume/volume` (JSON header), `cone`, `unoccluded` (DDS) and `_ktx2` twins: one
//!   flagged node's occlusion volume, keyed by the node's content digest alone.

use std::collections::BTreeMap;

use cas::Digest;
use pipeline::{Graph, JobContext, JobError, JobId, JobKind, JobResult, JobSpec, Params};
use serde_json::{Map, Value, json};

use crate::layer::Layer;
use crate::level::Level;

/// The channels of a bake's `light` blob, in order: the dominant baked light's visible strength
/// and its direction (`bake::PageBake::light`).
pub const LIGHT_CHANNELS: [&str; 6] = [
    "strength.R",
    "strength.G",
    "strength.B",
    "direction.X",
    "direction.Y",
    "direction.Z",
];

/// The channels of a `projected` blob, in order.
pub const PROJECTED_CHANNELS: [&str; 9] = [
    "ambient.R",
    "ambient.G",
    "ambient.B",
    "directional.R",
    "directional.G",
    "directional.B",
    "direction.X",
    "direction.Y",
    "direction.Z",
];

/// The channel names of the `sh` layer, in the contract's order.
pub fn sh_channels() -> Vec<String> {
    (0..9)
        .flat_map(|c| ["R", "G", "B"].map(|ch| format!("c{c}.{ch}")))
        .collect()
}

/// The ids of a planned level's jobs, for reading the report.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The graph.
    pub graph: Graph,
    /// The import job.
    pub import: JobId,
    /// Per page: its bake tile jobs, in texel order.
    pub tiles: Vec<Vec<JobId>>,
    /// Per page: its bake job (the merge of its tiles).
    pub bake: Vec<JobId>,
    /// Per page: its projection job.
    pub project: Vec<JobId>,
    /// The stitch job, or why the level has none.
    pub stitch: Result<JobId, &'static str>,
    /// Per page: its compress job, when compression is on.
    pub compress: Vec<JobId>,
    /// The restitch job, or why the level has none.
    pub restitch: Result<JobId, &'static str>,
    /// Per page: its package job.
    pub package: Vec<JobId>,
    /// Per flagged node: (node index, its occlusion volume job).
    pub volumes: Vec<(usize, JobId)>,
}

/// The sidecar section `name` as canonical JSON (`""` when absent): TOML tables are ordered
/// maps, so equal settings give equal text.
fn section(level: &Level, name: &str) -> String {
    level
        .scene
        .settings
        .stages
        .get(name)
        .map(|v| serde_json::to_string(v).expect("TOML values serialize to JSON"))
        .unwrap_or_default()
}

/// The blocks a package job puts in containers, with their formats.
const COMPRESSED: [(Layer, formats::TextureFormat); 3] = [
    (Layer::AmbientBc6h, formats::TextureFormat::Bc6hUf16),
    (Layer::DirectionalBc6h, formats::TextureFormat::Bc6hUf16),
    (Layer::DirectionBc, formats::TextureFormat::Bc7Unorm),
];

/// The layers a package job writes, by the compress settings.
fn package_layers(level: &Level) -> Vec<Layer> {
    let mut layers = vec![
        Layer::Ambient,
        Layer::Directional,
        Layer::Direction,
        Layer::Preview,
    ];
    let c = &level.compress;
    if c.enabled {
        if c.container.dds() {
            layers.extend(COMPRESSED.map(|(l, _)| l));
        }
        if c.container.ktx2() {
            layers.extend(COMPRESSED.iter().filter_map(|(l, _)| l.ktx2_twin()));
        }
        layers.extend(COMPRESSED.iter().filter_map(|(l, _)| l.decoded()));
    }
    layers
}

/// Why the stitch step is not scheduled for `level`, if it is not (kept in [`Plan::stitch`]).
fn stitch_skipped(level: &Level) -> Option<&'static str> {
    if !level.stitch.enabled {
        Some("disabled by [stitch] enabled = false")
    } else if level.seams.edges.is_empty() {
        Some("the level has no seams")
    } else {
        None
    }
}

/// Why the restitch step is not scheduled for `level`, if it is not (kept in
/// [`Plan::restitch`]).
fn restitch_skipped(level: &Level) -> Option<&'static str> {
    if !level.compress.enabled {
        Some("compression is off")
    } else if !level.compress.restitch {
        Some("disabled by [compress] restitch = false")
    } else if let Some(why) = stitch_skipped(level) {
        Some(why)
    } else {
        None
    }
}

/// The restitch job's parameters: what changes its output.
fn restitch_params(level: &Level, base: Params) -> Params {
    let r = &level.restitch;
    base.with_str("stitch", section(level, "stitch"))
        .with_f64("endpoint_weight", r.endpoint_weight)
        .with_f64("source_weight", r.source_weight)
        .with_u64("iterations", r.iterations.into())
        .with_u64("search_sweeps", r.search_sweeps.into())
        .with_bool("reencode", r.reencode)
        .with_str("reencode_quality", r.reencode_quality.name)
        .with_f64("max_rmsle_rise", r.max_rmsle_rise)
}

/// The graph of `level`. `files` are the level's input files with their digests (the import
/// job's inputs: saving any of them is a new import key).
pub fn plan(level: &Level, files: &[(String, Digest)]) -> Plan {
    let name = level.name();
    let mut g = Graph::new();
    let mut import = JobSpec::new(JobKind::Import, name.clone());
    for (file, digest) in files {
        import = import.with_blob(file.clone(), *digest);
    }
    let import = g.add(import);
    let b = &level.bake;
    let pages = &level.layout.pages;
    let mut tiles = Vec::new();
    let mut bake = Vec::new();
    let mut project = Vec::new();
    for (p, page) in pages.iter().enumerate() {
        let label = format!("{name}/{}", page.id);
        let page_params = Params::new()
            .with_u64("page", p as u64)
            .with_str("id", page.id.clone())
            .with_u64("width", page.width.into())
            .with_u64("height", page.height.into());
        // Everything a texel's bake depends on besides the scene: a tile's key changes when
        // its texels (the range), the level (the scene input) or these change, and only then.
        let tile_params = page_params
            .clone()
            .with_u64("min_samples", b.min_samples.into())
            .with_u64("max_samples", b.max_samples.into())
            .with_u64("bounces", b.bounces.into())
            .with_u64("russian_roulette_after", b.russian_roulette_after.into())
            .with_u64("seed", b.seed)
            .with_f64("error_target", b.error_target.into())
            .with_str("sky", level.sky_key.clone())
            .with_u64("bake_version", bake::VERSION.into());
        let regions = level
            .layout
            .regions
            .iter()
            .flatten()
            .filter(|r| r.page == p)
            .map(|r| (r.x, r.y, r.size));
        let bands = bake::plan_tiles(
            page.width,
            page.height,
            regions,
            b.max_samples,
            &level.tiles,
        );
        let count = bands.len();
        let page_tiles: Vec<JobId> = bands
            .into_iter()
            .enumerate()
            .map(|(i, r)| {
                g.add(
                    JobSpec::new(JobKind::BakeTile, format!("{label} tile {}/{count}", i + 1))
                        .with_params(
                            tile_params
                                .clone()
                                .with_u64("start", r.start.into())
                                .with_u64("end", r.end.into()),
                        )
                        .with_input("scene", import, "scene"),
                )
            })
            .collect();
        let mut merge = JobSpec::new(JobKind::Bake, label.clone())
            .with_params(page_params)
            .with_input("scene", import, "scene")
            .with_output("coverage")
            .with_output("irradiance")
            .with_output("light");
        for (i, &t) in page_tiles.iter().enumerate() {
            merge = merge.with_input(format!("tile{i}"), t, "tile");
        }
        let job = g.add(merge);
        tiles.push(page_tiles);
        bake.push(job);
        project.push(
            g.add(
                JobSpec::new(JobKind::Project, label)
                    .with_params(
                        Params::new()
                            .with_u64("page", p as u64)
                            .with_str("project", section(level, "project"))
                            .with_str("anchor", level.project.anchor.as_str())
                            .with_str("lights", level.project.lights.as_str()),
                    )
                    .with_input("scene", import, "scene")
                    .with_input("radiance", job, "radiance")
                    .with_input("coverage", job, "coverage")
                    .with_input("irradiance", job, "irradiance")
                    .with_input("light", job, "light"),
            ),
        );
    }
    // What each page's final maps are: the stitch job's, or the projection's.
    let mut maps: Vec<(JobId, String)> = project.iter().map(|&j| (j, "projected".into())).collect();
    let stitch = stitch_skipped(level).map_or(Ok(()), Err).map(|()| {
        let mut spec = JobSpec::new(JobKind::Stitch, name.clone())
            .with_params(Params::new().with_str("stitch", section(level, "stitch")))
            .with_input("scene", import, "scene");
        for (p, &j) in project.iter().enumerate() {
            spec = spec
                .with_input(format!("p{p}"), j, "projected")
                .with_output(format!("p{p}"));
        }
        let id = g.add(spec);
        for (p, m) in maps.iter_mut().enumerate() {
            *m = (id, format!("p{p}"));
        }
        id
    });
    let compress_params = || {
        Params::new()
            .with_str("compress", section(level, "compress"))
            .with_str("quality", level.compress.quality.name)
    };
    let compress: Vec<JobId> = if level.compress.enabled {
        (0..pages.len())
            .map(|p| {
                g.add(
                    JobSpec::new(JobKind::Compress, format!("{name}/{}", pages[p].id))
                        .with_params(compress_params().with_u64("page", p as u64))
                        .with_input("maps", maps[p].0, maps[p].1.clone())
                        .with_output("directional")
                        .with_output("direction"),
                )
            })
            .collect()
    } else {
        Vec::new()
    };
    let restitch = restitch_skipped(level).map_or(Ok(()), Err).map(|()| {
        let mut spec = JobSpec::new(JobKind::Restitch, name.clone())
            .with_params(restitch_params(level, compress_params()))
            .with_input("scene", import, "scene");
        for (p, &c) in compress.iter().enumerate() {
            spec = spec
                .with_input(format!("maps{p}"), maps[p].0, maps[p].1.clone())
                .with_input(format!("a{p}"), c, "compressed")
                .with_input(format!("d{p}"), c, "directional")
                .with_output(format!("a{p}"))
                .with_output(format!("d{p}"));
        }
        g.add(spec)
    });
    let layers = package_layers(level);
    let mut package = Vec::new();
    for (p, page) in pages.iter().enumerate() {
        let mut spec = JobSpec::new(JobKind::Package, format!("{name}/{}", page.id))
            .with_params(
                Params::new().with_u64("page", p as u64).with_str(
                    "layers",
                    layers
                        .iter()
                        .map(|l| l.name())
                        .collect::<Vec<_>>()
                        .join(","),
                ),
            )
            .with_input("scene", import, "scene")
            .with_input("maps", maps[p].0, maps[p].1.clone())
            .with_input("coverage", bake[p], "coverage");
        if let Some(&c) = compress.get(p) {
            spec = spec.with_input("direction_bc", c, "direction");
            match restitch {
                Ok(r) => {
                    spec = spec
                        .with_input("ambient_bc6h", r, format!("a{p}"))
                        .with_input("directional_bc6h", r, format!("d{p}"));
                }
                Err(_) => {
                    spec = spec.with_input("ambient_bc6h", c, "compressed").with_input(
                        "directional_bc6h",
                        c,
                        "directional",
                    );
                }
            }
        }
        for l in &layers {
            spec = spec.with_output(l.name());
        }
        package.push(g.add(spec));
    }
    let volumes = (0..level.scene.nodes.len())
        .filter_map(|n| {
            let s = crate::occlusion::volume_settings(level, n)?;
            Some((n, g.add(crate::occlusion::volume_job(level, n, &s))))
        })
        .collect();
    Plan {
        volumes,
        graph: g,
        import,
        tiles,
        bake,
        project,
        stitch,
        compress,
        restitch,
        package,
    }
}

/// Does the work of a level's jobs, reading and writing blobs in `store`.
pub struct LevelRunner<'a> {
    /// The level.
    pub level: &'a Level,
    /// Where blobs live.
    pub store: &'a cas::Store,
    /// Called with (bake tile job, texels done, the tile's covered texels) while a tile bakes.
    pub progress: &'a (dyn Fn(JobId, u64, u64) + Sync),
}

/// How far the bake of a level is, in tiles: reported while tile `tile` (of `tiles`, numbered
/// over the whole level in page and texel order) bakes, with `done` of its `total` covered
/// texels done.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TileProgress {
    /// The tile's number in the level.
    pub tile: usize,
    /// The level's tiles.
    pub tiles: usize,
    /// Covered texels of the tile done.
    pub done: u64,
    /// Covered texels of the tile.
    pub total: u64,
}

/// A job failure from any displayable error.
pub(crate) fn fail(e: impl std::fmt::Display) -> JobError {
    JobError::failed(e.to_string())
}

/// The map of a JSON object (`json!({...})` literals); anything else is empty.
pub(crate) fn obj(v: Value) -> Map<String, Value> {
    match v {
        Value::Object(m) => m,
        _ => Map::new(),
    }
}

impl LevelRunner<'_> {
    fn put(&self, bytes: &[u8]) -> Result<Digest, JobError> {
        self.store.put(bytes).map_err(fail)
    }

    /// A level-wide job's stats: stored as its output `name` (a JSON blob) and as its stats.
    fn put_stats(&self, r: &mut JobResult, name: &str, stats: Value) -> Result<(), JobError> {
        let bytes = serde_json::to_vec(&stats).map_err(fail)?;
        r.outputs.insert(name.to_owned(), self.put(&bytes)?);
        r.stats = obj(stats);
        Ok(())
    }

    fn get(&self, inputs: &BTreeMap<String, Digest>, name: &str) -> Result<Vec<u8>, JobError> {
        let d = inputs
            .get(name)
            .ok_or_else(|| fail(format!("internal: input {name:?} missing")))?;
        self.store.get(d).map_err(fail)
    }

    /// Reads an EXR input's named channels.
    fn planes(
        &self,
        inputs: &BTreeMap<String, Digest>,
        name: &str,
        channels: &[&str],
    ) -> Result<formats::Image, JobError> {
        let bytes = self.get(inputs, name)?;
        formats::exr_from_bytes(
            &bytes,
            formats::Channels::Named(channels),
            &formats::ReadLimits::default(),
        )
        .map_err(fail)
    }

    fn page(&self, job: &JobSpec) -> Result<usize, JobError> {
        let p = job.params.get_u64("page").unwrap_or(u64::MAX) as usize;
        if p >= self.level.layout.pages.len() {
            return Err(fail(format!("internal: page {p} out of range")));
        }
        Ok(p)
    }

    fn import(&self) -> Result<JobResult, JobError> {
        let d = &self.level.digests;
        let bytes =
            serde_json::to_vec(&json!({"level": d.level, "nodes": d.nodes})).map_err(fail)?;
        let mut r = JobResult::default();
        r.outputs.insert("scene".into(), self.put(&bytes)?);
        r.stats = obj(json!({
            "nodes": self.level.scene.nodes.len(),
            "triangles": self.level.scene.triangle_count(),
            "files": self.level.files.len(),
        }));
        Ok(r)
    }

    fn bake_tile(&self, job: &JobSpec, ctx: &JobContext<'_>) -> Result<JobResult, JobError> {
        let level = self.level;
        let p = self.page(job)?;
        let range = match (job.params.get_u64("start"), job.params.get_u64("end")) {
            (Some(a), Some(b)) if a <= b && b <= u64::from(u32::MAX) => a as u32..b as u32,
            _ => return Err(fail("internal: a bake tile without a texel range")),
        };
        let raster = level.raster(p);
        let scene = level.bake_scene().map_err(fail)?;
        let report = |done: u64, total: u64| {
            (self.progress)(ctx.id(), done, total);
            if total > 0 {
                ctx.progress(done as f32 / total as f32);
            }
        };
        let cancelled = || ctx.is_cancelled();
        let tile = level
            .pool
            .install(|| {
                bake::bake_tile(
                    scene,
                    raster,
                    p as u32,
                    &level.bake,
                    range,
                    &report,
                    &cancelled,
                )
            })
            .ok_or_else(JobError::cancelled)?;
        let mut r = JobResult::default();
        r.outputs.insert("tile".into(), self.put(&tile.to_bytes())?);
        r.stats = obj(json!({
            "covered_texels": tile.texels.len(),
            "samples": tile.texels.iter().map(|t| u64::from(t.samples)).sum::<u64>(),
            "rays_traced": tile.texels.iter().map(|t| t.rays).sum::<u64>(),
        }));
        Ok(r)
    }

    fn bake(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
    ) -> Result<JobResult, JobError> {
        let level = self.level;
        let p = self.page(job)?;
        let page = &level.layout.pages[p];
        let raster = level.raster(p);
        let tiles = (0..)
            .map_while(|i| inputs.get(&format!("tile{i}")))
            .map(|d| bake::TileBake::from_bytes(&self.store.get(d).map_err(fail)?).map_err(fail))
            .collect::<Result<Vec<_>, JobError>>()?;
        let baked = bake::merge_tiles(raster, p as u32, &tiles).map_err(fail)?;
        let (w, h) = (page.width as usize, page.height as usize);
        let names = sh_channels();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let sh = formats::Image::from_data(w, h, &names, baked.sh).map_err(fail)?;
        let coverage = formats::Image::from_data(
            w,
            h,
            &["Y"],
            baked
                .valid
                .iter()
                .map(|&v| if v { 1.0 } else { 0.0 })
                .collect(),
        )
        .map_err(fail)?;
        // E_N at the normal, with the coverage as alpha (the projection layers' convention).
        let irradiance = formats::Image::from_data(
            w,
            h,
            &["R", "G", "B", "A"],
            baked
                .irradiance
                .chunks_exact(bake::IRRADIANCE_FLOATS)
                .zip(&baked.valid)
                .flat_map(|(e, &v)| [e[0], e[1], e[2], if v { 1.0 } else { 0.0 }])
                .collect(),
        )
        .map_err(fail)?;
        // The dominant baked light: visible strength R G B, direction X Y Z (bake's doc).
        let light = formats::Image::from_data(w, h, &LIGHT_CHANNELS, baked.light).map_err(fail)?;
        let f32 = formats::ExrOptions::f32();
        let mut r = JobResult::default();
        r.outputs.insert(
            "light".into(),
            self.put(&formats::exr_to_bytes(&light, &f32).map_err(fail)?)?,
        );
        r.outputs.insert(
            "irradiance".into(),
            self.put(&formats::exr_to_bytes(&irradiance, &f32).map_err(fail)?)?,
        );
        r.outputs.insert(
            "radiance".into(),
            self.put(&formats::exr_to_bytes(&sh, &f32).map_err(fail)?)?,
        );
        r.outputs.insert(
            "coverage".into(),
            self.put(&formats::exr_to_bytes(&coverage, &f32).map_err(fail)?)?,
        );
        let s = &baked.stats;
        r.stats = obj(json!({
            "charts": page.charts,
            "covered_texels": s.covered_texels,
            "invalid_texels": s.invalid_texels,
            "samples_mean": s.samples_mean,
            "samples_max": s.samples_max,
            "rays_traced": s.rays_traced,
            "tiles": tiles.len(),
        }));
        Ok(r)
    }

    fn valid(&self, inputs: &BTreeMap<String, Digest>) -> Result<Vec<bool>, JobError> {
        Ok(self
            .planes(inputs, "coverage", &["Y"])?
            .data
            .iter()
            .map(|&c| c == 1.0)
            .collect())
    }

    fn project(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
    ) -> Result<JobResult, JobError> {
        let level = self.level;
        let p = self.page(job)?;
        let names = sh_channels();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let sh = self.planes(inputs, "radiance", &names)?;
        let valid = self.valid(inputs)?;
        // E_N, the anchor of the fit: R G B of the bake's irradiance layer (A is the coverage).
        let irradiance: Vec<f32> = self
            .planes(inputs, "irradiance", &["R", "G", "B", "A"])?
            .data
            .chunks_exact(4)
            .flat_map(|px| [px[0], px[1], px[2]])
            .collect();
        let light = self.planes(inputs, "light", &LIGHT_CHANNELS)?;
        let frame = lightmap::TexelFrame::from_raster(level.raster(p), &valid);
        let projected = level
            .pool
            .install(|| {
                lightmap::project_with_lights(
                    &sh.data,
                    Some(&irradiance),
                    Some(&light.data),
                    &frame,
                    &level.project,
                )
            })
            .map_err(fail)?;
        let mut r = JobResult::default();
        r.outputs.insert(
            "projected".into(),
            self.put(&projected_bytes(&projected, sh.width, sh.height)?)?,
        );
        r.stats = obj(json!({
            "project_seconds": projected.stats.seconds,
            "project_bounded_channels": projected.stats.bounded_channels,
            "project_degenerate_texels": projected.stats.degenerate_texels,
            "project_anchor": projected.stats.anchor.map(|a| anchor_stats_json(&a)),
            "project_lights": projected.stats.lights.map(|l| json!({
                "mode": level.project.lights.as_str(),
                "lit_texels": l.lit_texels,
                "exact_texels": l.exact_texels,
                "blended_texels": l.blended_texels,
            })),
        }));
        Ok(r)
    }

    fn read_projected(
        &self,
        inputs: &BTreeMap<String, Digest>,
        name: &str,
    ) -> Result<lightmap::Projected, JobError> {
        let img = self.planes(inputs, name, &PROJECTED_CHANNELS)?;
        let px = img.data.chunks_exact(9);
        Ok(lightmap::Projected {
            ambient: px.clone().map(|c| [c[0], c[1], c[2]]).collect(),
            directional: px.clone().map(|c| [c[3], c[4], c[5]]).collect(),
            direction: px.map(|c| glam::Vec3::new(c[6], c[7], c[8])).collect(),
            stats: Default::default(),
        })
    }

    fn stitch(&self, inputs: &BTreeMap<String, Digest>) -> Result<JobResult, JobError> {
        let level = self.level;
        let mut pages = (0..level.layout.pages.len())
            .map(|p| self.read_projected(inputs, &format!("p{p}")))
            .collect::<Result<Vec<_>, _>>()?;
        let report = level
            .pool
            .install(|| crate::stitching::stitch_projected(&mut pages, &level.seams, &level.stitch))
            .map_err(fail)?;
        let mut r = JobResult::default();
        for (p, (proj, page)) in pages.iter().zip(&level.layout.pages).enumerate() {
            let bytes = projected_bytes(proj, page.width as usize, page.height as usize)?;
            r.outputs.insert(format!("p{p}"), self.put(&bytes)?);
        }
        self.put_stats(
            &mut r,
            "stitched",
            json!({"pages": report.pages, "seconds": report.seconds}),
        )?;
        Ok(r)
    }

    fn compress(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
    ) -> Result<JobResult, JobError> {
        let level = self.level;
        let p = self.page(job)?;
        let page = &level.layout.pages[p];
        let (w, h) = (page.width as usize, page.height as usize);
        let maps = self.read_projected(inputs, "maps")?;
        let q = level.compress.quality;
        let t = std::time::Instant::now();
        let (ambient, sa) = level
            .pool
            .install(|| bcn::encode::encode_bc6h(&maps.ambient, w, h, q))
            .map_err(fail)?;
        let (directional, sd) = level
            .pool
            .install(|| bcn::encode::encode_bc6h(&maps.directional, w, h, q))
            .map_err(fail)?;
        let dirs: Vec<[f32; 3]> = maps.direction.iter().map(|d| d.to_array()).collect();
        let (direction, sl) = level
            .pool
            .install(|| bcn::encode::encode_directions(&dirs, w, h))
            .map_err(fail)?;
        let mut r = JobResult::default();
        r.outputs.insert("compressed".into(), self.put(&ambient)?);
        r.outputs
            .insert("directional".into(), self.put(&directional)?);
        r.outputs.insert("direction".into(), self.put(&direction)?);
        r.stats = obj(json!({
            "quality": q.name,
            "ambient_rmsle": sa.rmsle,
            "directional_rmsle": sd.rmsle,
            "clamped_values": sa.clamped.total() + sd.clamped.total(),
            "direction_format": "BC7_UNORM xyz*0.5+0.5",
            "direction_mean_degrees": sl.mean_degrees,
            "direction_max_degrees": sl.max_degrees,
            "direction_invalid": sl.invalid,
            "encode_seconds": t.elapsed().as_secs_f64(),
        }));
        Ok(r)
    }

    fn restitch(&self, inputs: &BTreeMap<String, Digest>) -> Result<JobResult, JobError> {
        let level = self.level;
        let n = level.layout.pages.len();
        let sources = (0..n)
            .map(|p| self.read_projected(inputs, &format!("maps{p}")))
            .collect::<Result<Vec<_>, _>>()?;
        // One layer's pages re-stitched, on the level's pool.
        let layer = |ambient: bool| -> Result<_, JobError> {
            let prefix = if ambient { "a" } else { "d" };
            let mut pages = Vec::with_capacity(n);
            let mut source = Vec::with_capacity(n);
            for (p, (page, s)) in level.layout.pages.iter().zip(&sources).enumerate() {
                pages.push(bcn::restitch::CompressedPage {
                    width: page.width,
                    height: page.height,
                    blocks: self.get(inputs, &format!("{prefix}{p}"))?,
                });
                let texels = if ambient { &s.ambient } else { &s.directional };
                source.push(stitch::PageMap {
                    width: page.width,
                    height: page.height,
                    channels: 3,
                    data: texels.iter().flatten().copied().collect(),
                });
            }
            let s = bcn::restitch::restitch_bc6h(
                &mut pages,
                &source,
                &level.seams,
                &level.stitch,
                &level.restitch,
            )
            .map_err(fail)?;
            Ok((pages, s))
        };
        // The two layers are independent: side by side (each also parallel over its seam
        // components), written in a fixed order.
        let (ambient, directional) = level
            .pool
            .install(|| rayon::join(|| layer(true), || layer(false)));
        let mut r = JobResult::default();
        let mut stats = Map::new();
        for (name, prefix, result) in [("ambient", "a", ambient), ("directional", "d", directional)]
        {
            let (pages, s) = result?;
            for (p, page) in pages.iter().enumerate() {
                r.outputs
                    .insert(format!("{prefix}{p}"), self.put(&page.blocks)?);
            }
            stats.insert(
                name.to_owned(),
                json!({
                    "seam_error_stitched": s.seam_error_source,
                    "seam_error_compressed": s.seam_error_plain,
                    "seam_error_restitched": s.seam_error_restitched,
                    "rmsle_compressed": s.rmsle_plain,
                    "rmsle_restitched": s.rmsle_restitched,
                    "seam_blocks": s.seam_blocks,
                    "blocks_changed": s.blocks_changed,
                    "blocks_reencoded": s.blocks_reencoded,
                    "continuous_fallback": s.continuous_fallback,
                    "restitch_seconds": s.seconds,
                }),
            );
        }
        self.put_stats(&mut r, "restitched", json!({ "layers": stats }))?;
        Ok(r)
    }

    fn package(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
    ) -> Result<JobResult, JobError> {
        let level = self.level;
        let p = self.page(job)?;
        let page = &level.layout.pages[p];
        let (w, h) = (page.width as usize, page.height as usize);
        let maps = self.read_projected(inputs, "maps")?;
        let valid = self.valid(inputs)?;
        let mut r = JobResult::default();
        let f32 = formats::ExrOptions::f32();
        let cov = |i: usize| if valid[i] { 1.0 } else { 0.0 };
        let rgba = |v: &[[f32; 3]]| {
            v.iter()
                .enumerate()
                .flat_map(|(i, c)| [c[0], c[1], c[2], cov(i)])
                .collect::<Vec<f32>>()
        };
        let mut files: Vec<(Layer, Vec<u8>)> = Vec::new();
        for (name, data) in [
            (Layer::Ambient, rgba(&maps.ambient)),
            (Layer::Directional, rgba(&maps.directional)),
        ] {
            let img = formats::Image::from_data(w, h, &["R", "G", "B", "A"], data).map_err(fail)?;
            files.push((name, formats::exr_to_bytes(&img, &f32).map_err(fail)?));
        }
        let dir = formats::Image::from_data(
            w,
            h,
            &["X", "Y", "Z"],
            maps.direction.iter().flat_map(|d| d.to_array()).collect(),
        )
        .map_err(fail)?;
        files.push((
            Layer::Direction,
            formats::exr_to_bytes(&dir, &f32).map_err(fail)?,
        ));
        // A thumbnail for editors: the runtime model's irradiance at each texel's normal.
        let frame = lightmap::TexelFrame::from_raster(level.raster(p), &valid);
        let preview: Vec<f32> = (0..w * h)
            .flat_map(|i| {
                let cos = frame.normals[i].dot(maps.direction[i]).max(0.0);
                let (a, d) = (maps.ambient[i], maps.directional[i]);
                [a[0] + d[0] * cos, a[1] + d[1] * cos, a[2] + d[2] * cos]
            })
            .collect();
        let preview = formats::Image::from_data(w, h, &["R", "G", "B"], preview).map_err(fail)?;
        files.push((
            Layer::Preview,
            formats::png_preview_to_bytes(
                &preview,
                &["R", "G", "B"],
                &formats::PreviewSettings::default(),
            )
            .map_err(fail)?,
        ));
        if inputs.contains_key(Layer::AmbientBc6h.name()) {
            let c = &level.compress;
            for (layer, format) in COMPRESSED {
                let blocks = self.get(inputs, layer.name())?;
                let texture = formats::Texture {
                    format,
                    dimension: formats::Dimension::D2 {
                        width: page.width,
                        height: page.height,
                    },
                    data: &blocks,
                };
                if c.container.dds() {
                    files.push((layer, formats::dds_to_bytes(&texture).map_err(fail)?));
                }
                if let Some(twin) = layer.ktx2_twin().filter(|_| c.container.ktx2()) {
                    files.push((twin, formats::ktx2_to_bytes(&texture).map_err(fail)?));
                }
                if let Some(name) = layer.decoded() {
                    // What the GPU will sample, as a half-float EXR any tool opens.
                    let decoded = bcn::restitch::CompressedPage {
                        width: page.width,
                        height: page.height,
                        blocks,
                    }
                    .decode()
                    .map_err(fail)?;
                    let img = formats::Image::from_data(
                        w,
                        h,
                        &["R", "G", "B"],
                        decoded.iter().flatten().copied().collect(),
                    )
                    .map_err(fail)?;
                    files.push((
                        name,
                        formats::exr_to_bytes(&img, &formats::ExrOptions::f16()).map_err(fail)?,
                    ));
                }
            }
        }
        let mut names = Vec::new();
        for (layer, bytes) in files {
            let name = layer.name();
            if !job.declares_output(name) {
                return Err(fail(format!(
                    "internal: package wrote undeclared layer {name}"
                )));
            }
            r.outputs.insert(name.to_owned(), self.put(&bytes)?);
            names.push(name);
        }
        r.outputs.insert(
            "manifest".into(),
            self.put(&serde_json::to_vec(&names).map_err(fail)?)?,
        );
        Ok(r)
    }
}

/// The `project_anchor` object of a page's stats: the fit's errors at the normal (against the
/// bake's E_N) and over the hemisphere (against the SH), before and after the anchor, and the
/// texels whose anchor was rejected, by reason (see `lightmap::project`).
fn anchor_stats_json(a: &lightmap::AnchorStats) -> Value {
    let errors = |e: &lightmap::FitErrors| {
        json!({
            "normal_error_mean": e.normal_mean,
            "normal_error_max": e.normal_max,
            "hemisphere_error": e.hemisphere,
        })
    };
    json!({
        "anchor": a.anchor.as_str(),
        "measured_texels": a.measured_texels,
        "before": errors(&a.before),
        "after": errors(&a.after),
        "rejected": {
            "texels": a.rejected_negative + a.rejected_non_finite,
            "negative_irradiance": a.rejected_negative,
            "non_finite_irradiance": a.rejected_non_finite,
        },
    })
}

/// A projected page as a `projected` blob.
fn projected_bytes(p: &lightmap::Projected, w: usize, h: usize) -> Result<Vec<u8>, JobError> {
    let data: Vec<f32> = (0..w * h)
        .flat_map(|i| {
            let (a, d, l) = (p.ambient[i], p.directional[i], p.direction[i]);
            [a[0], a[1], a[2], d[0], d[1], d[2], l.x, l.y, l.z]
        })
        .collect();
    let img = formats::Image::from_data(w, h, &PROJECTED_CHANNELS, data).map_err(fail)?;
    formats::exr_to_bytes(&img, &formats::ExrOptions::f32()).map_err(fail)
}

impl pipeline::Runner for LevelRunner<'_> {
    fn run(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
        ctx: &JobContext<'_>,
    ) -> Result<JobResult, JobError> {
        if ctx.is_cancelled() {
            return Err(JobError::cancelled());
        }
        match job.kind {
            JobKind::Import => self.import(),
            JobKind::BakeTile => self.bake_tile(job, ctx),
            JobKind::Bake => self.bake(job, inputs),
            JobKind::Project => self.project(job, inputs),
            JobKind::Stitch => self.stitch(inputs),
            JobKind::Compress => self.compress(job, inputs),
            JobKind::Restitch => self.restitch(inputs),
            JobKind::Package => self.package(job, inputs),
            JobKind::OcclusionVolume => crate::occlusion::run_volume(self.level, self.store, job),
            other => Err(fail(format!("kiln bake does not plan {other} jobs"))),
        }
    }
}
