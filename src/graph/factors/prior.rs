//! Prior on a Lie-group variable: r = Log(z⁻¹·x) (tangent units: rad, m).

use nalgebra::{DMatrix, DVector};

use crate::graph::factor::variable;
use crate::graph::lie::LieGroup;
use crate::graph::{Factor, FactorError, Key, TypedKey, Value, SE2, SE3};

/// x ≈ z.
#[derive(Clone, Debug)]
pub struct PriorFactor<G, const N: usize> {
    keys: [Key; 1],
    pub measured: G,
}

pub type PriorSE3 = PriorFactor<SE3, 6>;
pub type PriorSE2 = PriorFactor<SE2, 3>;

impl<G: LieGroup<N>, const N: usize> PriorFactor<G, N> {
    pub fn new(key: TypedKey<G>, measured: G) -> Self {
        PriorFactor {
            keys: [key.key()],
            measured,
        }
    }
}

impl<G: LieGroup<N>, const N: usize> Factor for PriorFactor<G, N> {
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
        let x: &G = variable(values, &self.keys, 0)?;
        let r = self.measured.between(x).log();
        residual.copy_from(&r);
        if let Some(j) = jacobian {
            // Log(z⁻¹·x·Exp(δ)) ≈ r + Jr⁻¹(r)·δ
            j.fixed_view_mut::<N, N>(0, 0)
                .copy_from(&G::right_jacobian_inverse(&r));
        }
        Ok(())
    }
}
