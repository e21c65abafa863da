//! Global initialization of pose graphs: chordal relaxation of the rotations, then
//! a linear solve for the translations with the rotations held.
//!
//! Rotations: each edge says Rⱼ = Rᵢ·Rᵢⱼ, which is linear in the entries of the
//! matrices. Row k of it reads rⱼᵏ = Rᵢⱼᵀ·rᵢᵏ for the k-th rows as column vectors,
//! so the three rows are three right-hand sides of one sparse least-squares
//! problem; each solution is projected to the nearest rotation by SVD (Carlone,
//! Tron, Daniilidis, Dellaert, "Initialization techniques for 3D SLAM", ICRA 2015;
//! GTSAM's `InitializePose3`). In 2-D the unknown is (cos θ, sin θ) and the edge
//! rotates it by θᵢⱼ. Translations: tⱼ − tᵢ = Rᵢ·tᵢⱼ, weighted by the edge's
//! translation information rotated into the world.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Matrix2, Matrix3, SMatrix, Vector2, Vector3};

use super::linear::{BlockPattern, SparseCholesky};
use super::SolverError;
use crate::graph::io::g2o::{vertex_key, Dimension, G2oProblem};
use crate::graph::{Value, Values, SE2, SE3, SO3};

/// One edge of a linear least-squares graph: e = Aᵢ·xᵢ + Aⱼ·xⱼ + c with weight W,
/// where every x is a D × C block (C right-hand sides).
struct LinearEdge<const D: usize, const C: usize> {
    i: usize,
    j: usize,
    a_i: SMatrix<f64, D, D>,
    a_j: SMatrix<f64, D, D>,
    c: SMatrix<f64, D, C>,
    w: SMatrix<f64, D, D>,
}

/// Solves min Σ ‖e‖²_W over the nodes that are not in `known`.
fn solve_linear<const D: usize, const C: usize>(
    nodes: usize,
    known: &BTreeMap<usize, SMatrix<f64, D, C>>,
    edges: &[LinearEdge<D, C>],
) -> Result<Vec<SMatrix<f64, D, C>>, SolverError> {
    let mut unknown_of = vec![usize::MAX; nodes];
    let mut count = 0;
    for (node, slot) in unknown_of.iter_mut().enumerate() {
        if !known.contains_key(&node) {
            *slot = count;
            count += 1;
        }
    }
    let pairs: Vec<(usize, usize)> = edges
        .iter()
        .filter(|e| unknown_of[e.i] != usize::MAX && unknown_of[e.j] != usize::MAX)
        .map(|e| (unknown_of[e.i], unknown_of[e.j]))
        .collect();
    let pattern = BlockPattern::new(vec![D; count], pairs);
    let n = pattern.size();
    let mut h = vec![0.0; pattern.nnz()];
    let mut b = vec![0.0; n * C];
    for e in edges {
        let mut c = e.c;
        for (node, a) in [(e.i, &e.a_i), (e.j, &e.a_j)] {
            if let Some(x) = known.get(&node) {
                c += a * x;
            }
        }
        let wc = e.w * c;
        let terms = [(e.i, &e.a_i), (e.j, &e.a_j)];
        for &(p, ap) in &terms {
            let up = unknown_of[p];
            if up == usize::MAX {
                continue;
            }
            let rhs = -(ap.transpose() * wc);
            let off = pattern.offsets()[up];
            for col in 0..C {
                for r in 0..D {
                    b[col * n + off + r] += rhs[(r, col)];
                }
            }
            for &(q, aq) in &terms {
                let uq = unknown_of[q];
                if uq == usize::MAX || uq < up {
                    continue;
                }
                let block = ap.transpose() * e.w * aq;
                if let Some(slot) = pattern.slot(up, uq) {
                    pattern.add_block(&mut h, slot, block.as_slice(), D, 0, 0);
                }
            }
        }
    }
    let mut chol =
        SparseCholesky::new(&pattern, 1).map_err(|e| SolverError::Internal(e.to_string()))?;
    chol.factorize(&h)
        .map_err(|e| SolverError::Internal(format!("initialization system is singular ({e})")))?;
    chol.solve_in_place(&mut b, C)
        .map_err(|e| SolverError::Internal(e.to_string()))?;
    Ok((0..nodes)
        .map(|node| match known.get(&node) {
            Some(x) => *x,
            None => SMatrix::from_fn(|r, col| b[col * n + pattern.offsets()[unknown_of[node]] + r]),
        })
        .collect())
}

/// Every vertex must be reachable from a gauge vertex through the edges.
fn check_connected(
    ids: &[u64],
    node_of: &BTreeMap<u64, usize>,
    gauge: &BTreeSet<usize>,
    problem: &G2oProblem,
) -> Result<(), SolverError> {
    let mut neighbours = vec![Vec::new(); ids.len()];
    for e in &problem.edges {
        let (i, j) = (node_of[&e.from], node_of[&e.to]);
        neighbours[i].push(j);
        neighbours[j].push(i);
    }
    let mut seen = vec![false; ids.len()];
    let mut stack: Vec<usize> = gauge.iter().copied().collect();
    for &g in gauge {
        seen[g] = true;
    }
    while let Some(i) = stack.pop() {
        for &j in &neighbours[i] {
            if !seen[j] {
                seen[j] = true;
                stack.push(j);
            }
        }
    }
    let unreached: Vec<usize> = (0..ids.len()).filter(|&i| !seen[i]).collect();
    match unreached.first() {
        Some(&first) => Err(SolverError::Disconnected {
            key: vertex_key(ids[first]),
            count: unreached.len(),
        }),
        None => Ok(()),
    }
}

/// Chordal rotations, then translations, for a g2o problem. Gauge vertices (FIX'ed,
/// else the first) keep their initial poses.
pub fn chordal_initialization(
    problem: &G2oProblem,
    initial: &Values,
) -> Result<Values, SolverError> {
    let ids = problem.vertex_ids();
    let node_of: BTreeMap<u64, usize> = ids.iter().enumerate().map(|(i, id)| (*id, i)).collect();
    let gauge: BTreeSet<usize> = problem
        .gauge_keys()
        .iter()
        .filter_map(|k| node_of.get(&k.index()).copied())
        .collect();
    let anchor_value = |node: usize| -> Result<Value, SolverError> {
        initial
            .value(vertex_key(ids[node]))
            .copied()
            .ok_or(SolverError::MissingValue(vertex_key(ids[node])))
    };
    check_connected(&ids, &node_of, &gauge, problem)?;
    let mut out = Values::new();
    match problem.dimension {
        Dimension::Three => {
            let mut known = BTreeMap::new();
            let mut anchors = BTreeMap::new();
            for &g in &gauge {
                let Value::SE3(p) = anchor_value(g)? else {
                    return Err(SolverError::Internal(
                        "3-D problem with a non-SE3 vertex".into(),
                    ));
                };
                // Unknown block: the rows of R as columns, so x = Rᵀ.
                known.insert(g, p.rotation.matrix().transpose());
                anchors.insert(g, p);
            }
            let mut edges = Vec::with_capacity(problem.edges.len());
            let mut measured = Vec::with_capacity(problem.edges.len());
            for e in &problem.edges {
                let Value::SE3(z) = e.measured else { continue };
                let (i, j) = (node_of[&e.from], node_of[&e.to]);
                edges.push(LinearEdge {
                    i,
                    j,
                    a_i: -z.rotation.matrix().transpose(),
                    a_j: Matrix3::identity(),
                    c: Matrix3::zeros(),
                    w: Matrix3::identity(),
                });
                let info_translation: Matrix3<f64> =
                    e.information.fixed_view::<3, 3>(3, 3).into_owned();
                measured.push((i, j, z, info_translation));
            }
            let x = solve_linear(ids.len(), &known, &edges)?;
            let rotations: Vec<SO3> = x
                .iter()
                .enumerate()
                .map(|(node, xt)| match anchors.get(&node) {
                    Some(p) => p.rotation,
                    None => SO3::project(&xt.transpose()),
                })
                .collect();
            let known_t: BTreeMap<usize, Vector3<f64>> =
                anchors.iter().map(|(g, p)| (*g, p.translation)).collect();
            let t_edges: Vec<LinearEdge<3, 1>> = measured
                .iter()
                .map(|(i, j, z, info)| {
                    let ri = rotations[*i].matrix();
                    let frame = ri * z.rotation.matrix();
                    LinearEdge {
                        i: *i,
                        j: *j,
                        a_i: -Matrix3::identity(),
                        a_j: Matrix3::identity(),
                        c: -(ri * z.translation),
                        w: frame * info * frame.transpose(),
                    }
                })
                .collect();
            let t = solve_linear(ids.len(), &known_t, &t_edges)?;
            for (node, id) in ids.iter().enumerate() {
                out.insert_value(
                    vertex_key(*id),
                    Value::SE3(SE3::new(rotations[node], t[node])),
                );
            }
        }
        Dimension::Two => {
            let mut known = BTreeMap::new();
            let mut anchors = BTreeMap::new();
            for &g in &gauge {
                let Value::SE2(p) = anchor_value(g)? else {
                    return Err(SolverError::Internal(
                        "2-D problem with a non-SE2 vertex".into(),
                    ));
                };
                known.insert(g, Vector2::new(p.theta().cos(), p.theta().sin()));
                anchors.insert(g, p);
            }
            let mut edges = Vec::with_capacity(problem.edges.len());
            let mut measured = Vec::with_capacity(problem.edges.len());
            for e in &problem.edges {
                let Value::SE2(z) = e.measured else { continue };
                let (i, j) = (node_of[&e.from], node_of[&e.to]);
                edges.push(LinearEdge {
                    i,
                    j,
                    a_i: -z.rotation_matrix(),
                    a_j: Matrix2::identity(),
                    c: Vector2::zeros(),
                    w: Matrix2::identity(),
                });
                let info_translation: Matrix2<f64> =
                    e.information.fixed_view::<2, 2>(0, 0).into_owned();
                measured.push((i, j, z, info_translation));
            }
            let x = solve_linear(ids.len(), &known, &edges)?;
            let thetas: Vec<f64> = x
                .iter()
                .enumerate()
                .map(|(node, cs)| match anchors.get(&node) {
                    Some(p) => p.theta(),
                    None => cs[1].atan2(cs[0]),
                })
                .collect();
            let known_t: BTreeMap<usize, Vector2<f64>> =
                anchors.iter().map(|(g, p)| (*g, p.translation)).collect();
            let t_edges: Vec<LinearEdge<2, 1>> = measured
                .iter()
                .map(|(i, j, z, info)| {
                    let (s, c) = (thetas[*i] + z.theta()).sin_cos();
                    let frame = Matrix2::new(c, -s, s, c);
                    let (si, ci) = thetas[*i].sin_cos();
                    let ri = Matrix2::new(ci, -si, si, ci);
                    LinearEdge {
                        i: *i,
                        j: *j,
                        a_i: -Matrix2::identity(),
                        a_j: Matrix2::identity(),
                        c: -(ri * z.translation),
                        w: frame * info * frame.transpose(),
                    }
                })
                .collect();
            let t = solve_linear(ids.len(), &known_t, &t_edges)?;
            for (node, id) in ids.iter().enumerate() {
                out.insert_value(
                    vertex_key(*id),
                    Value::SE2(SE2::new(t[node].x, t[node].y, thetas[node])),
                );
            }
        }
    }
    Ok(out)
}
