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
    }
}
