//! The measurements that tie the map to the world: the first-pose prior and the
//! headland GNSS fixes.
//!
//! Prior: truth·Exp(ξ) at keyframe 0, ξ ~ N(0, diag(σ²)) on the tangent (ω rad, ρ m).
//! GNSS: the body origin + N(0, σ²) per axis (m), at the first keyframe of each fix
//! epoch (1/rate_hz s), only while the rover is outside the row (x < 0 or
//! x > length, before the offset).

use crate::frontend::observations::{GnssFix, PosePrior};
use crate::graph::io::PoseRecord;
use crate::graph::SE3;
use crate::sim::random::{self, Stream};
use crate::sim::rover::Trajectory;
use crate::sim::Scenario;

pub(crate) fn first_pose(s: &Scenario, trajectory: &Trajectory, seed: u64) -> PosePrior {
    let mut rng = random::stream(seed, Stream::Prior);
    let sigmas = s.prior.sigmas;
    let truth = trajectory
        .world_from_body
        .first()
        .copied()
        .unwrap_or_else(SE3::identity);
    let prior = truth.compose(&SE3::exp(&random::tangent6(&mut rng, &sigmas)));
    PosePrior {
        world_from_body: PoseRecord::from(&prior),
        sigmas,
    }
}

pub(crate) fn gnss(s: &Scenario, trajectory: &Trajectory, seed: u64) -> Vec<GnssFix> {
    let mut rng = random::stream(seed, Stream::Gnss);
    let sigma = s.gnss.sigma_m;
    let mut fixes = Vec::new();
    let mut last_epoch = None;
    for (k, (t, pose)) in trajectory
        .stamps
        .iter()
        .zip(&trajectory.world_from_body)
        .enumerate()
    {
        let epoch = (t * s.gnss.rate_hz + 1e-9).floor() as i64;
        let new_epoch = last_epoch != Some(epoch);
        last_epoch = Some(epoch);
        let x = pose.translation.x;
        let outside = x < 0.0 || x > s.run.length_m;
        if new_epoch && outside {
            fixes.push(GnssFix {
                keyframe: k,
                position: pose.translation + random::normal3(&mut rng, sigma),
                sigma,
            });
        }
    }
    fixes
}
