//! Sparse linear algebra: the block sparsity of the normal equations and their
//! Cholesky factorization. The only module of the crate that imports faer.

mod cholesky;
mod pattern;
mod schur;

pub use cholesky::{CholeskyError, SparseCholesky};
pub use pattern::{BlockPattern, BlockSlot};
pub use schur::SchurComplement;

/// How LM's linear system is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LinearSolverKind {
    /// Sparse Cholesky of the whole system.
    #[default]
    Cholesky,
    /// Point landmarks eliminated first (Schur complement), then sparse Cholesky
    /// of the reduced system: bundle adjustment and stalk maps.
    Schur,
}

impl LinearSolverKind {
    pub fn name(&self) -> &'static str {
        match self {
            LinearSolverKind::Cholesky => "cholesky",
            LinearSolverKind::Schur => "schur",
        }
    }
}

/// A factorization of one block pattern, reused across LM's trial steps.
pub enum LinearSolver {
    Cholesky(Box<SparseCholesky>),
    Schur(Box<SchurComplement>),
}

impl LinearSolver {
    /// Analyses `pattern`; `landmark[b]` nominates block b for elimination
    /// (ignored by plain Cholesky).
    pub fn new(
        kind: LinearSolverKind,
        pattern: &BlockPattern,
        landmark: &[bool],
    ) -> Result<Self, CholeskyError> {
        Ok(match kind {
            LinearSolverKind::Cholesky => {
                LinearSolver::Cholesky(Box::new(SparseCholesky::new(pattern, 1)?))
            }
            LinearSolverKind::Schur => {
                LinearSolver::Schur(Box::new(SchurComplement::new(pattern, landmark)?))
            }
        })
    }

    /// Factorizes the matrix whose upper triangle in `pattern`'s layout is
    /// `values`, plus diag(`shift`) when given (LM's damping).
    pub fn factorize(
        &mut self,
        pattern: &BlockPattern,
        values: &[f64],
        shift: Option<&[f64]>,
    ) -> Result<(), CholeskyError> {
        match self {
            LinearSolver::Cholesky(c) => c.factorize_shifted(values, shift),
            LinearSolver::Schur(s) => s.factorize(pattern, values, shift),
        }
    }

    /// Solves for one right-hand side in place.
    pub fn solve_in_place(
        &mut self,
        pattern: &BlockPattern,
        rhs: &mut [f64],
    ) -> Result<(), CholeskyError> {
        match self {
            LinearSolver::Cholesky(c) => c.solve_in_place(rhs, 1),
            LinearSolver::Schur(s) => s.solve_in_place(pattern, rhs),
        }
    }
}
