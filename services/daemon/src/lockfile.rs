//! One daemon per project: an exclusive lock on `PROJECT/.kiln/daemon.lock`, held for the
//! server's life.
//!
//! The lock is an advisory `flock` (std's [`File::try_lock`]) on an open file, so it goes away
//! with the process however it ends (a SIGKILL leaves the file but not the lock; the next start
//! takes it). The file holds the owner's pid, one line, only to name it in the error a second
//! `kiln serve` gets.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, ErrorKind, Result};

/// The lock file's path for `project` (a canonical project folder).
pub(crate) fn path(project: &Path) -> PathBuf {
    project.join(".kiln").join("daemon.lock")
}

/// Takes the project's lock, or fails with [`ErrorKind::Locked`] naming the file and the pid
/// of the daemon holding it. Keep the returned file open as long as the daemon runs.
pub(crate) fn acquire(project: &Path) -> Result<File> {
    let path = path(project);
    let io = |what: &str, e: std::io::Error| {
        Error::new(
            ErrorKind::Io,
            format!("cannot {what} {}: {e}", path.display()),
        )
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| io("create the folder of", e))?;
    }
    // Not truncated before the lock is ours: the holder's pid must survive a failed attempt.
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| io("open", e))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut text = String::new();
            let _ = file.read_to_string(&mut text);
            let owner = match text.trim().parse::<u32>() {
                Ok(pid) => format!("pid {pid}"),
                Err(_) => "another process".to_string(),
            };
            return Err(Error::new(
                ErrorKind::Locked,
                format!(
                    "another daemon ({owner}) already serves this project: it holds {}; stop it \
                     first (two daemons would bake and publish the same levels)",
                    path.display()
                ),
            ));
        }
        Err(TryLockError::Error(e)) => return Err(io("lock", e)),
    }
    file.set_len(0).map_err(|e| io("write", e))?;
    file.seek(SeekFrom::Start(0))
        .and_then(|_| writeln!(file, "{}", std::process::id()))
        .and_then(|()| file.flush())
        .map_err(|e| io("write", e))?;
    Ok(file)
}
