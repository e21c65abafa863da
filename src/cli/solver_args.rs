//! The solver flags shared by `g2o solve` and `bal solve`.

use clap::{Args, ValueEnum};

use crate::solvers::{Damping, LambdaSchedule, LinearSolverKind, Method, SolverOptions};

#[derive(Clone, Copy, ValueEnum)]
pub enum MethodArg {
    Lm,
    Gn,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum DampingArg {
    /// λ·I (GTSAM's default).
    Levenberg,
    /// λ·diag(JᵀJ) (Ceres' default).
    Marquardt,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ScheduleArg {
    /// ÷10 on success, ×10 on failure (GTSAM's default).
    Fixed,
    /// Nielsen's gain-ratio rule.
    Nielsen,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum LinearArg {
    /// Sparse Cholesky of the whole system.
    Cholesky,
    /// Eliminate point landmarks first (Schur complement).
    Schur,
}

#[derive(Args, Clone)]
pub struct SolverArgs {
    #[arg(long, value_enum, default_value = "lm")]
    pub method: MethodArg,
    #[arg(long, default_value_t = 100)]
    pub max_iters: usize,
    /// LM damping matrix [default: levenberg for g2o, marquardt for bal].
    #[arg(long, value_enum)]
    pub damping: Option<DampingArg>,
    /// LM λ update.
    #[arg(long, value_enum, default_value = "nielsen")]
    pub lambda_schedule: ScheduleArg,
    /// LM initial λ [default: 1e-9 with levenberg, 1e-4 with marquardt].
    #[arg(long)]
    pub initial_lambda: Option<f64>,
    /// Stop when a step lowers the cost by less than this fraction.
    #[arg(long, default_value_t = 1e-6)]
    pub relative_tolerance: f64,
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// After each LM step, re-minimize every point alone with the rest held
    /// (Ceres' inner iterations).
    #[arg(long)]
    pub inner_iterations: bool,
    /// Shorten an LM step that undoes the last one to where Aitken's Δ²
    /// extrapolation puts the minimum along it.
    #[arg(long)]
    pub aitken_reversals: bool,
    /// Print every tried step to stderr (λ, cost change against the model's
    /// prediction, gain ratio, step length and direction, the variable that moved
    /// most).
    #[arg(long)]
    pub trace: bool,
}

impl SolverArgs {
    /// The options, with `default_damping` where none was given.
    pub fn options(&self, linear: LinearArg, default_damping: DampingArg) -> SolverOptions {
        let damping = self.damping.unwrap_or(default_damping);
        SolverOptions {
            method: match self.method {
                MethodArg::Lm => Method::LevenbergMarquardt,
                MethodArg::Gn => Method::GaussNewton,
            },
            max_iterations: self.max_iters,
            damping: match damping {
                DampingArg::Levenberg => Damping::Levenberg,
                DampingArg::Marquardt => Damping::Marquardt,
            },
            lambda_schedule: match self.lambda_schedule {
                ScheduleArg::Fixed => LambdaSchedule::Fixed(10.0),
                ScheduleArg::Nielsen => LambdaSchedule::Nielsen,
            },
            // Marquardt's λ is relative to diag(JᵀJ): Ceres' first trust region
            // (radius 1e4) is λ = 1e-4.
            initial_lambda: self.initial_lambda.unwrap_or(match damping {
                DampingArg::Levenberg => 1e-9,
                DampingArg::Marquardt => 1e-4,
            }),
            relative_tolerance: self.relative_tolerance,
            threads: self.threads,
            inner_iterations: self.inner_iterations,
            aitken_reversals: self.aitken_reversals,
            linear_solver: match linear {
                LinearArg::Cholesky => LinearSolverKind::Cholesky,
                LinearArg::Schur => LinearSolverKind::Schur,
            },
            ..Default::default()
        }
    }
}
