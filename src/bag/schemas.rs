//! The ROS 2 Humble message definitions of the types rowslam writes, as rosbag2
//! stores them in an MCAP Schema record (encoding `ros2msg`, name `pkg/msg/Type`).
//!
//! A stored definition is the type's own .msg text followed, for every type it
//! uses (directly or not, each once), by a line of 80 `=`, a line
//! `MSG: pkg/Type` and that type's .msg text. rosbag2 collects the nested types
//! depth first, the names used by one type visited in sorted order (a
//! `std::set`), which is the order seen in recorded bags, e.g.
//! `data/field/evo_testdata/nav2_turtlebot.mcap`'s nav_msgs/msg/Odometry:
//! PoseWithCovariance, Pose, Point, Quaternion, TwistWithCovariance, Twist,
//! Vector3, std_msgs/Header, builtin_interfaces/Time. Source:
//! ros2/rosbag2 `rosbag2_storage_mcap/src/message_definition_cache.cpp`
//! (Humble; moved to `rosbag2_cpp/.../local_message_definition_source.cpp`
//! in Iron), parsed by mcap-ros2-support and rosbags' `get_types_from_msg`.
//!
//! The texts are field for field those of Humble's common_interfaces 4.2,
//! rcl_interfaces (builtin_interfaces) 1.2 and vision_msgs 4.x, constants and
//! default values included, comments left out. A name without a package in a
//! .msg file (`Pose pose` in geometry_msgs/PoseWithCovariance) means the
//! type's own package, as in rosidl.

/// `pkg/Type` and its .msg text (without comments).
const DEFINITIONS: &[(&str, &str)] = &[
    ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
    (
        "std_msgs/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    ("std_msgs/String", "string data\n"),
    ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    (
        "geometry_msgs/Quaternion",
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    ),
    (
        "geometry_msgs/Pose",
        "Point position\nQuaternion orientation\n",
    ),
    (
        "geometry_msgs/PoseWithCovariance",
        "Pose pose\nfloat64[36] covariance\n",
    ),
    (
        "geometry_msgs/PoseWithCovarianceStamped",
        "std_msgs/Header header\nPoseWithCovariance pose\n",
    ),
    ("geometry_msgs/Twist", "Vector3 linear\nVector3 angular\n"),
    (
        "geometry_msgs/TwistWithCovariance",
        "Twist twist\nfloat64[36] covariance\n",
    ),
    (
        "geometry_msgs/Transform",
        "Vector3 translation\nQuaternion rotation\n",
    ),
    (
        "geometry_msgs/TransformStamped",
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
    ),
    (
        "tf2_msgs/TFMessage",
        "geometry_msgs/TransformStamped[] transforms\n",
    ),
    (
        "nav_msgs/Odometry",
        "std_msgs/Header header\nstring child_frame_id\n\
         geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    ),
    (
        "sensor_msgs/Image",
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n\
         uint8 is_bigendian\nuint32 step\nuint8[] data\n",
    ),
    (
        "sensor_msgs/CompressedImage",
        "std_msgs/Header header\nstring format\nuint8[] data\n",
    ),
    (
        "sensor_msgs/RegionOfInterest",
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
    ),
    (
        "sensor_msgs/CameraInfo",
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n\
         float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n\
         uint32 binning_y\nRegionOfInterest roi\n",
    ),
    (
        "sensor_msgs/Imu",
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n\
         float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n\
         float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n\
         float64[9] linear_acceleration_covariance\n",
    ),
    (
        "sensor_msgs/NavSatStatus",
        "int8 STATUS_NO_FIX=-1\nint8 STATUS_FIX=0\nint8 STATUS_SBAS_FIX=1\n\
         int8 STATUS_GBAS_FIX=2\nint8 status\nuint16 SERVICE_GPS=1\nuint16 SERVICE_GLONASS=2\n\
         uint16 SERVICE_COMPASS=4\nuint16 SERVICE_GALILEO=8\nuint16 service\n",
    ),
    (
        "sensor_msgs/NavSatFix",
        "std_msgs/Header header\nNavSatStatus status\nfloat64 latitude\nfloat64 longitude\n\
         float64 altitude\nfloat64[9] position_covariance\n\
         uint8 COVARIANCE_TYPE_UNKNOWN=0\nuint8 COVARIANCE_TYPE_APPROXIMATED=1\n\
         uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN=2\nuint8 COVARIANCE_TYPE_KNOWN=3\n\
         uint8 position_covariance_type\n",
    ),
    ("vision_msgs/Point2D", "float64 x\nfloat64 y\n"),
    (
        "vision_msgs/Pose2D",
        "vision_msgs/Point2D position\nfloat64 theta\n",
    ),
    (
        "vision_msgs/BoundingBox2D",
        "vision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y\n",
    ),
    (
        "vision_msgs/ObjectHypothesis",
        "string class_id\nfloat64 score\n",
    ),
    (
        "vision_msgs/ObjectHypothesisWithPose",
        "ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n",
    ),
    (
        "vision_msgs/Detection2D",
        "std_msgs/Header header\nObjectHypothesisWithPose[] results\nBoundingBox2D bbox\n\
         string id\n",
    ),
    (
        "vision_msgs/Detection2DArray",
        "std_msgs/Header header\nDetection2D[] detections\n",
    ),
];

/// The message types a bag written by rowslam can carry (`pkg/msg/Type`).
pub const WRITABLE_TYPES: &[&str] = &[
    "std_msgs/msg/String",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "nav_msgs/msg/Odometry",
    "tf2_msgs/msg/TFMessage",
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage",
    "sensor_msgs/msg/CameraInfo",
    "sensor_msgs/msg/Imu",
    "sensor_msgs/msg/NavSatFix",
    "vision_msgs/msg/Detection2DArray",
];

/// The separator rosbag2 puts before each nested definition.
const SEPARATOR: &str =
    "================================================================================\n";

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

fn text(name: &str) -> Option<&'static str> {
    DEFINITIONS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

/// The `pkg/Type` names a definition's fields use, sorted, each once.
fn dependencies(package: &str, text: &str) -> std::collections::BTreeSet<String> {
    text.lines()
        .filter_map(|line| line.split_whitespace().next())
        .filter(|token| !token.starts_with('#'))
        .map(|token| token.split('[').next().unwrap_or(token))
        .filter(|base| {
            !PRIMITIVES.contains(base)
                && !base.starts_with("string<=")
                && !base.starts_with("wstring<=")
        })
        .map(|base| {
            if base.contains('/') {
                base.to_string()
            } else {
                format!("{package}/{base}")
            }
        })
        .collect()
}

/// The definition rosbag2 stores for `type_name` (`pkg/msg/Type`), or `None`
/// for a type rowslam does not know.
///
/// ```
/// let text = rowslam::bag::schemas::message_definition("std_msgs/msg/String").unwrap();
/// assert_eq!(text, "string data\n");
/// let imu = rowslam::bag::schemas::message_definition("sensor_msgs/msg/Imu").unwrap();
/// assert!(imu.contains("\nMSG: std_msgs/Header\n"));
/// ```
pub fn message_definition(type_name: &str) -> Option<String> {
    let mut parts = type_name.split('/');
    let (package, kind, name) = (parts.next()?, parts.next()?, parts.next()?);
    if kind != "msg" || parts.next().is_some() {
        return None;
    }
    let root = format!("{package}/{name}");
    let mut out = text(&root)?.to_string();
    let mut seen = std::collections::BTreeSet::from([root.clone()]);
    append_dependencies(&root, &mut seen, &mut out)?;
    Some(out)
}

/// Depth first, each dependency's definition after a separator, then its own
/// dependencies; `None` if one is missing from [`DEFINITIONS`].
fn append_dependencies(
    name: &str,
    seen: &mut std::collections::BTreeSet<String>,
    out: &mut String,
) -> Option<()> {
    let package = name.split('/').next()?;
    for dep in dependencies(package, text(name)?) {
        if !seen.insert(dep.clone()) {
            continue;
        }
        out.push('\n');
        out.push_str(SEPARATOR);
        out.push_str("MSG: ");
        out.push_str(&dep);
        out.push('\n');
        out.push_str(text(&dep)?);
        append_dependencies(&dep, seen, out)?;
    }
    Some(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn every_writable_type_has_a_complete_definition() {
        for t in WRITABLE_TYPES {
            let def = message_definition(t).unwrap_or_else(|| panic!("{t}"));
            // Every nested type named is defined once, after a separator.
            let sections: Vec<&str> = def.split(SEPARATOR).collect();
            for s in &sections[1..] {
                assert!(s.starts_with("MSG: "), "{t}: {s}");
            }
            let names: std::collections::BTreeSet<&str> = sections[1..]
                .iter()
                .map(|s| s.lines().next().unwrap())
                .collect();
            assert_eq!(names.len(), sections.len() - 1, "{t}: a type twice");
        }
        assert_eq!(message_definition("sensor_msgs/msg/PointCloud2"), None);
        assert_eq!(message_definition("sensor_msgs/Imu"), None);
    }

    /// The order and layout of a real rosbag2 recording (nav2_turtlebot.mcap).
    #[test]
    fn odometry_follows_the_recorded_layout() {
        let def = message_definition("nav_msgs/msg/Odometry").unwrap();
        let order: Vec<&str> = def
            .lines()
            .filter_map(|l| l.strip_prefix("MSG: "))
            .collect();
        assert_eq!(
            order,
            [
                "geometry_msgs/PoseWithCovariance",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion",
                "geometry_msgs/TwistWithCovariance",
                "geometry_msgs/Twist",
                "geometry_msgs/Vector3",
                "std_msgs/Header",
                "builtin_interfaces/Time",
            ]
        );
        assert!(def.contains("twist\n\n================"));
        assert!(def.ends_with("uint32 nanosec\n"));
    }
}
