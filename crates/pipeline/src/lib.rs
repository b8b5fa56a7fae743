//! Kiln's job graph: what to compute for a level, the content address of every result, and an
//! executor that runs what the cache does not already have. No IO of its own: the caller brings
//! the work ([`Runner`]), the action cache ([`ActionCache`]) and an event sink ([`EventSink`]).
//! Its dependencies carry no IO either (checked in CI): `digest` (the content digest, a leaf
//! crate that `cas` re-exports, so a `cas::Digest` is a `digest::Digest`), `blake3` for keys,
//! `serde` and `serde_json` for the canonical encoding and inspect.
//!
//! `kiln bake` builds a [`Graph`] for a level and runs it once with a [`LocalExecutor`]; the
//! daemon builds the same graph on every save and runs it with a [`RunControl`] it cancels on a
//! newer save; a farm executor will implement [`Executor`] over a queue with the same specs and
//! keys.
//!
//! Main types:
//! - [`JobKind`]: the stages (import, bake, project, stitch, compress, restitch, package,
//!   occlusion table, occlusion volume), each with a version constant and a stable name.
//! - [`JobSpec`]: kind, label, canonical [`Params`] and [`Input`]s (external blobs by digest, or
//!   outputs of earlier jobs).
//! - [`JobKey`]: BLAKE3 of a documented canonical encoding of kind, version, params and *resolved*
//!   input digests ([`key`] module): an upstream rerun that writes the same bytes leaves every
//!   downstream job a cache hit (early cutoff).
//! - [`Graph`]: jobs in dependency order, [`Graph::validate`], [`Graph::prune`], JSON for inspect.
//! - [`LocalExecutor`] and [`RunReport`]: parallel, deterministic runs with failure propagation
//!   and cancellation.
//!
//! # Planning conventions
//!
//! A stage that a scene does not need or whose settings switch it off is **not added** to the
//! graph (no seams: no stitch job). Unchanged work is not planned away: the executor asks the
//! cache for every job, so the plan is a pure function of scene and settings. See [`graph`].
//!
//! # Example
//!
//! A diamond (import, two bakes, package) run twice: the second run is all cache hits.
//!
//! ```
//! use std::collections::BTreeMap;
//! use digest::Digest;
//! use pipeline::{
//!     Executor, Graph, JobContext, JobError, JobKind, JobResult, JobSpec, LocalExecutor,
//!     MemoryCache, NoEvents, Params, RunControl,
//! };
//!
//! let mut g = Graph::new();
//! let import = g.add(JobSpec::new(JobKind::Import, "cornell").with_blob("gltf", Digest::of(b"glTF...")));
//! let bakes: Vec<_> = (0..2u64)
//!     .map(|page| {
//!         g.add(
//!             JobSpec::new(JobKind::Bake, format!("cornell/page{page}"))
//!                 .with_params(Params::new().with_u64("page", page).with_u64("samples", 64))
//!                 .with_input("scene", import, "scene"),
//!         )
//!     })
//!     .collect();
//! let mut package = JobSpec::new(JobKind::Package, "cornell");
//! for (i, b) in bakes.iter().enumerate() {
//!     package = package.with_input(format!("page{i}"), *b, "radiance");
//! }
//! g.add(package);
//! g.validate().unwrap();
//!
//! // The runner does the work; here each output is the hash of the job's key.
//! let runner = |job: &JobSpec, _inputs: &BTreeMap<String, Digest>, ctx: &JobContext<'_>| {
//!     let mut r = JobResult::default();
//!     for name in job.declared_outputs() {
//!         r.outputs.insert(name.to_owned(), Digest::of(format!("{}/{name}", ctx.key()).as_bytes()));
//!     }
//!     Ok::<_, JobError>(r)
//! };
//! let cache = MemoryCache::new();
//! let exec = LocalExecutor::new(2);
//! let first = exec.execute(&g, &runner, &cache, &RunControl::new(), &NoEvents).unwrap();
//! assert_eq!((first.executed, first.cache_hits), (4, 0));
//! let second = exec.execute(&g, &runner, &cache, &RunControl::new(), &NoEvents).unwrap();
//! assert_eq!((second.executed, second.cache_hits), (0, 4));
//! assert_eq!(first.executed_by_kind()[&JobKind::Bake], 2);
//! ```

pub mod error;
pub mod exec;
pub mod graph;
pub mod key;
pub mod kind;
pub mod params;
pub mod spec;

pub use error::{Error, ErrorKind, ExecError, JobError, Result};
pub use exec::{
    ActionCache, Event, EventLog, EventSink, EventState, Executor, JobContext, JobOutcome,
    JobResult, JobStatus, LocalExecutor, MemoryCache, NoCache, NoEvents, RunControl, RunReport,
    Runner,
};
pub use graph::{Graph, Pruned};
pub use key::{JobKey, KEY_DOMAIN};
pub use kind::{
    BAKE_TILE_VERSION, BAKE_VERSION, COMPRESS_VERSION, GRADE_VERSION, IMPORT_VERSION, JobKind,
    OCCLUSION_TABLE_VERSION, OCCLUSION_VOLUME_VERSION, PACKAGE_VERSION, PROJECT_VERSION,
    RESTITCH_VERSION, STITCH_VERSION,
};
pub use params::{CANONICAL_NAN_BITS, CanonicalF64, Params, Value};
pub use spec::{Input, JobId, JobSpec, OutputRef};
