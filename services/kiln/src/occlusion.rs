//! Occlusion precompute as jobs: the cone-sphere table (`kiln occlusion table`) and one
//! occlusion volume per node flagged `extras.kiln.occlusion_volume` (inside `kiln bake`).
//!
//! Both are [`pipeline::JobKind::OcclusionTable`] / [`pipeline::JobKind::OcclusionVolume`] jobs
//! keyed by their parameters (and, for a volume, the node's mesh), so an unchanged
//! table or node is a cache hit.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context as _, bail};
use cas::Digest;
use pipeline::{Graph, JobContext, JobError, JobKind, JobResult, JobSpec, Params};
use serde_json::{Value, json};

use crate::level::Level;
use crate::runner::{fail, obj};

/// What `kiln occlusion table` was asked to do.
#[derive(Debug, Clone)]
pub struct TableRequest {
    /// Output file: `.dds`, `.ktx2` or `.exr` writes that format; any other name writes all
    /// three (`FILE.dds`, `FILE.ktx2`, `FILE.exr`). The JSON description goes to `FILE.json`.
    pub out: PathBuf,
    /// Cone half-angles in degrees, increasing (the slices).
    pub cone_angles_degrees: Vec<f64>,
    /// Rows (theta) and columns (phi).
    pub size: [u32; 2],
    /// The Monte Carlo standard error every cell must meet.
    pub error: f64,
    /// The cache folder.
    pub cache: PathBuf,
}

/// The default cone angles: 5 to 90 degrees in steps of 5 (18 slices).
pub fn default_cone_angles() -> Vec<f64> {
    (1..=18).map(|i| 5.0 * i as f64).collect()
}

/// Parses `--size`: `N` (N x N) or `ROWSxCOLS`.
pub fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let parse = |t: &str| {
        t.trim()
            .parse::<u32>()
            .ok()
            .filter(|&n| (2..=1024).contains(&n))
            .ok_or_else(|| format!("--size {s:?}: each side must be an integer in 2..=1024"))
    };
    match s.split_once(['x', 'X']) {
        Some((a, b)) => Ok([parse(a)?, parse(b)?]),
        None => {
            let n = parse(s)?;
            Ok([n, n])
        }
    }
}

fn table_runner(
    store: &cas::Store,
) -> impl Fn(&JobSpec, &BTreeMap<String, Digest>, &JobContext<'_>) -> Result<JobResult, JobError>
+ Sync
+ '_ {
    move |job, _inputs, _ctx| {
        let p = &job.params;
        let angles: Vec<f32> = p
            .get_str("cone_angles")
            .unwrap_or_default()
            .split(',')
            .filter_map(|a| a.parse::<f32>().ok())
            .collect();
        let rows = p.get_u64("theta").unwrap_or(0) as u32;
        let cols = p.get_u64("phi").unwrap_or(0) as u32;
        let settings = occlusion::TableSettings {
            target_standard_error: p.get_f64("error").unwrap_or(0.0),
            seed: p.get_u64("seed").unwrap_or(0),
        };
        let build = occlusion::ConeSphereTable::build(
            &angles,
            occlusion::Axis::default_theta(rows),
            occlusion::Axis::default_phi(cols),
            &settings,
        )
        .map_err(fail)?;
        let files = occlusion::table_build_files(&build).map_err(fail)?;
        let mut r = JobResult::default();
        for (name, bytes) in [
            ("table", files.json.as_bytes()),
            ("dds", &files.dds[..]),
            ("ktx2", &files.ktx2[..]),
            ("exr", &files.exr[..]),
        ] {
            r.outputs
                .insert(name.to_owned(), store.put(bytes).map_err(fail)?);
        }
        r.stats = obj(json!({
            "samples_per_cell": build.samples_per_cell(),
            "max_standard_error": build.max_standard_error(),
            "max_error_against_exact": build.table.max_error_against_exact(),
        }));
        Ok(r)
    }
}

/// Builds (or fetches from the cache) the cone-sphere table and writes its files.
pub fn table_command(req: &TableRequest) -> anyhow::Result<Value> {
    if req.cone_angles_degrees.is_empty() {
        bail!("--cone-angles: give at least one angle");
    }
    let angles: Vec<String> = req
        .cone_angles_degrees
        .iter()
        .map(|d| (d.to_radians() as f32).to_string())
        .collect();
    let store = cas::Store::open(&req.cache)
        .with_context(|| format!("cannot open the cache at {}", req.cache.display()))?;
    let mut g = Graph::new();
    let params = Params::new()
        .with_str("cone_angles", angles.join(","))
        .with_u64("theta", req.size[0].into())
        .with_u64("phi", req.size[1].into())
        .with_f64("error", req.error)
        .with_u64("seed", occlusion::TableSettings::final_quality().seed)
        .with_u64("table_version", occlusion::TABLE_VERSION.into());
    let id = g.add(
        JobSpec::new(JobKind::OcclusionTable, "cone-sphere table")
            .with_params(params)
            .with_output("dds")
            .with_output("ktx2")
            .with_output("exr"),
    );
    let report = crate::cache::run_cached(&g, &table_runner(&store), &store)?;
    let outcome = &report.jobs[id.index()];
    let ext = req.out.extension().and_then(|e| e.to_str()).unwrap_or("");
    let formats: Vec<&str> = match ext {
        "dds" | "ktx2" | "exr" => vec![ext],
        _ => vec!["dds", "ktx2", "exr"],
    };
    let base = if formats.len() == 1 {
        req.out.with_extension("")
    } else {
        req.out.clone()
    };
    let mut written = Vec::new();
    let mut write = |path: PathBuf, output: &str| -> anyhow::Result<()> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        formats::write_atomic(&path, &store.get(&outcome.outputs[output])?)?;
        written.push(path.display().to_string());
        Ok(())
    };
    for f in &formats {
        write(base.with_extension(f), f)?;
    }
    let json_path = PathBuf::from(format!("{}.json", req.out.display()));
    write(json_path, "table")?;
    Ok(json!({
        "files": written,
        "cache_hit": outcome.status == pipeline::JobStatus::CacheHit,
        "key": outcome.key.map(|k| k.to_hex()),
        "stats": outcome.stats,
    }))
}

/// The volume settings of node `n`, if it is flagged.
pub fn volume_settings(level: &Level, n: usize) -> Option<occlusion::VolumeSettings> {
    use scene::settings::OcclusionVolumeFlag;
    let mut s = level.preset.stages().volume;
    match level.scene.nodes[n].settings.occlusion_volume.as_ref()? {
        OcclusionVolumeFlag::Enabled(false) => return None,
        OcclusionVolumeFlag::Enabled(true) => {}
        OcclusionVolumeFlag::Custom { resolution, margin } => {
            s.resolution = *resolution;
            s.margin = *margin;
        }
    }
    Some(s)
}

/// Node `n`'s occlusion volume job, and the job that takes its mesh out of the scene: the
/// volume's only input is that mesh, so it is keyed by the node's triangles and its settings
/// alone (editing another node, or the node's order, reruns the cheap mesh job and no volume).
pub fn volume_job(
    g: &mut pipeline::Graph,
    level: &Level,
    import: pipeline::JobId,
    n: usize,
    s: &occlusion::VolumeSettings,
) -> pipeline::JobId {
    let label = format!("{}/{}", level.name(), level.scene.nodes[n].name);
    let mesh = g.add(
        JobSpec::new(JobKind::NodeMesh, label.clone())
            .with_params(Params::new().with_u64("node", n as u64))
            .with_input("scene", import, "scene"),
    );
    g.add(
        JobSpec::new(JobKind::OcclusionVolume, label)
            .with_params(
                Params::new()
                    .with_u64("node", n as u64)
                    .with_u64("resolution", s.resolution.into())
                    .with_f64("margin", s.margin.into())
                    .with_u64("rays_per_voxel", s.rays_per_voxel.into())
                    .with_u64("seed", s.seed)
                    .with_u64("volume_version", occlusion::VOLUME_VERSION.into()),
            )
            .with_input("mesh", mesh, "mesh")
            .with_output("cone")
            .with_output("cone_ktx2")
            .with_output("unoccluded")
            .with_output("unoccluded_ktx2"),
    )
}

/// The file name of a volume output inside its folder.
pub fn volume_file(output: &str) -> &'static str {
    match output {
        "volume" => "volume.json",
        "cone" => "cone.dds",
        "cone_ktx2" => "cone.ktx2",
        "unoccluded" => "unoccluded.dds",
        _ => "unoccluded.ktx2",
    }
}

/// The folder of node `n`'s volume files, relative to the output folder.
pub fn volume_dir(level: &Level, n: usize) -> String {
    let name: String = level.scene.nodes[n]
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("occlusion/{n}-{name}")
}
