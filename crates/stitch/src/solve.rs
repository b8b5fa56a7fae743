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
//! as sparse as the seams, so one sparse Cholesky factorization (faer, COLAMD ordering) per
//! connected component of the seam graph solves every channel of that component at once (see
//! crate `lsq` for the assembly, the memory budget and the CG fallback). Unknowns are
//! the texels with a nonzero bilinear weight in some footprint, numbered in ascending
//! `(page, texel)` order; sums are assembled in f64 in a fixed order.
//!
//! Reference: Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013, seam stitching.

use std::time::Instant;

use glam::Vec2;
use rayon::prelude::*;

use crate::seams::Seams;
use crate::settings::StitchSettings;
use crate::{Error, ErrorKind};
use lsq::{Limits, Method, Rows};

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
    /// Connected components of the seam graph that were solved.
    pub components: usize,
    /// Components solved by sparse Cholesky.
    pub cholesky_components: usize,
    /// Components that fell back to conjugate gradient (factor over `max_factor_bytes`, or the
    /// numeric factorization failed).
    pub cg_components: usize,
    /// Sum over components of the estimated Cholesky memory (factor values plus numeric
    /// scratch, bytes), also for components whose estimate exceeded the budget.
    pub factor_bytes: u64,
    /// Most CG iterations any component and channel needed (0 without fallback).
    pub cg_iterations: usize,
    /// Per page, the texels the solve wrote (ascending texel index `y * width + x`): every
    /// texel whose value may differ from the input. Empty when nothing was stitched.
    pub touched: Vec<Vec<u32>>,
}

impl StitchStats {
    /// The texels of `page` that the solve wrote (empty if none or no such page).
    pub fn touched_on(&self, page: usize) -> &[u32] {
        self.touched.get(page).map_or(&[], Vec::as_slice)
    }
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
        out.reserve(n);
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

/// Pages up to this many texels get a dense texel-to-unknown table; larger ones a sorted list.
const DENSE_TEXELS: usize = 1 << 24;

/// The unknowns: texels with a nonzero weight in some footprint, numbered in ascending
/// `(page, texel)` order. The lookup is a dense table per page (a scan, no sort) unless the page
/// is huge, then a binary search in the sorted keys; both give the same numbering.
struct UnknownIds {
    /// `(page << 32) | texel` of each unknown, ascending.
    keys: Vec<u64>,
    /// Per page, the dense table (`u32::MAX`: not an unknown), or `None` for the sorted path.
    dense: Vec<Option<Vec<u32>>>,
}

impl UnknownIds {
    fn new(points: &[StitchPoint], page_sizes: &[[u32; 2]]) -> Self {
        let key = |page: usize, t: u32| ((page as u64) << 32) | t as u64;
        let texels = |p: usize| page_sizes[p][0] as usize * page_sizes[p][1] as usize;
        // Dense only where the table is small and not much larger than the page's footprints.
        let mut entries = vec![0usize; page_sizes.len()];
        for p in points {
            entries[p.page_a] += 4;
            entries[p.page_b] += 4;
        }
        let mut dense: Vec<Option<Vec<u32>>> = (0..page_sizes.len())
            .map(|p| {
                let t = texels(p);
                (entries[p] > 0 && t <= DENSE_TEXELS && t <= 64 * entries[p])
                    .then(|| vec![u32::MAX; t])
            })
            .collect();
        let mut sparse_keys = Vec::new();
        for p in points {
            for (page, fp) in [(p.page_a, &p.a), (p.page_b, &p.b)] {
                for &(t, w) in fp {
                    if w == 0.0 {
                        continue;
                    }
                    match &mut dense[page] {
                        Some(d) => d[t as usize] = 0,
                        None => sparse_keys.push(key(page, t)),
                    }
                }
            }
        }
        sparse_keys.par_sort_unstable();
        sparse_keys.dedup();
        let mut keys = Vec::new();
        let mut sparse = sparse_keys.into_iter().peekable();
        for (page, d) in dense.iter_mut().enumerate() {
            match d {
                Some(d) => {
                    for (t, slot) in d.iter_mut().enumerate() {
                        if *slot == 0 {
                            *slot = keys.len() as u32;
                            keys.push(key(page, t as u32));
                        }
                    }
                }
                None => {
                    while let Some(k) = sparse.next_if(|k| (k >> 32) as usize == page) {
                        keys.push(k);
                    }
                }
            }
        }
        UnknownIds { keys, dense }
    }

    fn len(&self) -> usize {
        self.keys.len()
    }

    fn id(&self, page: usize, t: u32) -> u32 {
        match &self.dense[page] {
            Some(d) => d[t as usize],
            None => {
                let k = ((page as u64) << 32) | t as u64;
                self.keys.binary_search(&k).map_or(u32::MAX, |i| i as u32)
            }
        }
    }

    fn page_of(&self, u: usize) -> usize {
        (self.keys[u] >> 32) as usize
    }

    fn texel_of(&self, u: usize) -> u32 {
        (self.keys[u] & 0xffff_ffff) as u32
    }
}

/// Renormalizes the XYZ vectors (channels 0..3) of `texels` in a `direction` layer after
/// stitching: the blend of two unit vectors is shorter than 1. Zero (or non-finite-length)
/// vectors are left as they are. Pass [`StitchStats::touched_on`] for the page.
pub fn renormalize_directions(map: &mut PageMap, texels: &[u32]) -> Result<(), Error> {
    let ch = map.channels as usize;
    let count = map.width as usize * map.height as usize;
    if ch < 3 || map.data.len() != count * ch {
        return Err(Error::new(
            ErrorKind::PageMismatch,
            format!(
                "direction map is {}x{}x{} with {} values: it needs at least 3 channels and \
                 width * height * channels values",
                map.width,
                map.height,
                map.channels,
                map.data.len()
            ),
        ));
    }
    if let Some(&t) = texels.iter().find(|&&t| t as usize >= count) {
        return Err(Error::new(
            ErrorKind::PageMismatch,
            format!(
                "texel index {t} is outside the {}x{} direction map",
                map.width, map.height
            ),
        ));
    }
    for &t in texels {
        let v = &mut map.data[t as usize * ch..t as usize * ch + 3];
        let len = (v.iter().map(|&c| c as f64 * c as f64).sum::<f64>()).sqrt();
        if len > 0.0 && len.is_finite() {
            for c in v.iter_mut() {
                *c = (*c as f64 / len) as f32;
            }
        }
    }
    Ok(())
}

/// Wall-clock seconds of each phase of one [`stitch_timed`] call, for profiling.
///
/// The per-component phases (`assembly`, `symbolic`, `numeric`, `solve`) run in parallel over
/// components: they are summed over components (CPU seconds), and `components_wall` is the
/// wall time of that whole parallel section.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StitchPhases {
    /// Placing the stitching points and their bilinear footprints.
    pub points: f64,
    /// Numbering the unknown texels.
    pub numbering: f64,
    /// Merging each point's two footprints into a seam row.
    pub rows: f64,
    /// Gathering the input values (and checking them for NaN or infinity).
    pub gather: f64,
    /// Splitting the unknowns into connected components.
    pub components: f64,
    /// Assembling the normal equations, ordering excluded (summed over components).
    pub assembly: f64,
    /// The fill-reducing ordering, COLAMD on the block matrix (summed).
    pub ordering: f64,
    /// Symbolic Cholesky factorization, ordering excluded (summed).
    pub symbolic: f64,
    /// Numeric Cholesky factorization (summed).
    pub numeric: f64,
    /// Triangular solves, or CG iterations for fallback components (summed).
    pub solve: f64,
    /// Wall time of the parallel per-component section (assembly to solve).
    pub components_wall: f64,
    /// Seam error before and after, and the deviation.
    pub error: f64,
    /// Writing the solution back into the maps and listing the touched texels.
    pub write_back: f64,
    /// The whole call (what [`StitchStats::solve_seconds`] reports).
    pub total: f64,
}

/// Seconds since `*t`, restarting `*t`.
fn lap(t: &mut Instant) -> f64 {
    let now = Instant::now();
    let s = (now - *t).as_secs_f64();
    *t = now;
    s
}

/// Stitches `maps` (one per page of `seams`) in place.
///
/// Every map must have the page's size and the same channel count; every texel under a
/// footprint must be finite. The unknowns split into connected components that are solved
/// independently (in parallel, written back in component order): the output bytes do not
/// depend on the thread count.
pub fn stitch(
    maps: &mut [PageMap],
    seams: &Seams,
    settings: &StitchSettings,
) -> Result<StitchStats, Error> {
    stitch_timed(maps, seams, settings).map(|(stats, _)| stats)
}

/// [`stitch`], also returning the time spent in each phase.
pub fn stitch_timed(
    maps: &mut [PageMap],
    seams: &Seams,
    settings: &StitchSettings,
) -> Result<(StitchStats, StitchPhases), Error> {
    let mut ph = StitchPhases::default();
    settings.validate()?;
    seams
        .validate()
        .map_err(|m| Error::new(ErrorKind::InvalidSeams, m))?;
    let channels = check_maps(maps, seams)?;
    let mut stats = StitchStats {
        seam_edges: seams.edges.len(),
        ..Default::default()
    };
    if !settings.enabled || seams.edges.is_empty() {
        return Ok((stats, ph));
    }
    let start = Instant::now();
    let mut clock = start;
    let points = stitching_points(seams, settings);
    stats.points = points.len();
    ph.points = lap(&mut clock);
    let ids = UnknownIds::new(&points, &seams.page_sizes);
    ph.numbering = lap(&mut clock);
    let n = ids.len();
    if n > u32::MAX as usize / 2 {
        return Err(Error::new(
            ErrorKind::Solve,
            format!("{n} unknown texels is more than the solver supports (2^31): split the atlas"),
        ));
    }
    stats.unknowns = n;
    let rows = seam_rows(&points, &ids);
    ph.rows = lap(&mut clock);
    let page_of = |u: usize| ids.page_of(u);
    let texel_of = |u: usize| ids.texel_of(u);
    let (x0, norm) = baked_values(maps, &ids, channels)?;
    let seam_rms = |x: &faer::Mat<f64>| seam_rms(&rows, x, norm);
    ph.gather = lap(&mut clock);
    stats.error_before = seam_rms(&x0);
    ph.error = lap(&mut clock);

    let l2 = settings.strength * settings.strength;
    let limits = Limits {
        max_factor_bytes: settings.max_factor_bytes,
        cg_tolerance: settings.cg_tolerance,
        cg_max_iterations: settings.cg_max_iterations as usize,
    };
    let comps = lsq::components(&rows, n);
    let mut local_of = vec![0u32; n];
    for c in &comps {
        for (i, &u) in c.unknowns.iter().enumerate() {
            local_of[u as usize] = i as u32;
        }
    }
    ph.components = lap(&mut clock);
    let solved: Vec<(f64, f64, Result<lsq::Solved, Error>)> = comps
        .par_iter()
        .enumerate()
        .map(|(ci, comp)| {
            let t = Instant::now();
            let (mat, ordering) = lsq::assemble(&rows, comp, &local_of, l2);
            let assembly = t.elapsed().as_secs_f64() - ordering;
            let cx0 = faer::Mat::<f64>::from_fn(comp.unknowns.len(), channels, |i, c| {
                x0[(comp.unknowns[i] as usize, c)]
            });
            let solved = lsq::solve(&mat, &cx0, l2, limits).map_err(|e| {
                let u = comp.unknowns[0] as usize;
                let (page, t) = (page_of(u), texel_of(u));
                let w = maps[page].width;
                Error::new(
                    ErrorKind::Solve,
                    format!(
                        "seam component {ci} ({} unknowns, first at page {page} texel ({}, {})): {e}",
                        comp.unknowns.len(),
                        t % w,
                        t / w
                    ),
                )
            });
            (assembly, ordering, solved)
        })
        .collect();
    ph.components_wall = lap(&mut clock);
    let mut x = x0.clone();
    stats.components = comps.len();
    stats.touched = vec![Vec::new(); maps.len()];
    for (comp, (assembly, ordering, res)) in comps.iter().zip(solved) {
        let s = res?;
        ph.assembly += assembly;
        ph.ordering += ordering;
        ph.symbolic += s.symbolic_seconds;
        ph.numeric += s.numeric_seconds;
        ph.solve += s.solve_seconds;
        match s.method {
            Method::Cholesky => stats.cholesky_components += 1,
            Method::Cg => stats.cg_components += 1,
        }
        stats.factor_bytes = stats.factor_bytes.saturating_add(s.factor_bytes);
        stats.cg_iterations = stats.cg_iterations.max(s.cg_iterations);
        for (i, &u) in comp.unknowns.iter().enumerate() {
            for c in 0..channels {
                x[(u as usize, c)] = s.x[(i, c)];
            }
        }
    }
    ph.write_back = lap(&mut clock);
    stats.error_after = seam_rms(&x);
    let mut dev = 0.0f64;
    for i in 0..n {
        for c in 0..channels {
            dev += (x[(i, c)] - x0[(i, c)]).powi(2);
        }
    }
    stats.deviation = (dev / (n.max(1) * channels) as f64).sqrt() / norm;
    ph.error += lap(&mut clock);
    for comp in &comps {
        for &u in &comp.unknowns {
            let (page, t) = (page_of(u as usize), texel_of(u as usize));
            for c in 0..channels {
                maps[page].data[t as usize * channels + c] = x[(u as usize, c)] as f32;
            }
            stats.touched[page].push(t);
        }
    }
    for t in &mut stats.touched {
        t.sort_unstable();
    }
    ph.write_back += lap(&mut clock);
    stats.solve_seconds = start.elapsed().as_secs_f64();
    ph.total = stats.solve_seconds;
    Ok((stats, ph))
}

/// Checks that there is one map per page of `seams`, each of its page's size, all with the same
/// number of channels; returns that number.
fn check_maps(maps: &[PageMap], seams: &Seams) -> Result<usize, Error> {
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
    Ok(channels)
}

/// The seam rows: per stitching point, both footprints merged per unknown (a minus b), zero
/// coefficients dropped, columns in increasing order.
fn seam_rows(points: &[StitchPoint], ids: &UnknownIds) -> Rows {
    let mut rows = Rows {
        ptr: Vec::with_capacity(points.len() + 1),
        cols: Vec::with_capacity(points.len() * 8),
        vals: Vec::with_capacity(points.len() * 8),
    };
    rows.ptr.push(0);
    for p in points {
        let mut r = [(0u32, 0.0f64); 8];
        let mut len = 0usize;
        for (page, fp, sign) in [(p.page_a, &p.a, 1.0), (p.page_b, &p.b, -1.0)] {
            for &(t, w) in fp {
                if w == 0.0 {
                    continue;
                }
                let u = ids.id(page, t);
                match r[..len].iter_mut().find(|e| e.0 == u) {
                    Some(e) => e.1 += sign * w,
                    None => {
                        r[len] = (u, sign * w);
                        len += 1;
                    }
                }
            }
        }
        let row = &mut r[..len];
        row.sort_unstable_by_key(|e| e.0);
        for &(u, v) in row.iter() {
            if v != 0.0 {
                rows.cols.push(u);
                rows.vals.push(v);
            }
        }
        rows.ptr.push(rows.cols.len());
    }
    rows
}

/// The baked values of the unknowns (one column per channel), and the mean magnitude the
/// errors are relative to (1 when it is 0). A non-finite value is an error naming its texel.
fn baked_values(
    maps: &[PageMap],
    ids: &UnknownIds,
    channels: usize,
) -> Result<(faer::Mat<f64>, f64), Error> {
    let n = ids.len();
    let (page_of, texel_of) = (|u: usize| ids.page_of(u), |u: usize| ids.texel_of(u));
    let mut x0 = faer::Mat::<f64>::zeros(n, channels);
    let mut abs_sum = 0.0f64;
    for u in 0..n {
        let (page, t) = (page_of(u), texel_of(u));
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
    let mean = abs_sum / (n.max(1) * channels) as f64;
    let norm = if mean > 0.0 { mean } else { 1.0 };
    Ok((x0, norm))
}

/// The RMS over rows and channels of the seam residuals of `x`, over `norm`. Per row and
/// channel, the sum over the row's entries in order, squared and added in (row, channel)
/// order; each channel read as its contiguous column.
fn seam_rms(rows: &Rows, x: &faer::Mat<f64>, norm: f64) -> f64 {
    let channels = x.ncols();
    let xc: Vec<&[f64]> = (0..channels).map(|c| x.col_as_slice(c)).collect();
    let mut s = 0.0f64;
    for k in 0..rows.len() {
        let (cols, vals) = rows.row(k);
        for col in &xc {
            let d: f64 = cols
                .iter()
                .zip(vals)
                .map(|(&i, &w)| w * col[i as usize])
                .sum();
            s += d * d;
        }
    }
    (s / (rows.len().max(1) * channels) as f64).sqrt() / norm
}
