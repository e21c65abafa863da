//! A camera factor with the camera's mounting as a variable (extrinsic refinement).
//!
//! Every camera factor is written for a body pose X and a fixed body_from_camera B.
//! Built with B = identity, its pose variable is world_from_camera C itself; this
//! wrapper feeds it C = X·E with E a variable, and maps the Jacobian: right-
//! perturbing X gives X·Exp(δ)·E = C·Exp(Ad(E⁻¹)·δ), right-perturbing E gives
//! C·Exp(δ), so d r/d δ_X = J_C·Ad(E⁻¹) and d r/d δ_E = J_C.

use nalgebra::{DMatrix, DVector};

use crate::graph::factor::variable;
use crate::graph::{Factor, FactorError, Key, Value, SE3};

#[derive(Debug)]
pub struct WithExtrinsic {
    /// [X, E, the inner factor's other keys...].
    keys: Vec<Key>,
    /// The camera factor, built with body_from_camera = identity.
    inner: Box<dyn Factor>,
}

impl WithExtrinsic {
    /// `inner` must take the camera pose as its first variable (a camera factor
    /// built with an identity extrinsic); `extrinsic` is the key of E.
    pub fn new(inner: Box<dyn Factor>, extrinsic: Key) -> Self {
        let mut keys = vec![inner.keys()[0], extrinsic];
        keys.extend_from_slice(&inner.keys()[1..]);
        WithExtrinsic { keys, inner }
    }
}

impl Factor for WithExtrinsic {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        self.inner.residual_dim()
    }
    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError> {
        let x: &SE3 = variable(values, &self.keys, 0)?;
        let e: &SE3 = variable(values, &self.keys, 1)?;
        let camera = Value::SE3(x.compose(e));
        let mut inner_values: Vec<&Value> = Vec::with_capacity(values.len() - 1);
        inner_values.push(&camera);
        inner_values.extend_from_slice(&values[2..]);
        let Some(j) = jacobian else {
            return self.inner.evaluate(&inner_values, residual, None);
        };
        let m = self.residual_dim();
        let mut inner_j = DMatrix::zeros(m, j.ncols() - 6);
        self.inner
            .evaluate(&inner_values, residual, Some(&mut inner_j))?;
        let d_r_d_camera = inner_j.columns(0, 6);
        let ad = e.inverse().adjoint();
        j.columns_mut(0, 6).copy_from(&(d_r_d_camera * ad));
        j.columns_mut(6, 6).copy_from(&d_r_d_camera);
        let rest = inner_j.ncols() - 6;
        j.columns_mut(12, rest).copy_from(&inner_j.columns(6, rest));
        Ok(())
    }
}
