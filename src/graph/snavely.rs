//! Snavely's camera for bundle adjustment (the BAL datasets: Agarwal, Snavely,
//! Seitz, Szeliski, "Bundle Adjustment in the Large", ECCV 2010, and the
//! camera model on the BAL project page): a world-to-camera motion P = R·X + t,
//! the projection p = −(P.x, P.y)/P.z, radial distortion
//! r(p) = 1 + k1·|p|² + k2·|p|⁴ and the pixel f·r(p)·p.
//!
//! The tangent is (ω, δt, δf, δk1, δk2), 9 numbers: R ⊕ ω = R·Exp(ω) and
//! everything else additive, so t is perturbed in the camera frame as in Ceres'
//! BAL example (where the angle-axis is additive too); this matters for
//! Marquardt's per-coordinate damping, which is not invariant to mixing them.

use nalgebra::{Vector2, Vector3};

use super::{SE3, SO3};

/// A BAL camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SnavelyCamera {
    /// Maps world points into the camera frame: P = R·X + t.
    pub camera_from_world: SE3,
    pub focal: f64,
    pub k1: f64,
    pub k2: f64,
}

impl SnavelyCamera {
    /// The pixel of world point `x`, or `None` when it lies on the camera plane.
    pub fn project(&self, x: &Vector3<f64>) -> Option<Vector2<f64>> {
        let p = self.camera_from_world.transform_point(x);
        if p.z.abs() < 1e-12 {
            return None;
        }
        let q = Vector2::new(-p.x / p.z, -p.y / p.z);
        let n2 = q.norm_squared();
        Some(self.focal * (1.0 + n2 * (self.k1 + self.k2 * n2)) * q)
    }

    pub fn retract(&self, delta: &[f64]) -> SnavelyCamera {
        SnavelyCamera {
            camera_from_world: SE3::new(
                self.camera_from_world
                    .rotation
                    .compose(&SO3::exp(&Vector3::new(delta[0], delta[1], delta[2]))),
                self.camera_from_world.translation + Vector3::new(delta[3], delta[4], delta[5]),
            ),
            focal: self.focal + delta[6],
            k1: self.k1 + delta[7],
            k2: self.k2 + delta[8],
        }
    }

    pub fn local(&self, other: &SnavelyCamera) -> [f64; 9] {
        let (a, b) = (&self.camera_from_world, &other.camera_from_world);
        let w = a.rotation.inverse().compose(&b.rotation).log();
        let dt = b.translation - a.translation;
        let mut d = [0.0; 9];
        d[..3].copy_from_slice(w.as_slice());
        d[3..6].copy_from_slice(dt.as_slice());
        d[6] = other.focal - self.focal;
        d[7] = other.k1 - self.k1;
        d[8] = other.k2 - self.k2;
        d
    }

    pub fn is_finite(&self) -> bool {
        self.camera_from_world
            .rotation
            .matrix()
            .iter()
            .all(|v| v.is_finite())
            && self
                .camera_from_world
                .translation
                .iter()
                .all(|v| v.is_finite())
            && self.focal.is_finite()
            && self.k1.is_finite()
            && self.k2.is_finite()
    }
}
