//! The rover's true trajectory: world_from_body at any time, sampled at keyframes.
//!
//! The rover drives at `run.speed_mps` from x = −headland to x = length + headland
//! (m), from t = 0; keyframes every 1/`keyframe_rate_hz` s. Its path is the row
//! centre line plus a sinusoidal lateral wobble; its heading is the path tangent
//! plus a yaw wobble (rad). The body origin is on the ground, body z along the
//! ground normal there (roll and pitch from the ground gradient), body x the heading
//! projected onto the ground tangent plane. [`RoverPath`] is that motion as a smooth
//! function of time, so rendered frames and the IMU can sample it between keyframes.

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

/// The rover's motion through one scene: world_from_body(t), smooth in t.
#[derive(Clone, Debug)]
pub struct RoverPath<'a> {
    scene: &'a Scene,
    start_x: f64,
    speed: f64,
    lateral_wobble: f64,
    lateral_phase: f64,
    w_lateral: f64,
    yaw_amplitude: f64,
    yaw_phase: f64,
    w_yaw: f64,
}

impl<'a> RoverPath<'a> {
    /// The path of `scenario` through `scene` (deterministic in `seed`); the
    /// scenario is validated first.
    pub fn new(scenario: &Scenario, scene: &'a Scene, seed: u64) -> Result<Self, SimError> {
        scenario.validate()?;
        let (run, rover) = (&scenario.run, &scenario.rover);
        let mut rng = random::stream(seed, Stream::Rover);
        let tau = std::f64::consts::TAU;
        Ok(RoverPath {
            scene,
            start_x: -run.headland_m,
            speed: run.speed_mps,
            lateral_wobble: rover.lateral_wobble_m,
            lateral_phase: random::uniform(&mut rng, 0.0, tau),
            w_lateral: tau / rover.lateral_period_s,
            yaw_phase: random::uniform(&mut rng, 0.0, tau),
            w_yaw: tau / rover.yaw_period_s,
            yaw_amplitude: rover.yaw_wobble_deg.to_radians(),
        })
    }

    /// world_from_body at time t (s).
    pub fn pose_at(&self, t: f64) -> SE3 {
        let scene = self.scene;
        let x = self.start_x + self.speed * t;
        let lateral = self.w_lateral * t + self.lateral_phase;
        let y = scene.centre.y(x) + self.lateral_wobble * lateral.sin();
        let dy_dx = scene.centre.slope(x)
            + self.lateral_wobble * self.w_lateral * lateral.cos() / self.speed;
        let yaw = dy_dx.atan() + self.yaw_amplitude * (self.w_yaw * t + self.yaw_phase).sin();
        body_pose(scene, x, y, yaw)
    }
}

/// Drives the rover through `scene` (deterministic in `seed`); the scenario is
/// validated first.
pub fn drive(scenario: &Scenario, scene: &Scene, seed: u64) -> Result<Trajectory, SimError> {
    let path = RoverPath::new(scenario, scene, seed)?;
    let n = scenario.keyframe_count();
    let mut stamps = Vec::with_capacity(n);
    let mut poses = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 / scenario.run.keyframe_rate_hz;
        let pose = path.pose_at(t);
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
