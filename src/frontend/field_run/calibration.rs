//! The rig's calibration as the bag records it: each camera's intrinsics from its
//! `camera_info`, and every sensor's mounting on the body from `/tf_static`
//! (chained through intermediate frames, as tf2 would).

use std::collections::{BTreeMap, VecDeque};

use crate::bag::cdr::{CameraInfo, Pose, TransformStamped};
use crate::graph::camera::Intrinsics;
use crate::graph::io::PoseRecord;
use crate::graph::SE3;

/// A ROS pose (x, y, z; quaternion x, y, z, w) as an SE3; `None` when not finite
/// or the quaternion is ~0.
pub fn se3_of(pose: &Pose) -> Option<SE3> {
    let [x, y, z, w] = pose.orientation;
    PoseRecord {
        translation: pose.position,
        quaternion: [w, x, y, z],
    }
    .to_se3()
}

/// The pinhole intrinsics of a camera_info (K = [fx 0 cx; 0 fy cy; 0 0 1]); the
/// frames are taken as rectified (RealSense colour streams are), so D is unused.
pub fn intrinsics_of(info: &CameraInfo) -> Result<Intrinsics, String> {
    let k = Intrinsics {
        fx: info.k[0],
        fy: info.k[4],
        cx: info.k[2],
        cy: info.k[5],
        width: info.width,
        height: info.height,
    };
    if k.is_valid() {
        Ok(k)
    } else {
        Err(format!(
            "camera_info of frame '{}' has no usable K or size ({}×{}, K {:?})",
            info.header.frame_id, info.width, info.height, info.k
        ))
    }
}

/// The static transforms, as a graph of frames.
#[derive(Clone, Debug, Default)]
pub struct TransformTree {
    /// (parent, child) → parent_from_child.
    edges: BTreeMap<(String, String), SE3>,
}

impl TransformTree {
    pub fn add(&mut self, transforms: &[TransformStamped]) {
        for t in transforms {
            if let Some(pose) = se3_of(&t.transform) {
                let (parent, child) = (t.header.frame_id.clone(), t.child_frame_id.clone());
                self.edges.insert((parent, child), pose);
            }
        }
    }

    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// from_T_to: the pose of frame `to` in frame `from`, along the tree's edges
    /// either way (breadth first, so the shortest chain).
    pub fn lookup(&self, from: &str, to: &str) -> Option<SE3> {
        let mut seen: BTreeMap<String, SE3> = BTreeMap::new();
        seen.insert(from.to_string(), SE3::identity());
        let mut queue = VecDeque::from([from.to_string()]);
        while let Some(frame) = queue.pop_front() {
            let here = seen[&frame];
            if frame == to {
                return Some(here);
            }
            for ((parent, child), pose) in &self.edges {
                let (next, step) = if *parent == frame {
                    (child, *pose)
                } else if *child == frame {
                    (parent, pose.inverse())
                } else {
                    continue;
                };
                if !seen.contains_key(next) {
                    seen.insert(next.clone(), here.compose(&step));
                    queue.push_back(next.clone());
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::cdr::{Header, Time};
    use crate::graph::SO3;
    use nalgebra::Vector3;

    fn tf(parent: &str, child: &str, pose: &SE3) -> TransformStamped {
        let r = PoseRecord::from(pose);
        let [w, x, y, z] = r.quaternion;
        TransformStamped {
            header: Header {
                stamp: Time { sec: 0, nanosec: 0 },
                frame_id: parent.into(),
            },
            child_frame_id: child.into(),
            transform: Pose {
                position: r.translation,
                orientation: [x, y, z, w],
            },
        }
    }

    #[test]
    fn chained_mounts_compose_either_way_along_the_tree() {
        let a = SE3::new(
            SO3::exp(&Vector3::new(0.1, -0.2, 0.3)),
            Vector3::new(0.2, 0.0, 0.3),
        );
        let b = SE3::new(
            SO3::exp(&Vector3::new(-1.2, 0.1, 0.0)),
            Vector3::new(0.01, 0.02, 0.0),
        );
        let mut tree = TransformTree::default();
        tree.add(&[
            tf("base_link", "cam_link", &a),
            tf("cam_link", "cam_optical", &b),
        ]);
        let got = tree.lookup("base_link", "cam_optical").unwrap();
        let want = a.compose(&b);
        assert!((got.log() - want.log()).norm() < 1e-12);
        let back = tree.lookup("cam_optical", "base_link").unwrap();
        assert!((back.log() - want.inverse().log()).norm() < 1e-12);
        assert!(tree.lookup("base_link", "gnss_link").is_none());
    }
}
