//! What the anchored fit changes, measured: each texel's errors against E_N and the SH before
//! and after the anchor, summed over a page into [`AnchorStats`] (definitions in the `project`
//! module docs, "Anchored at the normal").

use glam::{DVec3, Vec3};
use sh::{FitDomain, FitFlags, FitReport, Fitter, ShRgb};

use crate::project::NORMAL_ERROR_FLOOR;
use crate::settings::Anchor;

/// The fit's errors against E_N and the SH (see the module docs, "Anchored at the normal").
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AnchorStats {
    /// The setting the layers were fitted with.
    pub anchor: Anchor,
    /// Texels in the error at the normal (valid, finite E_N >= 0 above the floor).
    pub measured_texels: u64,
    /// The unanchored fit at the filtered direction.
    pub before: FitErrors,
    /// The fit written to the layers (equal to `before` with [`Anchor::None`]).
    pub after: FitErrors,
    /// Valid texels whose anchor was rejected in some channel because E_N was negative there
    /// (that channel fitted unanchored). Only counted with [`Anchor::Normal`].
    pub rejected_negative: u64,
    /// Valid texels whose anchor was rejected because some channel of E_N was NaN or infinite.
    pub rejected_non_finite: u64,
}

/// Errors of one fit over a page.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FitErrors {
    /// Mean over the measured texels of err_N (relative error at the normal).
    pub normal_mean: f64,
    /// Largest err_N.
    pub normal_max: f64,
    /// err_H: relative RMS against the SH irradiance over the texels' hemispheres.
    pub hemisphere: f64,
}

/// One texel's part of [`AnchorStats`].
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct TexelAnchor {
    /// E_N is finite and >= 0 in every channel: the texel can be measured.
    measurable: bool,
    /// |E_N| (RGB norm).
    e_norm: f64,
    /// |I(N) - E_N| of the unanchored and of the written fit.
    normal_before: f64,
    normal_after: f64,
    /// sum_c int_H (I - E)^2 of both fits, and sum_c int_H E^2.
    hemi_before: f64,
    hemi_after: f64,
    hemi_den: f64,
    rejected_negative: bool,
    rejected_non_finite: bool,
}

/// int_H(N) E_c^2 per channel for the irradiance SH `irradiance` (exact: see the module docs).
fn hemisphere_square_integral(irradiance: &ShRgb, normal: DVec3) -> [f64; 3] {
    // Gauss-Legendre on t = n . N in [0, 1], 3 nodes: exact for degree 5.
    let r = 0.5 * (0.6f64).sqrt();
    let nodes = [
        (0.5 - r, 5.0 / 18.0),
        (0.5, 8.0 / 18.0),
        (0.5 + r, 5.0 / 18.0),
    ];
    const AZIMUTHS: usize = 5;
    let (u, v) = normal.any_orthonormal_pair();
    let w_phi = std::f64::consts::TAU / AZIMUTHS as f64;
    let mut out = [0.0f64; 3];
    for (t, w) in nodes {
        let s = (1.0 - t * t).sqrt();
        for j in 0..AZIMUTHS {
            let (sp, cp) = (w_phi * j as f64).sin_cos();
            let n = t * normal + s * (cp * u + sp * v);
            let e = irradiance.eval(n.as_vec3());
            for c in 0..3 {
                out[c] += w * w_phi * f64::from(e[c]).powi(2);
            }
        }
    }
    out
}

impl TexelAnchor {
    pub(crate) fn new(
        fitter: &Fitter,
        sh: &ShRgb,
        normal: Vec3,
        e: [f32; 3],
        before: &FitReport,
        after: &FitReport,
        anchored: bool,
    ) -> Self {
        let finite = e.iter().all(|v| v.is_finite());
        let negative = finite && e.iter().any(|&v| v < 0.0);
        let rejected = anchored && after.flags.contains(FitFlags::ANCHOR_REJECTED);
        let at_normal = |r: &FitReport| -> f64 {
            let i = r.value.eval(normal);
            (0..3)
                .map(|c| (f64::from(i[c]) - f64::from(e[c])).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        // Both fits share L (the anchor changes the terms, not the direction).
        let (clean, _) = sh.sanitized();
        let irradiance = clean.convolve_irradiance();
        let m = fitter.moments(normal, before.value.direction, FitDomain::Hemisphere);
        let e2 = hemisphere_square_integral(&irradiance, normal.as_dvec3().normalize());
        let (mut hemi_before, mut hemi_after, mut hemi_den) = (0.0, 0.0, 0.0);
        for (c, &e2c) in e2.iter().enumerate() {
            let (mut r0, mut r1) = (0.0f64, 0.0f64);
            for ((coeff, b0), b1) in irradiance.coeffs.iter().zip(&m.b0).zip(&m.b1) {
                let ek = f64::from(coeff[c]);
                r0 += ek * b0;
                r1 += ek * b1;
            }
            let objective = |r: &FitReport| -> f64 {
                let (a, b) = (
                    f64::from(r.value.ambient[c]),
                    f64::from(r.value.directional[c]),
                );
                let f =
                    a * a * m.m0 + 2.0 * a * b * m.m1 + b * b * m.m2 - 2.0 * a * r0 - 2.0 * b * r1
                        + e2c;
                f.max(0.0)
            };
            hemi_before += objective(before);
            hemi_after += objective(after);
            hemi_den += e2c;
        }
        TexelAnchor {
            measurable: finite && !negative,
            e_norm: e.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>().sqrt(),
            normal_before: at_normal(before),
            normal_after: at_normal(after),
            hemi_before,
            hemi_after,
            hemi_den,
            rejected_negative: rejected && negative,
            rejected_non_finite: rejected && !finite,
        }
    }
}

/// Sums the texels' diagnostics in texel order (see the module docs).
pub(crate) fn anchor_stats(anchor: Anchor, texels: &[TexelAnchor]) -> AnchorStats {
    let mut stats = AnchorStats {
        anchor,
        ..AnchorStats::default()
    };
    let (mut sum_e, mut count) = (0.0f64, 0u64);
    for t in texels.iter().filter(|t| t.measurable) {
        sum_e += t.e_norm;
        count += 1;
    }
    let floor = if count > 0 {
        NORMAL_ERROR_FLOOR * sum_e / count as f64
    } else {
        0.0
    };
    let (mut hb, mut ha, mut hd) = (0.0f64, 0.0f64, 0.0f64);
    for t in texels {
        stats.rejected_negative += t.rejected_negative as u64;
        stats.rejected_non_finite += t.rejected_non_finite as u64;
        hb += t.hemi_before;
        ha += t.hemi_after;
        hd += t.hemi_den;
        if t.measurable && t.e_norm > floor {
            stats.measured_texels += 1;
            let (b, a) = (t.normal_before / t.e_norm, t.normal_after / t.e_norm);
            stats.before.normal_mean += b;
            stats.after.normal_mean += a;
            stats.before.normal_max = stats.before.normal_max.max(b);
            stats.after.normal_max = stats.after.normal_max.max(a);
        }
    }
    if stats.measured_texels > 0 {
        stats.before.normal_mean /= stats.measured_texels as f64;
        stats.after.normal_mean /= stats.measured_texels as f64;
    }
    let rel = |num: f64| if hd > 0.0 { (num / hd).sqrt() } else { 0.0 };
    stats.before.hemisphere = rel(hb);
    stats.after.hemisphere = rel(ha);
    stats
}
