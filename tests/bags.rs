//! The bag reader on real ROS 2 bags (shipped in datasets/bags): counts against
//! what their writers recorded (rosbag2's metadata.yaml, the evo test data's
//! manifest), every message of a known type decoded, and bad bags as named errors.

#![allow(clippy::unwrap_used, clippy::panic)]

use std::path::{Path, PathBuf};

use rowslam::bag::cdr::Decoded;
use rowslam::bag::Bag;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("datasets/bags")
        .join(name)
}

/// Per-topic counts as rosbag2 wrote them in metadata.yaml (name and
/// message_count of each topics_with_message_count entry).
fn metadata_counts(path: &Path) -> Vec<(String, usize)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = Vec::new();
    let mut count = None;
    for line in text.lines().map(str::trim) {
        if let Some(c) = line.strip_prefix("- message_count:") {
            count = Some(c.trim().parse::<usize>().unwrap());
        } else if let (Some(name), Some(c)) = (line.strip_prefix("name:"), count) {
            out.push((name.trim().to_string(), c));
            count = None;
        }
    }
    out
}

#[test]
fn nav2_turtlebot_every_odometry_and_tf_message_decodes() {
    let bag = Bag::open(&data("nav2_turtlebot.mcap")).unwrap();
    // ../shared/data/field/MANIFEST.md: 8,197 messages over 97 s.
    assert_eq!(bag.messages.len(), 8197);
    let topics = bag.topics();
    assert_eq!(topics["/odom"].type_name, "nav_msgs/msg/Odometry");
    let (mut odometry, mut transforms, mut amcl) = (0, 0, 0);
    let mut last_stamp = f64::NEG_INFINITY;
    for m in &bag.messages {
        match bag.decode(m) {
            Some(Ok(Decoded::Odometry(o))) => {
                odometry += 1;
                let q = o.pose.orientation;
                let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
                assert!((norm - 1.0).abs() < 1e-6, "quaternion norm {norm}");
                assert_eq!(o.header.frame_id, "odom");
                // Simulation time (not the logging clock), never going back.
                let stamp = o.header.stamp.seconds();
                assert!(stamp.is_finite() && stamp >= last_stamp);
                last_stamp = stamp;
            }
            Some(Ok(Decoded::Tf(list))) => {
                transforms += list.len();
                for t in list {
                    assert!(!t.child_frame_id.is_empty());
                    let q = t.transform.orientation;
                    assert!((q.iter().map(|v| v * v).sum::<f64>().sqrt() - 1.0).abs() < 1e-6);
                }
            }
            Some(Ok(Decoded::PoseWithCovariance(p))) => {
                amcl += 1;
                assert_eq!(p.header.frame_id, "map");
                // A covariance is symmetric with a non-negative diagonal.
                for i in 0..6 {
                    assert!(p.covariance[i * 7] >= 0.0);
                    for j in 0..6 {
                        assert!((p.covariance[i * 6 + j] - p.covariance[j * 6 + i]).abs() < 1e-12);
                    }
                }
            }
            Some(Ok(other)) => panic!("unexpected {other:?}"),
            Some(Err(e)) => panic!("{e}"),
            None => panic!("{} ({}) is not decoded", m.topic, m.type_name),
        }
    }
    assert_eq!(odometry, topics["/odom"].count);
    assert_eq!(amcl, topics["/amcl_pose"].count);
    assert!(transforms >= topics["/tf"].count);
}

#[test]
fn a_split_rosbag2_folder_reads_as_one_bag() {
    let dir = data("wbag_split");
    let bag = Bag::open(&dir).unwrap();
    assert_eq!(bag.files.len(), 5);
    let expected = metadata_counts(&dir.join("metadata.yaml"));
    assert_eq!(expected.len(), 8);
    let topics = bag.topics();
    for (name, count) in &expected {
        assert_eq!(topics[name].count, *count, "{name}");
    }
    assert_eq!(
        bag.messages.len(),
        expected.iter().map(|e| e.1).sum::<usize>()
    );
    assert!(bag
        .messages
        .windows(2)
        .all(|w| w[0].log_time <= w[1].log_time));
    // Every message is a std_msgs/String.
    for m in &bag.messages {
        assert!(matches!(bag.decode(m), Some(Ok(Decoded::String(_)))));
    }
    // The single-file talker bag: zstd chunks, the talker's strings.
    let talker = Bag::open(&data("talker")).unwrap();
    let texts: Vec<String> = talker
        .messages
        .iter()
        .filter(|m| m.topic == "/topic")
        .map(|m| match talker.decode(m) {
            Some(Ok(Decoded::String(s))) => s,
            other => panic!("{other:?}"),
        })
        .collect();
    let expected: Vec<String> = (0..10).map(|i| format!("Hello, world! {i}")).collect();
    assert_eq!(texts, expected);
}

#[test]
fn bad_bags_are_named_errors() {
    let dir = std::env::temp_dir().join(format!("rowslam-bags-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bytes = std::fs::read(data("nav2_turtlebot.mcap")).unwrap();
    // Cut in the middle of a chunk; then one byte flipped in the magic.
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let err = Bag::open(&cut).unwrap_err().to_string();
    assert!(
        err.contains("cut.mcap") && err.contains("not a readable MCAP file"),
        "{err}"
    );
    let mut bad = bytes.clone();
    bad[1] ^= 0xff;
    let corrupt = dir.join("corrupt.mcap");
    std::fs::write(&corrupt, &bad).unwrap();
    let err = Bag::open(&corrupt).unwrap_err().to_string();
    assert!(err.contains("corrupt.mcap"), "{err}");
    let err = Bag::open(&data("talker_sqlite3")).unwrap_err().to_string();
    assert!(
        err.contains("sqlite3") && err.contains("metadata.yaml"),
        "{err}"
    );
    let err = Bag::open(&dir.join("missing.mcap"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.mcap"), "{err}");
    // A message whose bytes were cut is a decode error naming the topic.
    let nav = Bag::open(&data("nav2_turtlebot.mcap")).unwrap();
    let mut m = nav
        .messages
        .iter()
        .find(|m| m.topic == "/odom")
        .unwrap()
        .clone();
    m.data.truncate(40);
    let err = nav.decode(&m).unwrap().unwrap_err().to_string();
    assert!(
        err.contains("/odom") && err.contains("nav_msgs/msg/Odometry"),
        "{err}"
    );
}

/// The sensor messages of a field run, written by the Python mcap-ros2-support
/// writer (scripts/write_test_bag.py, an independent CDR encoder) and decoded here
/// field by field; skipped without that Python (scripts/setup_python.sh).
#[test]
fn sensor_messages_written_by_python_decode_to_their_values() {
    let python = std::env::var_os("ROWSLAM_TOOLS_PYTHON")
        .map(PathBuf::from)
        .or_else(|| {
            Some(Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"))
                .filter(|p| p.exists())
        });
    let Some(python) = python else {
        eprintln!("no Python with mcap-ros2-support: skipped");
        return;
    };
    let out = std::env::temp_dir().join(format!("rowslam-sensors-{}.mcap", std::process::id()));
    let run = std::process::Command::new(python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/write_test_bag.py"))
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let truth: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let bag = Bag::open(&out).unwrap();
    assert_eq!(bag.messages.len(), 6);
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    let fs = |v: &serde_json::Value| v.as_array().unwrap().iter().map(f).collect::<Vec<f64>>();
    for m in &bag.messages {
        let want = &truth[m.topic.as_str()]["msg"];
        assert_eq!(truth[m.topic.as_str()]["type"], m.type_name.as_str());
        let decoded = bag.decode(m).unwrap().unwrap();
        let header = |h: &rowslam::bag::cdr::Header| {
            assert_eq!(
                h.stamp.sec as i64,
                want["header"]["stamp"]["sec"].as_i64().unwrap()
            );
            assert_eq!(
                h.stamp.nanosec as u64,
                want["header"]["stamp"]["nanosec"].as_u64().unwrap()
            );
            assert_eq!(h.frame_id, want["header"]["frame_id"].as_str().unwrap());
        };
        match decoded {
            Decoded::Imu(imu) => {
                header(&imu.header);
                let o = &want["orientation"];
                assert_eq!(
                    imu.orientation,
                    [f(&o["x"]), f(&o["y"]), f(&o["z"]), f(&o["w"])]
                );
                assert_eq!(
                    imu.orientation_covariance.to_vec(),
                    fs(&want["orientation_covariance"])
                );
                assert_eq!(imu.angular_velocity[2], f(&want["angular_velocity"]["z"]));
                assert_eq!(
                    imu.linear_acceleration[2],
                    f(&want["linear_acceleration"]["z"])
                );
                assert_eq!(
                    imu.linear_acceleration_covariance.to_vec(),
                    fs(&want["linear_acceleration_covariance"])
                );
            }
            Decoded::NavSatFix(fix) => {
                header(&fix.header);
                assert_eq!(
                    fix.status as i64,
                    want["status"]["status"].as_i64().unwrap()
                );
                assert_eq!(
                    fix.service as u64,
                    want["status"]["service"].as_u64().unwrap()
                );
                assert_eq!(
                    [fix.latitude, fix.longitude, fix.altitude],
                    [
                        f(&want["latitude"]),
                        f(&want["longitude"]),
                        f(&want["altitude"])
                    ]
                );
                assert_eq!(
                    fix.position_covariance.to_vec(),
                    fs(&want["position_covariance"])
                );
                assert_eq!(
                    fix.position_covariance_type as u64,
                    want["position_covariance_type"].as_u64().unwrap()
                );
            }
            Decoded::CameraInfo(info) => {
                header(&info.header);
                assert_eq!((info.height, info.width), (480, 640));
                assert_eq!(info.distortion_model, "plumb_bob");
                assert_eq!(info.d, fs(&want["d"]));
                assert_eq!(info.k.to_vec(), fs(&want["k"]));
                assert_eq!(info.p.to_vec(), fs(&want["p"]));
                assert_eq!(info.roi, [1, 2, 3, 4]);
                assert!(info.do_rectify);
            }
            Decoded::Image(image) => {
                header(&image.header);
                let data: Vec<u8> = want["data"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_u64().unwrap() as u8)
                    .collect();
                assert_eq!(image.data, data);
                if m.type_name.ends_with("CompressedImage") {
                    assert_eq!(image.format, "jpeg");
                } else {
                    assert_eq!((image.height, image.width, image.step), (2, 3, 6));
                    assert_eq!(image.encoding, "16UC1");
                    assert!(!image.is_bigendian);
                }
            }
            Decoded::Detections(d) => {
                let (h, list) = *d;
                header(&h);
                let want_list = want["detections"].as_array().unwrap();
                assert_eq!(list.len(), want_list.len());
                for (got, w) in list.iter().zip(want_list) {
                    let c = &w["bbox"]["center"];
                    assert_eq!(
                        got.center,
                        [
                            f(&c["position"]["x"]),
                            f(&c["position"]["y"]),
                            f(&c["theta"])
                        ]
                    );
                    assert_eq!(got.size, [f(&w["bbox"]["size_x"]), f(&w["bbox"]["size_y"])]);
                    assert_eq!(got.id, w["id"].as_str().unwrap());
                    assert_eq!(got.results.len(), w["results"].as_array().unwrap().len());
                    for (r, wr) in got.results.iter().zip(w["results"].as_array().unwrap()) {
                        assert_eq!(r.class_id, wr["hypothesis"]["class_id"].as_str().unwrap());
                        assert_eq!(r.score, f(&wr["hypothesis"]["score"]));
                        assert_eq!(r.pose.orientation[3], 1.0);
                    }
                }
            }
            other => panic!("unexpected {other:?}"),
        }
    }
    let _ = std::fs::remove_file(&out);
}

mod written {
    //! Bags written by rowslam's BagWriter: read back by the Rust reader, by
    //! two Python readers (scripts/read_bag.py) and byte-identical on a rerun.

    use std::path::{Path, PathBuf};

    use rowslam::bag::cdr::{self, *};
    use rowslam::bag::writer::BagWriter;
    use rowslam::bag::Bag;

    fn header(frame: &str, sec: i32) -> Header {
        Header {
            stamp: Time {
                sec,
                nanosec: 250_000_001,
            },
            frame_id: frame.into(),
        }
    }

    fn filled<const N: usize>(scale: f64) -> [f64; N] {
        std::array::from_fn(|i| (i as f64 - 2.5) * scale)
    }

    fn pose(k: f64) -> Pose {
        Pose {
            position: [0.31 * k, -1.7 * k, 0.05],
            orientation: [0.0, 0.0, 0.38268343236508984, 0.9238795325112867],
        }
    }

    fn image(sec: i32, encoding: &str, width: u32, bytes_per_px: u32) -> Image {
        let (height, step) = (3, width * bytes_per_px);
        Image {
            header: header("side_color_optical", sec),
            height,
            width,
            encoding: encoding.into(),
            is_bigendian: false,
            step,
            format: String::new(),
            data: (0..height * step).map(|i| (i * 7 % 251) as u8).collect(),
        }
    }

    fn compressed(sec: i32, format: &str) -> Image {
        Image {
            header: header("side_color_optical", sec),
            height: 0,
            width: 0,
            encoding: String::new(),
            is_bigendian: false,
            step: 0,
            format: format.into(),
            data: vec![0xff, 0xd8, 0xff, 0xe0, 1, 2, 3],
        }
    }

    /// One message of every writable type on the field-run topics
    /// (ARCHITECTURE/DESIGN "Field-run format"): topic, type, value, encoding.
    fn messages() -> Vec<(&'static str, &'static str, Decoded, Vec<u8>)> {
        let odom = Odometry {
            header: header("odom", 100),
            child_frame_id: "base_link".into(),
            pose: pose(1.0),
            pose_covariance: filled::<36>(1e-3),
            twist: [0.3, 0.0, 0.0, 0.0, 0.0, 0.01],
            twist_covariance: filled::<36>(2e-3),
        };
        let tf = vec![
            TransformStamped {
                header: header("base_link", 0),
                child_frame_id: "side_link".into(),
                transform: pose(0.5),
            },
            TransformStamped {
                header: header("base_link", 0),
                child_frame_id: "back_imu".into(),
                transform: pose(-0.5),
            },
        ];
        let imu = Imu {
            header: header("back_imu", 101),
            orientation: [0.0, 0.0, 0.0, 1.0],
            orientation_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            angular_velocity: [0.001, -0.002, 0.05],
            angular_velocity_covariance: filled::<9>(1e-6),
            linear_acceleration: [0.02, 0.01, 9.81],
            linear_acceleration_covariance: filled::<9>(1e-4),
        };
        let fix = NavSatFix {
            header: header("gnss", 102),
            status: 2,
            service: 1,
            latitude: 40.0648123456789,
            longitude: -88.2089987654321,
            altitude: 221.25,
            position_covariance: [4e-4, 0.0, 0.0, 0.0, 4e-4, 0.0, 0.0, 0.0, 1.6e-3],
            position_covariance_type: 2,
        };
        let info = CameraInfo {
            header: header("side_color_optical", 103),
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.1, -0.2, 0.001, 0.002, 0.0],
            k: [615.0, 0.0, 320.0, 0.0, 615.0, 240.0, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                615.0, 0.0, 320.0, 0.0, 0.0, 615.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
            binning_x: 0,
            binning_y: 0,
            roi: [1, 2, 3, 4],
            do_rectify: true,
        };
        let detection = |id: &str, class: &str| Detection2D {
            header: header("side_color_optical", 104),
            results: vec![Hypothesis {
                class_id: class.into(),
                score: 0.87,
                pose: pose(0.0),
                covariance: filled::<36>(0.0),
            }],
            center: [312.5, 240.25, 0.0],
            size: [14.0, 180.5],
            id: id.into(),
        };
        let boxes = (
            header("side_color_optical", 104),
            vec![
                detection("s305", "stalk"),
                detection("", "weed"),
                Detection2D {
                    results: vec![],
                    ..detection("x", "")
                },
            ],
        );
        let color = image(105, "rgb8", 5, 3);
        let depth = image(105, "16UC1", 4, 2);
        let jpeg = compressed(106, "jpeg");
        let png = compressed(106, "16UC1; compressedDepth png");
        let amcl = PoseWithCovarianceStamped {
            header: header("map", 107),
            pose: pose(2.0),
            covariance: filled::<36>(0.01),
        };
        vec![
            (
                "/odom",
                "nav_msgs/msg/Odometry",
                Decoded::Odometry(Box::new(odom.clone())),
                encode_odometry(&odom),
            ),
            (
                "/tf_static",
                "tf2_msgs/msg/TFMessage",
                Decoded::Tf(tf.clone()),
                encode_tf(&tf),
            ),
            (
                "/back/imu",
                "sensor_msgs/msg/Imu",
                Decoded::Imu(Box::new(imu.clone())),
                encode_imu(&imu),
            ),
            (
                "/gnss/fix",
                "sensor_msgs/msg/NavSatFix",
                Decoded::NavSatFix(Box::new(fix.clone())),
                encode_nav_sat_fix(&fix),
            ),
            (
                "/side/color/camera_info",
                "sensor_msgs/msg/CameraInfo",
                Decoded::CameraInfo(Box::new(info.clone())),
                encode_camera_info(&info),
            ),
            (
                "/side/detections",
                "vision_msgs/msg/Detection2DArray",
                Decoded::Detections(Box::new(boxes.clone())),
                encode_detections(&boxes.0, &boxes.1),
            ),
            (
                "/side/color/image_raw",
                "sensor_msgs/msg/Image",
                Decoded::Image(Box::new(color.clone())),
                encode_image(&color),
            ),
            (
                "/side/aligned_depth_to_color/image_raw",
                "sensor_msgs/msg/Image",
                Decoded::Image(Box::new(depth.clone())),
                encode_image(&depth),
            ),
            (
                "/side/color/image_raw/compressed",
                "sensor_msgs/msg/CompressedImage",
                Decoded::Image(Box::new(jpeg.clone())),
                encode_compressed_image(&jpeg),
            ),
            (
                "/side/aligned_depth_to_color/image_raw/compressedDepth",
                "sensor_msgs/msg/CompressedImage",
                Decoded::Image(Box::new(png.clone())),
                encode_compressed_image(&png),
            ),
            (
                "/amcl_pose",
                "geometry_msgs/msg/PoseWithCovarianceStamped",
                Decoded::PoseWithCovariance(Box::new(amcl.clone())),
                encode_pose_with_covariance(&amcl),
            ),
            (
                "/chatter",
                "std_msgs/msg/String",
                Decoded::String("odd".into()),
                cdr::encode_string("odd"),
            ),
        ]
    }

    /// A definition without comments, blank lines and repeated spaces.
    fn normalized(text: &str) -> Vec<String> {
        text.lines()
            .map(|l| l.split('#').next().unwrap_or(""))
            .map(|l| l.split_whitespace().collect::<Vec<_>>().join(" "))
            .filter(|l| !l.is_empty())
            .collect()
    }

    /// The stored definitions of a real rosbag2 recording (nav2_turtlebot.mcap)
    /// equal ours once comments are dropped: same nested types, same order,
    /// same fields.
    #[test]
    fn definitions_match_a_recorded_bag() {
        let bytes = std::fs::read(super::data("nav2_turtlebot.mcap")).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let mut checked = 0;
        for schema in summary.schemas.values() {
            let ours = rowslam::bag::schemas::message_definition(&schema.name).unwrap();
            let theirs = String::from_utf8(schema.data.to_vec()).unwrap();
            assert_eq!(normalized(&ours), normalized(&theirs), "{}", schema.name);
            assert_eq!(schema.encoding, "ros2msg");
            checked += 1;
        }
        assert_eq!(checked, 3);
    }

    fn temp(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("rowslam-bagwriter-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    /// Writes every message of [`messages`] at 1 ms steps from t = 1.7e18 ns.
    fn write_bag(dir: &Path) {
        let mut bag = BagWriter::create(dir).unwrap();
        for (i, (topic, type_name, _, cdr)) in messages().iter().enumerate() {
            let handle = bag.add_topic(topic, type_name).unwrap();
            bag.write(
                handle,
                1_700_000_000_000_000_000 + i as u64 * 1_000_000,
                cdr,
            )
            .unwrap();
        }
        bag.finish().unwrap();
    }

    fn python() -> Option<PathBuf> {
        std::env::var_os("ROWSLAM_TOOLS_PYTHON")
            .map(PathBuf::from)
            .or_else(|| {
                Some(Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"))
                    .filter(|p| p.exists())
            })
    }

    #[test]
    fn every_type_reads_back_in_rust_and_in_both_python_readers() {
        let dir = temp("every-type");
        write_bag(&dir);
        let bag = Bag::open(&dir).unwrap();
        let expected = messages();
        assert_eq!(bag.messages.len(), expected.len());
        for (m, (topic, type_name, value, _)) in bag.messages.iter().zip(&expected) {
            assert_eq!(
                (m.topic.as_str(), m.type_name.as_str()),
                (*topic, *type_name)
            );
            assert_eq!(m.encoding, "cdr");
            assert_eq!(&bag.decode(m).unwrap().unwrap(), value, "{topic}");
        }
        let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
        assert!(yaml.contains("  message_count: 12\n") && yaml.contains("nanoseconds: 11000000\n"));
        let Some(python) = python() else {
            eprintln!("no Python with mcap-ros2-support and rosbags: Python readers skipped");
            std::fs::remove_dir_all(&dir).unwrap();
            return;
        };
        let run = std::process::Command::new(python)
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/read_bag.py"))
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
        for reader in ["mcap", "rosbags"] {
            for (topic, ..) in &expected {
                assert_eq!(report[reader][topic], 1, "{reader} {topic}: {report}");
            }
            assert_eq!(report[reader].as_object().unwrap().len(), expected.len());
        }
        assert_eq!(report["humble_mismatches"], serde_json::json!([]));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_same_messages_give_byte_identical_folders() {
        let (a, b) = (temp("same-a"), temp("same-b"));
        write_bag(&a);
        write_bag(&b);
        for file in ["bag_0.mcap", "metadata.yaml"] {
            let (x, y) = (
                std::fs::read(a.join(file)).unwrap(),
                std::fs::read(b.join(file)).unwrap(),
            );
            assert!(x == y, "{file} differs between two writes");
        }
        let mut names: Vec<_> = std::fs::read_dir(&a)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        names.sort();
        assert_eq!(names, ["bag_0.mcap", "metadata.yaml"]);
        std::fs::remove_dir_all(&a).unwrap();
        std::fs::remove_dir_all(&b).unwrap();
    }

    /// A cut or corrupted bag_0.mcap is an error naming it, never a panic.
    #[test]
    fn a_damaged_written_bag_is_a_named_error() {
        let dir = temp("damaged");
        write_bag(&dir);
        let file = dir.join("bag_0.mcap");
        let bytes = std::fs::read(&file).unwrap();
        std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
        let err = Bag::open(&dir).unwrap_err().to_string();
        assert!(
            err.contains("bag_0.mcap") && err.contains("not a readable MCAP file"),
            "{err}"
        );
        // Every cut: an error (never a panic, never a silently shorter bag).
        for cut in (0..bytes.len()).step_by(bytes.len() / 40) {
            std::fs::write(&file, &bytes[..cut]).unwrap();
            let err = Bag::open(&dir).unwrap_err().to_string();
            assert!(err.contains("bag_0.mcap"), "cut at {cut}: {err}");
        }
        // One flipped byte inside the zstd chunk.
        let mut bad = bytes.clone();
        bad[bytes.len() / 3] ^= 0x5a;
        std::fs::write(&file, &bad).unwrap();
        let err = Bag::open(&dir).unwrap_err().to_string();
        assert!(err.contains("bag_0.mcap"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
