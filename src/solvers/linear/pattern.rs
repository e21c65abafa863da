//! The upper-triangular block pattern of a symmetric matrix in compressed sparse
//! column form, laid out in a fill-reducing elimination order, with the position
//! of every block in the value array.
//!
//! Callers name blocks by their own index b (a variable); the pattern places them
//! in approximate-minimum-degree order, and `offsets[b]` is where block b's scalars
//! start in that order, so vectors indexed through `offsets` need no permuting
//! and the Cholesky factorization runs with the identity ordering (no permuted
//! copy of the matrix per factorization). Column j of a block column lists the
//! blocks above the diagonal in elimination order, then the diagonal block's rows
//! up to j, so entry (i, j) of a stored block (r, c) sits at
//! `col_ptr[offsets[c] + j] + prefix(r, c) + i`.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::amd;
use faer::sparse::SymbolicSparseColMatRef;

/// Where a block lives in the value array, and whether the caller's (a, b) is the
/// stored (row, column) block or its transpose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BlockSlot {
    /// The stored (upper) block's row and column, as caller indices.
    row_block: usize,
    col_block: usize,
    prefix: usize,
    transposed: bool,
}

/// Block sparsity (upper triangle) and its scalar CSC expansion.
#[derive(Clone, Debug)]
pub struct BlockPattern {
    dims: Vec<usize>,
    /// Scalar start of each caller block in elimination order.
    offsets: Vec<usize>,
    /// position[b]: the place of caller block b in elimination order.
    position: Vec<usize>,
    /// order[p]: the caller block at place p.
    order: Vec<usize>,
    /// For every caller block as a column: the positions of its row blocks
    /// (sorted, ending with its own) and their prefixes.
    columns: Vec<Vec<(usize, usize)>>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
}

/// Approximate minimum degree on the block graph (faer's AMD): order[p] = block.
fn amd_order(adjacency: &[Vec<usize>]) -> Vec<usize> {
    let nb = adjacency.len();
    let mut col_ptr = Vec::with_capacity(nb + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0);
    for (c, rows) in adjacency.iter().enumerate() {
        // Upper triangle, sorted, with the diagonal.
        row_idx.extend(rows.iter().copied().filter(|&r| r <= c));
        col_ptr.push(row_idx.len());
    }
    let mut perm = vec![0usize; nb];
    let mut perm_inv = vec![0usize; nb];
    let sym = SymbolicSparseColMatRef::new_checked(nb, nb, &col_ptr, None, &row_idx);
    let mut mem = MemBuffer::new(amd::order_scratch::<usize>(nb, row_idx.len()));
    match amd::order(
        &mut perm,
        &mut perm_inv,
        sym,
        amd::Control::default(),
        MemStack::new(&mut mem),
    ) {
        Ok(_) => perm,
        // AMD only fails on index overflow; the natural order is still correct.
        Err(_) => (0..nb).collect(),
    }
}

impl BlockSlot {
    /// True when the caller's (a, b) is stored as (b, a).
    pub fn is_transposed(&self) -> bool {
        self.transposed
    }
}

impl BlockPattern {
    /// `dims`: size of each block; `pairs`: block pairs (any order, duplicates
    /// allowed) that are coupled. Every diagonal block is present.
    pub fn new(dims: Vec<usize>, pairs: impl IntoIterator<Item = (usize, usize)>) -> Self {
        Self::with_last(dims, pairs, &[])
    }

    /// As [`Self::new`], but the blocks with `last[b]` are placed after all the
    /// others (in index order): a landmark's column then holds all of its
    /// couplings contiguously, which the Schur complement reads.
    pub fn with_last(
        dims: Vec<usize>,
        pairs: impl IntoIterator<Item = (usize, usize)>,
        last: &[bool],
    ) -> Self {
        let nb = dims.len();
        let mut adjacency: Vec<Vec<usize>> = (0..nb).map(|c| vec![c]).collect();
        for (a, b) in pairs {
            if a != b {
                adjacency[a].push(b);
                adjacency[b].push(a);
            }
        }
        for rows in &mut adjacency {
            rows.sort_unstable();
            rows.dedup();
        }
        let is_last = |b: usize| last.get(b).copied().unwrap_or(false);
        let order: Vec<usize> = if (0..nb).any(is_last) {
            let mut order: Vec<usize> = amd_order(&adjacency)
                .into_iter()
                .filter(|&b| !is_last(b))
                .collect();
            order.extend((0..nb).filter(|&b| is_last(b)));
            order
        } else {
            amd_order(&adjacency)
        };
        let mut position = vec![0usize; nb];
        for (p, &b) in order.iter().enumerate() {
            position[b] = p;
        }
        let mut offsets = vec![0usize; nb];
        let mut acc = 0;
        for &b in &order {
            offsets[b] = acc;
            acc += dims[b];
        }

        let mut columns: Vec<Vec<(usize, usize)>> = vec![Vec::new(); nb];
        let mut col_ptr = Vec::with_capacity(acc + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for &c in &order {
            // Row blocks of column c: neighbours at or before c in elimination order.
            let mut rows: Vec<usize> = adjacency[c]
                .iter()
                .map(|&r| position[r])
                .filter(|&p| p <= position[c])
                .collect();
            rows.sort_unstable();
            let mut prefix = 0;
            let mut col = Vec::with_capacity(rows.len());
            for &p in &rows {
                col.push((p, prefix));
                prefix += dims[order[p]];
            }
            for j in 0..dims[c] {
                for &p in &rows {
                    let r = order[p];
                    let n = if r == c { j + 1 } else { dims[r] };
                    row_idx.extend(offsets[r]..offsets[r] + n);
                }
                col_ptr.push(row_idx.len());
            }
            columns[c] = col;
        }
        BlockPattern {
            dims,
            offsets,
            position,
            order,
            columns,
            col_ptr,
            row_idx,
        }
    }

    pub fn block_count(&self) -> usize {
        self.dims.len()
    }
    pub fn dims(&self) -> &[usize] {
        &self.dims
    }
    /// Scalar start of each block (in elimination order).
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }
    /// Scalar size of the matrix.
    pub fn size(&self) -> usize {
        self.col_ptr.len() - 1
    }
    /// Number of stored scalars (upper triangle).
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }
    pub fn col_ptr(&self) -> &[usize] {
        &self.col_ptr
    }
    pub fn row_idx(&self) -> &[usize] {
        &self.row_idx
    }

    /// The block and component of scalar unknown `k`.
    pub fn locate(&self, k: usize) -> (usize, usize) {
        // Blocks are contiguous in elimination order: find the place p whose range holds k.
        let p = self
            .order
            .partition_point(|&b| self.offsets[b] <= k)
            .saturating_sub(1);
        let b = self.order[p];
        (b, k - self.offsets[b])
    }

    /// The slot of the block with rows of caller block `a` and columns of `b`;
    /// `None` if they are not coupled.
    pub fn slot(&self, a: usize, b: usize) -> Option<BlockSlot> {
        let transposed = self.position[a] > self.position[b];
        let (r, c) = if transposed { (b, a) } else { (a, b) };
        let col = &self.columns[c];
        let i = col
            .binary_search_by_key(&self.position[r], |(p, _)| *p)
            .ok()?;
        Some(BlockSlot {
            row_block: r,
            col_block: c,
            prefix: col[i].1,
            transposed,
        })
    }

    /// Adds a block into `values`: `source` is a column-major matrix with `ld`
    /// rows, and the block's entry (i, j), row i of the slot's block a and column j
    /// of its block b, is `source[(col0 + j)·ld + row0 + i]`. For a diagonal slot
    /// only the upper triangle is read.
    #[inline]
    pub fn add_block(
        &self,
        values: &mut [f64],
        slot: BlockSlot,
        source: &[f64],
        ld: usize,
        row0: usize,
        col0: usize,
    ) {
        let (r, c) = (slot.row_block, slot.col_block);
        let off_c = self.offsets[c];
        for j in 0..self.dims[c] {
            let start = self.col_ptr[off_c + j] + slot.prefix;
            let rows = if r == c { j + 1 } else { self.dims[r] };
            let column = &mut values[start..start + rows];
            if slot.transposed {
                // Stored (i, j) is the caller's (j, i).
                for (i, v) in column.iter_mut().enumerate() {
                    *v += source[(col0 + i) * ld + row0 + j];
                }
            } else {
                let src = &source[(col0 + j) * ld + row0..(col0 + j) * ld + row0 + rows];
                for (v, s) in column.iter_mut().zip(src) {
                    *v += s;
                }
            }
        }
    }

    /// The index in `values` of entry (i, j) of the caller's block (a, b) behind
    /// `slot`: row i of block a, column j of block b. A diagonal block stores only
    /// its upper triangle, so (i, j) and (j, i) share an index there.
    #[inline]
    pub fn index(&self, slot: BlockSlot, i: usize, j: usize) -> usize {
        let (mut i, mut j) = if slot.transposed { (j, i) } else { (i, j) };
        if slot.row_block == slot.col_block && i > j {
            std::mem::swap(&mut i, &mut j);
        }
        self.col_ptr[self.offsets[slot.col_block] + j] + slot.prefix + i
    }

    /// Every stored block as (row block, column block) in caller indices, the
    /// diagonal ones included.
    pub fn stored_blocks(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.columns
            .iter()
            .enumerate()
            .flat_map(move |(c, col)| col.iter().map(move |&(p, _)| (self.order[p], c)))
    }

    /// The index in `values` of the diagonal scalar `k`.
    pub fn diagonal_index(&self, k: usize) -> usize {
        // The diagonal is the last stored entry of its column.
        self.col_ptr[k + 1] - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dense matrix the pattern stores, indexed by scalar.
    #[allow(clippy::needless_range_loop)]
    fn dense(p: &BlockPattern, values: &[f64]) -> Vec<Vec<f64>> {
        let n = p.size();
        let mut d = vec![vec![0.0; n]; n];
        for j in 0..n {
            for k in p.col_ptr()[j]..p.col_ptr()[j + 1] {
                d[p.row_idx()[k]][j] = values[k];
                d[j][p.row_idx()[k]] = values[k];
            }
        }
        d
    }

    #[test]
    fn slots_address_the_right_scalars_in_either_orientation() {
        // Blocks of 2, 3, 1 with couplings (0, 2) and (1, 2).
        let p = BlockPattern::new(vec![2, 3, 1], [(2, 0), (1, 2)]);
        assert_eq!(p.size(), 6);
        let mut values = vec![0.0; p.nnz()];
        // Block (0, 2): 2×1, entries 10 + i.
        p.add_block(&mut values, p.slot(0, 2).unwrap(), &[10.0, 11.0], 2, 0, 0);
        // Block (2, 1) given as 1×3 with entries 20 + j, inside a 2-row source at row 1.
        p.add_block(
            &mut values,
            p.slot(2, 1).unwrap(),
            &[0.0, 20.0, 0.0, 21.0, 0.0, 22.0],
            2,
            1,
            0,
        );
        let diag: Vec<f64> = (0..9)
            .map(|k| 100.0 + ((k % 3).min(k / 3) * 3 + (k % 3).max(k / 3)) as f64)
            .collect();
        p.add_block(&mut values, p.slot(1, 1).unwrap(), &diag, 3, 0, 0);
        let d = dense(&p, &values);
        let o = p.offsets();
        assert_eq!(d[o[0]][o[2]], 10.0);
        assert_eq!(d[o[0] + 1][o[2]], 11.0);
        for j in 0..3 {
            assert_eq!(d[o[2]][o[1] + j], 20.0 + j as f64);
        }
        assert_eq!(d[o[1]][o[1] + 2], 102.0);
        assert_eq!(d[o[1] + 1][o[1] + 1], 104.0);
        assert!(p.slot(0, 1).is_none());
        // `index` reads the same entries in the caller's orientation.
        let s21 = p.slot(2, 1).unwrap();
        let s12 = p.slot(1, 2).unwrap();
        for j in 0..3 {
            assert_eq!(values[p.index(s21, 0, j)], 20.0 + j as f64);
            assert_eq!(values[p.index(s12, j, 0)], 20.0 + j as f64);
        }
        let s11 = p.slot(1, 1).unwrap();
        assert_eq!(p.index(s11, 2, 0), p.index(s11, 0, 2));
        assert_eq!(values[p.index(s11, 1, 1)], 104.0);
        let mut blocks: Vec<_> = p
            .stored_blocks()
            .map(|(r, c)| (r.min(c), r.max(c)))
            .collect();
        blocks.sort();
        assert_eq!(blocks, vec![(0, 0), (0, 2), (1, 1), (1, 2), (2, 2)]);
        for k in 0..p.size() {
            assert_eq!(p.row_idx()[p.diagonal_index(k)], k);
            let (b, c) = p.locate(k);
            assert_eq!(o[b] + c, k);
        }
    }
}
