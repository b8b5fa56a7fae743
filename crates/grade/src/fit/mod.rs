//! The fit: the LUT entries that make the runtime model's output match the graded images, by
//! sparse least squares, then quantized to the storage format and polished there.
//!
//! ## The problem
//!
//! Unknowns: the entries `L_e` of a LUT of size `N` (one column per channel, `N^3` rows). Each
//! pixel `p` with source coordinate `u_p` (its code / 255) and graded target `t_p` (code / 255)
//! gives, per channel, one linear equation: the trilinear weights `w_pe` of its cell's 8 entries
//! (the runtime model, [`crate::model`]) blended should give the target. The fit minimizes
//!
//! ```text
//! E(L) = sum_p (sum_e w_pe L_e - t_p)^2                       data: every pixel of every pair
//!      + lambda sum_{axis, interior e} (L_{e-s} - 2 L_e + L_{e+s})^2   smoothness: second
//!                                                               differences along r, g and b
//!      + eps sum_e (L_e - I_e)^2                               a whisper toward the identity I
//! lambda = S * P / N^3     (S = `smoothness`, P = pixels: S weighs a Laplacian row against the
//!                           mean number of pixels per entry, so it means the same at any image size)
//! eps    = 1e-9 * max(1, P / N^3)
//! ```
//!
//! The second differences vanish on any grade that is linear along each axis, the identity
//! included, so smoothness never bends a linear grade, and entries that no pixel reaches are
//! filled by linear continuation of their neighbours. `eps` only makes the system definite
//! where neither data nor smoothness decides (a modal direction that is multilinear over an
//! unreached region); its pull on a reached entry is below 1e-8.
//!
//! The minimizer solves the normal equations `M L = B` with `M = A^T A + lambda D^T D + eps I`
//! (symmetric positive definite, 33 nonzeros per row: the 27 entries of the surrounding 3x3x3
//! block from the data, and the entries two steps away along an axis from the smoothness) and
//! `B = A^T T + eps I`, three right-hand sides (r, g, b). Identical (source, target) pixels are
//! merged first (sorted 48-bit keys, with counts), and `M` and `B` accumulated over them in key
//! order in f64: the same pixels give the same bits, in any order and on any machine.
//!
//! Solving: up to [`DIRECT_MAX_SIZE`] (17) by sparse Cholesky (`lsq::cholesky`, faer with the
//! AMD ordering), one
//! factorization for the three channels. Above, a direct solve does not scale (the 3D lattice
//! fills in: at N = 33 the factor had 59 million nonzeros and took 12 s, at 65 it would need
//! gigabytes), so the fit at about half the size (`ceil(N / 2)`, at least 17; for N = 33 that is
//! 17, for 65 it is 33, each lattice point of the coarse LUT a point of the fine one) is solved
//! first, recursively, sampled trilinearly at the fine lattice points, and refined by faer's
//! Jacobi-preconditioned conjugate gradient to a relative residual of 1e-10: 11 iterations at
//! N = 33 on the tests' grade, the same solution as Cholesky to 1e-6
//! (`cg_from_the_coarse_fit_matches_cholesky`).
//!
//! ## Quantization and polish
//!
//! The solution is rounded to the storage's nearest code, then polished per channel by
//! coordinate descent on the lattice of codes, against the game's own error: the runtime model
//! (f32 trilinear blend, [`crate::model::blend`], then rounding to the 8-bit output) on every
//! distinct (source, target) pixel pair, weighted by its count,
//!
//! ```text
//! J(Q) = sum_p count_p (round(255 v_p(Q)) - t_p)^2          codes^2, an exact integer
//!      + 255^2 (Q^T R Q - 2 B_R^T Q)                       R = lambda D^T D + eps I, B_R = eps I
//! ```
//!
//! Each entry in index order tries one code up, then one down (staying within one code of its
//! rounding), and keeps the first move that lowers `J` (the data part is recomputed on the pixels of the entry's up to 8 cells; the
//! regularization's change is `2 d g_e + d^2 R_ee` with its gradient `g = R Q - B_R` kept up to
//! date on the 33 neighbours), sweeping until no entry moves or
//! [`FitSettings::max_polish_sweeps`]. This is the talk's point: the entries are chosen for
//! what the GPU reads and writes, not rounded after the fact. The polish needs no pixel twice:
//! identical pairs are merged (sorted 48-bit keys), which on screenshots with large flat areas
//! shrinks the work a lot. Why not polish the quadratic `E`? Its minimum over the codes is not
//! the minimum of the rounded error: on an identity grade, polishing `E` moved 2% of the
//! pixels off their exact code, while plain rounding reproduced all of them.
//!
//! ## Why the normal equations and not QR?
//!
//! `A` has one row per pixel (up to 16 million and more) but only `N^3` columns: `A^T A` is
//! formed in one pass without storing `A`, and stays as small and as sparse as the lattice.
//! Its condition number grows with `1/eps` only on directions no term constrains; f64 Cholesky
//! leaves residuals far below a code.

use std::time::Instant;

use faer::Mat;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use rayon::prelude::*;

use crate::error::{Error, ErrorKind, Result};
use crate::image::Rgb8Image;
use crate::model::{Lut, Storage, axis_cell, check_size, code_coordinate};

mod polish;

use polish::{Polished, Samples, polish_channel};

/// The stencil of `M`: the 3x3x3 block, then two steps along each axis (33 offsets).
const STENCIL: [[i32; 3]; 33] = {
    let mut out = [[0i32; 3]; 33];
    let mut k = 0;
    let mut dz = -1;
    while dz <= 1 {
        let mut dy = -1;
        while dy <= 1 {
            let mut dx = -1;
            while dx <= 1 {
                out[k] = [dx, dy, dz];
                k += 1;
                dx += 1;
            }
            dy += 1;
        }
        dz += 1;
    }
    out[27] = [-2, 0, 0];
    out[28] = [2, 0, 0];
    out[29] = [0, -2, 0];
    out[30] = [0, 2, 0];
    out[31] = [0, 0, -2];
    out[32] = [0, 0, 2];
    out
};
/// The slot of the centre `(0, 0, 0)` in [`STENCIL`].
const CENTRE: usize = 13;
const _: () =
    assert!(STENCIL[CENTRE][0] == 0 && STENCIL[CENTRE][1] == 0 && STENCIL[CENTRE][2] == 0);

/// The slot of offset `d` in [`STENCIL`].
const fn slot(d: [i32; 3]) -> usize {
    if d[0].abs() <= 1 && d[1].abs() <= 1 && d[2].abs() <= 1 {
        ((d[0] + 1) + 3 * (d[1] + 1) + 9 * (d[2] + 1)) as usize
    } else if d[0] == -2 {
        27
    } else if d[0] == 2 {
        28
    } else if d[1] == -2 {
        29
    } else if d[1] == 2 {
        30
    } else if d[2] == -2 {
        31
    } else {
        32
    }
}

/// What to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    /// Entries per axis (see [`crate::model::SIZE_RANGE`]).
    pub size: usize,
    /// The storage the LUT is quantized to and polished in.
    pub storage: Storage,
    /// `S`: the weight of a Laplacian row against the mean pixels per entry (module docs).
    pub smoothness: f64,
    /// Polish sweeps over the quantized entries (0: plain rounding).
    pub max_polish_sweeps: u32,
    /// The most bytes the Cholesky factor may take before the fit refuses (default 2 GiB).
    pub max_factor_bytes: u64,
    /// Relative residual at which conjugate gradient stops (sizes over [`DIRECT_MAX_SIZE`]).
    pub cg_tolerance: f64,
    /// The most conjugate-gradient iterations per channel and size.
    pub cg_max_iterations: usize,
}

impl FitSettings {
    /// The defaults: `S = 0.001`, 8 polish sweeps, a 2 GiB factor budget, CG to 1e-10.
    pub const fn new(size: usize, storage: Storage) -> Self {
        Self {
            size,
            storage,
            smoothness: 0.001,
            max_polish_sweeps: 8,
            max_factor_bytes: 2 << 30,
            cg_tolerance: 1e-10,
            cg_max_iterations: 20_000,
        }
    }

    fn validate(&self) -> Result<()> {
        check_size(self.size)?;
        if !(self.smoothness.is_finite() && self.smoothness >= 0.0) {
            return Err(Error::new(
                ErrorKind::InvalidSetting,
                format!("smoothness {} must be finite and >= 0", self.smoothness),
            ));
        }
        Ok(())
    }
}

/// The pixels to fit: every (source, graded target) pixel of every pair added, kept as 48-bit
/// keys (8 bytes a pixel) so that the fit can merge identical pairs and assemble the normal
/// equations at any LUT size.
#[derive(Debug, Clone, Default)]
pub struct Pairs {
    /// Every pixel as `source << 24 | target` (24-bit RGB codes each).
    keys: Vec<u64>,
}

impl Pairs {
    /// No pixels yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Pixels added so far.
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// Whether no pixel was added.
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// Adds every pixel of a source image and its graded target (8-bit sRGB codes; the
    /// coordinate and the target are code / 255). Errors if the sizes differ.
    pub fn add_pair(&mut self, source: &Rgb8Image, target: &Rgb8Image) -> Result<()> {
        if (source.width(), source.height()) != (target.width(), target.height()) {
            return Err(Error::new(
                ErrorKind::SizeMismatch,
                format!(
                    "the source is {}x{} but the graded target is {}x{}; grade the same \
                     screenshot, uncropped",
                    source.width(),
                    source.height(),
                    target.width(),
                    target.height()
                ),
            ));
        }
        self.keys
            .reserve(source.width() as usize * source.height() as usize);
        for (s, t) in source.pixels().zip(target.pixels()) {
            self.keys.push((rgb24(s) << 24) | rgb24(t));
        }
        Ok(())
    }

    /// The distinct pairs in key order, with their counts.
    fn distinct(&self) -> Vec<(u64, u64)> {
        let mut keys = self.keys.clone();
        keys.sort_unstable();
        let mut unique: Vec<(u64, u64)> = Vec::new();
        for k in keys {
            match unique.last_mut() {
                Some((last, c)) if *last == k => *c += 1,
                _ => unique.push((k, 1)),
            }
        }
        unique
    }
}

/// The data part of the normal equations at one size: `A^T A` on the stencil and `A^T T`, in
/// f64, accumulated over the distinct pairs in key order (so the same pixels give the same bits).
struct Data {
    /// `A^T A` entry `(e, e + STENCIL[s])` at `ata[e][s]`, stored by the smaller index `e`
    /// only (and the diagonal).
    ata: Vec<[f64; 33]>,
    atb: Vec<[f64; 3]>,
    /// Pixels that touch each entry with a nonzero weight.
    reach: Vec<u32>,
    pixels: u64,
}

impl Data {
    // The corner and channel loops index several parallel arrays at once.
    #[allow(clippy::needless_range_loop)]
    fn assemble(distinct: &[(u64, u64)], n: usize) -> Self {
        let n3 = n * n * n;
        let mut data = Self {
            ata: vec![[0.0; 33]; n3],
            atb: vec![[0.0; 3]; n3],
            reach: vec![0; n3],
            pixels: 0,
        };
        let axis: Vec<(usize, f64)> = (0..=255u8)
            .map(|c| {
                let (i, f) = axis_cell(code_coordinate(c), n);
                (i, f64::from(f))
            })
            .collect();
        for &(key, count) in distinct {
            let s = unrgb24(key >> 24);
            let t = unrgb24(key & 0xff_ffff).map(|c| f64::from(c) / 255.0);
            let [(ir, fr), (ig, fg), (ib, fb)] = s.map(|c| axis[usize::from(c)]);
            let base = ir + n * (ig + n * ib);
            let cnt = count as f64;
            let mut w = [0.0f64; 8];
            let mut idx = [0usize; 8];
            for (c, (wc, ic)) in w.iter_mut().zip(idx.iter_mut()).enumerate() {
                let (dr, dg, db) = (c & 1, (c >> 1) & 1, c >> 2);
                *wc = (if dr == 1 { fr } else { 1.0 - fr })
                    * (if dg == 1 { fg } else { 1.0 - fg })
                    * (if db == 1 { fb } else { 1.0 - fb });
                *ic = base + dr + n * (dg + n * db);
            }
            // Corner indices increase with the corner number, so a <= b gives idx[a] <= idx[b]:
            // the pair is stored at the smaller index, offset = corner b's bits minus a's.
            for a in 0..8 {
                if w[a] == 0.0 {
                    continue;
                }
                data.reach[idx[a]] = data.reach[idx[a]].saturating_add(count as u32);
                let row = &mut data.ata[idx[a]];
                let wa = cnt * w[a];
                for b in a..8 {
                    let d = [
                        (b & 1) as i32 - (a & 1) as i32,
                        ((b >> 1) & 1) as i32 - ((a >> 1) & 1) as i32,
                        (b >> 2) as i32 - (a >> 2) as i32,
                    ];
                    row[slot(d)] += wa * w[b];
                }
                for c in 0..3 {
                    data.atb[idx[a]][c] += wa * t[c];
                }
            }
            data.pixels += count;
        }
        data
    }

    /// The data mass of each entry: `sum_p w_pe`, the pixels it stands for (a pixel's 8
    /// weights sum to 1): the row sums of `A^T A`.
    fn mass(&self, n: usize) -> Vec<f64> {
        (0..self.ata.len())
            .map(|e| {
                (0..STENCIL.len())
                    .filter_map(|s| {
                        neighbour(n, e, STENCIL[s]).map(|f| stencil_get(&self.ata, e, s, f))
                    })
                    .sum()
            })
            .collect()
    }
}

fn rgb24(c: [u8; 3]) -> u64 {
    u64::from(c[0]) | (u64::from(c[1]) << 8) | (u64::from(c[2]) << 16)
}

fn unrgb24(k: u64) -> [u8; 3] {
    [k as u8, (k >> 8) as u8, (k >> 16) as u8]
}

/// How the solve went.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct FitStats {
    /// Pixels in the equations.
    pub pixels: u64,
    /// Unknowns per channel (`N^3`).
    pub unknowns: usize,
    /// Entries that at least one pixel touches.
    pub reached_entries: usize,
    /// How the continuous solution was found.
    pub solve: SolveInfo,
    /// Seconds to merge the pixels, assemble the normal equations and solve them.
    pub solve_seconds: f64,
    /// Seconds of quantization and polish.
    pub polish_seconds: f64,
    /// Distinct (source, target) pixel pairs the polish evaluates.
    pub distinct_pixels: usize,
    /// Entry-channel moves the polish kept.
    pub polish_moves: u64,
    /// Polish sweeps run.
    pub polish_sweeps: u32,
    /// The polish's objective (module docs) after rounding and after polishing, summed over
    /// the channels, in codes squared: the polish never raises it.
    pub objective_rounded: f64,
    /// See [`FitStats::objective_rounded`].
    pub objective_polished: f64,
}

/// A fitted LUT.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The solution before quantization.
    pub continuous: Lut,
    /// The quantized, polished LUT: values the storage holds exactly.
    pub lut: Lut,
    /// The storage codes of [`Fit::lut`] (see [`Storage::code`]).
    pub codes: Vec<[i32; 3]>,
    /// Per entry: `sum_p w_pe`, the pixels it stands for (a pixel's weights sum to 1).
    pub mass: Vec<f64>,
    /// Per entry: the pixels that touch it with a nonzero weight.
    pub reach: Vec<u32>,
    /// How it went.
    pub stats: FitStats,
}

/// `M` with its stencil rows complete (smoothness and `eps` added), the right-hand sides, and
/// the regularization alone (`R = lambda D^T D + eps I`, `B_R = eps I`) for the polish.
struct System {
    n: usize,
    m: Vec<[f64; 33]>,
    b: Vec<[f64; 3]>,
    reg: Vec<[f64; 33]>,
    reg_b: Vec<[f64; 3]>,
}

/// The neighbour of entry `e` of a lattice of `n` at stencil offset `d`, if inside.
fn neighbour(n: usize, e: usize, d: [i32; 3]) -> Option<usize> {
    let c = [(e % n) as i32, ((e / n) % n) as i32, (e / (n * n)) as i32];
    let n = n as i32;
    let q = [c[0] + d[0], c[1] + d[1], c[2] + d[2]];
    if q.iter().all(|&v| (0..n).contains(&v)) {
        Some((q[0] + n * (q[1] + n * q[2])) as usize)
    } else {
        None
    }
}

/// `S(e, f)` for `f = e + STENCIL[s]` from a stencil stored by the smaller index.
fn stencil_get(m: &[[f64; 33]], e: usize, s: usize, f: usize) -> f64 {
    if f >= e {
        m[e][s]
    } else {
        let d = STENCIL[s];
        m[f][slot([-d[0], -d[1], -d[2]])]
    }
}

fn build_system(eq: &Data, n: usize, smoothness: f64) -> System {
    let n3 = n * n * n;
    let per_entry = eq.pixels as f64 / n3 as f64;
    let lambda = smoothness * per_entry;
    let eps = 1e-9 * per_entry.max(1.0);
    let mut reg = vec![[0.0f64; 33]; n3];
    let mut reg_b = vec![[0.0f64; 3]; n3];
    if lambda > 0.0 {
        // Each row (1, -2, 1) at (e - s, e, e + s) adds lambda r r^T.
        for e in 0..n3 {
            for axis in 0..3 {
                let mut minus = [0i32; 3];
                minus[axis] = -1;
                let mut plus = [0i32; 3];
                plus[axis] = 1;
                let (Some(lo), Some(hi)) = (neighbour(n, e, minus), neighbour(n, e, plus)) else {
                    continue;
                };
                let mut two = [0i32; 3];
                two[axis] = 2;
                reg[lo][CENTRE] += lambda;
                reg[e][CENTRE] += 4.0 * lambda;
                reg[hi][CENTRE] += lambda;
                reg[lo][slot(plus)] += -2.0 * lambda;
                reg[e][slot(plus)] += -2.0 * lambda;
                reg[lo][slot(two)] += lambda;
            }
        }
    }
    let step = 1.0 / (n - 1) as f64;
    for e in 0..n3 {
        reg[e][CENTRE] += eps;
        let c = [e % n, (e / n) % n, e / (n * n)];
        for ch in 0..3 {
            reg_b[e][ch] = eps * c[ch] as f64 * step;
        }
    }
    let m = eq
        .ata
        .iter()
        .zip(&reg)
        .map(|(a, r)| std::array::from_fn(|s| a[s] + r[s]))
        .collect();
    let b = eq
        .atb
        .iter()
        .zip(&reg_b)
        .map(|(a, r)| std::array::from_fn(|c| a[c] + r[c]))
        .collect();
    System {
        n,
        m,
        b,
        reg,
        reg_b,
    }
}

/// Solves `M X = B` (upper triangle of `M` in CSC, `lsq`'s sparse Cholesky, AMD ordering).
/// Returns the solution and the factor's nonzeros.
fn solve_direct(sys: &System, max_factor_bytes: u64) -> Result<(Mat<f64>, usize)> {
    let n3 = sys.m.len();
    // Column `f` of the upper triangle holds rows `e <= f`: the entries at offsets `d` with a
    // non-positive linear index, ascending.
    let nn = sys.n as i64;
    let lin = |d: [i32; 3]| i64::from(d[0]) + nn * i64::from(d[1]) + nn * nn * i64::from(d[2]);
    let mut lower_offsets: Vec<usize> = (0..STENCIL.len())
        .filter(|&s| lin(STENCIL[s]) <= 0)
        .collect();
    lower_offsets.sort_by_key(|&s| lin(STENCIL[s]));
    let mut col_ptr = Vec::with_capacity(n3 + 1);
    let mut row_idx = Vec::with_capacity(n3 * 17);
    let mut vals = Vec::with_capacity(n3 * 17);
    col_ptr.push(0usize);
    for f in 0..n3 {
        for &s in &lower_offsets {
            let d = STENCIL[s];
            if let Some(e) = neighbour(sys.n, f, d) {
                // M(e, f) with e <= f is stored at e, offset -d.
                let v = sys.m[e][slot([-d[0], -d[1], -d[2]])];
                if v != 0.0 || e == f {
                    row_idx.push(e);
                    vals.push(v);
                }
            }
        }
        col_ptr.push(row_idx.len());
    }
    let symbolic = SymbolicSparseColMatRef::new_checked(n3, n3, &col_ptr, None, &row_idx);
    let a = SparseColMatRef::new(symbolic, &vals);
    let solve_err =
        |what: &str| Error::new(ErrorKind::Solve, format!("the LUT solve failed: {what}"));
    let b = Mat::<f64>::from_fn(n3, 3, |e, c| sys.b[e][c]);
    // lsq's direct path with faer's AMD ordering: no CG fallback here (sizes above
    // DIRECT_MAX_SIZE are CG from the coarse fit instead), so past the budget the fit refuses.
    match lsq::cholesky(a, &b, lsq::Ordering::Amd, max_factor_bytes) {
        Ok(c) => Ok((c.x, c.factor_nonzeros)),
        Err(f) if f.reason == lsq::Fallback::OverBudget => Err(solve_err(&format!(
            "{f} of {:.1} GiB; use a smaller LUT",
            max_factor_bytes as f64 / (1u64 << 30) as f64
        ))),
        Err(f) => Err(solve_err(&f.to_string())),
    }
}

/// Sizes up to this are solved directly (sparse Cholesky); larger ones by conjugate gradient
/// warm-started from the fit at about half the size (module docs).
pub const DIRECT_MAX_SIZE: usize = 17;

/// How the continuous solution was found.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SolveInfo {
    /// The sizes solved, coarsest first (the last is the LUT's).
    pub sizes: Vec<usize>,
    /// Nonzeros of the Cholesky factor at the coarsest size.
    pub factor_nonzeros: usize,
    /// Conjugate-gradient iterations per finer size (the most over the three channels).
    pub cg_iterations: Vec<usize>,
}

/// The continuous solution at size `n` (recursively through coarser sizes above
/// [`DIRECT_MAX_SIZE`]) and the system it solves.
fn solve_size(
    distinct: &[(u64, u64)],
    n: usize,
    settings: &FitSettings,
    info: &mut SolveInfo,
) -> Result<(Mat<f64>, System, Data)> {
    let data = Data::assemble(distinct, n);
    let sys = build_system(&data, n, settings.smoothness);
    if n <= DIRECT_MAX_SIZE {
        let (x, nnz) = solve_direct(&sys, settings.max_factor_bytes)?;
        info.sizes.push(n);
        info.factor_nonzeros = nnz;
        return Ok((x, sys, data));
    }
    let coarse_n = n.div_ceil(2).max(DIRECT_MAX_SIZE.min(n - 1));
    let (coarse, _, _) = solve_size(distinct, coarse_n, settings, info)?;
    let coarse_lut = Lut::from_entries(
        coarse_n,
        (0..coarse.nrows())
            .map(|e| [0, 1, 2].map(|c| coarse[(e, c)] as f32))
            .collect(),
    )?;
    // The coarse LUT sampled at the fine lattice points: exact nesting for N = 2 N' - 1.
    let s = (n - 1) as f32;
    let x0 = Mat::<f64>::from_fn(n * n * n, 3, |e, c| {
        let u = [e % n, (e / n) % n, e / (n * n)].map(|i| i as f32 / s);
        f64::from(coarse_lut.sample(u)[c])
    });
    let (x, iterations) = solve_cg(&sys, &x0, settings)?;
    info.sizes.push(n);
    info.cg_iterations.push(iterations);
    Ok((x, sys, data))
}

/// Jacobi-preconditioned conjugate gradient (`lsq::cg`) on the full symmetric `M`, per
/// channel, from `x0`.
fn solve_cg(sys: &System, x0: &Mat<f64>, settings: &FitSettings) -> Result<(Mat<f64>, usize)> {
    use faer::Col;
    let n = sys.n;
    let n3 = sys.m.len();
    let mut col_ptr = Vec::with_capacity(n3 + 1);
    let mut row_idx = Vec::with_capacity(n3 * 33);
    let mut vals = Vec::with_capacity(n3 * 33);
    col_ptr.push(0usize);
    let nn = n as i64;
    let lin = |d: [i32; 3]| i64::from(d[0]) + nn * i64::from(d[1]) + nn * nn * i64::from(d[2]);
    let mut offsets: Vec<usize> = (0..STENCIL.len()).collect();
    offsets.sort_by_key(|&s| lin(STENCIL[s]));
    for f in 0..n3 {
        for &s in &offsets {
            if let Some(e) = neighbour(n, f, STENCIL[s]) {
                let v = stencil_get(&sys.m, f, s, e);
                if v != 0.0 || e == f {
                    row_idx.push(e);
                    vals.push(v);
                }
            }
        }
        col_ptr.push(row_idx.len());
    }
    let full = SparseColMatRef::new(
        SymbolicSparseColMatRef::new_checked(n3, n3, &col_ptr, None, &row_idx),
        &vals,
    );
    let inv_diag = Col::<f64>::from_fn(n3, |e| 1.0 / sys.m[e][CENTRE]);
    let rhs = Mat::<f64>::from_fn(n3, 3, |e, c| sys.b[e][c]);
    let mut x = x0.clone();
    let iterations = lsq::cg(
        full,
        &inv_diag,
        &rhs,
        &mut x,
        settings.cg_tolerance,
        settings.cg_max_iterations,
    )
    .map_err(|e| {
        Error::new(
            ErrorKind::Solve,
            match e {
                lsq::CgFailure::OutOfMemory => "out of memory for the CG scratch".to_string(),
                lsq::CgFailure::NoConvergence { rel_residual } => format!(
                    "the LUT solve did not converge in {} iterations (relative residual \
                     {rel_residual:.2e}); raise the smoothness",
                    settings.cg_max_iterations
                ),
                lsq::CgFailure::Failed(what) => format!("the LUT solve failed: {what}"),
                lsq::CgFailure::NonFinite => "the LUT solve gave non-finite entries".to_string(),
            },
        )
    })?;
    Ok((x, iterations))
}

/// Fits a LUT to the pixels: solve, quantize, polish (see the module docs).
pub fn fit(pairs: &Pairs, settings: &FitSettings) -> Result<Fit> {
    settings.validate()?;
    if pairs.is_empty() {
        return Err(Error::new(
            ErrorKind::Solve,
            "no pixels to fit: give at least one source and graded image",
        ));
    }
    let n = settings.size;
    let t0 = Instant::now();
    let distinct = pairs.distinct();
    let mut solve_info = SolveInfo::default();
    let (x, sys, data) = solve_size(&distinct, n, settings, &mut solve_info)?;
    let n3 = sys.m.len();
    let continuous = Lut::from_entries(
        n,
        (0..n3)
            .map(|e| [x[(e, 0)] as f32, x[(e, 1)] as f32, x[(e, 2)] as f32])
            .collect(),
    )?;
    let solve_seconds = t0.elapsed().as_secs_f64();

    let t1 = Instant::now();
    let storage = settings.storage;
    let mut codes: Vec<[i32; 3]> = (0..n3)
        .map(|e| [0, 1, 2].map(|c| storage.code(x[(e, c)] as f32)))
        .collect();
    let mut stats = FitStats {
        pixels: data.pixels,
        unknowns: n3,
        reached_entries: data.reach.iter().filter(|&&r| r > 0).count(),
        solve: solve_info,
        solve_seconds,
        distinct_pixels: distinct.len(),
        ..Default::default()
    };
    let neighbours: Vec<Vec<(usize, usize)>> = (0..n3)
        .map(|e| {
            (0..STENCIL.len())
                .filter_map(|s| neighbour(n, e, STENCIL[s]).map(|f| (s, f)))
                .collect()
        })
        .collect();
    let samples = Samples::new(&distinct, n);
    // The channels are independent: polish them in parallel (each deterministic on its own).
    let polished: Vec<(Vec<i32>, Polished)> = (0..3)
        .into_par_iter()
        .map(|c| {
            let mut column: Vec<i32> = codes.iter().map(|k| k[c]).collect();
            let result = polish_channel(
                &sys,
                &samples,
                storage,
                &mut column,
                c,
                &neighbours,
                settings.max_polish_sweeps,
            );
            (column, result)
        })
        .collect();
    for (c, (column, p)) in polished.into_iter().enumerate() {
        for (k, v) in codes.iter_mut().zip(column) {
            k[c] = v;
        }
        stats.objective_rounded += p.before;
        stats.objective_polished += p.after;
        stats.polish_moves += p.moves;
        stats.polish_sweeps = stats.polish_sweeps.max(p.sweeps);
    }
    let lut = Lut::from_entries(
        n,
        codes.iter().map(|k| k.map(|v| storage.value(v))).collect(),
    )?;
    stats.polish_seconds = t1.elapsed().as_secs_f64();
    Ok(Fit {
        continuous,
        lut,
        codes,
        mass: data.mass(n),
        reach: data.reach,
        stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every stencil offset has its own slot and its mirror is in the stencil.
    #[test]
    fn stencil_slots_are_a_bijection() {
        for (s, d) in STENCIL.iter().enumerate() {
            assert_eq!(slot(*d), s);
            let m = [-d[0], -d[1], -d[2]];
            assert!(STENCIL.contains(&m));
        }
    }

    /// The assembled `M` is symmetric: `get(e, s, f) == get(f, mirror, e)`.
    #[test]
    fn assembled_matrix_is_symmetric() {
        let distinct: Vec<(u64, u64)> = (0..200u64)
            .map(|i| {
                (
                    ((i * 37 % 256) | (i * 91 % 256) << 8 | (i * 13 % 256) << 16) << 24,
                    1,
                )
            })
            .collect();
        let data = Data::assemble(&distinct, 4);
        let sys = build_system(&data, 4, 0.3);
        for e in 0..64 {
            for (s, d) in STENCIL.iter().enumerate() {
                if let Some(f) = neighbour(4, e, *d) {
                    let back = slot([-d[0], -d[1], -d[2]]);
                    assert_eq!(
                        stencil_get(&sys.m, e, s, f),
                        stencil_get(&sys.m, f, back, e)
                    );
                }
            }
        }
    }

    /// Conjugate gradient from the coarse fit reaches the Cholesky solution of the same system
    /// to 1e-6 (a hundredth of a 10-bit code): N = 21 from N = 17, on a smooth grade over a
    /// scattered half of the cube.
    #[test]
    fn cg_from_the_coarse_fit_matches_cholesky() {
        let mut distinct: Vec<(u64, u64)> = (0..6000u64)
            .map(|i| {
                let s = [(i * 37) % 256, (i * 91 + 7) % 200, (i * 13 + 3) % 256];
                let t = [s[0] * 3 / 4, (s[1] + s[2]) / 2, 255 - s[2]];
                let key = |c: [u64; 3]| c[0] | (c[1] << 8) | (c[2] << 16);
                ((key(s) << 24) | key(t), 1 + i % 3)
            })
            .collect();
        distinct.sort_unstable();
        distinct.dedup_by_key(|d| d.0);
        let settings = FitSettings::new(21, Storage::Rgba16f);
        let mut info = SolveInfo::default();
        let (x, sys, _) = solve_size(&distinct, 21, &settings, &mut info).unwrap();
        assert_eq!(info.sizes, vec![17, 21]);
        let (direct, _) = solve_direct(&sys, settings.max_factor_bytes).unwrap();
        let worst = (0..x.nrows())
            .flat_map(|e| (0..3).map(move |c| (e, c)))
            .map(|(e, c)| (x[(e, c)] - direct[(e, c)]).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "CG off Cholesky by {worst} ({info:?})");
    }
}
