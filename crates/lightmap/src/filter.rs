//! Low-pass spatial filtering of dominant directions within charts.
//!
//! # Definition
//!
//! For a valid texel t at (x, y) of chart c, with unit directions d_j and strengths s_j >= 0,
//!
//! ```text
//!   sigma = r / 2,     g(dx, dy) = exp(-(dx^2 + dy^2) / (2 sigma^2))   for dx^2 + dy^2 <= r^2,
//!   v_t   = sum_j g(x_j - x, y_j - y) s_j d_j        over valid texels j of chart c in the disc,
//!   W_t   = sum_j g(x_j - x, y_j - y) s_j,
//!   d'_t  = v_t / |v_t|   if |v_t| > VANISHING W_t,   else d_t   (the weighted sum vanished).
//! ```
//!
//! The sums run in a fixed order (rows, then columns, of the (2 floor(r) + 1)^2 window) in f64, so
//! d'_t is a pure function of its neighbourhood, bit-identical on any thread count. Texels that
//! are not valid keep their direction. A radius below 1 reaches no neighbour, so filtering is the
//! identity (up to renormalization).
//!
//! Robustness: directions that cannot be normalized and strengths that are negative or not finite
//! contribute nothing; a texel whose own direction cannot be normalized and whose sum vanished
//! gets its frame normal.
//!
//! # Why this representation?
//!
//! The dominant direction of a texel changes abruptly across a shadow edge (sun on one side, sky
//! on the other) and is noisy where the bake is; the runtime model then shows a seam-like
//! discontinuity in its directional term. The talk's fix (bonus slide "Lightmaps") is to low-pass
//! filter the direction and fit with the averaged one: the fit's constant term keeps each texel's
//! mean irradiance, so only the split between ambient and directional moves. Weighting by strength
//! lets texels with a clear light dominate those whose direction is mostly noise; with `project`'s
//! strength |L1| (the luminance L1 vector's length), s_j d_j is the L1 vector itself, so this is a
//! Gaussian blur of the L1 vector field. A Gaussian has no ringing, and restricting the sum to the
//! texel's chart keeps directions from leaking across UV seams into unrelated surfaces.
//!
//! # References
//!
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013, bonus slides.
//! - P.-P. Sloan, "Stupid Spherical Harmonics (SH) Tricks", GDC 2008 (the L1 vector as direction).

use crate::frame::TexelFrame;
use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// |v_t| at or below this fraction of W_t counts as a vanished sum (the directions cancelled).
pub const VANISHING: f64 = 1e-6;

/// Filters `directions` within charts (see the module docs) and returns the filtered directions,
/// one per texel; `strength` weights each texel's direction, `radius` is in texels.
///
/// Nothing can be filtered safely when `directions` or `strength` does not have one entry per
/// texel of `frame`, when `frame` fails `validate`, or when `radius` is not a finite positive
/// number: then `directions` comes back unchanged. [`crate::project()`] checks all of that first
/// and reports errors instead.
pub fn filter_directions(
    directions: &[Vec3],
    strength: &[f32],
    frame: &TexelFrame,
    radius: f32,
) -> Vec<Vec3> {
    let n = frame.texels();
    if directions.len() != n
        || strength.len() != n
        || frame.validate().is_err()
        || !(radius.is_finite() && radius > 0.0)
    {
        return directions.to_vec();
    }
    let w = frame.width as usize;
    if w == 0 {
        return Vec::new();
    }
    let kernel = Kernel::new(radius);
    let mut out = directions.to_vec();
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, slot) in row.iter_mut().enumerate() {
            *slot = filter_one(directions, strength, frame, &kernel, x, y);
        }
    });
    out
}

/// The truncated Gaussian of the module docs, tabulated over its window.
struct Kernel {
    reach: usize,
    /// g(dx, dy) for dy, dx in -reach..=reach, row-major; 0 outside the disc.
    weights: Vec<f64>,
}

impl Kernel {
    fn new(radius: f32) -> Self {
        let r = radius as f64;
        let reach = r.floor() as usize;
        let sigma = r / 2.0;
        let side = 2 * reach + 1;
        let mut weights = Vec::with_capacity(side * side);
        for dy in 0..side {
            for dx in 0..side {
                let (fx, fy) = (dx as f64 - reach as f64, dy as f64 - reach as f64);
                let d2 = fx * fx + fy * fy;
                weights.push(if d2 <= r * r {
                    (-d2 / (2.0 * sigma * sigma)).exp()
                } else {
                    0.0
                });
            }
        }
        Self { reach, weights }
    }
}

fn filter_one(
    directions: &[Vec3],
    strength: &[f32],
    frame: &TexelFrame,
    kernel: &Kernel,
    x: usize,
    y: usize,
) -> Vec3 {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let t = y * w + x;
    let own = directions[t];
    if !frame.valid[t] {
        return own;
    }
    let chart = frame.chart[t];
    let reach = kernel.reach;
    let side = 2 * reach + 1;
    let mut v = DVec3::ZERO;
    let mut total = 0.0f64;
    for ky in 0..side {
        let Some(yy) = (y + ky).checked_sub(reach).filter(|&yy| yy < h) else {
            continue;
        };
        for kx in 0..side {
            let Some(xx) = (x + kx).checked_sub(reach).filter(|&xx| xx < w) else {
                continue;
            };
            let g = kernel.weights[ky * side + kx];
            let j = yy * w + xx;
            if g == 0.0 || !frame.valid[j] || frame.chart[j] != chart {
                continue;
            }
            let s = strength[j];
            let Some(d) = directions[j].as_dvec3().try_normalize() else {
                continue;
            };
            if !(s.is_finite() && s > 0.0) {
                continue;
            }
            let gs = g * s as f64;
            v += gs * d;
            total += gs;
        }
    }
    let len = v.length();
    if total > 0.0 && len.is_finite() && len > VANISHING * total {
        return (v / len).as_vec3();
    }
    own.try_normalize().unwrap_or(frame.normals[t])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kernel is 1 at the centre, exp(-2) at distance r (sigma = r / 2), 0 outside the disc.
    #[test]
    fn kernel_shape() {
        let k = Kernel::new(2.0);
        assert_eq!(k.reach, 2);
        let at = |dx: i32, dy: i32| k.weights[((dy + 2) * 5 + dx + 2) as usize];
        assert_eq!(at(0, 0), 1.0);
        assert!((at(2, 0) - (-2.0f64).exp()).abs() < 1e-15);
        assert_eq!(at(2, 2), 0.0);
        assert_eq!(Kernel::new(0.5).weights, vec![1.0]);
    }
}
