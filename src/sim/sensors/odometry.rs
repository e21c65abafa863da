//! Keyframe-to-keyframe odometry as ground-facing visual SLAM reports it.
//!
//! The measured body_from_body is the true one with its translation scaled by
//! (1 + k) and its rotation turned about body z by b·|t| (rad), then corrupted by
//! white noise: measured = drifted·Exp(ξ), ξ ~ N(0, diag((noise_scale·σ)²)) on the
//! tangent (ω rad, ρ m). The scale error k starts at ±scale_error and the heading
//! drift rate b (rad/m) at ±yaw_drift_rad_per_m (random signs), both random walks
//! per √m travelled. The record reports σ. With no drift and noise_scale 1 (the
//! consistent preset) the measurement is exactly truth·Exp(ξ).

use nalgebra::Vector3;

use crate::frontend::observations::Odometry;
use crate::graph::io::PoseRecord;
use crate::graph::{SE3, SO3};
use crate::sim::random::{self, Stream};
use crate::sim::rover::Trajectory;
use crate::sim::Scenario;

pub(crate) fn simulate(s: &Scenario, trajectory: &Trajectory, seed: u64) -> Vec<Odometry> {
    let o = &s.odometry;
    let mut rng = random::stream(seed, Stream::Odometry);
    let mut scale = o.scale_error * random::sign(&mut rng);
    let mut yaw_rate = o.yaw_drift_rad_per_m * random::sign(&mut rng);
    let noise = o.sigmas.map(|sigma| sigma * o.noise_scale);
    let drifts = o.scale_error > 0.0
        || o.scale_random_walk_per_sqrt_m > 0.0
        || o.yaw_drift_rad_per_m > 0.0
        || o.yaw_drift_random_walk > 0.0;
    trajectory
        .world_from_body
        .windows(2)
        .enumerate()
        .map(|(k, pair)| {
            let truth = pair[0].between(&pair[1]);
            let distance = truth.translation.norm();
            scale += o.scale_random_walk_per_sqrt_m * distance.sqrt() * random::normal(&mut rng);
            yaw_rate += o.yaw_drift_random_walk * distance.sqrt() * random::normal(&mut rng);
            let drifted = if drifts {
                SE3::new(
                    truth
                        .rotation
                        .compose(&SO3::exp(&Vector3::new(0.0, 0.0, yaw_rate * distance))),
                    truth.translation * (1.0 + scale),
                )
            } else {
                truth
            };
            let measured = drifted.compose(&SE3::exp(&random::tangent6(&mut rng, &noise)));
            Odometry {
                from: k,
                to: k + 1,
                relative: PoseRecord::from(&measured),
                sigmas: o.sigmas,
            }
        })
        .collect()
}
