//! The `Factor` trait: a measurement that predicts a residual from its variables.
//!
//! As GTSAM's `evaluateError`: a factor holds only its measurement and returns
//! predicted ⊖ measured with, when asked, the analytic Jacobian with respect to
//! each of its variables (right perturbation). Noise model, robust kernel and kind
//! are attached when the factor enters a [`super::FactorGraph`].

use std::fmt;

use nalgebra::{DMatrix, DVector};

use super::{Key, Value, Variable};

/// Why a factor could not be evaluated.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum FactorError {
    #[error("variable {key} is a {found}, but this factor needs a {expected}")]
    WrongType {
        key: Key,
        expected: &'static str,
        found: &'static str,
    },
    #[error("variable {0} is missing")]
    Missing(Key),
    #[error("{0}")]
    Degenerate(String),
}

/// What a factor measures; used for ablation masks and per-kind cost tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum FactorKind {
    Odometry,
    LoopClosure,
    GroundPlane,
    CornLine,
    StalkDetection,
    StalkOnPlane,
    StalkOnGround,
    PlanePerpendicular,
    PlaneParallel,
    PlaneSmoothness,
    SfmDistance,
    PosePrior,
    Gnss,
    /// The IMU's gravity direction on a pose (roll and pitch).
    Gravity,
    /// A prior on a camera's mounting (body_from_camera), when it is refined.
    ExtrinsicPrior,
    /// A point's pixel in a bundle-adjustment camera.
    Reprojection,
    /// A prior on the odometry's scale error, when it is a variable.
    OdometryScale,
}

impl FactorKind {
    pub const ALL: [FactorKind; 17] = [
        FactorKind::Odometry,
        FactorKind::LoopClosure,
        FactorKind::GroundPlane,
        FactorKind::CornLine,
        FactorKind::StalkDetection,
        FactorKind::StalkOnPlane,
        FactorKind::StalkOnGround,
        FactorKind::PlanePerpendicular,
        FactorKind::PlaneParallel,
        FactorKind::PlaneSmoothness,
        FactorKind::SfmDistance,
        FactorKind::PosePrior,
        FactorKind::Gnss,
        FactorKind::Gravity,
        FactorKind::ExtrinsicPrior,
        FactorKind::Reprojection,
        FactorKind::OdometryScale,
    ];

    /// The name used on the command line and in files.
    pub fn name(&self) -> &'static str {
        match self {
            FactorKind::Odometry => "odometry",
            FactorKind::LoopClosure => "loop_closure",
            FactorKind::GroundPlane => "ground_plane",
            FactorKind::CornLine => "corn_line",
            FactorKind::StalkDetection => "stalk_detection",
            FactorKind::StalkOnPlane => "stalk_on_plane",
            FactorKind::StalkOnGround => "stalk_on_ground",
            FactorKind::PlanePerpendicular => "plane_perpendicular",
            FactorKind::PlaneParallel => "plane_parallel",
            FactorKind::PlaneSmoothness => "plane_smoothness",
            FactorKind::SfmDistance => "sfm_distance",
            FactorKind::PosePrior => "pose_prior",
            FactorKind::Gnss => "gnss",
            FactorKind::Gravity => "gravity",
            FactorKind::ExtrinsicPrior => "extrinsic_prior",
            FactorKind::Reprojection => "reprojection",
            FactorKind::OdometryScale => "odometry_scale",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl fmt::Display for FactorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A measurement on a fixed set of variables.
pub trait Factor: Send + Sync + fmt::Debug {
    /// The variables, in the order `evaluate` receives them.
    fn keys(&self) -> &[Key];

    /// Length of the residual.
    fn residual_dim(&self) -> usize;

    /// Writes predicted ⊖ measured into `residual`. With `jacobian`, also writes
    /// d residual / d δ_k for every variable k side by side: a residual_dim ×
    /// Σ dim_k matrix, block k starting at column Σ_{l<k} dim_l.
    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError>;

    /// True for factors that see only relative quantities (a between factor), so
    /// a graph of them alone leaves a free gauge.
    fn is_relative(&self) -> bool {
        false
    }
}

/// The `i`-th variable of a factor as type `V`.
pub fn variable<'a, V: Variable>(
    values: &[&'a Value],
    keys: &[Key],
    i: usize,
) -> Result<&'a V, FactorError> {
    let key = keys[i];
    let value = values.get(i).ok_or(FactorError::Missing(key))?;
    V::from_value(value).ok_or(FactorError::WrongType {
        key,
        expected: V::TYPE_NAME,
        found: value.type_name(),
    })
}
