//! A GNSS position fix of the antenna: r = t + R·lever − z (3, m, local ENU).

use nalgebra::{DMatrix, DVector, Vector3};

use super::frames::point_to_world;
use crate::graph::factor::variable;
use crate::graph::{Factor, FactorError, Key, TypedKey, Value, SE3};

#[derive(Clone, Debug)]
pub struct GnssFactor {
    keys: [Key; 1],
    /// Antenna position in the body frame (m).
    pub lever_arm: Vector3<f64>,
    pub position: Vector3<f64>,
}

impl GnssFactor {
    pub fn new(pose: TypedKey<SE3>, lever_arm: Vector3<f64>, position: Vector3<f64>) -> Self {
        GnssFactor {
            keys: [pose.key()],
            lever_arm,
            position,
        }
    }
}

impl Factor for GnssFactor {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        3
    }
    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError> {
        let x: &SE3 = variable(values, &self.keys, 0)?;
        let (antenna, d_d_theta) = point_to_world(x, &self.lever_arm);
        residual.copy_from(&(antenna - self.position));
        if let Some(j) = jacobian {
            j.fixed_view_mut::<3, 3>(0, 0).copy_from(&d_d_theta);
            j.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(x.rotation.matrix());
        }
        Ok(())
    }
}
