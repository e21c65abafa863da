//! The world frame of a field run: local ENU (x east, y north, z up) at the
//! first GNSS fix or a given origin. The odometry's own frame starts wherever
//! the rover was switched on, so the first pose is placed from the data: level
//! by the accelerometer's up at the first keyframe, heading and position by the
//! GNSS fixes over the first metres (a 2-D rigid fit of the levelled odometry
//! track to them, Umeyama 1991 without scale). The GNSS fixes go to their
//! nearest keyframe, their σ grown by the motion between the two stamps.

use nalgebra::{Rotation3, Vector3};

use crate::bag::cdr::NavSatFix;
use crate::frontend::observations::{GnssFix, GravityObservation, PosePrior};
use crate::geo::GeoOrigin;
use crate::graph::io::PoseRecord;
use crate::graph::{SE3, SO3};

/// A fix is its keyframe's when their stamps are this close (s).
const MAX_FIX_GAP_S: f64 = 0.5;
/// The heading comes from the fixes over this much of the first travel (m)...
const HEADING_TRAVEL_M: f64 = 10.0;
/// ...when they spread over at least this (m RMS about their mean).
const MIN_HEADING_SPREAD_M: f64 = 0.5;
/// σ of a fix whose covariance is unknown (m).
const UNKNOWN_FIX_SIGMA_M: f64 = 0.05;

/// One GNSS fix as recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Fix {
    pub t: f64,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub sigma: f64,
}

impl Fix {
    /// A fix with a position (status ≥ 0); σ from its horizontal covariance.
    pub fn of(f: &NavSatFix) -> Option<Fix> {
        let finite = [f.latitude, f.longitude, f.altitude]
            .iter()
            .all(|v| v.is_finite());
        if f.status < 0 || !finite {
            return None;
        }
        let var = 0.5 * (f.position_covariance[0] + f.position_covariance[4]);
        let sigma = if f.position_covariance_type > 0 && var > 0.0 {
            var.sqrt()
        } else {
            UNKNOWN_FIX_SIGMA_M
        };
        let t = f.header.stamp.seconds();
        Some(Fix {
            t,
            latitude: f.latitude,
            longitude: f.longitude,
            altitude: f.altitude,
            sigma,
        })
    }
}

/// The first pose's prior, the fixes at their keyframes, and the origin.
pub(super) struct Placed {
    pub first_pose: PosePrior,
    pub gnss: Vec<GnssFix>,
    pub origin: Option<GeoOrigin>,
    /// How many fixes the heading was fitted to (0: none could tell it).
    pub heading_fixes: usize,
}

/// Places `chain` (odom_from_body at the keyframes, stamps in s) in the world.
pub(super) fn place(
    chain: &[SE3],
    stamps: &[f64],
    fixes: &[Fix],
    gravity: &[GravityObservation],
    origin: Option<GeoOrigin>,
) -> Placed {
    let origin = origin.or_else(|| {
        fixes.first().map(|f| GeoOrigin {
            latitude_deg: f.latitude,
            longitude_deg: f.longitude,
            altitude_m: f.altitude,
        })
    });
    let gnss = fixes_at_keyframes(chain, stamps, fixes, origin.as_ref());

    // Level the first keyframe by the accelerometer's up (its nearest one).
    let first = chain.first().copied().unwrap_or_else(SE3::identity);
    let (up_body, sigma_tilt) = gravity
        .iter()
        .min_by_key(|g| g.keyframe)
        .and_then(|g| {
            let to_first = first
                .rotation
                .inverse()
                .compose(&chain.get(g.keyframe)?.rotation);
            Some((to_first.act(&g.up), g.sigma))
        })
        .unwrap_or((Vector3::z(), 0.05));
    let level = Rotation3::rotation_between(&up_body, &Vector3::z())
        .map(|r| SO3::from_matrix_unchecked(r.into_inner()))
        .unwrap_or_else(SO3::identity);
    // The chain in the levelled frame of the first keyframe.
    let levelled: Vec<Vector3<f64>> = chain
        .iter()
        .map(|p| level.act(&first.between(p).translation))
        .collect();
    let mut travelled = vec![0.0; chain.len()];
    for i in 1..chain.len() {
        travelled[i] = travelled[i - 1] + (levelled[i] - levelled[i - 1]).norm();
    }
    let early: Vec<&GnssFix> = gnss
        .iter()
        .filter(|f| {
            travelled
                .get(f.keyframe)
                .is_some_and(|d| *d <= HEADING_TRAVEL_M)
        })
        .collect();
    let (yaw, sigma_yaw, position, sigma_position, heading_fixes) = heading(&early, &levelled)
        .unwrap_or_else(|| match gnss.first() {
            // One fix: the position, but no heading.
            Some(f) => (0.0, 1.0, f.position - levelled[f.keyframe], f.sigma, 0),
            // No fix: the world is the levelled start (a gauge, held tight).
            None => (0.0, 0.01, Vector3::zeros(), 0.01, 0),
        });
    let rotation = SO3::exp(&Vector3::new(0.0, 0.0, yaw)).compose(&level);
    let first_pose = PosePrior {
        world_from_body: PoseRecord::from(&SE3::new(rotation, position)),
        sigmas: [
            sigma_tilt,
            sigma_tilt,
            sigma_yaw,
            sigma_position,
            sigma_position,
            sigma_position,
        ],
    };
    Placed {
        first_pose,
        gnss,
        origin,
        heading_fixes,
    }
}

/// Each fix at its nearest keyframe, in ENU, σ grown by the travel between.
fn fixes_at_keyframes(
    chain: &[SE3],
    stamps: &[f64],
    fixes: &[Fix],
    origin: Option<&GeoOrigin>,
) -> Vec<GnssFix> {
    let Some(origin) = origin else {
        return Vec::new();
    };
    let mut out: Vec<GnssFix> = Vec::new();
    for f in fixes {
        let i = stamps.partition_point(|s| *s < f.t);
        let Some(k) = [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter(|&j| j < stamps.len())
            .min_by(|&a, &b| (stamps[a] - f.t).abs().total_cmp(&(stamps[b] - f.t).abs()))
        else {
            continue;
        };
        let gap = (stamps[k] - f.t).abs();
        if gap > MAX_FIX_GAP_S || out.iter().any(|o| o.keyframe == k) {
            continue;
        }
        let speed = speed_at(chain, stamps, k);
        out.push(GnssFix {
            keyframe: k,
            position: origin.to_enu(f.latitude, f.longitude, f.altitude),
            sigma: (f.sigma.powi(2) + (speed * gap).powi(2)).sqrt(),
        });
    }
    out
}

/// The odometry's speed (m/s) over the keyframes around `k`.
fn speed_at(chain: &[SE3], stamps: &[f64], k: usize) -> f64 {
    let (a, b) = (k.saturating_sub(1), (k + 1).min(chain.len() - 1));
    let dt = stamps[b] - stamps[a];
    if dt > 0.0 {
        (chain[b].translation - chain[a].translation).norm() / dt
    } else {
        0.0
    }
}

/// The yaw, its σ, the first keyframe's position and its σ from a 2-D rigid fit
/// of the levelled track to the fixes; `None` when they do not spread enough.
fn heading(
    fixes: &[&GnssFix],
    levelled: &[Vector3<f64>],
) -> Option<(f64, f64, Vector3<f64>, f64, usize)> {
    let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = fixes
        .iter()
        .filter_map(|f| Some((*levelled.get(f.keyframe)?, f.position)))
        .collect();
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let mean_q = pairs.iter().map(|p| p.0).sum::<Vector3<f64>>() / n;
    let mean_f = pairs.iter().map(|p| p.1).sum::<Vector3<f64>>() / n;
    let (mut dot, mut cross, mut spread2) = (0.0, 0.0, 0.0);
    for (q, f) in &pairs {
        let (q, f) = (q - mean_q, f - mean_f);
        dot += q.x * f.x + q.y * f.y;
        cross += q.x * f.y - q.y * f.x;
        spread2 += q.x * q.x + q.y * q.y;
    }
    let spread = (spread2 / n).sqrt();
    if spread < MIN_HEADING_SPREAD_M {
        return None;
    }
    let yaw = cross.atan2(dot);
    let rz = SO3::exp(&Vector3::new(0.0, 0.0, yaw));
    let position = mean_f - rz.act(&mean_q);
    let sigma = fixes.iter().map(|f| f.sigma).sum::<f64>() / fixes.len() as f64;
    Some((
        yaw,
        sigma / spread2.sqrt(),
        position,
        sigma / n.sqrt(),
        pairs.len(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A track driven north-east (yaw 40°) from (3, −2, 1) on a level start: the
    /// fixes give back the heading and the position; the up is taken as is.
    #[test]
    fn the_fixes_give_the_heading_and_the_start() {
        let yaw = 40f64.to_radians();
        let start = Vector3::new(3.0, -2.0, 1.0);
        let origin = GeoOrigin {
            latitude_deg: 44.97,
            longitude_deg: -93.18,
            altitude_m: 290.0,
        };
        let (mut chain, mut stamps, mut fixes) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..200 {
            let x = 0.05 * i as f64;
            chain.push(SE3::new(SO3::identity(), Vector3::new(x, 0.0, 0.0)));
            stamps.push(100.0 + 0.2 * i as f64);
            if i % 5 == 0 {
                let p =
                    start + SO3::exp(&Vector3::new(0.0, 0.0, yaw)).act(&Vector3::new(x, 0.0, 0.0));
                let (lat, lon, alt) = origin.to_geodetic(&p);
                fixes.push(Fix {
                    t: 100.0 + 0.2 * i as f64,
                    latitude: lat,
                    longitude: lon,
                    altitude: alt,
                    sigma: 0.02,
                });
            }
        }
        let placed = place(&chain, &stamps, &fixes, &[], Some(origin));
        let pose = placed.first_pose.world_from_body.to_se3().unwrap();
        assert!(
            (pose.translation - start).norm() < 1e-6,
            "{:?}",
            pose.translation
        );
        let heading = pose.rotation.act(&Vector3::x());
        assert!((heading.y.atan2(heading.x) - yaw).abs() < 1e-6);
        assert_eq!(placed.gnss.len(), 40);
        assert!(placed.heading_fixes >= 10);
        assert!(placed.first_pose.sigmas[2] < 0.01);
        // Without fixes the start is the world's origin, held as a gauge.
        let alone = place(&chain, &stamps, &[], &[], None);
        assert!(alone.origin.is_none() && alone.gnss.is_empty());
    }
}
