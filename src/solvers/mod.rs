//! Sparse nonlinear least squares. Entry point: [`optimize`], Gauss-Newton or
//! Levenberg-Marquardt over a [`crate::graph::FactorGraph`] with
//! [`SolverOptions`], giving a [`Solution`] and its [`SolveReport`]. Beneath it
//! the linear algebra ([`linear`]), diagnostics, covariances and the global
//! initialization of pose graphs.

pub mod carried;
pub mod covariance;
pub mod diagnostics;
pub mod initialization;
pub mod inner_iterations;
pub mod least_squares;
pub mod linear;
pub mod normal_equations;
pub mod options;
pub mod report;
mod step_shortening;

pub use least_squares::{optimize, Solution};
pub use options::{Damping, LambdaSchedule, LinearSolverKind, Method, SolverOptions};
pub use report::{trial_table, SolveReport, StepTrial, Termination};

use crate::graph::{FactorError, FactorKind, GraphError, Key};

/// Why a solve could not start or finish.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SolverError {
    #[error("invalid solver options: {0}")]
    Options(String),
    #[error(transparent)]
    Graph(#[from] GraphError),
    #[error("variable {0} is used by a factor but has no value")]
    MissingValue(Key),
    #[error("factor {index} ({kind}): {source}")]
    Factor {
        index: usize,
        kind: FactorKind,
        source: FactorError,
    },
    #[error("{what}")]
    NonFinite { what: String },
    #[error("variable {key} is unconstrained: {detail}")]
    Unconstrained { key: Key, detail: String },
    #[error(
        "free gauge: the {size} variables connected to {key} see only relative factors; add a prior or fix one of them"
    )]
    FreeGauge { key: Key, size: usize },
    #[error("the pose graph is not connected: {count} vertices (the first is {key}) cannot be reached from the fixed ones")]
    Disconnected { key: Key, count: usize },
    #[error("the linear system is not positive definite at {key} (component {component}; factors on it: {kinds})")]
    NotPositiveDefinite {
        key: Key,
        component: usize,
        kinds: String,
    },
    #[error("internal solver error: {0}")]
    Internal(String),
}
