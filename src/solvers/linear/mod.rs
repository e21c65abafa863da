//! Sparse linear algebra: the block sparsity of the normal equations and their
//! Cholesky factorization. The only module of the crate that imports faer.

mod cholesky;
mod pattern;

pub use cholesky::{CholeskyError, SparseCholesky};
pub use pattern::{BlockPattern, BlockSlot};
