//! The iterative path: Jacobi-preconditioned conjugate gradient (faer, sequential) on a full
//! symmetric positive definite matrix, one right-hand side at a time, warm-started from the
//! caller's solution. [`crate::solve`] falls back to it past the Cholesky budget; the grading
//! fit solves its large LUT lattices with it from the coarser fit.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::matrix_free::InitialGuessStatus;
use faer::matrix_free::conjugate_gradient::{
    CgError, CgParams, conjugate_gradient, conjugate_gradient_scratch,
};
use faer::sparse::SparseColMatRef;
use faer::{Col, Mat, Par};

/// Why [`cg`] gave no solution.
#[derive(Debug, Clone, PartialEq)]
pub enum CgFailure {
    /// The scratch could not be allocated.
    OutOfMemory,
    /// A column did not reach the tolerance within the iteration cap.
    NoConvergence {
        /// Its relative residual `|b - A x| / |b|` then.
        rel_residual: f64,
    },
    /// faer's other failures (the matrix is not positive definite, ...), as faer words them.
    Failed(String),
    /// The result holds a value that is not finite.
    NonFinite,
}

/// Solves `A X = B` by conjugate gradient with the Jacobi preconditioner `inv_diag` (the
/// inverse of `A`'s diagonal), `full` both triangles of `A`, one column of `rhs` at a time,
/// from and into `x` (the warm start), until the relative residual is at most `rel_tolerance`
/// or `max_iters` iterations. Returns the most iterations a column took. Sequential, so the
/// bytes do not depend on the thread count.
pub fn cg(
    full: SparseColMatRef<'_, usize, f64>,
    inv_diag: &Col<f64>,
    rhs: &Mat<f64>,
    x: &mut Mat<f64>,
    rel_tolerance: f64,
    max_iters: usize,
) -> Result<usize, CgFailure> {
    let precond = inv_diag.as_ref().as_diagonal();
    let params = CgParams {
        initial_guess: InitialGuessStatus::MaybeNonZero,
        abs_tolerance: 0.0,
        rel_tolerance,
        max_iters,
        ..Default::default()
    };
    let req = conjugate_gradient_scratch(precond, full, 1, Par::Seq);
    let mut buf = MemBuffer::try_new(req).map_err(|_| CgFailure::OutOfMemory)?;
    let mut iterations = 0usize;
    for c in 0..rhs.ncols() {
        let info = conjugate_gradient(
            x.as_mut().get_mut(.., c..c + 1),
            precond,
            full,
            rhs.as_ref().get(.., c..c + 1),
            params,
            |_| {},
            Par::Seq,
            MemStack::new(&mut buf),
        )
        .map_err(|e| match e {
            CgError::NoConvergence { rel_residual, .. } => {
                CgFailure::NoConvergence { rel_residual }
            }
            other => CgFailure::Failed(format!("{other:?}")),
        })?;
        iterations = iterations.max(info.iter_count);
    }
    if !x.col_iter().all(|c| c.iter().all(|v| v.is_finite())) {
        return Err(CgFailure::NonFinite);
    }
    Ok(iterations)
}
