//! Moving points, directions and planes between world, body and camera frames,
//! with their derivatives for a body pose x = (R, t) under right perturbation
//! x·Exp(δ), δ = (δθ, δρ): to first order R ← R(I + \[δθ\]×), t ← t + R·δρ.

use nalgebra::{Matrix3, Vector3};

use crate::graph::lie::so3::hat;
use crate::graph::SE3;

/// q = Rᵀ(p − t), the world point p in the body frame, with dq/dδθ = \[q\]×,
/// dq/dδρ = −I and dq/dp = Rᵀ.
pub fn point_to_body(x: &SE3, p: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let rt = x.rotation.matrix().transpose();
    let q = rt * (p - x.translation);
    (q, hat(&q))
}

/// w = Rᵀv, a world direction in the body frame, with dw/dδθ = \[w\]×.
pub fn direction_to_body(x: &SE3, v: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let w = x.rotation.matrix().transpose() * v;
    (w, hat(&w))
}

/// R·w, a body direction in the world frame, with d/dδθ = −R\[w\]×.
pub fn direction_to_world(x: &SE3, w: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let r = x.rotation.matrix();
    (r * w, -(r * hat(w)))
}

/// t + R·b, a body point in the world frame, with d/dδθ = −R\[b\]× and d/dδρ = R.
pub fn point_to_world(x: &SE3, b: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let r = x.rotation.matrix();
    (x.translation + r * b, -(r * hat(b)))
}
