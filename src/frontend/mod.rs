//! The frontend: from sensor measurements to a graph file.
//!
//! - [`camera`]: pinhole cameras on the body (defined in [`crate::graph::camera`]).
//! - [`observations`]: the measurements of one field run, as plain values.
//! - [`gravity`]: the body's up direction at keyframes from the accelerometer.
//! - [`ground_plane`]: the paper's ground plane and corn line from front RGB-D.

pub use crate::graph::camera;
pub mod builder;
pub mod convex_distance;
pub mod cut_boxes;
pub mod gravity;
pub mod ground_plane;
pub mod initializer;
pub mod observations;
pub mod sfm_distance;

pub use crate::graph::camera::{Camera, Intrinsics};
pub use observations::Measurements;
