//! Monte Carlo sampling routines, one home for the bake's and the occlusion precompute's.
//!
//! Each routine comes in three: `sample_*(u)` maps a point `u` of the unit square to a direction
//! (or a point), `*_pdf` is its density (per steradian, or per unit area), and `invert_*` maps it
//! back to `u`; the tests check `invert(sample(u)) = u` and that each pdf integrates to 1.
//! Directions are in a local frame whose +Z is the axis (normal or cone axis); `Frame` takes them
//! to world space (Duff et al. 2017).
//!
//! Two precisions, because their users need them and their bytes must not change:
//! - [`single`] (`f32`, glam's `Vec2`/`Vec3`): the integrator's, per path vertex (`bake`
//!   re-exports it as `bake::sampling`, next to its per-texel random sequence). Uniform and
//!   cosine hemisphere, uniform cone, uniform triangle, the power heuristic, CDF inversion.
//! - [`double`] (`f64`, `DVec3`): the cone-sphere table, the occlusion volumes and the
//!   brute-force references of `occlusion` (re-exported as `occlusion::sampling`), whose
//!   estimates are compared with closed forms to 1e-9. Uniform cone and sphere, cosine
//!   hemisphere, jittered strata from a seeded generator.
//!
//! The maps are the same, but not the arithmetic: the `f64` cone computes `sin t` from
//! `(1 - cos t)(1 + cos t)` (exact near the pole, where the table's small cones live), the `f32`
//! one from `1 - cos^2 t`; merging them into one generic routine would change the bits of every
//! bake or of every table, so each keeps the exact expressions its outputs were made with.
//!
//! ```
//! use glam::{DVec3, Vec2};
//! let w = sampling::single::sample_cosine_hemisphere(Vec2::new(0.25, 0.5));
//! assert!((w.length() - 1.0).abs() < 1e-6 && w.z > 0.0);
//! let d = sampling::double::sample_uniform_cone([0.5, 0.25], 0.5);
//! assert!(d.z >= 0.5 && (d.length() - 1.0).abs() < 1e-12);
//! let f = sampling::double::Frame::from_normal(DVec3::Z);
//! assert_eq!(f.to_world(DVec3::Z), DVec3::Z);
//! ```
//!
//! Why these dependencies: `glam` for the vector types both users already have, `rand` (no
//! default features) only for the `Rng` trait of [`double::jittered`].

pub mod double;
pub mod single;
