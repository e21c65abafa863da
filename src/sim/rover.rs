//! The rover's true trajectory: world_from_body at every keyframe.
//!
//! The rover drives at `run.speed_mps` from x = −headland to x = length + headland
//! (m), keyframes every 1/`keyframe_rate_hz` s from t = 0. Its path is the row
//! centre line plus a sinusoidal lateral wobble; its heading is the path tangent
//! plus a yaw wobble (rad). The body origin is on the ground, body z along the
//! ground normal there (roll and pitch from the ground gradient), body x the heading
//! projected onto the ground tangent plane.

use nalgebra::{Matrix3, Vector3};

use super::random::{self, Stream};
use super::scene::Scene;
use super::{Scenario, SimError};
use crate::graph::io::PoseRecord;
use crate::graph::{SE3, SO3};

/// Keyframe stamps (s) and true poses, index = keyframe.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    pub stamps: Vec<f64>,
    pub world_from_body: Vec<SE3>,
}

/// Drives the rover through `scene` (deterministic in `seed`); the scenario is
/// validated first.
pub fn drive(scenario: &Scenario, scene: &Scene, seed: u64) -> Result<Trajectory, SimError> {
    scenario.validate()?;
    let (run, rover) = (&scenario.run, &scenario.rover);
    let mut rng = random::stream(seed, Stream::Rover);
    let tau = std::f64::consts::TAU;
    let lateral_phase = random::uniform(&mut rng, 0.0, tau);
    let yaw_phase = random::uniform(&mut rng, 0.0, tau);
    let w_lateral = tau / rover.lateral_period_s;
    let w_yaw = tau / rover.yaw_period_s;
    let yaw_amplitude = rover.yaw_wobble_deg.to_radians();

    let n = scenario.keyframe_count();
    let mut stamps = Vec::with_capacity(n);
    let mut poses = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 / run.keyframe_rate_hz;
        let x = -run.headland_m + run.speed_mps * t;
        let y = scene.centre.y(x) + rover.lateral_wobble_m * (w_lateral * t + lateral_phase).sin();
        let dy_dx = scene.centre.slope(x)
            + rover.lateral_wobble_m * w_lateral * (w_lateral * t + lateral_phase).cos()
                / run.speed_mps;
        let yaw = dy_dx.atan() + yaw_amplitude * (w_yaw * t + yaw_phase).sin();
        let pose = body_pose(scene, x, y, yaw);
        // The poses the sensors use are exactly those the truth file records.
        let recorded = PoseRecord::from(&pose).to_se3().unwrap_or(pose);
        stamps.push(t);
        poses.push(recorded);
    }
    Ok(Trajectory {
        stamps,
        world_from_body: poses,
    })
}

/// The body on the ground at (x, y) heading `yaw` (rad from +x toward +y).
fn body_pose(scene: &Scene, x: f64, y: f64, yaw: f64) -> SE3 {
    let up = scene.ground.normal(x, y);
    let heading = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let forward = (heading - up * heading.dot(&up))
        .try_normalize(1e-12)
        .unwrap_or(heading);
    let left = up.cross(&forward);
    let rotation = Matrix3::from_columns(&[forward, left, up]);
    SE3::new(
        SO3::from_matrix_unchecked(rotation),
        scene.ground.point(x, y),
    )
}
