//! Projection of a page of baked SH to the runtime layers: ambient, directional, direction.
//!
//! # Definition
//!
//! Per valid texel t with radiance SH S_t (27 floats) and unit normal N_t (see `frame`):
//!
//! ```text
//!   d_t   = sh::dominant_direction(S_t, N_t)                 (luminance L1 direction, or N_t)
//!   s_t   = |l1(S_t)|  if |l1(S_t)| > L1_THRESHOLD |l00(S_t)|,  else 0    (directional strength)
//!   d'_t  = filter_directions(d, s, frame, r)_t              (Gaussian within the chart)
//!   L_t   = refine(S_t, N_t, start = d'_t)  if refine_direction,  else d'_t
//!   (C_amb, C_dir)_t = sh::Fitter::fit_report(S_t, N_t, L_t, domain)
//!                    or sh::Fitter::fit_anchored(S_t, N_t, L_t, domain, E_N,t)   (anchored)
//! ```
//!
//! with l1 the luminance-weighted L1 vector (`sh::direction::luminance_l1`) and l00 its L0
//! coefficient. The threshold is the one `dominant_direction` uses, so a texel whose direction
//! fell back to the normal has strength 0 and does not pull its neighbours towards its normal.
//!
//! Then the three layers are dilated [`DILATION_RINGS`] rings with `texel::dilate` (values:
//! mean of the valid 8-neighbours of the same chart; uncovered texels join the majority chart),
//! and dilated directions are renormalized. Coverage is not changed: `frame.valid` stays the
//! record of which texels hold a baked value.
//!
//! # Anchored at the normal
//!
//! [`project_with_irradiance`] also takes E_N, the bake's irradiance at each texel's normal (its
//! `irradiance` layer: exact cosine, not band-limited). With `anchor = "normal"` the final fit is
//! `fit_anchored` at the filtered (and refined) direction L_t: C_amb + C_dir max(N_t . L_t, 0) =
//! E_N,t exactly per channel, bounds C_amb, C_dir >= 0 kept, the hemisphere error the least that
//! equality allows. Filtering then moves light between the two terms while keeping the value at
//! the normal (no longer the hemisphere mean). A channel whose E_N is negative or not finite is
//! fitted unanchored (`sh::FitFlags::ANCHOR_REJECTED`), counted in [`AnchorStats`] with its
//! reason, never an error. With `anchor = "none"`, or through [`project`] (no E_N), the layers
//! are the unanchored fit's, bit for bit.
//!
//! Whenever E_N is given, [`ProjectStats::anchor`] compares the unanchored fit ("before") with
//! the fit written ("after"; the same as before with `anchor = "none"`), over the valid texels
//! with finite E_N >= 0:
//!
//! ```text
//!   err_N,t   = |I_t(N_t) - E_N,t| / |E_N,t|        (RGB Euclidean norms; texels with
//!                                                   |E_N,t| > NORMAL_ERROR_FLOOR x page mean)
//!   err_H     = sqrt( sum_t sum_c int_H (I_t,c - E_t,c)^2 / sum_t sum_c int_H E_t,c^2 )
//! ```
//!
//! with E_t the SH irradiance and H the hemisphere about N_t (whatever the fit's domain): the
//! relative RMS of `sh::metrics::hemisphere_irradiance_error`, summed over the page like
//! crates/lightmap/QUALITY.md, but integrated exactly rather than on a grid. The squared error is
//! the fit objective, from the fitter's moments of (N_t, L_t):
//!
//! ```text
//!   int_H (a + b h - E)^2 = a^2 m0 + 2 a b m1 + b^2 m2 - 2 a r0 - 2 b r1 + int_H E^2,
//! ```
//!
//! and int_H E^2 (E^2 is a polynomial of degree 4 in n) is exact on 3 Gauss-Legendre nodes in
//! n . N times 5 equally spaced azimuths (after the azimuthal integral only even powers of
//! sin(theta) remain: a polynomial of degree <= 4 in cos(theta); the azimuthal part is a
//! trigonometric polynomial of degree <= 4). So the statistic costs one set of moments and 15
//! SH evaluations per texel, about one more fit. The anchored fit trades some err_H (it departs
//! from the band-limited SH to meet E_N) for err_N = 0 up to f32 rounding.
//!
//! # Baked lights kept exact
//!
//! [`project_with_lights`] also takes the bake's `light` layer: per texel its dominant `baked`
//! directional or punctual light, visible strength s (RGB) and direction l (`bake`'s
//! "The dominant baked light"; zero where none reached the texel). With `lights = "exact"` such
//! a texel is split into the light and the rest,
//!
//! ```text
//!   R_t     = S_t - s Y(l)                        (the rest's SH: sky, emitters, bounces,
//!                                                  other lights)
//!   share_t = lum(s) max(N_t . l, 0) / lum(E_N,t)  in [0, 1]   (E_N: the SH's, if not given)
//!   w_t     = smoothstep(LIGHT_SHARE_LOW, LIGHT_SHARE_HIGH, share_t)
//!   L_t     = l                                                  where w_t = 1,
//!           = normalize(|l1(s Y(l))| l + (1 - w_t) s_R,t d'_R,t)  elsewhere,
//! ```
//!
//! with d'_R the rest's directions filtered as above (strength s_R = |l1(R)|): filtering
//! applies to the rest only, never to the light, whose direction is known exactly. The pair is
//! then fitted to the rest's SH irradiance plus the light's exact clamped cosine
//! `s max(n . l, 0)` (`sh::Fitter::fit_with_lobe`), anchored at E_N as above. Where the light
//! carries at least [`LIGHT_SHARE_HIGH`] of the value at the normal (a sunlit floor) the
//! direction is the sun's and C_dir holds its visible strength exactly, the rest going to the
//! ambient term (with what of the rest's directional part the model can hold along l).
//!
//! Penumbra edges. Across a shadow's edge, s falls continuously from the sun's E to 0 as the
//! texels' samples see less of the disc; share and w fall with it, and L turns continuously from
//! the sun to the rest's filtered direction (in the shadow the rest is all there is: w = 0 and
//! s = 0 give the plain filtered direction of the SH, as with `lights = "sh"`). Nothing switches:
//! w is a smooth function of s, L a continuous function of w and s, and the value at the normal
//! is E_N everywhere (the anchor), so no seam appears at the normal; L stays in the arc between
//! the sun and the rest's direction (a convex combination), so it turns by at most the angle
//! between them. Below `LIGHT_SHARE_LOW` = 1/2 the light is weighed like the rest's L1, so two
//! lights that trade dominance between neighbouring texels (each at most half) give the same
//! direction from either side. Texels with a light skip the direction refinement (the light's
//! direction is not a guess).
//!
//! [`ProjectStats::lights`] counts the texels with a recorded light, those whose pair lies on it
//! (w = 1), and those blended (0 < w < 1). `err_H` of the anchor statistics stays measured
//! against the total SH, the band-limited record: where the light is exact the pair departs
//! from that band limit on purpose, so `err_H` rises there while the error against the true
//! irradiance falls (crates/lightmap/QUALITY.md).
//!
//! # Texels without a fit (a documented contract)
//!
//! - Not valid in the frame (uncovered, or rejected by the bake): ambient = directional = 0 and
//!   direction = the frame normal (+Y for uncovered texels), unless dilation reaches them.
//! - Any NaN or infinite coefficient: the bake's estimate is broken and no coefficient of it can
//!   be trusted, so the texel is treated like a rejected one (zeros, the normal, then filled by
//!   dilation from its own chart) and counted in [`ProjectStats::degenerate_texels`].
//! - All-zero SH: ambient = directional = 0; degenerate. Its strength is 0, so its direction is
//!   the normal without filtering and its chart neighbours' filtered direction with it.
//! - Negative irradiance from ringing: fitted as it is; the bounds C_amb, C_dir >= 0 keep outputs
//!   non-negative. A texel whose every channel ends with both terms 0 (no positive part the model
//!   can hold) is degenerate; outputs clamped to f32::MAX are degenerate too.
//! - A uniform sky (no L1): C_dir = 0 (up to rounding), C_amb = E; direction = the normal (or
//!   the neighbours' filtered one). The refinement's objective is flat there, so with
//!   `refine_direction` the direction is any finite unit vector the pattern search ends on.
//!
//! # Why this representation?
//!
//! Strength = |L1| luminance rather than the unfiltered fit's C_dir: it is linear in the SH (the
//! filter then blurs the L1 vector field, which is what a bake with more samples would converge
//! to), costs no fit, and needs no second pass; C_dir would also be 0 exactly where a bound hides
//! a direction that still matters to the neighbours. Filtering happens on directions only, and
//! every texel is fitted against its own SH, so the filter moves light between the ambient and
//! directional terms but keeps each texel's mean irradiance over the domain (when no bound is
//! active; see `sh::fit`), or, anchored, its value at the normal.
//!
//! The dilation rings: bilinear filtering at mip 0 reads one texel past a chart edge, and a
//! box-filtered mip 1 or 2 reads 2 or 4; 4 rings also fill every 4x4 block-compression block
//! that touches a chart, so the encoder never spends endpoints on black.
//!
//! # References
//!
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013.

pub use crate::anchor::{AnchorStats, FitErrors};
use crate::anchor::{TexelAnchor, anchor_stats};
use crate::error::{Error, ErrorKind};
use crate::filter::filter_directions;
use crate::frame::TexelFrame;
use crate::settings::{Anchor, Lights, ProjectSettings};
use glam::Vec3;
use rayon::prelude::*;
use sh::direction::{L1_THRESHOLD, luminance_l1};
use sh::{AmbientDirectional, Bound, FitFlags, FitReport, Fitter, Refinement, ShRgb};

use std::time::Instant;

/// Floats of SH per texel: 9 coefficients x RGB, coefficient-major.
pub const SH_FLOATS: usize = 27;

/// Floats of E_N per texel (the bake's `irradiance` layer): RGB.
pub const IRRADIANCE_FLOATS: usize = 3;

/// Texels whose |E_N| is below this fraction of the page's mean |E_N| are left out of the
/// relative error at the normal (a black texel has no meaningful relative error).
pub const NORMAL_ERROR_FLOOR: f64 = 1e-3;

/// Rings of texels the output layers are dilated into (see the module docs).
pub const DILATION_RINGS: u32 = 4;

/// Floats of the bake's `light` layer per texel: visible strength RGB, then direction xyz.
pub const LIGHT_FLOATS: usize = 6;

/// Below this share of the value at the normal, a baked light is blended like the rest's L1
/// (see "Baked lights kept exact"); 1/2, so at most one light per texel is above it.
pub const LIGHT_SHARE_LOW: f32 = 0.5;

/// From this share of the value at the normal on, the pair's direction is the light's.
pub const LIGHT_SHARE_HIGH: f32 = 0.75;

/// The projected page: three layers, row-major, one entry per texel.
#[derive(Debug, Clone, PartialEq)]
pub struct Projected {
    /// C_amb per texel, RGB, >= 0 (irradiance).
    pub ambient: Vec<[f32; 3]>,
    /// C_dir per texel, RGB, >= 0 (irradiance per unit cosine).
    pub directional: Vec<[f32; 3]>,
    /// L per texel: unit direction towards the dominant light, glTF world space.
    pub direction: Vec<Vec3>,
    /// What happened.
    pub stats: ProjectStats,
}

/// Counts of a [`project`] call. Every field but `seconds` is deterministic.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProjectStats {
    /// Valid texels of the frame (each was fitted, or dropped as degenerate).
    pub texels: u64,
    /// Channels (3 per texel) whose final fit had a bound active (`sh::Bound` other than Free).
    pub bounded_channels: u64,
    /// Valid texels with degenerate input (see the module docs).
    pub degenerate_texels: u64,
    /// Texels that dilation filled (uncovered, rejected or degenerate texels near a chart).
    pub dilated_texels: u64,
    /// Wall time of the call, seconds.
    pub seconds: f64,
    /// Errors at the normal and over the hemisphere, before and after the anchor; `None` when no
    /// E_N was given ([`project`]).
    pub anchor: Option<AnchorStats>,
    /// What happened to the baked lights; `None` when no light layer was given or
    /// `lights = "sh"`.
    pub lights: Option<LightStats>,
}

/// Counts of texels by how their pair holds the dominant baked light (see "Baked lights kept
/// exact").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LightStats {
    /// Valid texels with a recorded light (some baked light reached them).
    pub lit_texels: u64,
    /// Of those, texels whose direction is the light's (w = 1).
    pub exact_texels: u64,
    /// Texels blended between the light and the rest (0 < w < 1).
    pub blended_texels: u64,
}

impl Projected {
    /// The runtime model of texel `t`, `None` outside the page.
    pub fn texel(&self, t: usize) -> Option<AmbientDirectional> {
        Some(AmbientDirectional {
            ambient: *self.ambient.get(t)?,
            directional: *self.directional.get(t)?,
            direction: *self.direction.get(t)?,
        })
    }

    /// Checks the invariants: the three layers have one entry per texel of the frame they came
    /// from (`texels`), colours are finite and >= 0, directions finite and unit (within 1e-4).
    pub fn validate(&self, texels: usize) -> Result<(), String> {
        if self.ambient.len() != texels
            || self.directional.len() != texels
            || self.direction.len() != texels
        {
            return Err(format!(
                "layers have {}, {}, {} entries, expected {texels}",
                self.ambient.len(),
                self.directional.len(),
                self.direction.len()
            ));
        }
        for t in 0..texels {
            let ok = |c: &[f32; 3]| c.iter().all(|v| v.is_finite() && *v >= 0.0);
            if !ok(&self.ambient[t]) || !ok(&self.directional[t]) {
                return Err(format!("texel {t}: colour is negative or not finite"));
            }
            let d = self.direction[t];
            if !d.is_finite() || (d.length() - 1.0).abs() > 1e-4 {
                return Err(format!("texel {t}: direction {d} is not unit"));
            }
        }
        Ok(())
    }
}

/// The dominant direction of `sh` (the normal as fallback) and its strength, as `project` uses
/// them (see the module docs). Non-finite coefficients are read as 0.
pub fn direction_and_strength(sh: &ShRgb, normal: Vec3) -> (Vec3, f32) {
    let (clean, _) = sh.sanitized();
    let d = sh::dominant_direction(&clean, normal);
    let v = luminance_l1(&clean);
    let len = v.as_dvec3().length();
    let l00 = clean.luminance().coeffs[0] as f64;
    let s = if len.is_finite() && len > 0.0 && len > L1_THRESHOLD * l00.abs() {
        len as f32
    } else {
        0.0
    };
    (d, s)
}

/// What the fit of one texel produced.
#[derive(Debug, Clone, Copy)]
struct TexelOut {
    ambient: [f32; 3],
    directional: [f32; 3],
    direction: Vec3,
    /// The texel holds a value (valid and finite input): a dilation source.
    source: bool,
    bounded: u8,
    degenerate: bool,
    /// Diagnostics against E_N, when it was given and the texel was fitted.
    anchor: Option<TexelAnchor>,
    /// The light's weight w, when the texel had a recorded light (exact mode).
    light_weight: Option<f32>,
}

impl TexelOut {
    /// A texel that is not fitted (uncovered, or its SH not finite): the normal as direction,
    /// no light, and a dilation target; `degenerate` when it is valid (its input was not).
    fn unfitted(normal: Vec3, degenerate: bool) -> Self {
        Self {
            ambient: [0.0; 3],
            directional: [0.0; 3],
            direction: normal,
            source: false,
            bounded: 0,
            degenerate,
            anchor: None,
            light_weight: None,
        }
    }
}

/// A texel's dominant baked light as the bake recorded it, with its part of the SH.
#[derive(Debug, Clone, Copy)]
struct TexelLight {
    strength: [f32; 3],
    direction: Vec3,
    /// s Y(l): the light's part of the SH.
    sh: ShRgb,
}

impl TexelLight {
    /// The light of texel `t` in `lights` ([`LIGHT_FLOATS`] per texel); `None` when no light
    /// reached it, or the record is not usable (strengths negative or not finite, a direction
    /// that cannot be normalized: read as no light).
    fn of(lights: &[f32], t: usize) -> Option<Self> {
        let v = lights.get(t * LIGHT_FLOATS..(t + 1) * LIGHT_FLOATS)?;
        let strength = [v[0], v[1], v[2]];
        if !strength.iter().all(|s| s.is_finite() && *s >= 0.0) || sh::luminance(strength) <= 0.0 {
            return None;
        }
        let direction = Vec3::new(v[3], v[4], v[5]).try_normalize()?;
        let sh = ShRgb::project_direction(direction, strength).ok()?;
        Some(Self {
            strength,
            direction,
            sh,
        })
    }
}

/// t^2 (3 - 2 t) for t = (x - lo) / (hi - lo) clamped to [0, 1].
fn smoothstep(lo: f32, hi: f32, x: f32) -> f32 {
    let t = ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Projects a page of SH to ambient + directional layers (see the module docs), unanchored
/// (there is no E_N to anchor to, whatever `settings.anchor` says): the same as
/// [`project_with_irradiance`] with `None`.
///
/// `sh`: 27 floats per texel (coefficient-major then RGB: c0.R c0.G c0.B c1.R ...), row-major.
/// Errors: a frame that fails [`TexelFrame::validate`], settings that fail
/// [`ProjectSettings::validate`], or `sh` not holding 27 floats per texel of the frame.
pub fn project(
    sh: &[f32],
    frame: &TexelFrame,
    settings: &ProjectSettings,
) -> Result<Projected, Error> {
    project_with_irradiance(sh, None, frame, settings)
}

/// [`project`], with `irradiance` (E_N: [`IRRADIANCE_FLOATS`] floats per texel, RGB, row-major,
/// the bake's `irradiance` layer) as the anchor of the fit when `settings.anchor` is
/// [`Anchor::Normal`], and the errors before and after the anchor in [`ProjectStats::anchor`]
/// (see "Anchored at the normal"). `None`, or [`Anchor::None`], gives [`project`]'s layers bit
/// for bit. Errors: those of [`project`], and `irradiance` not holding 3 floats per texel.
pub fn project_with_irradiance(
    sh: &[f32],
    irradiance: Option<&[f32]>,
    frame: &TexelFrame,
    settings: &ProjectSettings,
) -> Result<Projected, Error> {
    project_with_lights(sh, irradiance, None, frame, settings)
}

/// [`project_with_irradiance`], with `lights` (the bake's `light` layer: [`LIGHT_FLOATS`]
/// floats per texel, row-major: the dominant baked light's visible strength RGB and direction)
/// kept exact in the pair when `settings.lights` is [`Lights::Exact`] (see "Baked lights kept
/// exact"). `None`, or [`Lights::Sh`], gives [`project_with_irradiance`]'s layers bit for bit.
/// Errors: those of [`project_with_irradiance`], and `lights` not holding 6 floats per texel.
pub fn project_with_lights(
    sh: &[f32],
    irradiance: Option<&[f32]>,
    lights: Option<&[f32]>,
    frame: &TexelFrame,
    settings: &ProjectSettings,
) -> Result<Projected, Error> {
    let start = Instant::now();
    frame.validate().map_err(|e| {
        Error::new(
            ErrorKind::InvalidFrame,
            format!("the texel frame is inconsistent: {e}"),
        )
    })?;
    settings.validate()?;
    check_lengths(sh, irradiance, lights, frame)?;
    let n = frame.texels();
    let lights = lights.filter(|_| settings.lights == Lights::Exact);
    // Each texel's recorded light, read once for the direction pass and the fit.
    let texel_lights: Vec<Option<TexelLight>> = match lights {
        Some(l) => (0..n)
            .into_par_iter()
            .map(|t| TexelLight::of(l, t))
            .collect(),
        None => vec![None; n],
    };
    let texel_sh = |t: usize| -> (ShRgb, bool) {
        let s = &sh[t * SH_FLOATS..(t + 1) * SH_FLOATS];
        let finite = s.iter().all(|v| v.is_finite());
        // The slice has 27 floats, so this cannot fail; zero is the documented fallback anyway.
        (ShRgb::from_slice(s).unwrap_or(ShRgb::ZERO), finite)
    };
    let usable = |t: usize, finite: bool| frame.valid[t] && finite;

    // 1. Unfiltered directions and strengths (of the rest, where a light is kept exact).
    let (directions, strength): (Vec<Vec3>, Vec<f32>) = (0..n)
        .into_par_iter()
        .map(|t| {
            let (s, finite) = texel_sh(t);
            if !usable(t, finite) {
                return (frame.normals[t], 0.0);
            }
            match &texel_lights[t] {
                Some(l) => direction_and_strength(&s.add(&l.sh.scaled(-1.0)), frame.normals[t]),
                None => direction_and_strength(&s, frame.normals[t]),
            }
        })
        .unzip();

    // 2. Filter within charts.
    let filtered = if settings.filter_radius > 0.0 {
        filter_directions(&directions, &strength, frame, settings.filter_radius)
    } else {
        directions
    };

    // 3. Refine and fit.
    let fit = TexelFit {
        fitter: Fitter::new(),
        refinement: settings.refine_direction.then(Refinement::standard),
        settings,
    };
    let outs: Vec<TexelOut> = (0..n)
        .into_par_iter()
        .map(|t| {
            let (s, finite) = texel_sh(t);
            let normal = frame.normals[t];
            if !usable(t, finite) {
                return TexelOut::unfitted(normal, frame.valid[t]);
            }
            let e_n = irradiance.map(|e| {
                let e = &e[t * IRRADIANCE_FLOATS..(t + 1) * IRRADIANCE_FLOATS];
                [e[0], e[1], e[2]]
            });
            let guess = (filtered[t], strength[t]);
            fit.texel(&s, normal, e_n, texel_lights[t], guess)
        })
        .collect();

    // 4. Split into layers and count, in texel order.
    let (mut stats, values, source) =
        layers_and_counts(&outs, frame, settings, (irradiance, lights));
    drop(outs);

    // 5. Dilate the layers (a copy of the charts: coverage stays the frame's).
    let (ambient, directional, direction) = dilated(values, source, frame, &mut stats);
    stats.seconds = start.elapsed().as_secs_f64();
    Ok(Projected {
        ambient,
        directional,
        direction,
        stats,
    })
}

/// The page's buffers hold exactly one texel record per texel of `frame`.
fn check_lengths(
    sh: &[f32],
    irradiance: Option<&[f32]>,
    lights: Option<&[f32]>,
    frame: &TexelFrame,
) -> Result<(), Error> {
    let n = frame.texels();
    if n.checked_mul(SH_FLOATS) != Some(sh.len()) {
        return Err(Error::new(
            ErrorKind::WrongLength,
            format!(
                "the SH buffer has {} floats but the {}x{} page needs {n} x {SH_FLOATS} = {} \
                 (27 per texel, row-major)",
                sh.len(),
                frame.width,
                frame.height,
                n.saturating_mul(SH_FLOATS)
            ),
        ));
    }
    if let Some(e) = irradiance
        && n.checked_mul(IRRADIANCE_FLOATS) != Some(e.len())
    {
        return Err(Error::new(
            ErrorKind::WrongLength,
            format!(
                "the irradiance buffer has {} floats but the {}x{} page needs {n} x \
                 {IRRADIANCE_FLOATS} = {} (RGB per texel, row-major)",
                e.len(),
                frame.width,
                frame.height,
                n.saturating_mul(IRRADIANCE_FLOATS)
            ),
        ));
    }
    if let Some(l) = lights
        && n.checked_mul(LIGHT_FLOATS) != Some(l.len())
    {
        return Err(Error::new(
            ErrorKind::WrongLength,
            format!(
                "the light buffer has {} floats but the {}x{} page needs {n} x {LIGHT_FLOATS} = \
                 {} (strength RGB and direction xyz per texel, row-major)",
                l.len(),
                frame.width,
                frame.height,
                n.saturating_mul(LIGHT_FLOATS)
            ),
        ));
    }
    Ok(())
}

/// The fit of one texel, shared by all texels of a page.
struct TexelFit<'a> {
    fitter: Fitter,
    refinement: Option<Refinement>,
    settings: &'a ProjectSettings,
}

impl TexelFit<'_> {
    /// Fits the texel of SH `s` at `normal`, with E_N `e_n` (the anchor, when anchored), its
    /// recorded light (kept exact), and `guess`: the filtered direction and its strength.
    fn texel(
        &self,
        s: &ShRgb,
        normal: Vec3,
        e_n: Option<[f32; 3]>,
        light: Option<TexelLight>,
        guess: (Vec3, f32),
    ) -> TexelOut {
        let (fitter, settings) = (&self.fitter, self.settings);
        let anchored = settings.anchor == Anchor::Normal;
        let anchor_value = e_n.filter(|_| anchored);
        let (unanchored, report, light_weight) = match light {
            None => {
                let l = match self.refinement {
                    Some(r) => fitter.refine_direction(s, normal, guess.0, settings.domain, r),
                    None => guess.0,
                };
                let unanchored = fitter.fit_report(s, normal, l, settings.domain);
                let report = match anchor_value {
                    Some(e) => fitter.fit_anchored(s, normal, l, settings.domain, e),
                    None => unanchored,
                };
                (unanchored, report, None)
            }
            Some(light) => self.with_light(s, normal, e_n, anchor_value, light, guess),
        };
        let anchor =
            e_n.map(|e| TexelAnchor::new(fitter, s, normal, e, &unanchored, &report, anchored));
        let zero = s.coeffs.iter().flatten().all(|&v| v == 0.0);
        let none_positive = report.bounds.iter().all(|&b| b == Bound::BothZero);
        TexelOut {
            ambient: report.value.ambient,
            directional: report.value.directional,
            direction: report.value.direction,
            source: true,
            bounded: report.bounds.iter().filter(|&&b| b != Bound::Free).count() as u8,
            degenerate: zero || none_positive || report.flags.contains(FitFlags::OUTPUT_CLAMPED),
            anchor,
            light_weight,
        }
    }

    /// [`TexelFit::texel`] where a baked light is kept exact: the fits without and with the
    /// anchor, and the light's weight `w` (see "Baked lights kept exact").
    fn with_light(
        &self,
        s: &ShRgb,
        normal: Vec3,
        e_n: Option<[f32; 3]>,
        anchor_value: Option<[f32; 3]>,
        light: TexelLight,
        (filtered, strength): (Vec3, f32),
    ) -> (FitReport, FitReport, Option<f32>) {
        let (fitter, settings) = (&self.fitter, self.settings);
        let rest = s.add(&light.sh.scaled(-1.0));
        // The light's share of the value at the normal (E_N, or the SH's own).
        let total = e_n
            .filter(|e| e.iter().all(|v| v.is_finite()))
            .unwrap_or_else(|| s.eval_irradiance(normal));
        let part = sh::luminance(light.strength) * normal.dot(light.direction).max(0.0);
        let total = sh::luminance(total);
        let share = if total > 0.0 {
            (part / total).min(1.0)
        } else {
            0.0
        };
        let w = smoothstep(LIGHT_SHARE_LOW, LIGHT_SHARE_HIGH, share);
        let l = if w >= 1.0 {
            light.direction
        } else {
            let v = luminance_l1(&light.sh).length() * light.direction
                + (1.0 - w) * strength * filtered;
            v.try_normalize().unwrap_or(light.direction)
        };
        let lobe = sh::Lobe {
            direction: light.direction,
            strength: light.strength,
        };
        let fit = |anchor| fitter.fit_with_lobe(&rest, lobe, normal, l, settings.domain, anchor);
        let unanchored = fit(None);
        let report = match anchor_value {
            Some(e) => fit(Some(e)),
            None => unanchored,
        };
        (unanchored, report, Some(w))
    }
}

/// The fitted texels as interleaved layers (ambient, directional, direction: 9 floats per
/// texel), which of them hold a value, and the counts, in texel order.
fn layers_and_counts(
    outs: &[TexelOut],
    frame: &TexelFrame,
    settings: &ProjectSettings,
    (irradiance, lights): (Option<&[f32]>, Option<&[f32]>),
) -> (ProjectStats, Vec<f32>, Vec<bool>) {
    let n = outs.len();
    let mut stats = ProjectStats::default();
    let mut values = Vec::with_capacity(n * 9);
    let mut source = Vec::with_capacity(n);
    for (t, o) in outs.iter().enumerate() {
        stats.texels += frame.valid[t] as u64;
        stats.bounded_channels += o.bounded as u64;
        stats.degenerate_texels += o.degenerate as u64;
        values.extend_from_slice(&o.ambient);
        values.extend_from_slice(&o.directional);
        values.extend_from_slice(&o.direction.to_array());
        source.push(o.source);
    }
    if irradiance.is_some() {
        let texels: Vec<TexelAnchor> = outs.iter().filter_map(|o| o.anchor).collect();
        stats.anchor = Some(anchor_stats(settings.anchor, &texels));
    }
    if lights.is_some() {
        let mut l = LightStats::default();
        for w in outs.iter().filter_map(|o| o.light_weight) {
            l.lit_texels += 1;
            l.exact_texels += u64::from(w >= 1.0);
            l.blended_texels += u64::from(w > 0.0 && w < 1.0);
        }
        stats.lights = Some(l);
    }
    (stats, values, source)
}

/// The interleaved `values` dilated [`DILATION_RINGS`] rings past the texels that hold one
/// (`source`), split into the three layers; counts the filled texels in `stats`.
fn dilated(
    mut values: Vec<f32>,
    mut source: Vec<bool>,
    frame: &TexelFrame,
    stats: &mut ProjectStats,
) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<Vec3>) {
    let n = frame.texels();
    let mut chart = frame.chart.clone();
    let was_source = source.clone();
    let filled = texel::dilate(
        &mut values,
        9,
        frame.width,
        frame.height,
        &mut source,
        &mut chart,
        DILATION_RINGS,
    );
    stats.dilated_texels = filled as u64;
    let mut ambient = Vec::with_capacity(n);
    let mut directional = Vec::with_capacity(n);
    let mut direction = Vec::with_capacity(n);
    for t in 0..n {
        let v = &values[t * 9..(t + 1) * 9];
        ambient.push([v[0], v[1], v[2]]);
        directional.push([v[3], v[4], v[5]]);
        let d = Vec3::new(v[6], v[7], v[8]);
        direction.push(if was_source[t] {
            d
        } else {
            // A mean of unit vectors: renormalize; opposite neighbours cancel to the normal.
            d.try_normalize().unwrap_or(frame.normals[t])
        });
    }
    (ambient, directional, direction)
}
