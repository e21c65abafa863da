//! Measurement generation: what the rover's sensors report as it drives through
//! the scene, with the true stalk behind every detection.
//!
//! - [`rig`]: camera mounts on the body.
//! - [`odometry`]: keyframe-to-keyframe motion (scale error, heading drift, noise).
//! - [`planes`]: front-camera ground plane and corn line.
//! - [`boxes`]: a stem's silhouette box in a side image, and what hides it.
//! - [`detector`]: side-camera boxes, misses, false positives, tracks, labels.
//! - [`features`]: pixel matches inside boxes between side frames.
//! - [`anchors`]: the first-pose prior and headland GNSS.
//! - [`imu`]: the back camera's IMU, and the gravity direction read from it.
//!
//! Each draws from its own random stream, so the components are independent.

pub(crate) mod anchors;
pub(crate) mod boxes;
pub(crate) mod detector;
pub(crate) mod features;
pub(crate) mod imu;
pub(crate) mod odometry;
pub(crate) mod planes;
pub(crate) mod rig;

use super::rover::Trajectory;
use super::scene::Scene;
use super::{Scenario, SimError};
use crate::frontend::observations::Measurements;

/// The measurements of a run and the true stalk id of every detection.
pub(crate) struct Sensed {
    pub measurements: Measurements,
    pub detection_stalks: Vec<Option<u64>>,
}

/// Everything the sensors report along `trajectory` (world frame before the offset).
pub(crate) fn measure(
    s: &Scenario,
    scene: &Scene,
    trajectory: &Trajectory,
    seed: u64,
) -> Result<Sensed, SimError> {
    let rig = rig::Rig::new(s)?;
    let odometry = odometry::simulate(s, trajectory, seed);
    let (ground_planes, corn_lines) = planes::simulate(s, scene, trajectory, &rig, seed)?;
    let detected = detector::simulate(s, scene, trajectory, &rig, seed);
    let matches = features::simulate(s, scene, trajectory, &rig, &detected, seed);
    let first_pose = anchors::first_pose(s, trajectory, seed);
    let gnss = anchors::gnss(s, trajectory, seed);
    let path = super::rover::RoverPath::new(s, scene, seed)?;
    let gravity = imu::gravity(s, &path, &rig.body_from_back, &trajectory.stamps, seed);
    Ok(Sensed {
        measurements: Measurements {
            front: rig.front,
            sides: rig.sides,
            keyframe_stamps: trajectory.stamps.clone(),
            first_pose,
            odometry,
            ground_planes,
            corn_lines,
            detections: detected.detections,
            matches,
            gnss,
            gravity,
        },
        detection_stalks: detected.labels,
    })
}
