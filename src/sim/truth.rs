//! `Truth`: what really was in a simulated field run (`RUN/truth.json`).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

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
    /// Rendered runs: world_from_body at every camera frame of the bag.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frames: Vec<TrueFrame>,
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
    /// Reads a truth file, its format and version checked before the body.
    pub fn read(path: &std::path::Path) -> Result<Truth, crate::graph::io::VersionedError> {
        crate::graph::io::read_versioned(path, TRUTH_FORMAT, TRUTH_VERSION)
    }
}
