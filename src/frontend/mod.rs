//! The frontend: from sensor measurements to factor records. Entry point:
//! [`builder::build_factors`] (then `mapping::build_graph` adds the initial
//! values); it never calls the solver.
//!
//! - [`builder`]: the one place measurements become factors, stage by stage.
//! - [`initializer`]: the paper's estimator, the initial values and `--config paper`.
//! - [`sfm_distance`], [`convex_distance`]: the corn plane's distance from SfM.
//! - [`stem_surface`]: the SfM distance moved from the stems' facing surface to their axes.
//! - [`cut_boxes`]: the axis of a box cut by the image border.
//! - [`detector`]: the stalk detector (ONNX Runtime) on the side camera's frames.
//! - [`tracking`]: SORT, the box tracker, with the image's motion compensated.
//! - [`row_bend`]: how sharply the row bends, and the plane segment length that follows it.
//! - [`camera`]: pinhole cameras on the body (defined in [`crate::graph::camera`]).
//! - [`observations`]: the measurements of one field run, as plain values.
//! - [`gravity`]: the body's up direction at keyframes from the accelerometer.
//! - [`ground_plane`]: the paper's ground plane and corn line from front RGB-D.

pub use crate::graph::camera;
pub mod builder;
pub mod convex_distance;
pub mod cut_boxes;
pub mod detector;
pub mod field_run;
pub mod gravity;
pub mod ground_plane;
pub mod initializer;
pub mod observations;
pub mod row_bend;
pub mod sfm_distance;
pub mod stem_surface;
pub mod tracking;

pub use crate::graph::camera::{Camera, Intrinsics};
pub use observations::Measurements;
