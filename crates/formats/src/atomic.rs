//! Atomic file writes: a temporary file in the destination's folder, flushed, then renamed.
//!
//! A rename within one folder (one file system) replaces the destination in a single step on
//! POSIX systems and on Windows (`MoveFileEx` with replace), so a reader sees either the old file
//! or the complete new one, never a half-written file. A crash leaves at most a stray
//! `.name.*.tmp` file beside the destination, which `tempfile` removes when the write fails
//! normally.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, ErrorKind, Result};

/// Writes `bytes` to `path` atomically: to a temporary file in the same folder, synced to disk,
/// then renamed over `path`.
///
/// The folder must exist. Every writer of this crate goes through this function.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    let path = path.as_ref();
    let file_name = path.file_name().ok_or_else(|| {
        Error::new(
            ErrorKind::InvalidInput,
            "the destination has no file name; give a file path",
        )
        .at(path)
    })?;
    let dir = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    let mut prefix = std::ffi::OsString::from(".");
    prefix.push(file_name);
    prefix.push(".");
    let mut tmp = tempfile::Builder::new()
        .prefix(&prefix)
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| {
            Error::io(
                "creating a temporary file in the destination folder",
                path,
                e,
            )
        })?;
    tmp.write_all(bytes)
        .map_err(|e| Error::io("writing the temporary file", path, e))?;
    // tempfile creates 0600 files; outputs are ordinary files others read (0644 before umask).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(|e| Error::io("setting the temporary file's permissions", path, e))?;
    }
    tmp.as_file()
        .sync_all()
        .map_err(|e| Error::io("syncing the temporary file", path, e))?;
    tmp.persist(path)
        .map_err(|e| Error::io("renaming the temporary file into place", path, e.error))?;
    Ok(())
}
