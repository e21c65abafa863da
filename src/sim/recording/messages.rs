//! The ROS 2 messages of a rendered run, built from the simulator's values:
//! topic and frame names (DESIGN.md "Field-run format", RealSense driver names),
//! stamps, and one constructor per message type.

use nalgebra::Vector3;

use crate::bag::cdr::{
    CameraInfo, Detection2D, Header, Hypothesis, Imu, NavSatFix, Odometry, Pose, Time,
    TransformStamped,
};
use crate::geo::GeoOrigin;
use crate::graph::camera::Intrinsics;
use crate::graph::io::PoseRecord;
use crate::graph::SE3;
use crate::sim::sensors::imu::ImuSample;

/// ROS time of t = 0 of every simulated run: 2026-07-15 14:00:00 UTC, a
/// mid-season afternoon (fixed, so the same run gives the same bag).
pub const RUN_START_NS: u64 = 1_784_124_000 * 1_000_000_000;

/// The class every corn-stalk box carries.
pub const STALK_CLASS: &str = "corn_stalk";

pub const BODY_FRAME: &str = "base_link";
pub const ODOM_FRAME: &str = "odom";
pub const IMU_FRAME: &str = "back_imu_optical_frame";
pub const GNSS_FRAME: &str = "gnss_link";

/// t (s since the run started) → ROS nanoseconds.
pub fn stamp_ns(t: f64) -> u64 {
    RUN_START_NS + (t * 1e9).round().max(0.0) as u64
}

fn header(t_ns: u64, frame_id: &str) -> Header {
    Header {
        stamp: Time {
            sec: (t_ns / 1_000_000_000) as i32,
            nanosec: (t_ns % 1_000_000_000) as u32,
        },
        frame_id: frame_id.to_string(),
    }
}

fn pose(p: &SE3) -> Pose {
    let r = PoseRecord::from(p);
    let [w, x, y, z] = r.quaternion;
    Pose {
        position: r.translation,
        orientation: [x, y, z, w],
    }
}

/// The topics of one camera, as the RealSense driver and image_transport name them.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraTopics {
    pub name: String,
    pub frame_id: String,
    pub color: String,
    pub depth: String,
    pub info: String,
}

impl CameraTopics {
    pub fn new(name: &str, compressed: bool) -> CameraTopics {
        let (color_suffix, depth_suffix) = if compressed {
            ("/compressed", "/compressedDepth")
        } else {
            ("", "")
        };
        CameraTopics {
            name: name.to_string(),
            frame_id: format!("{name}_color_optical_frame"),
            color: format!("/{name}/color/image_raw{color_suffix}"),
            depth: format!("/{name}/aligned_depth_to_color/image_raw{depth_suffix}"),
            info: format!("/{name}/color/camera_info"),
        }
    }
}

/// A pinhole camera without distortion (the renderer's model).
pub fn camera_info(t_ns: u64, frame_id: &str, k: &Intrinsics) -> CameraInfo {
    CameraInfo {
        header: header(t_ns, frame_id),
        height: k.height,
        width: k.width,
        distortion_model: "plumb_bob".to_string(),
        d: vec![0.0; 5],
        k: [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        binning_x: 0,
        binning_y: 0,
        roi: [0, 0, 0, 0],
        do_rectify: false,
    }
}

/// A united IMU sample; no orientation (covariance[0] = −1, REP 145).
pub fn imu(sample: &ImuSample, gyro_sd: f64, accel_sd: f64) -> Imu {
    let diag = |v: f64| [v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v];
    let mut orientation_covariance = [0.0; 9];
    orientation_covariance[0] = -1.0;
    Imu {
        header: header(stamp_ns(sample.t), IMU_FRAME),
        orientation: [0.0, 0.0, 0.0, 1.0],
        orientation_covariance,
        angular_velocity: sample.angular_velocity.into(),
        angular_velocity_covariance: diag(gyro_sd * gyro_sd),
        linear_acceleration: sample.linear_acceleration.into(),
        linear_acceleration_covariance: diag(accel_sd * accel_sd),
    }
}

/// odom_from_body with its twist (body frame) over the last step and a
/// diagonal covariance.
pub fn odometry(
    t_ns: u64,
    odom_from_body: &SE3,
    twist: [f64; 6],
    variances: &[f64; 6],
) -> Odometry {
    let mut covariance = [0.0; 36];
    // Our tangent is (rot, trans); ROS orders (x, y, z, rot x, rot y, rot z).
    for i in 0..3 {
        covariance[i * 7] = variances[3 + i];
        covariance[(i + 3) * 7] = variances[i];
    }
    Odometry {
        header: header(t_ns, ODOM_FRAME),
        child_frame_id: BODY_FRAME.to_string(),
        pose: pose(odom_from_body),
        pose_covariance: covariance,
        twist,
        twist_covariance: covariance,
    }
}

/// A headland RTK fix (status GBAS_FIX, service GPS, diagonal covariance).
pub fn nav_sat_fix(t_ns: u64, origin: &GeoOrigin, enu: &Vector3<f64>, sigma: f64) -> NavSatFix {
    let (latitude, longitude, altitude) = origin.to_geodetic(enu);
    let v = sigma * sigma;
    NavSatFix {
        header: header(t_ns, GNSS_FRAME),
        status: 2,
        service: 1,
        latitude,
        longitude,
        altitude,
        position_covariance: [v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v],
        position_covariance_type: 2,
    }
}

/// One static transform parent → child.
pub fn transform(
    t_ns: u64,
    parent: &str,
    child: &str,
    parent_from_child: &SE3,
) -> TransformStamped {
    TransformStamped {
        header: header(t_ns, parent),
        child_frame_id: child.to_string(),
        transform: pose(parent_from_child),
    }
}

/// A box [u_min, v_min, u_max, v_max] as a Detection2D with one hypothesis.
pub fn detection(
    t_ns: u64,
    frame_id: &str,
    bbox: &[f64; 4],
    score: f64,
    id: String,
) -> Detection2D {
    let [u0, v0, u1, v1] = *bbox;
    Detection2D {
        header: header(t_ns, frame_id),
        results: vec![Hypothesis {
            class_id: STALK_CLASS.to_string(),
            score,
            pose: Pose {
                position: [0.0; 3],
                orientation: [0.0, 0.0, 0.0, 1.0],
            },
            covariance: [0.0; 36],
        }],
        center: [(u0 + u1) * 0.5, (v0 + v1) * 0.5, 0.0],
        size: [u1 - u0, v1 - v0],
        id,
    }
}

/// The header of an array message (Detection2DArray) at `t_ns` in `frame_id`.
pub fn array_header(t_ns: u64, frame_id: &str) -> Header {
    header(t_ns, frame_id)
}
