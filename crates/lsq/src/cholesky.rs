//! The direct path: sparse Cholesky (faer, sequential, the upper triangle) within a memory
//! budget known before any numeric work, once ([`cholesky`]) or with the symbolic phase kept
//! for many matrices of one pattern ([`Symbolic`]).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, Mat, Par, Side};

use crate::Fallback;

/// The fill-reducing ordering of [`cholesky`]'s factorization.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ordering {
    /// The matrix as given (already permuted: [`assemble`](crate::assemble)'s COLAMD order).
    Identity,
    /// faer's approximate minimum degree ordering of the matrix's pattern.
    Amd,
}

/// A successful [`cholesky`]: the solution and what the factor took.
#[derive(Debug)]
pub struct Cholesky {
    /// The solution, one column per right-hand side, in the matrix's order.
    pub x: Mat<f64>,
    /// Values (nonzeros) of the factor.
    pub factor_nonzeros: usize,
    /// Factor values plus numeric scratch, in bytes.
    pub factor_bytes: u64,
    /// Seconds in the symbolic factorization (the ordering included).
    pub symbolic_seconds: f64,
    /// Seconds in the numeric factorization.
    pub numeric_seconds: f64,
}

/// Why [`cholesky`] gave no solution.
#[derive(Debug, Clone)]
pub struct CholeskyFailure {
    /// The step that failed.
    pub reason: Fallback,
    /// faer's error (symbolic or numeric factorization), or which allocation failed (`"out of
    /// memory for the factor"`, `"out of memory"`); empty otherwise.
    pub detail: String,
    /// Factor values plus numeric scratch, in bytes (`u64::MAX` when the symbolic factorization
    /// failed); also when over the budget.
    pub factor_bytes: u64,
    /// Seconds in the symbolic factorization.
    pub symbolic_seconds: f64,
    /// Seconds in the numeric factorization (0 when it did not run).
    pub numeric_seconds: f64,
}

impl std::fmt::Display for CholeskyFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
        match self.reason {
            Fallback::Symbolic => write!(f, "symbolic factorization: {}", self.detail),
            Fallback::OverBudget => write!(
                f,
                "the factor would take {:.2} GiB, over the memory budget",
                gib(self.factor_bytes)
            ),
            Fallback::OutOfMemory => f.write_str(&self.detail),
            Fallback::Factorization => write!(f, "numeric factorization: {}", self.detail),
            Fallback::NonFinite => f.write_str("the solution is not finite"),
        }
    }
}

/// The symbolic phase of a sparse Cholesky factorization (faer, sequential, the upper
/// triangle) for one sparsity pattern, with its exact memory: kept to factorize many matrices
/// of that pattern, as a Gauss-Newton solve does over its iterations and channels. The
/// numbers of [`Symbolic::solve`] do not depend on how often or on which thread it runs.
#[derive(Debug)]
pub struct Symbolic {
    sym: SymbolicCholesky<usize>,
    scratch: StackReq,
    factor_bytes: u64,
    symbolic_seconds: f64,
}

impl Symbolic {
    /// The symbolic factorization of the upper-triangle pattern `upper` with `ordering`, for
    /// `rhs_ncols` right-hand sides, when the factor values and the numeric scratch take at
    /// most `max_factor_bytes` (known exactly here, before any numeric work).
    pub fn new(
        upper: SymbolicSparseColMatRef<'_, usize>,
        ordering: Ordering,
        rhs_ncols: usize,
        max_factor_bytes: u64,
    ) -> Result<Self, CholeskyFailure> {
        let t0 = std::time::Instant::now();
        let ordering = match ordering {
            Ordering::Identity => SymmetricOrdering::Identity,
            Ordering::Amd => SymmetricOrdering::Amd,
        };
        let symbolic =
            factorize_symbolic_cholesky(upper, Side::Upper, ordering, Default::default());
        let symbolic_seconds = t0.elapsed().as_secs_f64();
        let fail = |reason, detail: String, factor_bytes| CholeskyFailure {
            reason,
            detail,
            factor_bytes,
            symbolic_seconds,
            numeric_seconds: 0.0,
        };
        let sym = symbolic.map_err(|e| fail(Fallback::Symbolic, format!("{e:?}"), u64::MAX))?;
        let scratch = sym
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
            .or(sym.solve_in_place_scratch::<f64>(rhs_ncols, Par::Seq));
        let factor_bytes = (sym.len_val() as u64)
            .saturating_mul(8)
            .saturating_add(scratch.size_bytes() as u64);
        if factor_bytes > max_factor_bytes {
            return Err(fail(Fallback::OverBudget, String::new(), factor_bytes));
        }
        Ok(Self {
            sym,
            scratch,
            factor_bytes,
            symbolic_seconds,
        })
    }

    /// Factor values plus numeric scratch, in bytes.
    pub fn factor_bytes(&self) -> u64 {
        self.factor_bytes
    }

    /// Seconds the symbolic factorization took (the ordering included).
    pub fn symbolic_seconds(&self) -> f64 {
        self.symbolic_seconds
    }

    /// Solves `A X = B`, `upper` the upper triangle of the symmetric positive definite `A`
    /// with the pattern given to [`Symbolic::new`] (at most `rhs_ncols` columns in `rhs`).
    /// The result's `symbolic_seconds` are this factorization's.
    pub fn solve(
        &self,
        upper: SparseColMatRef<'_, usize, f64>,
        rhs: &Mat<f64>,
    ) -> Result<Cholesky, CholeskyFailure> {
        let t0 = std::time::Instant::now();
        let fail = |reason, detail: String, numeric_seconds| CholeskyFailure {
            reason,
            detail,
            factor_bytes: self.factor_bytes,
            symbolic_seconds: self.symbolic_seconds,
            numeric_seconds,
        };
        let sym = &self.sym;
        let mut values: Vec<f64> = Vec::new();
        if values.try_reserve_exact(sym.len_val()).is_err() {
            let detail = "out of memory for the factor".to_string();
            return Err(fail(Fallback::OutOfMemory, detail, 0.0));
        }
        let Ok(mut buf) = MemBuffer::try_new(self.scratch) else {
            return Err(fail(
                Fallback::OutOfMemory,
                "out of memory".to_string(),
                0.0,
            ));
        };
        values.resize(sym.len_val(), 0.0);
        let llt = sym.factorize_numeric_llt(
            &mut values,
            upper,
            Side::Upper,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut buf),
            Default::default(),
        );
        let numeric_seconds = t0.elapsed().as_secs_f64();
        let llt =
            llt.map_err(|e| fail(Fallback::Factorization, format!("{e:?}"), numeric_seconds))?;
        let mut x = rhs.clone();
        llt.solve_in_place_with_conj(Conj::No, x.as_mut(), Par::Seq, MemStack::new(&mut buf));
        if !x.col_iter().all(|c| c.iter().all(|v| v.is_finite())) {
            return Err(fail(Fallback::NonFinite, String::new(), numeric_seconds));
        }
        Ok(Cholesky {
            x,
            factor_nonzeros: sym.len_val(),
            factor_bytes: self.factor_bytes,
            symbolic_seconds: self.symbolic_seconds,
            numeric_seconds,
        })
    }
}

/// Solves `A X = B` by sparse Cholesky (faer, sequential), `upper` the upper triangle of the
/// symmetric positive definite `A`, when the factor and its scratch take at most
/// `max_factor_bytes`: [`Symbolic::new`] then [`Symbolic::solve`], once. This is
/// [`solve`](crate::solve)'s direct path, and the whole solve of a caller that has no use for
/// the CG fallback (the grading fit refuses past its budget instead).
pub fn cholesky(
    upper: SparseColMatRef<'_, usize, f64>,
    rhs: &Mat<f64>,
    ordering: Ordering,
    max_factor_bytes: u64,
) -> Result<Cholesky, CholeskyFailure> {
    Symbolic::new(upper.symbolic(), ordering, rhs.ncols(), max_factor_bytes)?.solve(upper, rhs)
}
