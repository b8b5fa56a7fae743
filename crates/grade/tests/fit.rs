//! The fit against known grades: recovery, identity, partial coverage, and the comparison with
//! straight extraction (issue 19).

mod common;

use common::{known_lut, max_entry_error, screenshot};
use grade::{FitSettings, Lut, Pairs, Storage, code_error, extract, fit};

fn fit_pair(
    source: &grade::Rgb8Image,
    target: &grade::Rgb8Image,
    settings: &FitSettings,
) -> grade::Fit {
    let mut pairs = Pairs::new();
    pairs.add_pair(source, target).unwrap();
    fit(&pairs, settings).unwrap()
}

/// Issue 19: a target made through the runtime model from a known LUT (gamma 0.8 and a 20 degree
/// hue rotation, unquantized entries) at 33 and 17 points, output rounded to 8 bits. The fit's
/// continuous solution recovers every entry a pixel reaches to within 0.75 of a code (measured
/// 0.64 at 33, noise of the target's rounding); stored in RGBA8 and polished, the LUT reproduces
/// the target to within one code on all pixels but a few millionths (none at 33; measured mean
/// 0.096 codes at 33 and 0.11 at 17), while straight extraction from the graded strip, stored in
/// the same RGBA8, is off by 0.21 and 0.23 codes on average: the extraction must be at least 1.5
/// times worse. The polished entries move up to a code from their rounding, so they are up
/// to 1.5 codes further from the known LUT: the polish trades entry fidelity for output fidelity.
#[test]
fn issue_19_fit_recovers_a_known_lut_and_beats_extraction() {
    for n in [33usize, 17] {
        let known = known_lut(n);
        let source = screenshot(n, 64, 255);
        let target = source.graded(&known);
        let settings = FitSettings::new(n, Storage::Rgba8);
        let fitted = fit_pair(&source, &target, &settings);
        let mass = &fitted.mass;
        let reached = |i: usize| mass[i] >= 1.0;
        let continuous_err = max_entry_error(&fitted.continuous, &known, reached);
        let polished_err = max_entry_error(&fitted.lut, &known, reached);
        let fit_err = code_error(&fitted.lut, &source, &target);
        let extracted = extract(&target, n, 0, 0).unwrap().quantized(Storage::Rgba8);
        let ext_err = code_error(&extracted, &source, &target);
        eprintln!(
            "N={n}: continuous entries within {continuous_err:.3} codes, stored {polished_err:.3}; \
             fit {fit_err:?}; extraction {ext_err:?}; {:?}",
            fitted.stats
        );
        assert!(
            continuous_err <= 0.75,
            "N={n}: entry off by {continuous_err} codes"
        );
        assert!(
            polished_err <= continuous_err + 1.5,
            "N={n}: stored entry off by {polished_err} codes"
        );
        assert!(
            fit_err.off_by_more_than_one < 1e-4 && fit_err.max_codes <= 2,
            "N={n}: fit off by more than one code: {fit_err:?}"
        );
        assert!(
            ext_err.mean_codes > 1.5 * fit_err.mean_codes,
            "N={n}: extraction {ext_err:?} is not measurably worse than the fit {fit_err:?}"
        );
        assert!(fitted.stats.objective_polished <= fitted.stats.objective_rounded);
    }
}

/// Issue 19: an identity grade (target = source) gives the identity LUT exactly where the
/// identity is representable (N = 16: lattice codes are multiples of 17, RGBA8 holds them), and
/// at N = 33 in every storage the fitted LUT reproduces every pixel exactly (the continuous
/// solution is the identity to 1e-6; the quantized entries are the identity's nearest codes or a
/// polish step from them that changes no output).
#[test]
fn issue_19_identity_grade_gives_the_identity() {
    let source = screenshot(16, 32, 255);
    let fitted = fit_pair(&source, &source, &FitSettings::new(16, Storage::Rgba8));
    assert_eq!(fitted.lut, Lut::identity(16).unwrap());
    for storage in Storage::ALL {
        let source = screenshot(33, 40, 255);
        let fitted = fit_pair(&source, &source, &FitSettings::new(33, storage));
        let id = Lut::identity(33).unwrap();
        let cont = max_entry_error(&fitted.continuous, &id, |_| true) / 255.0;
        assert!(
            cont < 1e-6,
            "{storage:?}: continuous off identity by {cont}"
        );
        let err = code_error(&fitted.lut, &source, &source);
        assert_eq!(err.exact, 1.0, "{storage:?}: {err:?}");
    }
}

/// Issue 19: pixels that reach only the darker half of the cube (every channel <= 127). The
/// unreached entries stay finite, within [-0.5, 1.5] and smooth (second differences along each
/// axis below 0.05, where the grade's own are below 0.02), and the error on the pixels is the
/// same, to 0.02 codes mean and 1 code max, for every smoothness from 0 to 0.01 (the default);
/// at S = 10 it is measurably worse.
#[test]
fn issue_19_partial_coverage_stays_smooth() {
    let n = 17;
    let known = known_lut(n);
    let source = screenshot(n, 64, 127);
    // The strip reaches the whole cube: crop it away.
    let rows = source.height() - n as u32;
    let source =
        grade::Rgb8Image::from_fn(source.width(), rows, |x, y| source.pixel(x, y + n as u32));
    let target = source.graded(&known);
    let mut errors = Vec::new();
    for s in [0.0, 1e-4, 1e-3, 1e-2, 10.0] {
        let mut settings = FitSettings::new(n, Storage::Rgba8);
        settings.smoothness = s;
        let fitted = fit_pair(&source, &target, &settings);
        let err = code_error(&fitted.lut, &source, &target);
        eprintln!("S={s}: {err:?}");
        if s > 0.0 && s <= 1e-2 {
            let reach = &fitted.reach;
            let lut = &fitted.continuous;
            assert!(
                lut.entries()
                    .iter()
                    .all(|e| e.iter().all(|v| v.is_finite() && (-0.5..=1.5).contains(v)))
            );
            let unreached = |i: usize| reach[i] == 0;
            let worst = worst_second_difference(lut, unreached);
            let grade_worst = worst_second_difference(&known, |_| true);
            eprintln!("S={s}: unreached second difference {worst}, the grade's own {grade_worst}");
            assert!(worst < 0.05, "S={s}: second difference {worst}");
        }
        errors.push(err);
    }
    for e in &errors[1..4] {
        assert!(
            (e.mean_codes - errors[0].mean_codes).abs() < 0.02,
            "{errors:?}"
        );
        assert!(e.max_codes <= errors[0].max_codes.max(1), "{errors:?}");
    }
    assert!(
        errors[4].mean_codes > errors[3].mean_codes + 0.05,
        "{errors:?}"
    );
}

/// The same input fitted on 1 and on 3 threads gives the same LUT bit for bit (the channels
/// are polished in parallel, each deterministic alone).
#[test]
fn fit_is_deterministic_across_thread_counts() {
    let n = 9;
    let source = screenshot(n, 24, 255);
    let target = source.graded(&known_lut(n));
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| fit_pair(&source, &target, &FitSettings::new(n, Storage::Rgb10a2)))
    };
    let (a, b) = (on(1), on(3));
    assert_eq!(a.codes, b.codes);
    assert_eq!(a.continuous, b.continuous);
    assert!(
        a.stats.polish_moves > 0,
        "the polish did nothing: {:?}",
        a.stats
    );
}

/// The largest `|L[i-1] - 2 L[i] + L[i+1]|` along any axis and channel over middle entries `i`
/// where `keep` holds.
fn worst_second_difference(lut: &Lut, keep: impl Fn(usize) -> bool) -> f32 {
    let n = lut.size();
    let mut worst = 0.0f32;
    for b in 0..n {
        for g in 0..n {
            for r in 0..n {
                if !keep(r + n * (g + n * b)) {
                    continue;
                }
                for (axis, i) in [(0usize, r), (1, g), (2, b)] {
                    if i == 0 || i == n - 1 {
                        continue;
                    }
                    let at = |k: usize| {
                        let mut p = [r, g, b];
                        p[axis] = k;
                        lut.get(p[0], p[1], p[2])
                    };
                    let (lo, mid, hi) = (at(i - 1), at(i), at(i + 1));
                    for c in 0..3 {
                        worst = worst.max((lo[c] - 2.0 * mid[c] + hi[c]).abs());
                    }
                }
            }
        }
    }
    worst
}
