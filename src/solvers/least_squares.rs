//! Gauss-Newton and Levenberg-Marquardt on the sparse normal equations.
//!
//! LM solves (JᵀJ + λ·D)·δ = −Jᵀr, D = I (Levenberg, GTSAM's default) or
//! D = diag(JᵀJ) clamped (Marquardt, Ceres' default), and judges each step by the
//! gain ratio ϱ of the true robust cost decrease to the decrease the linear model
//! predicts: a step is taken when ϱ > 0. λ then follows Nielsen's rule by default
//! (Madsen, Nielsen, Tingleff, "Methods for non-linear least squares problems",
//! 2004, §3.2: λ·max(1/3, 1 − (2ϱ − 1)³) on success, λ·ν with ν doubling on failure)
//! or GTSAM's fixed factor (÷10 on success, ×10 on failure); see
//! [`super::options::LambdaSchedule`] for the measurements behind the default.

use std::collections::BTreeSet;
use std::time::Instant;

use super::carried;
use super::diagnostics;
use super::inner_iterations::InnerIterations;
use super::linear::{CholeskyError, LinearSolver};
use super::normal_equations::NormalEquations;
use super::options::{Damping, LambdaSchedule};
use super::report::{SolveReport, StepTrial, Termination};
use super::{LinearSolverKind, Method, SolverError, SolverOptions};
use crate::graph::{FactorGraph, Key, Value, Values};

/// The estimate and how it was reached.
#[derive(Clone, Debug)]
pub struct Solution {
    pub values: Values,
    pub report: SolveReport,
}

/// The system at the current estimate, set aside while a candidate is tried.
struct Kept {
    hessian: Vec<f64>,
    gradient: Vec<f64>,
    cost: f64,
}

/// Bounds on Marquardt's diagonal scaling (Ceres' min/max_lm_diagonal).
const MIN_DIAGONAL: f64 = 1e-6;
const MAX_DIAGONAL: f64 = 1e32;

/// A raised λ whose step provably differs from a rejected one by less than this
/// fraction (in the damping metric) is passed over without a factorization.
const SAME_STEP: f64 = 1e-2;

/// ‖x‖ in the damping metric, √(Σ dₖ·xₖ²).
fn scaled_norm(x: &[f64], scaling: &[f64]) -> f64 {
    x.iter()
        .zip(scaling)
        .map(|(v, s)| s * v * v)
        .sum::<f64>()
        .sqrt()
}

pub(crate) fn pivot_error(
    graph: &FactorGraph,
    ne: &NormalEquations,
    err: CholeskyError,
) -> SolverError {
    match err {
        CholeskyError::NotPositiveDefinite { scalar } => {
            let (key, component) = ne.locate(scalar);
            SolverError::NotPositiveDefinite {
                key,
                component,
                kinds: diagnostics::kinds_on(graph, key),
            }
        }
        CholeskyError::Internal(s) => SolverError::Internal(s),
    }
}

/// λ after an accepted step with gain ratio `rho`.
fn lower(lambda: &mut f64, nu: &mut f64, rho: f64, schedule: LambdaSchedule) {
    match schedule {
        LambdaSchedule::Nielsen => {
            *lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
            *nu = 2.0;
        }
        LambdaSchedule::Fixed(factor) => *lambda /= factor,
    }
}

/// λ after a rejected step (or a failed factorization).
fn raise(lambda: &mut f64, nu: &mut f64, schedule: LambdaSchedule) {
    match schedule {
        LambdaSchedule::Nielsen => {
            *lambda *= *nu;
            *nu *= 2.0;
        }
        LambdaSchedule::Fixed(factor) => *lambda *= factor,
    }
}

/// ‖x‖₂.
fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// cos ∠(a, b), 0 when either is empty or zero (no previous step yet).
fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let scale = norm(a) * norm(b);
    if a.len() != b.len() || scale == 0.0 {
        return 0.0;
    }
    a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() / scale
}

/// The variable whose block of `delta` is longest, and that length.
fn longest_block(ne: &NormalEquations, delta: &[f64]) -> (String, f64) {
    let (offsets, dims) = (ne.pattern.offsets(), ne.pattern.dims());
    let (length, block) = (0..dims.len())
        .map(|b| (norm(&delta[offsets[b]..offsets[b] + dims[b]]), b))
        .fold((0.0, 0), |best, x| if x.0 > best.0 { x } else { best });
    let key = ne
        .variable_of_block
        .get(block)
        .map(|&i| ne.keys[i].to_string())
        .unwrap_or_default();
    (key, length)
}

/// The fraction of `delta` that moves no point (a landmark block) farther than
/// `limit`; 1 without a limit.
fn point_step_limit(
    limit: Option<f64>,
    ne: &NormalEquations,
    landmark: &[bool],
    delta: &[f64],
) -> f64 {
    let Some(limit) = limit else { return 1.0 };
    let (offsets, dims) = (ne.pattern.offsets(), ne.pattern.dims());
    let longest = landmark
        .iter()
        .enumerate()
        .filter(|(_, is_point)| **is_point)
        .map(|(b, _)| norm(&delta[offsets[b]..offsets[b] + dims[b]]))
        .fold(0.0f64, f64::max);
    if longest > limit {
        limit / longest
    } else {
        1.0
    }
}

/// A step is taken to undo the previous one when their cosine is below this.
const REVERSAL: f64 = -0.9;

/// The fraction of `delta` at which the minimum along it lies when it undoes
/// `previous`, the last accepted step, which was the fraction `taken` of its
/// own solved step; 1 otherwise.
///
/// Steps that reverse each other come from an iteration that overshoots the
/// minimum along that line by the same factor κ every time (the model curves
/// less than the cost: a long row's sideways bend, README "Field scale"). With
/// e the error along the line, the solved step is −κ·e; after the fraction t
/// of it is taken the next is −κ·(1 − t·κ)·e, undoing q = (t·κ − 1)/t of the
/// step taken. So κ = q + 1/t, and the minimum lies 1/κ = t/(1 + t·q) of the
/// way along the new step: Aitken's Δ² extrapolation of the sequence to its
/// limit (Aitken 1926; Householder, "Principles of Numerical Analysis", 1953,
/// §3.4), 1/(1 + q) when the last step was taken whole.
fn aitken_length(delta: &[f64], previous: &[f64], taken: f64) -> f64 {
    if cosine(delta, previous) >= REVERSAL {
        return 1.0;
    }
    let back: f64 = -delta.iter().zip(previous).map(|(d, p)| d * p).sum::<f64>();
    let q = back / previous.iter().map(|p| p * p).sum::<f64>();
    (taken / (1.0 + taken * q)).min(1.0)
}

/// Minimises the graph's cost from `initial`, holding the keys in `fixed` constant.
pub fn optimize(
    graph: &FactorGraph,
    initial: &Values,
    fixed: &BTreeSet<Key>,
    options: &SolverOptions,
) -> Result<Solution, SolverError> {
    let start = Instant::now();
    options.validate().map_err(SolverError::Options)?;
    diagnostics::check_structure(graph, initial, fixed)?;
    let mut report = SolveReport::new(options.method, options.linear_solver, options.threads);
    report.factors = graph.len();

    let t = Instant::now();
    let schur = options.linear_solver == LinearSolverKind::Schur;
    let (mut ne, mut state) = NormalEquations::new(
        graph,
        initial,
        |k| fixed.contains(&k),
        options.threads,
        schur,
    )?;
    if options.carry_points {
        ne.carry_points(&carried::choose_hosts(graph, initial, fixed));
    }
    report.variables = ne.variable_of_block.len();
    report.unknowns = ne.pattern.size();
    ne.linearize(graph, &state)?;
    SolveReport::add(&mut report.linearize_seconds, t.elapsed());
    diagnostics::check_rank(graph, &ne)?;

    let t = Instant::now();
    // faer runs sequentially: its parallel kernels may sum in another order, and
    // the estimate must not depend on the thread count.
    let landmark: Vec<bool> = ne
        .variable_of_block
        .iter()
        .map(|&i| matches!(state[i], Value::Point3(_)))
        .collect();
    let mut linear = LinearSolver::new(options.linear_solver, &ne.pattern, &landmark)
        .map_err(|e| pivot_error(graph, &ne, e))?;
    if let LinearSolver::Schur(schur) = &linear {
        report.landmarks_eliminated = schur.landmark_count();
        report.reduced_unknowns = schur.reduced_size();
    }
    SolveReport::add(&mut report.symbolic_seconds, t.elapsed());

    let mut inner = (options.inner_iterations && options.method == Method::LevenbergMarquardt)
        .then(|| {
            InnerIterations::new(
                graph,
                &ne.keys,
                &state,
                |i| ne.block_of[i].is_some(),
                options.max_point_step,
            )
        })
        .filter(|inner| !inner.is_empty());

    let mut cost = ne.cost;
    report.initial_cost = cost;
    report.cost_history.push(cost);
    let n = ne.pattern.size();
    // λ·D, added to the diagonal as the system is factorized.
    let mut damping_shift = vec![0.0; n];
    let mut delta = vec![0.0; n];
    let mut scaling = vec![0.0; n];
    // The last solved step before any shortening, and scratch for its sensitivity.
    let mut velocity = vec![0.0; n];
    let mut sensitivity = vec![0.0; n];
    let mut lambda = options.initial_lambda;
    let mut nu = 2.0;
    // The last accepted step, for the trials' cosines.
    let mut previous_step: Vec<f64> = Vec::new();
    // The fraction of its solved step that the last accepted step was.
    let mut previous_fraction = 1.0;
    let mut kept = Kept {
        hessian: vec![0.0; ne.hessian.len()],
        gradient: vec![0.0; n],
        cost,
    };

    let termination = 'outer: loop {
        if cost == 0.0 {
            break Termination::ZeroCost;
        }
        if ne.gradient.iter().fold(0.0f64, |m, g| m.max(g.abs())) <= options.gradient_tolerance {
            break Termination::GradientNorm;
        }
        if report.iterations >= options.max_iterations {
            break Termination::MaxIterations;
        }
        for (k, s) in scaling.iter_mut().enumerate() {
            *s = match options.damping {
                Damping::Levenberg => 1.0,
                Damping::Marquardt => {
                    ne.hessian[ne.pattern.diagonal_index(k)].clamp(MIN_DIAGONAL, MAX_DIAGONAL)
                }
            };
        }
        // Inner loop: raise λ until a step lowers the cost (GN: one try).
        let mut cost_first = report.iterations == 0;
        let (new_values, new_cost) = loop {
            let t = Instant::now();
            let shift = if options.method == Method::LevenbergMarquardt {
                for (d, s) in damping_shift.iter_mut().zip(&scaling) {
                    *d = lambda * s;
                }
                Some(&damping_shift[..])
            } else {
                None
            };
            let factorized = linear.factorize(&ne.pattern, &ne.hessian, shift);
            SolveReport::add(&mut report.factorize_seconds, t.elapsed());
            report.linear_solves += 1;
            if let Err(e) = factorized {
                if options.method == Method::GaussNewton {
                    return Err(pivot_error(graph, &ne, e));
                }
                raise(&mut lambda, &mut nu, options.lambda_schedule);
                if lambda > options.max_lambda {
                    // Not even heavy damping makes the system definite: name where.
                    let SolverError::NotPositiveDefinite {
                        key,
                        component,
                        kinds,
                    } = pivot_error(graph, &ne, e)
                    else {
                        break 'outer Termination::NoDecrease;
                    };
                    break 'outer Termination::NumericalFailure {
                        key: key.to_string(),
                        detail: format!("not positive definite even with λ = {lambda:e} (component {component}; factors: {kinds})"),
                    };
                }
                continue;
            }
            let t = Instant::now();
            for (d, g) in delta.iter_mut().zip(&ne.gradient) {
                *d = -g;
            }
            linear
                .solve_in_place(&ne.pattern, &mut delta)
                .map_err(|e| pivot_error(graph, &ne, e))?;
            velocity.copy_from_slice(&delta);
            SolveReport::add(&mut report.solve_seconds, t.elapsed());

            // Decrease predicted by the linear model: ½·δᵀ(λ·D·δ − g) (LM) or −½·gᵀδ (GN).
            let damping = if options.method == Method::LevenbergMarquardt {
                lambda
            } else {
                0.0
            };
            let mut predicted: f64 = 0.5
                * delta
                    .iter()
                    .zip(&ne.gradient)
                    .zip(&scaling)
                    .map(|((d, g), s)| d * (damping * s * d - g))
                    .sum::<f64>();
            // The step may be shortened to αδ, and the model's decrease with it,
            // m(0) − m(αδ) = −α·gᵀδ·(1 − α/2) + ½α²·λ·δᵀDδ (H·δ = −g − λ·D·δ):
            // so that no point moves farther than `max_point_step`, and to where
            // Aitken's Δ² puts the minimum along a step that undoes the last one.
            let reversal = if options.aitken_reversals {
                aitken_length(&delta, &previous_step, previous_fraction)
            } else {
                1.0
            };
            let alpha =
                point_step_limit(options.max_point_step, &ne, &landmark, &delta).min(reversal);
            if alpha < 1.0 {
                let g_d: f64 = delta.iter().zip(&ne.gradient).map(|(d, g)| d * g).sum();
                let d_d: f64 = delta.iter().zip(&scaling).map(|(d, s)| d * s * d).sum();
                predicted =
                    -alpha * g_d * (1.0 - alpha / 2.0) + 0.5 * alpha * alpha * damping * d_d;
                delta.iter_mut().for_each(|d| *d *= alpha);
            }

            // Linearize at the candidate straight away: most steps are taken, and a
            // taken step then needs no second pass. The current system is kept aside
            // for a rejected one. The first step from the initial guess (the least
            // trusted point: a long row's is rejected on every seed) and the tries
            // after a rejection, while λ is still being raised, are judged by their
            // cost alone first and linearized only once taken.
            let t = Instant::now();
            let mut candidate = ne.retract(&state, &delta);
            // The landmarks' own decrease counts as predicted: the joint model
            // did not promise it, and the gain ratio must not credit it to λ.
            if let Some(pass) = inner.as_mut().map(|i| i.run(graph, &mut candidate)) {
                predicted += pass.before - pass.after;
            }
            let evaluated = if cost_first {
                ne.cost(graph, &candidate)
            } else {
                std::mem::swap(&mut ne.hessian, &mut kept.hessian);
                std::mem::swap(&mut ne.gradient, &mut kept.gradient);
                kept.cost = cost;
                ne.linearize(graph, &candidate).map(|()| ne.cost)
            };
            // A candidate the factors cannot evaluate (not finitely, or not at
            // all: a stalk stepped into a camera's centre) is a rejected step;
            // only the starting point's failures are the problem's.
            let candidate_cost = match evaluated {
                Ok(c) if c.is_finite() => c,
                Ok(_) | Err(SolverError::NonFinite { .. }) | Err(SolverError::Factor { .. }) => {
                    f64::INFINITY
                }
                Err(e) => return Err(e),
            };
            SolveReport::add(&mut report.linearize_seconds, t.elapsed());

            let actual = cost - candidate_cost;
            let taken = if options.method == Method::GaussNewton {
                candidate_cost <= cost
            } else {
                candidate_cost.is_finite() && actual > 0.0 && predicted > 0.0
            };
            let (largest_key, largest_step) = longest_block(&ne, &delta);
            report.trials.push(StepTrial {
                iteration: report.iterations,
                lambda: damping,
                cost,
                candidate_cost,
                predicted_decrease: predicted,
                gain_ratio: actual / predicted,
                step_norm: norm(&delta),
                step_cosine: cosine(&delta, &previous_step),
                step_fraction: alpha,
                largest_key,
                largest_step,
                accepted: taken,
                seconds: start.elapsed().as_secs_f64(),
            });
            if taken {
                previous_step.clone_from(&delta);
                previous_fraction = alpha;
                if options.method == Method::LevenbergMarquardt {
                    lower(
                        &mut lambda,
                        &mut nu,
                        actual / predicted,
                        options.lambda_schedule,
                    );
                }
                if cost_first {
                    let t = Instant::now();
                    ne.linearize(graph, &candidate)?;
                    SolveReport::add(&mut report.linearize_seconds, t.elapsed());
                }
                break (candidate, candidate_cost);
            }
            if !cost_first {
                std::mem::swap(&mut ne.hessian, &mut kept.hessian);
                std::mem::swap(&mut ne.gradient, &mut kept.gradient);
                ne.cost = kept.cost;
            }
            cost_first = true;
            if options.method == Method::GaussNewton {
                break 'outer Termination::CostIncreased;
            }
            // Raising λ to λ' changes the step by at most (λ' − λ)·‖(H + λD)⁻¹·D·δ‖_D:
            // in the eigenbasis of the damped system each component of δ shrinks by
            // (λ' − λ)/(μ + λ') ≤ (λ' − λ)/(μ + λ). Far below the spectrum the next
            // tries repeat the rejected step (a long first step at tiny λ takes
            // several), so λ goes past them without factorizing, one solve with the
            // factorization at hand instead. The λ sequence is the schedule's own.
            let rejected_lambda = lambda;
            for ((w, d), s) in sensitivity.iter_mut().zip(&velocity).zip(&scaling) {
                *w = s * d;
            }
            let t = Instant::now();
            linear
                .solve_in_place(&ne.pattern, &mut sensitivity)
                .map_err(|e| pivot_error(graph, &ne, e))?;
            SolveReport::add(&mut report.solve_seconds, t.elapsed());
            let rate = scaled_norm(&sensitivity, &scaling) / scaled_norm(&velocity, &scaling);
            loop {
                raise(&mut lambda, &mut nu, options.lambda_schedule);
                if lambda > options.max_lambda {
                    break 'outer Termination::NoDecrease;
                }
                if !((lambda - rejected_lambda) * rate < SAME_STEP) {
                    break;
                }
                report.skipped_trials += 1;
            }
        };
        report.iterations += 1;
        report.cost_history.push(new_cost);
        let decrease = cost - new_cost;
        state = new_values;
        let old_cost = cost;
        cost = new_cost;
        if decrease <= options.absolute_tolerance {
            break Termination::AbsoluteDecrease;
        }
        if decrease <= options.relative_tolerance * old_cost {
            break Termination::RelativeDecrease;
        }
    };
    report.termination = termination;
    report.final_cost = cost;
    report.total_seconds = start.elapsed().as_secs_f64();
    Ok(Solution {
        values: ne.values(&state),
        report,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::{Factor, FactorError, FactorKind, NoiseModel};
    use nalgebra::{DMatrix, DVector};

    /// (r, dr/dx) at x, or None where the residual cannot be evaluated.
    type ScalarModel<const M: usize> = fn(f64) -> Option<([f64; M], [f64; M])>;

    /// Residuals of one scalar x.
    #[derive(Debug)]
    struct ScalarResiduals<const M: usize> {
        keys: [Key; 1],
        model: ScalarModel<M>,
    }

    impl<const M: usize> Factor for ScalarResiduals<M> {
        fn keys(&self) -> &[Key] {
            &self.keys
        }
        fn residual_dim(&self) -> usize {
            M
        }
        fn evaluate(
            &self,
            values: &[&Value],
            residual: &mut DVector<f64>,
            jacobian: Option<&mut DMatrix<f64>>,
        ) -> Result<(), FactorError> {
            let Value::Scalar(x) = *values[0] else {
                return Err(FactorError::Missing(self.keys[0]));
            };
            let (r, d) = (self.model)(x)
                .ok_or_else(|| FactorError::Degenerate(format!("x = {x} is out of reach")))?;
            residual.copy_from_slice(&r);
            if let Some(j) = jacobian {
                j.copy_from_slice(&d);
            }
            Ok(())
        }
    }

    /// A graph of one scalar k0 = `start` under `model`.
    fn scalar_problem<const M: usize>(
        model: ScalarModel<M>,
        start: f64,
    ) -> (Key, FactorGraph, Values) {
        let key = Key::new('k', 0);
        let mut graph = FactorGraph::new();
        graph.add(
            ScalarResiduals { keys: [key], model },
            NoiseModel::isotropic(M, 1.0).unwrap(),
            None,
            FactorKind::OdometryScale,
        );
        let mut initial = Values::new();
        initial.insert_value(key, Value::Scalar(start));
        (key, graph, initial)
    }

    /// r = eˣ − e (minimum at x = 1), which cannot be evaluated past x = 2,
    /// as a stalk cannot be projected once a step puts it in a camera's centre.
    fn bounded(x: f64) -> Option<([f64; 1], [f64; 1])> {
        (x <= 2.0).then(|| ([x.exp() - 1f64.exp()], [x.exp()]))
    }

    /// From x = −0.5 the first Gauss-Newton step lands at x ≈ 2.98, where the
    /// factor fails: that try is rejected like a cost increase, λ rises, the
    /// solve goes on to x = 1, and the result file's record of the failed try
    /// (an infinite candidate cost, which JSON writes as null) reads back. From
    /// x = −3 a later step (to x ≈ 2.2), linearized as soon as it is tried, fails
    /// too, and the linearizations after it still work.
    #[test]
    fn a_candidate_the_factors_cannot_evaluate_is_a_rejected_step() {
        for start in [-0.5, -3.0] {
            rejected_and_recovered(start);
        }
    }

    fn rejected_and_recovered(start: f64) {
        let (key, graph, initial) = scalar_problem(bounded, start);
        let solution = optimize(
            &graph,
            &initial,
            &BTreeSet::new(),
            &SolverOptions::default(),
        )
        .unwrap();
        let report = &solution.report;
        assert!(report.termination.is_converged(), "{report}");
        let Some(Value::Scalar(x)) = solution.values.value(key) else {
            panic!("no estimate")
        };
        assert!((x - 1.0).abs() < 1e-6, "x = {x}");
        let failed = &report.trials[0];
        assert!(!failed.accepted && failed.candidate_cost == f64::INFINITY);
        if start < -1.0 {
            let later = report
                .trials
                .iter()
                .skip(1)
                .filter(|t| t.candidate_cost.is_infinite());
            assert!(
                later.count() > 0,
                "{}",
                crate::solvers::trial_table(&report.trials)
            );
        }
        let text = serde_json::to_string(&report.trials).unwrap();
        let back: Vec<crate::solvers::StepTrial> = serde_json::from_str(&text).unwrap();
        assert_eq!(&back, &report.trials);
    }

    /// r = (x + 1, a·x² + x − 1): a problem whose residual stays at the minimum
    /// x = 0 (Dennis & Schnabel, "Numerical Methods for Unconstrained
    /// Optimization and Nonlinear Equations", 1983, §10.2). With a = −0.5 the
    /// cost curves 1.5× as much as the Gauss-Newton model, so each step lands
    /// past the minimum by half the distance: the steps reverse and shrink by
    /// half, linear convergence. Aitken's shortening takes every reversing step
    /// to the minimum along it, and the solve needs at most half the iterations.
    #[test]
    fn aitken_shortening_ends_steps_that_overshoot_each_other() {
        let (key, graph, initial) = scalar_problem(
            |x| Some(([x + 1.0, -0.5 * x * x + x - 1.0], [1.0, 1.0 - x])),
            -0.3,
        );
        let solve = |aitken_reversals| {
            optimize(
                &graph,
                &initial,
                &BTreeSet::new(),
                &SolverOptions {
                    aitken_reversals,
                    relative_tolerance: 1e-14,
                    absolute_tolerance: 0.0,
                    ..SolverOptions::default()
                },
            )
            .unwrap()
        };
        let (plain, aitken) = (solve(false), solve(true));
        for solution in [&plain, &aitken] {
            let report = &solution.report;
            assert!(report.termination.is_converged(), "{report}");
            let Some(Value::Scalar(x)) = solution.values.value(key) else {
                panic!("no estimate")
            };
            assert!(x.abs() < 1e-6, "x = {x}");
        }
        let shortened = aitken
            .report
            .trials
            .iter()
            .filter(|t| t.step_fraction < 1.0);
        assert!(shortened.count() > 0);
        assert!(
            2 * aitken.report.iterations <= plain.report.iterations,
            "{} against {} iterations",
            aitken.report.iterations,
            plain.report.iterations
        );
    }

    /// The bound behind skipped trials, on random SPD systems with an identity and
    /// a Marquardt-like damping matrix: ‖δ(λ') − δ(λ)‖_D ≤ (λ' − λ)·‖(H + λD)⁻¹·D·δ(λ)‖_D,
    /// and tight as λ' → λ (it is the first-order change).
    #[test]
    fn a_raised_lambda_moves_the_step_no_more_than_the_bound() {
        let n = 8;
        let a = DMatrix::<f64>::from_fn(n, n, |i, j| ((i * 7 + j * 13) % 11) as f64 / 11.0 - 0.4);
        // Eigenvalues spread over six decades, as in a long row's system.
        let spread =
            DMatrix::<f64>::from_diagonal(&DVector::from_fn(n, |i, _| 10f64.powi(i as i32 - 4)));
        let q = a.clone().qr().q();
        let h = &q * spread * q.transpose();
        let g = DVector::<f64>::from_fn(n, |i, _| (i as f64 * 0.9).cos());
        for d in [DVector::from_element(n, 1.0), h.diagonal()] {
            let dm = DMatrix::from_diagonal(&d);
            let step = |lambda: f64| -(&h + &dm * lambda).cholesky().unwrap().solve(&g);
            let norm = |x: &DVector<f64>| scaled_norm(x.as_slice(), d.as_slice());
            for lambda in [1e-9, 1e-5, 1e-2] {
                let delta = step(lambda);
                let w = (&h + &dm * lambda)
                    .cholesky()
                    .unwrap()
                    .solve(&(&dm * &delta));
                let rate = norm(&w);
                // Close to λ the two solves nearly cancel: compare to 1 %.
                let near = norm(&(step(lambda * 1.001) - &delta)) / (0.001 * lambda * rate);
                assert!(
                    (near - 1.0).abs() < 1e-2,
                    "not the first-order change: {near}"
                );
                for raised in [lambda * 2.0, lambda * 1e3, lambda * 1e6] {
                    let change = norm(&(step(raised) - &delta));
                    let bound = (raised - lambda) * rate;
                    assert!(change <= bound * (1.0 + 1e-9), "{change} > {bound}");
                }
            }
        }
    }
}
