//! The blob store: put, get, streaming reads, ranges; atomic writes and quarantine.

use std::fs::{self, File, Metadata};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::Digest;
use crate::error::{Error, ErrorKind, Result};
use crate::layout::{self, BLOB_HEADER_LEN, LAYOUT_FILE, LAYOUT_PREFIX, LAYOUT_VERSION, Paths};

/// zstd level used when none is given: 1.
///
/// Measured in `ZSTD_LEVELS.md` (example `zstd_levels`): on float bake output level 1 stores
/// as small as 3-9 within 0.1 % for SH f32 (ratio 0.888) and 12 % larger for f16 RGBA (0.71
/// against 0.63), but compresses 1.5-5x faster (420-490 MB/s against 77-330) and decompresses
/// faster too; already-compressed EXR and BC6H gain little at any level. A cache on local disk
/// is bound by bake turnaround, not by bytes, so the fast level wins; raise it per store with
/// [`StoreOptions`] for a shared farm cache where bytes cost more.
pub const DEFAULT_ZSTD_LEVEL: i32 = 1;

/// Size of the read and write buffers of the streaming paths: memory per put or get is about
/// this plus zstd's own windows (a few MiB at the default level), whatever the blob size.
pub(crate) const CHUNK: usize = 256 * 1024;

/// Largest up-front allocation `get` makes from a header's length, so a corrupt header cannot
/// ask for terabytes; bigger blobs grow the buffer as bytes actually arrive.
const MAX_PREALLOC: u64 = 64 << 20;

/// How a store writes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StoreOptions {
    /// zstd compression level for new blobs (1..=22, or negative for the fast modes).
    pub zstd_level: i32,
}

impl Default for StoreOptions {
    fn default() -> Self {
        Self {
            zstd_level: DEFAULT_ZSTD_LEVEL,
        }
    }
}

/// What a put did: stored a new blob, or found the same bytes already stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PutOutcome {
    /// This call moved the blob into place.
    Created,
    /// The blob was already there (stored earlier, or by a concurrent put that won the race).
    Existed,
}

/// A content-addressed store on a local folder. Cheap to clone; every clone (and every other
/// process) opened on the same folder sees the same blobs. All coordination goes through the
/// file system (atomic renames), so there is no lock to hold or to leave behind.
#[derive(Debug, Clone)]
pub struct Store {
    pub(crate) paths: Paths,
    level: i32,
}

/// Why a decode failed: the bytes are bad (quarantine them) or the file system failed.
pub(crate) enum Fault {
    Corrupt(String),
    Io(Error),
}

impl Store {
    /// Opens the store at `root`, creating the folder and its layout file when missing.
    ///
    /// Fails with [`ErrorKind::UnsupportedLayout`] when the folder was written by a build with a
    /// different layout version, and [`ErrorKind::Io`] when it cannot be created.
    pub fn open(root: impl AsRef<Path>) -> Result<Self> {
        Self::open_with(root, &StoreOptions::default())
    }

    /// [`Store::open`] with explicit options.
    pub fn open_with(root: impl AsRef<Path>, options: &StoreOptions) -> Result<Self> {
        let range = zstd::compression_level_range();
        if !range.contains(&options.zstd_level) || options.zstd_level == 0 {
            return Err(Error::new(
                ErrorKind::InvalidOption,
                format!(
                    "zstd level {} is outside {}..={} (0 is not allowed either); use {} unless \
                     measurements say otherwise",
                    options.zstd_level,
                    range.start(),
                    range.end(),
                    DEFAULT_ZSTD_LEVEL
                ),
            ));
        }
        let root = root.as_ref();
        let paths = Paths::new(root);
        fs::create_dir_all(root).map_err(|e| Error::io("cannot create cache folder", root, e))?;
        check_or_write_layout(root)?;
        for dir in [
            &paths.objects,
            &paths.actions,
            &paths.tmp,
            &paths.quarantine,
        ] {
            fs::create_dir_all(dir).map_err(|e| Error::io("cannot create folder", dir, e))?;
        }
        Ok(Self {
            paths,
            level: options.zstd_level,
        })
    }

    /// The folder this store lives in.
    pub fn root(&self) -> &Path {
        &self.paths.root
    }

    /// Where the blob named `digest` is (or would be) stored.
    pub fn blob_path(&self, digest: &Digest) -> PathBuf {
        self.paths.blob(digest)
    }

    /// Stores `bytes` and returns their digest. If the blob is already there nothing is written
    /// (its last-use time is refreshed).
    pub fn put(&self, bytes: &[u8]) -> Result<Digest> {
        let digest = Digest::of(bytes);
        let path = self.paths.blob(&digest);
        if path.is_file() {
            touch(&path);
            return Ok(digest);
        }
        let written = self.write_blob(bytes)?;
        debug_assert_eq!(written, digest);
        Ok(written)
    }

    /// Stores everything `reader` yields, hashing while compressing, in bounded memory, and
    /// returns the digest of the bytes read.
    pub fn put_reader(&self, reader: impl Read) -> Result<Digest> {
        self.write_blob(reader)
    }

    /// Stores the contents of the file at `path` (streaming, as [`Store::put_reader`]).
    pub fn put_file(&self, path: impl AsRef<Path>) -> Result<Digest> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|e| Error::io("cannot open", path, e))?;
        self.write_blob(file).map_err(|e| match e.kind() {
            ErrorKind::Io if e.path().is_none() => e.with_path(path),
            _ => e,
        })
    }

    /// Like [`Store::put_reader`], but fails with [`ErrorKind::DigestMismatch`] (storing
    /// nothing) unless the bytes hash to `expected`. For blobs that arrive under a claimed name,
    /// such as uploads from farm workers.
    pub fn put_reader_expecting(&self, reader: impl Read, expected: &Digest) -> Result<()> {
        self.put_reader_expecting_outcome(reader, expected)
            .map(|_| ())
    }

    /// Like [`Store::put_reader_expecting`], and says whether this call created the blob.
    /// Among concurrent puts of one digest exactly one gets [`PutOutcome::Created`]: the new file
    /// is moved into place with a rename that refuses to replace (`RENAME_NOREPLACE`, or a hard
    /// link where that is missing), and the losers find the winner's file and keep it.
    pub fn put_reader_expecting_outcome(
        &self,
        reader: impl Read,
        expected: &Digest,
    ) -> Result<PutOutcome> {
        self.write_blob_checked(reader, Some(expected))
            .map(|(_, outcome)| outcome)
    }

    /// Whether the blob is present (a metadata lookup; not verified, last use not refreshed).
    pub fn contains(&self, digest: &Digest) -> bool {
        self.paths.blob(digest).is_file()
    }

    /// Uncompressed length of a blob, read from its 24-byte header (not verified).
    pub fn len_of(&self, digest: &Digest) -> Result<u64> {
        let (_, len, _, _) = self.open_blob(digest)?;
        Ok(len)
    }

    /// The whole blob, decompressed and verified against its digest.
    ///
    /// A blob that fails verification is moved to quarantine and reported as
    /// [`ErrorKind::Corrupt`]; a missing one as [`ErrorKind::NotFound`].
    pub fn get(&self, digest: &Digest) -> Result<Vec<u8>> {
        let (file, len, path, meta) = self.open_blob(digest)?;
        touch_file(&file);
        let mut out = Vec::with_capacity(len.min(MAX_PREALLOC) as usize);
        self.decode_or_quarantine(digest, file, len, &path, &meta, |_, chunk| {
            out.extend_from_slice(chunk)
        })?;
        Ok(out)
    }

    /// `len` bytes of the blob starting at byte `start` (for HTTP Range requests).
    ///
    /// Cost: the blob is one zstd frame, so this decompresses and hashes everything up to the end
    /// of the blob (time linear in the whole blob, about the cost of [`Store::get`]) but keeps
    /// only the requested bytes (memory linear in `len`). The range is served only after the whole
    /// blob verified. Fails with [`ErrorKind::InvalidRange`] when `start + len` is past the end.
    pub fn get_range(&self, digest: &Digest, start: u64, len: u64) -> Result<Vec<u8>> {
        let (file, total, path, meta) = self.open_blob(digest)?;
        let end = start
            .checked_add(len)
            .filter(|&end| end <= total)
            .ok_or_else(|| {
                Error::new(
                ErrorKind::InvalidRange,
                format!(
                    "range of {len} bytes from byte {start} is outside blob {digest}, which has \
                     {total} bytes"
                ),
            )
            .with_digest(*digest)
            })?;
        touch_file(&file);
        let mut out = Vec::with_capacity(len.min(MAX_PREALLOC) as usize);
        self.decode_or_quarantine(digest, file, total, &path, &meta, |offset, chunk| {
            let chunk_end = offset + chunk.len() as u64;
            let lo = start.max(offset);
            let hi = end.min(chunk_end);
            if lo < hi {
                out.extend_from_slice(&chunk[(lo - offset) as usize..(hi - offset) as usize]);
            }
        })?;
        Ok(out)
    }

    /// A streaming reader over the decompressed blob, verifying as it goes.
    ///
    /// The bytes are trustworthy only once `read` has returned `Ok(0)`: if the blob turns out to
    /// be corrupt, the final `read` returns an [`io::Error`] of kind `InvalidData` wrapping an
    /// [`Error`] of kind [`ErrorKind::Corrupt`], and the blob is quarantined.
    pub fn reader(&self, digest: &Digest) -> Result<BlobReader> {
        let (file, len, path, meta) = self.open_blob(digest)?;
        touch_file(&file);
        let decoder = zstd::stream::read::Decoder::new(file)
            .map_err(|e| Error::io("cannot start decompressing", &path, e).with_digest(*digest))?;
        Ok(BlobReader {
            store: self.clone(),
            digest: *digest,
            path,
            meta,
            len,
            decoder: Some(decoder),
            hasher: blake3::Hasher::new(),
            read: 0,
        })
    }

    /// Opens a blob and reads its header: (file positioned after the header, length, path,
    /// metadata of the opened file). A bad header quarantines the file.
    fn open_blob(&self, digest: &Digest) -> Result<(File, u64, PathBuf, Metadata)> {
        let path = self.paths.blob(digest);
        let mut file = match File::open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                return Err(Error::new(
                    ErrorKind::NotFound,
                    format!(
                        "blob {digest} is not in the store at {}",
                        self.root().display()
                    ),
                )
                .with_digest(*digest)
                .with_path(&path));
            }
            Err(e) => return Err(Error::io("cannot open blob", &path, e).with_digest(*digest)),
        };
        let meta = file
            .metadata()
            .map_err(|e| Error::io("cannot read metadata of", &path, e).with_digest(*digest))?;
        let mut header = [0u8; BLOB_HEADER_LEN];
        let reason = match file.read_exact(&mut header) {
            Ok(()) => match layout::decode_header(&header) {
                Ok(len) => return Ok((file, len, path, meta)),
                Err(reason) => reason,
            },
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => {
                format!("the file is {} bytes, shorter than the header", meta.len())
            }
            Err(e) => return Err(Error::io("cannot read blob", &path, e).with_digest(*digest)),
        };
        Err(self.corrupt_blob(digest, &path, &meta, &reason))
    }

    /// Decompresses `file` (positioned after the header) into `sink(offset, chunk)`, checking
    /// the length and the digest at the end.
    pub(crate) fn decode_verified(
        digest: &Digest,
        file: File,
        len: u64,
        path: &Path,
        mut sink: impl FnMut(u64, &[u8]),
    ) -> std::result::Result<(), Fault> {
        let mut decoder = zstd::stream::read::Decoder::new(file)
            .map_err(|e| Fault::Io(Error::io("cannot start decompressing", path, e)))?;
        let mut hasher = blake3::Hasher::new();
        let mut buf = vec![0u8; CHUNK];
        let mut offset = 0u64;
        loop {
            let n = match decoder.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(classify_read_error(e, path)),
            };
            if offset + n as u64 > len {
                return Err(Fault::Corrupt(format!(
                    "it decompresses to more than the {len} bytes its header states"
                )));
            }
            hasher.update(&buf[..n]);
            sink(offset, &buf[..n]);
            offset += n as u64;
        }
        check_end(digest, offset, len, &hasher)
    }

    fn decode_or_quarantine(
        &self,
        digest: &Digest,
        file: File,
        len: u64,
        path: &Path,
        meta: &Metadata,
        sink: impl FnMut(u64, &[u8]),
    ) -> Result<()> {
        match Self::decode_verified(digest, file, len, path, sink) {
            Ok(()) => Ok(()),
            Err(Fault::Io(e)) => Err(e.with_digest(*digest)),
            Err(Fault::Corrupt(reason)) => Err(self.corrupt_blob(digest, path, meta, &reason)),
        }
    }

    /// Quarantines a blob that failed verification and builds the error that says so.
    pub(crate) fn corrupt_blob(
        &self,
        digest: &Digest,
        path: &Path,
        meta: &Metadata,
        reason: &str,
    ) -> Error {
        let moved = match self.quarantine(path, Some(meta)) {
            Some(q) => format!("moved to {}", q.display()),
            None => "already moved or replaced".to_string(),
        };
        Error::new(
            ErrorKind::Corrupt,
            format!(
                "blob {digest} at {} is corrupt ({reason}); {moved}. It is a cache entry: the job \
                 that produced it will run again",
                path.display()
            ),
        )
        .with_digest(*digest)
        .with_path(path)
    }

    /// Moves `path` into `quarantine/` if it is still the file described by `opened` (so a good
    /// blob that replaced a bad one in the meantime is left alone). Returns the new path.
    pub(crate) fn quarantine(&self, path: &Path, opened: Option<&Metadata>) -> Option<PathBuf> {
        if let Some(opened) = opened {
            let now = fs::metadata(path).ok()?;
            if !same_file(opened, &now) {
                return None;
            }
        }
        // Unique per quarantine event: the same digest can be quarantined several times within
        // one millisecond (corrupt, healed by a put, corrupt again), and each copy is evidence.
        static EVENTS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let event = EVENTS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let name = path.file_name()?.to_string_lossy().into_owned();
        let dest = self.paths.quarantine.join(format!(
            "{name}.{}.{}.{event}",
            unix_ms(SystemTime::now()),
            std::process::id()
        ));
        fs::create_dir_all(&self.paths.quarantine).ok()?;
        fs::rename(path, &dest).ok()?;
        Some(dest)
    }

    fn write_blob(&self, reader: impl Read) -> Result<Digest> {
        self.write_blob_checked(reader, None)
            .map(|(digest, _)| digest)
    }

    /// Compresses `reader` into a temp file in `tmp/` while hashing the same bytes, fills in the
    /// header, fsyncs and renames into place (never over an existing blob: same name, same
    /// bytes, so the first one stays and the outcome says which call put it there).
    fn write_blob_checked(
        &self,
        mut reader: impl Read,
        expected: Option<&Digest>,
    ) -> Result<(Digest, PutOutcome)> {
        let tmp_dir = &self.paths.tmp;
        let mut temp = tempfile::Builder::new()
            .prefix(".put-")
            .tempfile_in(tmp_dir)
            .map_err(|e| Error::io("cannot create a temp file in", tmp_dir, e))?;
        let temp_path = temp.path().to_path_buf();
        let werr = |e: io::Error| Error::io("cannot write temp file", &temp_path, e);

        // Read the first chunk before choosing encoder parameters: a blob that fits in it is
        // compressed with its size pledged (small tables, size in the frame header). The rule
        // depends only on the bytes, so `put` and `put_reader` write identical files.
        let mut buf = vec![0u8; CHUNK];
        let mut filled = read_full(&mut reader, &mut buf)?;
        let pledged = (filled < CHUNK).then_some(filled as u64);

        let file = temp.as_file_mut();
        file.write_all(&layout::encode_header(0)).map_err(werr)?;
        let mut encoder =
            zstd::stream::write::Encoder::new(&mut *file, self.level).map_err(werr)?;
        if let Some(n) = pledged {
            encoder.set_pledged_src_size(Some(n)).map_err(werr)?;
            encoder.include_contentsize(true).map_err(werr)?;
        }
        let mut hasher = blake3::Hasher::new();
        let mut total = 0u64;
        while filled > 0 {
            hasher.update(&buf[..filled]);
            encoder.write_all(&buf[..filled]).map_err(werr)?;
            total += filled as u64;
            if pledged.is_some() {
                break;
            }
            filled = read_full(&mut reader, &mut buf)?;
        }
        encoder.finish().map_err(werr)?;
        let digest = Digest::from(hasher.finalize());
        if let Some(expected) = expected
            && *expected != digest
        {
            return Err(Error::new(
                ErrorKind::DigestMismatch,
                format!(
                    "the bytes offered as blob {expected} hash to {digest} ({total} bytes); \
                     nothing was stored"
                ),
            )
            .with_digest(*expected));
        }
        file.seek(SeekFrom::Start(0)).map_err(werr)?;
        file.write_all(&layout::encode_header(total))
            .map_err(werr)?;
        file.sync_all().map_err(werr)?;

        let dest = self.paths.blob(&digest);
        if dest.is_file() {
            // Someone else stored it first (or it was there all along): same bytes, keep theirs.
            touch(&dest);
            return Ok((digest, PutOutcome::Existed));
        }
        let shard = dest.parent().expect("blob paths have a shard folder");
        fs::create_dir_all(shard).map_err(|e| Error::io("cannot create folder", shard, e))?;
        match temp.persist_noclobber(&dest) {
            Ok(_) => {}
            // A concurrent put won the race between the check above and the rename.
            Err(e) if e.error.kind() == io::ErrorKind::AlreadyExists => {
                touch(&dest);
                return Ok((digest, PutOutcome::Existed));
            }
            Err(e) => return Err(Error::io("cannot move the new blob to", &dest, e.error)),
        }
        sync_dir(shard);
        Ok((digest, PutOutcome::Created))
    }

    /// Writes `bytes` to `dest` atomically (temp file in `tmp/`, fsync, rename, fsync folder).
    pub(crate) fn write_atomic(&self, dest: &Path, bytes: &[u8]) -> Result<()> {
        let tmp_dir = &self.paths.tmp;
        let mut temp = tempfile::Builder::new()
            .prefix(".put-")
            .tempfile_in(tmp_dir)
            .map_err(|e| Error::io("cannot create a temp file in", tmp_dir, e))?;
        let temp_path = temp.path().to_path_buf();
        let werr = |e: io::Error| Error::io("cannot write temp file", &temp_path, e);
        temp.write_all(bytes).map_err(werr)?;
        temp.as_file().sync_all().map_err(werr)?;
        let dir = dest.parent().expect("store paths have a parent folder");
        fs::create_dir_all(dir).map_err(|e| Error::io("cannot create folder", dir, e))?;
        temp.persist(dest)
            .map_err(|e| Error::io("cannot move a new file to", dest, e.error))?;
        sync_dir(dir);
        Ok(())
    }
}

/// Streaming, verifying reader over one blob; see [`Store::reader`].
pub struct BlobReader {
    store: Store,
    digest: Digest,
    path: PathBuf,
    meta: Metadata,
    len: u64,
    decoder: Option<zstd::stream::read::Decoder<'static, io::BufReader<File>>>,
    hasher: blake3::Hasher,
    read: u64,
}

impl std::fmt::Debug for BlobReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BlobReader")
            .field("digest", &self.digest)
            .field("len", &self.len)
            .field("read", &self.read)
            .finish_non_exhaustive()
    }
}

impl BlobReader {
    /// Uncompressed length of the blob, from its header (for `Content-Length`).
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the blob is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The blob being read.
    pub fn digest(&self) -> Digest {
        self.digest
    }

    fn fail(&mut self, fault: Fault) -> io::Error {
        self.decoder = None;
        match fault {
            Fault::Io(e) => e.with_digest(self.digest).into(),
            Fault::Corrupt(reason) => self
                .store
                .corrupt_blob(&self.digest, &self.path, &self.meta, &reason)
                .into(),
        }
    }
}

impl Read for BlobReader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let Some(decoder) = self.decoder.as_mut() else {
            return Ok(0);
        };
        let n = match decoder.read(buf) {
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => return Err(e),
            Err(e) => {
                let fault = classify_read_error(e, &self.path);
                return Err(self.fail(fault));
            }
        };
        if n == 0 {
            let end = check_end(&self.digest, self.read, self.len, &self.hasher);
            self.decoder = None;
            return match end {
                Ok(()) => Ok(0),
                Err(fault) => Err(self.fail(fault)),
            };
        }
        if self.read + n as u64 > self.len {
            let fault = Fault::Corrupt(format!(
                "it decompresses to more than the {} bytes its header states",
                self.len
            ));
            return Err(self.fail(fault));
        }
        self.hasher.update(&buf[..n]);
        self.read += n as u64;
        Ok(n)
    }
}

/// Reads until `buf` is full or the reader ends; returns the count.
fn read_full(reader: &mut impl Read, buf: &mut [u8]) -> Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match reader.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => {
                let message = format!("cannot read the bytes to store: {e}");
                return Err(Error::new(ErrorKind::Io, message));
            }
        }
    }
    Ok(filled)
}

fn check_end(
    digest: &Digest,
    read: u64,
    len: u64,
    hasher: &blake3::Hasher,
) -> std::result::Result<(), Fault> {
    if read != len {
        return Err(Fault::Corrupt(format!(
            "it decompresses to {read} bytes but its header states {len}"
        )));
    }
    let actual = Digest::from(hasher.finalize());
    if actual != *digest {
        return Err(Fault::Corrupt(format!("its bytes hash to {actual}")));
    }
    Ok(())
}

/// zstd reports bad data as `Other`/`InvalidData`/`UnexpectedEof`; anything else is the disk.
fn classify_read_error(e: io::Error, path: &Path) -> Fault {
    match e.kind() {
        io::ErrorKind::Other | io::ErrorKind::InvalidData | io::ErrorKind::UnexpectedEof => {
            Fault::Corrupt(format!("zstd cannot decode it: {e}"))
        }
        _ => Fault::Io(Error::io("cannot read blob", path, e)),
    }
}

fn check_or_write_layout(root: &Path) -> Result<()> {
    let file = root.join(LAYOUT_FILE);
    let text = match fs::read_to_string(&file) {
        Ok(text) => text,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            let content = format!("{LAYOUT_PREFIX}{LAYOUT_VERSION}\n");
            let mut temp = tempfile::Builder::new()
                .prefix(".layout-")
                .tempfile_in(root)
                .map_err(|e| Error::io("cannot create a temp file in", root, e))?;
            temp.write_all(content.as_bytes())
                .and_then(|()| temp.as_file().sync_all())
                .map_err(|e| Error::io("cannot write", &file, e))?;
            // No-clobber: if another process created the file meanwhile, read theirs instead.
            match temp.persist_noclobber(&file) {
                Ok(_) => {
                    sync_dir(root);
                    return Ok(());
                }
                Err(e) if e.error.kind() == io::ErrorKind::AlreadyExists => {
                    fs::read_to_string(&file).map_err(|e| Error::io("cannot read", &file, e))?
                }
                Err(e) => return Err(Error::io("cannot create", &file, e.error)),
            }
        }
        Err(e) => return Err(Error::io("cannot read", &file, e)),
    };
    let version = text
        .trim_end()
        .strip_prefix(LAYOUT_PREFIX)
        .and_then(|v| v.parse::<u32>().ok());
    if version == Some(LAYOUT_VERSION) {
        return Ok(());
    }
    let found = match version {
        Some(v) => format!("layout {v}"),
        None => format!("{:?}, which is not a kiln-cas layout line", text.trim_end()),
    };
    Err(Error::new(
        ErrorKind::UnsupportedLayout,
        format!(
            "cache folder {} has {found}, but this build reads layout {LAYOUT_VERSION}; point \
             Kiln at another cache folder or delete this one (it only holds rebuildable results)",
            root.display()
        ),
    )
    .with_path(&file))
}

/// Records a use of `path` by setting its modification time to now. Best effort: the store
/// stays correct without it (only the eviction order suffers), so failures are ignored.
pub(crate) fn touch(path: &Path) {
    if let Ok(f) = File::open(path) {
        touch_file(&f);
    }
}

pub(crate) fn touch_file(file: &File) {
    let _ = file.set_modified(SystemTime::now());
}

/// Flushes a folder's entries (the rename) to disk. Unix only; best effort elsewhere.
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

#[cfg(unix)]
fn same_file(a: &Metadata, b: &Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(a: &Metadata, b: &Metadata) -> bool {
    a.len() == b.len() && a.modified().ok() == b.modified().ok()
}

pub(crate) fn unix_ms(t: SystemTime) -> u64 {
    t.duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}
