//! Odometry with its scale error as a variable: r = Log(Z(k)⁻¹·xᵢ⁻¹·xⱼ) with
//! Z(k) = (R_z, (1 + k)·t_z). Wheel and visual odometry mis-scale distance by a
//! percent or two (a tyre's radius, a ground-camera's height); as a variable the
//! chain can stretch onto GNSS fixes instead of bending to reach them.
//!
//! d r/d k: Z(k + dk) = Z(k)·(I, R_zᵀ·t_z·dk), so Z⁻¹ gains Exp(η) on the left with
//! η = (0, −R_zᵀ·t_z)·dk, and Log(Exp(η)·E) ≈ Log E + J_l⁻¹(Log E)·η, where
//! J_l⁻¹(ξ) = J_r⁻¹(−ξ).

use nalgebra::{DMatrix, DVector, Vector6};

use crate::graph::factor::variable;
use crate::graph::factors::BetweenSE3;
use crate::graph::{Factor, FactorError, Key, TypedKey, Value, SE3};

#[derive(Clone, Debug)]
pub struct ScaledBetweenSE3 {
    keys: [Key; 3],
    pub measured: SE3,
}

impl ScaledBetweenSE3 {
    pub fn new(from: TypedKey<SE3>, to: TypedKey<SE3>, scale: Key, measured: SE3) -> Self {
        ScaledBetweenSE3 {
            keys: [from.key(), to.key(), scale],
            measured,
        }
    }
}

impl Factor for ScaledBetweenSE3 {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        6
    }
    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError> {
        let k: &f64 = variable(values, &self.keys, 2)?;
        let z = SE3::new(
            self.measured.rotation,
            self.measured.translation * (1.0 + k),
        );
        let plain = BetweenSE3::new(
            TypedKey::from_key(self.keys[0]),
            TypedKey::from_key(self.keys[1]),
            z,
        );
        match jacobian {
            None => plain.evaluate(&values[..2], residual, None),
            Some(j) => {
                // The plain factor fills the poses' 6×12 block of j in place.
                plain.evaluate(&values[..2], residual, Some(&mut *j))?;
                let xi = Vector6::from_column_slice(residual.as_slice());
                let mut eta = Vector6::zeros();
                let t = self
                    .measured
                    .rotation
                    .inverse()
                    .act(&self.measured.translation);
                eta.fixed_rows_mut::<3>(3).copy_from(&(-t));
                let d_k = SE3::right_jacobian_inverse(&(-xi)) * eta;
                j.view_mut((0, 12), (6, 1)).copy_from(&d_k);
                Ok(())
            }
        }
    }

    fn is_relative(&self) -> bool {
        true
    }
}

/// k ≈ z for a scalar variable.
#[derive(Clone, Debug)]
pub struct ScalarPriorFactor {
    keys: [Key; 1],
    pub measured: f64,
}

impl ScalarPriorFactor {
    pub fn new(key: Key, measured: f64) -> Self {
        ScalarPriorFactor {
            keys: [key],
            measured,
        }
    }
}

impl Factor for ScalarPriorFactor {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        1
    }
    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError> {
        let k: &f64 = variable(values, &self.keys, 0)?;
        residual[0] = k - self.measured;
        if let Some(j) = jacobian {
            j[(0, 0)] = 1.0;
        }
        Ok(())
    }
}
