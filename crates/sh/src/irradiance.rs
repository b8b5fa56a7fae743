//! Irradiance from radiance SH: the cosine convolution and its band split.
//!
//! # Definition
//!
//! For radiance L(ω) = sum_lm L_lm Y_lm(ω), the irradiance at a surface with normal n is
//!
//! ```text
//!   E(n) = integral L(ω) max(n . ω, 0) dω = sum_l A_l sum_m L_lm Y_lm(n),
//!   A_0 = pi,  A_1 = 2 pi / 3,  A_2 = pi / 4        (A_l = sqrt(4 pi / (2l + 1)) z_l of the
//!                                                    clamped cosine, see `lobes`),
//! ```
//!
//! by the Funk–Hecke theorem. The band split names the three parts of that sum:
//!
//! ```text
//!   E_0      = A_0 L_00 Y_00                  (constant: the L0 part)
//!   E_1(n)   = A_1 sum_m L_1m Y_1m(n)         (the L1 part)
//!   E_2(n)   = A_2 sum_m L_2m Y_2m(n)         (the L2 part)
//!   E(n)     = E_0 + E_1(n) + E_2(n).
//! ```
//!
//! For a unit delta of radiance from direction d, E(n) = 1/4 + cos(g)/2 + (5/16) P_2(cos g) with
//! g the angle between n and d: 0.4609375 at 60 degrees, where the exact cosine law gives 0.5.
//!
//! # Why this representation?
//!
//! The ambient + directional fit works on irradiance, and its closed form for the sphere domain is
//! stated in E_0, E_1(L), E_2(L). Keeping irradiance coefficients (A_l L_lm) separate from radiance
//! coefficients avoids the usual factor-of-pi mistakes: `ShRgb` always stores radiance.
//!
//! # References
//!
//! - R. Ramamoorthi, P. Hanrahan, "An Efficient Representation for Irradiance Environment Maps",
//!   SIGGRAPH 2001.

use std::f64::consts::PI;

/// The cosine-convolution constants [A_0, A_1, A_2] = [pi, 2 pi / 3, pi / 4].
pub const CONVOLUTION: [f64; 3] = [PI, 2.0 * PI / 3.0, PI / 4.0];

/// The L0, L1 and L2 parts of the irradiance at one direction (one channel).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IrradianceBands {
    /// E_0: the L0 part (the same for every direction).
    pub e0: f32,
    /// E_1: the L1 part at the direction.
    pub e1: f32,
    /// E_2: the L2 part at the direction.
    pub e2: f32,
}

impl IrradianceBands {
    /// E = E_0 + E_1 + E_2.
    pub fn total(&self) -> f32 {
        (self.e0 as f64 + self.e1 as f64 + self.e2 as f64) as f32
    }
}

/// Band parts [E_0, E_1, E_2] in f64 from radiance coefficients and the basis at the direction.
pub(crate) fn bands_f64(radiance: &[f64; 9], basis: &[f64; 9]) -> [f64; 3] {
    let mut e = [0.0; 3];
    for k in 0..9 {
        e[crate::basis::BAND[k]] += radiance[k] * basis[k];
    }
    [
        e[0] * CONVOLUTION[0],
        e[1] * CONVOLUTION[1],
        e[2] * CONVOLUTION[2],
    ]
}
