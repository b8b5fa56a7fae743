//! Keeping a store in shape: eviction (`gc`), statistics and full verification.
//!
//! # Recording use
//!
//! The last-use time of a blob or record is its file **modification time**. Reads that serve
//! content (`get`, `reader`, `get_range`, a `put` of a blob already present, an action hit) set it
//! to now with one `futimens` call. Why mtime rather than the alternatives:
//!
//! - access time (`atime`) is unreliable: most systems mount with `relatime` or `noatime`;
//! - an access log would need appending from many processes, compaction and crash recovery;
//! - mtime is kept by every file system, survives restarts, is shared by every process on the
//!   folder for free, and costs nothing to read during a scan (`gc` stats every file anyway).
//!
//! Blob contents never change after the rename, so the mtime carries no other meaning here.
//!
//! # Eviction
//!
//! ```text
//! size   = sum of on-disk file sizes of blobs and action records
//! pinned = caller's pins  +  outputs of actions whose key is pinned
//!          (+ action records whose key is pinned or all of whose outputs are pinned)
//! while size > max_bytes: remove the unpinned entry with the oldest mtime
//!     (ties: action records before blobs, then by digest; so the order is deterministic)
//!     removing a blob also removes the action records that name it (they could only miss)
//! ```
//!
//! Pinned entries are never removed, even when they alone exceed the cap
//! ([`GcReport::bytes_after`] then stays above it). Just before a removal the file is stat-ed
//! again and skipped if it was used since the scan, which narrows (but, without locks, cannot
//! close) the window in which another process starts using a blob that `gc` is removing; pins are
//! the guarantee for what must stay. Temp files in `tmp/` older than the grace period are left
//! by crashed writers and are deleted; the grace period must exceed the longest write.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{self, Metadata};
use std::io::{self, Read};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use crate::error::{Error, ErrorKind, Result};
use crate::layout::BLOB_HEADER_LEN;
use crate::store::Fault;
use crate::{ActionRecord, Digest, Store, layout};

/// What `gc` may do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GcOptions {
    /// Size cap in bytes (on-disk size of blobs plus action records).
    pub max_bytes: u64,
    /// Blobs and action keys that must survive (for example every digest a current level
    /// manifest references).
    pub pins: BTreeSet<Digest>,
    /// Temp files younger than this may belong to a write in progress and are kept.
    pub temp_grace: Duration,
}

impl Default for GcOptions {
    /// No size cap, no pins, a one-hour grace for temp files.
    fn default() -> Self {
        Self {
            max_bytes: u64::MAX,
            pins: BTreeSet::new(),
            temp_grace: Duration::from_secs(3600),
        }
    }
}

/// What `gc` did.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct GcReport {
    /// Blobs removed, in removal order (oldest use first).
    pub removed_blobs: Vec<Digest>,
    /// Action records removed: evicted, or naming a blob that is gone.
    pub actions_removed: u64,
    /// On-disk bytes freed by removing blobs and records (temp files not included).
    pub bytes_freed: u64,
    /// Temp files deleted.
    pub temps_cleaned: u64,
    /// Bytes of the temp files deleted.
    pub temp_bytes_freed: u64,
    /// On-disk bytes of blobs and records left.
    pub bytes_after: u64,
    /// On-disk bytes of pinned entries among them.
    pub pinned_bytes: u64,
}

impl GcReport {
    /// Number of blobs removed.
    pub fn blobs_removed(&self) -> u64 {
        self.removed_blobs.len() as u64
    }
}

/// A store's contents.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct StoreStats {
    /// Number of blobs.
    pub blob_count: u64,
    /// On-disk (compressed) bytes of the blobs.
    pub stored_bytes: u64,
    /// Uncompressed bytes of the blobs, from their headers (blobs with unreadable headers are
    /// left out of this sum; `verify` finds them).
    pub uncompressed_bytes: u64,
    /// Number of action records.
    pub action_count: u64,
    /// On-disk bytes of the action records.
    pub action_bytes: u64,
    /// Files in `tmp/` (writes in progress or left by crashes).
    pub temp_files: u64,
    /// Files in `quarantine/`.
    pub quarantined_files: u64,
}

/// One entry that failed verification.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CorruptEntry {
    /// The blob digest or action key.
    pub digest: Digest,
    /// What was wrong.
    pub reason: String,
    /// Where a blob was moved (`None` if another process moved or replaced it first, and for
    /// action records, whose `reason` says where they went).
    pub quarantined_to: Option<PathBuf>,
}

/// What `verify` found, every list sorted by digest.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct VerifyReport {
    /// Blobs decompressed and re-hashed.
    pub blobs_checked: u64,
    /// Uncompressed bytes hashed.
    pub bytes_checked: u64,
    /// Blobs that failed, now quarantined.
    pub corrupt_blobs: Vec<CorruptEntry>,
    /// Action records parsed.
    pub actions_checked: u64,
    /// Records that failed to parse or named the wrong key, now quarantined.
    pub corrupt_actions: Vec<CorruptEntry>,
    /// Records naming at least one blob that is not present (misses; `gc` removes them).
    pub dangling_actions: Vec<Digest>,
}

impl VerifyReport {
    /// Whether nothing was corrupt.
    pub fn is_clean(&self) -> bool {
        self.corrupt_blobs.is_empty() && self.corrupt_actions.is_empty()
    }
}

/// A file found by a scan.
#[derive(Debug, Clone)]
pub(crate) struct Entry {
    pub digest: Digest,
    pub path: PathBuf,
    pub size: u64,
    pub mtime: SystemTime,
}

impl Store {
    /// Every blob, sorted by digest. Files whose names are not digests are ignored.
    pub(crate) fn scan_blobs(&self) -> Result<Vec<Entry>> {
        scan(&self.paths.objects, "")
    }

    /// Every action record, sorted by key.
    pub(crate) fn scan_actions(&self) -> Result<Vec<Entry>> {
        scan(&self.paths.actions, ".json")
    }

    /// Removes temp files older than `temp_grace`, then evicts least-recently-used entries until
    /// the store fits in `max_bytes`, never touching what `pins` protects. See the module docs
    /// for the exact rule.
    pub fn gc(&self, options: &GcOptions) -> Result<GcReport> {
        let mut report = GcReport::default();
        let now = SystemTime::now();
        for (path, meta) in list_files(&self.paths.tmp)? {
            let age = meta
                .modified()
                .ok()
                .and_then(|m| now.duration_since(m).ok());
            if age.is_some_and(|age| age > options.temp_grace) && remove(&path)? {
                report.temps_cleaned += 1;
                report.temp_bytes_freed += meta.len();
            }
        }

        // Actions first, then blobs: a record is written after its outputs, so every output of a
        // listed record was already present when the blobs are listed.
        let mut actions: Vec<(Entry, ActionRecord)> = Vec::new();
        for entry in self.scan_actions()? {
            match self.read_action(&entry.digest) {
                Ok(Some(record)) => actions.push((entry, record)),
                Ok(None) => {}
                Err(e) if e.kind() == &ErrorKind::Corrupt => report.actions_removed += 1,
                Err(e) => return Err(e),
            }
        }
        let blobs: BTreeMap<Digest, Entry> = self
            .scan_blobs()?
            .into_iter()
            .map(|e| (e.digest, e))
            .collect();

        let mut live_actions = Vec::new();
        for (entry, record) in actions {
            let dangling = record
                .outputs
                .values()
                .any(|d| !blobs.contains_key(d) && !self.paths.blob(d).is_file());
            if dangling {
                if remove(&entry.path)? {
                    report.actions_removed += 1;
                    report.bytes_freed += entry.size;
                }
            } else {
                live_actions.push((entry, record));
            }
        }

        let mut pinned_blobs = options.pins.clone();
        for (entry, record) in &live_actions {
            if options.pins.contains(&entry.digest) {
                pinned_blobs.extend(record.outputs.values().copied());
            }
        }
        let action_pinned = |key: &Digest, record: &ActionRecord| {
            options.pins.contains(key)
                || (!record.outputs.is_empty()
                    && record.outputs.values().all(|d| pinned_blobs.contains(d)))
        };

        // Which live records name each blob, so evicting a blob drops its records too.
        let mut users: BTreeMap<Digest, Vec<usize>> = BTreeMap::new();
        for (i, (_, record)) in live_actions.iter().enumerate() {
            for d in record.outputs.values() {
                users.entry(*d).or_default().push(i);
            }
        }

        let mut size: u64 = 0;
        // (mtime, kind: 0 = action, 1 = blob, digest, index into live_actions or usize::MAX)
        let mut candidates: Vec<(SystemTime, u8, Digest, usize)> = Vec::new();
        for (i, (entry, record)) in live_actions.iter().enumerate() {
            size += entry.size;
            if action_pinned(&entry.digest, record) {
                report.pinned_bytes += entry.size;
            } else {
                candidates.push((entry.mtime, 0, entry.digest, i));
            }
        }
        for entry in blobs.values() {
            size += entry.size;
            if pinned_blobs.contains(&entry.digest) {
                report.pinned_bytes += entry.size;
            } else {
                candidates.push((entry.mtime, 1, entry.digest, usize::MAX));
            }
        }
        candidates.sort();

        let mut removed_actions = vec![false; live_actions.len()];
        for (mtime, kind, digest, index) in candidates {
            if size <= options.max_bytes {
                break;
            }
            let entry = if kind == 0 {
                &live_actions[index].0
            } else {
                &blobs[&digest]
            };
            if kind == 0 && removed_actions[index] {
                continue;
            }
            // Used since the scan (or replaced): keep it.
            match fs::metadata(&entry.path).and_then(|m| m.modified()) {
                Ok(now_mtime) if now_mtime == mtime => {}
                _ => continue,
            }
            if !remove(&entry.path)? {
                continue;
            }
            size -= entry.size;
            report.bytes_freed += entry.size;
            if kind == 0 {
                removed_actions[index] = true;
                report.actions_removed += 1;
                continue;
            }
            report.removed_blobs.push(digest);
            for &i in users.get(&digest).map(Vec::as_slice).unwrap_or_default() {
                if !removed_actions[i] {
                    removed_actions[i] = true;
                    let action = &live_actions[i].0;
                    if remove(&action.path)? {
                        size -= action.size;
                        report.bytes_freed += action.size;
                        report.actions_removed += 1;
                    }
                }
            }
        }
        report.bytes_after = size;
        Ok(report)
    }

    /// Counts blobs, records and their sizes (one `stat` per file and a 24-byte header read per
    /// blob; nothing is decompressed).
    pub fn stats(&self) -> Result<StoreStats> {
        let mut stats = StoreStats::default();
        for entry in self.scan_blobs()? {
            stats.blob_count += 1;
            stats.stored_bytes += entry.size;
            if let Some(len) = read_header_len(&entry.path) {
                stats.uncompressed_bytes += len;
            }
        }
        for entry in self.scan_actions()? {
            stats.action_count += 1;
            stats.action_bytes += entry.size;
        }
        stats.temp_files = list_files(&self.paths.tmp)?.len() as u64;
        stats.quarantined_files = list_files(&self.paths.quarantine)?.len() as u64;
        Ok(stats)
    }

    /// Decompresses and re-hashes every blob and parses every action record, quarantining what
    /// fails. The report lists entries by digest, so it is the same however the folder was
    /// filled.
    pub fn verify(&self) -> Result<VerifyReport> {
        let mut report = VerifyReport::default();
        for entry in self.scan_blobs()? {
            let file = match fs::File::open(&entry.path) {
                Ok(f) => f,
                Err(e) if e.kind() == io::ErrorKind::NotFound => continue,
                Err(e) => return Err(Error::io("cannot open blob", &entry.path, e)),
            };
            let meta = file
                .metadata()
                .map_err(|e| Error::io("cannot read metadata of", &entry.path, e))?;
            report.blobs_checked += 1;
            let result = read_header(file, &meta).and_then(|(file, len)| {
                Store::decode_verified(&entry.digest, file, len, &entry.path, |_, _| {})
                    .map(|()| len)
            });
            match result {
                Ok(len) => report.bytes_checked += len,
                Err(Fault::Io(e)) => return Err(e),
                Err(Fault::Corrupt(reason)) => report.corrupt_blobs.push(CorruptEntry {
                    digest: entry.digest,
                    reason,
                    quarantined_to: self.quarantine(&entry.path, Some(&meta)),
                }),
            }
        }
        for entry in self.scan_actions()? {
            report.actions_checked += 1;
            match self.read_action(&entry.digest) {
                Ok(Some(record)) => {
                    if !record.outputs.values().all(|d| self.contains(d)) {
                        report.dangling_actions.push(entry.digest);
                    }
                }
                Ok(None) => report.actions_checked -= 1,
                Err(e) if e.kind() == &ErrorKind::Corrupt => {
                    report.corrupt_actions.push(CorruptEntry {
                        digest: entry.digest,
                        reason: e.to_string(),
                        quarantined_to: None,
                    });
                }
                Err(e) => return Err(e),
            }
        }
        Ok(report)
    }
}

fn read_header(mut file: fs::File, meta: &Metadata) -> std::result::Result<(fs::File, u64), Fault> {
    let mut header = [0u8; BLOB_HEADER_LEN];
    match file.read_exact(&mut header) {
        Ok(()) => layout::decode_header(&header)
            .map(|len| (file, len))
            .map_err(Fault::Corrupt),
        Err(_) => Err(Fault::Corrupt(format!(
            "the file is {} bytes, shorter than the header",
            meta.len()
        ))),
    }
}

fn read_header_len(path: &Path) -> Option<u64> {
    let mut header = [0u8; BLOB_HEADER_LEN];
    fs::File::open(path).ok()?.read_exact(&mut header).ok()?;
    layout::decode_header(&header).ok()
}

/// Removes a file; `Ok(false)` if it was already gone (another process got there first).
fn remove(path: &Path) -> Result<bool> {
    match fs::remove_file(path) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(Error::io("cannot remove", path, e)),
    }
}

/// Plain files directly in `dir`, sorted by name; an absent folder is empty.
fn list_files(dir: &Path) -> Result<Vec<(PathBuf, Metadata)>> {
    let mut out = Vec::new();
    let entries = match fs::read_dir(dir) {
        Ok(r) => r,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(Error::io("cannot list", dir, e)),
    };
    for entry in entries {
        let entry = entry.map_err(|e| Error::io("cannot list", dir, e))?;
        match entry.metadata() {
            Ok(meta) if meta.is_file() => out.push((entry.path(), meta)),
            Ok(_) => {}
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(Error::io("cannot stat", &entry.path(), e)),
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}

/// Files named `<digest><suffix>` in the two-hex-digit shard folders under `dir`, sorted by digest.
fn scan(dir: &Path, suffix: &str) -> Result<Vec<Entry>> {
    let mut out = Vec::new();
    let shards = match fs::read_dir(dir) {
        Ok(r) => r,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(Error::io("cannot list", dir, e)),
    };
    for shard in shards {
        let shard = shard.map_err(|e| Error::io("cannot list", dir, e))?;
        let name = shard.file_name();
        let Some(prefix) = name.to_str() else {
            continue;
        };
        let is_shard = prefix.len() == 2
            && prefix
                .bytes()
                .all(|c| c.is_ascii_digit() || (b'a'..=b'f').contains(&c));
        if !is_shard {
            continue;
        }
        for (path, meta) in list_files(&shard.path())? {
            let Some(file_name) = path.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            let Some(stem) = file_name.strip_suffix(suffix) else {
                continue;
            };
            let Ok(digest) = stem.parse::<Digest>() else {
                continue;
            };
            if !stem.starts_with(prefix) {
                continue;
            }
            let mtime = meta.modified().unwrap_or(SystemTime::UNIX_EPOCH);
            out.push(Entry {
                digest,
                path,
                size: meta.len(),
                mtime,
            });
        }
    }
    out.sort_by_key(|a| a.digest);
    Ok(out)
}
