//! Relative pose: r = Log(z⁻¹·xᵢ⁻¹·xⱼ) (tangent units: rad, m), GTSAM's BetweenFactor.

use nalgebra::{DMatrix, DVector};

use crate::graph::factor::variable;
use crate::graph::lie::LieGroup;
use crate::graph::{Factor, FactorError, Key, TypedKey, Value, SE2, SE3};

/// xᵢ⁻¹·xⱼ ≈ z.
#[derive(Clone, Debug)]
pub struct BetweenFactor<G, const N: usize> {
    keys: [Key; 2],
    pub measured: G,
}

pub type BetweenSE3 = BetweenFactor<SE3, 6>;
pub type BetweenSE2 = BetweenFactor<SE2, 3>;

impl<G: LieGroup<N>, const N: usize> BetweenFactor<G, N> {
    pub fn new(from: TypedKey<G>, to: TypedKey<G>, measured: G) -> Self {
        BetweenFactor {
            keys: [from.key(), to.key()],
            measured,
        }
    }
}

impl<G: LieGroup<N>, const N: usize> Factor for BetweenFactor<G, N> {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        N
    }
    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError> {
        let xi: &G = variable(values, &self.keys, 0)?;
        let xj: &G = variable(values, &self.keys, 1)?;
        let r = self.measured.between(&xi.between(xj)).log();
        residual.copy_from(&r);
        if let Some(j) = jacobian {
            // E = z⁻¹xᵢ⁻¹xⱼ. Right-perturbing xⱼ gives E·Exp(δ); right-perturbing xᵢ
            // gives E·Exp(−Ad(xⱼ⁻¹xᵢ)·δ).
            let jr_inv = G::right_jacobian_inverse(&r);
            let d_r_d_xi = -(jr_inv * xj.between(xi).adjoint());
            j.fixed_view_mut::<N, N>(0, 0).copy_from(&d_r_d_xi);
            j.fixed_view_mut::<N, N>(0, N).copy_from(&jr_inv);
        }
        Ok(())
    }

    fn is_relative(&self) -> bool {
        true
    }
}
