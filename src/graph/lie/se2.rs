//! SE(2): planar rigid motions, stored as (θ, t) with θ in (−π, π].
//!
//! Tangent vectors are ξ = (ρx, ρy, θ) with t = V(θ)·ρ, so Log is the full SE(2)
//! logarithm, as GTSAM 4.3's Pose2 local coordinates. Perturbations are on the right:
//! T ⊕ δ = T·Exp(δ) (Solà et al. 2018, appendix A).

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use std::f64::consts::PI;

/// A planar rigid motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SE2 {
    theta: f64,
    pub translation: Vector2<f64>,
}

/// θ wrapped into (−π, π].
pub fn wrap_angle(theta: f64) -> f64 {
    let mut t = theta.rem_euclid(2.0 * PI);
    if t > PI {
        t -= 2.0 * PI;
    }
    t
}

/// sin θ/θ and (1 − cos θ)/θ, stable near θ = 0.
fn v_coefficients(theta: f64) -> (f64, f64) {
    if theta.abs() < 1e-2 {
        let t2 = theta * theta;
        (
            1.0 - t2 / 6.0 + t2 * t2 / 120.0,
            theta * (0.5 - t2 / 24.0 + t2 * t2 / 720.0),
        )
    } else {
        (theta.sin() / theta, (1.0 - theta.cos()) / theta)
    }
}

impl SE2 {
    pub fn identity() -> Self {
        SE2 {
            theta: 0.0,
            translation: Vector2::zeros(),
        }
    }

    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        SE2 {
            theta: wrap_angle(theta),
            translation: Vector2::new(x, y),
        }
    }

    pub fn theta(&self) -> f64 {
        self.theta
    }

    pub fn rotation_matrix(&self) -> Matrix2<f64> {
        let (s, c) = self.theta.sin_cos();
        Matrix2::new(c, -s, s, c)
    }

    pub fn inverse(&self) -> Self {
        let rt = self.rotation_matrix().transpose();
        SE2 {
            theta: wrap_angle(-self.theta),
            translation: -(rt * self.translation),
        }
    }

    pub fn compose(&self, other: &SE2) -> Self {
        SE2 {
            theta: wrap_angle(self.theta + other.theta),
            translation: self.rotation_matrix() * other.translation + self.translation,
        }
    }

    /// self⁻¹ · other.
    pub fn between(&self, other: &SE2) -> Self {
        let rt = self.rotation_matrix().transpose();
        SE2 {
            theta: wrap_angle(other.theta - self.theta),
            translation: rt * (other.translation - self.translation),
        }
    }

    pub fn transform_point(&self, p: &Vector2<f64>) -> Vector2<f64> {
        self.rotation_matrix() * p + self.translation
    }

    pub fn exp(xi: &Vector3<f64>) -> Self {
        let (a, b) = v_coefficients(xi.z);
        let v = Matrix2::new(a, -b, b, a);
        SE2 {
            theta: wrap_angle(xi.z),
            translation: v * Vector2::new(xi.x, xi.y),
        }
    }

    pub fn log(&self) -> Vector3<f64> {
        let (a, b) = v_coefficients(self.theta);
        // V⁻¹ = [[a, b], [−b, a]] / (a² + b²)
        let det = a * a + b * b;
        let t = self.translation;
        Vector3::new(
            (a * t.x + b * t.y) / det,
            (-b * t.x + a * t.y) / det,
            self.theta,
        )
    }

    /// Ad_T in (ρ, θ) order.
    pub fn adjoint(&self) -> Matrix3<f64> {
        let r = self.rotation_matrix();
        let t = self.translation;
        Matrix3::new(
            r[(0, 0)],
            r[(0, 1)],
            t.y,
            r[(1, 0)],
            r[(1, 1)],
            -t.x,
            0.0,
            0.0,
            1.0,
        )
    }

    /// Right Jacobian (Solà et al. 2018, eq. 163).
    pub fn right_jacobian(xi: &Vector3<f64>) -> Matrix3<f64> {
        let (r1, r2, th) = (xi.x, xi.y, xi.z);
        let (a, b) = v_coefficients(th);
        // (θ − sin θ)/θ² and (1 − cos θ)/θ², stable near 0.
        let (c, d) = if th.abs() < 1e-2 {
            let t2 = th * th;
            (
                th * (1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0),
                0.5 - t2 / 24.0 + t2 * t2 / 720.0,
            )
        } else {
            ((th - th.sin()) / (th * th), (1.0 - th.cos()) / (th * th))
        };
        Matrix3::new(a, b, r1 * c - r2 * d, -b, a, r1 * d + r2 * c, 0.0, 0.0, 1.0)
    }

    /// Jr(ξ)⁻¹, from the block-triangular form [[A, c], [0, 1]].
    pub fn right_jacobian_inverse(xi: &Vector3<f64>) -> Matrix3<f64> {
        let jr = Self::right_jacobian(xi);
        let (a, b) = (jr[(0, 0)], jr[(0, 1)]);
        let det = a * a + b * b;
        let a_inv = Matrix2::new(a, -b, b, a) / det;
        let c = a_inv * Vector2::new(jr[(0, 2)], jr[(1, 2)]);
        Matrix3::new(
            a_inv[(0, 0)],
            a_inv[(0, 1)],
            -c.x,
            a_inv[(1, 0)],
            a_inv[(1, 1)],
            -c.y,
            0.0,
            0.0,
            1.0,
        )
    }
}
