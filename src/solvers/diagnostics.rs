//! Checks made before the first factorization, so a bad graph fails with the name
//! of what is wrong instead of an indefinite matrix: missing or non-finite values,
//! variables no factor constrains, and connected parts with a free gauge.

use std::collections::BTreeSet;

use nalgebra::DMatrix;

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
    let mut used = BTreeSet::new();
    for entry in graph.entries() {
        for k in entry.factor.keys() {
            let v = values.value(*k).ok_or(SolverError::MissingValue(*k))?;
            if !v.is_finite() {
                return Err(SolverError::NonFinite {
                    what: format!("variable {k} has a non-finite value"),
                });
            }
            used.insert(*k);
        }
    }
    for k in values.keys() {
        if !fixed.contains(&k) && !used.contains(&k) {
            return Err(SolverError::Unconstrained {
                key: k,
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

/// After the first linearization: a direction of a variable that no residual
/// depends on shows as a zero eigenvalue of its diagonal block of JᵀJ.
pub fn check_rank(graph: &FactorGraph, ne: &NormalEquations) -> Result<(), SolverError> {
    let pattern = &ne.pattern;
    let (dims, offsets) = (pattern.dims(), pattern.offsets());
    for (b, &var) in ne.variable_of_block.iter().enumerate() {
        let key = &ne.keys[var];
        let d = dims[b];
        let mut block = DMatrix::zeros(d, d);
        // The diagonal block ends every scalar column of its block column.
        for j in 0..d {
            let col = offsets[b] + j;
            let end = pattern.col_ptr()[col + 1];
            let start = end - (j + 1);
            for (i, p) in (start..end).enumerate() {
                block[(i, j)] = ne.hessian[p];
                block[(j, i)] = ne.hessian[p];
            }
        }
        let eig = block.symmetric_eigen();
        let max = eig.eigenvalues.amax();
        let min = eig.eigenvalues.min();
        if !(max > 0.0) || min <= 1e-14 * max {
            let deficient = eig
                .eigenvalues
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
