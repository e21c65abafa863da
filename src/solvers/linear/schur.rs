//! The Schur complement of landmark blocks: the normal equations
//!
//! ```text
//! [ A   B ] [x_r]   [b_r]
//! [ Bᵀ  C ] [x_l] = [b_l]      C block-diagonal (3×3 per landmark)
//! ```
//!
//! are solved as S·x_r = b_r − B·C⁻¹·b_l with S = A − B·C⁻¹·Bᵀ (sparse Cholesky
//! on S's own pattern), then x_l = C⁻¹·(b_l − Bᵀ·x_r) landmark by landmark.
//! This is the elimination of Triggs et al., "Bundle Adjustment — A Modern
//! Synthesis" (2000), §6.1, and Ceres' SPARSE_SCHUR; S is far smaller than the
//! full system when landmarks outnumber the other unknowns.
//!
//! Landmarks are the 3-dim blocks the caller nominates, minus any that couple to
//! another landmark kept earlier, so C stays block-diagonal.

use nalgebra::Matrix3;

use super::{BlockPattern, BlockSlot, CholeskyError, SparseCholesky};

/// One landmark's coupling to a non-landmark block.
struct Neighbour {
    /// The block in the reduced system.
    reduced: usize,
    dim: usize,
    /// Start of W = B·C⁻¹ (dim × 3, column-major) in `SchurComplement::w`, and
    /// of B's value indices (same layout) in `SchurComplement::b_index`.
    w_offset: usize,
}

struct Landmark {
    block: usize,
    diagonal: BlockSlot,
    neighbours: Vec<Neighbour>,
    /// Reduced slot of every neighbour pair (a, b), a ≤ b, in row-major order,
    /// in the stored orientation: `true` when it holds (b, a).
    pair_slots: Vec<(BlockSlot, bool)>,
}

/// Elimination of landmark blocks for repeated factorizations of one pattern.
pub struct SchurComplement {
    full_offsets: Vec<usize>,
    landmarks: Vec<Landmark>,
    /// Full block of each reduced block.
    full_of_reduced: Vec<usize>,
    reduced: BlockPattern,
    cholesky: SparseCholesky,
    /// (full value index, reduced value index) of every entry of A.
    copy: Vec<(usize, usize)>,
    /// Where each entry of every B block sits in the full values.
    b_index: Vec<usize>,
    /// Scratch for one block of B·C⁻¹·Bᵀ.
    block: Vec<f64>,
    s: Vec<f64>,
    w: Vec<f64>,
    c_inverse: Vec<Matrix3<f64>>,
    x_reduced: Vec<f64>,
    factorized: bool,
}

/// Adjacency lists of the full pattern's blocks (no self loops).
fn adjacency(full: &BlockPattern) -> Vec<Vec<usize>> {
    let mut adj = vec![Vec::new(); full.block_count()];
    for (r, c) in full.stored_blocks() {
        if r != c {
            adj[r].push(c);
            adj[c].push(r);
        }
    }
    for list in &mut adj {
        list.sort_unstable();
    }
    adj
}

impl SchurComplement {
    /// Lays out the elimination of the blocks with `candidate[b]` (3-dim only)
    /// from `full`, and analyses the reduced system.
    pub fn new(full: &BlockPattern, candidate: &[bool]) -> Result<Self, CholeskyError> {
        let nb = full.block_count();
        let dims = full.dims();
        let adj = adjacency(full);
        // Keep a candidate only if no neighbour is a kept landmark: C block-diagonal.
        let mut is_landmark = vec![false; nb];
        for b in 0..nb {
            if candidate.get(b).copied().unwrap_or(false)
                && dims[b] == 3
                && !adj[b].iter().any(|&n| is_landmark[n])
            {
                is_landmark[b] = true;
            }
        }
        let mut reduced_of = vec![usize::MAX; nb];
        let mut full_of_reduced = Vec::new();
        let mut reduced_dims = Vec::new();
        for b in 0..nb {
            if !is_landmark[b] {
                reduced_of[b] = full_of_reduced.len();
                full_of_reduced.push(b);
                reduced_dims.push(dims[b]);
            }
        }
        // S couples what A couples, and every pair of blocks sharing a landmark.
        let mut pairs = Vec::new();
        for (r, c) in full.stored_blocks() {
            if !is_landmark[r] && !is_landmark[c] {
                pairs.push((reduced_of[r], reduced_of[c]));
            }
        }
        for b in (0..nb).filter(|&b| is_landmark[b]) {
            for (i, &p) in adj[b].iter().enumerate() {
                for &q in &adj[b][i..] {
                    pairs.push((reduced_of[p], reduced_of[q]));
                }
            }
        }
        let reduced = BlockPattern::new(reduced_dims, pairs);
        let missing = || CholeskyError::Internal("the Schur pattern lacks a block".into());

        let mut copy = Vec::new();
        for (r, c) in full.stored_blocks() {
            if is_landmark[r] || is_landmark[c] {
                continue;
            }
            let fslot = full.slot(r, c).ok_or_else(missing)?;
            let rslot = reduced
                .slot(reduced_of[r], reduced_of[c])
                .ok_or_else(missing)?;
            for j in 0..dims[c] {
                let rows = if r == c { j + 1 } else { dims[r] };
                for i in 0..rows {
                    copy.push((full.index(fslot, i, j), reduced.index(rslot, i, j)));
                }
            }
        }

        let mut landmarks = Vec::new();
        let mut w_len = 0;
        let mut b_index = Vec::new();
        for b in (0..nb).filter(|&b| is_landmark[b]) {
            let mut neighbours = Vec::with_capacity(adj[b].len());
            for &n in &adj[b] {
                let slot = full.slot(n, b).ok_or_else(missing)?;
                for k in 0..3 {
                    for i in 0..dims[n] {
                        b_index.push(full.index(slot, i, k));
                    }
                }
                neighbours.push(Neighbour {
                    reduced: reduced_of[n],
                    dim: dims[n],
                    w_offset: w_len,
                });
                w_len += 3 * dims[n];
            }
            let mut pair_slots = Vec::new();
            for (i, p) in neighbours.iter().enumerate() {
                for q in &neighbours[i..] {
                    let slot = reduced.slot(p.reduced, q.reduced).ok_or_else(missing)?;
                    pair_slots.push(if slot.is_transposed() {
                        (
                            reduced.slot(q.reduced, p.reduced).ok_or_else(missing)?,
                            true,
                        )
                    } else {
                        (slot, false)
                    });
                }
            }
            landmarks.push(Landmark {
                block: b,
                diagonal: full.slot(b, b).ok_or_else(missing)?,
                neighbours,
                pair_slots,
            });
        }
        let cholesky = SparseCholesky::new(&reduced, 1)?;
        Ok(SchurComplement {
            full_offsets: full.offsets().to_vec(),
            c_inverse: vec![Matrix3::zeros(); landmarks.len()],
            landmarks,
            full_of_reduced,
            s: vec![0.0; reduced.nnz()],
            x_reduced: vec![0.0; reduced.size()],
            reduced,
            cholesky,
            copy,
            b_index,
            block: vec![0.0; dims.iter().map(|d| d * d).max().unwrap_or(0)],
            w: vec![0.0; w_len],
            factorized: false,
        })
    }

    /// Number of eliminated landmark blocks.
    pub fn landmark_count(&self) -> usize {
        self.landmarks.len()
    }

    /// Unknowns left in the reduced system.
    pub fn reduced_size(&self) -> usize {
        self.reduced.size()
    }

    /// Forms S from the full matrix `values` (upper triangle in `full`'s layout)
    /// plus diag(`shift`) when given, and factorizes it. A failed pivot is
    /// reported in the full numbering. The shift is added where the diagonal
    /// blocks are copied (into S and into each landmark's C), so the damped
    /// matrix is never copied whole.
    pub fn factorize(
        &mut self,
        full: &BlockPattern,
        values: &[f64],
        shift: Option<&[f64]>,
    ) -> Result<(), CholeskyError> {
        self.factorized = false;
        self.s.iter_mut().for_each(|v| *v = 0.0);
        for &(f, r) in &self.copy {
            self.s[r] = values[f];
        }
        if let Some(shift) = shift {
            let (offsets, dims) = (self.reduced.offsets(), self.reduced.dims());
            for (rb, &fb) in self.full_of_reduced.iter().enumerate() {
                for c in 0..dims[rb] {
                    let k = self.reduced.diagonal_index(offsets[rb] + c);
                    self.s[k] += shift[self.full_offsets[fb] + c];
                }
            }
        }
        for (l, lm) in self.landmarks.iter().enumerate() {
            let mut c = Matrix3::from_fn(|i, j| values[full.index(lm.diagonal, i, j)]);
            if let Some(shift) = shift {
                for i in 0..3 {
                    c[(i, i)] += shift[self.full_offsets[lm.block] + i];
                }
            }
            let Some(chol) = c.cholesky() else {
                return Err(CholeskyError::NotPositiveDefinite {
                    scalar: self.full_offsets[lm.block],
                });
            };
            let c_inv = chol.inverse();
            self.c_inverse[l] = c_inv;
            // W = B·C⁻¹ for every neighbour.
            for n in &lm.neighbours {
                let range = n.w_offset..n.w_offset + 3 * n.dim;
                let (w, bi) = (&mut self.w[range.clone()], &self.b_index[range]);
                for i in 0..n.dim {
                    let b_row = [0, 1, 2].map(|k| values[bi[k * n.dim + i]]);
                    for k in 0..3 {
                        w[k * n.dim + i] = b_row[0] * c_inv[(0, k)]
                            + b_row[1] * c_inv[(1, k)]
                            + b_row[2] * c_inv[(2, k)];
                    }
                }
            }
            // S_pq −= W_p·B_qᵀ, formed as a dense block in the stored orientation
            // (so the add is contiguous) and added in one pass.
            let mut pair = 0;
            for (a, p) in lm.neighbours.iter().enumerate() {
                for q in &lm.neighbours[a..] {
                    let (slot, swapped) = lm.pair_slots[pair];
                    pair += 1;
                    // The block (q, p) is W_q·B_pᵀ: B·C⁻¹·Bᵀ is symmetric.
                    let (rows_of, cols_of) = if swapped { (q, p) } else { (p, q) };
                    let w = &self.w[rows_of.w_offset..rows_of.w_offset + 3 * rows_of.dim];
                    let (w0, rest) = w.split_at(rows_of.dim);
                    let (w1, w2) = rest.split_at(rows_of.dim);
                    let bc = &self.b_index[cols_of.w_offset..cols_of.w_offset + 3 * cols_of.dim];
                    let block = &mut self.block[..rows_of.dim * cols_of.dim];
                    for (j, column) in block.chunks_exact_mut(rows_of.dim).enumerate() {
                        let b0 = values[bc[j]];
                        let b1 = values[bc[cols_of.dim + j]];
                        let b2 = values[bc[2 * cols_of.dim + j]];
                        for (((v, x0), x1), x2) in column.iter_mut().zip(w0).zip(w1).zip(w2) {
                            *v = -(x0 * b0 + x1 * b1 + x2 * b2);
                        }
                    }
                    self.reduced
                        .add_block(&mut self.s, slot, block, rows_of.dim, 0, 0);
                }
            }
        }
        self.cholesky.factorize(&self.s).map_err(|e| match e {
            CholeskyError::NotPositiveDefinite { scalar } => {
                let (b, comp) = self.reduced.locate(scalar);
                CholeskyError::NotPositiveDefinite {
                    scalar: self.full_offsets[self.full_of_reduced[b]] + comp,
                }
            }
            other => other,
        })?;
        self.factorized = true;
        Ok(())
    }

    /// Solves the full system for one right-hand side `rhs` (full layout), in place.
    pub fn solve_in_place(
        &mut self,
        full: &BlockPattern,
        rhs: &mut [f64],
    ) -> Result<(), CholeskyError> {
        if !self.factorized {
            return Err(CholeskyError::Internal(
                "solve before a successful factorization".into(),
            ));
        }
        let (r_off, dims) = (self.reduced.offsets(), full.dims());
        for (rb, &fb) in self.full_of_reduced.iter().enumerate() {
            let (f0, r0) = (self.full_offsets[fb], r_off[rb]);
            self.x_reduced[r0..r0 + dims[fb]].copy_from_slice(&rhs[f0..f0 + dims[fb]]);
        }
        // b_r − B·C⁻¹·b_l.
        for lm in &self.landmarks {
            let l0 = self.full_offsets[lm.block];
            let bl = [rhs[l0], rhs[l0 + 1], rhs[l0 + 2]];
            for n in &lm.neighbours {
                let w = &self.w[n.w_offset..n.w_offset + 3 * n.dim];
                let r0 = r_off[n.reduced];
                for i in 0..n.dim {
                    self.x_reduced[r0 + i] -= (0..3).map(|k| w[k * n.dim + i] * bl[k]).sum::<f64>();
                }
            }
        }
        self.cholesky.solve_in_place(&mut self.x_reduced, 1)?;
        // x_l = C⁻¹·b_l − Σ Wᵀ·x_r.
        for (l, lm) in self.landmarks.iter().enumerate() {
            let l0 = self.full_offsets[lm.block];
            let bl = nalgebra::Vector3::new(rhs[l0], rhs[l0 + 1], rhs[l0 + 2]);
            let mut xl = self.c_inverse[l] * bl;
            for n in &lm.neighbours {
                let w = &self.w[n.w_offset..n.w_offset + 3 * n.dim];
                let r0 = r_off[n.reduced];
                for k in 0..3 {
                    xl[k] -= (0..n.dim)
                        .map(|i| w[k * n.dim + i] * self.x_reduced[r0 + i])
                        .sum::<f64>();
                }
            }
            rhs[l0..l0 + 3].copy_from_slice(xl.as_slice());
        }
        for (rb, &fb) in self.full_of_reduced.iter().enumerate() {
            let (f0, r0) = (self.full_offsets[fb], r_off[rb]);
            rhs[f0..f0 + dims[fb]].copy_from_slice(&self.x_reduced[r0..r0 + dims[fb]]);
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// The Schur path solves the same system as a dense LU: three 6-dim poses, a
    /// 3-dim plane and five landmarks, one of them coupled to another (so it stays
    /// in the reduced system).
    #[test]
    fn schur_solution_equals_a_dense_solve() {
        let dims = vec![6, 6, 6, 3, 3, 3, 3, 3, 3];
        let pairs = [
            (0, 1),
            (1, 2),
            (0, 3),
            (4, 0),
            (4, 1),
            (5, 1),
            (5, 2),
            (6, 0),
            (6, 2),
            (6, 3),
            (7, 2),
            (8, 7),
            (8, 1),
        ];
        let p = BlockPattern::new(dims.clone(), pairs);
        let n = p.size();
        // A random SPD matrix with the pattern's sparsity: M = Jᵀ J + I.
        let mut rng = 12345u64;
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((rng >> 33) as f64 / (1u64 << 31) as f64) - 0.5
        };
        let mut dense = DMatrix::<f64>::identity(n, n);
        let o = p.offsets().to_vec();
        for &(a, b) in pairs.iter().chain([(0, 0), (4, 4), (8, 8)].iter()) {
            let rows = 4;
            let j = DMatrix::from_fn(rows, dims[a] + dims[b], |_, _| next());
            let jtj = j.transpose() * &j;
            let idx: Vec<usize> = (0..dims[a])
                .map(|i| o[a] + i)
                .chain((0..dims[b]).map(|i| o[b] + i))
                .collect();
            for (x, &gx) in idx.iter().enumerate() {
                for (y, &gy) in idx.iter().enumerate() {
                    dense[(gx, gy)] += jtj[(x, y)];
                }
            }
        }
        let mut values = vec![0.0; p.nnz()];
        for j in 0..n {
            for k in p.col_ptr()[j]..p.col_ptr()[j + 1] {
                values[k] = dense[(p.row_idx()[k], j)];
            }
        }
        let candidate: Vec<bool> = dims.iter().enumerate().map(|(b, _)| b >= 4).collect();
        let mut schur = SchurComplement::new(&p, &candidate).unwrap();
        // 7 and 8 are coupled: one of them stays.
        assert_eq!(schur.landmark_count(), 4);
        let b = DVector::from_fn(n, |_, _| next());
        // Plain, then with LM's diagonal shift (landmark and reduced blocks alike).
        let shift: Vec<f64> = (0..n).map(|k| 0.1 + 0.05 * k as f64).collect();
        for shift in [None, Some(&shift[..])] {
            schur.factorize(&p, &values, shift).unwrap();
            let mut x = b.as_slice().to_vec();
            schur.solve_in_place(&p, &mut x).unwrap();
            let mut a = dense.clone();
            for (k, s) in shift.into_iter().flatten().enumerate() {
                a[(k, k)] += s;
            }
            let expected = a.lu().solve(&b).unwrap();
            let err = (DVector::from_column_slice(&x) - expected).amax();
            assert!(err < 1e-10, "{err}");
        }
    }
}
