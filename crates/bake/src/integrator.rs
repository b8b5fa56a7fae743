//! The integrator: per covered texel, incoming radiance over the hemisphere of its normal,
//! projected on real L2 SH (RGB, 27 coefficients).
//!
//! # The estimator
//!
//! For texel normal `n` the stored coefficients are
//!
//! ```text
//! c_k = integral over {w : w . n > 0} of L_in(w) Y_k(w) dw          (k = 0..9, per channel)
//!     ~ 1/N sum_i [ L_in(w_i) Y_k(w_i) / p(w_i)  +  sum_lights L_j Y_k(l_ij) ]
//! ```
//!
//! with `w_i` from the defensive mixture of cosine and uniform directions
//! (`p = (1 - a) / 2 pi + a cos / pi`, `a` = [`GATHER_COSINE_WEIGHT`]; see [`crate::sampling`]
//! for why neither alone), started at a point `x_i` uniform over the central half of the
//! texel (see "The texel's footprint"), and `l_ij` the direction sampled on light `j`
//! (next-event estimation). Light sources are split so nothing is counted twice:
//!
//! | source                | at the texel (its own SH)                | at bounce vertices              |
//! |-----------------------|------------------------------------------|---------------------------------|
//! | directional, punctual | NEE only, if the light is `baked`        | NEE, every light                |
//! | sky                   | gather + NEE of a map, MIS               | gather + NEE of a map, MIS      |
//! | emissive triangles    | gather + NEE by power, MIS               | gather + NEE by power, MIS      |
//!
//! A directional light of illuminance `E` (lux) seen through a disc of solid angle `Omega`
//! has radiance `E / Omega`; sampling the disc uniformly (`p = 1 / Omega`) gives the estimate
//! `E Y_k(l)`: the light's projection. A point light of intensity `I` (candela) at distance `d`
//! deposits `I / d^2 Y_k(l)` times the `KHR_lights_punctual` spot and range factors:
//!
//! ```text
//! range window = clamp(1 - (d / range)^4, 0, 1)
//! spot         = clamp((cos_angle - cos_outer) / max(cos_inner - cos_outer, 1e-3), 0, 1)^2
//! ```
//!
//! At the texel, an emitter or sky sample is deposited along its own direction with weight
//! `w_light / p_light`, and a gather ray that finds the same emitter or sky with
//! `w_gather / p_gather` (power heuristic, `p_gather` the mixture's density along that
//! direction): small bright emitters reach the SH through NEE, large ones through the gather,
//! each counted once. (Emissive triangles count as emitters whatever their lights' modes: they
//! are geometry, not lights.) A constant
//! sky is gathered only (the mixture is already close to its ideal importance function). A
//! `baked` punctual light adds its direct part; an `indirect` light is left out of the
//! texel's direct term but still lights every bounce vertex.
//!
//! Bounces are Lambertian with the material's albedo (base colour factor times texture at the
//! hit's material UV, bilinear). At each vertex: NEE of every light, one emissive-triangle
//! sample chosen by power, one sky sample where the sky is a map; then a cosine-sampled
//! continuation. Emission or sky found by that continuation is weighted by the power heuristic
//! against the NEE density of the same point, so each path's light is counted once. Russian
//! roulette after `russian_roulette_after` bounces continues with probability
//! `max(0.05, min(1, max_rgb(throughput)))`. Without alpha-masked materials every hit is
//! accepted without looking up the hit triangle's material.
//!
//! # Irradiance at the normal (E_N)
//!
//! Beside the SH, every texel accumulates the irradiance at the normal from the same samples,
//! with the exact cosine instead of its L2 band limit: the mean over the texel's area of the
//! irradiance at each point's own shading normal `n(x)`,
//!
//! ```text
//! E_N = 1/|A| integral over A of integral over {w : w . n(x) > 0} of L_in(x, w) (n(x) . w) dw dx
//!     ~ 1/S sum_{i<S} [ L_in(w_i) (n_i . w_i) / p(w_i)  +  sum_lights L_j max(n_i . l_ij, 0) ]
//! ```
//!
//! (`n_i`: the shading normal at sample `i`'s start point, about which `w_i` is drawn, as for
//! `c_k`; `S`: the texel's sample count.) On a flat texel that is the irradiance at its normal
//! `N` (the weighted mean shading normal of its sample points, where the SH and the pair are
//! evaluated); where the shading normal turns across the texel (smooth normals on coarse
//! geometry) it is what Cycles bakes there, and what a surface shaded with `n(x)` receives,
//! while the SH evaluated at `N` loses the slivers of `N`'s hemisphere that lie under the
//! points' own horizons (up to 3% in the white furnace of a 12-segment sphere).
//!
//! Every deposit `v` that the SH gets as `v Y_k(w)` adds `v max(n_i . w, 0)` here: the gather
//! term `v = L_in w_gather / p_gather`, the emitter and sky NEE terms `v = L w_light / p_light`
//! (the same power-heuristic weights), and each baked light's `v = E` or `I / d^2` times the
//! falloffs, so a sun of illuminance `E` through a disc deposits `E max(n_i . l, 0)` at a
//! uniform point `l` of the disc: the disc's exact mean cosine. The gather term is
//! `mean(L_in(w_i) (n_i . w_i) / p(w_i))`; were the gather cosine-sampled, the cosine would
//! cancel (`pi mean(L_in(w_i))`), and the mixture's half-cosine gets most of that (the SH's
//! need for bounded weights, see [`crate::sampling`], keeps the uniform half). Both estimators
//! see the same hemisphere (the one above each sample point's shading normal) and the same
//! samples, so on a flat texel `E_N` is the unbiased, not band-limited twin of the SH's
//! irradiance at `N`: the two agree where the lighting is smooth (a uniform sky: both `pi L`,
//! the SH's L2 truncation is 0.1% there) and differ where it is not. A delta light at angle
//! `theta` from `N` has L2 irradiance `pi/4 Y_0^2 + 2pi/3 Y_1(l).Y_1(N) + pi/4 Y_2(l).Y_2(N)`
//! = `1/4 + cos(theta)/2 + 5/32 (3 cos^2(theta) - 1)`: 0.461 at 60 degrees, 7.8% under the
//! cosine law's 0.5; `E_N` gets 0.5. Sums are f64, in sample order, per texel.
//!
//! # The dominant baked light (exact in the final pair)
//!
//! A sun's or a small lamp's direct light is what L2 SH carries worst (see above), and the
//! projection can keep it exact if it knows it. So every texel also sums, per `baked`
//! directional or punctual light `j`, the deposits that light made (visible samples only: the
//! shadow ray got through and the direction is above the sample point's surface):
//!
//! ```text
//! s_j = 1/S sum_i v_ij                       (RGB: the light's visible strength)
//! D_j = sum_i lum(v_ij) l_ij,                d_j = D_j / |D_j|   (its mean visible direction)
//! e_j = 1/S sum_i lum(v_ij) max(n_i . l_ij, 0) (its share of E_N's luminance)
//! ```
//!
//! and reports the light with the largest `e_j` (the first on ties) as the texel's `light`
//! ([`LIGHT_FLOATS`]: `s`, then `d`; zero when no baked light reached the texel). `s` is the
//! illuminance on a surface facing the light, scaled by how much of it the texel's samples
//! see: 1/2 of the sun's `E` half-way through a penumbra. The light's part of the SH is then
//! `s Y_k(d)` up to the spread of `l_ij` over the disc and the texel's points (the sun's
//! 0.27 degrees: relative 1e-5), and its part of `E_N` is `s max(N . d, 0)` to the same order;
//! `lightmap::project_with_lights` uses both. Other baked lights stay in the SH only.
//!
//! # The texel's footprint
//!
//! A texel stands for the mean irradiance over the surface about its centre, so its samples
//! start at points spread uniformly over its overlap with the central box of half its side,
//! each with the shading normal interpolated there (`footprint` says how and why that box),
//! not at one centroid: a shadow edge across a texel gives the covered fraction of the light,
//! as Cycles' bake does, instead of the lit or the shadowed value by where the centre falls.
//! The gather's frame is the start point's shading normal.
//!
//! A ray that hits the back face of a single-sided material is absorbed ("back-face hit"); if
//! the back faces take more than half of the hemisphere by solid angle, as a texel's first
//! round of gather rays estimates it (each hit weighted by `1 / (2 pi p)`: the count of a
//! uniform gather), the texel is inside geometry and marked invalid (its value then comes from
//! dilation). Counting the mixture's rays unweighted would take a texel under a table top for
//! one inside it.
//!
//! # After the bake
//!
//! The page of texels is filtered across texels within each chart (`denoise`: each texel
//! mixes with the neighbours whose difference its noise explains, by the variance that
//! adaptive sampling measures), then invalid texels are dilated. A texel that takes a single
//! round (`[bake] samples = 16` or fewer) has no second round to measure it by; its variance
//! is the batch-means variance of its aligned batches of 4 samples instead (each a stratified
//! net of the gather's sequence, as a round is), so that the filter works at those counts too:
//! before, such texels reported no noise and kept it all (at 16 samples Kiln's error against
//! the Cycles references of `CYCLES.md` was 3.2 to 23% with the filter, against 0.4 to 4.5% at
//! 32; with the batches it is 0.7 to 6.6%).
//!
//! # Adaptive sampling
//!
//! Samples come in rounds of [`ROUND`] (an aligned block of the gather's (0, 2)-sequence, so
//! each round is stratified on its own). After round `R` the texel has round means `m_r` of
//! its per-sample `E_N` luminance `x_i` (Rec. 709 of the sample's `E_N` deposits: exact
//! cosine, never negative), their mean `m` and the batch-means variance
//! `s^2 = sum_r (m_r - m)^2 / (R - 1)`, which, unlike the per-sample variance, sees the
//! benefit of the stratified gather directions. It stops once `R ROUND >= min_samples` and
//!
//! ```text
//! sqrt( s^2 / (R q_{R-1}/(R-1)) ) <= error_target * m,      m > 0,
//! ```
//!
//! and never takes more than `max_samples`. `q_k` is the 1% quantile of a chi-square of `k`
//! degrees of freedom (Wilson-Hilferty's approximation, accuracy at `chi2_quantile_ratio`),
//! so the left side is the 99% upper confidence bound of the standard error rather than its
//! point estimate.
//!
//! Why: with a few rounds, `s^2` has few degrees of freedom and is often far below the true
//! variance, above all where light arrives through rare bounce paths (a round of 16 that
//! finds no such path looks like its neighbour): texels stopped whenever their first rounds
//! happened to agree, and those were the texels whose estimate was still low. The bound asks
//! for 32x the agreement after 2 rounds, 6.3x after 4, 1.7x after 16. (A 90% bound, tried
//! first, still let the rare-bounce scene of `tests/adaptive.rs` stop texels too early: 1.4%
//! more error than fixed there.) The decision reads only the texel's own samples (same bytes
//! on any thread count). `E_N` rather than the SH's band-limited irradiance: it is the value
//! the bake promises at the normal, and its samples are never negative.
//!
//! ## Black texels
//!
//! A texel whose mean is 0 has seen no light yet; it cannot tell "black" from "lit by a path
//! not found yet", so by default it takes `max_samples` like fixed sampling. A part enclosed
//! by others (a piston in its cylinder, the inside of a closed box) is black at any sample
//! count, though, and sampling it to `max_samples` only measures that again: with
//! [`BakeSettings::stop_black_texels`] (on in the `preview` and `final` presets, `[bake]
//! stop_black_texels` in the sidecar) a texel all of whose first `min_samples = n` samples are
//! 0 stops there. What that loses is bounded: if a sample finds light with probability `p`,
//! with mean `c` when it does (the texel's value is `p c`), the expected light lost is at most
//!
//! ```text
//! P(n zeros) p c = (1 - p)^n p c  <=  c / (e n)      (its maximum over p is at p = 1 / (n + 1))
//! ```
//!
//! 1.1% of `c` at `preview`'s 32 samples, 0.14% at `final`'s 256 (and with 99% confidence `p`
//! is below `1 - 0.01^(1/n)`: 13% at 32, 1.8% at 256). But it is a bias, and where a whole
//! region is lit only through rare paths it costs more than the samples it saves elsewhere:
//! on the rare-bounce floor of `tests/adaptive.rs` under a black sky, the rule at the `draft`
//! preset (64 samples) gave 10% more error than fixed sampling at the same mean samples (SH
//! 0.1865 against 0.1693), where without it adaptive ties fixed; at `final` (256 samples
//! first) no texel of that floor is black after 256 and the rule changes nothing. So `draft`
//! samples black texels on; `preview` takes the trade beside its other biases (2 bounces:
//! light that needs a third is lost), and so does `final`, where it is small. Measured
//! (`crates/bake/QUALITY.md`, "Black texels"): on the 2CylinderEngine assembly at `preview`
//! 37% of the covered texels stop at 32, the bake's rays fall by 23%, and the texels among
//! them that a bake without the rule finds lit hold 0.09% of the pages' light; at `final` 24%
//! stop at 256, and on the ReciprocatingSaw at `final` the rays fall by 17% for 0.006% of the
//! light. Fixed sampling (`error_target = 0`) never stops early.
//!
//! QUALITY.md ("Adaptive against fixed at equal mean samples") has the curve: on the
//! courtyard adaptive is now 3 to 10% below fixed at equal mean samples, at the default preset
//! 4% below on the Cornell box too; on the Cornell box at loose targets it is level with fixed
//! (within 0.7%) except at `128..512`, target 0.05, where it is 5.7% above (before: 13 to 15%
//! above at three of four budgets): a relative target spends samples on dim texels, which the
//! page's error (absolute, dominated by bright texels) does not reward.
//!
//! References: E. Veach, *Robust Monte Carlo Methods for Light Transport Simulation*, 1997,
//! ch. 9 (MIS); Pharr, Jakob, Humphreys, *PBR* 4th ed., 13.4 (path tracing with NEE);
//! the `KHR_lights_punctual` specification (units, range and spot falloff).

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use glam::Vec3;
use rayon::prelude::*;
use sh::basis::{COEFFS, basis_f64};
use texel::{PageRaster, SamplePoint, UNCOVERED};

use crate::bake_scene::BakeScene;
use crate::denoise::{self, DenoiseSettings};
use crate::footprint::Footprint;
use crate::path::{DIM_FOOTPRINT, DIM_PICK, Tracer};
use crate::rounds::{BATCH, BATCHES, converged, texel_variance};
use crate::sampling::TexelSequence;
use crate::settings::{BakeSettings, ROUND};

/// Floats per texel in [`PageBake::sh`]: 9 coefficients x RGB.
pub const SH_FLOATS: usize = 27;

/// Floats per texel in [`PageBake::irradiance`]: RGB.
pub const IRRADIANCE_FLOATS: usize = 3;

/// Floats per texel in [`PageBake::light`]: the dominant baked light's visible strength (RGB),
/// then its unit direction (x, y, z, towards the light, glTF world space).
pub const LIGHT_FLOATS: usize = 6;

/// One baked page.
#[derive(Debug, Clone, PartialEq)]
pub struct PageBake {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// 27 floats per texel, row-major: coefficient-major then RGB, `c0.R c0.G c0.B c1.R ...`
    /// (the `sh.exr` channel order). Uncovered texels are 0; invalid covered texels hold the
    /// dilated value of their chart's valid neighbours (0 if the chart has none).
    pub sh: Vec<f32>,
    /// 3 floats per texel, row-major, RGB: `E_N`, the irradiance at the texel's normal with the
    /// exact cosine (see the module doc), from the same samples as [`PageBake::sh`].
    /// Uncovered texels are 0; invalid covered texels are dilated like `sh`.
    pub irradiance: Vec<f32>,
    /// [`LIGHT_FLOATS`] floats per texel, row-major: the texel's dominant `baked` directional
    /// or punctual light, its visible strength `s` (RGB) and direction `d` (see "The dominant
    /// baked light" in the module doc); all 0 where no baked light reached the texel, and for
    /// uncovered and invalid texels (not dilated: their light stays in the dilated SH).
    pub light: Vec<f32>,
    /// Per texel: covered and not inside geometry. Dilated texels stay `false`, so the coverage
    /// layer says 0 for them.
    pub valid: Vec<bool>,
    /// Per texel: samples taken (0 where uncovered).
    pub samples: Vec<u32>,
    /// Per texel: the standard error of the `E_N` luminance estimate before the filter across
    /// texels (the square root of [`TexelBake::variance`]; 0 where invalid or uncovered).
    pub std_error: Vec<f32>,
    /// Per texel: [`PageBake::std_error`] over the estimate's own `E_N` luminance (before the
    /// filter), the quantity adaptive sampling stops on; 0 where that luminance is 0.
    pub relative_error: Vec<f32>,
    /// What the bake did.
    pub stats: PageStats,
}

/// Counters of one page's bake. All but `bake_seconds` are deterministic.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PageStats {
    /// Texels with at least one sample point.
    pub covered_texels: u64,
    /// Covered texels found inside geometry (or without a usable sample point).
    pub invalid_texels: u64,
    /// Mean samples per covered texel.
    pub samples_mean: f64,
    /// Most samples any texel took.
    pub samples_max: u32,
    /// Closest-hit and shadow rays.
    pub rays_traced: u64,
    /// Valid texels that the denoise filter mixed with a neighbour ([`crate::DenoiseSettings`]).
    pub denoised_texels: u64,
    /// Wall time of the bake.
    pub bake_seconds: f64,
}

/// One texel's result.
/// One covered texel's bake: what a tile holds per texel ([`crate::tile::TileBake`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TexelBake {
    /// Texel index in the page, `y * width + x`.
    pub texel: u32,
    /// The SH coefficients, coefficient-major then RGB ([`PageBake::sh`]'s order).
    pub sh: [f32; SH_FLOATS],
    /// `E_N`, RGB.
    pub irradiance: [f32; IRRADIANCE_FLOATS],
    /// The dominant baked light ([`PageBake::light`]).
    pub light: [f32; LIGHT_FLOATS],
    /// Covered and not inside geometry.
    pub valid: bool,
    /// Samples taken.
    pub samples: u32,
    /// Rays traced.
    pub rays: u64,
    /// Variance of the `E_N` luminance estimate: the batch-means variance of the round means
    /// over the number of rounds, or of the batches of 4 samples of a texel that took one
    /// round only (`texel_variance`; 0 for an invalid texel). What
    /// [`crate::DenoiseSettings`]' filter weighs neighbours by.
    pub variance: f32,
}

/// One baked light's sums over a texel's samples (see "The dominant baked light").
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct LightSums {
    /// sum_i v_ij, RGB.
    pub strength: [f64; 3],
    /// sum_i lum(v_ij) l_ij.
    pub direction: glam::DVec3,
    /// sum_i lum(v_ij) max(n_i . l_ij, 0).
    pub at_normal: f64,
}

/// The light of `sums` with the largest part of `E_N` (the first on ties) as
/// [`PageBake::light`]'s floats for `n` samples; zeros when none reached the texel.
fn dominant_light(sums: &[LightSums], n: u32) -> [f32; LIGHT_FLOATS] {
    let mut best: Option<&LightSums> = None;
    for l in sums {
        if l.at_normal > best.map_or(0.0, |b| b.at_normal) {
            best = Some(l);
        }
    }
    let Some(l) = best else {
        return [0.0; LIGHT_FLOATS];
    };
    let inv = 1.0 / n.max(1) as f64;
    let s = l.strength.map(|v| (v * inv) as f32);
    match l.direction.try_normalize() {
        Some(d) if s.iter().all(|v| v.is_finite()) => {
            [s[0], s[1], s[2], d.x as f32, d.y as f32, d.z as f32]
        }
        _ => [0.0; LIGHT_FLOATS],
    }
}

type ShSums = [[f64; 3]; COEFFS];

/// One sample's (or a texel's summed) estimates: the SH projection of incoming radiance and
/// `E_N`, the irradiance at the texel normal `normal` with the exact cosine.
pub(crate) struct Sums {
    sh: ShSums,
    irradiance: [f64; 3],
    pub normal: glam::DVec3,
}

impl Sums {
    fn new(normal: glam::DVec3) -> Self {
        Self {
            sh: [[0.0; 3]; COEFFS],
            irradiance: [0.0; 3],
            normal,
        }
    }

    /// Adds radiance estimate `rgb` arriving along `dir`: `rgb Y_k(dir)` to the SH, and
    /// `rgb max(N . dir, 0)` to `E_N`.
    pub(crate) fn deposit(&mut self, dir: Vec3, rgb: [f64; 3]) {
        deposit(&mut self.sh, dir, rgb);
        let cos = self.normal.dot(dir.as_dvec3()).max(0.0);
        for c in 0..3 {
            self.irradiance[c] += cos * rgb[c];
        }
    }
}

/// Bakes page `page_index` from its raster. Parallel over texels with rayon (install a pool to
/// choose the thread count); the output bytes do not depend on it. `progress(done, total)` is
/// called with covered texels done, from worker threads, at least at the end.
pub fn bake_page(
    scene: &BakeScene,
    raster: &texel::PageRaster,
    page_index: u32,
    settings: &BakeSettings,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> PageBake {
    bake_page_cancellable(scene, raster, page_index, settings, progress, &|| false)
        .expect("never cancelled")
}

/// [`bake_page`] that stops early when `cancelled()` turns true: it is asked before every
/// texel, so a stale bake stops within one texel's time per worker (milliseconds), and
/// returns `None` with nothing half-done escaping.
pub fn bake_page_cancellable(
    scene: &BakeScene,
    raster: &texel::PageRaster,
    page_index: u32,
    settings: &BakeSettings,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Option<PageBake> {
    let start = Instant::now();
    let n = raster.width.saturating_mul(raster.height);
    let texels = bake_texels(
        scene,
        raster,
        page_index,
        settings,
        0..n,
        progress,
        cancelled,
    )?;
    let mut page = assemble(raster, &texels, &settings.denoise);
    page.stats.bake_seconds = start.elapsed().as_secs_f64();
    Some(page)
}

/// Bakes the covered texels of page `page_index` whose index lies in `range` (clamped to the
/// page), in index order, parallel with rayon. Progress and cancellation as for
/// [`bake_page_cancellable`], counted over this range's covered texels. A texel's result
/// depends only on the scene, its sample points, the settings and `(seed, page, texel)`, so
/// any split of a page into ranges bakes the same values.
pub(crate) fn bake_texels(
    scene: &BakeScene,
    raster: &PageRaster,
    page_index: u32,
    settings: &BakeSettings,
    range: std::ops::Range<u32>,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Option<Vec<TexelBake>> {
    let settings = settings.sanitized();
    let n = raster.width.saturating_mul(raster.height);
    let covered: Vec<u32> = (range.start.min(n)..range.end.min(n))
        .filter(|&t| !texel_points(raster, t).is_empty())
        .collect();
    let total = covered.len() as u64;
    let done = AtomicU64::new(0);
    let results: Option<Vec<TexelBake>> = covered
        .par_iter()
        .map(|&t| {
            if cancelled() {
                return None;
            }
            let seq = TexelSequence::new(settings.seed, page_index, t);
            let r = bake_texel(scene, texel_points(raster, t), seq, &settings);
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            if d.is_multiple_of(64) || d == total {
                progress(d, total);
            }
            Some(TexelBake { texel: t, ..r })
        })
        .collect();
    if total == 0 {
        progress(0, 0);
    }
    results
}

/// The page of `raster` from its covered texels' results, `texels` in increasing texel order
/// (each covered texel once; others are ignored): layers, the filter of `denoise`, dilation of
/// invalid texels within their charts, and the stats (`bake_seconds` 0, for the caller to set).
pub(crate) fn assemble(
    raster: &PageRaster,
    texels: &[TexelBake],
    denoise: &DenoiseSettings,
) -> PageBake {
    let n = raster.width as usize * raster.height as usize;
    let mut sh = vec![0.0f32; n * SH_FLOATS];
    let mut irradiance = vec![0.0f32; n * IRRADIANCE_FLOATS];
    let mut light = vec![0.0f32; n * LIGHT_FLOATS];
    let mut variance = vec![0.0f32; n];
    let mut valid = vec![false; n];
    let mut samples = vec![0u32; n];
    let mut std_error = vec![0.0f32; n];
    let mut relative_error = vec![0.0f32; n];
    let mut stats = PageStats::default();
    let mut samples_sum = 0u64;
    for r in texels.iter().filter(|r| (r.texel as usize) < n) {
        let t = r.texel as usize;
        sh[t * SH_FLOATS..(t + 1) * SH_FLOATS].copy_from_slice(&r.sh);
        irradiance[t * IRRADIANCE_FLOATS..(t + 1) * IRRADIANCE_FLOATS]
            .copy_from_slice(&r.irradiance);
        light[t * LIGHT_FLOATS..(t + 1) * LIGHT_FLOATS].copy_from_slice(&r.light);
        variance[t] = r.variance;
        valid[t] = r.valid;
        samples[t] = r.samples;
        std_error[t] = r.variance.max(0.0).sqrt();
        let lum = luminance(r.irradiance.map(f64::from));
        if lum > 0.0 {
            relative_error[t] = (f64::from(std_error[t]) / lum) as f32;
        }
        stats.covered_texels += 1;
        stats.invalid_texels += u64::from(!r.valid);
        stats.samples_max = stats.samples_max.max(r.samples);
        stats.rays_traced += r.rays;
        samples_sum += r.samples as u64;
    }
    if stats.covered_texels > 0 {
        stats.samples_mean = samples_sum as f64 / stats.covered_texels as f64;
    }
    stats.denoised_texels = denoise::denoise(
        raster,
        denoise::Layers {
            sh: &mut sh,
            irradiance: &mut irradiance,
            light: &mut light,
            valid: &valid,
            variance: &variance,
        },
        denoise,
    );
    if stats.invalid_texels > 0 && raster.chart.len() == n {
        fill_invalid(&mut sh, SH_FLOATS, &valid, raster);
        fill_invalid(&mut irradiance, IRRADIANCE_FLOATS, &valid, raster);
    }
    PageBake {
        width: raster.width,
        height: raster.height,
        sh,
        irradiance,
        light,
        valid,
        samples,
        std_error,
        relative_error,
        stats,
    }
}

/// The sample points of texel `t`, empty when the raster's arrays do not hold them (a raster
/// that breaks its invariants bakes those texels as uncovered instead of panicking).
pub(crate) fn texel_points(raster: &PageRaster, t: u32) -> &[SamplePoint] {
    let t = t as usize;
    if raster.chart.get(t).is_none_or(|&c| c == UNCOVERED) {
        return &[];
    }
    match (
        raster.sample_offsets.get(t),
        raster.sample_offsets.get(t + 1),
    ) {
        (Some(&a), Some(&b)) if a <= b => raster.samples.get(a as usize..b as usize).unwrap_or(&[]),
        _ => &[],
    }
}

/// Dilation of invalid covered texels within their chart: uncovered texels are passed as
/// "valid" with chart [`UNCOVERED`], so they neither get filled (they stay 0) nor feed a covered
/// texel (dilation only reads neighbours of the texel's own chart). `values` holds `channels`
/// floats per texel; every layer filled this way gets the same rings from the same neighbours.
fn fill_invalid(values: &mut [f32], channels: usize, valid: &[bool], raster: &PageRaster) {
    let mut mask: Vec<bool> = valid
        .iter()
        .zip(&raster.chart)
        .map(|(&v, &c)| v || c == UNCOVERED)
        .collect();
    let mut chart = raster.chart.clone();
    texel::dilate(
        values,
        channels,
        raster.width,
        raster.height,
        &mut mask,
        &mut chart,
        raster.width + raster.height,
    );
}

fn deposit(s: &mut ShSums, dir: Vec3, rgb: [f64; 3]) {
    let y = basis_f64(dir.as_dvec3());
    for k in 0..COEFFS {
        for c in 0..3 {
            s[k][c] += y[k] * rgb[c];
        }
    }
}

fn bake_texel(
    scene: &BakeScene,
    points: &[SamplePoint],
    seq: TexelSequence,
    settings: &BakeSettings,
) -> TexelBake {
    let usable: Vec<&SamplePoint> = points
        .iter()
        .filter(|p| {
            p.position.is_finite()
                && p.normal.is_finite()
                && p.geometric_normal.is_finite()
                && p.normal.length_squared() > 0.5
                && p.weight.is_finite()
                && p.weight > 0.0
        })
        .collect();
    let invalid = TexelBake {
        texel: 0,
        sh: [0.0; SH_FLOATS],
        irradiance: [0.0; IRRADIANCE_FLOATS],
        light: [0.0; LIGHT_FLOATS],
        valid: false,
        samples: 0,
        rays: 0,
        variance: 0.0,
    };
    if usable.is_empty() {
        return invalid;
    }
    let footprint = Footprint::new(scene, &usable);

    let mut tracer = Tracer {
        scene,
        settings,
        seq,
        rays: 0,
    };
    // The texel's sums of every sample's SH and `E_N` deposits (each sample's own `Sums` holds
    // its start point's normal, about which its `E_N` cosine is taken).
    let (mut sh_sum, mut e_sum): (ShSums, [f64; 3]) = ([[0.0; 3]; COEFFS], [0.0; 3]);
    let mut lights = vec![LightSums::default(); scene.lights.len()];
    let mut round_means: Vec<f64> = Vec::new();
    // The first round's `E_N` luminance sums per batch of [`BATCH`] samples: the variance of a
    // texel that takes one round only (see [`texel_variance`]).
    let mut batch_sums = [0.0f64; BATCHES];
    let mut n = 0u32;
    let max = settings.max_samples;
    // At least two rounds before an adaptive stop, so the batch-means estimate exists.
    let min = settings.min_samples.max(2 * ROUND).min(max);
    loop {
        let end = (n + ROUND).min(max);
        // The solid angle of the hemisphere whose gather rays met a back face, in units of
        // the hemisphere (each hit weighted by `1 / (2 pi p)`, so the mixture's extra rays about
        // the normal count what a uniform ray would).
        let mut back_faces = 0.0f64;
        let mut round_sum = 0.0f64;
        let permutation = tracer.seq.round_permutation(n / ROUND);
        for i in n..end {
            let seq = &tracer.seq;
            let start = footprint.start(
                seq.jitter((i & !(ROUND - 1)) | permutation[(i % ROUND) as usize] as u32),
                seq.get(i, DIM_PICK),
                seq.get2(i, DIM_FOOTPRINT),
            );
            let mut s = Sums::new(start.normal.as_dvec3());
            back_faces += tracer.texel_sample(&start, i, &mut s, &mut lights) as f64;
            let x = luminance(s.irradiance);
            round_sum += x;
            if n == 0 {
                batch_sums[(i / BATCH) as usize] += x;
            }
            for k in 0..COEFFS {
                for c in 0..3 {
                    sh_sum[k][c] += s.sh[k][c];
                }
            }
            for c in 0..3 {
                e_sum[c] += s.irradiance[c];
            }
        }
        let count = end - n;
        if n == 0 && back_faces * 2.0 > count as f64 {
            return TexelBake {
                samples: end,
                rays: tracer.rays,
                ..invalid
            };
        }
        round_means.push(round_sum / count as f64);
        n = end;
        if n >= max {
            break;
        }
        if n >= min
            && settings.error_target > 0.0
            && converged(
                &round_means,
                settings.error_target,
                settings.stop_black_texels,
            )
        {
            break;
        }
    }
    let inv = 1.0 / n as f64;
    let mut out = [0.0f32; SH_FLOATS];
    for k in 0..COEFFS {
        for c in 0..3 {
            let v = (sh_sum[k][c] * inv) as f32;
            out[k * 3 + c] = if v.is_finite() { v } else { 0.0 };
        }
    }
    let irradiance = e_sum.map(|e| {
        let v = (e * inv) as f32;
        if v.is_finite() { v } else { 0.0 }
    });
    TexelBake {
        texel: 0,
        sh: out,
        irradiance,
        light: dominant_light(&lights, n),
        valid: true,
        samples: n,
        rays: tracer.rays,
        variance: texel_variance(&round_means, &batch_sums, n),
    }
}

/// Rec. 709 luminance of an RGB sum.
pub(crate) fn luminance(rgb: [f64; 3]) -> f64 {
    let w = sh::REC709_LUMINANCE;
    w[0] as f64 * rgb[0] + w[1] as f64 * rgb[1] + w[2] as f64 * rgb[2]
}

/// The cosine weight `a` of the gather's defensive mixture: density
/// `(1 - a) / 2 pi + a cos(theta) / pi` (see [`crate::sampling`]).
pub const GATHER_COSINE_WEIGHT: f32 = 0.5;

#[cfg(test)]
mod tests {
    use super::*;

    /// Luminance of the L2 irradiance at `n` of SH sums `s` (`y_n` = basis at `n`).
    fn irradiance_luminance(s: &ShSums, y_n: &[f64; COEFFS]) -> f64 {
        let mut e = [0.0f64; 3];
        for k in 0..COEFFS {
            let a = sh::irradiance::CONVOLUTION[sh::basis::BAND[k]] * y_n[k];
            for c in 0..3 {
                e[c] += a * s[k][c];
            }
        }
        let w = sh::REC709_LUMINANCE;
        w[0] as f64 * e[0] + w[1] as f64 * e[1] + w[2] as f64 * e[2]
    }

    /// The irradiance of a delta projection at its own direction is the L2 irradiance kernel
    /// sum_l A_l (2l + 1) / (4 pi) = 1/4 + 1/2 + 5/16 = 1.0625 (per unit value).
    #[test]
    fn delta_irradiance_kernel() {
        let mut s: ShSums = [[0.0; 3]; COEFFS];
        deposit(&mut s, Vec3::Y, [1.0; 3]);
        let e = irradiance_luminance(&s, &basis_f64(glam::DVec3::Y));
        assert!((e - 1.0625).abs() < 1e-5, "{e}");
    }
}
