//! `kiln grade` as a user meets it: write the identity strip, paste it into a screenshot, grade
//! the screenshot (here through a known LUT), then extract and fit (issue 19).

use std::path::Path;
use std::process::Command;

use grade::{Lut, Rgb8Image, lattice_code};

fn kiln() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kiln"))
}

/// A screenshot: the identity strip written by `kiln grade identity` on top, colour ramps below.
fn screenshot(dir: &Path, n: usize) -> Rgb8Image {
    let strip_path = dir.join("strip.png");
    let run = kiln()
        .args(["grade", "identity", "--size", &n.to_string(), "-o"])
        .arg(&strip_path)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let strip = grade::read_png(&strip_path).unwrap();
    assert_eq!(strip, grade::identity_strip(n).unwrap());
    let w = strip.width();
    let mut img = Rgb8Image::from_fn(w, 160, |x, y| {
        let i = (y * w + x) as usize;
        [
            lattice_code(i % 40, 40),
            lattice_code((i / 40) % 40, 40),
            lattice_code((i / 1600) % 40, 40),
        ]
    });
    img.paste(&strip, 0, 0).unwrap();
    img
}

fn known(n: usize) -> Lut {
    let s = (n - 1) as f32;
    Lut::from_fn(n, |r, g, b| {
        let u = [r, g, b].map(|i| i as f32 / s);
        [u[0].powf(0.8), 0.7 * u[1] + 0.3 * u[0], u[2] * u[2]]
    })
    .unwrap()
}

/// `identity`, `extract` and `fit` end to end: the fit writes the `.cube`, strip PNG, DDS, KTX2
/// and a JSON report whose fit error is below the straight extraction's, and `extract` writes
/// the same LUT the library reads from the strip.
#[test]
fn grade_identity_extract_fit() {
    let dir = tempfile::tempdir().unwrap();
    let n = 17;
    let source = screenshot(dir.path(), n);
    let target = source.graded(&known(n));
    let (sp, tp) = (dir.path().join("shot.png"), dir.path().join("graded.png"));
    grade::write_png(&sp, &source).unwrap();
    grade::write_png(&tp, &target).unwrap();

    let cube = dir.path().join("extracted.cube");
    let run = kiln()
        .args(["grade", "extract", "--size", "17", "--strip", "0,0"])
        .arg(&tp)
        .arg("-o")
        .arg(&cube)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let parsed = grade::parse_cube(&std::fs::read_to_string(&cube).unwrap()).unwrap();
    assert_eq!(parsed, grade::extract(&target, n, 0, 0).unwrap());

    let out = dir.path().join("out").join("fit.cube");
    std::fs::create_dir_all(out.parent().unwrap()).unwrap();
    let cache = dir.path().join("cache");
    let fit_args = |out: &Path| {
        let mut c = kiln();
        c.args([
            "grade",
            "fit",
            "--size",
            "17",
            "--strip",
            "0,0",
            "--storage",
            "rgba8",
        ])
        .args(["--json", "--cache"])
        .arg(&cache)
        .arg("--source")
        .arg(&sp)
        .arg("--target")
        .arg(&tp)
        .arg("--pair")
        .arg(&sp)
        .arg(&tp)
        .arg("-o")
        .arg(out);
        c
    };
    let run = fit_args(&out).output().unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let on_disk: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.with_extension("json")).unwrap()).unwrap();
    assert_eq!(report, on_disk);
    assert_eq!(report["pairs"].as_array().unwrap().len(), 2);
    assert_eq!(
        report["stats"]["pixels"],
        2 * u64::from(source.width() * source.height())
    );
    let fit = report["pairs"][0]["fit"]["mean_codes"].as_f64().unwrap();
    let ext = report["pairs"][0]["extraction"]["mean_codes"]
        .as_f64()
        .unwrap();
    assert!(fit < ext, "fit {fit} is not better than extraction {ext}");
    let fit_de = report["pairs"][0]["fit"]["mean_de2000"].as_f64().unwrap();
    let ext_de = report["pairs"][0]["extraction"]["mean_de2000"]
        .as_f64()
        .unwrap();
    assert!(
        fit_de < ext_de,
        "CIEDE2000: fit {fit_de}, extraction {ext_de}"
    );
    for ext in ["cube", "png", "dds", "ktx2"] {
        assert!(out.with_extension(ext).is_file(), "{ext} not written");
    }
    let lut = grade::parse_cube(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(grade::code_error(&lut, &source, &target).mean_codes, fit);
    // No temporary files left beside the outputs.
    let names: Vec<String> = std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    assert_eq!(report["cache_hit"], false);

    // The fit is a cached job: the same pixels and settings are a cache hit with the same
    // bytes, even from a re-encoded PNG; another smoothness is a new key.
    grade::write_png(&sp, &source).unwrap();
    let again = dir.path().join("again.cube");
    let run = fit_args(&again).output().unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let second: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(second["cache_hit"], true);
    assert_eq!(second["key"], report["key"]);
    for ext in ["cube", "png", "dds", "ktx2"] {
        assert_eq!(
            std::fs::read(again.with_extension(ext)).unwrap(),
            std::fs::read(out.with_extension(ext)).unwrap(),
            "{ext}"
        );
    }
    let run = fit_args(&again)
        .args(["--smoothness", "0.01"])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let third: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(third["cache_hit"], false);
    assert_ne!(third["key"], report["key"]);
}

/// Bad input exits with status 1 and a message naming the file and the problem.
#[test]
fn grade_bad_input_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let small = dir.path().join("small.png");
    let big = dir.path().join("big.png");
    grade::write_png(&small, &Rgb8Image::from_fn(8, 8, |_, _| [1, 2, 3])).unwrap();
    grade::write_png(&big, &Rgb8Image::from_fn(9, 8, |_, _| [1, 2, 3])).unwrap();
    let out = dir.path().join("o.cube");
    // Run in the temporary folder: the default cache (`./.kiln/cache`) must not land in the
    // source tree.
    let fail = |args: &[&std::ffi::OsStr], want: &[&str]| {
        let run = kiln().current_dir(dir.path()).args(args).output().unwrap();
        assert_eq!(run.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&run.stderr);
        for w in want {
            assert!(err.contains(w), "{args:?}: {err:?} lacks {w:?}");
        }
    };
    let os = |s: &str| std::ffi::OsString::from(s);
    fail(
        &[
            os("grade").as_os_str(),
            os("fit").as_os_str(),
            os("--size").as_os_str(),
            os("9").as_os_str(),
            os("--source").as_os_str(),
            small.as_os_str(),
            os("--target").as_os_str(),
            big.as_os_str(),
            os("-o").as_os_str(),
            out.as_os_str(),
        ],
        &["small.png", "big.png", "8x8", "9x8"],
    );
    fail(
        &[
            os("grade").as_os_str(),
            os("extract").as_os_str(),
            os("--size").as_os_str(),
            os("17").as_os_str(),
            small.as_os_str(),
            os("-o").as_os_str(),
            out.as_os_str(),
        ],
        &["small.png", "does not fit"],
    );
    fail(
        &[
            os("grade").as_os_str(),
            os("fit").as_os_str(),
            os("--size").as_os_str(),
            os("99").as_os_str(),
            os("--source").as_os_str(),
            small.as_os_str(),
            os("--target").as_os_str(),
            small.as_os_str(),
            os("-o").as_os_str(),
            out.as_os_str(),
        ],
        &["--size 99"],
    );
    let missing = dir.path().join("missing.png");
    fail(
        &[
            os("grade").as_os_str(),
            os("fit").as_os_str(),
            os("--source").as_os_str(),
            missing.as_os_str(),
            os("--target").as_os_str(),
            small.as_os_str(),
            os("-o").as_os_str(),
            out.as_os_str(),
        ],
        &["missing.png"],
    );
    assert!(!out.exists());
}
