//! Every file of the outside test corpora goes through the importer.
//!
//! - `../shared/data/gltf/validator/`: the Khronos glTF-Validator's edge cases, each with the
//!   reference validator's report. Files the validator accepts must import (or be refused only
//!   for an extension Kiln does not implement); files it rejects must give an error or at least
//!   one warning. None may panic or take more than a second.
//! - `../shared/data/gltf/khronos/`: sample models; every one imports.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/gltf")
}

fn scene_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            scene_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "gltf" || e == "glb") {
            out.push(p);
        }
    }
}

fn import_timed(path: &Path) -> (Result<scene::Scene, scene::Error>, Duration) {
    let start = Instant::now();
    let r = std::panic::catch_unwind(|| scene::import(path))
        .unwrap_or_else(|_| panic!("import panicked on {}", path.display()));
    (r, start.elapsed())
}

#[test]
fn validator_corpus() {
    let mut files = Vec::new();
    scene_files(&data_dir().join("validator"), &mut files);
    assert!(
        files.len() > 300,
        "expected the validator corpus, found {} files",
        files.len()
    );
    let (mut valid_ok, mut invalid_caught) = (0, 0);
    let mut failures = Vec::new();
    for f in &files {
        let report_path = PathBuf::from(format!("{}.report.json", f.display()));
        let Ok(report) = std::fs::read(&report_path) else {
            continue;
        };
        let report: serde_json::Value = serde_json::from_slice(&report).unwrap();
        let errors = report["issues"]["numErrors"].as_u64().unwrap();
        let (result, took) = import_timed(f);
        assert!(
            took < Duration::from_secs(1),
            "{} took {took:?}",
            f.display()
        );
        match (errors, &result) {
            (0, Ok(_)) => valid_ok += 1,
            (0, Err(e)) if e.kind() == scene::ErrorKind::UnsupportedExtension => valid_ok += 1,
            (0, Err(e)) => failures.push(format!("valid file refused: {e}")),
            (_, Err(e)) => {
                // The message names the file.
                assert!(
                    e.to_string()
                        .contains(&*f.file_name().unwrap().to_string_lossy()),
                    "{e}"
                );
                invalid_caught += 1
            }
            (_, Ok(s)) if !s.warnings.is_empty() => invalid_caught += 1,
            (_, Ok(_)) => {
                let codes: Vec<&str> = report["issues"]["messages"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .filter(|m| m["severity"] == 0)
                    .map(|m| m["code"].as_str().unwrap())
                    .collect();
                failures.push(format!(
                    "invalid file imported silently: {} ({codes:?})",
                    f.display()
                ))
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} problems:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(
        valid_ok > 100 && invalid_caught > 200,
        "{valid_ok} valid, {invalid_caught} invalid"
    );
}

#[test]
fn khronos_samples_import() {
    let mut files = Vec::new();
    scene_files(&data_dir().join("khronos"), &mut files);
    assert!(
        files.len() >= 27,
        "expected the sample models, found {}",
        files.len()
    );
    let mut imported = 0;
    for f in &files {
        let (result, _) = import_timed(f);
        let level = result.unwrap_or_else(|e| panic!("{e}"));
        imported += 1;
        let layout = atlas::layout(&level);
        layout
            .validate(
                level.settings.layout.page_size,
                level.settings.layout.padding,
            )
            .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
    assert!(imported >= 40, "{imported} sample files imported");
}
