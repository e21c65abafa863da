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
//!
//! [`optimize`] reads as Ceres' `TrustRegionMinimizer` and GTSAM's `tryLambda`:
//! each iteration ([`Minimizer::iterate`]) tries steps ([`Minimizer::try_step`]:
//! factorize, solve, shorten, evaluate, record) until one is accepted
//! ([`Minimizer::accept`]) or λ runs out; a rejected step ([`Minimizer::reject`])
//! restores the system and raises λ past the values whose step would repeat it
//! ([`Minimizer::raise_past_repeats`]).

use std::collections::BTreeSet;
use std::time::Instant;

use super::carried;
use super::diagnostics;
use super::inner_iterations::InnerIterations;
use super::linear::{CholeskyError, LinearSolver};
use super::normal_equations::NormalEquations;
use super::options::{Damping, LambdaSchedule};
use super::report::{SolveReport, StepTrial, Termination};
use super::step_shortening::{
    aitken_length, cosine, longest_block, norm, point_step_limit, scaled_norm,
};
use super::{LinearSolverKind, Method, SolverError, SolverOptions};
use crate::graph::{FactorGraph, Key, Value, Values};

/// The estimate and how it was reached.
#[derive(Clone, Debug)]
pub struct Solution {
    pub values: Values,
    pub report: SolveReport,
}

/// Bounds on Marquardt's diagonal scaling (Ceres' min/max_lm_diagonal).
const MIN_DIAGONAL: f64 = 1e-6;
const MAX_DIAGONAL: f64 = 1e32;

/// A raised λ whose step provably differs from a rejected one by less than this
/// fraction (in the damping metric) is passed over without a factorization.
const SAME_STEP: f64 = 1e-2;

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

/// The λ policy: λ and Nielsen's ν, moved by the schedule.
struct Lambda {
    value: f64,
    nu: f64,
    schedule: LambdaSchedule,
}

impl Lambda {
    fn new(initial: f64, schedule: LambdaSchedule) -> Self {
        Lambda {
            value: initial,
            nu: 2.0,
            schedule,
        }
    }

    /// After an accepted step with gain ratio `rho`.
    fn lower(&mut self, rho: f64) {
        match self.schedule {
            LambdaSchedule::Nielsen => {
                self.value *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                self.nu = 2.0;
            }
            LambdaSchedule::Fixed(factor) => self.value /= factor,
        }
    }

    /// After a rejected step (or a failed factorization).
    fn raise(&mut self) {
        match self.schedule {
            LambdaSchedule::Nielsen => {
                self.value *= self.nu;
                self.nu *= 2.0;
            }
            LambdaSchedule::Fixed(factor) => self.value *= factor,
        }
    }
}

/// The system at the current estimate, set aside while a candidate is tried.
struct Kept {
    hessian: Vec<f64>,
    gradient: Vec<f64>,
    cost: f64,
}

/// How an iteration ended.
enum Iteration {
    /// A step was taken: the new estimate and its cost.
    Accepted(Vec<Value>, f64),
    /// No step can be taken.
    Stopped(Termination),
}

/// What one tried step came to.
enum Trial {
    /// Taken: the new estimate and its cost.
    Accepted(Vec<Value>, f64),
    Rejected,
    /// The damped system could not be factorized.
    NotFactorized(CholeskyError),
}

/// The solve in progress: the linearized system at the current estimate, the
/// linear solver, λ, and the scratch vectors of a step.
struct Minimizer<'a> {
    graph: &'a FactorGraph,
    options: &'a SolverOptions,
    start: Instant,
    report: SolveReport,
    ne: NormalEquations,
    state: Vec<Value>,
    /// Which blocks are point landmarks (the step cap and Schur act on them).
    landmark: Vec<bool>,
    linear: LinearSolver,
    inner: Option<InnerIterations>,
    cost: f64,
    lambda: Lambda,
    /// λ·D, added to the diagonal as the system is factorized.
    damping_shift: Vec<f64>,
    /// D of the damped system.
    scaling: Vec<f64>,
    delta: Vec<f64>,
    /// The last solved step before any shortening, and scratch for its sensitivity.
    velocity: Vec<f64>,
    sensitivity: Vec<f64>,
    /// The last accepted step, for the trials' cosines.
    previous_step: Vec<f64>,
    /// The fraction of its solved step that the last accepted step was.
    previous_fraction: f64,
    kept: Kept,
}

/// Minimises the graph's cost from `initial`, holding the keys in `fixed` constant.
pub fn optimize(
    graph: &FactorGraph,
    initial: &Values,
    fixed: &BTreeSet<Key>,
    options: &SolverOptions,
) -> Result<Solution, SolverError> {
    let mut minimizer = Minimizer::new(graph, initial, fixed, options)?;
    let termination = minimizer.run()?;
    let mut report = minimizer.report;
    report.termination = termination;
    report.final_cost = minimizer.cost;
    report.total_seconds = minimizer.start.elapsed().as_secs_f64();
    Ok(Solution {
        values: minimizer.ne.values(&minimizer.state),
        report,
    })
}

impl<'a> Minimizer<'a> {
    /// Checks the problem, linearizes at `initial` and analyses the pattern.
    fn new(
        graph: &'a FactorGraph,
        initial: &Values,
        fixed: &BTreeSet<Key>,
        options: &'a SolverOptions,
    ) -> Result<Self, SolverError> {
        let start = Instant::now();
        options.validate().map_err(SolverError::Options)?;
        diagnostics::check_structure(graph, initial, fixed)?;
        let mut report = SolveReport::new(options.method, options.linear_solver, options.threads);
        report.factors = graph.len();

        let t = Instant::now();
        let schur = options.linear_solver == LinearSolverKind::Schur;
        let (mut ne, state) = NormalEquations::new(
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
        let linear = LinearSolver::new(options.linear_solver, &ne.pattern, &landmark)
            .map_err(|e| pivot_error(graph, &ne, e))?;
        if let LinearSolver::Schur(schur) = &linear {
            report.landmarks_eliminated = schur.landmark_count();
            report.reduced_unknowns = schur.reduced_size();
        }
        SolveReport::add(&mut report.symbolic_seconds, t.elapsed());

        let inner = (options.inner_iterations && options.method == Method::LevenbergMarquardt)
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

        let cost = ne.cost;
        report.initial_cost = cost;
        report.cost_history.push(cost);
        let n = ne.pattern.size();
        let kept = Kept {
            hessian: vec![0.0; ne.hessian.len()],
            gradient: vec![0.0; n],
            cost,
        };
        Ok(Minimizer {
            graph,
            options,
            start,
            report,
            ne,
            state,
            landmark,
            linear,
            inner,
            cost,
            lambda: Lambda::new(options.initial_lambda, options.lambda_schedule),
            damping_shift: vec![0.0; n],
            scaling: vec![0.0; n],
            delta: vec![0.0; n],
            velocity: vec![0.0; n],
            sensitivity: vec![0.0; n],
            previous_step: Vec::new(),
            previous_fraction: 1.0,
            kept,
        })
    }

    fn is_lm(&self) -> bool {
        self.options.method == Method::LevenbergMarquardt
    }

    /// Iterates until a stopping rule holds.
    fn run(&mut self) -> Result<Termination, SolverError> {
        loop {
            if let Some(done) = self.converged() {
                return Ok(done);
            }
            self.update_scaling();
            let (new_values, new_cost) = match self.iterate()? {
                Iteration::Accepted(values, cost) => (values, cost),
                Iteration::Stopped(done) => return Ok(done),
            };
            self.report.iterations += 1;
            self.report.cost_history.push(new_cost);
            let decrease = self.cost - new_cost;
            self.state = new_values;
            let old_cost = self.cost;
            self.cost = new_cost;
            if decrease <= self.options.absolute_tolerance {
                return Ok(Termination::AbsoluteDecrease);
            }
            if decrease <= self.options.relative_tolerance * old_cost {
                return Ok(Termination::RelativeDecrease);
            }
        }
    }

    /// The stopping rules checked before each iteration.
    fn converged(&self) -> Option<Termination> {
        if self.cost == 0.0 {
            return Some(Termination::ZeroCost);
        }
        let largest_gradient = self.ne.gradient.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        if largest_gradient <= self.options.gradient_tolerance {
            return Some(Termination::GradientNorm);
        }
        if self.report.iterations >= self.options.max_iterations {
            return Some(Termination::MaxIterations);
        }
        None
    }

    /// D of this iteration's damped systems.
    fn update_scaling(&mut self) {
        let ne = &self.ne;
        for (k, s) in self.scaling.iter_mut().enumerate() {
            *s = match self.options.damping {
                Damping::Levenberg => 1.0,
                Damping::Marquardt => {
                    ne.hessian[ne.pattern.diagonal_index(k)].clamp(MIN_DIAGONAL, MAX_DIAGONAL)
                }
            };
        }
    }

    /// One iteration: raise λ until a step lowers the cost (GN: one try).
    fn iterate(&mut self) -> Result<Iteration, SolverError> {
        // The first step from the initial guess (the least trusted point: a long
        // row's is rejected on every seed) and the tries after a rejection, while
        // λ is still being raised, are judged by their cost alone first and
        // linearized only once taken.
        let mut cost_first = self.report.iterations == 0;
        loop {
            match self.try_step(cost_first)? {
                Trial::Accepted(values, cost) => return Ok(Iteration::Accepted(values, cost)),
                Trial::NotFactorized(e) => {
                    if let Some(done) = self.after_failed_factorization(e)? {
                        return Ok(Iteration::Stopped(done));
                    }
                }
                Trial::Rejected => {
                    self.reject(cost_first);
                    cost_first = true;
                    if !self.is_lm() {
                        return Ok(Iteration::Stopped(Termination::CostIncreased));
                    }
                    if let Some(done) = self.raise_past_repeats()? {
                        return Ok(Iteration::Stopped(done));
                    }
                }
            }
        }
    }

    /// Factorizes the damped system, solves for the step, shortens it, evaluates
    /// the candidate and records the trial.
    fn try_step(&mut self, cost_first: bool) -> Result<Trial, SolverError> {
        let t = Instant::now();
        let shift = if self.is_lm() {
            for (d, s) in self.damping_shift.iter_mut().zip(&self.scaling) {
                *d = self.lambda.value * s;
            }
            Some(&self.damping_shift[..])
        } else {
            None
        };
        let factorized = self
            .linear
            .factorize(&self.ne.pattern, &self.ne.hessian, shift);
        SolveReport::add(&mut self.report.factorize_seconds, t.elapsed());
        self.report.linear_solves += 1;
        if let Err(e) = factorized {
            return Ok(Trial::NotFactorized(e));
        }
        self.solve_step()?;
        let damping = if self.is_lm() { self.lambda.value } else { 0.0 };
        let (alpha, mut predicted) = self.shorten_step(damping);

        let t = Instant::now();
        let mut candidate = self.ne.retract(&self.state, &self.delta);
        // The landmarks' own decrease counts as predicted: the joint model
        // did not promise it, and the gain ratio must not credit it to λ.
        if let Some(pass) = self
            .inner
            .as_mut()
            .map(|i| i.run(self.graph, &mut candidate))
        {
            predicted += pass.before - pass.after;
        }
        let candidate_cost = self.evaluate(&candidate, cost_first)?;
        SolveReport::add(&mut self.report.linearize_seconds, t.elapsed());

        let actual = self.cost - candidate_cost;
        let taken = if self.is_lm() {
            candidate_cost.is_finite() && actual > 0.0 && predicted > 0.0
        } else {
            candidate_cost <= self.cost
        };
        self.record_trial(damping, candidate_cost, predicted, alpha, taken);
        if !taken {
            return Ok(Trial::Rejected);
        }
        self.accept(alpha, actual / predicted, &candidate, cost_first)?;
        Ok(Trial::Accepted(candidate, candidate_cost))
    }

    /// δ = −(H + λD)⁻¹g with the factorization at hand.
    fn solve_step(&mut self) -> Result<(), SolverError> {
        let t = Instant::now();
        for (d, g) in self.delta.iter_mut().zip(&self.ne.gradient) {
            *d = -g;
        }
        self.linear
            .solve_in_place(&self.ne.pattern, &mut self.delta)
            .map_err(|e| pivot_error(self.graph, &self.ne, e))?;
        self.velocity.copy_from_slice(&self.delta);
        SolveReport::add(&mut self.report.solve_seconds, t.elapsed());
        Ok(())
    }

    /// Shortens δ to αδ and returns α with the linear model's predicted decrease,
    /// ½·δᵀ(λ·D·δ − g) (LM) or −½·gᵀδ (GN) for the whole step.
    fn shorten_step(&mut self, damping: f64) -> (f64, f64) {
        let (delta, gradient, scaling) = (&mut self.delta, &self.ne.gradient, &self.scaling);
        let mut predicted: f64 = 0.5
            * delta
                .iter()
                .zip(gradient)
                .zip(scaling)
                .map(|((d, g), s)| d * (damping * s * d - g))
                .sum::<f64>();
        // The step may be shortened to αδ, and the model's decrease with it,
        // m(0) − m(αδ) = −α·gᵀδ·(1 − α/2) + ½α²·λ·δᵀDδ (H·δ = −g − λ·D·δ):
        // so that no point moves farther than `max_point_step`, and to where
        // Aitken's Δ² puts the minimum along a step that undoes the last one.
        let reversal = if self.options.aitken_reversals {
            aitken_length(delta, &self.previous_step, self.previous_fraction)
        } else {
            1.0
        };
        let alpha = point_step_limit(self.options.max_point_step, &self.ne, &self.landmark, delta)
            .min(reversal);
        if alpha < 1.0 {
            let g_d: f64 = delta.iter().zip(gradient).map(|(d, g)| d * g).sum();
            let d_d: f64 = delta.iter().zip(scaling).map(|(d, s)| d * s * d).sum();
            predicted = -alpha * g_d * (1.0 - alpha / 2.0) + 0.5 * alpha * alpha * damping * d_d;
            delta.iter_mut().for_each(|d| *d *= alpha);
        }
        (alpha, predicted)
    }

    /// The candidate's cost. Unless `cost_first`, the system is linearized at the
    /// candidate straight away (most steps are taken, and a taken step then needs
    /// no second pass), with the current one kept aside for a rejection. A
    /// candidate the factors cannot evaluate (not finitely, or not at all: a
    /// stalk stepped into a camera's centre) costs ∞, a rejected step; only the
    /// starting point's failures are the problem's.
    fn evaluate(&mut self, candidate: &[Value], cost_first: bool) -> Result<f64, SolverError> {
        let evaluated = if cost_first {
            self.ne.cost(self.graph, candidate)
        } else {
            std::mem::swap(&mut self.ne.hessian, &mut self.kept.hessian);
            std::mem::swap(&mut self.ne.gradient, &mut self.kept.gradient);
            self.kept.cost = self.cost;
            self.ne
                .linearize(self.graph, candidate)
                .map(|()| self.ne.cost)
        };
        match evaluated {
            Ok(c) if c.is_finite() => Ok(c),
            Ok(_) | Err(SolverError::NonFinite { .. }) | Err(SolverError::Factor { .. }) => {
                Ok(f64::INFINITY)
            }
            Err(e) => Err(e),
        }
    }

    /// The trial's record in the report (`--trace`).
    fn record_trial(
        &mut self,
        damping: f64,
        candidate_cost: f64,
        predicted: f64,
        alpha: f64,
        accepted: bool,
    ) {
        let (largest_key, largest_step) = longest_block(&self.ne, &self.delta);
        self.report.trials.push(StepTrial {
            iteration: self.report.iterations,
            lambda: damping,
            cost: self.cost,
            candidate_cost,
            predicted_decrease: predicted,
            gain_ratio: (self.cost - candidate_cost) / predicted,
            step_norm: norm(&self.delta),
            step_cosine: cosine(&self.delta, &self.previous_step),
            step_fraction: alpha,
            largest_key,
            largest_step,
            accepted,
            seconds: self.start.elapsed().as_secs_f64(),
        });
    }

    /// A taken step: λ lowered by its gain ratio `rho`, and the system
    /// linearized at the candidate if `evaluate` did not already.
    fn accept(
        &mut self,
        alpha: f64,
        rho: f64,
        candidate: &[Value],
        cost_first: bool,
    ) -> Result<(), SolverError> {
        self.previous_step.clone_from(&self.delta);
        self.previous_fraction = alpha;
        if self.is_lm() {
            self.lambda.lower(rho);
        }
        if cost_first {
            let t = Instant::now();
            self.ne.linearize(self.graph, candidate)?;
            SolveReport::add(&mut self.report.linearize_seconds, t.elapsed());
        }
        Ok(())
    }

    /// A rejected step: the current system back in place of the candidate's.
    fn reject(&mut self, cost_first: bool) {
        if !cost_first {
            std::mem::swap(&mut self.ne.hessian, &mut self.kept.hessian);
            std::mem::swap(&mut self.ne.gradient, &mut self.kept.gradient);
            self.ne.cost = self.kept.cost;
        }
    }

    /// A system that would not factorize: GN fails, LM raises λ, naming the
    /// pivot when not even heavy damping makes the system definite.
    fn after_failed_factorization(
        &mut self,
        e: CholeskyError,
    ) -> Result<Option<Termination>, SolverError> {
        if !self.is_lm() {
            return Err(pivot_error(self.graph, &self.ne, e));
        }
        self.lambda.raise();
        if !(self.lambda.value > self.options.max_lambda) {
            return Ok(None);
        }
        let SolverError::NotPositiveDefinite {
            key,
            component,
            kinds,
        } = pivot_error(self.graph, &self.ne, e)
        else {
            return Ok(Some(Termination::NoDecrease));
        };
        let lambda = self.lambda.value;
        Ok(Some(Termination::NumericalFailure {
            key: key.to_string(),
            detail: format!("not positive definite even with λ = {lambda:e} (component {component}; factors: {kinds})"),
        }))
    }

    /// Raises λ after a rejection, past the values whose step would repeat it.
    ///
    /// Raising λ to λ' changes the step by at most (λ' − λ)·‖(H + λD)⁻¹·D·δ‖_D:
    /// in the eigenbasis of the damped system each component of δ shrinks by
    /// (λ' − λ)/(μ + λ') ≤ (λ' − λ)/(μ + λ). Far below the spectrum the next
    /// tries repeat the rejected step (a long first step at tiny λ takes
    /// several), so λ goes past them without factorizing, one solve with the
    /// factorization at hand instead. The λ sequence is the schedule's own.
    fn raise_past_repeats(&mut self) -> Result<Option<Termination>, SolverError> {
        let rejected_lambda = self.lambda.value;
        for ((w, d), s) in self
            .sensitivity
            .iter_mut()
            .zip(&self.velocity)
            .zip(&self.scaling)
        {
            *w = s * d;
        }
        let t = Instant::now();
        self.linear
            .solve_in_place(&self.ne.pattern, &mut self.sensitivity)
            .map_err(|e| pivot_error(self.graph, &self.ne, e))?;
        SolveReport::add(&mut self.report.solve_seconds, t.elapsed());
        let rate = scaled_norm(&self.sensitivity, &self.scaling)
            / scaled_norm(&self.velocity, &self.scaling);
        loop {
            self.lambda.raise();
            if self.lambda.value > self.options.max_lambda {
                return Ok(Some(Termination::NoDecrease));
            }
            if !((self.lambda.value - rejected_lambda) * rate < SAME_STEP) {
                return Ok(None);
            }
            self.report.skipped_trials += 1;
        }
    }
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
