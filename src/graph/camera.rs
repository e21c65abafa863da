//! Pinhole cameras on the rover body.
//!
//! Camera frames are optical: x right, y down, z forward (ROS REP 103 `_optical`).
//! The body frame is x forward, y left, z up. `body_from_camera` maps camera
//! coordinates to body coordinates, so world_from_camera = world_from_body ·
//! body_from_camera.

use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::graph::io::PoseRecord;
use crate::graph::{SE3, SO3};

/// Pinhole intrinsics in pixels (no distortion: rectified images).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

impl Intrinsics {
    /// RealSense D435 colour stream at 640×480 (≈69°×42° field of view).
    pub fn d435_640x480() -> Self {
        Intrinsics {
            fx: 615.0,
            fy: 615.0,
            cx: 320.0,
            cy: 240.0,
            width: 640,
            height: 480,
        }
    }

    /// RealSense D435 colour stream at 424×240 (its 16:9 low-resolution mode,
    /// half the 848×480 intrinsics): the small shipped rendered runs use it.
    pub fn d435_424x240() -> Self {
        Intrinsics {
            fx: 307.5,
            fy: 307.5,
            cx: 212.0,
            cy: 120.0,
            width: 424,
            height: 240,
        }
    }

    /// The real TerraSentia under-canopy rover's rectified left camera at
    /// 832×468, as its calibration file gives it for the rosbag files
    /// (`data/field/terrasentia_calib/sensor_parameters.txt`, manufacturer's
    /// intrinsics; rectified, so no distortion).
    pub fn terrasentia_832x468() -> Self {
        Intrinsics {
            fx: 342.685_913_085_937_5,
            fy: 342.685_913_085_937_5,
            cx: 407.892_883_300_781_25,
            cy: 221.788_528_442_382_8,
            width: 832,
            height: 468,
        }
    }

    /// A named camera model: `d435` (640×480), `d435-424x240`, `terrasentia`.
    pub fn named(name: &str) -> Option<Self> {
        match name {
            "d435" => Some(Intrinsics::d435_640x480()),
            "d435-424x240" => Some(Intrinsics::d435_424x240()),
            "terrasentia" => Some(Intrinsics::terrasentia_832x468()),
            _ => None,
        }
    }

    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Pixel of a camera-frame point; `None` behind the camera (z ≤ 1 mm).
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        if !(p.z > 1e-3) {
            return None;
        }
        Some(Vector2::new(
            self.fx * p.x / p.z + self.cx,
            self.fy * p.y / p.z + self.cy,
        ))
    }

    /// K⁻¹·[u, v, 1]: the ray through a pixel, at depth 1.
    pub fn ray(&self, pixel: &Vector2<f64>) -> Vector3<f64> {
        Vector3::new(
            (pixel.x - self.cx) / self.fx,
            (pixel.y - self.cy) / self.fy,
            1.0,
        )
    }

    pub fn contains(&self, pixel: &Vector2<f64>) -> bool {
        pixel.x >= 0.0
            && pixel.y >= 0.0
            && pixel.x < self.width as f64
            && pixel.y < self.height as f64
    }

    pub fn is_valid(&self) -> bool {
        [self.fx, self.fy, self.cx, self.cy]
            .iter()
            .all(|v| v.is_finite())
            && self.fx > 0.0
            && self.fy > 0.0
            && self.width > 0
            && self.height > 0
    }
}

/// A named camera rigidly mounted on the body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub name: String,
    pub intrinsics: Intrinsics,
    pub body_from_camera: PoseRecord,
}

impl Camera {
    pub fn body_from_camera(&self) -> Option<SE3> {
        self.body_from_camera.to_se3()
    }
}

/// The centre of a box [u_min, v_min, u_max, v_max] (px).
pub fn box_centre(bbox: &[f64; 4]) -> Vector2<f64> {
    Vector2::new(0.5 * (bbox[0] + bbox[2]), 0.5 * (bbox[1] + bbox[3]))
}

/// The point a stalk detection measures: its box centre, with u replaced by
/// `centre_u` where the builder placed the axis itself (a box cut by the image
/// border, [`crate::frontend::cut_boxes`]).
pub fn detection_point(bbox: &[f64; 4], centre_u: Option<f64>) -> Vector2<f64> {
    let c = box_centre(bbox);
    Vector2::new(centre_u.unwrap_or(c.x), c.y)
}

/// body_from_camera for a camera at `position` (body frame) looking along
/// `forward` with image-up roughly `up`; the optical axes follow from them.
pub fn mount(position: Vector3<f64>, forward: Vector3<f64>, up: Vector3<f64>) -> Option<SE3> {
    let z = forward.try_normalize(1e-12)?;
    let x = z.cross(&up).try_normalize(1e-12)?; // image right
    let y = z.cross(&x); // image down
    let r = Matrix3::from_columns(&[x, y, z]);
    Some(SE3::new(SO3::from_matrix_unchecked(r), position))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_side_camera_facing_right_sees_the_right_row_ahead_of_the_image_left() {
        // Looking along −y (body right) with z up: image right is body −x.
        let body_from_cam = mount(Vector3::zeros(), -Vector3::y(), Vector3::z()).unwrap();
        let k = Intrinsics::d435_640x480();
        let ahead = body_from_cam
            .inverse()
            .transform_point(&Vector3::new(0.1, -0.35, 0.0));
        let px = k.project(&ahead).unwrap();
        assert!(px.x < k.cx, "a point ahead shows left of centre: {px}");
        let ray = k.ray(&px);
        assert!((ray * ahead.z - ahead).norm() < 1e-12);
    }
}
