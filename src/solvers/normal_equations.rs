//! The Gauss-Newton normal equations JᵀJ·δ = −Jᵀr of a factor graph, assembled in
//! a block pattern that is computed once per solve.
//!
//! The estimate is held as a `Vec<Value>` in key order (the solver's `State`), so
//! factors find their variables by index, not by map lookup. Free variables get a
//! block each; fixed ones keep their values and get no columns. Each factor is
//! linearized into its own buffer (in parallel when asked), then added into the
//! matrix in factor order, so the result is bit-identical for any thread count.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, Vector3, Vector6};
use rayon::prelude::*;

use super::carried::carried_point;
use super::linear::{BlockPattern, BlockSlot};
use super::SolverError;
use crate::graph::{FactorEntry, FactorGraph, Key, Value, Values, Whitened};

/// The variables being solved, in key order.
pub type State = Vec<Value>;

/// Where every factor's variables and Jacobian blocks go, packed into three
/// arrays for the whole graph (a field-scale graph has 10⁵ factors: no
/// allocation per factor).
#[derive(Default)]
struct Layouts {
    /// Factor f's entries are `variables[variable_start[f]..variable_start[f + 1]]`,
    /// and likewise for `free` and `slots`.
    variable_start: Vec<usize>,
    free_start: Vec<usize>,
    slot_start: Vec<usize>,
    variables: Vec<usize>,
    free: Vec<(usize, usize, usize)>,
    slots: Vec<(usize, usize, BlockSlot)>,
}

/// One factor's share of [`Layouts`].
#[derive(Clone, Copy)]
struct FactorLayout<'a> {
    /// Index into the state of each of the factor's keys.
    variables: &'a [usize],
    /// (column offset in the factor's Jacobian, dim, block) per free variable.
    free: &'a [(usize, usize, usize)],
    /// (i, j, slot) for i ≤ j indices into `free`.
    slots: &'a [(usize, usize, BlockSlot)],
}

impl Layouts {
    fn get(&self, f: usize) -> FactorLayout<'_> {
        FactorLayout {
            variables: &self.variables[self.variable_start[f]..self.variable_start[f + 1]],
            free: &self.free[self.free_start[f]..self.free_start[f + 1]],
            slots: &self.slots[self.slot_start[f]..self.slot_start[f + 1]],
        }
    }
}

/// Scratch for linearizing a factor, reused across iterations: one per factor
/// with a thread pool, else one per factor shape (residual and Jacobian sizes),
/// which keeps the Jacobians of a whole graph out of memory on one thread.
struct Workspace {
    whitened: Whitened,
    /// JᵀJ (upper triangle, column-major) and Jᵀr of this factor (all its
    /// columns); empty when linearization runs on one thread.
    hessian: Vec<f64>,
    gradient: Vec<f64>,
    /// Residual buffer for cost-only evaluation.
    residual: DVector<f64>,
}

impl Workspace {
    fn new(rows: usize, cols: usize, own_normal_blocks: bool) -> Self {
        let (hessian, gradient) = if own_normal_blocks {
            (vec![0.0; cols * cols], vec![0.0; cols])
        } else {
            (Vec::new(), Vec::new())
        };
        Workspace {
            whitened: Whitened {
                residual: DVector::zeros(rows),
                jacobian: DMatrix::zeros(rows, cols),
                cost: 0.0,
            },
            hessian,
            gradient,
            residual: DVector::zeros(rows),
        }
    }
}

/// The linearized system at one estimate.
pub struct NormalEquations {
    /// Every key of the state, sorted.
    pub keys: Vec<Key>,
    /// Block of each state variable (None: fixed).
    pub block_of: Vec<Option<usize>>,
    /// State index of each block.
    pub variable_of_block: Vec<usize>,
    /// (point block, host block) pairs retracted by [`super::carried`].
    carriers: Vec<(usize, usize)>,
    pub pattern: BlockPattern,
    layouts: Layouts,
    workspaces: Vec<Workspace>,
    /// The workspace of each factor (the identity with a thread pool).
    workspace_of: Vec<usize>,
    /// Upper triangle of JᵀJ in the pattern's order.
    pub hessian: Vec<f64>,
    /// Jᵀr.
    pub gradient: Vec<f64>,
    pub cost: f64,
    pool: Option<rayon::ThreadPool>,
    /// One factor's JᵀJ and Jᵀr, for single-threaded linearization.
    scratch_h: Vec<f64>,
    scratch_g: Vec<f64>,
}

/// Calls `f` with the factor's variables, from a stack buffer when they are few.
pub(crate) fn with_variables<R>(
    state: &[Value],
    variables: &[usize],
    f: impl FnOnce(&[&Value]) -> R,
) -> R {
    const STACK: usize = 8;
    if variables.len() <= STACK && !variables.is_empty() {
        let mut buf: [&Value; STACK] = [&state[variables[0]]; STACK];
        for (slot, &i) in buf.iter_mut().zip(variables) {
            *slot = &state[i];
        }
        f(&buf[..variables.len()])
    } else {
        let vals: Vec<&Value> = variables.iter().map(|&i| &state[i]).collect();
        f(&vals)
    }
}

/// The upper triangle of JᵀJ and all of Jᵀr, from contiguous columns of J
/// (monomorphised for the common residual sizes so the dot products unroll).
fn normal_blocks(j: &DMatrix<f64>, r: &DVector<f64>, hessian: &mut [f64], gradient: &mut [f64]) {
    match j.nrows() {
        1 => normal_blocks_fixed::<1>(j, r, hessian, gradient),
        2 => normal_blocks_fixed::<2>(j, r, hessian, gradient),
        3 => normal_blocks_fixed::<3>(j, r, hessian, gradient),
        6 => normal_blocks_fixed::<6>(j, r, hessian, gradient),
        _ => {
            let (m, n) = (j.nrows(), j.ncols());
            let (js, rs, h) = (j.as_slice(), r.as_slice(), hessian);
            for q in 0..n {
                let cq = &js[q * m..(q + 1) * m];
                for p in 0..=q {
                    h[q * n + p] = js[p * m..(p + 1) * m]
                        .iter()
                        .zip(cq)
                        .map(|(a, b)| a * b)
                        .sum();
                }
                gradient[q] = cq.iter().zip(rs).map(|(a, b)| a * b).sum();
            }
        }
    }
}

#[inline(always)]
fn normal_blocks_fixed<const M: usize>(
    j: &DMatrix<f64>,
    r: &DVector<f64>,
    h: &mut [f64],
    gradient: &mut [f64],
) {
    let n = j.ncols();
    let (columns, _) = j.as_slice().as_chunks::<M>();
    let Ok(rs) = <&[f64; M]>::try_from(r.as_slice()) else {
        return;
    };
    for (q, cq) in columns.iter().enumerate() {
        for (p, cp) in columns[..=q].iter().enumerate() {
            let mut s = 0.0;
            for k in 0..M {
                s += cp[k] * cq[k];
            }
            h[q * n + p] = s;
        }
        let mut g = 0.0;
        for k in 0..M {
            g += cq[k] * rs[k];
        }
        gradient[q] = g;
    }
}

/// One factor's whitened linearization at `state`, checked for non-finite numbers.
fn linearize_factor(
    i: usize,
    entry: &FactorEntry,
    layout: FactorLayout<'_>,
    state: &[Value],
    out: &mut Whitened,
) -> Result<(), SolverError> {
    with_variables(state, layout.variables, |vals| {
        entry.linearize_into(vals, out)
    })
    .map_err(|source| SolverError::Factor {
        index: i,
        kind: entry.kind,
        source,
    })?;
    // v·0 is 0 for every finite v and NaN otherwise: one branch-free pass.
    let jacobian_finite = out.jacobian.iter().map(|v| v * 0.0).sum::<f64>() == 0.0;
    if !out.cost.is_finite() || !jacobian_finite {
        return Err(SolverError::NonFinite {
            what: format!(
                "factor {i} ({}) on {} has a non-finite residual or Jacobian",
                entry.kind,
                key_list(entry.factor.keys())
            ),
        });
    }
    Ok(())
}

/// Adds one factor's JᵀJ (upper triangle, column-major with leading dimension
/// `ld`) and Jᵀr into the system.
fn add_factor(
    pattern: &BlockPattern,
    hessian: &mut [f64],
    gradient: &mut [f64],
    layout: FactorLayout<'_>,
    h: &[f64],
    ld: usize,
    g: &[f64],
) {
    let offsets = pattern.offsets();
    for &(col, d, b) in layout.free {
        for (v, x) in gradient[offsets[b]..offsets[b] + d]
            .iter_mut()
            .zip(&g[col..col + d])
        {
            *v += x;
        }
    }
    for &(a, b, slot) in layout.slots {
        let (ca, cb) = (layout.free[a].0, layout.free[b].0);
        pattern.add_block(hessian, slot, h, ld, ca, cb);
    }
}

impl NormalEquations {
    /// Lays out the system for `graph` at `values`; `is_fixed` keys are constants.
    /// With `points_last`, Point3 blocks come after all others in the layout (for
    /// the Schur complement). Returns the system and the initial state.
    pub fn new(
        graph: &FactorGraph,
        values: &Values,
        is_fixed: impl Fn(Key) -> bool,
        threads: usize,
        points_last: bool,
    ) -> Result<(Self, State), SolverError> {
        let keys: Vec<Key> = values.keys().collect();
        let state: State = values.iter().map(|(_, v)| *v).collect();
        let mut block_of = vec![None; keys.len()];
        let mut variable_of_block = Vec::new();
        let mut dims = Vec::new();
        for (i, k) in keys.iter().enumerate() {
            if !is_fixed(*k) {
                block_of[i] = Some(dims.len());
                variable_of_block.push(i);
                dims.push(state[i].dim());
            }
        }
        let mut layouts = Layouts::default();
        layouts.variable_start.push(0);
        layouts.free_start.push(0);
        let mut workspaces = Vec::new();
        let mut workspace_of = Vec::with_capacity(graph.len());
        // (residual, Jacobian columns) of each shared workspace.
        let mut shapes: Vec<(usize, usize)> = Vec::new();
        for entry in graph.entries() {
            let mut col = 0;
            for k in entry.factor.keys() {
                let i = keys
                    .binary_search(k)
                    .map_err(|_| SolverError::MissingValue(*k))?;
                layouts.variables.push(i);
                let d = state[i].dim();
                if let Some(b) = block_of[i] {
                    layouts.free.push((col, d, b));
                }
                col += d;
            }
            layouts.variable_start.push(layouts.variables.len());
            layouts.free_start.push(layouts.free.len());
            let m = entry.factor.residual_dim();
            let w = if threads > 1 {
                workspaces.push(Workspace::new(m, col, true));
                workspaces.len() - 1
            } else {
                let shape = (m, col);
                match shapes.iter().position(|s| *s == shape) {
                    Some(w) => w,
                    None => {
                        shapes.push(shape);
                        workspaces.push(Workspace::new(m, col, false));
                        workspaces.len() - 1
                    }
                }
            };
            workspace_of.push(w);
        }
        // Every coupled pair of free blocks, factor by factor (i ≤ j within one).
        let pairs = (0..graph.len()).flat_map(|f| {
            let free = &layouts.free[layouts.free_start[f]..layouts.free_start[f + 1]];
            (0..free.len()).flat_map(move |i| (i..free.len()).map(move |j| (free[i].2, free[j].2)))
        });
        let last: Vec<bool> = if points_last {
            variable_of_block
                .iter()
                .map(|&i| matches!(state[i], Value::Point3(_)))
                .collect()
        } else {
            Vec::new()
        };
        let pattern = BlockPattern::with_last(dims, pairs, &last);
        let max_cols = workspaces
            .iter()
            .map(|w| w.whitened.jacobian.ncols())
            .max()
            .unwrap_or(0);
        layouts.slot_start.push(0);
        for f in 0..graph.len() {
            let free = &layouts.free[layouts.free_start[f]..layouts.free_start[f + 1]];
            for i in 0..free.len() {
                for j in i..free.len() {
                    let slot = pattern
                        .slot(free[i].2, free[j].2)
                        .ok_or_else(|| SolverError::Internal("pattern lacks a block".into()))?;
                    layouts.slots.push((i, j, slot));
                }
            }
            layouts.slot_start.push(layouts.slots.len());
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
        let (n, nnz) = (pattern.size(), pattern.nnz());
        let ne = NormalEquations {
            keys,
            block_of,
            variable_of_block,
            carriers: Vec::new(),
            pattern,
            layouts,
            workspaces,
            workspace_of,
            hessian: vec![0.0; nnz],
            gradient: vec![0.0; n],
            cost: 0.0,
            pool,
            scratch_h: vec![0.0; max_cols * max_cols],
            scratch_g: vec![0.0; max_cols],
        };
        Ok((ne, state))
    }

    /// Σ of `f` over every (factor, layout, workspace), in factor order; in
    /// parallel when a pool exists (summed afterwards, so the bits are the same).
    fn sum_over_factors<F>(&mut self, graph: &FactorGraph, f: F) -> Result<f64, SolverError>
    where
        F: Fn(usize, &FactorEntry, FactorLayout<'_>, &mut Workspace) -> Result<f64, SolverError>
            + Sync,
    {
        let entries = graph.entries();
        let layouts = &self.layouts;
        match &self.pool {
            Some(pool) => {
                // Collected, so the error reported is the first in factor order.
                let results: Vec<Result<f64, SolverError>> = pool.install(|| {
                    self.workspaces
                        .par_iter_mut()
                        .enumerate()
                        .map(|(i, ws)| f(i, &entries[i], layouts.get(i), ws))
                        .collect()
                });
                let mut total = 0.0;
                for r in results {
                    total += r?;
                }
                Ok(total)
            }
            None => {
                let mut total = 0.0;
                for (i, entry) in entries.iter().enumerate() {
                    let ws = &mut self.workspaces[self.workspace_of[i]];
                    total += f(i, entry, layouts.get(i), ws)?;
                }
                Ok(total)
            }
        }
    }

    /// The total cost at `state`, summed in factor order (no Jacobians).
    pub fn cost(&mut self, graph: &FactorGraph, state: &[Value]) -> Result<f64, SolverError> {
        self.sum_over_factors(graph, |i, entry, layout, ws| {
            with_variables(state, layout.variables, |vals| {
                entry.cost_into(vals, &mut ws.residual)
            })
            .map_err(|source| SolverError::Factor {
                index: i,
                kind: entry.kind,
                source,
            })
        })
    }

    /// Linearizes every factor at `state` and assembles JᵀJ, Jᵀr and the cost.
    ///
    /// With a thread pool each factor's JᵀJ is formed in its own buffer in
    /// parallel and then added in factor order; without one each factor is added
    /// as soon as it is formed (one scratch buffer, no pass over per-factor
    /// buffers). Both add the same numbers in the same order: same bits.
    pub fn linearize(&mut self, graph: &FactorGraph, state: &[Value]) -> Result<(), SolverError> {
        self.hessian.iter_mut().for_each(|v| *v = 0.0);
        self.gradient.iter_mut().for_each(|v| *v = 0.0);
        let mut cost = 0.0;
        if self.pool.is_some() {
            self.sum_over_factors(graph, |i, entry, layout, ws| {
                linearize_factor(i, entry, layout, state, &mut ws.whitened)?;
                let w = &ws.whitened;
                normal_blocks(&w.jacobian, &w.residual, &mut ws.hessian, &mut ws.gradient);
                Ok(w.cost)
            })?;
            for (f, ws) in self.workspaces.iter().enumerate() {
                let layout = self.layouts.get(f);
                cost += ws.whitened.cost;
                let ld = ws.gradient.len();
                add_factor(
                    &self.pattern,
                    &mut self.hessian,
                    &mut self.gradient,
                    layout,
                    &ws.hessian,
                    ld,
                    &ws.gradient,
                );
            }
        } else {
            let (mut h, mut g) = (
                std::mem::take(&mut self.scratch_h),
                std::mem::take(&mut self.scratch_g),
            );
            // The scratch goes back before any error is returned: a rejected
            // candidate is followed by another linearization.
            let mut failure = None;
            for (i, entry) in graph.entries().iter().enumerate() {
                let layout = self.layouts.get(i);
                let w = &mut self.workspaces[self.workspace_of[i]].whitened;
                if let Err(e) = linearize_factor(i, entry, layout, state, w) {
                    failure = Some(e);
                    break;
                }
                let n = w.jacobian.ncols();
                normal_blocks(&w.jacobian, &w.residual, &mut h[..n * n], &mut g[..n]);
                cost += w.cost;
                add_factor(
                    &self.pattern,
                    &mut self.hessian,
                    &mut self.gradient,
                    layout,
                    &h,
                    n,
                    &g,
                );
            }
            self.scratch_h = h;
            self.scratch_g = g;
            if let Some(e) = failure {
                return Err(e);
            }
        }
        self.cost = cost;
        Ok(())
    }

    /// The key and component of scalar unknown `k`.
    pub fn locate(&self, k: usize) -> (Key, usize) {
        let (b, c) = self.pattern.locate(k);
        (self.keys[self.variable_of_block[b]], c)
    }

    /// Retract each point of `hosts` (point → pose) carried by its host's step
    /// ([`super::carried`]); pairs with a fixed or missing member keep s + δs.
    pub fn carry_points(&mut self, hosts: &BTreeMap<Key, Key>) {
        let block = |k: &Key| {
            let i = self.keys.binary_search(k).ok()?;
            self.block_of[i]
        };
        self.carriers = hosts
            .iter()
            .filter_map(|(p, h)| Some((block(p)?, block(h)?)))
            .collect();
    }

    /// state ⊕ δ over the free variables.
    pub fn retract(&self, state: &[Value], delta: &[f64]) -> State {
        let mut out = state.to_vec();
        let (offsets, dims) = (self.pattern.offsets(), self.pattern.dims());
        for (b, &i) in self.variable_of_block.iter().enumerate() {
            out[i] = state[i].retract(&delta[offsets[b]..offsets[b] + dims[b]]);
        }
        for &(pb, hb) in &self.carriers {
            let (i, h) = (self.variable_of_block[pb], self.variable_of_block[hb]);
            if let (Value::Point3(p), Value::SE3(host), Value::SE3(moved)) =
                (&state[i], &state[h], &out[h])
            {
                let (po, ho) = (offsets[pb], offsets[hb]);
                out[i] = Value::Point3(carried_point(
                    p,
                    host,
                    moved,
                    &Vector6::from_column_slice(&delta[ho..ho + 6]),
                    &Vector3::from_column_slice(&delta[po..po + 3]),
                ));
            }
        }
        out
    }

    /// The state as `Values`.
    pub fn values(&self, state: &[Value]) -> Values {
        let mut v = Values::new();
        for (k, value) in self.keys.iter().zip(state) {
            v.insert_value(*k, *value);
        }
        v
    }
}

/// `x1, x2` for messages.
pub fn key_list(keys: &[Key]) -> String {
    keys.iter()
        .map(|k| k.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::factors::{BetweenSE3, PriorSE3};
    use crate::graph::key::X;
    use crate::graph::{FactorKind, NoiseModel, RobustKernel, SE3};
    use nalgebra::Vector6;

    /// The assembled JᵀJ and Jᵀr equal a dense second computation from the
    /// stacked whitened Jacobians of every factor, in the pattern's layout.
    #[test]
    fn assembly_matches_a_dense_reference() {
        let mut graph = FactorGraph::new();
        let mut values = Values::new();
        let n = 7;
        for i in 0..n {
            let xi = Vector6::new(0.1 * i as f64, -0.2, 0.3, i as f64, 0.5 * i as f64, -1.0);
            values.insert(X(i), SE3::exp(&xi));
        }
        let noise = NoiseModel::diagonal(&[0.1, 0.2, 0.1, 0.3, 0.3, 0.5]).unwrap();
        graph.add(
            PriorSE3::new(X(0), SE3::identity()),
            noise.clone(),
            None,
            FactorKind::PosePrior,
        );
        let z = SE3::exp(&Vector6::new(0.05, 0.0, -0.1, 1.0, 0.2, 0.0));
        for (a, b) in [
            (0, 1),
            (1, 2),
            (2, 3),
            (3, 4),
            (4, 5),
            (5, 6),
            (0, 4),
            (6, 2),
            (3, 1),
        ] {
            let kernel = if a > b {
                Some(RobustKernel::Cauchy(1.0))
            } else {
                None
            };
            graph.add(
                BetweenSE3::new(X(a), X(b), z),
                noise.clone(),
                kernel,
                FactorKind::LoopClosure,
            );
        }
        // x5 held fixed: it gets no columns.
        let (mut ne, state) =
            NormalEquations::new(&graph, &values, |k| k == X(5).key(), 1, false).unwrap();
        ne.linearize(&graph, &state).unwrap();

        let size = ne.pattern.size();
        let offsets = ne.pattern.offsets().to_vec();
        let mut h = DMatrix::<f64>::zeros(size, size);
        let mut g = DVector::<f64>::zeros(size);
        let mut cost = 0.0;
        for entry in graph.entries() {
            let lin = entry.linearize(&values).unwrap();
            cost += lin.cost;
            // Scatter this factor's columns into the global layout.
            let mut jg = DMatrix::<f64>::zeros(lin.jacobian.nrows(), size);
            for (k, key) in entry.factor.keys().iter().enumerate() {
                let i = ne.keys.binary_search(key).unwrap();
                if let Some(b) = ne.block_of[i] {
                    for c in 0..6 {
                        jg.set_column(offsets[b] + c, &lin.jacobian.column(6 * k + c));
                    }
                }
            }
            h += jg.transpose() * &jg;
            g += jg.transpose() * &lin.residual;
        }
        let mut assembled = DMatrix::<f64>::zeros(size, size);
        let (cp, ri) = (ne.pattern.col_ptr(), ne.pattern.row_idx());
        for j in 0..size {
            for p in cp[j]..cp[j + 1] {
                assembled[(ri[p], j)] = ne.hessian[p];
                assembled[(j, ri[p])] = ne.hessian[p];
            }
        }
        assert!((assembled - &h).amax() < 1e-9 * h.amax());
        assert!((DVector::from_column_slice(&ne.gradient) - g).amax() < 1e-9);
        assert!((ne.cost - cost).abs() < 1e-12 * cost);
        assert_eq!(size, 6 * (n as usize - 1));
    }
}
