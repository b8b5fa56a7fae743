//! Which files a level may read, enforced where they are opened.
//!
//! # The confinement rule
//!
//! ```text
//! a file named by a level (scene, buffer or image URI, sidecar, [sky] exr) is read only if
//!   1. its path, joined to the level's folder and normalized lexically, stays inside ROOT
//!      (no `..` past it, no absolute path elsewhere), and
//!   2. its real path (every symbolic link resolved) lies inside ROOT, and
//!   3. the file opened is that real path (checked on the open handle, /proc/self/fd on Linux),
//!      a regular file (not a FIFO or device), and its size fits the limits before one byte
//!      of it is read.
//! ROOT = the project folder (the daemon), the level's own folder tree (the CLI), or nothing
//!        (`kiln ... --allow-outside`).
//! ```
//!
//! A violation is an error that names the URI or setting as the level wrote it, never the
//! resolved path, so the message tells nothing about files outside ROOT. Rule 1 is checked
//! before the file system is asked anything, so `../../etc/passwd` cannot even probe
//! existence. The level file and its sidecar may not be symbolic links unless
//! [`FileAccess::follow_links`] says so (the daemon's default is to refuse them, at startup
//! and in the watcher alike; a link inside ROOT to a file inside ROOT is otherwise harmless).
//!
//! # Size limits
//!
//! Every file is checked against [`MAX_FILE_BYTES`] by its size on the open handle, and every
//! byte read through one [`FileAccess`] counts against the level's budget
//! (`[limits] max_level_bytes` in the sidecar, default [`DEFAULT_MAX_LEVEL_BYTES`]): a
//! 5 GB `.glb` is refused in microseconds, before it is read.
//!
//! # Files given by content
//!
//! [`FileAccess::in_memory`] reads no file system at all: the level's files are given as bytes
//! under paths relative to a base folder (a job's input blobs, `services/kiln`'s import job).
//! A name resolves lexically against the level's folder, and only the names given exist, so the
//! set of inputs is the confinement. The base only makes paths in messages read as the user's
//! own (the level's real folder), or relative (`kiln job run`, which has no folder).
//!
//! Why one type? Every reader of level files (the importer, the dependency scan, the sky) goes
//! through it, so the rule lives in one place and cannot be forgotten by a new reader.

use std::cell::Cell;
use std::fs::File;
use std::io::Read;
use std::path::{Component, Path, PathBuf};

use crate::error::{Error, ErrorKind};

/// The largest single file Kiln reads (2 GiB).
pub const MAX_FILE_BYTES: u64 = 2 << 30;

/// Default budget of one level's files together (4 GiB): `[limits] max_level_bytes`.
pub const DEFAULT_MAX_LEVEL_BYTES: u64 = 4 << 30;

/// Files given by content: the base folder, and the bytes by normalized relative path.
type Given = (PathBuf, std::collections::BTreeMap<PathBuf, Vec<u8>>);

/// Where a level's files may be, and how many bytes it may read. Not `Sync`: one import (or
/// dependency scan) at a time uses one value.
#[derive(Debug, Clone)]
pub struct FileAccess {
    /// Canonical root every file must resolve into; `None`: anywhere.
    root: Option<PathBuf>,
    /// How the root is named in messages ("the project", "the level's folder").
    root_name: &'static str,
    follow_links: bool,
    /// No file at all may be read (bytes imported without a folder to confine them to).
    deny_all: bool,
    max_level_bytes: Cell<u64>,
    used: Cell<u64>,
    /// The only files there are, by normalized path relative to the base, and the base
    /// ([`FileAccess::in_memory`]).
    memory: Option<std::sync::Arc<Given>>,
}

impl FileAccess {
    /// Files inside `root` (the daemon's project folder) only.
    pub fn within(root: &Path) -> Result<Self, Error> {
        let root = root.canonicalize().map_err(|e| {
            Error::new(
                ErrorKind::Io,
                root,
                format!("cannot resolve the folder: {e}"),
            )
        })?;
        Ok(Self::new(Some(root), "the project folder"))
    }

    /// Files inside the folder tree of the level at `level` (the CLI's default).
    pub fn level_folder(level: &Path) -> Result<Self, Error> {
        let dir = match level.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let mut access =
            Self::within(dir).map_err(|e| Error::new(ErrorKind::Io, level, e.message()))?;
        access.root_name = "the level's folder";
        Ok(access)
    }

    /// Any file (`--allow-outside`).
    pub fn anywhere() -> Self {
        Self::new(None, "")
    }

    /// No file: only `data:` URIs and the GLB binary chunk can be used.
    pub fn nowhere() -> Self {
        let mut access = Self::new(None, "any folder Kiln was given");
        access.deny_all = true;
        access
    }

    fn new(root: Option<PathBuf>, root_name: &'static str) -> Self {
        FileAccess {
            root,
            root_name,
            follow_links: true,
            deny_all: false,
            max_level_bytes: Cell::new(DEFAULT_MAX_LEVEL_BYTES),
            used: Cell::new(0),
            memory: None,
        }
    }

    /// Only `files`: bytes by path relative to `base` (`a.gltf`, `tex/a.png`,
    /// `../shared/b.png`), or by absolute path (a file outside the level's tree that the level
    /// names absolutely, `--allow-outside`); the level is `base.join(its name)`. Names are
    /// normalized lexically ([`normalize`]); nothing is read from the file system.
    pub fn in_memory(base: &Path, files: impl IntoIterator<Item = (PathBuf, Vec<u8>)>) -> Self {
        let mut access = Self::new(None, "the files given");
        let files = files
            .into_iter()
            .map(|(p, bytes)| (normalize(&p), bytes))
            .collect();
        access.memory = Some(std::sync::Arc::new((normalize(base), files)));
        access
    }

    /// The bytes given for `path` ([`Self::in_memory`]), if any.
    fn given(&self, path: &Path) -> Option<&Vec<u8>> {
        let (base, files) = &**self.memory.as_ref()?;
        files
            .get(&relative_to(path, base))
            .or_else(|| files.get(&normalize(path)))
    }

    /// Whether `path` (the level or its sidecar) does not exist, so that defaults apply: a
    /// name not given ([`Self::in_memory`]), or nothing at all at the path on disk (a dangling
    /// link exists: reading it reports the error).
    pub fn is_absent(&self, path: &Path) -> bool {
        match &self.memory {
            Some(_) => self.given(path).is_none(),
            None => matches!(
                std::fs::symlink_metadata(path),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound
            ),
        }
    }

    /// Whether the level file and its sidecar may be symbolic links (default: yes; the daemon
    /// sets no unless configured).
    pub fn follow_links(mut self, follow: bool) -> Self {
        self.follow_links = follow;
        self
    }

    /// Sets the level's byte budget (`[limits] max_level_bytes`).
    pub fn set_max_level_bytes(&self, bytes: u64) {
        self.max_level_bytes.set(bytes);
    }

    /// Bytes read so far.
    pub fn bytes_read(&self) -> u64 {
        self.used.get()
    }

    /// The canonical root, if confined.
    pub fn root(&self) -> Option<&Path> {
        self.root.as_deref()
    }

    /// Resolves `name` (a URI already percent-decoded, or a setting's value) relative to the
    /// folder of `level`, applying rule 1 only (no file-system access). `what` names it in
    /// messages (`URI "../x.bin"`, `[sky] exr = "sky.exr"`); errors are reported against
    /// `level`.
    pub fn resolve(&self, level: &Path, name: &str, what: &str) -> Result<PathBuf, Error> {
        let dir = match level.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let outside = || self.outside(level, what);
        if self.deny_all {
            return Err(outside());
        }
        if self.memory.is_some() {
            return Ok(normalize(&dir.join(name)));
        }
        let Some(root) = &self.root else {
            return Ok(dir.join(name));
        };
        // Lexical normalization, anchored at the canonical form of the level's folder (or at
        // `/` for an absolute name).
        let rel = Path::new(name);
        let mut normal = if rel.is_absolute() {
            PathBuf::new()
        } else {
            dir.canonicalize().map_err(|_| outside())?
        };
        for c in rel.components() {
            match c {
                Component::ParentDir => {
                    if !normal.pop() {
                        return Err(outside());
                    }
                }
                Component::CurDir => {}
                Component::Normal(n) => normal.push(n),
                Component::RootDir | Component::Prefix(_) => normal.push(c.as_os_str()),
            }
        }
        if !normal.starts_with(root) {
            return Err(outside());
        }
        Ok(normal)
    }

    fn outside(&self, level: &Path, what: &str) -> Error {
        Error::new(
            ErrorKind::Outside,
            level,
            format!(
                "{what} lies outside {}; Kiln reads no file there (move the file in, or pass \
                 --allow-outside to the CLI)",
                self.root_name
            ),
        )
    }

    /// Opens `path` (from [`Self::resolve`], or the level itself) under rules 2 and 3 and reads
    /// it whole. `is_level_or_sidecar` applies the symbolic-link setting to `path` itself.
    pub fn read(
        &self,
        path: &Path,
        level: &Path,
        what: &str,
        is_level_or_sidecar: bool,
    ) -> Result<Vec<u8>, Error> {
        if self.memory.is_some() {
            let bytes = self.given(path).ok_or_else(|| {
                Error::new(
                    ErrorKind::Io,
                    level,
                    format!("cannot read {what}: it is not among the files given"),
                )
            })?;
            self.charge(bytes.len() as u64, level, what)?;
            return Ok(bytes.clone());
        }
        let (mut file, len) = self.open(path, level, what, is_level_or_sidecar)?;
        self.charge(len, level, what)?;
        let mut bytes = Vec::with_capacity(len as usize);
        file.by_ref()
            .take(len)
            .read_to_end(&mut bytes)
            .map_err(|e| Error::new(ErrorKind::Io, level, format!("cannot read {what}: {e}")))?;
        Ok(bytes)
    }

    /// Opens `path` under rules 2 and 3 without reading it: the handle and its size (already
    /// checked against [`MAX_FILE_BYTES`]). The caller reads at most that many bytes.
    pub fn open(
        &self,
        path: &Path,
        level: &Path,
        what: &str,
        is_level_or_sidecar: bool,
    ) -> Result<(File, u64), Error> {
        if self.deny_all || self.memory.is_some() {
            return Err(self.outside(level, what));
        }
        let io = |e: std::io::Error| {
            Error::new(ErrorKind::Io, level, format!("cannot read {what}: {e}"))
        };
        if is_level_or_sidecar && !self.follow_links {
            let meta = std::fs::symlink_metadata(path).map_err(io)?;
            if meta.file_type().is_symlink() {
                return Err(Error::new(
                    ErrorKind::Outside,
                    level,
                    format!(
                        "{what} is a symbolic link; links are not followed (set the daemon's \
                         follow_symlinks to allow them)"
                    ),
                ));
            }
        }
        let file = if let Some(root) = &self.root {
            let real = path.canonicalize().map_err(io)?;
            if !real.starts_with(root) {
                return Err(self.outside(level, what));
            }
            let file = open_nonblocking(&real).map_err(io)?;
            // The path could have been swapped between the check and the open: check the file
            // actually opened.
            if let Some(opened) = opened_path(&file)
                && !opened.starts_with(root)
            {
                return Err(self.outside(level, what));
            }
            file
        } else {
            open_nonblocking(path).map_err(io)?
        };
        let meta = file.metadata().map_err(io)?;
        if !meta.is_file() {
            return Err(Error::new(
                ErrorKind::Io,
                level,
                format!("{what} is not a regular file"),
            ));
        }
        if meta.len() > MAX_FILE_BYTES {
            return Err(Error::new(
                ErrorKind::TooLarge,
                level,
                format!(
                    "{what} is {} bytes, over the limit of {MAX_FILE_BYTES} for one file",
                    meta.len()
                ),
            ));
        }
        Ok((file, meta.len()))
    }

    /// Counts `len` bytes against the level's budget.
    pub fn charge(&self, len: u64, level: &Path, what: &str) -> Result<(), Error> {
        let used = self.used.get().saturating_add(len);
        let max = self.max_level_bytes.get();
        if used > max {
            return Err(Error::new(
                ErrorKind::TooLarge,
                level,
                format!(
                    "reading {what} ({len} bytes) takes the level's files to {used} bytes, over \
                     [limits] max_level_bytes = {max}"
                ),
            ));
        }
        self.used.set(used);
        Ok(())
    }
}

/// `path` with `.` removed and `name/..` folded, lexically (no file-system access); `..` that
/// climbs past the start is kept (`../a` stays `../a`), and an empty result is `.`.
pub fn normalize(path: &Path) -> PathBuf {
    let mut parts: Vec<Component<'_>> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => match parts.last() {
                Some(Component::Normal(_)) => {
                    parts.pop();
                }
                Some(Component::RootDir | Component::Prefix(_)) => {}
                _ => parts.push(c),
            },
            _ => parts.push(c),
        }
    }
    if parts.is_empty() {
        return PathBuf::from(".");
    }
    parts.iter().collect()
}

/// `path` relative to `base`, lexically (both [`normalize`]d; `..` where `path` leaves
/// `base`): `relative_to("/p/shared/a.png", "/p/levels")` is `../shared/a.png`. A `base` of `.`
/// leaves `path` as it is.
pub fn relative_to(path: &Path, base: &Path) -> PathBuf {
    let (path, base) = (normalize(path), normalize(base));
    if base == Path::new(".") {
        return path;
    }
    let p: Vec<Component<'_>> = path.components().collect();
    let b: Vec<Component<'_>> = base.components().collect();
    let common = p.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    for c in &p[common..] {
        out.push(c);
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    out
}

/// Opens `path` for reading without blocking on a FIFO or device that has no writer (the
/// caller refuses anything but a regular file on the handle; for a regular file the flag
/// changes nothing).
pub fn open_nonblocking(path: &Path) -> std::io::Result<File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    options.open(path)
}

/// The path of the file behind an open handle (Linux: `/proc/self/fd`), `None` elsewhere.
fn opened_path(file: &File) -> Option<PathBuf> {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        std::fs::read_link(format!("/proc/self/fd/{}", file.as_raw_fd())).ok()
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = file;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_normalize_and_relate_lexically() {
        assert_eq!(normalize(Path::new("a/./b/../c")), Path::new("a/c"));
        assert_eq!(normalize(Path::new("../a/../../b")), Path::new("../../b"));
        assert_eq!(normalize(Path::new("/a/../../b")), Path::new("/b"));
        assert_eq!(normalize(Path::new("")), Path::new("."));
        let rel = |p: &str, b: &str| relative_to(Path::new(p), Path::new(b));
        assert_eq!(
            rel("/p/shared/a.png", "/p/levels"),
            Path::new("../shared/a.png")
        );
        assert_eq!(rel("/p/levels/t/a.png", "/p/levels/"), Path::new("t/a.png"));
        assert_eq!(rel("tex/a.png", "."), Path::new("tex/a.png"));
        assert_eq!(rel("/p", "/p"), Path::new("."));
    }

    #[test]
    fn in_memory_files_are_the_only_files() {
        let files = [
            (PathBuf::from("a.gltf"), b"{}".to_vec()),
            (PathBuf::from("../shared/t.png"), b"png".to_vec()),
        ];
        let access = FileAccess::in_memory(Path::new("/p/levels"), files);
        let level = Path::new("/p/levels/a.gltf");
        assert!(!access.is_absent(level));
        assert!(access.is_absent(Path::new("/p/levels/a.kiln.toml")));
        let t = access.resolve(level, "../shared/./t.png", "URI").unwrap();
        assert_eq!(access.read(&t, level, "URI", false).unwrap(), b"png");
        let e = access
            .read(
                Path::new("/etc/passwd"),
                level,
                "URI \"/etc/passwd\"",
                false,
            )
            .unwrap_err();
        assert!(e.message().contains("not among the files given"), "{e}");
        assert_eq!(access.bytes_read(), 3);
        let abs = FileAccess::in_memory(
            Path::new(""),
            [(PathBuf::from("/data/sky.exr"), b"exr".to_vec())],
        );
        let level = Path::new("a.gltf");
        let sky = abs.resolve(level, "/data/sky.exr", "[sky] exr").unwrap();
        assert_eq!(abs.read(&sky, level, "[sky] exr", false).unwrap(), b"exr");
    }

    #[test]
    fn lexical_escapes_are_refused_before_any_lookup() {
        let dir = tempfile::tempdir().unwrap();
        let level = dir.path().join("sub/a.gltf");
        std::fs::create_dir_all(level.parent().unwrap()).unwrap();
        let access = FileAccess::within(dir.path()).unwrap();
        let root = dir.path().canonicalize().unwrap();
        assert_eq!(
            access.resolve(&level, "b.bin", "URI").unwrap(),
            root.join("sub/b.bin")
        );
        assert_eq!(
            access.resolve(&level, "../b.bin", "URI").unwrap(),
            root.join("b.bin")
        );
        for bad in ["../../x.bin", "/etc/passwd", "../../../../../../etc/passwd"] {
            let e = access.resolve(&level, bad, "URI \"x\"").unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Outside, "{bad}");
            assert!(!e.to_string().contains("passwd"), "{e}");
        }
    }

    #[cfg(unix)]
    #[test]
    fn links_out_of_the_root_are_refused_and_nothing_is_read() {
        let outside = tempfile::tempdir().unwrap();
        let secret = outside.path().join("secret.txt");
        std::fs::write(&secret, "top secret").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let level = dir.path().join("a.gltf");
        let link = dir.path().join("a.bin");
        std::os::unix::fs::symlink(&secret, &link).unwrap();
        let access = FileAccess::within(dir.path()).unwrap();
        let path = access.resolve(&level, "a.bin", "URI \"a.bin\"").unwrap();
        let e = access
            .read(&path, &level, "URI \"a.bin\"", false)
            .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Outside);
        assert!(!e.to_string().contains("secret"), "{e}");
        assert_eq!(access.bytes_read(), 0);
    }

    /// A FIFO inside the root named by a URI is refused on its handle instead of blocking the
    /// import forever (opening a FIFO for reading waits for a writer).
    #[cfg(unix)]
    #[test]
    fn issue_17_fuzz_fifo_inside_root_is_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("x.bin");
        let status = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(status.success());
        let level = dir.path().join("a.gltf");
        let access = FileAccess::within(dir.path()).unwrap();
        let path = access.resolve(&level, "x.bin", "URI \"x.bin\"").unwrap();
        let e = access
            .read(&path, &level, "URI \"x.bin\"", false)
            .unwrap_err();
        assert!(e.message().contains("not a regular file"), "{e}");
    }

    #[test]
    fn the_level_budget_is_checked_before_reading() {
        let dir = tempfile::tempdir().unwrap();
        let level = dir.path().join("a.gltf");
        std::fs::write(&level, vec![b' '; 100]).unwrap();
        let access = FileAccess::within(dir.path()).unwrap();
        access.set_max_level_bytes(150);
        assert_eq!(
            access.read(&level, &level, "file", true).unwrap().len(),
            100
        );
        let e = access.read(&level, &level, "file", true).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::TooLarge);
        assert_eq!(access.bytes_read(), 100);
    }
}
