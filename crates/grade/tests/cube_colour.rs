//! The `.cube` file checked by an independent reader: the `colour-science` Python package
//! (`colour.read_LUT`, trilinear `LUT3D.apply`), installed by this test from PyPI into a
//! virtual environment under Cargo's `CARGO_TARGET_TMPDIR` (once; later runs reuse it). Skipped,
//! loudly, only when `python3` is absent; a failing install fails the test.

use std::path::{Path, PathBuf};
use std::process::Command;

use grade::{FitSettings, Pairs, Rgb8Image, Storage, fit, write_cube};

/// Pinned for reproducibility (newest on PyPI in December 2026 that installs here in 10 s).
const COLOUR_SCIENCE: &str = "colour-science==0.4.7";

fn venv_python() -> Option<PathBuf> {
    if Command::new("python3").arg("--version").output().is_err() {
        eprintln!(
            "\n*** SKIPPED cube_parses_in_colour_science: python3 is not on PATH, so the \
             independent .cube reader cannot run. Install python3 to run this check. ***\n"
        );
        return None;
    }
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("grade-colour-venv");
    let python = venv.join("bin/python");
    let marker = venv.join(format!("{COLOUR_SCIENCE}.ok"));
    if !marker.exists() {
        let status = Command::new("python3")
            .args(["-m", "venv"])
            .arg(&venv)
            .status()
            .expect("python3 -m venv");
        assert!(
            status.success(),
            "python3 -m venv {} failed",
            venv.display()
        );
        let status = Command::new(&python)
            .args(["-m", "pip", "install", "--quiet", COLOUR_SCIENCE])
            .status()
            .expect("pip install");
        assert!(
            status.success(),
            "pip install {COLOUR_SCIENCE} failed (network?)"
        );
        std::fs::write(&marker, b"").unwrap();
    }
    Some(python)
}

const SCRIPT: &str = r#"
import sys, warnings
warnings.filterwarnings("ignore")
import numpy as np
import colour
cube, points, out = sys.argv[1:4]
lut = colour.read_LUT(cube)
assert isinstance(lut, colour.LUT3D), type(lut)
x = np.loadtxt(points).reshape(-1, 3)
y = lut.apply(x, interpolator=colour.algebra.table_interpolation_trilinear)
with open(out, "w") as f:
    f.write("%d %r %r\n" % (lut.size, lut.domain.min(), lut.domain.max()))
    f.write(" ".join(repr(float(v)) for v in lut.table[3, 1, 4]) + "\n")
    for row in y:
        f.write(" ".join(repr(float(v)) for v in row) + "\n")
"#;

/// A fitted LUT (N = 9, RGBA16F: values that are not multiples of 1/255) written as `.cube`
/// reads back in colour-science with size 9, domain [0, 1], entry (r, g, b) = (3, 1, 4) where
/// Kiln has it (red fastest), and applies trilinearly to Kiln's runtime-model lookup
/// ([`grade::Lut::sample`]) within 2e-6 at 600 points, lattice corners and cell faces included.
#[test]
fn cube_parses_in_colour_science() {
    let Some(python) = venv_python() else { return };
    let source = Rgb8Image::from_fn(64, 64, |x, y| {
        [(x * 4) as u8, (y * 4) as u8, ((x * 7 + y * 3) % 256) as u8]
    });
    let target = Rgb8Image::from_fn(64, 64, |x, y| {
        let s = source.pixel(x, y).map(|c| f32::from(c) / 255.0);
        [s[0].powf(0.7), 0.8 * s[1] + 0.2 * s[2], 1.0 - s[2] * s[0]]
            .map(|v| (v * 255.0).round() as u8)
    });
    let mut pairs = Pairs::new();
    pairs.add_pair(&source, &target).unwrap();
    let lut = fit(&pairs, &FitSettings::new(9, Storage::Rgba16f))
        .unwrap()
        .lut;

    let dir = tempfile::tempdir().unwrap();
    let cube = dir.path().join("fit.cube");
    write_cube(&cube, &lut, &["test".into()]).unwrap();
    let mut points = Vec::new();
    for i in 0..600u32 {
        let p = match i {
            0 => [0.0, 0.0, 0.0],
            1 => [1.0, 1.0, 1.0],
            2 => [0.5, 0.25, 0.75], // on lattice planes of N = 9
            _ => [
                (i * 37 % 101) as f32 / 100.0,
                (i * 53 % 97) as f32 / 96.0,
                (i * 17 % 89) as f32 / 88.0,
            ],
        };
        points.push(p);
    }
    let pts = dir.path().join("points.txt");
    std::fs::write(
        &pts,
        points
            .iter()
            .map(|p| format!("{:?} {:?} {:?}\n", p[0], p[1], p[2]))
            .collect::<String>(),
    )
    .unwrap();
    let out = dir.path().join("out.txt");
    let script = dir.path().join("apply.py");
    std::fs::write(&script, SCRIPT).unwrap();
    let run = Command::new(&python)
        .arg(&script)
        .arg(&cube)
        .arg(&pts)
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "colour-science failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "9 0.0 1.0");
    let parse =
        |l: &str| -> Vec<f64> { l.split_whitespace().map(|v| v.parse().unwrap()).collect() };
    let entry = parse(lines.next().unwrap());
    let ours = lut.get(3, 1, 4);
    for c in 0..3 {
        assert_eq!(entry[c] as f32, ours[c], "entry (3, 1, 4) channel {c}");
    }
    let mut worst = 0.0f64;
    for (p, line) in points.iter().zip(lines) {
        let theirs = parse(line);
        let ours = lut.sample(*p);
        for c in 0..3 {
            worst = worst.max((theirs[c] - f64::from(ours[c])).abs());
        }
    }
    eprintln!("colour-science against Kiln's runtime model: worst difference {worst:e}");
    assert!(worst < 2e-6, "colour-science and Kiln differ by {worst}");
}
