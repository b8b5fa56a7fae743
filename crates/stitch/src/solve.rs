//! The least-squares stitching system.
//!
//! Definition: along each seam edge, `n = max(1, ceil(points_per_texel * L))` stitching points at
//! `t_k = (k + 0.5) / n`, `L` the longer of the two sides' lengths in texels. At each point both
//! sides are sampled bilinearly (GPU convention: `x = u * w - 0.5`, floor, clamp to edge), giving
//! rows `s_a - s_b = sum_i c_i x_i` over the texels the two footprints touch (the unknowns).
//!
//! ```text
//! minimize   sum_points (s_a - s_b)^2 + lambda^2 sum_i (x_i - x0_i)^2
//! normal eq. (A^T A + lambda^2 I) x = lambda^2 x0
//! ```
//!
//! Why this representation? The matrix is symmetric positive definite for any `lambda > 0` and
//! as sparse as the seams, so one sparse Cholesky factorization (faer, AMD ordering) of the whole
//! system solves every channel at once. One factorization for all components: independent
//! components are independent blocks of the permuted factor, so the result equals a
//! per-component solve, and it is computed in one deterministic call. Sums are assembled in f64,
//! in BTreeMap order.
//!
//! Reference: Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013, seam stitching.

use std::collections::BTreeMap;
use std::time::Instant;

use faer::Side;
use faer::prelude::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMat, Triplet};
use glam::Vec2;

use crate::seams::Seams;
use crate::settings::StitchSettings;
use crate::{Error, ErrorKind};

/// One lightmap page of texels: row-major, channels interleaved.
#[derive(Debug, Clone, PartialEq)]
pub struct PageMap {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// Channels per texel.
    pub channels: u32,
    /// `width * height * channels` values.
    pub data: Vec<f32>,
}

/// A bilinear footprint: four `(texel index, weight)` pairs (texel index `y * width + x`);
/// weights sum to 1, clamped texels may repeat.
pub type Footprint = [(u32, f64); 4];

/// One stitching point: the footprint on each side.
#[derive(Debug, Clone, PartialEq)]
pub struct StitchPoint {
    /// Page of side a.
    pub page_a: usize,
    /// Footprint on side a.
    pub a: Footprint,
    /// Page of side b.
    pub page_b: usize,
    /// Footprint on side b.
    pub b: Footprint,
}

/// What [`stitch`] did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StitchStats {
    /// Seam edges.
    pub seam_edges: usize,
    /// Stitching points.
    pub points: usize,
    /// Unknown texels.
    pub unknowns: usize,
    /// RMS over points and channels of `s_a - s_b` before, divided by the mean absolute value of
    /// the unknown texels (1 when that mean is 0).
    pub error_before: f64,
    /// The same after stitching.
    pub error_after: f64,
    /// RMS of `x - x0` over unknowns and channels, same normalization.
    pub deviation: f64,
    /// Seconds spent assembling, factorizing and solving.
    pub solve_seconds: f64,
}

/// The bilinear footprint of `uv` on a `width x height` page (GPU convention, clamp to edge).
pub fn bilinear_footprint(uv: Vec2, width: u32, height: u32) -> Footprint {
    let x = uv.x as f64 * width as f64 - 0.5;
    let y = uv.y as f64 * height as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let cx = |i: f64| i.clamp(0.0, (width.max(1) - 1) as f64) as u32;
    let cy = |j: f64| j.clamp(0.0, (height.max(1) - 1) as f64) as u32;
    let idx = |i: f64, j: f64| cy(j) * width + cx(i);
    [
        (idx(x0, y0), (1.0 - fx) * (1.0 - fy)),
        (idx(x0 + 1.0, y0), fx * (1.0 - fy)),
        (idx(x0, y0 + 1.0), (1.0 - fx) * fy),
        (idx(x0 + 1.0, y0 + 1.0), fx * fy),
    ]
}

/// The stitching points of every seam edge, in edge order.
pub fn stitching_points(seams: &Seams, settings: &StitchSettings) -> Vec<StitchPoint> {
    let mut out = Vec::new();
    for e in &seams.edges {
        let (Some(sa), Some(sb)) = (
            seams.page_sizes.get(e.a.page),
            seams.page_sizes.get(e.b.page),
        ) else {
            continue;
        };
        let texels = |d: Vec2, s: [u32; 2]| (d * Vec2::new(s[0] as f32, s[1] as f32)).length();
        let len = texels(e.a.uv1 - e.a.uv0, *sa).max(texels(e.b.uv1 - e.b.uv0, *sb));
        let n = ((settings.points_per_texel.max(1) as f32 * len).ceil() as usize).clamp(1, 1 << 20);
        for k in 0..n {
            let t = (k as f32 + 0.5) / n as f32;
            out.push(StitchPoint {
                page_a: e.a.page,
                a: bilinear_footprint(e.a.uv0.lerp(e.a.uv1, t), sa[0], sa[1]),
                page_b: e.b.page,
                b: bilinear_footprint(e.b.uv0.lerp(e.b.uv1, t), sb[0], sb[1]),
            });
        }
    }
    out
}

/// One row of the seam system: merged `(unknown, coefficient)` pairs.
fn row(p: &StitchPoint, ids: &BTreeMap<(usize, u32), usize>) -> Vec<(usize, f64)> {
    let mut r: BTreeMap<usize, f64> = BTreeMap::new();
    for &(t, w) in &p.a {
        *r.entry(ids[&(p.page_a, t)]).or_insert(0.0) += w;
    }
    for &(t, w) in &p.b {
        *r.entry(ids[&(p.page_b, t)]).or_insert(0.0) -= w;
    }
    r.into_iter().filter(|&(_, c)| c != 0.0).collect()
}

/// Stitches `maps` (one per page of `seams`) in place.
pub fn stitch(
    maps: &mut [PageMap],
    seams: &Seams,
    settings: &StitchSettings,
) -> Result<StitchStats, Error> {
    settings.validate()?;
    seams
        .validate()
        .map_err(|m| Error::new(ErrorKind::InvalidSeams, m))?;
    if maps.len() != seams.page_sizes.len() {
        return Err(Error::new(
            ErrorKind::PageMismatch,
            format!(
                "{} page maps given for {} pages",
                maps.len(),
                seams.page_sizes.len()
            ),
        ));
    }
    let channels = maps.first().map_or(1, |m| m.channels) as usize;
    for (i, (m, s)) in maps.iter().zip(&seams.page_sizes).enumerate() {
        let want = m.width as usize * m.height as usize * m.channels as usize;
        if [m.width, m.height] != *s
            || m.channels as usize != channels
            || m.data.len() != want
            || channels == 0
        {
            return Err(Error::new(
                ErrorKind::PageMismatch,
                format!(
                    "page {i}: map is {}x{}x{} with {} values, seams expect {}x{} with {channels} channels",
                    m.width,
                    m.height,
                    m.channels,
                    m.data.len(),
                    s[0],
                    s[1]
                ),
            ));
        }
    }
    let mut stats = StitchStats {
        seam_edges: seams.edges.len(),
        ..Default::default()
    };
    if !settings.enabled || seams.edges.is_empty() {
        return Ok(stats);
    }
    let start = Instant::now();
    let points = stitching_points(seams, settings);
    stats.points = points.len();
    // Unknowns in first-touch order of the points (deterministic).
    let mut ids: BTreeMap<(usize, u32), usize> = BTreeMap::new();
    let mut order: Vec<(usize, u32)> = Vec::new();
    for p in &points {
        for (page, fp) in [(p.page_a, &p.a), (p.page_b, &p.b)] {
            for &(t, _) in fp {
                ids.entry((page, t)).or_insert_with(|| {
                    order.push((page, t));
                    order.len() - 1
                });
            }
        }
    }
    let n = order.len();
    stats.unknowns = n;
    let mut x0 = faer::Mat::<f64>::zeros(n, channels);
    let mut abs_sum = 0.0f64;
    for (u, &(page, t)) in order.iter().enumerate() {
        let m = &maps[page];
        for c in 0..channels {
            let v = m.data[t as usize * channels + c];
            if !v.is_finite() {
                let (x, y) = (t % m.width, t / m.width);
                return Err(Error::new(
                    ErrorKind::NonFinite { page, x, y },
                    format!(
                        "page {page} texel ({x}, {y}) channel {c} is {v}: fix the bake before stitching"
                    ),
                ));
            }
            x0[(u, c)] = v as f64;
            abs_sum += v.abs() as f64;
        }
    }
    let mean = abs_sum / (n * channels) as f64;
    let norm = if mean > 0.0 { mean } else { 1.0 };
    let rows: Vec<Vec<(usize, f64)>> = points.iter().map(|p| row(p, &ids)).collect();
    let seam_rms = |x: &faer::Mat<f64>| -> f64 {
        let mut s = 0.0f64;
        for r in &rows {
            for c in 0..channels {
                let d: f64 = r.iter().map(|&(i, w)| w * x[(i, c)]).sum();
                s += d * d;
            }
        }
        (s / (rows.len() * channels) as f64).sqrt() / norm
    };
    stats.error_before = seam_rms(&x0);

    // Normal equations, lower triangle, summed in BTreeMap order.
    let l2 = settings.strength * settings.strength;
    let mut entries: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    for i in 0..n {
        entries.insert((i, i), l2);
    }
    for r in &rows {
        for &(i, ci) in r {
            for &(j, cj) in r {
                if i >= j {
                    *entries.entry((i, j)).or_insert(0.0) += ci * cj;
                }
            }
        }
    }
    let triplets: Vec<Triplet<usize, usize, f64>> = entries
        .into_iter()
        .map(|((i, j), v)| Triplet::new(i, j, v))
        .collect();
    let solve_err = |what: &str, e: String| {
        Error::new(
            ErrorKind::Solve,
            format!("{what} of the {n}-unknown seam system failed: {e}"),
        )
    };
    let mat = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
        .map_err(|e| solve_err("assembly", format!("{e:?}")))?;
    let sym = SymbolicLlt::try_new(mat.symbolic(), Side::Lower)
        .map_err(|e| solve_err("symbolic factorization", format!("{e:?}")))?;
    let llt = Llt::try_new_with_symbolic(sym, mat.as_ref(), Side::Lower)
        .map_err(|e| solve_err("Cholesky factorization", format!("{e:?}")))?;
    let mut x = faer::Mat::<f64>::from_fn(n, channels, |i, c| l2 * x0[(i, c)]);
    llt.solve_in_place(x.as_mut());
    stats.error_after = seam_rms(&x);
    let mut dev = 0.0f64;
    for i in 0..n {
        for c in 0..channels {
            let v = x[(i, c)];
            if !v.is_finite() {
                return Err(solve_err("solve", "non-finite result".into()));
            }
            dev += (v - x0[(i, c)]).powi(2);
        }
    }
    stats.deviation = (dev / (n * channels) as f64).sqrt() / norm;
    for (u, &(page, t)) in order.iter().enumerate() {
        for c in 0..channels {
            maps[page].data[t as usize * channels + c] = x[(u, c)] as f32;
        }
    }
    stats.solve_seconds = start.elapsed().as_secs_f64();
    Ok(stats)
}
