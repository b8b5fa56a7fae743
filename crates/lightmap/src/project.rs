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
//! active; see `sh::fit`).
//!
//! The dilation rings: bilinear filtering at mip 0 reads one texel past a chart edge, and a
//! box-filtered mip 1 or 2 reads 2 or 4; 4 rings also fill every 4x4 block-compression block
//! that touches a chart, so the encoder never spends endpoints on black.
//!
//! # References
//!
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013.

use crate::error::{Error, ErrorKind};
use crate::filter::filter_directions;
use crate::frame::TexelFrame;
use crate::settings::ProjectSettings;
use glam::Vec3;
use rayon::prelude::*;
use sh::direction::{L1_THRESHOLD, luminance_l1};
use sh::{AmbientDirectional, Bound, FitFlags, Fitter, Refinement, ShRgb};
use std::time::Instant;

/// Floats of SH per texel: 9 coefficients x RGB, coefficient-major.
pub const SH_FLOATS: usize = 27;

/// Rings of texels the output layers are dilated into (see the module docs).
pub const DILATION_RINGS: u32 = 4;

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
}

/// Projects a page of SH to ambient + directional layers (see the module docs).
///
/// `sh`: 27 floats per texel (coefficient-major then RGB: c0.R c0.G c0.B c1.R ...), row-major.
/// Errors: a frame that fails [`TexelFrame::validate`], settings that fail
/// [`ProjectSettings::validate`], or `sh` not holding 27 floats per texel of the frame.
pub fn project(
    sh: &[f32],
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
    let texel_sh = |t: usize| -> (ShRgb, bool) {
        let s = &sh[t * SH_FLOATS..(t + 1) * SH_FLOATS];
        let finite = s.iter().all(|v| v.is_finite());
        // The slice has 27 floats, so this cannot fail; zero is the documented fallback anyway.
        (ShRgb::from_slice(s).unwrap_or(ShRgb::ZERO), finite)
    };
    let usable = |t: usize, finite: bool| frame.valid[t] && finite;

    // 1. Unfiltered directions and strengths.
    let (directions, strength): (Vec<Vec3>, Vec<f32>) = (0..n)
        .into_par_iter()
        .map(|t| {
            let (s, finite) = texel_sh(t);
            if usable(t, finite) {
                direction_and_strength(&s, frame.normals[t])
            } else {
                (frame.normals[t], 0.0)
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
    let fitter = Fitter::new();
    let refinement = settings.refine_direction.then(Refinement::standard);
    let outs: Vec<TexelOut> = (0..n)
        .into_par_iter()
        .map(|t| {
            let (s, finite) = texel_sh(t);
            let normal = frame.normals[t];
            if !usable(t, finite) {
                return TexelOut {
                    ambient: [0.0; 3],
                    directional: [0.0; 3],
                    direction: normal,
                    source: false,
                    bounded: 0,
                    degenerate: frame.valid[t],
                };
            }
            let l = match refinement {
                Some(r) => fitter.refine_direction(&s, normal, filtered[t], settings.domain, r),
                None => filtered[t],
            };
            let report = fitter.fit_report(&s, normal, l, settings.domain);
            let zero = s.coeffs.iter().flatten().all(|&v| v == 0.0);
            let none_positive = report.bounds.iter().all(|&b| b == Bound::BothZero);
            TexelOut {
                ambient: report.value.ambient,
                directional: report.value.directional,
                direction: report.value.direction,
                source: true,
                bounded: report.bounds.iter().filter(|&&b| b != Bound::Free).count() as u8,
                degenerate: zero
                    || none_positive
                    || report.flags.contains(FitFlags::OUTPUT_CLAMPED),
            }
        })
        .collect();

    // 4. Split into layers and count, in texel order.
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
    drop(outs);

    // 5. Dilate the layers (a copy of the charts: coverage stays the frame's).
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
    stats.seconds = start.elapsed().as_secs_f64();
    Ok(Projected {
        ambient,
        directional,
        direction,
        stats,
    })
}
