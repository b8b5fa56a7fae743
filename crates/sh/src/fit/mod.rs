//! The ambient + directional fit: SH irradiance to `I(n) = C_amb + C_dir max(n . L, 0)`.
//!
//! # Definition
//!
//! Per texel with unit normal N, unit direction L and per RGB channel, with E(n) the SH
//! irradiance (see `irradiance`) and h(n) = max(n . L, 0), choose a = C_amb, b = C_dir minimizing
//!
//! ```text
//!   F(a, b) = integral_D (a + b h(n) - E(n))^2 dω        subject to a >= 0, b >= 0,
//! ```
//!
//! over the domain D = the hemisphere H(N) = {n . N >= 0} (default) or the whole sphere. The
//! normal equations are the 2x2 system
//!
//! ```text
//!   [ m0  m1 ] [a]   [ r0 ]      m0 = integral_D 1,   m1 = integral_D h,   m2 = integral_D h^2,
//!   [ m1  m2 ] [b] = [ r1 ],     r0 = integral_D E,   r1 = integral_D E h.
//! ```
//!
//! Since E = sum_k e_k Y_k (e_k = A_l L_k), r0 = sum_k e_k b0_k and r1 = sum_k e_k b1_k with the
//! geometric moments b0_k = integral_D Y_k and b1_k = integral_D Y_k h ([`Moments`]): one set of
//! moments per (N, L) serves all three channels and the refinement.
//!
//! Sphere: m0 = 4 pi, m1 = pi, m2 = 2 pi / 3, b0 = (sqrt(4 pi), 0, ..), b1 = the clamped-cosine
//! lobe about L (exact by orthonormality, E being band-limited). Solving gives the closed form
//! C_dir = 1.6 E_1(L) + 0.6 E_2(L), C_amb = E_0 - 0.4 E_1(L) - 0.15 E_2(L).
//!
//! Hemisphere: m0 = 2 pi and b0 = the hemisphere cap about N (closed form, see `lobes`). The
//! h-weighted moments live on the lune H(N) ∩ H(L), where h is a smooth polynomial. In the frame
//! with pole A = N x L / |N x L|, U = N, V = (L - (N . L) N) / |..|, and g the angle from N to L,
//!
//! ```text
//!   n = cos(beta) A + sin(beta) (cos(phi) U + sin(phi) V),    dω = sin(beta) dbeta dphi,
//!   lune = { beta in [0, pi], phi in [g - pi/2, pi/2] },      h = sin(beta) cos(phi - g),
//! ```
//!
//! so both boundaries of the lune are coordinate lines and the integrands (trigonometric
//! polynomials of degree <= 4 in beta and <= 3 in phi) are smooth on the whole rule: a product
//! Gauss–Legendre rule of order Q in beta and in phi converges exponentially, including L far from
//! N (g up to pi). The order is fixed per [`Fitter`] ([`Fitter::DEFAULT_ORDER`]; a test shows that
//! doubling it changes fitted coefficients by far less than 1e-6 relative). A rule about N in
//! (cos theta, phi) would instead cross the kink of h and converge only like Q^-2.
//!
//! # Bounds (KKT)
//!
//! F is a convex quadratic, so its minimizer over the quadrant a, b >= 0 is either the
//! unconstrained solution (when it is feasible) or the best of the minimizers on the faces
//! {b = 0}: a = max(r0 / m0, 0) and {a = 0}: b = max(r1 / m2, 0); the fit takes the one with the
//! lowest F (ties go to the ambient-only face). With no bound active the a-equation says
//! integral_D (a + b h - E) = 0: the model keeps the mean irradiance over D exactly. When a bound
//! is active the mean is no longer preserved (ambient-only keeps it when r0 >= 0; directional-only
//! does not). If L has no support on D (L = -N on the hemisphere: the lune is empty, m2 = 0) or
//! the Gram matrix is singular to 1e-12 relative, the directional term is 0 and the ambient term is
//! the clamped mean.
//!
//! # Anchored at the normal
//!
//! [`Fitter::fit_anchored`] adds the equality a + b c = E_N, with c = max(N . L, 0) and E_N the
//! texel's own irradiance at its normal (an unbiased estimate from the bake, not the band-limited
//! SH value), so the pair is exact where a flat surface samples it. Eliminating a = E_N - b c
//! leaves a convex quadratic in b alone:
//!
//! ```text
//!   F(b) = F(E_N - b c, b),   F'(b) = 0  at  b* = (r1 - c r0 - E_N (m1 - c m0)) / d,
//!   d = m2 - 2 c m1 + c^2 m0 = integral_D (h - c)^2 >= 0,
//! ```
//!
//! and the bounds a >= 0, b >= 0 become the interval b in [0, E_N / c] (b >= 0 only when
//! c = 0), which is never empty since E_N >= 0: b = clamp(b*, 0, E_N / c) is the constrained
//! optimum (a 1-D convex problem) and the equality holds exactly in every case. With d = 0 (h
//! constant on D, e.g. L with no support) b = 0 and a = E_N. A bound and the equality can only
//! conflict for E_N < 0 or not finite, which no estimate of non-negative radiance produces: such
//! a channel drops the anchor and is fitted unanchored ([`FitFlags::ANCHOR_REJECTED`]).
//!
//! # An exact lobe beside the SH
//!
//! A sun or a small lamp is what L2 SH carries worst (its band-limited irradiance at 60 degrees
//! is 7.8% under the cosine law). Where the bake recorded such a light apart from the rest,
//! [`Fitter::fit_with_lobe`] fits the pair to `E(n) + s max(n . l, 0)`: the SH irradiance of the
//! rest plus the light's exact clamped cosine (strength `s` per channel, direction `l`), not its
//! band limit. The target is linear, so only r0 and r1 change:
//!
//! ```text
//!   r0 += s integral_D max(n . l, 0)                (pi, or pi (1 + N . l) / 2 on the hemisphere)
//!   r1 += s J,   J = integral_D max(n . l, 0) max(n . L, 0)
//! ```
//!
//! With L = l (the pair's direction on the light), J is m2: the lobe is then held exactly
//! (`C_dir` gains `s`, nothing leaks into the ambient term). For L != l, J on the sphere is the
//! closed form `2/3 ((pi - g) cos(g) + sin(g))` (g the angle between l and L); on the
//! hemisphere it is integrated on the lune of (N, L): exactly along each meridian (the kink of
//! max(n . l, 0) is where p cos(beta) + q sin(beta) changes sign, and the antiderivatives are
//! closed), by Gauss-Legendre of order [`LOBE_ORDER`] across the meridians (a test bounds the
//! error at 1e-4 of m2).
//!
//! # Degenerate input
//!
//! - NaN or infinite SH coefficients are replaced by 0 ([`FitFlags::NON_FINITE_INPUT`]).
//! - A normal that cannot be normalized: the sphere domain is used ([`FitFlags::INVALID_NORMAL`]).
//! - A direction that cannot be normalized: the normal is used, or +Y (glTF up) without a valid
//!   normal ([`FitFlags::INVALID_DIRECTION`]).
//! - Negative irradiance from ringing is fitted as it is; the bounds keep outputs >= 0.
//! - Outputs are finite f32: values beyond f32::MAX are clamped ([`FitFlags::OUTPUT_CLAMPED`]).
//!
//! All-zero SH fits to zero ambient and directional with no flag.
//!
//! # Why this representation?
//!
//! The talk's runtime model is cheap, artist-readable and works with normal maps; the SH the bake
//! produces has more information than it can hold, so we pick the pair that reproduces the SH
//! irradiance best over the normals a surface can actually show (its hemisphere; a normal map
//! rarely points below the surface), which is where errors are visible. Moments are shared by the
//! channels. The product rule is separable (a node is cos(beta) A + sin(beta) u(phi), and the
//! integrands are polynomials in the node): the Q^2-node sums factor into constants over the beta
//! nodes (precomputed) times sums over the Q phi nodes, so a hemisphere fit costs about 30 flops
//! and one sin/cos per phi node plus a few dozen flops per channel (a few hundred in all).
//!
//! # References
//!
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013 (the model).
//! - C. L. Lawson, R. J. Hanson, "Solving Least Squares Problems", 1974, ch. 23 (NNLS / KKT).

use crate::basis::{COEFFS, K00, K1, K2A, K20, K22, basis_f64, rotate_zonal, unit_or_zero};
use crate::coeffs::{REC709_LUMINANCE, ShRgb, convolve};
use crate::error::Error;
use crate::irradiance;
use crate::lobes::{cap_zonal, clamped_cosine_zonal};
use crate::quadrature::GaussLegendre;
use glam::{DVec3, Vec3};
use std::f64::consts::{FRAC_PI_2, PI};

mod channel;
mod lune;

use channel::{ChannelFit, solve_anchored, solve_channel, target_moments, to_output};
use lune::{Lune, clamped_sin2_integral};

/// Where the fit measures its error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FitDomain {
    /// The hemisphere of normals about the texel normal (the default).
    #[default]
    Hemisphere,
    /// The whole sphere of normals (the brief's closed form, with the bounds).
    Sphere,
}

/// One texel's runtime lighting: `I(n) = ambient + directional * max(n . direction, 0)` per RGB
/// channel (see also `runtime`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AmbientDirectional {
    /// C_amb per channel, >= 0 (irradiance units).
    pub ambient: [f32; 3],
    /// C_dir per channel, >= 0 (irradiance per unit cosine).
    pub directional: [f32; 3],
    /// L: unit direction towards the dominant light.
    pub direction: Vec3,
}

/// Which bound was active in one channel's fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Bound {
    /// No bound active: the unconstrained least-squares solution (keeps the mean irradiance).
    #[default]
    Free,
    /// C_dir was clamped to 0 (ambient-only face).
    DirectionalZero,
    /// C_amb was clamped to 0 (directional-only face).
    AmbientZero,
    /// Both are 0 (the irradiance has no positive part the model can represent).
    BothZero,
}

/// What happened during a fit, as bits (combine with `|`, test with [`FitFlags::contains`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FitFlags(u8);

impl FitFlags {
    /// Nothing unusual.
    pub const NONE: FitFlags = FitFlags(0);
    /// Some SH coefficient was NaN or infinite and was replaced by 0.
    pub const NON_FINITE_INPUT: FitFlags = FitFlags(1);
    /// The normal could not be normalized; the sphere domain was used.
    pub const INVALID_NORMAL: FitFlags = FitFlags(2);
    /// The direction could not be normalized; the normal (or +Y) was used.
    pub const INVALID_DIRECTION: FitFlags = FitFlags(4);
    /// The direction has no support on the domain (e.g. L = -N on the hemisphere): C_dir = 0.
    pub const NO_DIRECTIONAL_SUPPORT: FitFlags = FitFlags(8);
    /// Some bound was active in some channel (see [`FitReport::bounds`]).
    pub const BOUND_ACTIVE: FitFlags = FitFlags(16);
    /// Some output exceeded f32::MAX and was clamped to it.
    pub const OUTPUT_CLAMPED: FitFlags = FitFlags(32);
    /// An anchored fit got a negative or non-finite anchor in some channel and fitted that
    /// channel without it.
    pub const ANCHOR_REJECTED: FitFlags = FitFlags(64);

    /// The raw bits.
    pub fn bits(self) -> u8 {
        self.0
    }

    /// True when every bit of `other` is set in `self`.
    pub fn contains(self, other: FitFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// True when no bit is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
}

impl std::ops::BitOr for FitFlags {
    type Output = FitFlags;
    fn bitor(self, rhs: FitFlags) -> FitFlags {
        FitFlags(self.0 | rhs.0)
    }
}

impl std::ops::BitOrAssign for FitFlags {
    fn bitor_assign(&mut self, rhs: FitFlags) {
        self.0 |= rhs.0;
    }
}

/// A fit with its diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FitReport {
    /// The fitted texel.
    pub value: AmbientDirectional,
    /// What happened (degenerate input, bounds).
    pub flags: FitFlags,
    /// The active bound per channel.
    pub bounds: [Bound; 3],
}

/// The geometric moments of one (domain, N, L): see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// m0 = integral_D 1.
    pub m0: f64,
    /// m1 = integral_D h.
    pub m1: f64,
    /// m2 = integral_D h^2.
    pub m2: f64,
    /// b0_k = integral_D Y_k.
    pub b0: [f64; COEFFS],
    /// b1_k = integral_D Y_k h.
    pub b1: [f64; COEFFS],
}

/// The order of the lune rule for the lobe product J when the pair's direction is not the
/// lobe's (see "An exact lobe beside the SH").
pub const LOBE_ORDER: usize = 32;

/// An exact clamped-cosine lobe for [`Fitter::fit_with_lobe`]: irradiance
/// `strength max(n . direction, 0)` per channel (a delta light of that visible strength).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lobe {
    /// Unit direction towards the light.
    pub direction: Vec3,
    /// Irradiance on a surface facing the light, per RGB channel (>= 0).
    pub strength: [f32; 3],
}

/// Settings of the direction refinement ([`Fitter::refine_direction`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refinement {
    /// Most fits evaluated (the start counts as one).
    pub max_evaluations: u32,
    /// First step of the pattern search, radians.
    pub initial_step: f64,
    /// The search stops when the step falls below this, radians.
    pub min_step: f64,
}

impl Refinement {
    /// A quick search: 24 evaluations, steps from 0.2 rad down to 0.01 rad.
    pub const fn fast() -> Self {
        Self {
            max_evaluations: 24,
            initial_step: 0.2,
            min_step: 0.01,
        }
    }

    /// The default: 48 evaluations, steps from 0.25 rad down to 0.002 rad (0.1 degree).
    pub const fn standard() -> Self {
        Self {
            max_evaluations: 48,
            initial_step: 0.25,
            min_step: 0.002,
        }
    }
}

impl Default for Refinement {
    fn default() -> Self {
        Self::standard()
    }
}

/// S_pq = sum_i w_i sin(beta_i) cos(beta_i)^p sin(beta_i)^q over the beta nodes of the lune rule.
///
/// A node of the product rule is n = cos(beta) A + sin(beta) u(phi) with h = sin(beta) h(phi),
/// so every moment the fit needs (sums of W h, W h^2, W h n, W h n n^T over the Q^2 nodes)
/// factors into these constants times sums over the Q phi nodes alone: the product rule costs
/// O(Q) per fit, with the same result as the double loop up to rounding.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct BetaSums {
    s01: f64,
    s02: f64,
    s11: f64,
    s21: f64,
    s12: f64,
    s03: f64,
}

/// The fitter: holds the fixed lune quadrature (the phi nodes and weights, and the beta sums that
/// the separable product rule needs), so a hemisphere fit costs one pass over `order` phi nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Fitter {
    order: usize,
    /// Sums over the beta nodes of the rule (see [`BetaSums`]).
    beta_sums: BetaSums,
    /// (x, weight) for x in [0, 1]; phi = g - pi/2 + (pi - g) x.
    phi: Vec<(f64, f64)>,
    /// The [`LOBE_ORDER`] rule in phi for J: (x, weight) as `phi`.
    lobe_phi: Vec<(f64, f64)>,
}

impl Default for Fitter {
    fn default() -> Self {
        Self::new()
    }
}

/// Fit one texel with a default [`Fitter`] (builds the quadrature; reuse a `Fitter` for many).
pub fn fit(sh: &ShRgb, normal: Vec3, direction: Vec3, domain: FitDomain) -> AmbientDirectional {
    Fitter::new().fit(sh, normal, direction, domain)
}

/// The sphere-domain closed form without bounds, per channel: (C_amb, C_dir) =
/// (E_0 - 0.4 E_1(L) - 0.15 E_2(L), 1.6 E_1(L) + 0.6 E_2(L)), computed from the band split.
pub fn sphere_closed_form(sh: &ShRgb, direction: Vec3) -> ([f32; 3], [f32; 3]) {
    let y = basis_f64(unit_or_zero(direction));
    let mut amb = [0.0; 3];
    let mut dir = [0.0; 3];
    for c in 0..3 {
        let [e0, e1, e2] = irradiance::bands_f64(&sh.channel_f64(c), &y);
        amb[c] = (e0 - 0.4 * e1 - 0.15 * e2) as f32;
        dir[c] = (1.6 * e1 + 0.6 * e2) as f32;
    }
    (amb, dir)
}

impl Fitter {
    /// The default quadrature order Q (Q^2 = 100 lune nodes); see the convergence test.
    pub const DEFAULT_ORDER: usize = 10;

    /// A fitter with [`Self::DEFAULT_ORDER`].
    pub fn new() -> Self {
        match Self::with_order(Self::DEFAULT_ORDER) {
            Ok(f) => f,
            Err(_) => unreachable!("the default order is in range"),
        }
    }

    /// A fitter whose lune rule has `order` Gauss–Legendre nodes in each of beta and phi
    /// (1..=`quadrature::MAX_ORDER`).
    pub fn with_order(order: usize) -> Result<Self, Error> {
        let gl = GaussLegendre::new(order)?;
        let mut beta_sums = BetaSums::default();
        for (b, w) in gl.on_interval(0.0, PI) {
            let (s, c) = b.sin_cos();
            let w = w * s; // the area element sin(beta)
            beta_sums.s01 += w * s;
            beta_sums.s02 += w * s * s;
            beta_sums.s11 += w * c * s;
            beta_sums.s21 += w * c * c * s;
            beta_sums.s12 += w * c * s * s;
            beta_sums.s03 += w * s * s * s;
        }
        let phi = gl.on_interval(0.0, 1.0).collect();
        let lobe = GaussLegendre::new(LOBE_ORDER)?;
        Ok(Self {
            order,
            beta_sums,
            phi,
            lobe_phi: lobe.on_interval(0.0, 1.0).collect(),
        })
    }

    /// The quadrature order Q.
    pub fn order(&self) -> usize {
        self.order
    }

    /// The geometric moments for unit `normal` and `direction` on `domain` (both are assumed
    /// unit; they are not validated here).
    pub fn moments(&self, normal: Vec3, direction: Vec3, domain: FitDomain) -> Moments {
        self.moments_f64(normal.as_dvec3(), direction.as_dvec3(), domain)
    }

    fn moments_f64(&self, n: DVec3, l: DVec3, domain: FitDomain) -> Moments {
        match domain {
            FitDomain::Sphere => {
                let mut b0 = [0.0; COEFFS];
                b0[0] = (4.0 * PI).sqrt();
                Moments {
                    m0: 4.0 * PI,
                    m1: PI,
                    m2: 2.0 * PI / 3.0,
                    b0,
                    b1: rotate_zonal(clamped_cosine_zonal(), l),
                }
            }
            FitDomain::Hemisphere => self.hemisphere_moments(n, l),
        }
    }

    fn hemisphere_moments(&self, n: DVec3, l: DVec3) -> Moments {
        let Lune {
            cos_g,
            sin_g,
            g,
            v,
            a,
            width,
        } = Lune::new(n, l);
        // phi sums of the product rule: P0 = sum w h, P2 = sum w h^2, V = sum w h u,
        // M = sum w h u u^T, with u = cos(phi) N + sin(phi) V the in-plane part of the node.
        let (mut p0, mut p2) = (0.0, 0.0);
        let mut vv = DVec3::ZERO;
        let mut mm = [0.0; 6]; // xx, yy, zz, xy, yz, xz
        if width > 0.0 {
            for &(x, wx) in &self.phi {
                let phi = g - FRAC_PI_2 + width * x;
                let (s_phi, c_phi) = phi.sin_cos();
                let h = c_phi * cos_g + s_phi * sin_g; // cos(phi - g)
                let u = c_phi * n + s_phi * v;
                let wh = wx * width * h;
                p0 += wh;
                p2 += wh * h;
                vv += wh * u;
                mm[0] += wh * u.x * u.x;
                mm[1] += wh * u.y * u.y;
                mm[2] += wh * u.z * u.z;
                mm[3] += wh * u.x * u.y;
                mm[4] += wh * u.y * u.z;
                mm[5] += wh * u.x * u.z;
            }
        }
        let s = &self.beta_sums;
        let m1 = s.s01 * p0;
        let m2 = s.s02 * p2;
        // T1 = sum W h n and T2 = sum W h n n^T over all Q^2 nodes, by separating the sums.
        let t1 = s.s11 * p0 * a + s.s02 * vv;
        let t2 = |i: usize, j: usize| {
            let (ai, aj, vi, vj) = (a[i], a[j], vv[i], vv[j]);
            let m = match (i, j) {
                (0, 0) => mm[0],
                (1, 1) => mm[1],
                (2, 2) => mm[2],
                (0, 1) | (1, 0) => mm[3],
                (1, 2) | (2, 1) => mm[4],
                _ => mm[5],
            };
            s.s21 * p0 * ai * aj + s.s12 * (ai * vj + vi * aj) + s.s03 * m
        };
        // b1_k = sum W h Y_k(n): Y_k is the polynomial of `basis_f64`, applied to T1 and T2.
        let b1 = [
            K00 * m1,
            K1 * t1.y,
            K1 * t1.z,
            K1 * t1.x,
            K2A * t2(0, 1),
            K2A * t2(1, 2),
            K20 * (3.0 * t2(2, 2) - m1),
            K2A * t2(0, 2),
            K22 * (t2(0, 0) - t2(1, 1)),
        ];
        Moments {
            m0: 2.0 * PI,
            m1,
            m2,
            b0: rotate_zonal(cap_zonal(0.0), n),
            b1,
        }
    }

    /// Fit one texel (see the module docs); the flags are dropped.
    pub fn fit(
        &self,
        sh: &ShRgb,
        normal: Vec3,
        direction: Vec3,
        domain: FitDomain,
    ) -> AmbientDirectional {
        self.fit_report(sh, normal, direction, domain).value
    }

    /// Fit one texel and report what happened.
    pub fn fit_report(
        &self,
        sh: &ShRgb,
        normal: Vec3,
        direction: Vec3,
        domain: FitDomain,
    ) -> FitReport {
        let prepared = Prepared::new(sh, normal, direction, domain);
        let moments = self.moments_f64(prepared.normal, prepared.direction, prepared.domain);
        assemble(&prepared, prepared.flags, |c| {
            solve_channel(&moments, target_moments(&moments, &prepared.irradiance[c]))
        })
    }

    /// Fit one texel with the value at the normal held: `ambient + directional * max(N . L, 0)`
    /// equals `anchor` (the texel's irradiance at its normal, per channel) exactly, and the
    /// error over `domain` is the least such a pair allows (see "Anchored at the normal").
    pub fn fit_anchored(
        &self,
        sh: &ShRgb,
        normal: Vec3,
        direction: Vec3,
        domain: FitDomain,
        anchor: [f32; 3],
    ) -> FitReport {
        let prepared = Prepared::new(sh, normal, direction, domain);
        self.fit_prepared(&prepared, None, Some(anchor))
    }

    /// Fit one texel to the SH irradiance of `sh` plus the exact lobe `lobe` (see "An exact lobe
    /// beside the SH"), held at the normal to `anchor` when it is given (as
    /// [`Self::fit_anchored`]). A lobe whose direction cannot be normalized or whose strength is
    /// not finite and >= 0 is left out ([`FitFlags::NON_FINITE_INPUT`]).
    pub fn fit_with_lobe(
        &self,
        sh: &ShRgb,
        lobe: Lobe,
        normal: Vec3,
        direction: Vec3,
        domain: FitDomain,
        anchor: Option<[f32; 3]>,
    ) -> FitReport {
        let mut prepared = Prepared::new(sh, normal, direction, domain);
        let l = unit_or_zero(lobe.direction);
        let usable = l != DVec3::ZERO && lobe.strength.iter().all(|s| s.is_finite() && *s >= 0.0);
        if !usable {
            prepared.flags |= FitFlags::NON_FINITE_INPUT;
        }
        let lobe = usable.then(|| (l, lobe.strength.map(f64::from)));
        self.fit_prepared(&prepared, lobe, anchor)
    }

    /// The fit of `prepared` with an optional lobe (unit direction, strengths) and anchor.
    fn fit_prepared(
        &self,
        prepared: &Prepared,
        lobe: Option<(DVec3, [f64; 3])>,
        anchor: Option<[f32; 3]>,
    ) -> FitReport {
        let (n, dir, domain) = (prepared.normal, prepared.direction, prepared.domain);
        let moments = self.moments_f64(n, dir, domain);
        // The lobe's part of r0 and r1 per unit strength.
        let lobe = lobe.map(|(l, s)| {
            // m1 of (N, l): the sphere's pi, or the hemisphere's closed form pi (1 + N . l) / 2
            // (a hemisphere of unit radiance seen at angle g gives pi (1 + cos g) / 2).
            let r0 = match domain {
                FitDomain::Sphere => PI,
                FitDomain::Hemisphere => PI * (1.0 + n.dot(l).clamp(-1.0, 1.0)) / 2.0,
            };
            let j = if l == dir {
                moments.m2
            } else {
                self.lobe_product(n, l, dir, domain)
            };
            (r0, j, s)
        });
        let c = n.dot(dir).max(0.0);
        let usable = anchor.map(|a| a.map(|e| e.is_finite() && e >= 0.0));
        let mut flags = prepared.flags;
        if usable.is_some_and(|u| u.contains(&false)) {
            flags |= FitFlags::ANCHOR_REJECTED;
        }
        assemble(prepared, flags, |ch| {
            let (mut r0, mut r1) = target_moments(&moments, &prepared.irradiance[ch]);
            if let Some((l0, j, s)) = lobe {
                r0 += s[ch] * l0;
                r1 += s[ch] * j;
            }
            match (anchor, usable) {
                (Some(a), Some(u)) if u[ch] => {
                    solve_anchored(&moments, (r0, r1), c, f64::from(a[ch]))
                }
                _ => solve_channel(&moments, (r0, r1)),
            }
        })
    }

    /// J = integral_D max(n . l, 0) max(n . L, 0) for unit `n` (normal), `l` (lobe), `dir` (L):
    /// the sphere's closed form, or the hemisphere's lune rule of (N, L) at [`LOBE_ORDER`].
    pub fn lobe_product(&self, n: DVec3, l: DVec3, dir: DVec3, domain: FitDomain) -> f64 {
        if domain == FitDomain::Sphere {
            let g = l.dot(dir).clamp(-1.0, 1.0).acos();
            return 2.0 / 3.0 * ((PI - g) * g.cos() + g.sin());
        }
        let Lune {
            cos_g,
            sin_g,
            g,
            v,
            a,
            width,
        } = Lune::new(n, dir);
        if width <= 0.0 {
            return 0.0;
        }
        let al = a.dot(l);
        let mut j = 0.0;
        for &(x, wx) in &self.lobe_phi {
            let phi = g - FRAC_PI_2 + width * x;
            let (s_phi, c_phi) = phi.sin_cos();
            let h_phi = c_phi * cos_g + s_phi * sin_g;
            let ul = (c_phi * n + s_phi * v).dot(l);
            j += wx * width * h_phi * clamped_sin2_integral(al, ul);
        }
        j
    }

    /// The luminance-weighted objective the refinement minimizes at `direction`: sum over RGB of
    /// w_c (F_c(a_c, b_c) - integral_D E_c^2) at the bounded optimum, i.e. the fit's squared error
    /// minus a term that does not depend on the direction (lower is better). Inputs are
    /// sanitized like [`Self::fit_report`].
    pub fn objective(&self, sh: &ShRgb, normal: Vec3, direction: Vec3, domain: FitDomain) -> f64 {
        let p = Prepared::new(sh, normal, direction, domain);
        self.objective_prepared(&p, p.direction)
    }

    fn objective_prepared(&self, p: &Prepared, l: DVec3) -> f64 {
        let m = self.moments_f64(p.normal, l, p.domain);
        let mut j = 0.0;
        for c in 0..3 {
            let s = solve_channel(&m, target_moments(&m, &p.irradiance[c]));
            j += REC709_LUMINANCE[c] as f64 * s.objective;
        }
        j
    }

    /// Refine `start` by a pattern search on the sphere that lowers [`Self::objective`]:
    /// from the current direction L try the four points at angle `step` along +-u, +-v (an
    /// orthonormal tangent pair at L), move to the best one that strictly improves, and halve the
    /// step when none does; stop after `max_evaluations` fits or when the step falls below
    /// `min_step`. Only strict improvements are accepted, so the result's objective is never
    /// higher than the start's. Deterministic (a fixed sequence of candidates). A start that
    /// cannot be normalized is replaced like in [`Self::fit_report`].
    pub fn refine_direction(
        &self,
        sh: &ShRgb,
        normal: Vec3,
        start: Vec3,
        domain: FitDomain,
        settings: Refinement,
    ) -> Vec3 {
        let p = Prepared::new(sh, normal, start, domain);
        let mut l = p.direction;
        let mut best = self.objective_prepared(&p, l);
        let mut evaluations = 1;
        let mut step = settings.initial_step;
        while evaluations < settings.max_evaluations
            && step >= settings.min_step
            && step.is_finite()
        {
            let (u, v) = l.any_orthonormal_pair();
            let (s, c) = step.sin_cos();
            let mut moved = None;
            for t in [u, -u, v, -v] {
                if evaluations >= settings.max_evaluations {
                    break;
                }
                let cand = (c * l + s * t).normalize();
                let j = self.objective_prepared(&p, cand);
                evaluations += 1;
                if j < best {
                    best = j;
                    moved = Some(cand);
                }
            }
            match moved {
                Some(cand) => l = cand,
                None => step *= 0.5,
            }
        }
        l.as_vec3()
    }

    /// Dominant direction (see `direction`), optionally refined, then the fit.
    pub fn fit_dominant(
        &self,
        sh: &ShRgb,
        normal: Vec3,
        domain: FitDomain,
        refinement: Option<Refinement>,
    ) -> FitReport {
        let start = crate::direction::dominant_direction(sh, normal);
        let l = match refinement {
            Some(r) => self.refine_direction(sh, normal, start, domain, r),
            None => start,
        };
        self.fit_report(sh, normal, l, domain)
    }
}

/// Sanitized inputs of one fit: unit normal and direction (f64), domain actually used, and the
/// irradiance coefficients per channel.
struct Prepared {
    normal: DVec3,
    direction: DVec3,
    domain: FitDomain,
    irradiance: [[f64; COEFFS]; 3],
    flags: FitFlags,
}

impl Prepared {
    fn new(sh: &ShRgb, normal: Vec3, direction: Vec3, domain: FitDomain) -> Self {
        let mut flags = FitFlags::NONE;
        let (sh, replaced) = sh.sanitized();
        if replaced {
            flags |= FitFlags::NON_FINITE_INPUT;
        }
        let mut n = unit_or_zero(normal);
        let mut domain = domain;
        if n == DVec3::ZERO {
            flags |= FitFlags::INVALID_NORMAL;
            domain = FitDomain::Sphere;
        }
        let mut l = unit_or_zero(direction);
        if l == DVec3::ZERO {
            flags |= FitFlags::INVALID_DIRECTION;
            l = if n == DVec3::ZERO { DVec3::Y } else { n };
        }
        if n == DVec3::ZERO {
            n = l;
        }
        let irradiance = [0, 1, 2].map(|c| convolve(&sh.channel_f64(c)));
        Self {
            normal: n,
            direction: l,
            domain,
            irradiance,
            flags,
        }
    }
}

/// The report of a fit whose channel `c` is solved by `solve(c)`: bounds and flags collected,
/// outputs made finite f32.
fn assemble(
    prepared: &Prepared,
    mut flags: FitFlags,
    solve: impl Fn(usize) -> ChannelFit,
) -> FitReport {
    let mut report = FitReport::default();
    let mut ambient = [0.0; 3];
    let mut directional = [0.0; 3];
    for c in 0..3 {
        let sol = solve(c);
        if sol.unsupported {
            flags |= FitFlags::NO_DIRECTIONAL_SUPPORT;
        }
        if sol.bound != Bound::Free {
            flags |= FitFlags::BOUND_ACTIVE;
        }
        report.bounds[c] = sol.bound;
        ambient[c] = to_output(sol.a, &mut flags);
        directional[c] = to_output(sol.b, &mut flags);
    }
    report.value = AmbientDirectional {
        ambient,
        directional,
        direction: prepared.direction.as_vec3(),
    };
    report.flags = flags;
    report
}
