//! The Gauss-Newton normal equations JᵀJ·δ = −Jᵀr of a factor graph, assembled in
//! a block pattern that is computed once per solve.
//!
//! Free variables are ordered by key; fixed ones keep their values and get no
//! columns. Each factor is linearized into its own buffer (in parallel when asked),
//! then added into the matrix in factor order, so the result is bit-identical for
//! any thread count.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::linear::{BlockPattern, BlockSlot};
use super::SolverError;
use crate::graph::{FactorGraph, Key, Value, Values, Whitened};

/// Where one factor's Jacobian blocks go.
struct FactorLayout {
    /// Column offset in the factor's Jacobian and block index of each free
    /// variable: (column offset, dim, block).
    free: Vec<(usize, usize, usize)>,
    /// (i, j, slot) for i ≤ j indices into `free`.
    slots: Vec<(usize, usize, BlockSlot)>,
}

/// Per-factor scratch reused across iterations.
struct Workspace {
    whitened: Whitened,
    /// JᵀJ and Jᵀr of this factor (all its columns).
    hessian: DMatrix<f64>,
    gradient: DVector<f64>,
}

/// The linearized system at one estimate.
pub struct NormalEquations {
    pub keys: Vec<Key>,
    pub index: BTreeMap<Key, usize>,
    pub pattern: BlockPattern,
    layouts: Vec<FactorLayout>,
    workspaces: Vec<Workspace>,
    /// Upper triangle of JᵀJ in the pattern's order.
    pub hessian: Vec<f64>,
    /// Jᵀr.
    pub gradient: Vec<f64>,
    pub cost: f64,
    pool: Option<rayon::ThreadPool>,
}

impl NormalEquations {
    /// Lays out the system for `graph`, with `free` the variables to solve for
    /// (sorted), every other key a constant.
    pub fn new(
        graph: &FactorGraph,
        values: &Values,
        free: Vec<Key>,
        threads: usize,
    ) -> Result<Self, SolverError> {
        let index: BTreeMap<Key, usize> = free.iter().enumerate().map(|(i, k)| (*k, i)).collect();
        let mut dims = Vec::with_capacity(free.len());
        for k in &free {
            dims.push(values.value(*k).ok_or(SolverError::MissingValue(*k))?.dim());
        }
        let mut layouts = Vec::with_capacity(graph.len());
        let mut workspaces = Vec::with_capacity(graph.len());
        let mut pairs = Vec::new();
        for entry in graph.entries() {
            let mut free_vars = Vec::new();
            let mut col = 0;
            for k in entry.factor.keys() {
                let d = values.value(*k).ok_or(SolverError::MissingValue(*k))?.dim();
                if let Some(&b) = index.get(k) {
                    free_vars.push((col, d, b));
                }
                col += d;
            }
            for (i, a) in free_vars.iter().enumerate() {
                for b in &free_vars[i..] {
                    pairs.push((a.2, b.2));
                }
            }
            let m = entry.factor.residual_dim();
            workspaces.push(Workspace {
                whitened: Whitened {
                    residual: DVector::zeros(m),
                    jacobian: DMatrix::zeros(m, col),
                    cost: 0.0,
                },
                hessian: DMatrix::zeros(col, col),
                gradient: DVector::zeros(col),
            });
            layouts.push(FactorLayout {
                free: free_vars,
                slots: Vec::new(),
            });
        }
        let pattern = BlockPattern::new(dims, pairs);
        for layout in &mut layouts {
            for i in 0..layout.free.len() {
                for j in i..layout.free.len() {
                    let (bi, bj) = (layout.free[i].2, layout.free[j].2);
                    // Orient so the slot's row block is the smaller index.
                    let (a, b) = if bi <= bj { (i, j) } else { (j, i) };
                    let slot = pattern
                        .slot(bi, bj)
                        .ok_or_else(|| SolverError::Internal("pattern lacks a block".into()))?;
                    layout.slots.push((a, b, slot));
                }
            }
        }
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| SolverError::Internal(format!("thread pool: {e}")))?,
            )
        } else {
            None
        };
        let n = pattern.size();
        let nnz = pattern.nnz();
        Ok(NormalEquations {
            keys: free,
            index,
            pattern,
            layouts,
            workspaces,
            hessian: vec![0.0; nnz],
            gradient: vec![0.0; n],
            cost: 0.0,
            pool,
        })
    }

    pub fn pool(&self) -> Option<&rayon::ThreadPool> {
        self.pool.as_ref()
    }

    /// The total cost at `values`, summed in factor order (no Jacobians).
    pub fn cost(&self, graph: &FactorGraph, values: &Values) -> Result<f64, SolverError> {
        let entries = graph.entries();
        let eval = |i: usize| -> Result<f64, SolverError> {
            entries[i]
                .cost(values)
                .map_err(|source| SolverError::Factor {
                    index: i,
                    kind: entries[i].kind,
                    source,
                })
        };
        let costs: Vec<Result<f64, SolverError>> = match &self.pool {
            Some(pool) => pool.install(|| (0..entries.len()).into_par_iter().map(eval).collect()),
            None => (0..entries.len()).map(eval).collect(),
        };
        let mut total = 0.0;
        for c in costs {
            total += c?;
        }
        Ok(total)
    }

    /// Linearizes every factor at `values` and assembles JᵀJ, Jᵀr and the cost.
    pub fn linearize(&mut self, graph: &FactorGraph, values: &Values) -> Result<(), SolverError> {
        let entries = graph.entries();
        let work = |(i, ws): (usize, &mut Workspace)| -> Result<(), SolverError> {
            let entry = &entries[i];
            let fail = |source| SolverError::Factor {
                index: i,
                kind: entry.kind,
                source,
            };
            let keys = entry.factor.keys();
            let vals = keys
                .iter()
                .map(|k| values.value(*k).ok_or(SolverError::MissingValue(*k)))
                .collect::<Result<Vec<&Value>, _>>()?;
            entry
                .linearize_into(&vals, &mut ws.whitened)
                .map_err(fail)?;
            let w = &ws.whitened;
            if !w.cost.is_finite() || w.jacobian.iter().any(|v| !v.is_finite()) {
                return Err(SolverError::NonFinite {
                    what: format!(
                        "factor {i} ({}) on {} has a non-finite residual or Jacobian",
                        entry.kind,
                        key_list(keys)
                    ),
                });
            }
            w.jacobian.tr_mul_to(&w.jacobian, &mut ws.hessian);
            w.jacobian.tr_mul_to(&w.residual, &mut ws.gradient);
            Ok(())
        };
        let results: Vec<Result<(), SolverError>> = match &self.pool {
            Some(pool) => pool.install(|| {
                self.workspaces
                    .par_iter_mut()
                    .enumerate()
                    .map(work)
                    .collect()
            }),
            None => self.workspaces.iter_mut().enumerate().map(work).collect(),
        };
        for r in results {
            r?;
        }
        // Sequential assembly in factor order: same bits for any thread count.
        self.hessian.iter_mut().for_each(|v| *v = 0.0);
        self.gradient.iter_mut().for_each(|v| *v = 0.0);
        let mut cost = 0.0;
        let offsets = self.pattern.offsets().to_vec();
        for (layout, ws) in self.layouts.iter().zip(&self.workspaces) {
            cost += ws.whitened.cost;
            for &(col, d, b) in &layout.free {
                for k in 0..d {
                    self.gradient[offsets[b] + k] += ws.gradient[col + k];
                }
            }
            for &(a, b, slot) in &layout.slots {
                let (ca, cb) = (layout.free[a].0, layout.free[b].0);
                let h = &ws.hessian;
                self.pattern
                    .add_block(&mut self.hessian, slot, |i, j| h[(ca + i, cb + j)]);
            }
        }
        self.cost = cost;
        Ok(())
    }

    /// The key and component of scalar unknown `k`.
    pub fn locate(&self, k: usize) -> (Key, usize) {
        let offsets = self.pattern.offsets();
        let b = match offsets.binary_search(&k) {
            Ok(b) => b.min(self.keys.len().saturating_sub(1)),
            Err(b) => b - 1,
        };
        (self.keys[b], k - offsets[b])
    }

    /// values ⊕ δ over the free variables.
    pub fn retract(&self, values: &Values, delta: &[f64]) -> Values {
        let mut out = values.clone();
        let offsets = self.pattern.offsets();
        for (b, k) in self.keys.iter().enumerate() {
            if let Some(v) = out.value_mut(*k) {
                *v = v.retract(&delta[offsets[b]..offsets[b + 1]]);
            }
        }
        out
    }
}

/// `x1, x2` for messages.
pub fn key_list(keys: &[Key]) -> String {
    keys.iter()
        .map(|k| k.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
