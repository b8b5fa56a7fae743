//! Command-line flags and dispatch.

use std::path::PathBuf;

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
    },
    /// Bake a level's lightmaps: writes `OUT/manifest.json` and `OUT/<lightmap>/*.exr`.
    Bake {
        /// The level: a `.gltf` or `.glb` file (settings from `<stem>.kiln.toml` beside it).
        scene: PathBuf,
        /// The output folder.
        #[arg(short = 'o', long = "out")]
        out: PathBuf,
        /// Quality preset (the sidecar's `[bake]` and the flags below override it).
        #[arg(long, value_enum, default_value = "draft")]
        preset: crate::bake::Preset,
        /// Maximum samples per texel.
        #[arg(long)]
        samples: Option<u32>,
        /// Light bounces.
        #[arg(long)]
        bounces: Option<u32>,
        /// Worker threads (default: every core). Output is identical for any count.
        #[arg(long)]
        threads: Option<usize>,
        /// Print the manifest as JSON on stdout.
        #[arg(long)]
        json: bool,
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
    },
    /// Write the bundled example project (a Cornell box level and its settings) into DIR.
    Example {
        /// Where to write it.
        dir: PathBuf,
    },
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Inspect { scene, json } => {
            let report = crate::inspect::inspect(&scene)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", crate::inspect::render(&report));
            }
            Ok(())
        }
        Command::Bake {
            scene,
            out,
            preset,
            samples,
            bounces,
            threads,
            json,
        } => {
            let req = crate::bake::BakeRequest {
                scene,
                out,
                preset,
                samples,
                bounces,
                threads,
                progress: !json,
            };
            let manifest = crate::bake::bake(&req)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&manifest)?);
            } else {
                for l in &manifest.lightmaps {
                    eprintln!(
                        "{}: {}x{}, {} covered texels, {:.1} s",
                        l.id,
                        l.width,
                        l.height,
                        l.stats["covered_texels"],
                        l.stats["bake_seconds"].as_f64().unwrap_or(0.0)
                    );
                }
                eprintln!("wrote {}", req.out.join("manifest.json").display());
            }
            Ok(())
        }
        Command::Stitch {
            map,
            scene,
            lightmap,
            out,
            json,
        } => {
            let req = crate::stitching::StitchMapRequest {
                map,
                scene,
                lightmap,
                out,
            };
            let stats = crate::stitching::stitch_map(&req)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&stats)?);
            } else {
                eprintln!(
                    "{} seam edges, seam error {:.3e} -> {:.3e}; wrote {}",
                    stats["seam_edges"],
                    stats["error_before"].as_f64().unwrap_or(0.0),
                    stats["error_after"].as_f64().unwrap_or(0.0),
                    req.out.display()
                );
            }
            Ok(())
        }
        Command::Example { dir } => {
            crate::example::write_project(&dir)?;
            eprintln!("wrote {}", dir.join("cornell.gltf").display());
            Ok(())
        }
    }
}
