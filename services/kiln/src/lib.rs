//! The `kiln` command-line tool, as a library so that tests can call it directly.
//!
//! Subcommands: `inspect` (import a level, lay out its lightmaps, report), `bake` (the whole
//! pipeline run once, writing `OUT/manifest.json` and the layers), `job run` (one job of a
//! planned graph from the cache alone; [`job`]), `grade` (colour grading LUTs: identity strip,
//! extraction, least-squares fit; [`grade`]), `example` (write the bundled example project).
//! The graph is [`plan`], the work of each job [`runner`], the blobs between the front jobs
//! [`artifact`].
//!
//! `tempfile` is a dependency for the temporary cache that `kiln inspect` and `kiln stitch` use
//! when the level has none (`cache::open_for_reading`): reading a level writes nothing beside
//! it. The binary in
//! `main.rs` only parses flags and calls [`cli::run`]. Exit status: 0 on success, 1 when the
//! input is bad (the message names the file and object), 2 for a command-line mistake (clap).
//!
//! Why these dependencies: every stage crate (`scene`, `atlas`, `texel`, `bake`, `lightmap`,
//! `stitch`, `bcn`, `restitch`, `formats`, `occlusion`, `grade`), the job graph (`pipeline`),
//! the store (`cas`), the daemon (`daemon`, on `tokio`) and the wire types (`proto`): the
//! binary runs them all; `clap` (flags), `anyhow` (errors of a binary), `tracing` and
//! `tracing-subscriber` (logs), `indicatif` (progress), `rayon` (the worker pool), `serde`,
//! `serde_json`, `toml`, `base64` (artifacts, job descriptions, sidecars), `blake3` (digests),
//! `glam` and `half` (values of layers), `tempfile` (temporary stores), `async-nats` and
//! `futures-util` (the farm's queue, reasons in `farm/mod.rs`), `reqwest` and `zstd` (the farm's CAS
//! client).

pub mod artifact;
pub mod bake;
pub mod batch;
pub mod cache;
pub mod cli;
pub mod example;
pub mod farm;
pub mod grade;
pub mod grade_file;
pub mod inspect;
pub mod job;
pub mod layer;
pub mod level;
pub mod lightmap_uvs;
pub mod occlusion;
pub mod plan;
pub mod preset;
mod progress;
pub mod runner;
pub mod serve;
pub mod stitching;
