//! Command-line flags and dispatch.

use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};

/// Kiln bakes lightmaps for glTF levels and serves them from a content-addressed cache.
#[derive(Debug, Parser)]
#[command(name = "kiln", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Import a level, lay out its lightmaps and report what a bake would compute.
    Inspect {
        /// The level: a `.gltf` or `.glb` file (settings from `<stem>.kiln.toml` beside it).
        scene: PathBuf,
        /// Print exactly one JSON object on stdout instead of a readable summary.
        #[arg(long)]
        json: bool,
        /// Read files outside the level's folder tree (buffers, images, sidecar, sky) too.
        #[arg(long)]
        allow_outside: bool,
        /// The cache folder the import, layout, raster and seams jobs use (default: the
        /// bake's, `.kiln/cache` beside the level, if it exists; else a temporary one).
        #[arg(long)]
        cache: Option<PathBuf>,
    },
    /// Bake a level's lightmaps: writes `OUT/manifest.json` and `OUT/<lightmap>/*.exr`.
    Bake(BakeArgs),
    /// Pull jobs from a build farm's NATS queue and run them (as `kiln job run` does), fetching
    /// descriptions and inputs from the CAS and uploading outputs there. Stops on SIGTERM after
    /// the current job.
    Worker {
        /// The NATS server (`nats://HOST:4222`).
        #[arg(long, value_name = "URL")]
        nats: String,
        /// The CAS: a daemon (`http://HOST:7777`, its `/v1/cas`) or a folder every machine
        /// shares.
        #[arg(long, value_name = "URL")]
        cas: String,
        /// Threads per job (default: every core).
        #[arg(long)]
        threads: Option<usize>,
        /// The worker's name in reports (default: `HOST-PID`).
        #[arg(long)]
        name: Option<String>,
        /// The worker's own store of inputs and outputs (default: a temporary folder).
        #[arg(long)]
        cache: Option<PathBuf>,
        /// Exit after this many jobs.
        #[arg(long)]
        max_jobs: Option<u64>,
        /// A file to write once connected to the queue (removed on exit): for a readiness
        /// probe.
        #[arg(long, value_name = "FILE")]
        ready_file: Option<PathBuf>,
        /// Authentication and queue settings.
        #[command(flatten)]
        farm_args: FarmArgs,
    },
    /// Stitch the seams of a map that came from elsewhere (any channels; `A` is kept as is).
    Stitch {
        /// The map: an OpenEXR file the size of the lightmap.
        map: PathBuf,
        /// The level whose seams apply.
        #[arg(long)]
        scene: PathBuf,
        /// The lightmap (page id, as in the manifest) the map belongs to.
        #[arg(long)]
        lightmap: String,
        /// Where to write the stitched map (OpenEXR, 32-bit float).
        #[arg(short = 'o', long = "out")]
        out: PathBuf,
        /// Print the stats as JSON on stdout.
        #[arg(long)]
        json: bool,
        /// Read files outside the level's folder tree (buffers, images, sidecar, sky) too.
        #[arg(long)]
        allow_outside: bool,
        /// The cache folder (default: the bake's, `.kiln/cache` beside the level, if it
        /// exists; else a temporary one).
        #[arg(long)]
        cache: Option<PathBuf>,
    },
    /// Run the daemon on a project folder: watch its levels, bake them on save (preview, then
    /// final), and serve manifests and artifacts over HTTP.
    Serve {
        /// The project folder (its `.gltf`/`.glb` files, recursively, are the levels).
        project: PathBuf,
        /// Where to listen (loopback by default; another address needs `--token-file`).
        #[arg(long, default_value = "127.0.0.1:7777")]
        addr: std::net::SocketAddr,
        /// The cache folder (default: `PROJECT/.kiln/cache`).
        #[arg(long)]
        cache: Option<PathBuf>,
        /// A file holding the bearer token that state-changing requests must present.
        #[arg(long)]
        token_file: Option<PathBuf>,
        /// Threads per bake (default: every core).
        #[arg(long)]
        threads: Option<usize>,
        /// Cache size cap: a background task evicts least recently used entries past it, never
        /// what a published manifest uses (default 32 GiB).
        #[arg(long)]
        max_cache_bytes: Option<u64>,
        /// Adopt levels and sidecars that are symbolic links (default: refused, at startup and
        /// in the watcher alike; a link must still resolve inside the project).
        #[arg(long)]
        follow_symlinks: bool,
        /// Another name the `Host` header (and `Origin`) may carry, besides localhost and the
        /// bound address: `NAME` (any port), `NAME:PORT`, or `*` (any). Repeatable.
        #[arg(long = "allow-host", value_name = "NAME")]
        allow_host: Vec<String>,
        /// Run bakes on a build farm: publish each level's ready jobs to this NATS server
        /// (`nats://HOST:4222`) for `kiln worker`s, which use this daemon's `/v1/cas` as their
        /// CAS (give them its `--token-file`).
        #[arg(long, value_name = "URL")]
        farm: Option<String>,
        /// Farm workers to run inside the daemon besides, on its own store (with `--farm`).
        #[arg(long, default_value_t = 0, requires = "farm", value_name = "N")]
        local_workers: usize,
        /// The farm's queue settings.
        #[command(flatten)]
        queue: QueueArgs,
    },
    /// Occlusion precompute that is not tied to a level.
    Occlusion {
        /// What to build.
        #[command(subcommand)]
        action: OcclusionAction,
    },
    /// Inspect and maintain the content-addressed cache.
    Cache {
        /// What to do.
        #[command(subcommand)]
        action: CacheAction,
        /// The project folder (for the default cache location and the manifests gc keeps).
        #[arg(long, default_value = ".", global = true)]
        project: PathBuf,
        /// The cache folder (default: `PROJECT/.kiln/cache`).
        #[arg(long, global = true)]
        cache: Option<PathBuf>,
    },
    /// One job of a planned graph, from the cache alone (what a build-farm worker runs).
    Job {
        /// What to do.
        #[command(subcommand)]
        action: JobAction,
    },
    /// Colour grading LUTs: identity strip, straight extraction, least-squares fit.
    Grade {
        /// What to do.
        #[command(subcommand)]
        action: crate::grade::GradeAction,
    },
    /// Write the bundled example project (a Cornell box level and its settings) into DIR.
    Example {
        /// Where to write it.
        dir: PathBuf,
    },
}

/// Build-farm flags of `kiln bake --farm` and `kiln worker`.
#[derive(Debug, Clone, clap::Args)]
pub struct FarmArgs {
    /// A file holding the daemon's bearer token (`kiln serve --token-file`), sent with `PUT`.
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// NATS authentication and queue settings.
    #[command(flatten)]
    pub queue: QueueArgs,
}

/// NATS flags shared by `kiln bake --farm`, `kiln worker` and `kiln serve --farm`.
#[derive(Debug, Clone, clap::Args)]
pub struct QueueArgs {
    /// A NATS credentials file (`.creds`: JWT and nkey seed) for a server that wants one.
    #[arg(long, value_name = "FILE")]
    pub nats_creds: Option<PathBuf>,
    /// Seconds a delivered job may go without a heartbeat before it is redelivered (applied
    /// when the queue is first created).
    #[arg(long, default_value_t = 30.0, value_name = "SECONDS")]
    pub ack_wait: f64,
    /// Deliveries of a job before it fails for good (applied when the queue is first created).
    #[arg(long, default_value_t = 4)]
    pub max_deliver: i64,
}

impl FarmArgs {
    /// The farm options for NATS server `nats` and CAS `cas`.
    pub fn options(&self, nats: String, cas: String) -> anyhow::Result<crate::farm::FarmOptions> {
        self.queue.options(nats, cas, self.token_file.clone())
    }
}

impl QueueArgs {
    /// The farm options for NATS server `nats`, CAS `cas` and the token in `token_file`.
    pub fn options(
        &self,
        nats: String,
        cas: String,
        token_file: Option<PathBuf>,
    ) -> anyhow::Result<crate::farm::FarmOptions> {
        if !(self.ack_wait.is_finite() && self.ack_wait >= 0.1 && self.ack_wait <= 86_400.0) {
            anyhow::bail!("--ack-wait must be between 0.1 and 86400 seconds");
        }
        if self.max_deliver < 1 {
            anyhow::bail!("--max-deliver must be at least 1");
        }
        Ok(crate::farm::FarmOptions {
            nats,
            nats_creds: self.nats_creds.clone(),
            cas,
            token_file,
            queue: crate::farm::QueueSettings {
                ack_wait: std::time::Duration::from_secs_f64(self.ack_wait),
                max_deliver: self.max_deliver,
                ..Default::default()
            },
        })
    }
}
/// The arguments of `kiln bake`.
#[derive(Debug, clap::Args)]
pub struct BakeArgs {
    /// The level: a `.gltf` or `.glb` file (settings from `<stem>.kiln.toml` beside it). Several
    /// levels are a batch: each bakes into `OUT/<stem>/`.
    #[arg(required = true, num_args = 1.., value_name = "SCENE")]
    pub scenes: Vec<PathBuf>,
    /// The output folder.
    #[arg(short = 'o', long = "out")]
    pub out: PathBuf,
    /// Quality preset (the sidecar's `[bake]` and the flags below override it).
    #[arg(long, value_enum, default_value = "draft")]
    pub preset: crate::bake::Preset,
    /// Maximum samples per texel.
    #[arg(long)]
    pub samples: Option<u32>,
    /// Light bounces.
    #[arg(long)]
    pub bounces: Option<u32>,
    /// Worker threads (default: every core). Output is identical for any count.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print the manifest as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// The cache folder (default: `.kiln/cache` beside the level).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Read files outside the level's folder tree (buffers, images, sidecar, sky) too.
    #[arg(long)]
    pub allow_outside: bool,
    /// Run the graph on a build farm: the NATS server (`nats://HOST:4222`) that `kiln
    /// worker`s pull from. The level is planned and its front jobs run here; the output is
    /// the same bytes as a local bake.
    #[arg(long, value_name = "URL", requires = "cas")]
    pub farm: Option<String>,
    /// The farm's CAS: a daemon (`http://HOST:7777`, its `/v1/cas`) or a folder every
    /// machine shares.
    #[arg(long, value_name = "URL", requires = "farm")]
    pub cas: Option<String>,
    /// The farm's NATS and CAS authentication and queue settings.
    #[command(flatten)]
    pub farm_args: FarmArgs,
    /// With several levels on a farm: how many levels' graphs run at once (each holds its
    /// loaded scene on this machine).
    #[arg(long, default_value_t = crate::batch::LEVELS_AT_ONCE, value_name = "N")]
    pub levels_at_once: usize,
}

/// `kiln occlusion` subcommands.
#[derive(Debug, Subcommand)]
pub enum OcclusionAction {
    /// Build the cone-sphere occlusion table (cached by its parameters) and write it.
    Table {
        /// Output: `.dds`, `.ktx2` or `.exr` writes that format, any other name all three
        /// (`FILE.dds`, `FILE.ktx2`, `FILE.exr`); the JSON description goes to `FILE.json`.
        #[arg(short = 'o', long = "out")]
        out: PathBuf,
        /// Cone half-angles in degrees, increasing, comma-separated (default 5,10,...,90).
        #[arg(long, value_delimiter = ',')]
        cone_angles: Option<Vec<f64>>,
        /// Table size: `N` (theta x phi = N x N) or `ROWSxCOLS`.
        #[arg(long, default_value = "32", value_parser = crate::occlusion::parse_size)]
        size: [u32; 2],
        /// Monte Carlo standard error every cell must meet.
        #[arg(long, default_value_t = 0.003)]
        error: f64,
        /// The cache folder (default: `./.kiln/cache`).
        #[arg(long)]
        cache: Option<PathBuf>,
        /// Print what was written as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// `kiln job` subcommands.
#[derive(Debug, Subcommand)]
pub enum JobAction {
    /// Run the job KEY from its description and inputs in the cache: its outputs and action
    /// record are written there (a job the cache already answers is not run again).
    Run {
        /// The job's key (64 hex digits), as in a bake's report, the daemon's job list or
        /// SSE events.
        key: String,
        /// The cache folder that holds the job's description and inputs.
        #[arg(long)]
        cache: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Print what the job did (key, kind, outputs, stats) as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// `kiln cache` subcommands; each prints one JSON object on stdout.
#[derive(Debug, Subcommand)]
pub enum CacheAction {
    /// Counts and sizes of blobs, action records and leftovers.
    Stats,
    /// Re-hash every blob and parse every record; quarantine what is corrupt (exit status 1
    /// when anything was).
    Verify,
    /// Evict least recently used entries past a size cap, keeping what published manifests use.
    Gc {
        /// The size cap in bytes (default: no cap; only leftovers and dangling records go).
        #[arg(long)]
        max_bytes: Option<u64>,
    },
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Inspect {
            scene,
            json,
            allow_outside,
            cache,
        } => {
            let inspected = crate::inspect::inspect(
                &scene,
                &crate::level::Confine::cli(allow_outside),
                cache.as_deref(),
            )?;
            report(json, &inspected, || {
                print!("{}", crate::inspect::render(&inspected))
            })
        }
        Command::Bake(args) => bake_command(args),
        Command::Worker {
            nats,
            cas,
            threads,
            name,
            cache,
            max_jobs,
            ready_file,
            farm_args,
        } => crate::farm::worker::run(&crate::farm::worker::WorkerRequest {
            farm: farm_args.options(nats, cas)?,
            threads,
            name,
            cache,
            max_jobs,
            ready_file,
        }),
        Command::Stitch {
            map,
            scene,
            lightmap,
            out,
            json,
            allow_outside,
            cache,
        } => {
            let req = crate::stitching::StitchMapRequest {
                map,
                scene,
                lightmap,
                out,
                confine: crate::level::Confine::cli(allow_outside),
                cache,
            };
            let stats = crate::stitching::stitch_map(&req)?;
            report(json, &stats, || {
                eprintln!(
                    "{} seam edges, seam error {:.3e} -> {:.3e}; wrote {}",
                    stats["seam_edges"],
                    stats["error_before"].as_f64().unwrap_or(0.0),
                    stats["error_after"].as_f64().unwrap_or(0.0),
                    req.out.display()
                )
            })
        }
        Command::Serve {
            project,
            addr,
            cache,
            token_file,
            threads,
            max_cache_bytes,
            follow_symlinks,
            allow_host,
            farm,
            local_workers,
            queue,
        } => crate::serve::serve(&crate::serve::ServeRequest {
            project,
            addr,
            cache,
            token_file,
            threads,
            max_cache_bytes,
            follow_symlinks,
            allow_hosts: allow_host,
            farm: farm
                .map(|nats| queue.options(nats, String::new(), None))
                .transpose()?,
            local_workers,
        }),
        Command::Occlusion {
            action:
                OcclusionAction::Table {
                    out,
                    cone_angles,
                    size,
                    error,
                    cache,
                    json,
                },
        } => {
            let req = crate::occlusion::TableRequest {
                out,
                cone_angles_degrees: cone_angles
                    .unwrap_or_else(crate::occlusion::default_cone_angles),
                size,
                error,
                cache: cache.unwrap_or_else(|| crate::cache::default_dir(Path::new("."))),
            };
            let written = crate::occlusion::table_command(&req)?;
            report(json, &written, || {
                for f in written["files"].as_array().into_iter().flatten() {
                    eprintln!("wrote {}", f.as_str().unwrap_or_default());
                }
            })
        }
        Command::Cache {
            action,
            project,
            cache,
        } => cache_command(action, &project, cache),
        Command::Job {
            action:
                JobAction::Run {
                    key,
                    cache,
                    threads,
                    json,
                },
        } => {
            let ran = crate::job::run(&crate::job::RunRequest {
                key,
                cache,
                threads,
            })?;
            report(json, &ran, || {
                eprintln!(
                    "{} {} {}: {}",
                    ran["kind"].as_str().unwrap_or_default(),
                    ran["label"],
                    ran["key"].as_str().unwrap_or_default(),
                    if ran["cache_hit"] == true {
                        "answered by the cache"
                    } else {
                        "ran"
                    }
                )
            })
        }
        Command::Grade { action } => crate::grade::run(action),
        Command::Example { dir } => {
            crate::example::write_project(&dir)?;
            eprintln!("wrote {}", dir.join("cornell.gltf").display());
            Ok(())
        }
    }
}

/// `kiln bake`: locally, or on a farm with `--farm` and `--cas`.
fn bake_command(args: BakeArgs) -> anyhow::Result<()> {
    let BakeArgs {
        scenes,
        out,
        preset,
        samples,
        bounces,
        threads,
        json,
        cache,
        allow_outside,
        farm,
        cas,
        farm_args,
        levels_at_once,
    } = args;
    let farm = match (farm, cas) {
        (Some(f), Some(c)) => Some(farm_args.options(f, c)?),
        _ => None,
    };
    let batch = scenes.len() > 1;
    let req = crate::bake::BakeRequest {
        cache,
        confine: crate::level::Confine::cli(allow_outside),
        scene: scenes[0].clone(),
        out,
        preset,
        samples,
        bounces,
        threads,
        progress: !json,
    };
    if batch {
        let outcome = crate::batch::bake_levels(&scenes, &req, farm.as_ref(), levels_at_once)?;
        report(json, &outcome, || {
            for l in &outcome.levels {
                match &l.error {
                    None => eprintln!(
                        "{}: {} pages in {:.1} s, wrote {}",
                        l.scene, l.lightmaps, l.seconds, l.out
                    ),
                    Some(e) => eprintln!("{}: failed: {e}", l.scene),
                }
            }
            if let Some(f) = &outcome.farm {
                f.print();
            }
        })?;
        return outcome.check();
    }
    let manifest = crate::bake::bake_on(&req, farm.as_ref())?;
    report(json, &manifest, || {
        for l in &manifest.lightmaps {
            let time = if l.stats["bake_reused"] == true {
                "cached".to_owned()
            } else {
                format!("{:.1} s", l.stats["bake_seconds"].as_f64().unwrap_or(0.0))
            };
            eprintln!(
                "{}: {}x{}, {} covered texels, {time}",
                l.id, l.width, l.height, l.stats["covered_texels"],
            );
        }
        eprintln!("wrote {}", req.out.join("manifest.json").display());
    })
}

/// A command's result: as one pretty JSON object on stdout with `--json`, else `human`'s lines.
fn report<T: serde::Serialize>(json: bool, value: &T, human: impl FnOnce()) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(value)?);
    } else {
        human();
    }
    Ok(())
}

/// `kiln cache stats | verify | gc` on the cache of `project` (or `cache`).
fn cache_command(
    action: CacheAction,
    project: &Path,
    cache: Option<std::path::PathBuf>,
) -> anyhow::Result<()> {
    let dir = cache.unwrap_or_else(|| crate::cache::default_dir(project));
    let store = cas::Store::open(&dir)?;
    let report = match action {
        CacheAction::Stats => crate::cache::stats(&store)?,
        CacheAction::Verify => {
            let (report, clean) = crate::cache::verify(&store)?;
            if !clean {
                println!("{}", serde_json::to_string_pretty(&report)?);
                anyhow::bail!("{}: corrupt entries were quarantined", dir.display());
            }
            report
        }
        CacheAction::Gc { max_bytes } => {
            crate::cache::gc(&store, project, max_bytes.unwrap_or(u64::MAX))?
        }
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
