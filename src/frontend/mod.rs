//! The frontend: from sensor measurements to a graph file.
//!
//! - [`camera`]: pinhole cameras on the body.
//! - [`observations`]: the measurements of one field run, as plain values.

pub mod camera;
pub mod observations;

pub use camera::{Camera, Intrinsics};
pub use observations::Measurements;
