//! The cameras on the simulated rover: where each sits on the body.
//!
//! Front: at `cameras.front_position_m`, looking along body +x tilted down by
//! `front_tilt_deg`. Side `side` (index 0): facing the right row (body −y) from
//! `side_distance_m` (m, horizontally) away, at `side_height_m`, tilted down by
//! `side_tilt_deg`; `side_left` (index 1, when two are asked for) mirrors it toward
//! the left row. Back: at `cameras.back_position_m`, looking along body −x tilted
//! down by `back_tilt_deg` at the ground. Poses are body_from_camera in optical frames (x right, y down, z
//! forward), exactly as the measurement file records them.

use nalgebra::Vector3;

use crate::frontend::camera::{mount, Camera, Intrinsics};
use crate::graph::io::PoseRecord;
use crate::graph::SE3;
use crate::sim::{Scenario, SimError};

/// The simulated camera rig.
#[derive(Clone, Debug)]
pub(crate) struct Rig {
    pub front: Camera,
    pub body_from_front: SE3,
    pub sides: Vec<Camera>,
    pub body_from_sides: Vec<SE3>,
    /// The ground-facing back camera (rendered runs; its IMU is in its frame).
    pub back: Camera,
    pub body_from_back: SE3,
}

impl Rig {
    pub fn new(s: &Scenario) -> Result<Rig, SimError> {
        let c = &s.cameras;
        let tilt = c.front_tilt_deg.to_radians();
        let front_pose = mounted(
            "front",
            Vector3::from(c.front_position_m),
            Vector3::new(tilt.cos(), 0.0, -tilt.sin()),
            Vector3::new(tilt.sin(), 0.0, tilt.cos()),
        )?;
        let front = camera("front", c.front_intrinsics, &front_pose);

        let tilt = c.side_tilt_deg.to_radians();
        let inset = 0.5 * s.field.row_spacing_m - c.side_distance_m;
        let mut sides = Vec::new();
        let mut body_from_sides = Vec::new();
        for (name, toward) in [("side", -1.0), ("side_left", 1.0)]
            .into_iter()
            .take(c.side_cameras as usize)
        {
            let pose = mounted(
                name,
                Vector3::new(c.side_x_m, toward * inset, c.side_height_m),
                Vector3::new(0.0, toward * tilt.cos(), -tilt.sin()),
                Vector3::new(0.0, toward * tilt.sin(), tilt.cos()),
            )?;
            sides.push(camera(name, c.side_intrinsics, &pose));
            body_from_sides.push(pose);
        }
        let tilt = c.back_tilt_deg.to_radians();
        let back_pose = mounted(
            "back",
            Vector3::from(c.back_position_m),
            Vector3::new(-tilt.cos(), 0.0, -tilt.sin()),
            Vector3::new(-tilt.sin(), 0.0, tilt.cos()),
        )?;
        let back = camera("back", c.back_intrinsics, &back_pose);
        Ok(Rig {
            front,
            body_from_front: front_pose,
            sides,
            body_from_sides,
            back,
            body_from_back: back_pose,
        })
    }
}

/// body_from_camera as the file will hold it (through its quaternion record).
fn mounted(
    name: &str,
    position: Vector3<f64>,
    forward: Vector3<f64>,
    up: Vector3<f64>,
) -> Result<SE3, SimError> {
    let pose = mount(position, forward, up)
        .ok_or_else(|| SimError::Geometry(format!("camera `{name}` could not be mounted")))?;
    PoseRecord::from(&pose)
        .to_se3()
        .ok_or_else(|| SimError::Geometry(format!("camera `{name}` has no finite pose")))
}

fn camera(name: &str, intrinsics: Intrinsics, pose: &SE3) -> Camera {
    Camera {
        name: name.to_string(),
        intrinsics,
        body_from_camera: PoseRecord::from(pose),
    }
}
