//! The IMU's gravity direction as an attitude measurement on a pose:
//! r = B(ẑ)ᵀ·(R·u) (2, rad to first order), with u the measured "up" in the body
//! frame, ẑ the world's up and B(ẑ) its tangent basis. It constrains roll and
//! pitch and leaves yaw and position free. This is GTSAM's Pose3AttitudeFactor
//! (Unit3 error of the rotated measurement at the reference direction).

use nalgebra::{DMatrix, DVector, Vector3};

use super::frames::direction_to_world;
use crate::graph::factor::variable;
use crate::graph::{Factor, FactorError, Key, TypedKey, Unit3, Value, SE3};

#[derive(Clone, Debug)]
pub struct GravityFactor {
    keys: [Key; 1],
    /// The measured up direction in the body frame (unit).
    pub up: Vector3<f64>,
}

impl GravityFactor {
    pub fn new(pose: TypedKey<SE3>, up: Unit3) -> Self {
        GravityFactor {
            keys: [pose.key()],
            up: *up.vector(),
        }
    }
}

impl Factor for GravityFactor {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        2
    }
    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError> {
        let x: &SE3 = variable(values, &self.keys, 0)?;
        // The residual is expressed in the tangent basis of the world's up.
        let basis = Unit3::z().basis().transpose();
        let (up_in_world, d_up_d_theta) = direction_to_world(x, &self.up);
        residual.copy_from(&(basis * up_in_world));
        if let Some(j) = jacobian {
            j.fixed_view_mut::<2, 3>(0, 0)
                .copy_from(&(basis * d_up_d_theta));
            j.fixed_view_mut::<2, 3>(0, 3).fill(0.0);
        }
        Ok(())
    }
}
