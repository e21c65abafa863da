//! Rendered field runs as a user makes them: `rowslam simulate --render` writes a
//! ROS 2 bag that our reader and the Python ROS readers decode message by
//! message, that is byte-identical for the same scenario and seed, whose truth
//! boxes and front depth agree with the scene's truth, and that a killed run
//! never leaves looking complete.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use common::{err, ok, s, tools_python};
use rowslam::bag::Bag;

fn scratch(name: &str) -> std::path::PathBuf {
    common::scratch("render", name)
}

/// A short run: 1 m of row and 0.5 m headlands at 5 Hz.
fn render(run: &Path, preset: &str, extra: &[&str]) -> String {
    let mut args = vec![
        "simulate",
        "--preset",
        preset,
        "--seed",
        "3",
        "--length-m",
        "1",
        "--set",
        "run.headland_m=0.5",
        "--render",
        "--fps",
        "5",
        "--force",
        "-o",
        s(run),
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

#[test]
fn a_rendered_run_is_a_bag_with_every_topic_and_every_message_decodes() {
    let dir = scratch("topics");
    let run = dir.join("run");
    let coco = dir.join("coco");
    render(&run, "conventional", &["--export-coco", s(&coco)]);
    let bag = Bag::open(&run.join("bag")).unwrap();
    let topics = bag.topics();
    let truth: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("truth.json")).unwrap()).unwrap();
    let frames = truth["frames"].as_array().unwrap().len();
    // 2 m at 0.3 m/s: keyframes at 6 Hz up to 40/6 s, frames every 0.2 s to it.
    let keyframes = 41;
    let last = 40.0 / 6.0;
    assert_eq!(frames, (last * 5.0f64).floor() as usize + 1);
    for camera in ["front", "side", "back"] {
        for topic in [
            format!("/{camera}/color/image_raw/compressed"),
            format!("/{camera}/aligned_depth_to_color/image_raw/compressedDepth"),
            format!("/{camera}/color/camera_info"),
        ] {
            assert_eq!(topics[&topic].count, frames, "{topic}");
        }
    }
    assert_eq!(topics["/truth/side/detections"].count, frames);
    assert_eq!(
        topics["/back/imu"].count,
        (last * 200.0f64).floor() as usize + 1
    );
    assert_eq!(topics["/odom"].count, keyframes, "every keyframe");
    assert_eq!(topics["/side/detections"].count, frames, "every side frame");
    assert_eq!(topics["/tf_static"].count, 1);
    assert!(topics["/gnss/fix"].count > 0);
    for m in &bag.messages {
        bag.decode(m)
            .unwrap_or_else(|| panic!("{}: unknown type {}", m.topic, m.type_name))
            .unwrap();
    }
    // The COCO folder has one image per side frame and one box per truth box.
    let annotations: serde_json::Value =
        serde_json::from_slice(&std::fs::read(coco.join("annotations.json")).unwrap()).unwrap();
    assert_eq!(annotations["images"].as_array().unwrap().len(), frames);
    let truth_boxes: usize = bag
        .messages
        .iter()
        .filter(|m| m.topic == "/truth/side/detections")
        .map(|m| match bag.decode(m).unwrap().unwrap() {
            rowslam::bag::cdr::Decoded::Detections(d) => d.1.len(),
            _ => unreachable!(),
        })
        .sum();
    assert!(truth_boxes > 0);
    assert_eq!(
        annotations["annotations"].as_array().unwrap().len(),
        truth_boxes
    );
    for image in annotations["images"].as_array().unwrap() {
        assert!(coco.join(image["file_name"].as_str().unwrap()).exists());
    }
    // Slivers under 1/300 of the frame are iscrowd (ignored by COCOeval), and
    // the rule is written into the file.
    let pixels = 640.0 * 480.0;
    for a in annotations["annotations"].as_array().unwrap() {
        let crowd = a["area"].as_f64().unwrap() < pixels / 300.0;
        assert_eq!(a["iscrowd"].as_u64().unwrap() == 1, crowd, "{a}");
    }
    assert!(annotations["info"]["crowd_rule"]
        .as_str()
        .unwrap()
        .contains("1/300"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_same_scenario_and_seed_give_byte_identical_bags() {
    let dir = scratch("determinism");
    let (a, b) = (dir.join("a"), dir.join("b"));
    render(&a, "windy", &[]);
    render(&b, "windy", &[]);
    for file in [
        "bag/bag_0.mcap",
        "bag/metadata.yaml",
        "truth.json",
        "graph.json",
    ] {
        let (x, y) = (
            std::fs::read(a.join(file)).unwrap(),
            std::fs::read(b.join(file)).unwrap(),
        );
        assert!(x == y, "{file} differs between two renders");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn python_ros_readers_decode_every_message() {
    let Some(python) = tools_python() else {
        eprintln!("no Python with mcap-ros2-support and rosbags: skipped");
        return;
    };
    let dir = scratch("python");
    let run = dir.join("run");
    render(&run, "organic", &[]);
    let out = Command::new(python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/read_bag.py"))
        .arg(run.join("bag"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let counts: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let bag = Bag::open(&run.join("bag")).unwrap();
    let want: BTreeMap<String, usize> = bag
        .topics()
        .into_iter()
        .map(|(topic, info)| (topic, info.count))
        .collect();
    for reader in ["mcap", "rosbags"] {
        let got: BTreeMap<String, usize> = serde_json::from_value(counts[reader].clone())
            .unwrap_or_else(|e| {
                panic!("{reader}: {e} in {counts}");
            });
        assert_eq!(got, want, "{reader} decoded other counts");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The front depth gives the true ground normal by the paper's method, and
/// every truth box sits on its stalk's projected axis at the stalk's range.
#[test]
fn rendered_pixels_agree_with_the_scene_truth() {
    let dir = scratch("realism");
    let run = dir.join("run");
    render(&run, "conventional", &[]);
    let out = ok(&["realism", s(&run), "--json"]);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let r = &v["realism"];
    let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
    assert!(f("ground_fits") >= 0.9 * f("front_frames"), "{r}");
    assert!(f("ground_normal_median_deg") <= 0.5, "{r}");
    assert!(f("ground_normal_p95_deg") <= 1.0, "{r}");
    assert!(f("truth_boxes") > 20.0, "{r}");
    assert!(f("boxes_in_silhouette") >= 0.95, "{r}");
    assert!(f("box_axis_offset_median_px") <= 3.0, "{r}");
    assert!(f("box_depth_error_median_m") <= 0.01, "{r}");
    // A scenario whose front camera is not the bag's frames' size: a named
    // error, not pixels read by the wrong stride.
    let scenario = run.join("scenario.toml");
    let text = std::fs::read_to_string(&scenario).unwrap();
    let at = text.find("[cameras.front_intrinsics]").unwrap();
    let width = at + text[at..].find("width = ").unwrap();
    let end = width + text[width..].find('\n').unwrap();
    let w: u32 = text[width + 8..end].trim().parse().unwrap();
    let edited = format!("{}width = {}{}", &text[..width], w + 2, &text[end..]);
    std::fs::write(&scenario, edited).unwrap();
    let e = err(&["realism", s(&run)]);
    assert!(
        e.contains(&format!("is {w}×")) && e.contains(&format!("the scenario's camera {}×", w + 2)),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A render killed half-way leaves no run folder (only a hidden staging one),
/// and an existing run it was replacing is untouched.
#[test]
fn a_killed_render_leaves_no_bag_that_looks_complete() {
    let dir = scratch("killed");
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("truth.json"), b"old run").unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_rowslam"))
        .args([
            "simulate",
            "--preset",
            "conventional",
            "--length-m",
            "20",
            "--render",
            "--fps",
            "30",
            "--force",
            "-o",
            s(&run),
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait until rendering has begun (a staging folder with a bag in progress).
    let started = std::time::Instant::now();
    loop {
        let staging = std::fs::read_dir(&dir).unwrap().flatten().any(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            name.starts_with(".run.partial") && e.path().join("bag.partial").exists()
        });
        if staging || started.elapsed().as_secs() > 60 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(std::fs::read(run.join("truth.json")).unwrap(), b"old run");
    assert!(!run.join("bag").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The shipped rendered runs are what `scripts/make_datasets.sh` makes, byte for
/// byte (the windy one here: the others differ only in their flags' values).
#[test]
fn the_shipped_rendered_run_regenerates_byte_for_byte() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/rendered/windy");
    let dir = scratch("shipped");
    let run = dir.join("windy");
    ok(&[
        "simulate",
        "--preset",
        "windy",
        "--seed",
        "1",
        "--length-m",
        "2.5",
        "--set",
        "run.headland_m=0.5",
        "--camera-model",
        "d435-424x240",
        "--render",
        "--fps",
        "1",
        "--jpeg-quality",
        "80",
        "-o",
        s(&run),
    ]);
    for file in [
        "scenario.toml",
        "truth.json",
        "graph.json",
        "bag/metadata.yaml",
        "bag/bag_0.mcap",
    ] {
        let (a, b) = (
            std::fs::read(shipped.join(file)).unwrap(),
            std::fs::read(run.join(file)).unwrap(),
        );
        assert!(
            a == b,
            "datasets/rendered/windy/{file} differs: run scripts/make_datasets.sh"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every shipped run is a bag our reader decodes whole, within 5 MB.
#[test]
fn every_shipped_rendered_run_decodes_and_is_small() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/rendered");
    for preset in ["conventional", "organic", "windy", "consistent"] {
        let bag_dir = root.join(preset).join("bag");
        let size = std::fs::metadata(bag_dir.join("bag_0.mcap")).unwrap().len();
        assert!(size < 5_000_000, "{preset}: {size} bytes");
        let bag = Bag::open(&bag_dir).unwrap();
        for m in &bag.messages {
            bag.decode(m).unwrap().unwrap();
        }
        assert!(
            bag.topics().contains_key("/truth/side/detections"),
            "{preset}"
        );
    }
}
