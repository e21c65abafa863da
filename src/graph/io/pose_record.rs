//! `PoseRecord`: how an SE(3) pose is written in rowslam's JSON files.

use serde::{Deserialize, Serialize};

use crate::graph::{SE3, SO3};

/// world_from_body as translation (m) and unit quaternion [w, x, y, z].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    pub translation: [f64; 3],
    pub quaternion: [f64; 4],
}

impl From<&SE3> for PoseRecord {
    fn from(pose: &SE3) -> Self {
        let t = pose.translation;
        PoseRecord {
            translation: [t.x, t.y, t.z],
            quaternion: pose.rotation.to_quaternion(),
        }
    }
}

impl PoseRecord {
    /// The pose; `None` when a number is not finite or the quaternion's norm
    /// is ~0 or overflows.
    pub fn to_se3(&self) -> Option<SE3> {
        let [w, x, y, z] = self.quaternion;
        let norm = (w * w + x * x + y * y + z * z).sqrt();
        let finite = self
            .translation
            .iter()
            .chain(&self.quaternion)
            .all(|v| v.is_finite());
        if !finite || !(norm >= 1e-6 && norm.is_finite()) {
            return None;
        }
        Some(SE3::new(
            SO3::from_quaternion(w / norm, x / norm, y / norm, z / norm),
            nalgebra::Vector3::from(self.translation),
        ))
    }
}
