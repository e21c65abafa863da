//! Unit3: a direction on the unit sphere S², 2 degrees of freedom.
//!
//! Retraction along the great circle, in the tangent basis B(p) (two orthonormal
//! vectors ⟂ p, a fixed function of p): p ⊕ v = cos|v|·p + sin|v|·(B·v)/|v|.
//! `local` is its exact inverse (GTSAM's Unit3 retract / localCoordinates).

use nalgebra::{Matrix3x2, Vector2, Vector3};

/// A unit vector in 3-D.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unit3 {
    p: Vector3<f64>,
}

impl Unit3 {
    /// Normalises `v`; `None` when it has no direction (zero, NaN or infinite).
    pub fn new(v: Vector3<f64>) -> Option<Self> {
        let n = v.norm();
        if n.is_finite() && n > 0.0 {
            Some(Unit3 { p: v / n })
        } else {
            None
        }
    }

    /// +z, the world's up.
    pub fn z() -> Self {
        Unit3 { p: Vector3::z() }
    }

    pub fn vector(&self) -> &Vector3<f64> {
        &self.p
    }

    /// Orthonormal tangent basis [b1 b2] at p, with b1 × b2 = p.
    pub fn basis(&self) -> Matrix3x2<f64> {
        let p = self.p;
        // Cross with the axis least aligned with p: well conditioned everywhere.
        let (ax, ay, az) = (p.x.abs(), p.y.abs(), p.z.abs());
        let axis = if ax <= ay && ax <= az {
            Vector3::x()
        } else if ay <= az {
            Vector3::y()
        } else {
            Vector3::z()
        };
        let b1 = p.cross(&axis).normalize();
        let b2 = p.cross(&b1);
        Matrix3x2::from_columns(&[b1, b2])
    }

    pub fn retract(&self, v: &Vector2<f64>) -> Self {
        let theta = v.norm();
        if theta < 1e-12 {
            let q = self.p + self.basis() * v;
            return Unit3 { p: q.normalize() };
        }
        let dir = self.basis() * v / theta;
        Unit3 {
            p: (self.p * theta.cos() + dir * theta.sin()).normalize(),
        }
    }

    /// The tangent vector v with self.retract(v) = other (|v| < π).
    pub fn local(&self, other: &Unit3) -> Vector2<f64> {
        let b = self.basis();
        let t = b.transpose() * other.p;
        let s = t.norm();
        let c = self.p.dot(&other.p);
        if s < 1e-12 {
            return t;
        }
        t * (s.atan2(c) / s)
    }

    /// d(p ⊕ v)/dv at v = 0, which is B (3×2).
    pub fn retract_jacobian(&self) -> Matrix3x2<f64> {
        self.basis()
    }
}
