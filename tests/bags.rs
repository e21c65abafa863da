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
