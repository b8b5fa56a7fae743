//! The cone-sphere occlusion table: what fraction of a cone a sphere covers, precomputed by
//! stratified Monte Carlo.
//!
//! # Definition
//!
//! A cone of half-angle `psi` about the axis `a`, and a sphere that subtends the half-angle `theta`
//! (`sin theta = r / d`) with its centre at angle `phi` from `a`. The entry is the fraction of the
//! cone's solid angle `Omega(psi) = 2 pi (1 - cos psi)` covered by the sphere's cap:
//!
//! ```text
//! T(psi, theta, phi) = |cone(a, psi) ∩ cap(w, theta)| / Omega(psi)        in [0, 1]
//! ```
//!
//! The exact value is [`crate::cap::cone_cap_coverage`]; the table is built the way the talk
//! builds it (Monte Carlo, "much easier than the cumbersome formula") so that the same code path
//! can later take occluders with no closed form, and checked against the closed form.
//!
//! # Layout
//!
//! ```text
//! values[(s * theta.count + i) * phi.count + j] = T(cone_angles[s], theta.value(i), phi.value(j))
//!
//!   slices  s over cone_angles   (outermost; the depth of a 3D texture)
//!   rows    i over theta         (height)
//!   columns j over phi           (innermost, contiguous; width)
//! ```
//!
//! Axis sample positions ([`Axis::value`]): cell-centred (`centered = true`) puts sample `i` at
//! `min + (i + 0.5) (max - min) / count`, the GPU texel-centre convention, so `theta` in `(0, pi/2]`
//! with `min = 0` never samples the empty cap; endpoints (`centered = false`) puts it at
//! `min + i (max - min) / (count - 1)`, so both ends are sampled exactly. Domains: `theta` within
//! `[0, pi/2]` (a sphere seen from outside subtends at most a hemisphere), `phi` within `[0, pi]`,
//! cone angles strictly increasing in `(0, pi]`. A writer stores `values` as little-endian `f32`,
//! `width = phi.count`, `height = theta.count`, `depth = cone_angles.len()`, 4 bytes per texel.
//!
//! # Estimator and its stated error
//!
//! Cells whose value is known in closed form are not sampled, they are exact:
//!
//! ```text
//! phi >= theta + psi ........ 0                      (disjoint)
//! phi + psi <= theta ........ 1                      (the sphere contains the cone)
//! phi + theta <= psi ........ Omega(theta)/Omega(psi) (the cap lies inside the cone; phi = 0 too)
//! ```
//!
//! Every other cell draws `N = k^2` directions uniformly over the cone, one jittered sample per
//! stratum of a `k x k` grid in the area-preserving cone parameterization
//! ([`crate::sampling::sample_uniform_cone`]), with its own generator seeded from
//! (`seed`, cell index), and counts those inside the cap. The stated per-cell standard error is
//!
//! ```text
//! se = sqrt(p~ (1 - p~) / N),   p~ = (hits + 1) / (N + 2)
//! ```
//!
//! the standard error of simple random sampling with the same count, which bounds the stratified
//! estimator's (proportional stratification never increases variance, Cochran 1977, section 5.6);
//! `p~` keeps the bound positive when no sample hits. The worst case `p = 1/2` gives `se <= 1/(2k)`,
//! so [`TableSettings::strata_per_axis`] picks `k = ceil(1 / (2 * target))` and every cell meets the
//! target. In practice stratification converges like `N^(-3/4)` for an indicator with a smooth
//! boundary, so achieved errors are far below the bound (`QUALITY.md`).
//!
//! # Why this representation?
//!
//! A 2D slice per cone angle stacked into a 3D texture is what the runtime samples with one
//! trilinear fetch. Keeping `T` as a fraction (not a solid angle) makes the runtime's directional
//! visibility simply `1 - T`. Cell seeds and per-cell sums make the build bit-identical for any
//! number of threads.
//!
//! # References
//!
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013, the occluder slides.
//! - W. G. Cochran, "Sampling Techniques", 3rd ed., Wiley 1977.

use crate::cap::{cap_solid_angle, cone_cap_coverage};
use crate::error::{Error, ErrorKind, Result};
use crate::sampling::{jittered, sample_uniform_cone};
use glam::DVec3;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

/// One axis of the table: `count` samples spanning `[min, max]` radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    /// Lower end of the range, radians.
    pub min: f32,
    /// Upper end of the range, radians.
    pub max: f32,
    /// Number of samples (cells).
    pub count: u32,
    /// Cell-centred samples (`true`) or samples at both endpoints (`false`); see the module docs.
    pub centered: bool,
}

impl Axis {
    /// Cell-centred axis over `[min, max]`.
    pub const fn centered(min: f32, max: f32, count: u32) -> Self {
        Self {
            min,
            max,
            count,
            centered: true,
        }
    }

    /// Axis with samples at both endpoints of `[min, max]`.
    pub const fn endpoints(min: f32, max: f32, count: u32) -> Self {
        Self {
            min,
            max,
            count,
            centered: false,
        }
    }

    /// The default theta axis: cell-centred over `(0, pi/2]`.
    pub const fn default_theta(count: u32) -> Self {
        Self::centered(0.0, std::f32::consts::FRAC_PI_2, count)
    }

    /// The default phi axis: cell-centred over `[0, pi]`.
    pub const fn default_phi(count: u32) -> Self {
        Self::centered(0.0, std::f32::consts::PI, count)
    }

    /// Position of sample `i` in radians.
    pub fn value(&self, i: u32) -> f64 {
        let (lo, hi) = (f64::from(self.min), f64::from(self.max));
        let i = f64::from(i);
        if self.centered {
            lo + (i + 0.5) * (hi - lo) / f64::from(self.count)
        } else if self.count <= 1 {
            lo
        } else {
            lo + i * (hi - lo) / f64::from(self.count - 1)
        }
    }

    /// Continuous sample index of the angle `v`: the inverse of [`Axis::value`], not clamped.
    pub fn continuous_index(&self, v: f64) -> f64 {
        let (lo, hi) = (f64::from(self.min), f64::from(self.max));
        let span = hi - lo;
        if span <= 0.0 {
            return 0.0;
        }
        let t = (v - lo) / span;
        if self.centered {
            t * f64::from(self.count) - 0.5
        } else {
            t * f64::from(self.count.saturating_sub(1))
        }
    }

    /// Checks the axis: at least one sample, finite increasing range inside `[lo, hi]`, and a
    /// non-empty range where the layout needs one. `name` goes into the error message.
    pub fn validate(&self, name: &str, lo: f64, hi: f64) -> Result<()> {
        let bad = |why: String| {
            Err(Error::new(
                ErrorKind::InvalidAxis,
                format!("table axis `{name}`: {why}"),
            ))
        };
        if self.count == 0 {
            return bad("count is 0; give at least one sample".into());
        }
        if !self.min.is_finite() || !self.max.is_finite() {
            return bad(format!("range [{}, {}] is not finite", self.min, self.max));
        }
        if self.min > self.max {
            return bad(format!(
                "min {} is above max {}; swap them",
                self.min, self.max
            ));
        }
        if f64::from(self.min) < lo - 1e-6 || f64::from(self.max) > hi + 1e-6 {
            return bad(format!(
                "range [{}, {}] leaves the domain [{lo}, {hi}] radians",
                self.min, self.max
            ));
        }
        if self.min == self.max && (self.centered || self.count > 1) {
            return bad(format!(
                "empty range [{0}, {0}] with {1} samples; widen it or use one endpoint sample",
                self.min, self.count
            ));
        }
        Ok(())
    }
}

/// How the table is converged: the stated standard error every Monte Carlo cell must meet, and the
/// seed of the per-cell generators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableSettings {
    /// Upper bound on each cell's standard error (a fraction of the cone, in `(0, 0.5]`).
    pub target_standard_error: f64,
    /// Seed mixed with each cell's index to seed its generator.
    pub seed: u64,
}

impl TableSettings {
    /// Quick look: standard error at most 0.01 (2,500 samples per cell).
    pub const fn preview() -> Self {
        Self {
            target_standard_error: 0.01,
            seed: 0x6b69_6c6e,
        }
    }

    /// Standard error at most 0.003 (about 28,000 samples per cell).
    pub const fn draft() -> Self {
        Self {
            target_standard_error: 0.003,
            seed: 0x6b69_6c6e,
        }
    }

    /// Standard error at most 0.001 (250,000 samples per cell); below an 8-bit texture's step.
    pub const fn final_quality() -> Self {
        Self {
            target_standard_error: 0.001,
            seed: 0x6b69_6c6e,
        }
    }

    /// Strata per axis `k` so that the worst-case standard error `1 / (2k)` meets the target.
    pub fn strata_per_axis(&self) -> Result<u32> {
        let t = self.target_standard_error;
        if !(t.is_finite() && t > 0.0 && t <= 0.5) {
            return Err(Error::new(
                ErrorKind::InvalidSettings,
                format!("target_standard_error {t} must be in (0, 0.5]"),
            ));
        }
        let k = (0.5 / t).ceil();
        if k > 65_535.0 {
            return Err(Error::new(
                ErrorKind::InvalidSettings,
                format!(
                    "target_standard_error {t} needs more than 65535^2 samples per cell; raise it"
                ),
            ));
        }
        Ok(k as u32)
    }
}

/// The cone-sphere occlusion table; see the module docs for the layout.
#[derive(Debug, Clone, PartialEq)]
pub struct ConeSphereTable {
    /// Cone half-angles, radians, strictly increasing (slices).
    pub cone_angles: Vec<f32>,
    /// The sphere's angular radius axis (rows).
    pub theta: Axis,
    /// The angle between cone axis and sphere centre (columns).
    pub phi: Axis,
    /// Covered fraction of the cone, `slices x rows x columns`, columns contiguous.
    pub values: Vec<f32>,
}

/// A built table with its convergence record.
#[derive(Debug, Clone, PartialEq)]
pub struct TableBuild {
    /// The table.
    pub table: ConeSphereTable,
    /// Stated standard error per cell, same layout as `table.values`; 0 for closed-form cells.
    pub standard_errors: Vec<f32>,
    /// Strata per axis `k`; Monte Carlo cells drew `k^2` samples.
    pub strata_per_axis: u32,
}

impl TableBuild {
    /// Samples drawn per Monte Carlo cell.
    pub fn samples_per_cell(&self) -> u64 {
        u64::from(self.strata_per_axis).pow(2)
    }

    /// Largest stated standard error over all cells.
    pub fn max_standard_error(&self) -> f32 {
        self.standard_errors.iter().copied().fold(0.0, f32::max)
    }
}

/// The closed-form value of a cell when it is one of the limit configurations (disjoint, sphere
/// containing the cone, cap inside the cone); `None` for partial overlap.
pub fn closed_form_cell(psi: f64, theta: f64, phi: f64) -> Option<f64> {
    if theta <= 0.0 || phi >= theta + psi {
        Some(0.0)
    } else if phi + psi <= theta {
        Some(1.0)
    } else if phi + theta <= psi {
        Some((cap_solid_angle(theta) / cap_solid_angle(psi)).min(1.0))
    } else {
        None
    }
}

/// Stratified Monte Carlo estimate of one cell with `k x k` strata: (coverage, stated standard
/// error). The cone axis is +z and the cap centre lies in the xz-plane at `phi` from it.
pub fn monte_carlo_cell(psi: f64, theta: f64, phi: f64, k: u32, seed: u64) -> (f64, f64) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let w = DVec3::new(phi.sin(), 0.0, phi.cos());
    let (cos_psi, cos_theta) = (psi.cos(), theta.cos());
    let mut hits = 0u64;
    for i in 0..k {
        for j in 0..k {
            let v = sample_uniform_cone(jittered(i, j, k, &mut rng), cos_psi);
            hits += u64::from(v.dot(w) >= cos_theta);
        }
    }
    let n = (u64::from(k) * u64::from(k)) as f64;
    let p = hits as f64 / n;
    let p_bound = (hits as f64 + 1.0) / (n + 2.0);
    (p, (p_bound * (1.0 - p_bound) / n).sqrt())
}

fn cell_seed(seed: u64, index: u64) -> u64 {
    seed ^ index.wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

impl ConeSphereTable {
    /// Builds the table by stratified Monte Carlo to `settings.target_standard_error`, in parallel;
    /// the result is bit-identical for any thread count.
    pub fn build(
        cone_angles: &[f32],
        theta: Axis,
        phi: Axis,
        settings: &TableSettings,
    ) -> Result<TableBuild> {
        validate_cone_angles(cone_angles)?;
        theta.validate("theta", 0.0, FRAC_PI_2)?;
        phi.validate("phi", 0.0, PI)?;
        let k = settings.strata_per_axis()?;
        let (rows, cols) = (theta.count as usize, phi.count as usize);
        let total = cone_angles.len() * rows * cols;
        let cells: Vec<(f32, f32)> = (0..total)
            .into_par_iter()
            .map(|idx| {
                let s = idx / (rows * cols);
                let i = (idx / cols) % rows;
                let j = idx % cols;
                let psi = f64::from(cone_angles[s]);
                let (th, ph) = (theta.value(i as u32), phi.value(j as u32));
                match closed_form_cell(psi, th, ph) {
                    Some(v) => (v as f32, 0.0),
                    None => {
                        let (v, se) =
                            monte_carlo_cell(psi, th, ph, k, cell_seed(settings.seed, idx as u64));
                        (v as f32, se as f32)
                    }
                }
            })
            .collect();
        let (values, standard_errors) = cells.into_iter().unzip();
        let table = Self {
            cone_angles: cone_angles.to_vec(),
            theta,
            phi,
            values,
        };
        Ok(TableBuild {
            table,
            standard_errors,
            strata_per_axis: k,
        })
    }

    /// Index of entry (slice `s`, row `i`, column `j`) in `values`.
    pub fn index(&self, s: usize, i: usize, j: usize) -> usize {
        (s * self.theta.count as usize + i) * self.phi.count as usize + j
    }

    /// Entry (slice `s`, row `i`, column `j`), or `None` out of range.
    pub fn get(&self, s: usize, i: usize, j: usize) -> Option<f32> {
        if s >= self.cone_angles.len()
            || i >= self.theta.count as usize
            || j >= self.phi.count as usize
        {
            return None;
        }
        self.values.get(self.index(s, i, j)).copied()
    }

    /// Samples the table as the runtime's 3D texture fetch would: bilinear in (theta, phi) with
    /// clamp-to-edge, linear between the two nearest cone angles (clamped outside their range).
    /// Angles are radians. A table that fails [`ConeSphereTable::validate`] may give 0.
    pub fn lookup(&self, psi: f32, theta: f32, phi: f32) -> f32 {
        let n = self.cone_angles.len();
        if n == 0 || self.values.len() != n * self.theta.count as usize * self.phi.count as usize {
            return 0.0;
        }
        let psi = if psi.is_nan() {
            self.cone_angles[0]
        } else {
            psi
        };
        let upper = self.cone_angles.partition_point(|&a| a < psi);
        let (s0, s1, f) = if upper == 0 {
            (0, 0, 0.0)
        } else if upper >= n {
            (n - 1, n - 1, 0.0)
        } else {
            let (a0, a1) = (self.cone_angles[upper - 1], self.cone_angles[upper]);
            (upper - 1, upper, (psi - a0) / (a1 - a0))
        };
        let (th, ph) = (f64::from(theta), f64::from(phi));
        let v0 = self.bilinear(s0, th, ph);
        let v1 = if s1 == s0 {
            v0
        } else {
            self.bilinear(s1, th, ph)
        };
        v0 + (v1 - v0) * f
    }

    fn bilinear(&self, s: usize, theta: f64, phi: f64) -> f32 {
        let (i0, i1, fi) = texel_pair(self.theta.continuous_index(theta), self.theta.count);
        let (j0, j1, fj) = texel_pair(self.phi.continuous_index(phi), self.phi.count);
        let at = |i, j| self.values[self.index(s, i, j)];
        let top = at(i0, j0) + (at(i0, j1) - at(i0, j0)) * fj;
        let bottom = at(i1, j0) + (at(i1, j1) - at(i1, j0)) * fj;
        top + (bottom - top) * fi
    }

    /// Checks the invariants: valid cone angles and axes, `values.len()` equal to
    /// `slices x rows x columns`, every value finite in `[0, 1]`.
    pub fn validate(&self) -> Result<()> {
        validate_cone_angles(&self.cone_angles)?;
        self.theta.validate("theta", 0.0, FRAC_PI_2)?;
        self.phi.validate("phi", 0.0, PI)?;
        let expected = self.cone_angles.len() * self.theta.count as usize * self.phi.count as usize;
        if self.values.len() != expected {
            return Err(Error::new(
                ErrorKind::InvalidTable,
                format!(
                    "cone-sphere table has {} values; {} cone angles x {} theta x {} phi need {expected}",
                    self.values.len(),
                    self.cone_angles.len(),
                    self.theta.count,
                    self.phi.count
                ),
            ));
        }
        if let Some(idx) = self.values.iter().position(|v| !(0.0..=1.0).contains(v)) {
            return Err(Error::new(
                ErrorKind::InvalidTable,
                format!(
                    "cone-sphere table value {} at index {idx} is outside [0, 1]",
                    self.values[idx]
                ),
            ));
        }
        Ok(())
    }

    /// Largest absolute difference between the table's entries and the exact cap-intersection
    /// fraction ([`cone_cap_coverage`]) at the same sample positions.
    pub fn max_error_against_exact(&self) -> f64 {
        let mut worst = 0.0f64;
        for (s, &psi) in self.cone_angles.iter().enumerate() {
            for i in 0..self.theta.count {
                for j in 0..self.phi.count {
                    let exact =
                        cone_cap_coverage(f64::from(psi), self.theta.value(i), self.phi.value(j));
                    let v = f64::from(self.values[self.index(s, i as usize, j as usize)]);
                    worst = worst.max((v - exact).abs());
                }
            }
        }
        worst
    }
}

fn texel_pair(x: f64, count: u32) -> (usize, usize, f32) {
    let last = f64::from(count.saturating_sub(1));
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, last) };
    let i0 = x.floor();
    let i1 = (i0 + 1.0).min(last);
    (i0 as usize, i1 as usize, (x - i0) as f32)
}

pub(crate) fn validate_cone_angles(angles: &[f32]) -> Result<()> {
    if angles.is_empty() {
        return Err(Error::new(
            ErrorKind::InvalidConeAngle,
            "the table needs at least one cone angle",
        ));
    }
    for (i, &a) in angles.iter().enumerate() {
        if !(a.is_finite() && a > 0.0 && f64::from(a) <= PI + 1e-6) {
            return Err(Error::new(
                ErrorKind::InvalidConeAngle,
                format!("cone angle {a} at index {i} must be a half-angle in (0, pi] radians"),
            ));
        }
        if i > 0 && a <= angles[i - 1] {
            return Err(Error::new(
                ErrorKind::InvalidConeAngle,
                format!(
                    "cone angles must increase strictly; {a} at index {i} follows {}",
                    angles[i - 1]
                ),
            ));
        }
    }
    Ok(())
}
