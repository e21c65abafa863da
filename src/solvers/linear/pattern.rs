//! The upper-triangular block pattern of a symmetric matrix in compressed sparse
//! column form, with the position of every block in the value array.
//!
//! Variables are blocks of `dims[b]` scalars starting at `offsets[b]`. Column j of
//! block column c lists the off-diagonal blocks above the diagonal in increasing
//! block order, then the diagonal block's rows up to j. So the entry (a, b) of block
//! (r, c), r ≤ c, sits at `col_ptr[offsets[c] + b] + prefix(r, c) + a`, where the
//! prefix is the number of rows of the blocks before r in that column.

/// Where a block (r, c) with r ≤ c lives in the value array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BlockSlot {
    pub row_block: usize,
    pub col_block: usize,
    prefix: usize,
}

/// Block sparsity (upper triangle) and its scalar CSC expansion.
#[derive(Clone, Debug)]
pub struct BlockPattern {
    dims: Vec<usize>,
    offsets: Vec<usize>,
    /// For every block column, its row blocks (sorted, ending with the diagonal)
    /// and their prefixes.
    columns: Vec<Vec<(usize, usize)>>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
}

impl BlockPattern {
    /// `dims`: size of each block; `pairs`: block pairs (any order, duplicates
    /// allowed) that are coupled. Every diagonal block is always present.
    pub fn new(dims: Vec<usize>, pairs: impl IntoIterator<Item = (usize, usize)>) -> Self {
        let nb = dims.len();
        let mut offsets = Vec::with_capacity(nb + 1);
        let mut acc = 0;
        for &d in &dims {
            offsets.push(acc);
            acc += d;
        }
        offsets.push(acc);

        let mut rows_of: Vec<Vec<usize>> = (0..nb).map(|c| vec![c]).collect();
        for (a, b) in pairs {
            let (r, c) = if a <= b { (a, b) } else { (b, a) };
            if r != c {
                rows_of[c].push(r);
            }
        }
        let mut columns = Vec::with_capacity(nb);
        let mut col_ptr = Vec::with_capacity(acc + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for (c, rows) in rows_of.iter_mut().enumerate() {
            rows.sort_unstable();
            rows.dedup();
            let mut prefix = 0;
            let mut col = Vec::with_capacity(rows.len());
            for &r in rows.iter() {
                col.push((r, prefix));
                prefix += dims[r];
            }
            // Scalar columns of this block column.
            for j in 0..dims[c] {
                for &r in rows.iter() {
                    let n = if r == c { j + 1 } else { dims[r] };
                    row_idx.extend(offsets[r]..offsets[r] + n);
                }
                col_ptr.push(row_idx.len());
            }
            columns.push(col);
        }
        BlockPattern {
            dims,
            offsets,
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
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }
    /// Scalar size of the matrix.
    pub fn size(&self) -> usize {
        self.offsets[self.dims.len()]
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
    /// Row blocks of every block column (for orderings).
    pub fn block_rows(&self, col_block: usize) -> impl Iterator<Item = usize> + '_ {
        self.columns[col_block].iter().map(|(r, _)| *r)
    }

    /// The slot of block (a, b) in either order; `None` if not in the pattern.
    pub fn slot(&self, a: usize, b: usize) -> Option<BlockSlot> {
        let (r, c) = if a <= b { (a, b) } else { (b, a) };
        let col = &self.columns[c];
        let i = col.binary_search_by_key(&r, |(row, _)| *row).ok()?;
        Some(BlockSlot {
            row_block: r,
            col_block: c,
            prefix: col[i].1,
        })
    }

    /// Adds the block `m(i, j)` (i < dims[r], j < dims[c], column-major accessor)
    /// into `values` at `slot`; for a diagonal slot only the upper triangle is read.
    #[inline]
    pub fn add_block(&self, values: &mut [f64], slot: BlockSlot, m: impl Fn(usize, usize) -> f64) {
        let (r, c) = (slot.row_block, slot.col_block);
        let off_c = self.offsets[c];
        for j in 0..self.dims[c] {
            let start = self.col_ptr[off_c + j] + slot.prefix;
            let rows = if r == c { j + 1 } else { self.dims[r] };
            for i in 0..rows {
                values[start + i] += m(i, j);
            }
        }
    }

    /// The index in `values` of the diagonal scalar `k`.
    pub fn diagonal_index(&self, k: usize) -> usize {
        // The diagonal is the last stored entry of its column.
        self.col_ptr[k + 1] - 1
    }

    /// y = A·x for the symmetric matrix whose upper triangle is `values`.
    pub fn multiply(&self, values: &[f64], x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.size() {
            for p in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[p];
                y[i] += values[p] * x[j];
                if i != j {
                    y[j] += values[p] * x[i];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_address_the_right_scalars() {
        // Blocks of 2, 3, 1 with coupling (0, 2) only.
        let p = BlockPattern::new(vec![2, 3, 1], [(2, 0)]);
        assert_eq!(p.size(), 6);
        let mut values = vec![0.0; p.nnz()];
        let s = p.slot(0, 2).unwrap();
        p.add_block(&mut values, s, |i, _| 10.0 + i as f64);
        let d = p.slot(1, 1).unwrap();
        p.add_block(&mut values, d, |i, j| (i * 3 + j) as f64 + 100.0);
        // Dense check: entry (row, col) of the upper triangle.
        let n = p.size();
        let mut dense = vec![vec![0.0; n]; n];
        for j in 0..n {
            for k in p.col_ptr()[j]..p.col_ptr()[j + 1] {
                dense[p.row_idx()[k]][j] = values[k];
            }
        }
        assert_eq!(dense[0][5], 10.0);
        assert_eq!(dense[1][5], 11.0);
        assert_eq!(dense[2][4], 100.0 + 2.0);
        assert_eq!(dense[3][3], 100.0 + 4.0);
        assert!(p.slot(0, 1).is_none());
        assert_eq!(p.row_idx()[p.diagonal_index(4)], 4);
    }
}
