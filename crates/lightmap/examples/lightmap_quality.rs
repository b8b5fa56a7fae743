//! Reconstruction error against run time of the lightmap representations, on synthetic and baked
//! pages.
//!
//! Pages: a sun-lit scene with a shadow edge and an interior of broad lobes (synthetic SH, each
//! without and with Monte Carlo-like noise), then the Cornell box and the sun-lit courtyard of
//! `fixtures`, baked by `bake::bake_page` at [`BAKED_SPP`] samples per texel (the input) and
//! at [`REFERENCE_SPP`] with another seed (the clean SH), with the skies and bounce settings of
//! `bake`'s quality example. For each page and each representation, prints:
//! - the page's relative RMS irradiance error over the hemisphere of normals of every valid
//!   texel, against the clean SH (what a converged bake gives) and against the input SH (the
//!   noisy one the stage sees), as in `sh::metrics` (equal-area grid, res 16) but summed over the
//!   page;
//! - the mean angle between the texel's direction and the clean SH's dominant direction;
//! - valid texels per second of `lightmap::project` (best of 3, release, all rayon threads).
//!
//! Baked pages also have the bake's E_N (the `irradiance` layer): their tables add the fit
//! anchored at the input's E_N (`[project] anchor = "normal"`, the default of the kiln
//! pipeline, timed with the statistics it computes), and a second table gives the relative RMS,
//! over the valid texels, of the irradiance at each texel's own normal against the clean bake's
//! E_N: of the input SH's L2 irradiance, of the input E_N and of the final pair, unanchored and
//! anchored (issue 12).
//!
//! Run: `cargo run --release -p lightmap --example lightmap_quality > crates/lightmap/QUALITY.md`

#[path = "fields/mod.rs"]
mod fields;

use bake::{BakeScene, BakeSettings, Sky, bake_page};
use glam::Vec3;
use lightmap::{Anchor, ProjectSettings, Projected, TexelFrame, project, project_with_irradiance};
use sh::metrics::hemisphere_grid;
use sh::{FitDomain, Fitter, ShRgb};
use std::time::Instant;

const SIDE: u32 = 96;
const GRID: usize = 16;
/// Samples per texel of the baked pages' input SH.
const BAKED_SPP: u32 = 256;
/// Samples per texel of the baked pages' clean (reference) SH.
const REFERENCE_SPP: u32 = 2048;

/// Error sums of one representation over a page.
#[derive(Default)]
struct Sums {
    num_clean: f64,
    den_clean: f64,
    num_input: f64,
    den_input: f64,
    angle: f64,
    angles: u64,
}

impl Sums {
    fn add(
        &mut self,
        clean: &ShRgb,
        input: &ShRgb,
        normal: Vec3,
        model: impl Fn(Vec3) -> [f32; 3],
    ) {
        for n in hemisphere_grid(normal, GRID) {
            let m = model(n);
            let (ec, ei) = (clean.eval_irradiance(n), input.eval_irradiance(n));
            for c in 0..3 {
                self.num_clean += (m[c] as f64 - ec[c] as f64).powi(2);
                self.den_clean += (ec[c] as f64).powi(2);
                self.num_input += (m[c] as f64 - ei[c] as f64).powi(2);
                self.den_input += (ei[c] as f64).powi(2);
            }
        }
    }

    fn row(&self, name: &str, texels_per_s: Option<f64>) -> String {
        let angle = if self.angles > 0 {
            format!("{:.2}", self.angle / self.angles as f64)
        } else {
            "-".into()
        };
        let speed = texels_per_s.map_or("-".into(), |v| format!("{:.2}", v / 1e6));
        format!(
            "| {name} | {:.4} | {:.4} | {angle} | {speed} |",
            (self.num_clean / self.den_clean).sqrt(),
            (self.num_input / self.den_input).sqrt(),
        )
    }
}

fn timed(sh: &[f32], frame: &TexelFrame, s: &ProjectSettings) -> (Projected, f64) {
    timed_with(sh, None, frame, s)
}

fn timed_with(
    sh: &[f32],
    irradiance: Option<&[f32]>,
    frame: &TexelFrame,
    s: &ProjectSettings,
) -> (Projected, f64) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..3 {
        let t = Instant::now();
        let p = match irradiance {
            Some(e) => project_with_irradiance(sh, Some(e), frame, s),
            None => project(sh, frame, s),
        }
        .expect("valid page");
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(p);
    }
    let valid = frame.valid.iter().filter(|&&v| v).count();
    (out.expect("ran"), valid as f64 / best)
}

/// The bake's E_N of a baked page: the input's (the anchor) and the clean bake's (the reference).
struct BakedIrradiance {
    input: Vec<f32>,
    clean: Vec<f32>,
}

fn table(name: &str, field: &fields::Field, irradiance: Option<&BakedIrradiance>) {
    let frame = &field.frame;
    let n = frame.texels();
    // Errors and angles are summed over valid texels only (all of a synthetic page).
    let valid: Vec<usize> = (0..n).filter(|&t| frame.valid[t]).collect();
    let clean: Vec<ShRgb> = (0..n).map(|t| fields::texel_sh(&field.clean, t)).collect();
    let input: Vec<ShRgb> = (0..n).map(|t| fields::texel_sh(&field.noisy, t)).collect();
    let clean_dir: Vec<Vec3> = (0..n)
        .map(|t| sh::dominant_direction(&clean[t], frame.normals[t]))
        .collect();
    println!("\n## {name}\n");
    println!(
        "| representation | rel. RMS vs clean SH | rel. RMS vs input SH | mean angle to clean L (deg) | Mtexels/s |"
    );
    println!("|---|---|---|---|---|");

    // Ambient only: the hemisphere mean of the input irradiance (the fit's ambient-only face).
    let fitter = Fitter::new();
    let mut s = Sums::default();
    for &t in &valid {
        let m = fitter.moments(frame.normals[t], frame.normals[t], FitDomain::Hemisphere);
        let e = input[t].convolve_irradiance();
        let a: [f32; 3] = std::array::from_fn(|c| {
            let r0: f64 = (0..9).map(|k| e.coeffs[k][c] as f64 * m.b0[k]).sum();
            (r0 / m.m0).max(0.0) as f32
        });
        s.add(&clean[t], &input[t], frame.normals[t], |_| a);
    }
    println!("{}", s.row("ambient only (hemisphere mean)", None));

    // L1 SH: the input truncated to L0 + L1 (4 coefficients x RGB).
    let mut s = Sums::default();
    for &t in &valid {
        let mut l1 = input[t];
        for k in 4..9 {
            l1.coeffs[k] = [0.0; 3];
        }
        s.add(&clean[t], &input[t], frame.normals[t], |v| {
            l1.eval_irradiance(v)
        });
    }
    println!("{}", s.row("L1 SH (12 floats)", None));

    for (label, radius, refine) in [
        ("ambient + directional, unfiltered", 0.0, false),
        ("ambient + directional, unfiltered, refined", 0.0, true),
        ("ambient + directional, filtered r = 1", 1.0, false),
        (
            "ambient + directional, filtered r = 2 (default)",
            2.0,
            false,
        ),
        ("ambient + directional, filtered r = 4", 4.0, false),
        ("ambient + directional, filtered r = 2, refined", 2.0, true),
    ] {
        let settings = ProjectSettings {
            domain: FitDomain::Hemisphere,
            filter_radius: radius,
            refine_direction: refine,
            ..ProjectSettings::default_settings()
        };
        let (out, speed) = timed(&field.noisy, frame, &settings);
        let mut s = Sums::default();
        for &t in &valid {
            let texel = out.texel(t).expect("in page");
            s.add(&clean[t], &input[t], frame.normals[t], |v| texel.eval(v));
            s.angle += texel.direction.angle_between(clean_dir[t]).to_degrees() as f64;
            s.angles += 1;
        }
        println!("{}", s.row(label, Some(speed)));
    }
    let Some(e_n) = irradiance else {
        return;
    };
    let anchored = ProjectSettings::default_settings();
    let unanchored = ProjectSettings {
        anchor: Anchor::None,
        ..anchored
    };
    let (out, speed) = timed_with(&field.noisy, Some(&e_n.input), frame, &anchored);
    let mut s = Sums::default();
    for &t in &valid {
        let texel = out.texel(t).expect("in page");
        s.add(&clean[t], &input[t], frame.normals[t], |v| texel.eval(v));
        s.angle += texel.direction.angle_between(clean_dir[t]).to_degrees() as f64;
        s.angles += 1;
    }
    println!(
        "{}",
        s.row(
            "ambient + directional, filtered r = 2, anchored at E_N (kiln's default)",
            Some(speed)
        )
    );

    // At each texel's own normal, against the clean bake's E_N.
    let before = project_with_irradiance(&field.noisy, Some(&e_n.input), frame, &unanchored)
        .expect("valid page");
    let at_normal = |value: &dyn Fn(usize) -> [f32; 3]| {
        let (mut num, mut den) = (0.0f64, 0.0f64);
        for &t in &valid {
            for (v, &r) in value(t).iter().zip(&e_n.clean[3 * t..3 * t + 3]) {
                num += (*v as f64 - r as f64).powi(2);
                den += r as f64 * r as f64;
            }
        }
        (num / den).sqrt()
    };
    let input_e = |t: usize| [0, 1, 2].map(|c| e_n.input[3 * t + c]);
    println!();
    println!("| at each texel's normal | rel. RMS vs clean E_N |");
    println!("|---|---|");
    for (label, err) in [
        (
            "L2 SH irradiance (input)",
            at_normal(&|t| input[t].eval_irradiance(frame.normals[t])),
        ),
        ("E_N (input, the irradiance layer)", at_normal(&input_e)),
        (
            "ambient + directional, filtered r = 2, anchor = \"none\"",
            at_normal(&|t| before.texel(t).expect("in page").eval(frame.normals[t])),
        ),
        (
            "ambient + directional, filtered r = 2, anchor = \"normal\"",
            at_normal(&|t| out.texel(t).expect("in page").eval(frame.normals[t])),
        ),
    ] {
        println!("| {label} | {err:.4} |");
    }
    if let Some(a) = out.stats.anchor {
        println!();
        println!(
            "Stats (against the input): error at the normal mean {:.4} / max {:.4} before, \
             {:.1e} / {:.1e} after; hemisphere error {:.4} before, {:.4} after; {} texels measured, \
             {} anchors rejected.",
            a.before.normal_mean,
            a.before.normal_max,
            a.after.normal_mean,
            a.after.normal_max,
            a.before.hemisphere,
            a.after.hemisphere,
            a.measured_texels,
            a.rejected_negative + a.rejected_non_finite
        );
    }
}

/// A page of a `fixtures` level baked twice: at [`BAKED_SPP`] (the input, seed 1) and at
/// [`REFERENCE_SPP`] (the clean SH, seed 1000); valid = valid in both bakes. Also returns the
/// page's size and the valid texel count for the table's caption.
fn baked(level: &scene::Scene, sky: Sky) -> (fields::Field, BakedIrradiance, String) {
    let layout = atlas::layout(level);
    let raster = texel::rasterize_page(level, &layout, 0);
    let scene = BakeScene::new(level, sky).expect("procedural level bakes");
    let fixed = |spp: u32, seed: u64| BakeSettings {
        bounces: 3,
        russian_roulette_after: 2,
        stop_black_texels: false,
        denoise: bake::DenoiseSettings::OFF,
        seed,
        error_target: 0.0,
        min_samples: spp,
        max_samples: spp,
    };
    let input = bake_page(&scene, &raster, 0, &fixed(BAKED_SPP, 1), &|_, _| {});
    let clean = bake_page(&scene, &raster, 0, &fixed(REFERENCE_SPP, 1000), &|_, _| {});
    let valid: Vec<bool> = input
        .valid
        .iter()
        .zip(&clean.valid)
        .map(|(a, b)| *a && *b)
        .collect();
    let frame = TexelFrame::from_raster(&raster, &valid);
    let caption = format!(
        "page {}x{}, {} valid texels, input {BAKED_SPP} spp, clean {REFERENCE_SPP} spp",
        frame.width,
        frame.height,
        frame.valid.iter().filter(|&&v| v).count()
    );
    let irradiance = BakedIrradiance {
        input: input.irradiance,
        clean: clean.irradiance,
    };
    let field = fields::Field {
        frame,
        noisy: input.sh,
        clean: clean.sh,
    };
    (field, irradiance, caption)
}

fn main() {
    println!("# lightmap: reconstruction error and speed");
    println!();
    println!(
        "Generated by `cargo run --release -p lightmap --example lightmap_quality > crates/lightmap/QUALITY.md`"
    );
    println!(
        "(pages of {SIDE}x{SIDE} texels, hemisphere grid res {GRID}, {} rayon threads).",
        rayon::current_num_threads()
    );
    println!();
    println!("Errors are relative RMS of the irradiance over each texel's hemisphere of normals,");
    println!(
        "summed over the page; \"clean\" is the noise-free SH, \"input\" the SH given to the stage."
    );
    println!(
        "Noise: every L1 and L2 coefficient gets uniform noise of the given fraction of |L0|."
    );
    println!(
        "Baked pages: page 0 of each level, 3 bounces, Russian roulette after 2; \"input\" is a"
    );
    println!(
        "{BAKED_SPP} spp bake, \"clean\" a {REFERENCE_SPP} spp bake with another seed (itself noisy: see"
    );
    println!(
        "crates/bake/QUALITY.md); texels invalid in either bake (inside geometry) are skipped."
    );
    println!(
        "Speeds (valid texels per second) are wall-clock on a machine shared with other builds:"
    );
    println!(
        "compare rows within a table loosely (runs differ by tens of percent); refinement costs"
    );
    println!("about 48 fits per texel.");
    println!();
    println!(
        "Baked pages also have the bake's E_N (the irradiance layer): their tables add the fit"
    );
    println!(
        "anchored at the input's E_N (kiln's default; its speed includes the before/after stats),"
    );
    println!(
        "and a second table gives the relative RMS at each texel's own normal against the clean"
    );
    println!("bake's E_N (issue 12).");
    for noise in [0.0, 0.3] {
        table(
            &format!("Sun and sky with a shadow edge, noise {noise}"),
            &fields::sun_scene(SIDE, SIDE, noise, 11),
            None,
        );
        table(
            &format!("Interior, broad lobes, noise {noise}"),
            &fields::interior(SIDE, SIDE, noise, 12),
            None,
        );
    }
    // The scenes and skies of `bake`'s quality example (crates/bake/QUALITY.md).
    let cornell = fixtures::import(&fixtures::cornell_box(16)).expect("imports");
    let courtyard = fixtures::import(&fixtures::courtyard(4, 32)).expect("imports");
    for (name, level, sky) in [
        (
            "Baked Cornell box (5 walls 16^2, 2 boxes, emissive patch, no sky)",
            cornell,
            Sky::Constant([0.0; 3]),
        ),
        (
            "Baked courtyard (ground 32^2, 16 boxes at 16^2, sun + constant sky 0.25 0.3 0.4)",
            courtyard,
            Sky::Constant([0.25, 0.3, 0.4]),
        ),
    ] {
        let (field, irradiance, caption) = baked(&level, sky);
        table(&format!("{name}; {caption}"), &field, Some(&irradiance));
    }
}
