//! Gravity observations from an accelerometer: the "up" direction in the body
//! frame at each keyframe, for the `gravity` factor (roll and pitch).
//!
//! A rover creeping along a row at 0.3 m/s accelerates by about 0.01 m/s², a
//! thousandth of g, so the specific force averaged over a short window around a
//! keyframe points up to within the accelerometer's noise: levelling, as an
//! inertial system initializes its attitude (Groves, "Principles of GNSS,
//! Inertial, and Multisensor Integrated Navigation Systems", 2nd ed., 2013, §5.6).
//! Each window's 1-σ is the sensor's white noise over the count of samples, or
//! the samples' own scatter across gravity where that is clearly larger
//! (vibration shows there), with the bias added: the bias does not average out,
//! and it tilts every window alike.

use nalgebra::Vector3;

use super::observations::GravityObservation;
use crate::graph::SO3;

/// The samples' own scatter replaces the sensor's white noise once it exceeds
/// it this many times in variance: vibration. (Over 2(n − 1) components the
/// scatter of white noise alone has a relative sd of 1/√(n − 1), 23 % at 20
/// samples, so twice the spec is four of those out.)
const VIBRATION: f64 = 2.0;

/// How the accelerometer is read into gravity observations.
#[derive(Clone, Debug, PartialEq)]
pub struct GravityOptions {
    /// Length of the window centred on each keyframe (s). Windows of neighbouring
    /// keyframes should not overlap, so the observations' noise is independent.
    pub window_s: f64,
    /// Windows with fewer samples give no observation.
    pub min_samples: usize,
    /// The accelerometer's white noise per sample, 1-σ per axis (m/s²).
    pub white_sd_mps2: f64,
    /// Its bias over the run, 1-σ per axis (m/s²).
    pub bias_sd_mps2: f64,
    /// Local gravity (m/s²).
    pub gravity_mps2: f64,
    /// Windows whose mean specific force differs from gravity by more than this
    /// (m/s²) are accelerating too hard to tell up from the push; they are skipped.
    pub max_dynamic_mps2: f64,
}

/// A window whose mean specific force is unlike gravity.
#[derive(Debug, Clone, PartialEq)]
pub struct SkippedWindow {
    pub keyframe: usize,
    pub samples: usize,
    pub magnitude_mps2: f64,
}

/// One observation per keyframe whose window holds enough samples of about g.
///
/// `samples` are (time s, specific force m/s² in the IMU frame), sorted by time,
/// on the keyframes' clock; `body_from_imu` is the IMU's mounting. Returns the
/// observations and the windows left out.
pub fn gravity_observations(
    samples: &[(f64, Vector3<f64>)],
    keyframe_stamps: &[f64],
    body_from_imu: &SO3,
    options: &GravityOptions,
) -> (Vec<GravityObservation>, Vec<SkippedWindow>) {
    let mut observations = Vec::new();
    let mut skipped = Vec::new();
    let half = options.window_s / 2.0;
    for (keyframe, &t) in keyframe_stamps.iter().enumerate() {
        let from = samples.partition_point(|s| s.0 < t - half);
        let to = samples.partition_point(|s| s.0 < t + half);
        let window = &samples[from..to];
        let n = window.len();
        if n < options.min_samples.max(2) {
            continue;
        }
        let mean = window.iter().map(|s| s.1).sum::<Vector3<f64>>() / n as f64;
        let magnitude = mean.norm();
        if !magnitude.is_finite()
            || (magnitude - options.gravity_mps2).abs() > options.max_dynamic_mps2
        {
            skipped.push(SkippedWindow {
                keyframe,
                samples: n,
                magnitude_mps2: magnitude,
            });
            continue;
        }
        let up = mean / magnitude;
        // Scatter across gravity, per axis: the two components that tilt `up`.
        let across: f64 = window
            .iter()
            .map(|s| {
                let e = s.1 - mean;
                (e - up * up.dot(&e)).norm_squared()
            })
            .sum::<f64>()
            / (2.0 * (n - 1) as f64);
        let white = options.white_sd_mps2.powi(2);
        let per_sample = if across > VIBRATION * white {
            across
        } else {
            white
        };
        let sigma = (per_sample / n as f64 + options.bias_sd_mps2.powi(2)).sqrt() / magnitude;
        observations.push(GravityObservation {
            keyframe,
            up: body_from_imu.act(&up),
            sigma,
        });
    }
    (observations, skipped)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn options() -> GravityOptions {
        GravityOptions {
            window_s: 0.1,
            min_samples: 5,
            white_sd_mps2: 0.2,
            bias_sd_mps2: 0.0,
            gravity_mps2: 9.81,
            max_dynamic_mps2: 1.0,
        }
    }

    /// A level IMU turned by `mount` in the body, read at 200 Hz with white
    /// noise: each keyframe's up is the body's ẑ within its own σ, and the
    /// normalised errors have the variance of a 2-D standard normal.
    #[test]
    fn up_is_the_bodys_z_within_the_reported_sigma() {
        let mount = SO3::exp(&Vector3::new(0.4, -1.1, 2.0));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        let truth_in_imu = mount.inverse().act(&(Vector3::z() * 9.81));
        let samples: Vec<(f64, Vector3<f64>)> = (0..20_000)
            .map(|j| {
                let noise = Vector3::new(normal(), normal(), normal()) * 0.2;
                ((j as f64 + 0.5) / 200.0, truth_in_imu + noise)
            })
            .collect();
        let stamps: Vec<f64> = (0..600).map(|k| 0.05 + k as f64 / 6.0).collect();
        let (obs, skipped) = gravity_observations(&samples, &stamps, &mount, &options());
        assert!(skipped.is_empty());
        assert_eq!(obs.len(), 600);
        let mut chi2 = 0.0;
        for o in &obs {
            // 20 samples of 0.2 m/s²: σ ≈ 0.2/√20/9.81 = 4.6 mrad.
            assert!(
                (o.sigma - 0.2 / 20f64.sqrt() / 9.81).abs() < 1.5e-3,
                "{}",
                o.sigma
            );
            let tilt = o.up.cross(&Vector3::z()).norm();
            chi2 += (tilt / o.sigma).powi(2);
        }
        let mean = chi2 / obs.len() as f64;
        assert!((mean - 2.0).abs() < 0.3, "mean χ² {mean}, expected 2");
    }

    /// Windows with too few samples give nothing; a window pushed hard is skipped
    /// and reported; a vibrating one takes its own scatter; the bias is added to
    /// every σ.
    #[test]
    fn sparse_accelerating_or_vibrating_windows() {
        let mut samples = Vec::new();
        for j in 0..100 {
            let t = (j as f64 + 0.5) / 200.0;
            let push = if t > 0.2 && t < 0.35 {
                Vector3::x() * 5.0
            } else if t > 0.35 {
                Vector3::y() * if j % 2 == 0 { 1.0 } else { -1.0 }
            } else {
                Vector3::zeros()
            };
            samples.push((t, Vector3::z() * 9.81 + push));
        }
        let stamps = [0.1, 0.3, 0.4, 2.0];
        let mut o = options();
        o.bias_sd_mps2 = 0.03;
        let (obs, skipped) = gravity_observations(&samples, &stamps, &SO3::identity(), &o);
        assert_eq!(obs.len(), 2);
        assert_eq!(obs[0].keyframe, 0);
        assert!((obs[0].up - Vector3::z()).norm() < 1e-12);
        let expected = (0.2f64.powi(2) / 20.0 + 0.03f64.powi(2)).sqrt() / 9.81;
        assert!((obs[0].sigma - expected).abs() < 1e-12, "{}", obs[0].sigma);
        // ±1 m/s² across gravity: a per-axis scatter of 20/(2·19) (m/s²)².
        assert_eq!(obs[1].keyframe, 2);
        assert!((obs[1].up - Vector3::z()).norm() < 1e-12);
        let expected = (20.0 / 38.0 / 20.0 + 0.03f64.powi(2)).sqrt() / 9.81;
        assert!((obs[1].sigma - expected).abs() < 1e-12, "{}", obs[1].sigma);
        assert_eq!(skipped.len(), 1);
        assert_eq!(skipped[0].keyframe, 1);
        assert_eq!(skipped[0].samples, 20);
        assert!((skipped[0].magnitude_mps2 - (9.81f64.powi(2) + 25.0).sqrt()).abs() < 1e-9);
    }
}
