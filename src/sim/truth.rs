//! `Truth`: what really was in a simulated field run (`RUN/truth.json`).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::frontend::observations::Odometry;
pub use crate::geo::GeoOrigin;
use crate::graph::io::PoseRecord;

pub const TRUTH_FORMAT: &str = "rowslam-truth";
pub const TRUTH_VERSION: u32 = 1;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    pub format: String,
    pub version: u32,
    /// Where the local ENU frame (x east, y north, z up) sits on the globe.
    pub origin: GeoOrigin,
    pub row_spacing_m: f64,
    pub stalks: Vec<TrueStalk>,
    /// world_from_body at each keyframe, index = keyframe.
    pub trajectory: Vec<PoseRecord>,
    /// The true stalk ID of every detection (index = detection id); `None` for a
    /// false positive (a weed stem, a leaf).
    pub detection_stalks: Vec<Option<u64>>,
    /// The keyframe of every detection (index = detection id), so "seen in ≥ 2
    /// frames" counts boxes the graph left out (tracks of one box).
    #[serde(default)]
    pub detection_keyframes: Vec<usize>,
    /// The seed the run was simulated with (the scene is rebuilt from it and
    /// `scenario.toml`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The odometry's true scale error: its path length over the true path
    /// length between the same keyframes, less 1 (+0.015: it reads 1.5 % long).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub odometry_scale_error: Option<f64>,
    /// Rendered runs: world_from_body at every camera frame of the bag.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frames: Vec<TrueFrame>,
    /// Rendered runs: every box the simulated detector published on
    /// `/<side>/detections`, with the true stalk it came from.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub side_detections: Vec<TrueDetection>,
    /// A map made from a bag (`rowslam map`): the true stalks its keyframes
    /// show, by the truth boxes (on ≥ 2 keyframes). Without it, "seen" is read
    /// from the detections' labels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seen_stalks: Option<Vec<u64>>,
}

/// One box of a rendered run's detections topic and the stalk it came from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrueDetection {
    pub stamp_ns: u64,
    /// Index into the run's side cameras.
    pub camera: usize,
    pub track: u64,
    pub bbox: [f64; 4],
    /// `None` for a false positive (a weed stem).
    pub stalk: Option<u64>,
}

/// The true body pose at one rendered frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrueFrame {
    /// The frame's ROS stamp (ns), as in the bag's headers.
    pub stamp_ns: u64,
    pub world_from_body: PoseRecord,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrueStalk {
    pub id: u64,
    /// −1: the row on the rover's right (y < 0 at the start), +1: on its left.
    pub row: i32,
    /// Where the stalk axis meets the ground (m, world).
    pub ground_point: Vector3<f64>,
    pub diameter_m: f64,
    pub height_m: f64,
    /// Lean from the local vertical (rad) and the direction it leans toward
    /// (rad, from +x toward +y).
    pub lean_rad: f64,
    pub lean_azimuth_rad: f64,
}

impl Truth {
    /// Σ‖t_odometry‖ / Σ‖t_true‖ − 1 over the odometry records; `None` without any
    /// (or with no true motion between them).
    pub fn odometry_scale_error_of(
        odometry: &[Odometry],
        trajectory: &[PoseRecord],
    ) -> Option<f64> {
        let (mut measured, mut travelled) = (0.0, 0.0);
        for o in odometry {
            let (a, b) = (trajectory.get(o.from)?, trajectory.get(o.to)?);
            measured += Vector3::from(o.relative.translation).norm();
            travelled += (Vector3::from(b.translation) - Vector3::from(a.translation)).norm();
        }
        (travelled > 0.0).then(|| measured / travelled - 1.0)
    }

    /// Reads a truth file, its format and version checked before the body.
    pub fn read(path: &std::path::Path) -> Result<Truth, crate::graph::io::VersionedError> {
        crate::graph::io::read_versioned(path, TRUTH_FORMAT, TRUTH_VERSION)
    }
}
