//! SO(3): 3-D rotations, stored as an orthonormal matrix.
//!
//! Tangent vectors are rotation vectors ω (radians). Perturbations are on the right:
//! R ⊕ δ = R·Exp(δ) (Solà, Deray, Atchuthan, "A micro Lie theory", 2018).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Below this angle the trigonometric coefficients use their Taylor series.
const SMALL_ANGLE: f64 = 1e-2;

/// A 3-D rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SO3 {
    matrix: Matrix3<f64>,
}

/// The skew-symmetric matrix ω^ with ω^·v = ω × v.
pub fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// (1 − cos θ)/θ² and (θ − sin θ)/θ³, stable near θ = 0.
fn coefficients(theta: f64) -> (f64, f64) {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        (
            0.5 - t2 / 24.0 + t2 * t2 / 720.0,
            1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0,
        )
    } else {
        let t2 = theta * theta;
        (
            (1.0 - theta.cos()) / t2,
            (theta - theta.sin()) / (t2 * theta),
        )
    }
}

/// 1/θ² − (1 + cos θ)/(2θ sin θ), the ω^² coefficient of the inverse Jacobians.
fn inverse_coefficient(theta: f64) -> f64 {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    } else {
        1.0 / (theta * theta) - (1.0 + theta.cos()) / (2.0 * theta * theta.sin())
    }
}

impl SO3 {
    pub fn identity() -> Self {
        SO3 {
            matrix: Matrix3::identity(),
        }
    }

    /// Wraps a matrix that the caller knows to be a rotation.
    pub fn from_matrix_unchecked(matrix: Matrix3<f64>) -> Self {
        SO3 { matrix }
    }

    /// The rotation closest to `m` in the Frobenius norm (SVD projection).
    pub fn project(m: &Matrix3<f64>) -> Self {
        let svd = m.svd(true, true);
        let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
            return SO3::identity();
        };
        let mut d = Matrix3::identity();
        if (u * v_t).determinant() < 0.0 {
            d[(2, 2)] = -1.0;
        }
        SO3 {
            matrix: u * d * v_t,
        }
    }

    /// From a unit quaternion (w, x, y, z); normalised first.
    pub fn from_quaternion(w: f64, x: f64, y: f64, z: f64) -> Self {
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        SO3 {
            matrix: q.to_rotation_matrix().into_inner(),
        }
    }

    /// The unit quaternion (w, x, y, z) with w ≥ 0.
    pub fn to_quaternion(&self) -> [f64; 4] {
        let q =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.matrix));
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        [s * q.w, s * q.i, s * q.j, s * q.k]
    }

    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.matrix
    }

    pub fn inverse(&self) -> Self {
        SO3 {
            matrix: self.matrix.transpose(),
        }
    }

    pub fn compose(&self, other: &SO3) -> Self {
        SO3 {
            matrix: self.matrix * other.matrix,
        }
    }

    /// R·v.
    pub fn act(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.matrix * v
    }

    /// Exp(ω) by Rodrigues' formula.
    pub fn exp(w: &Vector3<f64>) -> Self {
        let theta = w.norm();
        let (a, b) = if theta < SMALL_ANGLE {
            let t2 = theta * theta;
            (
                1.0 - t2 / 6.0 + t2 * t2 / 120.0,
                0.5 - t2 / 24.0 + t2 * t2 / 720.0,
            )
        } else {
            (theta.sin() / theta, (1.0 - theta.cos()) / (theta * theta))
        };
        let k = hat(w);
        SO3 {
            matrix: Matrix3::identity() + k * a + k * k * b,
        }
    }

    /// Log(R) as a rotation vector with |ω| ≤ π, through the quaternion, which is
    /// well conditioned at every angle including θ → π.
    pub fn log(&self) -> Vector3<f64> {
        let [w, x, y, z] = self.to_quaternion();
        let v = Vector3::new(x, y, z);
        let n = v.norm();
        if n < 1e-8 {
            // θ ≈ 2n/w; the series keeps full precision at tiny angles.
            return v * (2.0 / w) * (1.0 - n * n / (3.0 * w * w));
        }
        let theta = 2.0 * n.atan2(w);
        v * (theta / n)
    }

    /// Right Jacobian Jr(ω): Exp(ω + δ) ≈ Exp(ω)·Exp(Jr(ω)·δ).
    pub fn right_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
        let (a, b) = coefficients(w.norm());
        let k = hat(w);
        Matrix3::identity() - k * a + k * k * b
    }

    /// Jr(ω)⁻¹: Log(Exp(ω)·Exp(δ)) ≈ ω + Jr(ω)⁻¹·δ.
    pub fn right_jacobian_inverse(w: &Vector3<f64>) -> Matrix3<f64> {
        let c = inverse_coefficient(w.norm());
        let k = hat(w);
        Matrix3::identity() + k * 0.5 + k * k * c
    }

    /// Left Jacobian Jl(ω) = Jr(−ω): the V matrix of the SE(3) exponential.
    pub fn left_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
        Self::right_jacobian(&-w)
    }

    /// Jl(ω)⁻¹ = Jr(−ω)⁻¹.
    pub fn left_jacobian_inverse(w: &Vector3<f64>) -> Matrix3<f64> {
        Self::right_jacobian_inverse(&-w)
    }

    /// The adjoint of SO(3) is the rotation matrix itself.
    pub fn adjoint(&self) -> Matrix3<f64> {
        self.matrix
    }
}
