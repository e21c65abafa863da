//! The back camera's IMU, as the RealSense driver publishes it on `/back/imu`
//! with `unite_imu_method`: gyro and accelerometer together at the gyro rate.
//!
//! Truth comes from the rover's smooth path: the IMU frame is world_from_body(t) ·
//! body_from_imu; its angular velocity (IMU frame) is Log(R(t−h)ᵀ R(t+h)) / 2h and
//! its specific force R(t)ᵀ (p̈(t) + g ẑ), both central differences (h = 1 ms,
//! error O(h²), far below the noise). Measured = truth + bias + white noise, the
//! continuous-time model of Kalibr / the TerraSentia calibration: white noise of
//! density σ gives σ·√rate per sample, a bias random walk of density σ_b gives
//! σ_b·√dt per sample.

use nalgebra::Vector3;

use crate::graph::{SE3, SO3};
use crate::sim::random::{self, Stream};
use crate::sim::rover::RoverPath;
use crate::sim::Scenario;

/// One united IMU sample in the IMU frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ImuSample {
    /// Time since the run started (s).
    pub t: f64,
    /// rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Specific force (m/s²): reads +g up at rest.
    pub linear_acceleration: Vector3<f64>,
}

/// The step of the central differences (s).
const STEP_S: f64 = 1e-3;

/// The noise-free angular velocity and specific force of the IMU at time t.
pub fn true_motion(
    path: &RoverPath,
    body_from_imu: &SE3,
    gravity: f64,
    t: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let h = STEP_S;
    let pose = |t: f64| path.pose_at(t).compose(body_from_imu);
    let (before, now, after) = (pose(t - h), pose(t), pose(t + h));
    let turn = before.rotation.inverse().compose(&after.rotation);
    let angular_velocity = SO3::log(&turn) / (2.0 * h);
    let acceleration = (after.translation - now.translation * 2.0 + before.translation) / (h * h);
    let specific_force = now
        .rotation
        .inverse()
        .act(&(acceleration + Vector3::z() * gravity));
    (angular_velocity, specific_force)
}

/// The samples from t = 0 to `duration_s` at `imu.rate_hz` (deterministic in seed).
pub fn simulate(
    s: &Scenario,
    path: &RoverPath,
    body_from_imu: &SE3,
    duration_s: f64,
    seed: u64,
) -> Vec<ImuSample> {
    let m = &s.imu;
    let mut rng = random::stream(seed, Stream::Imu);
    let dt = 1.0 / m.rate_hz;
    let mut gyro_bias = random::normal3(&mut rng, m.gyro_bias_sd);
    let mut accel_bias = random::normal3(&mut rng, m.accel_bias_sd);
    let gyro_white = m.gyro_noise_density * m.rate_hz.sqrt();
    let accel_white = m.accel_noise_density * m.rate_hz.sqrt();
    let count = (duration_s * m.rate_hz + 1e-9).floor().max(0.0) as usize + 1;
    (0..count)
        .map(|j| {
            let t = j as f64 * dt;
            let (w, f) = true_motion(path, body_from_imu, m.gravity_mps2, t);
            let sample = ImuSample {
                t,
                angular_velocity: w + gyro_bias + random::normal3(&mut rng, gyro_white),
                linear_acceleration: f + accel_bias + random::normal3(&mut rng, accel_white),
            };
            gyro_bias += random::normal3(&mut rng, m.gyro_random_walk * dt.sqrt());
            accel_bias += random::normal3(&mut rng, m.accel_random_walk * dt.sqrt());
            sample
        })
        .collect()
}

/// The gravity observation at every keyframe, read by the frontend
/// ([`crate::frontend::gravity`]) from the same samples a rendered run writes to
/// `/back/imu`, with the accelerometer's noise from the scenario's `[imu]` spec.
pub fn gravity(
    s: &Scenario,
    path: &RoverPath,
    body_from_imu: &SE3,
    stamps: &[f64],
    seed: u64,
) -> Vec<crate::frontend::observations::GravityObservation> {
    use crate::frontend::gravity::{gravity_observations, GravityOptions};
    let m = &s.imu;
    let window_s = 1.0 / s.run.keyframe_rate_hz;
    let duration = stamps.last().copied().unwrap_or(0.0) + window_s;
    let samples: Vec<(f64, Vector3<f64>)> = simulate(s, path, body_from_imu, duration, seed)
        .into_iter()
        .map(|sample| (sample.t, sample.linear_acceleration))
        .collect();
    let options = GravityOptions {
        window_s,
        min_samples: 5,
        white_sd_mps2: m.accel_noise_density * m.rate_hz.sqrt(),
        // The bias as it has wandered by the end of the run.
        bias_sd_mps2: (m.accel_bias_sd.powi(2) + m.accel_random_walk.powi(2) * duration).sqrt(),
        gravity_mps2: m.gravity_mps2,
        max_dynamic_mps2: 1.0,
    };
    gravity_observations(&samples, stamps, &body_from_imu.rotation, &options).0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene::Scene;

    fn quiet(mut s: Scenario) -> Scenario {
        let m = &mut s.imu;
        m.gyro_noise_density = 0.0;
        m.gyro_random_walk = 0.0;
        m.gyro_bias_sd = 0.0;
        m.accel_noise_density = 0.0;
        m.accel_random_walk = 0.0;
        m.accel_bias_sd = 0.0;
        s
    }

    /// Strapdown integration of the noise-free samples (midpoint rule) must
    /// reproduce the path it was differentiated from: an independent check of
    /// both the frames and the signs (gravity, specific force, body rates).
    #[test]
    fn integrating_noise_free_samples_retraces_the_path() {
        let s = quiet(Scenario::preset("conventional").unwrap());
        let scene = Scene::build(&s, 4).unwrap();
        let path = RoverPath::new(&s, &scene, 4).unwrap();
        let body_from_imu = SE3::new(
            SO3::exp(&Vector3::new(0.3, -1.2, 0.5)),
            Vector3::new(-0.25, 0.02, 0.35),
        );
        let samples = simulate(&s, &path, &body_from_imu, 3.0, 4);
        assert_eq!(samples.len(), 601);
        let pose = |t: f64| path.pose_at(t).compose(&body_from_imu);
        let h = 1e-4;
        let start = pose(0.0);
        let mut rotation = start.rotation;
        let mut position = start.translation;
        let mut velocity = (pose(h).translation - pose(-h).translation) / (2.0 * h);
        let g = Vector3::z() * s.imu.gravity_mps2;
        for pair in samples.windows(2) {
            let dt = pair[1].t - pair[0].t;
            let w = (pair[0].angular_velocity + pair[1].angular_velocity) * 0.5;
            let f0 = rotation.act(&pair[0].linear_acceleration) - g;
            let next_rotation = rotation.compose(&SO3::exp(&(w * dt)));
            let f1 = next_rotation.act(&pair[1].linear_acceleration) - g;
            position += velocity * dt + (f0 * 2.0 + f1) * (dt * dt / 6.0);
            velocity += (f0 + f1) * (0.5 * dt);
            rotation = next_rotation;
        }
        let end = pose(3.0);
        let position_error = (position - end.translation).norm();
        let rotation_error = SO3::log(&end.rotation.inverse().compose(&rotation)).norm();
        assert!(position_error < 1e-3, "position off by {position_error} m");
        assert!(
            rotation_error < 1e-4,
            "rotation off by {rotation_error} rad"
        );
    }

    #[test]
    fn at_rest_on_a_level_ground_the_accelerometer_reads_gravity_up() {
        let mut s = quiet(Scenario::preset("consistent").unwrap());
        s.field.slope_deg = 0.0;
        s.rover.lateral_wobble_m = 0.0;
        s.rover.yaw_wobble_deg = 0.0;
        let scene = Scene::build(&s, 1).unwrap();
        let path = RoverPath::new(&s, &scene, 1).unwrap();
        let (w, f) = true_motion(&path, &SE3::identity(), 9.81, 2.0);
        assert!(w.norm() < 1e-9, "{w}");
        assert!((f - Vector3::new(0.0, 0.0, 9.81)).norm() < 1e-6, "{f}");
    }

    #[test]
    fn the_noise_has_the_density_it_was_given() {
        let mut s = quiet(Scenario::preset("consistent").unwrap());
        s.imu.gyro_noise_density = 1e-2;
        let scene = Scene::build(&s, 2).unwrap();
        let path = RoverPath::new(&s, &scene, 2).unwrap();
        let noisy = simulate(&s, &path, &SE3::identity(), 20.0, 2);
        let residuals: Vec<f64> = noisy
            .iter()
            .map(|m| {
                let (w, _) = true_motion(&path, &SE3::identity(), 9.81, m.t);
                m.angular_velocity.x - w.x
            })
            .collect();
        let sd = (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len() as f64).sqrt();
        let want = 1e-2 * 200f64.sqrt();
        assert!((sd / want - 1.0).abs() < 0.05, "sd {sd} vs {want}");
    }
}
