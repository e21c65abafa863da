//! What a solve did: how it ended and why, costs, iterations and time per phase
//! (Ceres' Summary).

use std::fmt;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::{LinearSolverKind, Method};

/// Why the solver stopped.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// (F_old − F_new)/F_old fell to the relative tolerance.
    RelativeDecrease,
    /// F_old − F_new fell to the absolute tolerance.
    AbsoluteDecrease,
    /// The gradient vanished.
    GradientNorm,
    /// The cost is zero.
    ZeroCost,
    MaxIterations,
    /// LM: no damping up to `max_lambda` gave a decrease; the estimate is a
    /// minimum to the precision the cost can be evaluated at, or the problem is
    /// degenerate there.
    NoDecrease,
    /// GN: the step raised the cost; the previous estimate is kept.
    CostIncreased,
    /// The linear system could not be factorized at this variable.
    NumericalFailure {
        key: String,
        detail: String,
    },
}

impl Termination {
    pub fn is_converged(&self) -> bool {
        matches!(
            self,
            Termination::RelativeDecrease
                | Termination::AbsoluteDecrease
                | Termination::GradientNorm
                | Termination::ZeroCost
                | Termination::NoDecrease
        )
    }
}

impl fmt::Display for Termination {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Termination::RelativeDecrease => {
                f.write_str("converged: relative cost decrease below tolerance")
            }
            Termination::AbsoluteDecrease => {
                f.write_str("converged: absolute cost decrease below tolerance")
            }
            Termination::GradientNorm => f.write_str("converged: gradient norm below tolerance"),
            Termination::ZeroCost => f.write_str("converged: zero cost"),
            Termination::MaxIterations => f.write_str("stopped: maximum iterations reached"),
            Termination::NoDecrease => {
                f.write_str("converged: no damping gives a further decrease")
            }
            Termination::CostIncreased => {
                f.write_str("stopped: Gauss-Newton step raised the cost (previous estimate kept)")
            }
            Termination::NumericalFailure { key, detail } => write!(f, "failed: {detail} at {key}"),
        }
    }
}

/// One tried step: what the model promised, what the cost did, and where the step
/// went (Ceres' per-iteration summary, plus the variable that moved most, which is
/// where a slow solve's trouble usually is).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepTrial {
    /// The outer iteration the try belongs to (a rejected try repeats it).
    pub iteration: usize,
    /// LM's λ for this try (0 for Gauss-Newton).
    pub lambda: f64,
    /// Cost at the current estimate and at the candidate (infinite if it could
    /// not be evaluated).
    pub cost: f64,
    /// JSON has no infinity: written as null, read back as +∞.
    #[serde(
        serialize_with = "finite_or_null",
        deserialize_with = "null_as_infinity"
    )]
    pub candidate_cost: f64,
    /// Decrease the linear model predicts, and the gain ratio actual / predicted
    /// (−∞, written as null, for a candidate that could not be evaluated).
    pub predicted_decrease: f64,
    #[serde(
        serialize_with = "finite_or_null",
        deserialize_with = "null_as_minus_infinity"
    )]
    pub gain_ratio: f64,
    /// ‖δ‖ over all unknowns, and the cosine between δ and the last accepted step
    /// (0 before the first): near −1, consecutive steps undo each other.
    pub step_norm: f64,
    pub step_cosine: f64,
    /// The fraction of the solved step that was tried: below 1 when it was
    /// shortened (a point moving too far, or an Aitken reversal).
    #[serde(default = "whole_step")]
    pub step_fraction: f64,
    /// The variable with the longest step block, and that length.
    pub largest_key: String,
    pub largest_step: f64,
    pub accepted: bool,
    /// Since the solve started (s).
    pub seconds: f64,
}

fn whole_step() -> f64 {
    1.0
}

fn finite_or_null<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        s.serialize_f64(*v)
    } else {
        s.serialize_none()
    }
}

fn null_as_infinity<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

fn null_as_minus_infinity<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NEG_INFINITY))
}

/// Tried steps as a table, one line per try (for `--trace`).
pub fn trial_table(trials: &[StepTrial]) -> String {
    let mut out = format!(
        "{:>4} {:>10} {:>15} {:>16} {:>15} {:>7} {:>7} {:>6} {:>9}  {:<10} {:>9} {:>6}\n",
        "iter",
        "lambda",
        "cost",
        "cost change",
        "predicted",
        "gain",
        "|step|",
        "taken",
        "cos prev",
        "largest",
        "its step",
        "time s"
    );
    for t in trials {
        let line = format!(
            "{:>4} {:>10.2e} {:>15.6e} {:>16.6e} {:>15.6e} {:>7.3} {:>7.2e} {:>6.3} {:>9.3}  {:<10} {:>9.2e} {:>6.3} {}\n",
            t.iteration,
            t.lambda,
            t.cost,
            t.cost - t.candidate_cost,
            t.predicted_decrease,
            t.gain_ratio,
            t.step_norm,
            t.step_fraction,
            t.step_cosine,
            t.largest_key,
            t.largest_step,
            t.seconds,
            if t.accepted { "" } else { "rejected" }
        );
        out += line.trim_end();
        out.push('\n');
    }
    out
}

/// The record of one solve.
#[derive(Clone, Debug, Serialize)]
pub struct SolveReport {
    pub method: String,
    pub termination: Termination,
    pub initial_cost: f64,
    pub final_cost: f64,
    /// Accepted steps (outer iterations).
    pub iterations: usize,
    /// Linear solves tried, accepted or not.
    pub linear_solves: usize,
    /// LM: λ values passed over after a rejection because their step would have
    /// repeated the rejected one (within 1 %).
    pub skipped_trials: usize,
    /// Cost after each accepted step, starting with the initial cost.
    pub cost_history: Vec<f64>,
    /// Every tried step, accepted or not, in order.
    pub trials: Vec<StepTrial>,
    pub variables: usize,
    pub unknowns: usize,
    pub factors: usize,
    pub threads: usize,
    /// "cholesky" or "schur".
    pub linear_solver: String,
    /// Schur: landmark blocks eliminated and the unknowns left (0 with Cholesky).
    pub landmarks_eliminated: usize,
    pub reduced_unknowns: usize,
    pub linearize_seconds: f64,
    /// Ordering and symbolic factorization (once per solve).
    pub symbolic_seconds: f64,
    /// Numeric factorizations.
    pub factorize_seconds: f64,
    pub solve_seconds: f64,
    pub total_seconds: f64,
}

impl SolveReport {
    pub(crate) fn new(method: Method, linear_solver: LinearSolverKind, threads: usize) -> Self {
        SolveReport {
            method: method.name().into(),
            termination: Termination::MaxIterations,
            initial_cost: f64::NAN,
            final_cost: f64::NAN,
            iterations: 0,
            linear_solves: 0,
            skipped_trials: 0,
            cost_history: Vec::new(),
            trials: Vec::new(),
            variables: 0,
            unknowns: 0,
            factors: 0,
            threads,
            linear_solver: linear_solver.name().into(),
            landmarks_eliminated: 0,
            reduced_unknowns: 0,
            linearize_seconds: 0.0,
            symbolic_seconds: 0.0,
            factorize_seconds: 0.0,
            solve_seconds: 0.0,
            total_seconds: 0.0,
        }
    }

    /// True when a script may use the estimate: the solve converged, or ran out of
    /// iterations while still lowering a finite cost.
    pub fn is_usable(&self) -> bool {
        self.final_cost.is_finite()
            && (self.termination.is_converged() || self.termination == Termination::MaxIterations)
            && self.final_cost <= self.initial_cost
    }

    pub(crate) fn add(slot: &mut f64, d: Duration) {
        *slot += d.as_secs_f64();
    }
}

impl fmt::Display for SolveReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{} — {}", self.method, self.termination)?;
        writeln!(
            f,
            "cost {:.9e} -> {:.9e} in {} iterations ({} linear solves, {} repeated trials skipped)",
            self.initial_cost,
            self.final_cost,
            self.iterations,
            self.linear_solves,
            self.skipped_trials
        )?;
        writeln!(
            f,
            "{} variables, {} unknowns, {} factors, {} threads",
            self.variables, self.unknowns, self.factors, self.threads
        )?;
        if self.linear_solver == LinearSolverKind::Schur.name() {
            writeln!(
                f,
                "schur: {} landmarks eliminated, {} unknowns in the reduced system",
                self.landmarks_eliminated, self.reduced_unknowns
            )?;
        }
        write!(
            f,
            "time {:.3} s: linearize {:.3}, symbolic {:.3}, factorize {:.3}, solve {:.3}",
            self.total_seconds,
            self.linearize_seconds,
            self.symbolic_seconds,
            self.factorize_seconds,
            self.solve_seconds
        )
    }
}
