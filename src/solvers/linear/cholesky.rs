//! Sparse Cholesky on faer: the fill-reducing ordering and symbolic factorization
//! are computed once per pattern; each solve only refactorizes numerically into a
//! buffer that is reused.
//!
//! The normal equations are stored as their upper triangle, which faer's
//! simplicial factorization reads directly. Its supernodal one reads the lower
//! triangle and would transpose the matrix on every call (a sort by row, 14 % of
//! a 300 m row's solve), so the supernodal path keeps the transposed pattern and
//! a gather index, computed once, and only copies the values.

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
    /// The pattern faer factorizes, checked once (faer checks a borrowed view on
    /// every construction, an O(nnz) pass per factorization): the upper triangle
    /// (simplicial) or the lower one (supernodal).
    structure: SymbolicSparseColMat<usize>,
    side: Side,
    /// Supernodal only: `values_copy[k] = values[gather[k]]`.
    gather: Vec<usize>,
    /// The values faer factorizes when they are not the caller's own: the lower
    /// triangle (supernodal), or the upper one with a diagonal shift (simplicial).
    values_copy: Vec<f64>,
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
        let upper = SymbolicSparseColMat::new_checked(
            n,
            n,
            pattern.col_ptr().to_vec(),
            None,
            pattern.row_idx().to_vec(),
        );
        // With the identity ordering faer's symbolic analysis reads its input as
        // the upper triangle whatever side it is told.
        let symbolic = factorize_symbolic_cholesky(
            upper.as_ref(),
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
        let (structure, side, gather) = if supernodal {
            let (col_ptr, row_idx, gather) = lower_triangle(pattern.col_ptr(), pattern.row_idx());
            let lower = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
            (lower, Side::Lower, gather)
        } else {
            (upper, Side::Upper, Vec::new())
        };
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
        let values_copy = vec![0.0; gather.len()];
        Ok(SparseCholesky {
            symbolic,
            structure,
            side,
            gather,
            values_copy,
            l_values,
            mem: MemBuffer::new(req),
            par,
            factorized: false,
        })
    }

    /// Numeric LLᵀ of the matrix whose upper triangle (in the pattern's order) is
    /// `values`.
    pub fn factorize(&mut self, values: &[f64]) -> Result<(), CholeskyError> {
        self.factorize_shifted(values, None)
    }

    /// Numeric LLᵀ of that matrix plus diag(`shift`) (LM's damping). The shift is
    /// added in the copy the supernodal path makes anyway, so the caller need not
    /// copy a damped matrix of its own.
    pub fn factorize_shifted(
        &mut self,
        values: &[f64],
        shift: Option<&[f64]>,
    ) -> Result<(), CholeskyError> {
        self.factorized = false;
        let col_ptr = self.structure.col_ptr();
        let values = match (self.side, shift) {
            (Side::Lower, _) => {
                for (v, &k) in self.values_copy.iter_mut().zip(&self.gather) {
                    *v = values[k];
                }
                // Rows are sorted: the diagonal is a lower column's first entry.
                for (j, s) in shift.into_iter().flatten().enumerate() {
                    self.values_copy[col_ptr[j]] += s;
                }
                &self.values_copy[..]
            }
            (_, None) => values,
            (_, Some(shift)) => {
                self.values_copy.clear();
                self.values_copy.extend_from_slice(values);
                // ... and an upper column's last.
                for (j, s) in shift.iter().enumerate() {
                    self.values_copy[col_ptr[j + 1] - 1] += s;
                }
                &self.values_copy[..]
            }
        };
        let a = SparseColMatRef::new(self.structure.as_ref(), values);
        let result = self.symbolic.factorize_numeric_llt::<f64>(
            &mut self.l_values,
            a,
            self.side,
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

/// The lower triangle (compressed columns, rows sorted) of the symmetric matrix
/// whose upper triangle is (`col_ptr`, `row_idx`), and for each of its entries
/// the index of the same scalar in the upper triangle's values.
fn lower_triangle(col_ptr: &[usize], row_idx: &[usize]) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let n = col_ptr.len() - 1;
    let mut lower_ptr = vec![0usize; n + 1];
    for &i in row_idx {
        lower_ptr[i + 1] += 1;
    }
    for i in 0..n {
        lower_ptr[i + 1] += lower_ptr[i];
    }
    let mut next = lower_ptr[..n].to_vec();
    let mut lower_rows = vec![0usize; row_idx.len()];
    let mut gather = vec![0usize; row_idx.len()];
    // Upper entry (i, j) is lower entry (j, i); walking j upwards keeps each lower
    // column's rows sorted.
    for j in 0..n {
        let start = col_ptr[j];
        for (offset, &i) in row_idx[start..col_ptr[j + 1]].iter().enumerate() {
            let k = start + offset;
            lower_rows[next[i]] = j;
            gather[next[i]] = k;
            next[i] += 1;
        }
    }
    (lower_ptr, lower_rows, gather)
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

    /// Both layouts solve a coupled SPD system as a dense Cholesky does, with and
    /// without a diagonal shift.
    #[test]
    fn simplicial_and_supernodal_match_a_dense_solve() {
        let nb = SUPERNODAL_MIN_SIZE / 6 + 10;
        let dims = vec![6; nb];
        let pairs: Vec<(usize, usize)> = (1..nb)
            .map(|b| (b - 1, b))
            .chain((0..nb).step_by(7).map(|b| (b, (b * 5 + 3) % nb)))
            .collect();
        let p = BlockPattern::new(dims, pairs);
        let n = p.size();
        // Pseudo-random symmetric entries on the pattern plus n·I: diagonally
        // dominant, hence positive definite.
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        let (cp, ri) = (p.col_ptr(), p.row_idx());
        for j in 0..n {
            for &i in &ri[cp[j]..cp[j + 1]] {
                let v = ((i * 31 + j * 17) % 13) as f64 / 13.0 - 0.5;
                dense[(i, j)] = v;
                dense[(j, i)] = v;
            }
            dense[(j, j)] += n as f64;
        }
        let mut values = vec![0.0; p.nnz()];
        for j in 0..n {
            for k in cp[j]..cp[j + 1] {
                values[k] = dense[(ri[k], j)];
            }
        }
        let b: Vec<f64> = (0..n).map(|k| (k as f64 * 0.37).sin()).collect();
        let expected = dense
            .clone()
            .cholesky()
            .unwrap()
            .solve(&nalgebra::DVector::from_column_slice(&b));
        // With a diagonal shift (LM's damping) added as the values are copied.
        let shift: Vec<f64> = (0..n).map(|k| 1.0 + (k % 5) as f64).collect();
        let mut shifted = dense.clone();
        for (k, s) in shift.iter().enumerate() {
            shifted[(k, k)] += s;
        }
        let expected_shifted = shifted
            .cholesky()
            .unwrap()
            .solve(&nalgebra::DVector::from_column_slice(&b));
        for mut chol in [
            SparseCholesky::new(&p, 1).unwrap(),
            SparseCholesky::new_simplicial(&p).unwrap(),
        ] {
            for (shift, expected) in [(None, &expected), (Some(&shift[..]), &expected_shifted)] {
                chol.factorize_shifted(&values, shift).unwrap();
                let mut x = b.clone();
                chol.solve_in_place(&mut x, 1).unwrap();
                let err = x
                    .iter()
                    .zip(expected.iter())
                    .map(|(a, e)| (a - e).abs())
                    .fold(0.0, f64::max);
                assert!(err < 1e-12, "{err}");
            }
        }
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
