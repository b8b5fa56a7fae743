//! A content-addressed blob store and an action cache on a local folder.
//!
//! Kiln names every artifact (baked lightmaps, compressed textures, manifests) by the BLAKE3
//! [`Digest`] of its uncompressed bytes and keeps it here, zstd-compressed. Jobs are remembered in
//! the action cache: a job key maps to an [`ActionRecord`] of output digests, so an unchanged job
//! is a lookup instead of a bake.
//!
//! Main types:
//! - [`Store`]: the folder. [`Store::put`], [`Store::put_reader`], [`Store::get`],
//!   [`Store::reader`], [`Store::get_range`]; [`Store::put_action`], [`Store::get_action`];
//!   [`Store::gc`], [`Store::stats`], [`Store::verify`].
//! - [`Digest`]: 32 bytes, written as 64 lowercase hex digits.
//! - [`ActionRecord`]: what a finished job left behind.
//! - [`Error`] with an [`ErrorKind`].
//!
//! Guarantees:
//! - **Verified both ways.** The digest is computed from the very bytes fed to the compressor;
//!   every read decompresses, re-hashes and compares. A mismatch is [`ErrorKind::Corrupt`] (naming
//!   the digest and file) and the file moves to `quarantine/`: a corrupt blob is never served.
//! - **Atomic.** Files are written in `tmp/`, fsynced and renamed into place, so no reader sees a
//!   partial blob; temp files left by a crash are never read and `gc` removes them.
//! - **Many processes, no locks.** Concurrent puts of the same blob both succeed with identical
//!   results; nothing depends on in-memory state shared between handles.
//! - **Bounded memory** for the streaming paths, whatever the blob size.
//! - **LRU eviction** past a size cap, by file modification time (set on each use), never
//!   evicting what the caller pins (see [`GcOptions`]).
//!
//! The folder layout and the blob file format are in the `layout` module docs (source
//! `src/layout.rs`); the `LAYOUT` file at the root carries their version. The store takes a
//! path; choosing it (the CLI uses `.kiln/cache` in the project) is the caller's business.
//! There is no async runtime: callers in async code wrap calls in `spawn_blocking`.
//!
//! ```
//! use cas::{ActionRecord, Digest, GcOptions, Store};
//!
//! let dir = tempfile::tempdir()?;
//! let store = Store::open(dir.path().join("cache"))?;
//!
//! let lightmap = vec![0u8; 4096];
//! let digest = store.put(&lightmap)?;
//! assert_eq!(digest, Digest::of(&lightmap));
//! assert_eq!(store.get(&digest)?, lightmap);
//! assert_eq!(store.get_range(&digest, 10, 4)?, vec![0u8; 4]);
//!
//! let key = Digest::of(b"bake page 0, version 3, params..., inputs...");
//! let record = ActionRecord {
//!     outputs: [("page0.sh".to_string(), digest)].into(),
//!     duration_ms: 1200,
//!     ..ActionRecord::default()
//! };
//! store.put_action(&key, &record)?;
//! assert_eq!(store.get_action(&key)?, Some(record));
//!
//! let report = store.gc(&GcOptions { max_bytes: 0, ..GcOptions::default() })?;
//! assert_eq!(report.removed_blobs, vec![digest]);
//! assert_eq!(store.get_action(&key)?, None); // its output is gone: a miss
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Why these dependencies: `digest` (the blob names, a leaf shared with the job graph), `blake3`
//! (hashing on write and read), `zstd` (blobs compressed on disk), `tempfile` (temp file and
//! rename inside the store), `serde` and `serde_json` (action records).

mod action;
mod error;
pub mod layout;
mod maintenance;
mod store;

pub use action::ActionRecord;
pub use digest::{DIGEST_HEX_LEN, Digest, ParseDigestError};
pub use error::{Error, ErrorKind, Result};
pub use maintenance::{CorruptEntry, GcOptions, GcReport, StoreStats, VerifyReport};
pub use store::{BlobReader, DEFAULT_ZSTD_LEVEL, PutOutcome, Store, StoreOptions};
