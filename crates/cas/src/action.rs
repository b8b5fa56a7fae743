//! The action cache: job key -> the digests of the job's outputs and a few stats.
//!
//! A job's key is the digest of a canonical encoding of its kind, version, parameters and input
//! digests (computed by the pipeline, not here). After a job runs, its outputs go into the blob
//! store and an [`ActionRecord`] goes under its key; the next time the same key comes up, the
//! record answers without running the job.
//!
//! # Stored form
//!
//! `actions/ab/<key hex>.json`, written atomically like blobs:
//!
//! ```text
//! {"format":1,"key":"<64 hex>","record":{"outputs":{"name":"<64 hex>",...},
//!  "stats":<any JSON>,"duration_ms":<u64>,"created_unix_ms":<u64>}}
//! ```
//!
//! The key is repeated inside the file so a file copied to the wrong name is caught. Outputs are a
//! `BTreeMap`, so the same record always serializes to the same bytes.
//!
//! # Why this representation?
//!
//! Records are tiny and read one at a time by key, so one JSON file each keeps them readable with
//! `cat`, writable atomically with the same rename as blobs, and evictable one by one. A record is
//! only as good as its outputs: [`Store::get_action`] answers a miss when any output blob is gone
//! (evicted or quarantined), so a hit always means "everything needed is here".

use std::collections::BTreeMap;
use std::fs;
use std::io::{self, Read};

use serde::{Deserialize, Serialize};

use crate::error::{Error, ErrorKind, Result};
use crate::store::touch;
use crate::{Digest, Store};

/// Version of the record file format.
const ACTION_FORMAT: u32 = 1;

/// Largest record file read; records are a few hundred bytes, so anything larger is damage.
const MAX_RECORD_BYTES: u64 = 16 << 20;

/// What a finished job left behind.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ActionRecord {
    /// Output name (e.g. `"irradiance.exr"`) -> digest of the blob in the store.
    pub outputs: BTreeMap<String, Digest>,
    /// Free-form stats from the job (sample counts, error estimates).
    pub stats: serde_json::Value,
    /// How long the job ran.
    pub duration_ms: u64,
    /// When the job finished, in milliseconds since the Unix epoch.
    pub created_unix_ms: u64,
}

#[derive(Serialize, Deserialize)]
struct StoredAction {
    format: u32,
    key: Digest,
    record: ActionRecord,
}

impl Store {
    /// Records that the job `key` produced `record`. Every output must already be in the store
    /// ([`ErrorKind::MissingOutput`] otherwise): put the blobs first, then the record. An
    /// existing record for the same key is replaced.
    pub fn put_action(&self, key: &Digest, record: &ActionRecord) -> Result<()> {
        for (name, digest) in &record.outputs {
            if !self.contains(digest) {
                return Err(Error::new(
                    ErrorKind::MissingOutput,
                    format!(
                        "action {key}: output {name:?} names blob {digest}, which is not in the \
                         store; put the output blobs before the record"
                    ),
                )
                .with_digest(*digest));
            }
        }
        let stored = StoredAction {
            format: ACTION_FORMAT,
            key: *key,
            record: record.clone(),
        };
        let mut json = serde_json::to_vec(&stored).map_err(|e| {
            Error::new(
                ErrorKind::Io,
                format!("cannot encode action record {key}: {e}"),
            )
        })?;
        json.push(b'\n');
        self.write_atomic(&self.paths.action(key), &json)
    }

    /// The record for job `key`, if there is one and all its outputs are present.
    ///
    /// A hit refreshes the last-use time of the record and of its outputs. A record file that
    /// cannot be read as a record is quarantined and reported as [`ErrorKind::Corrupt`] (callers
    /// usually treat that as a miss; the next call is one).
    pub fn get_action(&self, key: &Digest) -> Result<Option<ActionRecord>> {
        let Some(record) = self.read_action(key)? else {
            return Ok(None);
        };
        if !record.outputs.values().all(|d| self.contains(d)) {
            return Ok(None);
        }
        touch(&self.paths.action(key));
        for d in record.outputs.values() {
            touch(&self.paths.blob(d));
        }
        Ok(Some(record))
    }

    /// Reads and checks a record file without looking at its outputs; `None` when absent.
    pub(crate) fn read_action(&self, key: &Digest) -> Result<Option<ActionRecord>> {
        let path = self.paths.action(key);
        let file = match fs::File::open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::io("cannot open action record", &path, e)),
        };
        let meta = file
            .metadata()
            .map_err(|e| Error::io("cannot read metadata of", &path, e))?;
        let mut bytes = Vec::new();
        file.take(MAX_RECORD_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| Error::io("cannot read action record", &path, e))?;
        let reason = if bytes.len() as u64 > MAX_RECORD_BYTES {
            format!("it is larger than {MAX_RECORD_BYTES} bytes")
        } else {
            match serde_json::from_slice::<StoredAction>(&bytes) {
                Ok(s) if s.format != ACTION_FORMAT => {
                    format!("record format {} is not {ACTION_FORMAT}", s.format)
                }
                Ok(s) if s.key != *key => format!("it holds the record of key {}", s.key),
                Ok(s) => return Ok(Some(s.record)),
                Err(e) => format!("it is not a valid record: {e}"),
            }
        };
        let moved = match self.quarantine(&path, Some(&meta)) {
            Some(q) => format!("moved to {}", q.display()),
            None => "already moved or replaced".to_string(),
        };
        Err(Error::new(
            ErrorKind::Corrupt,
            format!(
                "action record {key} at {} is corrupt ({reason}); {moved}. The job will run \
                 again",
                path.display()
            ),
        )
        .with_digest(*key)
        .with_path(&path))
    }
}
