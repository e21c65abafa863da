//! Solver settings.

use std::fmt;

pub use super::linear::LinearSolverKind;

/// The nonlinear least-squares method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    GaussNewton,
    LevenbergMarquardt,
}

impl Method {
    pub fn name(&self) -> &'static str {
        match self {
            Method::GaussNewton => "gn",
            Method::LevenbergMarquardt => "lm",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The matrix D of LM's damped system (JᵀJ + λ·D)·δ = −Jᵀr.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Damping {
    /// D = I (Levenberg; GTSAM's default).
    Levenberg,
    /// D = diag(JᵀJ), clamped to [1e-6, 1e32] (Marquardt; Ceres' default): invariant
    /// to the scale of each unknown.
    Marquardt,
}

/// How LM moves λ after each trial step.
///
/// Measured on the 16 pose graphs of ../shared/data/posegraph from their file
/// guesses (`scripts/check_posegraphs.py`): Nielsen's rule from λ₀ = 1e-9 reaches
/// GTSAM's cost or lower on all 16 and needs fewer iterations where it matters
/// (ais2klinik 11 against 77, parking-garage 4 against 7, sphere_bignoise_vertex3
/// 3.62e6 against 3.76e6 after 100); the fixed factor with λ₀ = 1e-5 retraces
/// GTSAM's own path and is kept for comparisons with it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LambdaSchedule {
    /// Nielsen's rule: λ·max(1/3, 1 − (2ϱ − 1)³) on success, λ·ν, ν ← 2ν on failure.
    Nielsen,
    /// λ/f on success, λ·f on failure (GTSAM's default with f = 10).
    Fixed(f64),
}

/// Settings of [`super::optimize`]. The stopping defaults equal the GTSAM runner's
/// (../shared/bench/gtsam_g2o.py): relative and absolute decrease 1e-6, 100 iterations.
///
/// ```
/// use rowslam::solvers::{LambdaSchedule, Method, SolverOptions};
///
/// let gtsam_like = SolverOptions { lambda_schedule: LambdaSchedule::Fixed(10.0), initial_lambda: 1e-5, ..Default::default() };
/// assert!(gtsam_like.validate().is_ok());
/// let bad = SolverOptions { method: Method::GaussNewton, threads: 0, ..Default::default() };
/// assert!(bad.validate().unwrap_err().contains("threads"));
/// ```
#[derive(Clone, Debug)]
pub struct SolverOptions {
    pub method: Method,
    /// Most accepted steps (outer iterations).
    pub max_iterations: usize,
    /// Stop when (F_old − F_new)/F_old ≤ this after a step.
    pub relative_tolerance: f64,
    /// Stop when F_old − F_new ≤ this after a step.
    pub absolute_tolerance: f64,
    /// Stop when the largest gradient component ‖Jᵀr‖∞ ≤ this.
    pub gradient_tolerance: f64,
    /// LM: the damping matrix.
    pub damping: Damping,
    /// LM: how λ changes between steps.
    pub lambda_schedule: LambdaSchedule,
    /// LM: initial λ (absolute with Levenberg damping, relative with Marquardt's).
    pub initial_lambda: f64,
    /// LM: give up when the damping grows past this.
    pub max_lambda: f64,
    /// Worker threads for linearization and factorization (1 = none).
    pub threads: usize,
    /// Plain sparse Cholesky, or landmarks eliminated first.
    pub linear_solver: LinearSolverKind,
    /// LM: shorten a step so that no Point3 variable moves farther than this (m).
    pub max_point_step: Option<f64>,
    /// LM: retract every Point3 that shares a factor with an SE3 pose carried by
    /// that pose's step ([`super::carried`]); first-order the same as s + δs.
    pub carry_points: bool,
    /// LM: after each step, re-minimize every landmark alone
    /// ([`super::inner_iterations`], Ceres' inner iterations).
    pub inner_iterations: bool,
    /// LM: a step that undoes the last one (cosine < −0.9) is shortened to where
    /// Aitken's Δ² extrapolation puts the minimum along it.
    pub aitken_reversals: bool,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            method: Method::LevenbergMarquardt,
            max_iterations: 100,
            relative_tolerance: 1e-6,
            absolute_tolerance: 1e-6,
            gradient_tolerance: 1e-12,
            damping: Damping::Levenberg,
            lambda_schedule: LambdaSchedule::Nielsen,
            initial_lambda: 1e-9,
            max_lambda: 1e12,
            threads: 1,
            linear_solver: LinearSolverKind::Cholesky,
            max_point_step: None,
            carry_points: false,
            inner_iterations: false,
            aitken_reversals: false,
        }
    }
}

impl SolverOptions {
    /// Rejects settings that cannot work, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        let checks = [
            ("relative_tolerance", self.relative_tolerance),
            ("absolute_tolerance", self.absolute_tolerance),
            ("gradient_tolerance", self.gradient_tolerance),
        ];
        for (name, v) in checks {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name} must be finite and ≥ 0, got {v}"));
            }
        }
        if !(self.initial_lambda.is_finite() && self.initial_lambda > 0.0) {
            return Err(format!(
                "initial_lambda must be > 0, got {}",
                self.initial_lambda
            ));
        }
        if !(self.max_lambda > self.initial_lambda) {
            return Err("max_lambda must exceed initial_lambda".into());
        }
        if let LambdaSchedule::Fixed(f) = self.lambda_schedule {
            if !(f.is_finite() && f > 1.0) {
                return Err(format!("the fixed λ factor must be > 1, got {f}"));
            }
        }
        if let Some(m) = self.max_point_step {
            if !(m.is_finite() && m > 0.0) {
                return Err(format!("max_point_step must be finite and > 0, got {m}"));
            }
        }
        if self.threads == 0 {
            return Err("threads must be ≥ 1".into());
        }
        Ok(())
    }
}
