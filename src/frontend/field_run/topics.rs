//! The topic names a field run is read from: DESIGN.md's "Field-run format"
//! (RealSense driver names) by default, any of them renamed by a TOML file of
//! the same keys (`rowslam map --topics TOPICS.toml`).

use std::path::Path;

use serde::{Deserialize, Serialize};

/// One RGB-D camera's topics: colour, aligned depth and camera info. The colour
/// and depth topics are tried raw and with image_transport's suffixes
/// (`/compressed`, `/compressedDepth`), whichever the bag has.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraTopics {
    pub color: String,
    pub depth: String,
    pub info: String,
}

impl CameraTopics {
    /// `/{name}/color/image_raw`, `/{name}/aligned_depth_to_color/image_raw`,
    /// `/{name}/color/camera_info`.
    pub fn realsense(name: &str) -> CameraTopics {
        CameraTopics {
            color: format!("/{name}/color/image_raw"),
            depth: format!("/{name}/aligned_depth_to_color/image_raw"),
            info: format!("/{name}/color/camera_info"),
        }
    }

    /// Whether `topic` is this camera's colour stream, raw or compressed.
    pub fn is_color(&self, topic: &str) -> bool {
        topic == self.color || topic.strip_suffix("/compressed") == Some(self.color.as_str())
    }

    /// Whether `topic` is this camera's depth stream, raw or compressedDepth.
    pub fn is_depth(&self, topic: &str) -> bool {
        topic == self.depth || topic.strip_suffix("/compressedDepth") == Some(self.depth.as_str())
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    pub front: CameraTopics,
    /// One or two side cameras: the right row's (`side`) first.
    pub sides: Vec<CameraTopics>,
    /// The side cameras' detection topics (vision_msgs/Detection2DArray), in
    /// the order of `sides`; the first defaults to `/side/detections`.
    pub detections: Vec<String>,
    pub odometry: String,
    pub imu: String,
    pub gnss: String,
    pub tf_static: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            front: CameraTopics::realsense("front"),
            sides: vec![CameraTopics::realsense("side")],
            detections: vec!["/side/detections".into()],
            odometry: "/odom".into(),
            imu: "/back/imu".into(),
            gnss: "/gnss/fix".into(),
            tf_static: "/tf_static".into(),
        }
    }
}

impl Topics {
    /// Both rows: `side` and `side_left`, each with its detections topic.
    pub fn two_sides() -> Topics {
        Topics {
            sides: vec![
                CameraTopics::realsense("side"),
                CameraTopics::realsense("side_left"),
            ],
            detections: vec!["/side/detections".into(), "/side_left/detections".into()],
            ..Topics::default()
        }
    }

    /// Reads a TOML file of these keys; those it leaves out keep their defaults.
    pub fn from_toml_file(path: &Path) -> Result<Topics, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let topics: Topics =
            toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        if topics.sides.is_empty() || topics.sides.len() > 2 {
            return Err(format!(
                "{}: `sides` must list one or two cameras, not {}",
                path.display(),
                topics.sides.len()
            ));
        }
        Ok(topics)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_topics_file_renames_what_it_names_and_keeps_the_rest() {
        let dir = std::env::temp_dir().join(format!("rowslam-topics-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("topics.toml");
        std::fs::write(&path, "odometry = \"/rtabmap/odom\"\n").unwrap();
        let t = Topics::from_toml_file(&path).unwrap();
        assert_eq!(t.odometry, "/rtabmap/odom");
        assert_eq!(t.imu, Topics::default().imu);
        std::fs::write(&path, "odometri = \"/x\"\n").unwrap();
        assert!(Topics::from_toml_file(&path)
            .unwrap_err()
            .contains("odometri"));
        let c = CameraTopics::realsense("side");
        assert!(c.is_color("/side/color/image_raw/compressed") && !c.is_color("/side/color"));
        assert!(c.is_depth("/side/aligned_depth_to_color/image_raw/compressedDepth"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
