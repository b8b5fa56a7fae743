//! A level's job graph: which jobs it has, their parameters and how their outputs feed each other.
//!
//! [`plan`] turns a loaded [`Level`] (its settings, and the layout and seams that decide how many
//! jobs there are) into a [`pipeline::Graph`]; [`crate::runner`] does each job's work.
//!
//! ```text
//! files ─ import ─┬─ layout ─┬─ seams ──────────────────────────────┬────────────┬─────────────┐
//!                 │          └─ raster(page) ─┬─────────────────────┼─────────┐  │             │
//!                 ├─ node_mesh(node) ─ occlusion_volume(node)       │         │  │             │
//!                 └─ bake_tile(page, rows)* ── bake(page) ── project(page) ─ stitch(level) ─ compress(page) ─ restitch(level) ─ package(page)
//! ```
//!
//! (Every bake tile also reads its page's raster; project and package read it too.)
//!
//! The import, layout and seams jobs run first on their own ([`front`], from `Level::load`):
//! the plan needs the layout (how many pages, which tiles) and the seams (whether to stitch).
//! They are in the full graph again under the same keys, so there they are cache hits.
//!
//! A page's bake is its tile jobs, bands of its texel rows cut by `bake::plan_tiles` from the
//! layout's regions and `[bake] tile_texels`, and a `bake` job that merges them into the page's
//! layers; any tiling merges into the same bytes (`bake::tile`), so a changed `tile_texels`
//! reruns the tiles and nothing downstream of the merge.
//!
//! Stages a level does not need are not added: no stitch job without seams or with
//! `[stitch] enabled = false`, no compress job with `[compress] enabled = false`, no restitch job
//! without seams or with `restitch = false`, no occlusion volume job without a flagged node; the
//! reason is kept in the [`Plan`]. Every job's parameters are the settings that change its
//! output (the raw sidecar section in canonical JSON, or the effective numbers), which is also
//! all a runner knows of them, so a changed setting reruns its stage and, through content
//! addressing, only what its new output changes.
//!
//! Blobs between jobs (all in the CAS, named by BLAKE3 of their bytes; the JSON artifacts'
//! encodings are in [`crate::artifact`]):
//! - the level's files (the import's inputs, named by their path relative to the level's folder);
//! - `import/scene`, `import/sky`, `layout/layout`, `raster/raster`, `seams/seams`,
//!   `node_mesh/mesh`: JSON artifacts;
//! - `bake_tile/tile`: one tile's texels, the `kiln.bake-tile` binary blob of `bake::tile`;
//! - `bake/radiance`, `bake/coverage`, `bake/irradiance`, `bake/light`: the `sh`, `coverage`
//!   and `irradiance` layers' EXR files and the dominant light (the project job reads all four:
//!   `irradiance` is its fit's anchor, so `[project] anchor` re-projects without rebaking);
//! - `project/projected`, `stitch/p<i>`: EXR, channels `ambient.{R,G,B}`, `directional.{R,G,B}`,
//!   `direction.{X,Y,Z}` (32-bit float);
//! - `compress/compressed`, `compress/directional`: raw BC6H_UF16 blocks of the ambient and
//!   directional maps; `compress/direction`: raw BC7 blocks; `restitch/a<i>`, `restitch/d<i>`:
//!   the re-stitched BC6H blocks; `stitch/stitched` and `restitch/restitched`: their stats JSON;
//! - `stitch/e<i>`, `restitch/e<i>`: page `i`'s seam errors per texel, half-float EXR, channels
//!   `ambient.projected`, `ambient.stitched` (`directional.` the same) from the stitch job and
//!   `.compressed`, `.restitched` from the restitch job (`crate::stitching::seam_error_channels`);
//!   the package job merges them into the `seam_error` layer;
//! - `package/<layer>`: the files of the manifest's layers; `package/manifest`: their names;
//! - `occlusion_volume/volume` (JSON header), `cone`, `unoccluded` (DDS) and `_ktx2` twins: one
//!   flagged node's occlusion volume, keyed by its mesh alone.

use cas::Digest;
use pipeline::{Graph, JobId, JobKind, JobSpec, Params};

use crate::layer::Layer;
use crate::level::Level;
use crate::runner::COMPRESSED;

/// The ids of a planned level's jobs, for reading the report.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The graph.
    pub graph: Graph,
    /// The import job.
    pub import: JobId,
    /// The layout job.
    pub layout: JobId,
    /// The seams job.
    pub seams: JobId,
    /// Per page: its raster job.
    pub raster: Vec<JobId>,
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

/// The sidecar section `name` of `settings` as canonical JSON (`""` when absent): TOML tables
/// are ordered maps, so equal settings give equal text.
pub fn section_of(settings: &scene::LevelSettings, name: &str) -> String {
    settings
        .stages
        .get(name)
        .map(|v| serde_json::to_string(v).expect("TOML values serialize to JSON"))
        .unwrap_or_default()
}

fn section(level: &Level, name: &str) -> String {
    section_of(&level.settings, name)
}

/// The jobs every plan starts with, which `Level::load` runs before planning the rest: the
/// import of the level's files (`inputs`: name relative to the level's folder, digest; saving
/// any of them is a new import key), the layout and the seams (`stitch`: the `[stitch]`
/// section, [`section_of`]).
pub fn front(
    g: &mut Graph,
    name: &str,
    level_file: &str,
    inputs: &[(String, Digest)],
    stitch: &str,
) -> [JobId; 3] {
    let mut import = JobSpec::new(JobKind::Import, name)
        .with_params(Params::new().with_str("level", level_file));
    for (file, digest) in inputs {
        import = import.with_blob(file.clone(), *digest);
    }
    let import = g.add(import);
    let layout = g.add(JobSpec::new(JobKind::Layout, name).with_input("scene", import, "scene"));
    let seams = g.add(
        JobSpec::new(JobKind::Seams, name)
            .with_params(Params::new().with_str("stitch", stitch))
            .with_input("scene", import, "scene")
            .with_input("layout", layout, "layout"),
    );
    [import, layout, seams]
}

/// The layers a package job writes, by the compress settings.
fn package_layers(level: &Level) -> Vec<Layer> {
    let mut layers = vec![
        Layer::Ambient,
        Layer::Directional,
        Layer::Direction,
        Layer::Preview,
        Layer::Frame,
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

/// The graph of `level`.
pub fn plan(level: &Level) -> Plan {
    let name = level.name();
    let mut g = Graph::new();
    let [import, layout, seams] = front(
        &mut g,
        &name,
        &level.level_file,
        &level.inputs,
        &section(level, "stitch"),
    );
    let pages = &level.layout.pages;
    let per_page: Vec<PageJobs> = pages
        .iter()
        .enumerate()
        .map(|(p, page)| page_jobs(&mut g, level, (p, page), import, layout))
        .collect();
    let raster: Vec<JobId> = per_page.iter().map(|j| j.raster).collect();
    let bake: Vec<JobId> = per_page.iter().map(|j| j.bake).collect();
    let project: Vec<JobId> = per_page.iter().map(|j| j.project).collect();
    let tiles: Vec<Vec<JobId>> = per_page.into_iter().map(|j| j.tiles).collect();
    // What each page's final maps are: the stitch job's, or the projection's.
    let mut maps: Vec<(JobId, String)> = project.iter().map(|&j| (j, "projected".into())).collect();
    let stitch = stitch_skipped(level).map_or(Ok(()), Err).map(|()| {
        let mut spec = JobSpec::new(JobKind::Stitch, name.clone())
            .with_params(Params::new().with_str("stitch", section(level, "stitch")))
            .with_input("seams", seams, "seams");
        for (p, &j) in project.iter().enumerate() {
            spec = spec
                .with_input(format!("p{p}"), j, "projected")
                .with_output(format!("p{p}"))
                .with_output(format!("e{p}"));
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
            .with_input("seams", seams, "seams");
        for (p, &c) in compress.iter().enumerate() {
            spec = spec
                .with_input(format!("maps{p}"), maps[p].0, maps[p].1.clone())
                .with_input(format!("a{p}"), c, "compressed")
                .with_input(format!("d{p}"), c, "directional")
                .with_output(format!("a{p}"))
                .with_output(format!("d{p}"))
                .with_output(format!("e{p}"));
        }
        g.add(spec)
    });
    let mut layers = package_layers(level);
    // The seam errors of every stage the level has (the stitch and restitch jobs' `e<i>`).
    let errors: Vec<(&str, JobId)> = [
        ("seam_error_stitch", &stitch),
        ("seam_error_restitch", &restitch),
    ]
    .into_iter()
    .filter_map(|(input, job)| job.as_ref().ok().map(|&j| (input, j)))
    .collect();
    if !errors.is_empty() {
        layers.push(Layer::SeamError);
    }
    let package = pages
        .iter()
        .enumerate()
        .map(|(p, page)| {
            let bc = compress.get(p).map(|&c| (c, restitch));
            package_job(
                &mut g,
                &name,
                (p, page),
                &layers,
                (raster[p], &maps[p], bake[p]),
                bc,
                &errors,
            )
        })
        .collect();
    let volumes = (0..level.scene.nodes.len())
        .filter_map(|n| {
            let s = crate::occlusion::volume_settings(level, n)?;
            Some((
                n,
                crate::occlusion::volume_job(&mut g, level, import, n, &s),
            ))
        })
        .collect();
    Plan {
        volumes,
        graph: g,
        import,
        layout,
        seams,
        raster,
        tiles,
        bake,
        project,
        stitch,
        compress,
        restitch,
        package,
    }
}

/// A page's jobs up to its projection.
struct PageJobs {
    raster: JobId,
    tiles: Vec<JobId>,
    bake: JobId,
    project: JobId,
}

/// Page `p`'s raster, bake tiles, merge (the `bake` job) and projection.
fn page_jobs(
    g: &mut Graph,
    level: &Level,
    (p, page): (usize, &atlas::Page),
    import: JobId,
    layout: JobId,
) -> PageJobs {
    let name = level.name();
    let b = &level.bake;
    let label = format!("{name}/{}", page.id);
    let page_params = Params::new().with_u64("page", p as u64);
    let r = g.add(
        JobSpec::new(JobKind::Raster, label.clone())
            .with_params(page_params.clone())
            .with_input("scene", import, "scene")
            .with_input("layout", layout, "layout"),
    );
    // Everything a texel's bake depends on besides the scene and the raster: a tile's key
    // changes when its texels (the range), the level (the scene, sky and raster inputs) or
    // these change, and only then.
    let tile_params = page_params
        .clone()
        .with_u64("min_samples", b.min_samples.into())
        .with_u64("max_samples", b.max_samples.into())
        .with_u64("bounces", b.bounces.into())
        .with_u64("russian_roulette_after", b.russian_roulette_after.into())
        .with_u64("seed", b.seed)
        .with_f64("error_target", b.error_target.into())
        .with_bool("stop_black_texels", b.stop_black_texels)
        .with_u64("bake_version", bake::VERSION.into());
    let regions = level
        .layout
        .regions
        .iter()
        .flatten()
        .filter(|r| r.page == p)
        .map(|r| (r.x, r.y, r.width, r.height));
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
        .map(|(i, band)| {
            g.add(
                JobSpec::new(JobKind::BakeTile, format!("{label} tile {}/{count}", i + 1))
                    .with_params(
                        tile_params
                            .clone()
                            .with_u64("start", band.start.into())
                            .with_u64("end", band.end.into()),
                    )
                    .with_input("scene", import, "scene")
                    .with_input("sky", import, "sky")
                    .with_input("raster", r, "raster"),
            )
        })
        .collect();
    // The filter across texels runs in the merge: changing it re-merges, never re-bakes.
    let mut merge = JobSpec::new(JobKind::Bake, label.clone())
        .with_params(
            page_params
                .clone()
                .with_u64("charts", page.charts.into())
                .with_u64("denoise_radius", b.denoise.radius.into())
                .with_f64("denoise_k", b.denoise.k.into())
                .with_u64("bake_version", bake::VERSION.into()),
        )
        .with_input("raster", r, "raster")
        .with_output("coverage")
        .with_output("irradiance")
        .with_output("light")
        .with_output("samples");
    for (i, &t) in page_tiles.iter().enumerate() {
        merge = merge.with_input(format!("tile{i}"), t, "tile");
    }
    let job = g.add(merge);
    let project = g.add(
        JobSpec::new(JobKind::Project, label)
            .with_params(
                page_params
                    .with_str("project", section(level, "project"))
                    .with_str("anchor", level.project.anchor.as_str())
                    .with_str("lights", level.project.lights.as_str()),
            )
            .with_input("raster", r, "raster")
            .with_input("radiance", job, "radiance")
            .with_input("coverage", job, "coverage")
            .with_input("irradiance", job, "irradiance")
            .with_input("light", job, "light"),
    );
    PageJobs {
        raster: r,
        tiles: page_tiles,
        bake: job,
        project,
    }
}

/// Page `p`'s package job: its layers from the raster, the final maps (`maps`: the job and
/// output), the merge's coverage and, when compressed, the BC layers (`bc`: the compress job
/// and the re-stitch job, or why there is none).
fn package_job(
    g: &mut Graph,
    name: &str,
    (p, page): (usize, &atlas::Page),
    layers: &[Layer],
    (raster, maps, bake): (JobId, &(JobId, String), JobId),
    bc: Option<(JobId, Result<JobId, &'static str>)>,
    seam_errors: &[(&str, JobId)],
) -> JobId {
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
        .with_input("raster", raster, "raster")
        .with_input("maps", maps.0, maps.1.clone())
        .with_input("coverage", bake, "coverage");
    if let Some((c, restitch)) = bc {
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
    for &(input, job) in seam_errors {
        spec = spec.with_input(input, job, format!("e{p}"));
    }
    for l in layers {
        spec = spec.with_output(l.name());
    }
    g.add(spec)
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
