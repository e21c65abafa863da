//! A robust convex variant of the paper's plane-distance estimator: instead of a
//! RANSAC per frame pair, every match of every side-frame pair along the row at
//! once, one corn-plane offset D per segment, solved with clarabel:
//!
//! ```text
//! min_D  Σᵢ ρ(aᵢ·D_s(i) + cᵢ)  +  λ·Σ_s |D_{s+1} − D_s|
//! ```
//!
//! Each row is one pixel coordinate of one match, its reprojection residual
//! linearized in D (eq. 8 of the paper, taken at a per-pair start): aᵢ px/m and
//! cᵢ px. ρ is |·| (L1) or Huber's; the total-variation term lets the plane step
//! between segments but not wander. Both are convex, so there is no hypothesis
//! sampling and no threshold to tune per pair. As a conic program (Ax + s = b,
//! s ≥ 0): L1 with epigraph variables tᵢ ≥ ±rᵢ; Huber as min_z ½z² + k·|r − z|
//! (tᵢ ≥ ±(rᵢ − zᵢ)); TV with uₛ ≥ ±(D_{s+1} − D_s).
//!
//! On one segment the L1 answer is the weighted median of −cᵢ/aᵢ with weights
//! |aᵢ| (Σ|aᵢ|·|D − (−cᵢ/aᵢ)|), which the tests check it against.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// One residual row r = slope·D_segment + offset (px).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DistanceRow {
    pub segment: usize,
    pub slope: f64,
    pub offset: f64,
}

/// The data term ρ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DataTerm {
    L1,
    /// Quadratic below k px, linear above.
    Huber(f64),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConvexOptions {
    pub data: DataTerm,
    /// λ: px of data cost per metre of step between neighbouring segments.
    pub tv_weight: f64,
}

impl Default for ConvexOptions {
    fn default() -> Self {
        ConvexOptions {
            data: DataTerm::L1,
            tv_weight: 50.0,
        }
    }
}

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ConvexError {
    #[error("segment {0} has no residual row: its offset is not determined")]
    EmptySegment(usize),
    #[error("a residual row is not finite")]
    NotFinite,
    #[error("clarabel: {0}")]
    Solver(String),
}

/// Column-compressed matrix from (row, col, value) triplets.
fn csc(rows: usize, cols: usize, mut triplets: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    triplets.sort_by_key(|a| (a.1, a.0));
    let mut colptr = vec![0usize; cols + 1];
    for t in &triplets {
        colptr[t.1 + 1] += 1;
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    let rowval = triplets.iter().map(|t| t.0).collect();
    let nzval = triplets.iter().map(|t| t.2).collect();
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// The offset of each of `segments` segments.
pub fn solve_segments(
    rows: &[DistanceRow],
    segments: usize,
    options: &ConvexOptions,
) -> Result<Vec<f64>, ConvexError> {
    if rows
        .iter()
        .any(|r| !(r.slope.is_finite() && r.offset.is_finite()))
    {
        return Err(ConvexError::NotFinite);
    }
    for s in 0..segments {
        if !rows.iter().any(|r| r.segment == s && r.slope != 0.0) {
            return Err(ConvexError::EmptySegment(s));
        }
    }
    let n_rows = rows.len();
    let huber = matches!(options.data, DataTerm::Huber(_));
    // x = [D (segments), t (rows), z (rows, Huber only), u (segments − 1)].
    let (t0, z0) = (segments, segments + n_rows);
    let u0 = z0 + if huber { n_rows } else { 0 };
    let n = u0 + segments.saturating_sub(1);
    let weight = match options.data {
        DataTerm::L1 => 1.0,
        DataTerm::Huber(k) => k,
    };
    let mut q = vec![0.0; n];
    q[t0..t0 + n_rows].iter_mut().for_each(|v| *v = weight);
    q[u0..].iter_mut().for_each(|v| *v = options.tv_weight);
    let p = if huber {
        csc(n, n, (z0..z0 + n_rows).map(|i| (i, i, 1.0)).collect())
    } else {
        CscMatrix::zeros((n, n))
    };
    let mut a = Vec::new();
    let mut b = Vec::new();
    let mut m = 0;
    for (i, r) in rows.iter().enumerate() {
        // t ≥ ±(a·D + c − z): s = ∓c ∓ a·D ± z + t ≥ 0.
        for sign in [1.0, -1.0] {
            a.push((m, r.segment, sign * r.slope));
            a.push((m, t0 + i, -1.0));
            if huber {
                a.push((m, z0 + i, -sign));
            }
            b.push(-sign * r.offset);
            m += 1;
        }
    }
    for s in 0..segments.saturating_sub(1) {
        for sign in [1.0, -1.0] {
            a.push((m, s + 1, sign));
            a.push((m, s, -sign));
            a.push((m, u0 + s, -1.0));
            b.push(0.0);
            m += 1;
        }
    }
    let a = csc(m, n, a);
    let cones = [SupportedConeT::NonnegativeConeT(m)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .map_err(|e| ConvexError::Solver(format!("{e:?}")))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| ConvexError::Solver(format!("{e:?}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            Ok(solver.solution.x[..segments].to_vec())
        }
        other => Err(ConvexError::Solver(format!("{other:?}"))),
    }
}

/// The weighted median: the smallest value whose cumulative weight reaches half
/// the total (the minimiser of Σ wᵢ·|v − xᵢ|).
pub fn weighted_median(values: &[(f64, f64)]) -> Option<f64> {
    let mut v: Vec<(f64, f64)> = values
        .iter()
        .copied()
        .filter(|(x, w)| x.is_finite() && *w > 0.0)
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let half = v.iter().map(|p| p.1).sum::<f64>() / 2.0;
    let mut acc = 0.0;
    for (x, w) in &v {
        acc += w;
        if acc >= half {
            return Some(*x);
        }
    }
    None
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Rows around a true offset with 1 px noise and a share of gross outliers.
    fn rows(
        rng: &mut ChaCha8Rng,
        segment: usize,
        truth: f64,
        count: usize,
        outliers: f64,
    ) -> Vec<DistanceRow> {
        (0..count)
            .map(|_| {
                let slope =
                    rng.random_range(300.0..1500.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                let noise = if rng.random_bool(outliers) {
                    rng.random_range(-80.0..80.0)
                } else {
                    rng.random_range(-1.0..1.0)
                };
                DistanceRow {
                    segment,
                    slope,
                    offset: -slope * truth + noise,
                }
            })
            .collect()
    }

    #[test]
    fn one_segment_l1_is_the_weighted_median() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for case in 0..5 {
            let r = rows(&mut rng, 0, 0.35 + 0.01 * case as f64, 41 + case, 0.3);
            let got = solve_segments(&r, 1, &ConvexOptions::default()).unwrap()[0];
            let expected = weighted_median(
                &r.iter()
                    .map(|r| (-r.offset / r.slope, r.slope.abs()))
                    .collect::<Vec<_>>(),
            )
            .unwrap();
            assert!(
                (got - expected).abs() < 1e-7,
                "case {case}: {got} vs {expected}"
            );
        }
    }

    #[test]
    fn segments_with_outliers_are_recovered_and_the_step_kept() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let truth = [0.36, 0.36, 0.42, 0.42, 0.41];
        let mut all = Vec::new();
        for (s, d) in truth.iter().enumerate() {
            all.extend(rows(&mut rng, s, *d, 200, 0.45));
        }
        for data in [DataTerm::L1, DataTerm::Huber(2.0)] {
            let got = solve_segments(
                &all,
                truth.len(),
                &ConvexOptions {
                    data,
                    tv_weight: 50.0,
                },
            )
            .unwrap();
            for (g, t) in got.iter().zip(&truth) {
                assert!((g - t).abs() < 0.003, "{data:?}: {got:?} vs {truth:?}");
            }
        }
        // A heavy TV weight flattens the step: the penalty does what it says.
        let flat = solve_segments(
            &all,
            truth.len(),
            &ConvexOptions {
                data: DataTerm::L1,
                tv_weight: 1e7,
            },
        )
        .unwrap();
        assert!((flat[0] - flat[4]).abs() < 1e-4, "{flat:?}");
        assert_eq!(
            solve_segments(&all, 7, &ConvexOptions::default()).unwrap_err(),
            ConvexError::EmptySegment(5)
        );
    }
}
