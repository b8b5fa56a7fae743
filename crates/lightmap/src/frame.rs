//! The per-texel frame of a page: shading normal, chart and validity.
//!
//! # Definition
//!
//! For texel t with sample points p (normals n_p, area weights w_p) from the rasterizer,
//!
//! ```text
//!   normal_t = normalize( sum_p w_p n_p )          (area-weighted mean shading normal)
//!   chart_t  = the raster's chart id (texel::UNCOVERED when no triangle touches t)
//!   valid_t  = covered_t and the bake's valid flag for t
//! ```
//!
//! Fallbacks (so every normal is a finite unit vector): when the weighted sum cancels (a texel on a
//! fold whose samples face opposite ways) the normal of the heaviest sample is used (ties: the
//! first, i.e. the lowest triangle id); an uncovered texel, or a covered one whose samples are
//! unusable, gets +Y (glTF up).
//!
//! # Why this representation?
//!
//! The projection needs exactly three things per texel: the hemisphere its fit integrates over,
//! which texels may be averaged together (same chart only, so light never leaks across a seam),
//! and which texels hold a baked value. Flattening them out of the raster keeps `project`
//! independent of sample-point details and lets tests build frames directly.

use glam::{DVec3, Vec3};
use texel::{PageRaster, UNCOVERED};

/// Per-texel frame of a page: the unit shading normal (area-weighted mean of the texel's sample
/// normals), chart id, and whether the texel has a baked value. All vectors are row-major with
/// `width * height` entries.
#[derive(Debug, Clone, PartialEq)]
pub struct TexelFrame {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// Unit shading normal per texel, glTF world space (+Y for uncovered texels).
    pub normals: Vec<Vec3>,
    /// Chart id per texel ([`texel::UNCOVERED`] for none).
    pub chart: Vec<u32>,
    /// Whether the texel holds a baked value (implies a chart).
    pub valid: Vec<bool>,
}

impl TexelFrame {
    /// The frame of `raster`, with `valid` the bake's per-texel valid flags (row-major).
    ///
    /// A texel is valid when it is covered and `valid` says so; entries of `valid` beyond the page
    /// are ignored and missing ones count as invalid. A raster whose sample offsets are
    /// inconsistent is read defensively: a texel whose samples cannot be found gets +Y.
    pub fn from_raster(raster: &PageRaster, valid: &[bool]) -> Self {
        let n = texel_count(raster.width, raster.height).unwrap_or(0);
        let mut normals = Vec::with_capacity(n);
        let mut chart = Vec::with_capacity(n);
        let mut flags = Vec::with_capacity(n);
        for t in 0..n {
            let c = raster.chart.get(t).copied().unwrap_or(UNCOVERED);
            let samples = samples_of(raster, t);
            let normal = if c == UNCOVERED {
                Vec3::Y
            } else {
                mean_normal(samples)
            };
            let usable = c != UNCOVERED && !samples.is_empty();
            normals.push(normal);
            chart.push(if usable { c } else { UNCOVERED });
            flags.push(usable && valid.get(t).copied().unwrap_or(false));
        }
        Self {
            width: raster.width,
            height: raster.height,
            normals,
            chart,
            valid: flags,
        }
    }

    /// A frame where every texel is valid, of chart 0, with normal `normal` (normalized; +Y if it
    /// cannot be): handy for flat test pages and synthetic fields.
    pub fn uniform(width: u32, height: u32, normal: Vec3) -> Self {
        let n = texel_count(width, height).unwrap_or(0);
        let normal = normal.try_normalize().unwrap_or(Vec3::Y);
        Self {
            width,
            height,
            normals: vec![normal; n],
            chart: vec![0; n],
            valid: vec![true; n],
        }
    }

    /// Number of texels, `width * height`.
    pub fn texels(&self) -> usize {
        texel_count(self.width, self.height).unwrap_or(0)
    }

    /// Checks the invariants: `width * height` fits in memory and every vector has that many
    /// entries; normals are finite and unit (within 1e-3); a valid texel has a chart.
    pub fn validate(&self) -> Result<(), String> {
        let Some(n) = texel_count(self.width, self.height) else {
            return Err(format!(
                "page {}x{} has more texels than this machine can address",
                self.width, self.height
            ));
        };
        for (name, len) in [
            ("normals", self.normals.len()),
            ("chart", self.chart.len()),
            ("valid", self.valid.len()),
        ] {
            if len != n {
                return Err(format!(
                    "{name} has {len} entries but the {}x{} page has {n} texels",
                    self.width, self.height
                ));
            }
        }
        for t in 0..n {
            let v = self.normals[t];
            if !v.is_finite() || (v.length() - 1.0).abs() > 1e-3 {
                return Err(format!(
                    "texel {t} (x {}, y {}): normal {v} is not a finite unit vector",
                    t % self.width as usize,
                    t / self.width as usize
                ));
            }
            if self.valid[t] && self.chart[t] == UNCOVERED {
                return Err(format!(
                    "texel {t} (x {}, y {}) is valid but has no chart",
                    t % self.width as usize,
                    t / self.width as usize
                ));
            }
        }
        Ok(())
    }
}

/// `width * height` as a usize, `None` on overflow.
pub(crate) fn texel_count(width: u32, height: u32) -> Option<usize> {
    (width as usize).checked_mul(height as usize)
}

/// Texel `t`'s sample points, empty when the offsets do not describe them.
fn samples_of(raster: &PageRaster, t: usize) -> &[texel::SamplePoint] {
    let (Some(&a), Some(&b)) = (
        raster.sample_offsets.get(t),
        raster.sample_offsets.get(t + 1),
    ) else {
        return &[];
    };
    raster.samples.get(a as usize..b as usize).unwrap_or(&[])
}

/// The area-weighted mean normal with the fallbacks of the module docs.
fn mean_normal(samples: &[texel::SamplePoint]) -> Vec3 {
    let mut sum = DVec3::ZERO;
    let mut heaviest: Option<(f32, Vec3)> = None;
    for s in samples {
        let (w, n) = (s.weight, s.normal);
        if !(w.is_finite() && w > 0.0 && n.is_finite()) {
            continue;
        }
        sum += w as f64 * n.as_dvec3();
        if heaviest.is_none_or(|(hw, _)| w > hw) {
            heaviest = Some((w, n));
        }
    }
    if let Some(n) = sum.try_normalize() {
        return n.as_vec3();
    }
    heaviest
        .and_then(|(_, n)| n.try_normalize())
        .unwrap_or(Vec3::Y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;
    use texel::{RasterTriangle, rasterize};

    /// A 4x4 page with one triangle over its lower-left half, normals tilted differently at the
    /// corners: covered texels get unit normals inside the cone of the corner normals, uncovered
    /// ones +Y, validity is the AND of coverage and the bake's flags, and the frame validates.
    #[test]
    fn frame_from_raster() {
        let n0 = Vec3::new(0.3, 1.0, 0.0).normalize();
        let n1 = Vec3::new(-0.3, 1.0, 0.0).normalize();
        let n2 = Vec3::new(0.0, 1.0, 0.3).normalize();
        let tri = RasterTriangle {
            uv: [
                DVec2::new(0.0, 0.0),
                DVec2::new(4.0, 0.0),
                DVec2::new(0.0, 4.0),
            ],
            position: [Vec3::ZERO, Vec3::X, Vec3::Z],
            normal: [n0, n1, n2],
            chart: 3,
            triangle: 0,
            clip: [0, 0, 4, 4],
        };
        let raster = rasterize(4, 4, &[tri]);
        let mut valid = [true; 16];
        valid[0] = false;
        let frame = TexelFrame::from_raster(&raster, &valid[..15]);
        frame.validate().unwrap();
        for t in 0..16 {
            let covered = raster.chart[t] != UNCOVERED;
            assert_eq!(frame.chart[t], raster.chart[t]);
            // Texel 0 is marked invalid; texel 15 is missing from the short slice.
            assert_eq!(frame.valid[t], covered && t != 0 && t != 15);
            let nrm = frame.normals[t];
            assert!((nrm.length() - 1.0).abs() < 1e-6);
            if covered {
                // A convex combination of the corner normals has y >= min corner y.
                assert!(nrm.y >= n0.y.min(n2.y) - 1e-6, "texel {t}: {nrm}");
            } else {
                assert_eq!(nrm, Vec3::Y);
            }
        }
    }

    /// Two samples with opposite normals cancel: the heavier one's normal is used.
    #[test]
    fn cancelling_normals_use_the_heaviest_sample() {
        let s = |n: Vec3, w: f32| texel::SamplePoint {
            position: Vec3::ZERO,
            normal: n,
            geometric_normal: n,
            triangle: 0,
            weight: w,
            footprint: [glam::Vec2::ZERO; 3],
        };
        assert_eq!(mean_normal(&[s(Vec3::X, 0.5), s(-Vec3::X, 0.5)]), Vec3::X);
        assert_eq!(mean_normal(&[]), Vec3::Y);
    }

    /// Broken frames are rejected with a message naming the problem.
    #[test]
    fn validate_rejects_broken_frames() {
        let mut f = TexelFrame::uniform(2, 2, Vec3::Z);
        f.validate().unwrap();
        f.normals[3] = Vec3::new(0.0, 2.0, 0.0);
        assert!(f.validate().unwrap_err().contains("texel 3"));
        let mut f = TexelFrame::uniform(2, 2, Vec3::Z);
        f.chart[1] = UNCOVERED;
        assert!(f.validate().unwrap_err().contains("no chart"));
        let mut f = TexelFrame::uniform(2, 2, Vec3::Z);
        f.valid.pop();
        assert!(f.validate().unwrap_err().contains("valid has 3"));
    }
}
