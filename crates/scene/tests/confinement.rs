//! Issue 17: no file outside the level's folder (or the daemon's project) is ever read, and
//! sizes are checked before reads. Each test is one defect the issue lists.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use scene::{ErrorKind, FileAccess};

/// A level `dir/level.gltf` whose buffer 0 is the external file named by `uri` (the quad's real
/// bytes are written to `bin_at`).
fn level_with_buffer(dir: &Path, uri: &str, bin_at: &Path) -> PathBuf {
    let embedded = scene::procedural::open_quad(4).to_gltf_embedded();
    let mut json: serde_json::Value = serde_json::from_slice(&embedded).unwrap();
    let data = json["buffers"][0]["uri"].as_str().unwrap().to_owned();
    let (_, b64) = data.split_once(',').unwrap();
    let bin = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    std::fs::write(bin_at, bin).unwrap();
    json["buffers"][0]["uri"] = uri.into();
    let path = dir.join("level.gltf");
    std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();
    path
}

/// `../`, an absolute path and a percent-encoded `%2E%2E/` all name a file outside the level's
/// folder: the import refuses each with an error naming the URI as written (not the resolved
/// path), and the dependency scan refuses it too, so nothing outside is read or hashed.
#[test]
fn issue_17_uris_outside_the_level_folder_are_refused() {
    let outside = tempfile::tempdir().unwrap();
    let secret = outside.path().join("secret.bin");
    let project = tempfile::tempdir().unwrap();
    let dir = project.path().join("levels");
    std::fs::create_dir(&dir).unwrap();
    let rel = format!(
        "{}/secret.bin",
        pathdiff(outside.path(), &dir.canonicalize().unwrap())
    );
    let encoded = rel.replace("..", "%2E%2E");
    for uri in [rel.as_str(), secret.to_str().unwrap(), encoded.as_str()] {
        let level = level_with_buffer(&dir, uri, &secret);
        let e = scene::import(&level).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Outside, "{uri}: {e}");
        assert_eq!(e.pointer(), Some("/buffers/0/uri"), "{e}");
        assert!(e.message().contains(&format!("{uri:?}")), "{e}");
        // Beyond the URI itself, nothing of the target's location is told.
        let rest = e.to_string().replace(&format!("{uri:?}"), "");
        assert!(!rest.contains("secret"), "{e}");
        let e = scene::dependencies(&level).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Outside, "{uri}: {e}");
    }
    // The same level with the file moved in imports (the rule refuses only what is outside).
    let level = level_with_buffer(&dir, "quad.bin", &dir.join("quad.bin"));
    let s = scene::import(&level).unwrap();
    assert!(
        s.files
            .contains(&dir.canonicalize().unwrap().join("quad.bin"))
    );
    // `--allow-outside` reads it.
    let level = level_with_buffer(&dir, &rel, &secret);
    scene::import_with(&level, &FileAccess::anywhere()).unwrap();
}

/// The relative path from `base` to `target` (both canonical), as `../..`-style text.
fn pathdiff(target: &Path, base: &Path) -> String {
    let target = target.canonicalize().unwrap();
    let ups = base.components().count() - 1;
    let mut s = "../".repeat(ups);
    s.push_str(target.strip_prefix("/").unwrap().to_str().unwrap());
    s
}

/// A buffer that is a symbolic link out of the folder is refused on its real path, and the
/// error shows none of the target's content or location.
#[cfg(unix)]
#[test]
fn issue_17_a_symlinked_buffer_pointing_outside_is_refused() {
    let outside = tempfile::tempdir().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let target = outside.path().join("real.bin");
    let level = level_with_buffer(dir.path(), "quad.bin", &target);
    std::os::unix::fs::symlink(&target, dir.path().join("quad.bin")).unwrap();
    let e = scene::import(&level).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Outside, "{e}");
    assert!(!e.to_string().contains("real.bin"), "{e}");
}

/// `ln -s /etc/passwd p/leak.kiln.toml`: the sidecar is a link to a file outside the project.
/// It is not read, so its first line can never appear in an error message; and the daemon's
/// access (links refused) refuses even a link that stays inside.
#[cfg(unix)]
#[test]
fn issue_17_a_symlinked_sidecar_is_never_read() {
    let outside = tempfile::tempdir().unwrap();
    let passwd = outside.path().join("passwd");
    std::fs::write(&passwd, "root:x:0:0:root:/root:/bin/bash\n").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let level = dir.path().join("leak.gltf");
    scene::procedural::open_quad(4).write(&level).unwrap();
    let sidecar = dir.path().join("leak.kiln.toml");
    std::os::unix::fs::symlink(&passwd, &sidecar).unwrap();
    let e = scene::import(&level).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Outside, "{e}");
    assert!(!e.to_string().contains("root:"), "{e}");

    // A link inside the folder: the CLI follows it, the daemon's access does not.
    std::fs::remove_file(&sidecar).unwrap();
    std::fs::write(dir.path().join("real.toml"), "[bake]\nsamples = 4\n").unwrap();
    std::os::unix::fs::symlink("real.toml", &sidecar).unwrap();
    scene::import(&level).unwrap();
    let daemon = FileAccess::within(dir.path()).unwrap().follow_links(false);
    let e = scene::import_with(&level, &daemon).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Outside, "{e}");
    assert!(e.message().contains("symbolic link"), "{e}");
}

/// A 5 GB sparse `.glb` is refused from its size before any of it is read, by the import and
/// by the dependency scan (which used to read the whole file to find its JSON).
#[test]
fn issue_17_a_huge_glb_is_refused_before_it_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.glb");
    let file = std::fs::File::create(&path).unwrap();
    file.set_len(5 << 30).unwrap();
    drop(file);
    let e = scene::import(&path).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooLarge, "{e}");
    let e = scene::dependencies(&path).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooLarge, "{e}");
}

/// The dependency scan of a `.glb` reads its header and JSON chunk only: a GLB whose binary
/// chunk is cut short still lists its dependencies (the import then reports the truncation).
#[test]
fn glb_dependencies_come_from_the_json_chunk_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("q.glb");
    let mut glb = scene::procedural::open_quad(4).to_glb();
    glb.truncate(glb.len() - 8);
    std::fs::write(&path, &glb).unwrap();
    let deps = scene::dependencies(&path).unwrap();
    assert_eq!(deps, vec![path.clone(), dir.path().join("q.kiln.toml")]);
    assert!(scene::import(&path).is_err());
}

/// `[limits] max_level_bytes` bounds what the level's files may hold together: a buffer that
/// would take the level over it is refused by its size, before it is read.
#[test]
fn the_level_byte_budget_is_enforced() {
    let dir = tempfile::tempdir().unwrap();
    let level = level_with_buffer(dir.path(), "quad.bin", &dir.path().join("quad.bin"));
    let gltf_len = std::fs::metadata(&level).unwrap().len();
    std::fs::write(
        dir.path().join("level.kiln.toml"),
        format!("[limits]\nmax_level_bytes = {}\n", gltf_len + 100),
    )
    .unwrap();
    let e = scene::import(&level).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooLarge, "{e}");
    assert!(e.message().contains("max_level_bytes"), "{e}");
    std::fs::remove_file(dir.path().join("level.kiln.toml")).unwrap();
    scene::import(&level).unwrap();
}
