//! Sparse Cholesky on faer: the fill-reducing ordering and symbolic factorization
//! are computed once per pattern; each solve only refactorizes numerically into a
//! buffer that is reused.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltError;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

use super::BlockPattern;

/// Why a factorization failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum CholeskyError {
    /// The matrix is not positive definite; `scalar` is the failing pivot in the
    /// pattern's numbering.
    #[error("matrix is not positive definite at unknown {scalar}")]
    NotPositiveDefinite { scalar: usize },
    #[error("sparse factorization failed: {0}")]
    Internal(String),
}

/// Below this many unknowns the simplicial factorization is used.
const SUPERNODAL_MIN_SIZE: usize = 300;

/// Symbolic analysis of one pattern and the numeric factor of its last matrix.
pub struct SparseCholesky {
    symbolic: SymbolicCholesky<usize>,
    /// The matrix's pattern, checked once (faer checks a borrowed view on every
    /// construction, an O(nnz) pass per factorization).
    structure: SymbolicSparseColMat<usize>,
    l_values: Vec<f64>,
    mem: MemBuffer,
    par: Par,
    factorized: bool,
}

impl SparseCholesky {
    /// Orders and analyses `pattern`. `threads` > 1 lets faer use rayon.
    pub fn new(pattern: &BlockPattern, threads: usize) -> Result<Self, CholeskyError> {
        let supernodal = pattern.size() >= SUPERNODAL_MIN_SIZE;
        Self::with_layout(pattern, threads, supernodal)
    }

    /// Always simplicial, so [`Self::simplicial_factor`] can hand out L.
    pub fn new_simplicial(pattern: &BlockPattern) -> Result<Self, CholeskyError> {
        Self::with_layout(pattern, 1, false)
    }

    /// L of the last factorization in compressed columns (column pointers, row
    /// indices, values), when the factorization is simplicial.
    pub fn simplicial_factor(&self) -> Option<(&[usize], &[usize], &[f64])> {
        match (self.symbolic.raw(), self.factorized) {
            (SymbolicCholeskyRaw::Simplicial(s), true) => {
                Some((s.col_ptr(), s.row_idx(), &self.l_values))
            }
            _ => None,
        }
    }

    fn with_layout(
        pattern: &BlockPattern,
        threads: usize,
        supernodal: bool,
    ) -> Result<Self, CholeskyError> {
        let n = pattern.size();
        let structure = SymbolicSparseColMat::new_checked(
            n,
            n,
            pattern.col_ptr().to_vec(),
            None,
            pattern.row_idx().to_vec(),
        );
        let sym = structure.as_ref();
        let symbolic = factorize_symbolic_cholesky(
            sym,
            Side::Upper,
            // The pattern is laid out in its fill-reducing order already.
            SymmetricOrdering::Identity,
            CholeskySymbolicParams {
                // Block-structured systems (6×6 pose blocks) factor 2–3× faster
                // supernodally even where faer's flop heuristic picks simplicial;
                // tiny ones (a few dozen unknowns) are faster simplicial.
                supernodal_flop_ratio_threshold: if supernodal {
                    SupernodalThreshold::FORCE_SUPERNODAL
                } else {
                    SupernodalThreshold::FORCE_SIMPLICIAL
                },
                ..Default::default()
            },
        )
        .map_err(|e| CholeskyError::Internal(format!("{e:?}")))?;
        let par = if threads > 1 {
            Par::rayon(threads)
        } else {
            Par::Seq
        };
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, par),
            symbolic.solve_in_place_scratch::<f64>(3, par),
        ]);
        let l_values = vec![0.0; symbolic.len_val()];
        Ok(SparseCholesky {
            symbolic,
            structure,
            l_values,
            mem: MemBuffer::new(req),
            par,
            factorized: false,
        })
    }

    /// Numeric LLᵀ of the matrix whose upper triangle (in the pattern's order) is
    /// `values`.
    pub fn factorize(&mut self, values: &[f64]) -> Result<(), CholeskyError> {
        self.factorized = false;
        let a = SparseColMatRef::new(self.structure.as_ref(), values);
        let result = self.symbolic.factorize_numeric_llt::<f64>(
            &mut self.l_values,
            a,
            Side::Upper,
            LltRegularization {
                dynamic_regularization_delta: 0.0,
                dynamic_regularization_epsilon: 0.0,
            },
            self.par,
            MemStack::new(&mut self.mem),
            Default::default(),
        );
        match result {
            Ok(_) => {
                self.factorized = true;
                Ok(())
            }
            Err(LltError::NonPositivePivot { index }) => {
                // faer 0.24 counts the failing pivot from 1 in the simplicial path and
                // from 0 in the supernodal one.
                let simplicial = matches!(self.symbolic.raw(), SymbolicCholeskyRaw::Simplicial(_));
                let scalar = if simplicial {
                    index.saturating_sub(1)
                } else {
                    index
                };
                Err(CholeskyError::NotPositiveDefinite { scalar })
            }
        }
    }

    /// Solves A·x = b in place for `ncols` right-hand sides stored column-major in
    /// `rhs` (ncols ≤ 3); the last `factorize` must have succeeded.
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), CholeskyError> {
        if !self.factorized {
            return Err(CholeskyError::Internal(
                "solve before a successful factorization".into(),
            ));
        }
        let n = self.structure.nrows();
        if rhs.len() != n * ncols || ncols > 3 {
            return Err(CholeskyError::Internal(
                "right-hand side has the wrong size".into(),
            ));
        }
        let llt = LltRef::new(&self.symbolic, &self.l_values);
        let x = MatMut::from_column_major_slice_mut(rhs, n, ncols);
        llt.solve_in_place_with_conj(Conj::No, x, self.par, MemStack::new(&mut self.mem));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An indefinite block is reported at a scalar that maps back to that block,
    /// in the simplicial (small) and the supernodal (large) paths alike.
    #[test]
    fn failed_pivot_maps_back_to_its_block() {
        failed_pivot_case(vec![2, 3, 1]);
        let mut dims = vec![2, 3, 1];
        dims.extend(std::iter::repeat_n(6, SUPERNODAL_MIN_SIZE / 6));
        failed_pivot_case(dims);
    }

    fn failed_pivot_case(dims: Vec<usize>) {
        let p = BlockPattern::new(dims, [(0, 1), (1, 2)]);
        let mut values = vec![0.0; p.nnz()];
        for k in 0..p.size() {
            values[p.diagonal_index(k)] = 4.0;
        }
        let mut chol = SparseCholesky::new(&p, 1).unwrap();
        chol.factorize(&values).unwrap();
        let mut x = vec![1.0; p.size()];
        chol.solve_in_place(&mut x, 1).unwrap();
        assert!(x.iter().all(|v| (v - 0.25).abs() < 1e-15));
        // Make component 1 of block 1 negative.
        values[p.diagonal_index(p.offsets()[1] + 1)] = -1.0;
        let result = chol.factorize(&values);
        let Err(CholeskyError::NotPositiveDefinite { scalar }) = result else {
            panic!("{result:?}")
        };
        assert_eq!(p.locate(scalar), (1, 1));
    }
}
