//! The carried retraction: a point landmark's step moves it with a host pose.
//!
//! Along a long row the weakest direction of the problem is the whole trajectory
//! bending between the headland fixes with every stalk carried along. A step
//! along it moves poses and stalks together by decimetres. With the plain
//! retraction s ⊕ δ = s + δ the stalk moves in a straight line while its
//! observers turn and move on SE(3), so at second order the two part, and LM's
//! step overshoots or falls short along that direction for many iterations.
//!
//! The carried retraction splits a stalk's step into the motion its host's step
//! gives a point rigidly attached to the host, m = R·(δθ × q + δρ) with
//! q = H⁻¹·s, and the rest, δs − m, taken in the host's frame:
//!
//!   s ⊕ δ = H' · (q + Rᵀ·(δs − m)),   H' = H · Exp(δ_H).
//!
//! To first order this is s + δs (the Jacobians, the normal equations and the
//! optimum do not change), and a step that moves host and stalk rigidly together
//! keeps the stalk exactly where it sits in the host's frame. The idea is that of
//! relative or anchored landmarks (Sibley et al., "Adaptive relative bundle
//! adjustment", RSS 2009), kept inside the retraction so the factors stay in world
//! coordinates.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Vector3, Vector6};

use crate::graph::{FactorGraph, Key, Value, Values, SE3};

/// A host for every free Point3 that shares a factor with a free SE3 pose: the
/// middle one, in key order, of the poses it shares factors with (for a stalk,
/// the keyframe halfway along its track, which keeps the lever arms short).
pub fn choose_hosts(
    graph: &FactorGraph,
    values: &Values,
    fixed: &BTreeSet<Key>,
) -> BTreeMap<Key, Key> {
    let free =
        |k: &Key, is: fn(&Value) -> bool| !fixed.contains(k) && values.value(*k).is_some_and(is);
    let is_pose = |v: &Value| matches!(v, Value::SE3(_));
    let is_point = |v: &Value| matches!(v, Value::Point3(_));
    let mut poses_of: BTreeMap<Key, BTreeSet<Key>> = BTreeMap::new();
    for entry in graph.entries() {
        let keys = entry.factor.keys();
        for point in keys.iter().filter(|k| free(k, is_point)) {
            poses_of
                .entry(*point)
                .or_default()
                .extend(keys.iter().filter(|k| free(k, is_pose)));
        }
    }
    poses_of
        .into_iter()
        .filter_map(|(point, poses)| {
            let middle = poses.len() / 2;
            poses.into_iter().nth(middle).map(|host| (point, host))
        })
        .collect()
}

/// s ⊕ δ carried by the host: `host` before the step, `moved_host` = host ⊕ δ_H,
/// `host_step` = δ_H (δθ, δρ) and `point_step` = δs.
pub fn carried_point(
    point: &Vector3<f64>,
    host: &SE3,
    moved_host: &SE3,
    host_step: &Vector6<f64>,
    point_step: &Vector3<f64>,
) -> Vector3<f64> {
    let r = host.rotation.matrix();
    let q = r.transpose() * (point - host.translation);
    let theta = host_step.fixed_rows::<3>(0);
    let rho = host_step.fixed_rows::<3>(3);
    let rigid = r * (theta.cross(&q) + rho);
    let local = q + r.transpose() * (point_step - rigid);
    moved_host.rotation.matrix() * local + moved_host.translation
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(xi: [f64; 6]) -> SE3 {
        SE3::exp(&Vector6::from_column_slice(&xi))
    }

    fn plain_and_carried(scale: f64) -> (Vector3<f64>, Vector3<f64>) {
        let host = pose([0.1, -0.2, 0.7, 3.0, 1.0, 0.2]);
        let point = Vector3::new(3.4, 0.6, 0.1);
        let dh = Vector6::new(0.03, -0.02, 0.05, 0.2, -0.1, 0.05) * scale;
        let ds = Vector3::new(0.1, 0.25, -0.07) * scale;
        let moved = host.compose(&SE3::exp(&dh));
        (point + ds, carried_point(&point, &host, &moved, &dh, &ds))
    }

    /// The carried retraction agrees with s + δs to first order: the gap
    /// shrinks with the square of the step.
    #[test]
    fn carried_agrees_with_the_plain_retraction_to_first_order() {
        let gap = |scale| {
            let (a, b) = plain_and_carried(scale);
            (a - b).norm()
        };
        let (g1, g2) = (gap(1e-2), gap(1e-3));
        assert!(g1 > 1e-9, "the charts differ at second order: {g1}");
        assert!((g1 / g2 - 100.0).abs() < 5.0, "{g1} / {g2}");
    }

    /// A step that moves host and point rigidly together (δs = the host's motion
    /// at the point) leaves the point where it sits in the host's frame, for any
    /// size of step; a still host gives s + δs.
    #[test]
    fn a_rigid_step_keeps_the_point_in_its_host_frame() {
        let host = pose([0.1, -0.2, 0.7, 3.0, 1.0, 0.2]);
        let point = Vector3::new(3.4, 0.6, 0.1);
        let q = host.inverse().rotation.matrix() * point + host.inverse().translation;
        let dh = Vector6::new(0.3, -0.2, 0.5, 2.0, -1.0, 0.5);
        let r = host.rotation.matrix();
        let rigid =
            r * (Vector3::new(dh[0], dh[1], dh[2]).cross(&q) + Vector3::new(dh[3], dh[4], dh[5]));
        let moved = host.compose(&SE3::exp(&dh));
        let carried = carried_point(&point, &host, &moved, &dh, &rigid);
        let expected = moved.rotation.matrix() * q + moved.translation;
        assert!((carried - expected).norm() < 1e-12, "{carried} {expected}");

        let ds = Vector3::new(0.1, 0.25, -0.07);
        let still = carried_point(&point, &host, &host, &Vector6::zeros(), &ds);
        assert!((still - (point + ds)).norm() < 1e-12);
    }
}
