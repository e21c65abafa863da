//! SE(3): rigid motions, stored as (R, t) so that x ↦ R·x + t.
//!
//! Tangent vectors are ξ = (ω, ρ), rotation first, as in GTSAM; Exp(ξ) has
//! R = Exp(ω) and t = V(ω)·ρ, so Log is the full SE(3) logarithm with ρ = V(ω)⁻¹·t
//! (not (Log R, t)). Perturbations are on the right: T ⊕ δ = T·Exp(δ).

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use super::so3::{hat, SO3};

/// A rigid motion in 3-D.
///
/// ```
/// use nalgebra::{Vector3, Vector6};
/// use rowslam::graph::{SE3, SO3};
///
/// let world_from_body = SE3::new(SO3::exp(&Vector3::new(0.0, 0.0, 0.3)), Vector3::new(500.0, 0.4, 0.0));
/// let xi = world_from_body.log();
/// assert!((SE3::exp(&xi).translation - world_from_body.translation).norm() < 1e-9);
/// // Right perturbation: x ⊕ δ = x·Exp(δ).
/// let nudged = world_from_body.compose(&SE3::exp(&Vector6::new(0.0, 0.0, 0.0, 0.1, 0.0, 0.0)));
/// assert!((world_from_body.between(&nudged).log()[3] - 0.1).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SE3 {
    pub rotation: SO3,
    pub translation: Vector3<f64>,
}

/// Barfoot's Q(ρ, φ) ("State Estimation for Robotics", 2017, eq. 7.86), the
/// off-diagonal block of the SE(3) left Jacobian in (ρ, φ) order. The last
/// coefficient is (2θ − 3 sin θ + θ cos θ)/(2θ⁵); below θ = 0.1 all three use their
/// Taylor series, where the closed forms lose digits to cancellation.
fn barfoot_q(rho: &Vector3<f64>, phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let t2 = theta * theta;
    let (c1, c2, c3) = if theta < 0.1 {
        let c1 = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0;
        let c2 = 1.0 / 24.0 - t2 / 720.0 + t2 * t2 / 40320.0;
        let c3 = 1.0 / 120.0 - t2 / 2520.0 + t2 * t2 / 120960.0;
        (c1, c2, c3)
    } else {
        let (s, c) = theta.sin_cos();
        let c1 = (theta - s) / (t2 * theta);
        let c2 = (0.5 * t2 + c - 1.0) / (t2 * t2);
        let c3 = (2.0 * theta - 3.0 * s + theta * c) / (2.0 * t2 * t2 * theta);
        (c1, c2, c3)
    };
    let p = hat(phi);
    let r = hat(rho);
    let pr = p * r;
    let rp = r * p;
    let prp = pr * p;
    r * 0.5 + (pr + rp + prp) * c1 + (p * pr + rp * p - prp * 3.0) * c2 + (prp * p + p * prp) * c3
}

fn block(m: &mut Matrix6<f64>, row: usize, col: usize, b: &Matrix3<f64>) {
    m.fixed_view_mut::<3, 3>(row, col).copy_from(b);
}

impl SE3 {
    pub fn identity() -> Self {
        SE3 {
            rotation: SO3::identity(),
            translation: Vector3::zeros(),
        }
    }

    pub fn new(rotation: SO3, translation: Vector3<f64>) -> Self {
        SE3 {
            rotation,
            translation,
        }
    }

    pub fn inverse(&self) -> Self {
        let r_inv = self.rotation.inverse();
        SE3 {
            rotation: r_inv,
            translation: -r_inv.act(&self.translation),
        }
    }

    /// self · other.
    pub fn compose(&self, other: &SE3) -> Self {
        SE3 {
            rotation: self.rotation.compose(&other.rotation),
            translation: self.rotation.act(&other.translation) + self.translation,
        }
    }

    /// self⁻¹ · other, without forming the inverse.
    pub fn between(&self, other: &SE3) -> Self {
        let rt = self.rotation.matrix().transpose();
        SE3 {
            rotation: SO3::from_matrix_unchecked(rt * other.rotation.matrix()),
            translation: rt * (other.translation - self.translation),
        }
    }

    /// T·p.
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.act(p) + self.translation
    }

    pub fn exp(xi: &Vector6<f64>) -> Self {
        let w = xi.fixed_rows::<3>(0).into_owned();
        let rho = xi.fixed_rows::<3>(3).into_owned();
        SE3 {
            rotation: SO3::exp(&w),
            translation: SO3::left_jacobian(&w) * rho,
        }
    }

    pub fn log(&self) -> Vector6<f64> {
        let w = self.rotation.log();
        let rho = SO3::left_jacobian_inverse(&w) * self.translation;
        Vector6::new(w.x, w.y, w.z, rho.x, rho.y, rho.z)
    }

    /// Ad_T in (ω, ρ) order: T·Exp(ξ)·T⁻¹ = Exp(Ad_T·ξ).
    pub fn adjoint(&self) -> Matrix6<f64> {
        let r = self.rotation.matrix();
        let mut m = Matrix6::zeros();
        block(&mut m, 0, 0, r);
        block(&mut m, 3, 3, r);
        block(&mut m, 3, 0, &(hat(&self.translation) * r));
        m
    }

    /// Right Jacobian: Exp(ξ + δ) ≈ Exp(ξ)·Exp(Jr(ξ)·δ).
    pub fn right_jacobian(xi: &Vector6<f64>) -> Matrix6<f64> {
        let w = xi.fixed_rows::<3>(0).into_owned();
        let rho = xi.fixed_rows::<3>(3).into_owned();
        // Jr(ξ) = Jl(−ξ); Barfoot's Jl in our (ω, ρ) order is [[Jl, 0], [Q, Jl]].
        let jr = SO3::right_jacobian(&w);
        let q = barfoot_q(&-rho, &-w);
        let mut m = Matrix6::zeros();
        block(&mut m, 0, 0, &jr);
        block(&mut m, 3, 3, &jr);
        block(&mut m, 3, 0, &q);
        m
    }

    /// Jr(ξ)⁻¹: Log(Exp(ξ)·Exp(δ)) ≈ ξ + Jr(ξ)⁻¹·δ.
    pub fn right_jacobian_inverse(xi: &Vector6<f64>) -> Matrix6<f64> {
        let w = xi.fixed_rows::<3>(0).into_owned();
        let rho = xi.fixed_rows::<3>(3).into_owned();
        let jr_inv = SO3::right_jacobian_inverse(&w);
        let q = barfoot_q(&-rho, &-w);
        let mut m = Matrix6::zeros();
        block(&mut m, 0, 0, &jr_inv);
        block(&mut m, 3, 3, &jr_inv);
        block(&mut m, 3, 0, &(-(jr_inv * q * jr_inv)));
        m
    }
}
