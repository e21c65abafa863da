//! Marginal covariances of the variables at an estimate: the diagonal blocks of
//! (JᵀJ)⁻¹, the undamped Gauss-Newton information at that estimate (robust
//! factors weighted as in their last IRLS step, as GTSAM's `Marginals`).
//!
//! The blocks come from the selected inverse Z = (LLᵀ)⁻¹ on the pattern of L
//! (Takahashi, Fagan, Chen, "Formation of a sparse bus impedance matrix and its
//! application to short circuit study", 1973; Golub & Plemmons 1980): going
//! from the last column to the first,
//!
//! ```text
//! Z_ij = −(1/L_jj)·Σ_{k∈S_j} L_kj·Z_ik        (i ∈ S_j, the rows of column j below j)
//! Z_jj = 1/L_jj² − (1/L_jj)·Σ_{k∈S_j} L_kj·Z_kj
//! ```
//!
//! Every Z_ik needed lies on L's pattern (the fill of the elimination), so the
//! cost is that of the factorization, not of a dense inverse.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::DMatrix;

use super::diagnostics;
use super::least_squares::pivot_error;
use super::linear::SparseCholesky;
use super::normal_equations::NormalEquations;
use super::SolverError;
use crate::graph::{FactorGraph, Key, Values};

/// The covariance of each free variable, in its tangent space (for poses the
/// right perturbation (ω, ρ); for points world coordinates).
#[derive(Clone, Debug, Default)]
pub struct Marginals {
    blocks: BTreeMap<Key, DMatrix<f64>>,
}

impl Marginals {
    pub fn get(&self, key: Key) -> Option<&DMatrix<f64>> {
        self.blocks.get(&key)
    }

    pub fn iter(&self) -> impl Iterator<Item = (Key, &DMatrix<f64>)> {
        self.blocks.iter().map(|(k, m)| (*k, m))
    }

    pub fn len(&self) -> usize {
        self.blocks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }
}

/// The position of entry (i, j), i ≥ j, in L's column j.
fn position(col_ptr: &[usize], row_idx: &[usize], i: usize, j: usize) -> Option<usize> {
    let rows = &row_idx[col_ptr[j]..col_ptr[j + 1]];
    rows.binary_search(&i).ok().map(|p| col_ptr[j] + p)
}

/// Z = (LLᵀ)⁻¹ on the pattern of the lower-triangular L.
fn selected_inverse(
    col_ptr: &[usize],
    row_idx: &[usize],
    l: &[f64],
) -> Result<Vec<f64>, SolverError> {
    let n = col_ptr.len() - 1;
    let lost =
        || SolverError::Internal("the Cholesky factor lacks an entry of its own fill".into());
    let mut z = vec![0.0; l.len()];
    let mut positions = Vec::new();
    for j in (0..n).rev() {
        let d = position(col_ptr, row_idx, j, j).ok_or_else(lost)?;
        let end = col_ptr[j + 1];
        let (rows, below) = (&row_idx[d + 1..end], &l[d + 1..end]);
        let ljj = l[d];
        for (a, &i) in rows.iter().enumerate() {
            positions.clear();
            for &k in rows {
                let (r, c) = if i >= k { (i, k) } else { (k, i) };
                positions.push(position(col_ptr, row_idx, r, c).ok_or_else(lost)?);
            }
            let s: f64 = below.iter().zip(&positions).map(|(lk, &p)| lk * z[p]).sum();
            z[d + 1 + a] = -s / ljj;
        }
        let s: f64 = below
            .iter()
            .zip(&z[d + 1..end])
            .map(|(lk, zk)| lk * zk)
            .sum();
        z[d] = 1.0 / (ljj * ljj) - s / ljj;
    }
    Ok(z)
}

/// Marginal covariances of every variable not in `fixed`, at `values`.
pub fn marginal_covariances(
    graph: &FactorGraph,
    values: &Values,
    fixed: &BTreeSet<Key>,
) -> Result<Marginals, SolverError> {
    diagnostics::check_structure(graph, values, fixed)?;
    let (mut ne, state) = NormalEquations::new(graph, values, |k| fixed.contains(&k), 1, false)?;
    ne.linearize(graph, &state)?;
    diagnostics::check_rank(graph, &ne)?;
    let mut cholesky =
        SparseCholesky::new_simplicial(&ne.pattern).map_err(|e| pivot_error(graph, &ne, e))?;
    cholesky
        .factorize(&ne.hessian)
        .map_err(|e| pivot_error(graph, &ne, e))?;
    let (col_ptr, row_idx, l) = cholesky
        .simplicial_factor()
        .ok_or_else(|| SolverError::Internal("no simplicial factor".into()))?;
    let z = selected_inverse(col_ptr, row_idx, l)?;
    let (offsets, dims) = (ne.pattern.offsets(), ne.pattern.dims());
    let mut blocks = BTreeMap::new();
    for (b, &var) in ne.variable_of_block.iter().enumerate() {
        let (o, d) = (offsets[b], dims[b]);
        let mut m = DMatrix::zeros(d, d);
        for c in 0..d {
            for r in c..d {
                let p = position(col_ptr, row_idx, o + r, o + c).ok_or_else(|| {
                    SolverError::Internal("a diagonal block is not on L's pattern".into())
                })?;
                m[(r, c)] = z[p];
                m[(c, r)] = z[p];
            }
        }
        blocks.insert(ne.keys[var], m);
    }
    Ok(Marginals { blocks })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::graph::factors::{BetweenSE3, PriorSE3};
    use crate::graph::key::{S, X};
    use crate::graph::{Factor, FactorError, FactorKind, NoiseModel, RobustKernel, Value, SE3};
    use nalgebra::{DVector, Matrix3, Vector3, Vector6};

    /// p − t(x) = z: a point seen from a pose (enough to couple them).
    #[derive(Debug)]
    struct PointFromPose([Key; 2], Vector3<f64>);

    impl Factor for PointFromPose {
        fn keys(&self) -> &[Key] {
            &self.0
        }
        fn residual_dim(&self) -> usize {
            3
        }
        fn evaluate(
            &self,
            values: &[&Value],
            residual: &mut DVector<f64>,
            jacobian: Option<&mut DMatrix<f64>>,
        ) -> Result<(), FactorError> {
            let (Value::SE3(x), Value::Point3(p)) = (values[0], values[1]) else {
                return Err(FactorError::Degenerate("types".into()));
            };
            residual.copy_from(&(p - x.translation - self.1));
            if let Some(j) = jacobian {
                j.fill(0.0);
                j.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&(-x.rotation.matrix()));
                j.fixed_view_mut::<3, 3>(0, 6)
                    .copy_from(&Matrix3::identity());
            }
            Ok(())
        }
    }

    /// The blocks equal those of a dense inverse of the same JᵀJ, built here from
    /// every factor's whitened Jacobian: a pose chain with a loop, points and a
    /// robust factor.
    #[test]
    fn marginals_equal_a_dense_inverse() {
        let mut graph = FactorGraph::new();
        let mut values = Values::new();
        for i in 0..6 {
            let xi = Vector6::new(0.1 * i as f64, -0.05, 0.2, i as f64, 0.3 * i as f64, 0.0);
            values.insert(X(i), SE3::exp(&xi));
        }
        let noise = NoiseModel::diagonal(&[0.05, 0.05, 0.1, 0.2, 0.2, 0.3]).unwrap();
        graph.add(
            PriorSE3::new(X(0), SE3::identity()),
            noise.clone(),
            None,
            FactorKind::PosePrior,
        );
        let z = SE3::exp(&Vector6::new(0.1, 0.0, 0.05, 1.0, 0.3, 0.1));
        for (a, b) in [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 1), (0, 3)] {
            let kernel = (a > b).then_some(RobustKernel::Cauchy(1.0));
            graph.add(
                BetweenSE3::new(X(a), X(b), z),
                noise.clone(),
                kernel,
                FactorKind::Odometry,
            );
        }
        for j in 0..3 {
            values.insert(S(j), Vector3::new(j as f64, 1.0, 0.5));
            for i in [j, j + 2] {
                graph.add(
                    PointFromPose([X(i).key(), S(j).key()], Vector3::new(0.1, 0.9, 0.4)),
                    NoiseModel::isotropic(3, 0.3).unwrap(),
                    None,
                    FactorKind::StalkDetection,
                );
            }
        }
        let marginals = marginal_covariances(&graph, &values, &BTreeSet::new()).unwrap();

        let keys: Vec<Key> = values.keys().collect();
        let mut offset = BTreeMap::new();
        let mut n = 0;
        for k in &keys {
            offset.insert(*k, n);
            n += values.value(*k).unwrap().dim();
        }
        let mut h = DMatrix::<f64>::zeros(n, n);
        for entry in graph.entries() {
            let lin = entry.linearize(&values).unwrap();
            let mut j = DMatrix::<f64>::zeros(lin.jacobian.nrows(), n);
            let mut col = 0;
            for k in entry.factor.keys() {
                let d = values.value(*k).unwrap().dim();
                for c in 0..d {
                    j.set_column(offset[k] + c, &lin.jacobian.column(col + c));
                }
                col += d;
            }
            h += j.transpose() * &j;
        }
        let inverse = h.try_inverse().unwrap();
        assert_eq!(marginals.len(), keys.len());
        for k in &keys {
            let (o, d) = (offset[k], values.value(*k).unwrap().dim());
            let dense = inverse.view((o, o), (d, d));
            let got = marginals.get(*k).unwrap();
            let err = (got - dense).amax() / dense.amax();
            assert!(err < 1e-9, "{k}: relative error {err}\n{got}\n{dense}");
        }
    }
}
