//! `Measurements`: everything the sensors of one field run yield, as plain values.
//!
//! This is what a frontend produces (and what the geometry-level simulator draws
//! directly); [`super::builder`] turns it into a graph file. Poses are world_from_body
//! (z up, the row along +x); camera quantities are in the optical frame of the
//! named camera; pixels are (u right, v down).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::graph::io::PoseRecord;
use crate::graph::Camera;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurements {
    /// Front camera (ground plane and corn line).
    pub front: Camera,
    /// Side cameras, each facing one row (one or two).
    pub sides: Vec<Camera>,
    /// Keyframe times (s); keyframe i is pose X(i). All cameras fire at keyframes.
    pub keyframe_stamps: Vec<f64>,
    /// The prior on the first pose (where the rover enters the row).
    pub first_pose: PosePrior,
    /// Relative motion between consecutive keyframes.
    pub odometry: Vec<Odometry>,
    pub ground_planes: Vec<GroundPlaneObservation>,
    pub corn_lines: Vec<CornLineObservation>,
    pub detections: Vec<Detection>,
    /// Matched pixel pairs inside boxes between two side frames (the SfM input).
    pub matches: Vec<FrameMatches>,
    pub gnss: Vec<GnssFix>,
    /// The body's up direction from the accelerometer ([`super::gravity`]).
    #[serde(default)]
    pub gravity: Vec<GravityObservation>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PosePrior {
    pub world_from_body: PoseRecord,
    /// 1-σ of the tangent (ω rad, ρ m), as the SE(3) tangent order (ω, ρ).
    pub sigmas: [f64; 6],
}

/// body_from_body between keyframes `from` and `to` (X_from⁻¹·X_to), as the
/// odometry source reports it, with its 1-σ on the tangent (ω rad, ρ m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub from: usize,
    pub to: usize,
    pub relative: PoseRecord,
    pub sigmas: [f64; 6],
}

/// The ground plane n·x + d = 0 fitted in the front camera at a keyframe
/// (camera frame; n points up, away from the ground).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroundPlaneObservation {
    pub keyframe: usize,
    pub normal: Vector3<f64>,
    pub d: f64,
    /// 1-σ of the normal's direction (rad) and of d (m).
    pub sigma_normal: f64,
    pub sigma_d: f64,
}

/// The row direction v_l seen by the front camera's PCA (front camera frame, unit,
/// pointing along the direction of travel).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CornLineObservation {
    pub keyframe: usize,
    pub direction: Vector3<f64>,
    /// 1-σ of the direction (rad).
    pub sigma: f64,
}

/// One side-camera box of a tracked stalk.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Unique (the simulator numbers them 0..n in order); truth labels refer to it.
    pub id: usize,
    pub keyframe: usize,
    /// Index into `Measurements::sides`.
    pub camera: usize,
    /// Tracker ID: detections with one track are taken to be one stalk.
    pub track: u64,
    /// [u_min, v_min, u_max, v_max] in pixels.
    pub bbox: [f64; 4],
    /// 1-σ of the box centre (px).
    pub sigma_px: f64,
}

impl Detection {
    pub fn centre(&self) -> nalgebra::Vector2<f64> {
        crate::graph::camera::box_centre(&self.bbox)
    }
}

/// Pixel matches between side frames `frame_a` and `frame_b` of one camera:
/// each pair is [u_a, v_a, u_b, v_b].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameMatches {
    pub camera: usize,
    pub frame_a: usize,
    pub frame_b: usize,
    pub pairs: Vec<[f64; 4]>,
}

/// A GNSS position of the body origin in the local ENU frame (m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GnssFix {
    pub keyframe: usize,
    pub position: Vector3<f64>,
    pub sigma: f64,
}

/// The body's up direction (against gravity) at a keyframe, in the body frame,
/// with its 1-σ (rad) per tangent axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GravityObservation {
    pub keyframe: usize,
    pub up: Vector3<f64>,
    pub sigma: f64,
}
