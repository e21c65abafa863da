//! Checks made before the first factorization, so a bad graph fails with the name
//! of what is wrong instead of an indefinite matrix: missing or non-finite values,
//! variables no factor constrains, and connected parts with a free gauge.

use std::collections::BTreeSet;

use nalgebra::{DMatrix, Matrix3, Matrix6, SymmetricEigen};

use super::normal_equations::NormalEquations;
use super::SolverError;
use crate::graph::{FactorGraph, Key, Values};

/// The kinds of the factors on `key`, sorted and comma-separated, for messages.
pub(crate) fn kinds_on(graph: &FactorGraph, key: Key) -> String {
    let kinds: BTreeSet<&str> = graph
        .entries()
        .iter()
        .filter(|e| e.factor.keys().contains(&key))
        .map(|e| e.kind.name())
        .collect();
    kinds.into_iter().collect::<Vec<_>>().join(", ")
}

/// Structural checks on the graph and the initial values.
pub fn check_structure(
    graph: &FactorGraph,
    values: &Values,
    fixed: &BTreeSet<Key>,
) -> Result<(), SolverError> {
    graph.validate()?;
    // Sorted keys and flags, not sets: a field-scale graph has 10⁵ factor keys.
    let keys: Vec<Key> = values.keys().collect();
    let mut used = vec![false; keys.len()];
    for entry in graph.entries() {
        for k in entry.factor.keys() {
            let i = keys
                .binary_search(k)
                .map_err(|_| SolverError::MissingValue(*k))?;
            if !used[i] {
                let v = values.value(*k).ok_or(SolverError::MissingValue(*k))?;
                if !v.is_finite() {
                    return Err(SolverError::NonFinite {
                        what: format!("variable {k} has a non-finite value"),
                    });
                }
                used[i] = true;
            }
        }
    }
    for (k, used) in keys.iter().zip(&used) {
        if !fixed.contains(k) && !used {
            return Err(SolverError::Unconstrained {
                key: *k,
                detail: "no factor involves it".into(),
            });
        }
    }
    check_gauge(graph, values, fixed)
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// A connected part of the free variables in which every factor is relative (and
/// none touches a fixed variable) can slide as a whole: its gauge is free.
fn check_gauge(
    graph: &FactorGraph,
    values: &Values,
    fixed: &BTreeSet<Key>,
) -> Result<(), SolverError> {
    let free: Vec<Key> = values.keys().filter(|k| !fixed.contains(k)).collect();
    let index = |k: &Key| free.binary_search(k).ok();
    let mut parent: Vec<usize> = (0..free.len()).collect();
    let mut anchored = vec![false; free.len()];
    for entry in graph.entries() {
        let keys = entry.factor.keys();
        let idx: Vec<usize> = keys.iter().filter_map(index).collect();
        let touches_fixed = idx.len() < keys.len();
        for w in idx.windows(2) {
            let (a, b) = (find(&mut parent, w[0]), find(&mut parent, w[1]));
            if a != b {
                parent[a] = b;
                let any = anchored[a] || anchored[b];
                anchored[b] = any;
            }
        }
        if let Some(&first) = idx.first() {
            if touches_fixed || !entry.factor.is_relative() {
                let r = find(&mut parent, first);
                anchored[r] = true;
            }
        }
    }
    let mut sizes = vec![0usize; free.len()];
    let mut first_key: Vec<Option<Key>> = vec![None; free.len()];
    for (i, k) in free.iter().enumerate() {
        let r = find(&mut parent, i);
        sizes[r] += 1;
        first_key[r].get_or_insert(*k);
    }
    for r in 0..free.len() {
        if find(&mut parent, r) == r && !anchored[r] {
            if let Some(key) = first_key[r] {
                return Err(SolverError::FreeGauge {
                    key,
                    size: sizes[r],
                });
            }
        }
    }
    Ok(())
}

/// The largest variable (a bundle-adjustment camera has 9 dimensions).
const MAX_BLOCK: usize = 9;

/// Eigenvalues of the leading d×d of a symmetric block into `out[..d]`, with
/// fixed-size decompositions for the common sizes (no allocation per variable).
fn block_eigenvalues(block: &[[f64; MAX_BLOCK]; MAX_BLOCK], d: usize, out: &mut [f64]) {
    match d {
        3 => out[..3].copy_from_slice(
            SymmetricEigen::new(Matrix3::from_fn(|i, j| block[i][j]))
                .eigenvalues
                .as_slice(),
        ),
        6 => out[..6].copy_from_slice(
            SymmetricEigen::new(Matrix6::from_fn(|i, j| block[i][j]))
                .eigenvalues
                .as_slice(),
        ),
        _ => out[..d].copy_from_slice(
            DMatrix::from_fn(d, d, |i, j| block[i][j])
                .symmetric_eigen()
                .eigenvalues
                .as_slice(),
        ),
    }
}

/// After the first linearization: a direction of a variable that no residual
/// depends on shows as a zero eigenvalue of its diagonal block of JᵀJ.
pub fn check_rank(graph: &FactorGraph, ne: &NormalEquations) -> Result<(), SolverError> {
    let pattern = &ne.pattern;
    let (dims, offsets) = (pattern.dims(), pattern.offsets());
    for (b, &var) in ne.variable_of_block.iter().enumerate() {
        let key = &ne.keys[var];
        let d = dims[b];
        let mut block = [[0.0; MAX_BLOCK]; MAX_BLOCK];
        if d > MAX_BLOCK {
            return Err(SolverError::Internal(format!(
                "variable {key} has {d} dimensions; at most {MAX_BLOCK} are supported"
            )));
        }
        // The diagonal block ends every scalar column of its block column.
        for (j, col) in (offsets[b]..offsets[b] + d).enumerate() {
            let end = pattern.col_ptr()[col + 1];
            let start = end - (j + 1);
            for (i, p) in (start..end).enumerate() {
                block[i][j] = ne.hessian[p];
                block[j][i] = ne.hessian[p];
            }
        }
        let mut eigenvalues = [0.0; MAX_BLOCK];
        block_eigenvalues(&block, d, &mut eigenvalues);
        let eigenvalues = &eigenvalues[..d];
        let max = eigenvalues.iter().fold(0.0f64, |m, l| m.max(l.abs()));
        let min = eigenvalues.iter().fold(f64::INFINITY, |m, &l| m.min(l));
        if !(max > 0.0) || min <= 1e-14 * max {
            let deficient = eigenvalues
                .iter()
                .filter(|&&l| l <= 1e-14 * max.max(0.0))
                .count();
            return Err(SolverError::Unconstrained {
                key: *key,
                detail: format!(
                    "{deficient} of its {d} directions change no residual (factors on it: {})",
                    kinds_on(graph, *key)
                ),
            });
        }
    }
    Ok(())
}
