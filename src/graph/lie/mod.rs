//! Lie groups with exp/log, adjoints and right Jacobians, all with right
//! perturbation x ⊕ δ = x·Exp(δ).

pub mod se2;
pub mod se3;
pub mod so3;

pub use se2::SE2;
pub use se3::SE3;
pub use so3::SO3;

use nalgebra::{SMatrix, SVector};

use super::Variable;

/// What the generic prior and between factors need of a matrix Lie group with an
/// N-dimensional tangent space.
pub trait LieGroup<const N: usize>:
    Variable + Copy + Send + Sync + std::fmt::Debug + 'static
{
    /// self⁻¹ · other.
    fn between(&self, other: &Self) -> Self;
    fn log(&self) -> SVector<f64, N>;
    fn adjoint(&self) -> SMatrix<f64, N, N>;
    fn right_jacobian_inverse(xi: &SVector<f64, N>) -> SMatrix<f64, N, N>;
}

impl LieGroup<6> for SE3 {
    fn between(&self, other: &Self) -> Self {
        SE3::between(self, other)
    }
    fn log(&self) -> SVector<f64, 6> {
        SE3::log(self)
    }
    fn adjoint(&self) -> SMatrix<f64, 6, 6> {
        SE3::adjoint(self)
    }
    fn right_jacobian_inverse(xi: &SVector<f64, 6>) -> SMatrix<f64, 6, 6> {
        SE3::right_jacobian_inverse(xi)
    }
}

impl LieGroup<3> for SE2 {
    fn between(&self, other: &Self) -> Self {
        SE2::between(self, other)
    }
    fn log(&self) -> SVector<f64, 3> {
        SE2::log(self)
    }
    fn adjoint(&self) -> SMatrix<f64, 3, 3> {
        SE2::adjoint(self)
    }
    fn right_jacobian_inverse(xi: &SVector<f64, 3>) -> SMatrix<f64, 3, 3> {
        SE2::right_jacobian_inverse(xi)
    }
}
