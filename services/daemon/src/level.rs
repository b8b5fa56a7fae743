//! Levels in a project folder: which files are levels (and colour grade files), their ids,
//! which files are editor noise, and the digest of a level's inputs.
//!
//! Colour grade files (`*.grade.toml`, [`is_grade_file`]) follow every rule below as levels
//! do: the same walk, the same ids, the same confinement of what they name, the same inputs
//! digest over the grade file and its images.
//!
//! # Level files
//!
//! A level is any `.gltf` or `.glb` file (extension compared case-insensitively) found by a
//! **recursive** walk of the project folder. The walk skips folders and files whose name starts
//! with `.` (so `.kiln/`, `.git/`), editor temp files (see [`is_editor_noise`]) and symbolic
//! links (a link could point outside the project), unless the daemon is configured to follow
//! links: then a link to a file inside the project is a level like any other. The same rule
//! ([`is_adoptable`]) decides at startup and for every watcher event.
//!
//! # Level ids
//!
//! ```text
//! id = escape(relative path with '/' separators)
//! escape: byte in [A-Za-z0-9._-] -> itself
//!         '/'                    -> '~'
//!         any other byte         -> '!' followed by two uppercase hex digits
//! ```
//!
//! so `halls/Main Hall.gltf` has id `halls~Main!20Hall.gltf`. Every id character is unreserved
//! or a sub-delimiter in RFC 3986, so ids go into URL paths as-is; the escape is injective
//! (`~` and `!` in names are themselves escaped), so distinct paths get distinct ids.
//!
//! Why not the plain path? A `/` inside a path segment would have to be percent-encoded by every
//! client, and a path-like id invites traversal (`../`): ids here are looked up in the table of
//! scanned levels, never turned back into paths.
//!
//! # Inputs digest
//!
//! ```text
//! inputs = BLAKE3( "kiln-daemon inputs v1\0"
//!                  || for each dependency in sorted relative-path order:
//!                       rel_path || "\0" || ( "1" || BLAKE3(file bytes) | "0" if absent ) )
//! ```
//!
//! A level is rebaked only when this changes, so saving identical bytes, touching a file or an
//! editor's atomic rename of an unchanged file schedules nothing.

use std::io;
use std::path::{Component, Path, PathBuf};

use cas::Digest;

/// Whether `path` names a level file (`.gltf` or `.glb`, any case).
pub fn is_level_file(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

/// Whether `path` names a colour grade file: a name ending in `.grade.toml` (any case). Grade
/// files are found by the same walk as levels, under the same rules (see [`scan_grades`]).
pub fn is_grade_file(path: &Path) -> bool {
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.len() > 11 && n.to_ascii_lowercase().ends_with(".grade.toml"))
}

/// Whether the file name is an editor's temp or backup file, never a real input: a `~` suffix
/// (Emacs, gedit backups), `.swp`/`.swx`/`.swo` (Vim), `.tmp`, `#name#` (Emacs autosave), `.#name`
/// (Emacs lock), and `4913` (Vim's write probe).
pub fn is_editor_noise(path: &Path) -> bool {
    let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
        return false;
    };
    name.ends_with('~')
        || name.ends_with(".swp")
        || name.ends_with(".swx")
        || name.ends_with(".swo")
        || name.ends_with(".tmp")
        || (name.len() >= 2 && name.starts_with('#') && name.ends_with('#'))
        || name.starts_with(".#")
        || name == "4913"
}

/// Whether `path` (inside `project`) lies in a hidden folder or is a hidden file (`.kiln/`,
/// `.git/`, `.name`): the daemon's own files and tools' state are never inputs.
pub fn is_hidden(project: &Path, path: &Path) -> bool {
    let Ok(rel) = path.strip_prefix(project) else {
        return true;
    };
    rel.components().any(|c| match c {
        Component::Normal(name) => name.to_str().is_none_or(|s| s.starts_with('.')),
        _ => true,
    })
}

/// The id of the level at `rel` (relative to the project), or `None` when the path has a
/// component that is not a plain UTF-8 name.
pub fn level_id(rel: &Path) -> Option<String> {
    let mut parts = Vec::new();
    for c in rel.components() {
        match c {
            Component::Normal(name) => parts.push(name.to_str()?),
            _ => return None,
        }
    }
    if parts.is_empty() {
        return None;
    }
    let mut id = String::new();
    for (i, part) in parts.iter().enumerate() {
        if i > 0 {
            id.push('~');
        }
        for b in part.bytes() {
            if b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-') {
                id.push(b as char);
            } else {
                id.push_str(&format!("!{b:02X}"));
            }
        }
    }
    Some(id)
}

/// Whether `id` could be a level id (only id characters, 1 to 1024 of them). Anything else,
/// such as `../x` or a percent-decoded `/`, is a malformed id (HTTP 400).
pub fn is_valid_level_id(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= 1024
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-' | b'~' | b'!'))
}

/// `rel` with `/` separators, for display and the API.
pub fn rel_string(rel: &Path) -> String {
    rel.components()
        .filter_map(|c| match c {
            Component::Normal(n) => n.to_str(),
            _ => None,
        })
        .collect::<Vec<_>>()
        .join("/")
}

/// Whether the level file at `path` may be adopted: a regular file, or (only when
/// `follow_links`) a symbolic link whose target is a regular file inside `project` (canonical).
pub fn is_adoptable(project: &Path, path: &Path, follow_links: bool) -> bool {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_file() => true,
        Ok(m) if m.file_type().is_symlink() && follow_links => path
            .canonicalize()
            .is_ok_and(|real| real.starts_with(project) && real.is_file()),
        _ => false,
    }
}

/// All level files under `project` (absolute paths, sorted), walking recursively and skipping
/// hidden entries, editor noise and symbolic links (links to files inside the project are kept
/// when `follow_links`; linked folders are never walked).
pub fn scan_levels(project: &Path, follow_links: bool) -> io::Result<Vec<PathBuf>> {
    scan(project, follow_links, is_level_file)
}

/// All colour grade files ([`is_grade_file`]) under `project`, found as [`scan_levels`] finds
/// levels.
pub fn scan_grades(project: &Path, follow_links: bool) -> io::Result<Vec<PathBuf>> {
    scan(project, follow_links, is_grade_file)
}

/// The walk of [`scan_levels`], keeping the files `wanted` names.
fn scan(project: &Path, follow_links: bool, wanted: fn(&Path) -> bool) -> io::Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    let mut stack = vec![project.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let entries = match std::fs::read_dir(&dir) {
            Ok(e) => e,
            // A folder removed during the walk is not an error.
            Err(e) if e.kind() == io::ErrorKind::NotFound && dir != project => continue,
            Err(e) => return Err(e),
        };
        for entry in entries {
            let entry = entry?;
            let name = entry.file_name();
            if name.to_str().is_none_or(|s| s.starts_with('.')) {
                continue;
            }
            let path = entry.path();
            let kind = entry.file_type()?;
            if kind.is_dir() {
                stack.push(path);
            } else if (kind.is_file() || kind.is_symlink())
                && wanted(&path)
                && !is_editor_noise(&path)
                && is_adoptable(project, &path, follow_links)
            {
                found.push(path);
            }
        }
    }
    found.sort();
    Ok(found)
}

/// Resolves a dependency the baker named (absolute, or relative to the level's folder) to an
/// absolute path inside `project`, or `None` when it leaves the project (through `..` or a
/// symbolic link). `project` must be canonical.
pub fn resolve_dependency(project: &Path, level: &Path, dep: &Path) -> Option<PathBuf> {
    let joined = if dep.is_absolute() {
        dep.to_path_buf()
    } else {
        level.parent()?.join(dep)
    };
    let mut normal = PathBuf::new();
    for c in joined.components() {
        match c {
            Component::ParentDir => {
                if !normal.pop() {
                    return None;
                }
            }
            Component::CurDir => {}
            other => normal.push(other.as_os_str()),
        }
    }
    // A file that exists is checked through its real path, so a link out of the project is
    // refused; an absent one (a sidecar not written yet) only lexically.
    let checked = match normal.canonicalize() {
        Ok(real) => real,
        Err(_) => normal.clone(),
    };
    (checked.starts_with(project) && normal.starts_with(project)).then_some(normal)
}

/// The inputs digest (see the module docs) of a level whose dependencies are `deps` (absolute,
/// inside `project`; the level itself included by the caller). Returns the digest and the
/// dependencies in the order hashed. A file over `max_file_bytes` is an error found by its size
/// on the open handle, before any of it is read (a 5 GB `.glb` fails in microseconds).
pub fn inputs_digest(
    project: &Path,
    deps: &[PathBuf],
    max_file_bytes: u64,
) -> io::Result<(Digest, Vec<PathBuf>)> {
    let mut sorted: Vec<(String, PathBuf)> = deps
        .iter()
        .map(|p| (rel_string(p.strip_prefix(project).unwrap_or(p)), p.clone()))
        .collect();
    sorted.sort();
    sorted.dedup();
    let mut hasher = blake3::Hasher::new();
    hasher.update(b"kiln-daemon inputs v1\0");
    for (rel, path) in &sorted {
        hasher.update(rel.as_bytes());
        hasher.update(b"\0");
        match open_nonblocking(path) {
            Ok(file) => {
                let meta = file.metadata()?;
                if !meta.is_file() {
                    return Err(io::Error::other(format!("{rel} is not a regular file")));
                }
                let len = meta.len();
                if len > max_file_bytes {
                    return Err(io::Error::other(format!(
                        "{rel} is {len} bytes, over the limit of {max_file_bytes} bytes for one \
                         input file"
                    )));
                }
                let mut h = blake3::Hasher::new();
                h.update_reader(std::io::Read::take(file, len))?;
                hasher.update(b"1");
                hasher.update(h.finalize().as_bytes());
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                hasher.update(b"0");
            }
            Err(e) => return Err(e),
        }
    }
    Ok((
        Digest::from(hasher.finalize()),
        sorted.into_iter().map(|(_, p)| p).collect(),
    ))
}

/// Opens `path` for reading without blocking on a FIFO that has no writer (the caller refuses
/// anything but a regular file on the handle).
fn open_nonblocking(path: &Path) -> io::Result<std::fs::File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    options.open(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn ids_escape_separators_and_specials() {
        // '/' -> '~', space (0x20) -> "!20", '~' (0x7E) -> "!7E": the documented escape.
        assert_eq!(
            level_id(Path::new("halls/Main Hall.gltf")).unwrap(),
            "halls~Main!20Hall.gltf"
        );
        assert_eq!(level_id(Path::new("a~b.glb")).unwrap(), "a!7Eb.glb");
        assert_eq!(level_id(Path::new("../x.gltf")), None);
        assert!(!is_valid_level_id("../etc/passwd"));
        assert!(is_valid_level_id("halls~Main!20Hall.gltf"));
    }

    #[test]
    fn grade_files_are_recognised() {
        assert!(is_grade_file(Path::new("looks/warm.grade.toml")));
        assert!(is_grade_file(Path::new("WARM.Grade.TOML")));
        for other in [
            "grade.toml",
            ".grade.toml",
            "warm.kiln.toml",
            "warm.grade.toml~",
        ] {
            assert!(!is_grade_file(Path::new(other)), "{other}");
        }
        assert!(!is_level_file(Path::new("warm.grade.toml")));
    }

    #[test]
    fn editor_noise_is_recognised() {
        for noise in [
            "a.gltf~",
            ".a.gltf.swp",
            "a.tmp",
            "#a.gltf#",
            ".#a.gltf",
            "4913",
        ] {
            assert!(is_editor_noise(Path::new(noise)), "{noise}");
        }
        for real in ["a.gltf", "a.bin", "a.kiln.toml", "#a"] {
            assert!(!is_editor_noise(Path::new(real)), "{real}");
        }
    }

    #[test]
    fn dependencies_outside_the_project_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let project = dir.path().canonicalize().unwrap();
        let level = project.join("sub/a.gltf");
        assert_eq!(
            resolve_dependency(&project, &level, Path::new("a.bin")),
            Some(project.join("sub/a.bin"))
        );
        assert_eq!(
            resolve_dependency(&project, &level, Path::new("../b.bin")),
            Some(project.join("b.bin"))
        );
        assert_eq!(
            resolve_dependency(&project, &level, Path::new("../../x")),
            None
        );
        assert_eq!(
            resolve_dependency(&project, &level, Path::new("/etc/passwd")),
            None
        );
    }

    /// A FIFO among a level's inputs is an error, not a hash that waits for a writer forever.
    #[cfg(unix)]
    #[test]
    fn issue_17_a_fifo_input_is_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let project = dir.path().canonicalize().unwrap();
        let fifo = project.join("x.bin");
        assert!(
            std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap()
                .success()
        );
        let e = inputs_digest(&project, &[fifo], u64::MAX).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
    }

    proptest! {
        /// The escape is injective: distinct relative paths never share an id, and every id is
        /// valid (so the HTTP layer accepts all ids the scanner produces).
        #[test]
        fn ids_are_injective_and_valid(a in "[a-zA-Z0-9 ~!/._-]{1,12}", b in "[a-zA-Z0-9 ~!/._-]{1,12}") {
            let (pa, pb) = (Path::new(&a), Path::new(&b));
            if let (Some(ia), Some(ib)) = (level_id(pa), level_id(pb)) {
                prop_assert!(is_valid_level_id(&ia));
                prop_assert_eq!(ia == ib, rel_string(pa) == rel_string(pb));
            }
        }
    }
}
