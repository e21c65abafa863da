//! Keyframes from the odometry: the odometry pose at any stamp (interpolated on
//! SE(3) between its messages), keyframes where the rover has moved far enough,
//! and the relative motion between consecutive keyframes with its covariance.

use crate::frontend::observations::Odometry;
use crate::graph::io::PoseRecord;
use crate::graph::SE3;

/// One odometry message: odom_from_body and its pose covariance's diagonal in
/// our tangent order (ω x, y, z, then ρ x, y, z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdomSample {
    pub t_ns: u64,
    pub pose: SE3,
    pub variances: [f64; 6],
}

/// The odometry as a function of time, over its messages (sorted by stamp).
#[derive(Clone, Debug, Default)]
pub struct OdomTrack {
    samples: Vec<OdomSample>,
}

impl OdomTrack {
    /// From messages in any order; equal stamps keep the first.
    pub fn new(mut samples: Vec<OdomSample>) -> OdomTrack {
        samples.sort_by_key(|s| s.t_ns);
        samples.dedup_by_key(|s| s.t_ns);
        OdomTrack { samples }
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The pose and covariance diagonal at `t_ns`, between the two messages
    /// around it (geodesic on SE(3), variances linear); `None` outside them.
    pub fn at(&self, t_ns: u64) -> Option<(SE3, [f64; 6])> {
        let i = self.samples.partition_point(|s| s.t_ns < t_ns);
        let after = self.samples.get(i)?;
        if after.t_ns == t_ns {
            return Some((after.pose, after.variances));
        }
        let before = self.samples.get(i.checked_sub(1)?)?;
        let f = (t_ns - before.t_ns) as f64 / (after.t_ns - before.t_ns) as f64;
        let step = before.pose.between(&after.pose).log() * f;
        let pose = before.pose.compose(&SE3::exp(&step));
        let variances = std::array::from_fn(|k| {
            before.variances[k] + f * (after.variances[k] - before.variances[k])
        });
        Some((pose, variances))
    }
}

/// When a keyframe is taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyframeRule {
    /// Travel since the last keyframe (m).
    pub distance_m: f64,
    /// Or rotation since the last keyframe (rad).
    pub rotation_rad: f64,
}

/// The candidate stamps (sorted) kept as keyframes: the first the odometry
/// covers, then each one the rover reaches having moved `distance_m` or turned
/// `rotation_rad` since the last keyframe.
pub fn choose_keyframes(track: &OdomTrack, candidates: &[u64], rule: &KeyframeRule) -> Vec<u64> {
    let mut out = Vec::new();
    let mut last: Option<SE3> = None;
    for &t in candidates {
        let Some((pose, _)) = track.at(t) else {
            continue;
        };
        let take = match &last {
            None => true,
            Some(l) => {
                let step = l.between(&pose);
                step.translation.norm() >= rule.distance_m
                    || step.rotation.log().norm() >= rule.rotation_rad
            }
        };
        if take {
            out.push(t);
            last = Some(pose);
        }
    }
    out
}

/// Fewest σ an odometry step is given, per tangent component: a step whose
/// recorded covariance does not grow (a constant or zero covariance) gets the
/// per-5 cm σ of the design's odometry (0.7 mrad, 1 mm), scaled by √(distance).
const DEFAULT_STEP_SIGMAS: [f64; 6] = [7e-4, 7e-4, 7e-4, 1e-3, 1e-3, 1e-3];
const DEFAULT_STEP_M: f64 = 0.05;

/// The relative motion between consecutive keyframes. The covariance of a step
/// is the growth of the recorded (accumulated) covariance over it, as odometry
/// such as RTAB-Map's reports it; where it does not grow, [`DEFAULT_STEP_SIGMAS`].
pub fn odometry_steps(track: &OdomTrack, keyframes: &[u64]) -> Vec<Odometry> {
    let states: Vec<(SE3, [f64; 6])> = keyframes.iter().filter_map(|t| track.at(*t)).collect();
    states
        .windows(2)
        .enumerate()
        .map(|(i, w)| {
            let relative = w[0].0.between(&w[1].0);
            let scale = (relative.translation.norm() / DEFAULT_STEP_M)
                .max(1e-3)
                .sqrt();
            let sigmas = std::array::from_fn(|k| {
                let grown = w[1].1[k] - w[0].1[k];
                if grown > 0.0 && grown.is_finite() {
                    grown.sqrt()
                } else {
                    DEFAULT_STEP_SIGMAS[k] * scale
                }
            });
            Odometry {
                from: i,
                to: i + 1,
                relative: PoseRecord::from(&relative),
                sigmas,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::SO3;
    use nalgebra::Vector3;

    fn pose(x: f64, yaw: f64) -> SE3 {
        SE3::new(
            SO3::exp(&Vector3::new(0.0, 0.0, yaw)),
            Vector3::new(x, 0.0, 0.0),
        )
    }

    #[test]
    fn interpolation_runs_along_the_geodesic_and_keyframes_follow_the_travel() {
        let track = OdomTrack::new(vec![
            OdomSample {
                t_ns: 1_000,
                pose: pose(0.0, 0.0),
                variances: [0.0; 6],
            },
            OdomSample {
                t_ns: 2_000,
                pose: pose(0.1, 0.2),
                variances: [1e-6; 6],
            },
        ]);
        let (mid, var) = track.at(1_500).unwrap();
        let want = pose(0.0, 0.0).compose(&SE3::exp(&(pose(0.1, 0.2).log() * 0.5)));
        assert!((mid.log() - want.log()).norm() < 1e-12);
        assert!((var[3] - 5e-7).abs() < 1e-18);
        assert!(track.at(999).is_none() && track.at(2_001).is_none());
        let stamps: Vec<u64> = (0..=20).map(|i| 1_000 + 50 * i).collect();
        let rule = KeyframeRule {
            distance_m: 0.03,
            rotation_rad: 1.0,
        };
        let kf = choose_keyframes(&track, &stamps, &rule);
        // 0.1 m over 20 stamps: one keyframe per 0.03 m of travel or more.
        assert_eq!(kf.first(), Some(&1_000));
        assert!(kf.len() == 4, "{kf:?}");
        let steps = odometry_steps(&track, &kf);
        assert_eq!(steps.len(), 3);
        let composed = steps.iter().fold(SE3::identity(), |acc, s| {
            acc.compose(&s.relative.to_se3().unwrap())
        });
        let (last, _) = track.at(*kf.last().unwrap()).unwrap();
        assert!((composed.log() - last.log()).norm() < 1e-9);
    }
}
