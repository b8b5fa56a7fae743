//! Real L2 spherical harmonics and the ambient + directional lightmap fit.
//!
//! The bake stores, per lightmap texel, the L2 SH of incoming RADIANCE (27 floats: 9 coefficients
//! x RGB, coefficient-major). This crate turns that into the runtime representation of "Lighting
//! Technology of The Last of Us" (Iwanicki, SIGGRAPH 2013): an ambient colour, a directional colour
//! and a dominant direction per texel, `I(n) = C_amb + C_dir max(n . L, 0)`, fitted by least
//! squares to the SH irradiance over the normals the surface can show.
//!
//! Main types:
//! - [`ShRgb`] (and [`Sh9`] for one channel): coefficients, evaluation, irradiance, lobes
//!   (delta, clamped cosine, spherical cap), band split.
//! - [`ShAccumulator`]: f64 sums for projecting many radiance samples.
//! - [`Fitter`]: the precomputed quadrature and the fit ([`FitDomain`], [`AmbientDirectional`],
//!   [`FitReport`]), the direction refinement.
//! - [`dominant_direction`]: the luminance-weighted L1 direction.
//!
//! Conventions (a public contract): order (l, m) = (0,0) (1,-1) (1,0) (1,1) (2,-2) (2,-1) (2,0)
//! (2,1) (2,2); Y_1,-1 ~ y, Y_1,0 ~ z, Y_1,1 ~ x; directions in glTF world space (the basis is a
//! fixed function of the direction); see [`mod@basis`].
//!
//! Architecture invariant: `sh` knows nothing about images, files or threads. Every function is a
//! deterministic function of its inputs (fixed quadratures, fixed summation order).
//!
//! ```
//! use sh::{dominant_direction, FitDomain, Fitter, ShRgb};
//! use glam::Vec3;
//!
//! // A sun straight above plus a uniform blue sky of radiance 0.1.
//! let sun = ShRgb::project_direction(Vec3::Y, [10.0, 9.0, 8.0])?;
//! let mut sky = ShRgb::ZERO;
//! sky.coeffs[0] = [0.0, 0.0, 0.1 * (4.0 * std::f32::consts::PI).sqrt()];
//! let sh = sun.add(&sky);
//!
//! let normal = Vec3::Y;
//! let l = dominant_direction(&sh, normal);
//! assert!(l.distance(Vec3::Y) < 1e-6);
//!
//! let texel = Fitter::new().fit(&sh, normal, l, FitDomain::Hemisphere);
//! assert!(texel.directional[0] > 0.0 && texel.ambient[2] > 0.0);
//! // The runtime model, at a tilted normal:
//! let rgb = texel.eval(Vec3::new(0.0, 0.8, 0.6));
//! assert!(rgb.iter().all(|v| v.is_finite()));
//! # Ok::<(), sh::Error>(())
//! ```
//!
//! Why these dependencies: `glam` (vectors); nothing else (no images, files or threads).

// Index loops over coefficient k and channel c mirror the formulas (sum_k e_k b_k, ...) and the
// coefficient-major layout; iterator chains over zipped arrays read worse here.
#![allow(clippy::needless_range_loop)]

pub mod basis;
mod coeffs;
pub mod direction;
mod error;
pub mod fit;
pub mod irradiance;
pub mod lobes;
pub mod metrics;
pub mod quadrature;
pub mod runtime;

pub use basis::basis;
pub use coeffs::{REC709_LUMINANCE, Sh9, ShAccumulator, ShRgb, luminance};
pub use direction::dominant_direction;
pub use error::{Error, ErrorKind};
pub use fit::{
    AmbientDirectional, Bound, FitDomain, FitFlags, FitReport, Fitter, LOBE_ORDER, Lobe, Moments,
    Refinement, fit, sphere_closed_form,
};
pub use irradiance::IrradianceBands;
