//! Sparse linear least squares: the normal equations of rows `r_k = sum_i c_ki x_i`, split
//! into independent components, each solved by sparse Cholesky within a memory budget or by
//! conjugate gradient past it.
//!
//! Definition: the rows couple the unknowns; two unknowns belong to the same connected
//! component when a chain of rows joins them (union-find over the rows, [`components`]). Each
//! component `C` is an independent problem
//!
//! ```text
//! N_C = A_C^T A_C + lambda^2 I          (symmetric positive definite for lambda > 0)
//! N_C X_C = B_C                         (X: one column per right-hand side)
//! ```
//!
//! ([`assemble`]) assembled in f64 from row blocks: every run of consecutive rows with the same
//! columns gives one block of summed products `sum c_i c_j`; each column is gathered from the
//! blocks that contain it, in block order, through a dense scatter map, with the regularization
//! first. Every sum therefore happens in the same order on any thread count, and memory stays
//! proportional to the block entries (a million unknowns take a few hundred MB, not a map node
//! per entry).
//!
//! The fill-reducing ordering `P` is faer's COLAMD on the block matrix `B` (one row per block,
//! `pattern(N_C) = pattern(B^T B)`), and the permuted upper triangle of `P N_C P^T` is assembled
//! directly, so faer's sparse Cholesky runs with the identity ordering and copies nothing.
//! After the symbolic phase its memory is known exactly (`len_val` factor values plus the numeric
//! scratch); when that exceeds [`Limits::max_factor_bytes`], or the numeric factorization fails,
//! [`solve`] falls back to faer's conjugate gradient with a Jacobi (diagonal) preconditioner,
//! warm-started from the caller's `X0` (for a regularized problem `B = lambda^2 X0`, the start
//! is usually close to the answer), one column at a time; [`Solved::fallback`] says why.
//!
//! Why per component? Components are independent blocks: a small one is factorized in
//! microseconds, a pathological one (huge fill) falls back alone, and a caller can run them in
//! parallel while each solve is sequential (`Par::Seq`), so the bytes do not depend on the
//! thread count.
//!
//! Main items: [`Rows`] (the rows in compressed form), [`Component`] and [`components`],
//! [`assemble`] into a [`Csc`], [`solve`] with its [`Limits`], returning [`Solved`] (the
//! solution, the [`Method`] used and the [`Fallback`] reason); [`cholesky`], the direct path
//! alone, on any upper triangle with a chosen [`Ordering`], and [`Symbolic`], its symbolic
//! phase kept for many matrices of one pattern; [`cg`], the iterative path alone (Jacobi CG
//! from a warm start, the fallback of [`solve`] and the grading fit's large lattices).
//!
//! ```
//! use faer::Mat;
//!
//! // Two unknowns tied by the row x0 - x1 (= 0), pulled toward 0 and 1 with lambda^2 = 1.
//! let rows = lsq::Rows { ptr: vec![0, 2], cols: vec![0, 1], vals: vec![1.0, -1.0] };
//! let comps = lsq::components(&rows, 2);
//! assert_eq!(comps.len(), 1);
//! let (mat, _) = lsq::assemble(&rows, &comps[0], &[0, 1], 1.0);
//! let x0 = Mat::<f64>::from_fn(2, 1, |i, _| i as f64);
//! let limits = lsq::Limits { max_factor_bytes: 1 << 20, cg_tolerance: 1e-12, cg_max_iterations: 100 };
//! let s = lsq::solve(&mat, &x0, 1.0, limits).unwrap();
//! assert_eq!((s.method, s.fallback), (lsq::Method::Cholesky, None));
//! // (N x = x0 with N = [[2, -1], [-1, 2]]: x = (1/3, 2/3).)
//! assert!((s.x[(0, 0)] - 1.0 / 3.0).abs() < 1e-12 && (s.x[(1, 0)] - 2.0 / 3.0).abs() < 1e-12);
//! ```
//!
//! `lsq` knows no seams, texels or images: rows and matrices in, solutions and a fallback
//! reason out. Its users: `stitch` ([`solve`] on the seam rows of a lightmap), the grading fit
//! ([`cholesky`] with [`Ordering::Amd`] on its LUT lattice, no CG fallback: it refuses past its
//! budget) and `restitch` ([`Symbolic`], one symbolic factorization reused over the channels
//! and iterations of its Gauss-Newton solve), each with the same bytes as its own faer calls
//! before.
//!
//! Why these dependencies: `faer` (COLAMD, the sparse Cholesky, CG), and nothing else.
//!
//! Reference: Davis, "Direct Methods for Sparse Linear Systems" (SIAM 2006) for the symbolic
//! factorization; Davis, Gilbert, Larimore and Ng, "A column approximate minimum degree ordering
//! algorithm" (ACM TOMS 2004) for COLAMD. Built for the seam stitching of Iwanicki, "Lighting
//! Technology of The Last of Us", SIGGRAPH 2013.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Col, Mat};

mod cg;
mod cholesky;

pub use cg::{CgFailure, cg};
pub use cholesky::{Cholesky, CholeskyFailure, Ordering, Symbolic, cholesky};

/// The rows in compressed form: row `k` is `cols[ptr[k]..ptr[k+1]]` with `vals` alongside
/// (columns ascending and distinct within a row).
#[derive(Debug, Default)]
pub struct Rows {
    /// Row starts: `len() + 1` offsets into `cols` and `vals`, from 0.
    pub ptr: Vec<usize>,
    /// The column (unknown) of each entry.
    pub cols: Vec<u32>,
    /// The coefficient of each entry.
    pub vals: Vec<f64>,
}

impl Rows {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.ptr.len().saturating_sub(1)
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Row `k`: its columns and coefficients.
    pub fn row(&self, k: usize) -> (&[u32], &[f64]) {
        let r = self.ptr[k]..self.ptr[k + 1];
        (&self.cols[r.clone()], &self.vals[r])
    }
}

/// One connected component: its unknowns (global ids, ascending) and rows (ascending).
#[derive(Debug)]
pub struct Component {
    /// The unknowns, global ids, ascending.
    pub unknowns: Vec<u32>,
    /// The rows, ascending.
    pub rows: Vec<u32>,
}

fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let p = parent[a as usize];
        parent[a as usize] = parent[p as usize];
        a = p;
    }
    a
}

/// The connected components of the rows over `n` unknowns, ordered by their smallest unknown.
/// Unknowns that no (nonzero) row touches belong to no component: they keep their value.
pub fn components(rows: &Rows, n: usize) -> Vec<Component> {
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for k in 0..rows.len() {
        let (cols, _) = rows.row(k);
        let Some((&first, rest)) = cols.split_first() else {
            continue;
        };
        for &c in rest {
            let (ra, rb) = (find(&mut parent, first), find(&mut parent, c));
            if ra != rb {
                // Smaller id as root: the union is independent of argument order.
                let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
                parent[hi as usize] = lo;
            }
        }
    }
    let mut comp_of_root = vec![u32::MAX; n];
    let mut comps: Vec<Component> = Vec::new();
    let mut comp_of = vec![u32::MAX; n];
    let mut used = vec![false; n];
    for k in 0..rows.len() {
        for &c in rows.row(k).0 {
            used[c as usize] = true;
        }
    }
    for u in 0..n as u32 {
        if !used[u as usize] {
            continue;
        }
        let r = find(&mut parent, u) as usize;
        if comp_of_root[r] == u32::MAX {
            comp_of_root[r] = comps.len() as u32;
            comps.push(Component {
                unknowns: Vec::new(),
                rows: Vec::new(),
            });
        }
        comp_of[u as usize] = comp_of_root[r];
        comps[comp_of_root[r] as usize].unknowns.push(u);
    }
    for k in 0..rows.len() {
        if let Some(&c) = rows.row(k).0.first() {
            comps[comp_of[c as usize] as usize].rows.push(k as u32);
        }
    }
    comps
}

/// Which solver a component used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Sparse Cholesky (faer, the ordering of [`assemble`]).
    Cholesky,
    /// Jacobi-preconditioned conjugate gradient, warm-started from `X0`.
    Cg,
}

/// Why [`solve`] fell back from Cholesky to conjugate gradient.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fallback {
    /// The symbolic factorization failed (its index arithmetic overflowed).
    Symbolic,
    /// The factor and its scratch would take more than [`Limits::max_factor_bytes`].
    OverBudget,
    /// The factor's values or scratch could not be allocated.
    OutOfMemory,
    /// The numeric factorization failed (the matrix is not numerically positive definite).
    Factorization,
    /// The triangular solves gave a value that is not finite.
    NonFinite,
}

/// The solution of one component: `x` is `unknowns x columns`.
#[derive(Debug)]
pub struct Solved {
    /// The solution, in component-local order (not permuted).
    pub x: Mat<f64>,
    /// The solver that produced it.
    pub method: Method,
    /// Why Cholesky was not used (`None` with [`Method::Cholesky`]).
    pub fallback: Option<Fallback>,
    /// Estimated factor memory (values plus numeric scratch), also when over budget.
    pub factor_bytes: u64,
    /// CG iterations (the most over the columns; 0 with Cholesky).
    pub cg_iterations: usize,
    /// Seconds in the symbolic factorization (ordering included).
    pub symbolic_seconds: f64,
    /// Seconds in the numeric factorization.
    pub numeric_seconds: f64,
    /// Seconds in the triangular solves or the CG iterations.
    pub solve_seconds: f64,
}

/// Solver limits.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// The most bytes the factor values plus the numeric scratch may take; past it, CG.
    pub max_factor_bytes: u64,
    /// Relative residual `|b - N x| / |b|` at which CG stops.
    pub cg_tolerance: f64,
    /// Iteration cap of CG per column; not converging by then is an error.
    pub cg_max_iterations: usize,
}

/// The matrix `P N_C P^T` of one component in CSC form, `P` its fill-reducing ordering:
/// the upper triangle only (rows ascending per column, the diagonal last), which is all the
/// Cholesky factorization reads.
#[derive(Debug)]
pub struct Csc {
    /// Order of the matrix (the component's unknowns).
    pub n: usize,
    /// Column starts into `row_idx` and `vals` (`n + 1` offsets).
    pub col_ptr: Vec<usize>,
    /// Row of each entry (ascending per column, the diagonal last).
    pub row_idx: Vec<usize>,
    /// Value of each entry.
    pub vals: Vec<f64>,
    /// `fwd[k]`: the component-local unknown at position `k` of the ordering.
    pub fwd: Vec<usize>,
    /// `inv[u]`: the position of component-local unknown `u` (the inverse of `fwd`).
    pub inv: Vec<usize>,
}

impl Csc {
    /// The upper triangle as a faer matrix.
    pub fn upper(&self) -> SparseColMatRef<'_, usize, f64> {
        SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(
                self.n,
                self.n,
                &self.col_ptr,
                None,
                &self.row_idx,
            ),
            &self.vals,
        )
    }

    /// Both triangles (for the CG fallback's matrix-vector products): column `j` is the upper
    /// column `j` followed by row `j` of the upper triangle below the diagonal.
    fn full(&self) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let n = self.n;
        let mut count = vec![0usize; n + 1];
        for j in 0..n {
            for p in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[p];
                count[j + 1] += 1;
                if i != j {
                    count[i + 1] += 1;
                }
            }
        }
        for j in 0..n {
            count[j + 1] += count[j];
        }
        let mut next = count.clone();
        let mut rows = vec![0usize; count[n]];
        let mut vals = vec![0.0f64; count[n]];
        // Columns in ascending order: column j's upper entries (rows <= j) land first, in
        // ascending row order, then the mirrored entries (rows > j) in ascending order.
        for j in 0..n {
            for p in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[p];
                rows[next[j]] = i;
                vals[next[j]] = self.vals[p];
                next[j] += 1;
            }
            for p in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[p];
                if i != j {
                    rows[next[i]] = j;
                    vals[next[i]] = self.vals[p];
                    next[i] += 1;
                }
            }
        }
        (count, rows, vals)
    }
}

/// Calls `f(cols, block)` for each run of consecutive rows of `comp` with the same columns
/// (local indices, ascending): `block` is the `m x m` row-major sum of their outer products
/// `c c^T`, accumulated in row order (the upper half, then mirrored: the two halves are the same
/// products in the same order). Consecutive rows often share their columns (in `stitch`,
/// neighbouring stitching points share their footprints), which cuts the assembled entries by
/// about the rows-per-block factor.
fn for_each_block(
    rows: &Rows,
    comp: &Component,
    local_of: &[u32],
    mut f: impl FnMut(&[usize], &[f64]),
) {
    let mut cols: Vec<usize> = Vec::with_capacity(8);
    let mut block = [0.0f64; 64];
    let mut current: Option<&[u32]> = None;
    let mut flush = |cols: &[usize], block: &mut [f64; 64]| {
        let m = cols.len();
        for a in 0..m {
            for b in a + 1..m {
                block[b * m + a] = block[a * m + b];
            }
        }
        f(cols, &block[..m * m]);
    };
    for &k in &comp.rows {
        let (rc, rv) = rows.row(k as usize);
        if current != Some(rc) {
            if current.is_some() {
                flush(&cols, &mut block);
            }
            current = Some(rc);
            cols.clear();
            cols.extend(rc.iter().map(|&c| local_of[c as usize] as usize));
            block = [0.0; 64];
        }
        let m = rc.len();
        for (a, (out, &va)) in block.chunks_exact_mut(m.max(1)).zip(rv).enumerate() {
            for (o, &vb) in out[a..].iter_mut().zip(&rv[a..]) {
                *o += va * vb;
            }
        }
    }
    if current.is_some() {
        flush(&cols, &mut block);
    }
}

/// Assembles `P (A_C^T A_C + l2 I) P^T` for one component (upper triangle), `P` the COLAMD
/// ordering of the block matrix. `local_of[u]` is global unknown `u`'s index in its component.
///
/// The row blocks of `for_each_block` are stored once (columns and `m x m` values), and a
/// counting sort by column lists, for every unknown, the blocks containing it in block order:
/// that is the pattern of the block matrix `B` (one row per block) with
/// `pattern(N_C) = pattern(B^T B)`, on which COLAMD computes the fill-reducing ordering (the
/// elements are given to it directly, so it never sees the larger graph of `N_C`). Each column
/// of the permuted matrix is then gathered with a dense scatter map: `l2` on the diagonal
/// first, then each block's row for that unknown in block order, equal rows summed as they
/// come; entries below the diagonal are skipped, and the few left are sorted by row. Every
/// entry is thus the same left-to-right sum on any thread count, and the work is linear in the
/// block entries.
///
/// Returns the matrix and the seconds spent in COLAMD.
pub fn assemble(rows: &Rows, comp: &Component, local_of: &[u32], l2: f64) -> (Csc, f64) {
    let n = comp.unknowns.len();
    // The blocks, stored once: columns, and where each block's values start.
    // Capacity for one block per row (an upper bound; usually a third of it is used).
    let entries_bound: usize = comp
        .rows
        .iter()
        .map(|&k| rows.row(k as usize).0.len())
        .sum();
    let mut blk_ptr: Vec<usize> = Vec::with_capacity(comp.rows.len() + 1);
    blk_ptr.push(0);
    let mut blk_cols: Vec<u32> = Vec::with_capacity(entries_bound);
    // Values: at most `m^2 <= 8 m` per block (reserved, not touched, beyond what is used).
    let mut blk_vals: Vec<f64> = Vec::with_capacity(entries_bound * 8);
    let mut vbase: Vec<usize> = Vec::with_capacity(comp.rows.len());
    // Incidences per unknown (count, then prefix sum).
    let mut inc_start = vec![0usize; n + 1];
    for_each_block(rows, comp, local_of, |cols, block| {
        for &j in cols {
            inc_start[j + 1] += 1;
            blk_cols.push(j as u32);
        }
        vbase.push(blk_vals.len());
        blk_vals.extend_from_slice(block);
        blk_ptr.push(blk_cols.len());
    });
    let blocks = blk_ptr.len() - 1;
    for j in 0..n {
        inc_start[j + 1] += inc_start[j];
    }
    // `inc[inc_start[u]..inc_start[u + 1]]`: `(block, position in block)` of unknown `u`, in
    // block order (ascending block index: the rows of `B` sorted per column).
    let mut inc: Vec<(usize, u8)> = vec![(0, 0); inc_start[n]];
    let mut next = inc_start.clone();
    for k in 0..blocks {
        for (a, &j) in blk_cols[blk_ptr[k]..blk_ptr[k + 1]].iter().enumerate() {
            inc[next[j as usize]] = (k, a as u8);
            next[j as usize] += 1;
        }
    }
    drop(next);
    let t = std::time::Instant::now();
    let (fwd, inv) = column_ordering(blocks, n, &inc_start, &inc, &blk_ptr, &blk_cols);
    let ordering_seconds = t.elapsed().as_secs_f64();
    // From here on the block columns are positions in the ordering.
    for c in &mut blk_cols {
        *c = inv[*c as usize] as u32;
    }
    // Gather each permuted column through a dense position map (`u32::MAX`: not in it yet).
    let mut pos = vec![u32::MAX; n];
    let mut col_ptr = Vec::with_capacity(n + 1);
    col_ptr.push(0usize);
    // The upper triangle has at most the diagonal plus half of each block's off-diagonal.
    let upper_bound = n + (blk_vals.len() - blk_cols.len()) / 2;
    let mut row_idx: Vec<usize> = Vec::with_capacity(upper_bound);
    let mut vals: Vec<f64> = Vec::with_capacity(upper_bound);
    let mut entries: Vec<(usize, f64)> = Vec::with_capacity(64);
    for (jn, &j) in fwd.iter().enumerate() {
        entries.clear();
        entries.push((jn, l2));
        pos[jn] = 0;
        for &(k, a) in &inc[inc_start[j]..inc_start[j + 1]] {
            let cols = &blk_cols[blk_ptr[k]..blk_ptr[k + 1]];
            let m = cols.len();
            let at = vbase[k] + a as usize * m;
            for (&i, &v) in cols.iter().zip(&blk_vals[at..at + m]) {
                let i = i as usize;
                if i > jn {
                    continue;
                }
                let p = &mut pos[i];
                if *p == u32::MAX {
                    *p = entries.len() as u32;
                    entries.push((i, v));
                } else {
                    entries[*p as usize].1 += v;
                }
            }
        }
        for e in &entries {
            pos[e.0] = u32::MAX;
        }
        entries.sort_unstable_by_key(|e| e.0);
        row_idx.extend(entries.iter().map(|e| e.0));
        vals.extend(entries.iter().map(|e| e.1));
        col_ptr.push(row_idx.len());
    }
    let mat = Csc {
        n,
        col_ptr,
        row_idx,
        vals,
        fwd,
        inv,
    };
    (mat, ordering_seconds)
}

/// The COLAMD ordering `(fwd, inv)` of the columns of the `blocks x n` block matrix whose
/// column `u` holds the blocks `inc[inc_start[u]..inc_start[u + 1]]` (a fill-reducing
/// ordering for `B^T B`); the identity if COLAMD cannot get its scratch memory (the symbolic
/// factorization then measures the fill, and the memory budget decides as usual).
///
/// Columns with identical block lists (in `stitch`, a bilinear footprint's two texels side by
/// side, when the seam runs along a texel column) are indistinguishable for the elimination: they are
/// merged into one column before COLAMD and placed consecutively after it, which halves its
/// input on typical stitching systems. Such columns share their first block, so the groups are found by
/// comparing, block by block, the few columns whose list starts there (no hashing, linear
/// time, the same groups in the same order on every run).
fn column_ordering(
    blocks: usize,
    n: usize,
    inc_start: &[usize],
    inc: &[(usize, u8)],
    blk_ptr: &[usize],
    blk_cols: &[u32],
) -> (Vec<usize>, Vec<usize>) {
    use faer::sparse::linalg::colamd;
    let identity = || ((0..n).collect(), (0..n).collect());
    let list = |u: usize| &inc[inc_start[u]..inc_start[u + 1]];
    let same = |u: usize, v: usize| {
        let (a, b) = (list(u), list(v));
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.0 == y.0)
    };
    // `rep[u]`: the representative (smallest member) of `u`'s group; `group_of[rep]`: its
    // compressed column. Unknowns in no block (none in a component) are their own group.
    let mut rep: Vec<usize> = (0..n).collect();
    for k in 0..blocks {
        let cols = &blk_cols[blk_ptr[k]..blk_ptr[k + 1]];
        for (x, &u) in cols.iter().enumerate() {
            let u = u as usize;
            if rep[u] != u || list(u).first().map(|e| e.0) != Some(k) {
                continue;
            }
            for &v in &cols[x + 1..] {
                let v = v as usize;
                if rep[v] == v && v > u && list(v)[0].0 == k && same(u, v) {
                    rep[v] = u;
                }
            }
        }
    }
    let mut group_of = vec![usize::MAX; n];
    let mut c_ptr: Vec<usize> = Vec::with_capacity(n + 1);
    c_ptr.push(0);
    let mut c_rows: Vec<usize> = Vec::with_capacity(inc.len());
    let mut reps: Vec<usize> = Vec::with_capacity(n);
    for u in 0..n {
        if rep[u] == u {
            group_of[u] = reps.len();
            reps.push(u);
            c_rows.extend(list(u).iter().map(|e| e.0));
            c_ptr.push(c_rows.len());
        }
    }
    let m = reps.len();
    let b = SymbolicSparseColMatRef::new_checked(blocks, m, &c_ptr, None, &c_rows);
    let req = colamd::order_scratch::<usize>(blocks, m, c_rows.len());
    let Ok(mut buf) = MemBuffer::try_new(req) else {
        return identity();
    };
    let mut cfwd = vec![0usize; m];
    let mut cinv = vec![0usize; m];
    if colamd::order(
        &mut cfwd,
        &mut cinv,
        b,
        Default::default(),
        MemStack::new(&mut buf),
    )
    .is_err()
    {
        return identity();
    }
    // Expand: each group's members, ascending, at its compressed position.
    let mut start = vec![0usize; m + 1];
    for u in 0..n {
        start[cinv[group_of[rep[u]]] + 1] += 1;
    }
    for g in 0..m {
        start[g + 1] += start[g];
    }
    let mut fwd = vec![0usize; n];
    let mut inv = vec![0usize; n];
    for u in 0..n {
        let p = &mut start[cinv[group_of[rep[u]]]];
        fwd[*p] = u;
        inv[u] = *p;
        *p += 1;
    }
    (fwd, inv)
}

/// Solves `mat X = l2 X0` (Cholesky within the memory budget, else Jacobi CG from `X0`).
/// `x0` and the returned `x` are in component-local order (not permuted).
pub fn solve(mat: &Csc, x0: &Mat<f64>, l2: f64, limits: Limits) -> Result<Solved, String> {
    let a = mat.upper();
    let t0 = std::time::Instant::now();
    // Right-hand side and warm start in the permuted order.
    let rhs = Mat::<f64>::from_fn(x0.nrows(), x0.ncols(), |k, c| l2 * x0[(mat.fwd[k], c)]);
    let unpermute =
        |x: &Mat<f64>| Mat::<f64>::from_fn(x.nrows(), x.ncols(), |u, c| x[(mat.inv[u], c)]);
    let failed = match cholesky(a, &rhs, Ordering::Identity, limits.max_factor_bytes) {
        Ok(c) => {
            return Ok(Solved {
                x: unpermute(&c.x),
                method: Method::Cholesky,
                fallback: None,
                factor_bytes: c.factor_bytes,
                cg_iterations: 0,
                symbolic_seconds: c.symbolic_seconds,
                numeric_seconds: c.numeric_seconds,
                solve_seconds: t0.elapsed().as_secs_f64() - c.symbolic_seconds - c.numeric_seconds,
            });
        }
        Err(f) => f,
    };
    let (factor_bytes, symbolic_seconds, numeric_seconds, fallback) = (
        failed.factor_bytes,
        failed.symbolic_seconds,
        failed.numeric_seconds,
        failed.reason,
    );
    // Fallback: Jacobi-preconditioned CG on the full matrix, warm-started from `X0`.
    let n = mat.n;
    let mut inv_diag = Col::<f64>::zeros(n);
    for j in 0..n {
        // The diagonal is the last entry of each upper column (`l2` when nothing else).
        let hi = mat.col_ptr[j + 1];
        let d = if hi > mat.col_ptr[j] && mat.row_idx[hi - 1] == j {
            mat.vals[hi - 1]
        } else {
            l2
        };
        inv_diag[j] = 1.0 / d;
    }
    let (f_ptr, f_rows, f_vals) = mat.full();
    let full = SparseColMatRef::new(
        SymbolicSparseColMatRef::new_checked(n, n, &f_ptr, None, &f_rows),
        &f_vals,
    );
    let mut x = Mat::<f64>::from_fn(x0.nrows(), x0.ncols(), |k, c| x0[(mat.fwd[k], c)]);
    let iterations = cg(
        full,
        &inv_diag,
        &rhs,
        &mut x,
        limits.cg_tolerance,
        limits.cg_max_iterations,
    )
    .map_err(|e| match e {
        CgFailure::OutOfMemory => "out of memory for CG scratch".to_string(),
        CgFailure::NoConvergence { rel_residual } => format!(
            "conjugate gradient did not converge in {} iterations (relative residual \
             {rel_residual:.3e} > {:.1e}): raise cg_max_iterations or max_factor_bytes",
            limits.cg_max_iterations, limits.cg_tolerance
        ),
        CgFailure::Failed(what) => format!("conjugate gradient failed: {what}"),
        CgFailure::NonFinite => "conjugate gradient produced a non-finite result".to_string(),
    })?;
    Ok(Solved {
        x: unpermute(&x),
        method: Method::Cg,
        fallback: Some(fallback),
        factor_bytes: if factor_bytes == u64::MAX {
            0
        } else {
            factor_bytes
        },
        cg_iterations: iterations,
        symbolic_seconds,
        numeric_seconds,
        solve_seconds: t0.elapsed().as_secs_f64() - symbolic_seconds - numeric_seconds,
    })
}

#[cfg(test)]
mod tests;
