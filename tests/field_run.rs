//! `rowslam map` on bags as a user has them: a rendered run maps close to the
//! geometry-level graph of the same run, byte for byte the same each time (the
//! boxes from the bag's detections topic, to compare the two paths on the same
//! boxes; tests/vision_map.rs maps with the detector); bags
//! without the topics it needs, truncated bags and corrupt frames get a named
//! error or are mapped as far as they go, never a panic.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use common::{err, ok, s};
use rowslam::bag::writer::BagWriter;
use rowslam::bag::Bag;

/// One rendered run for every test here: a 4 m conventional row at 10 Hz.
fn rendered() -> &'static PathBuf {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let run = common::scratch("fieldrun", "run").join("run");
        ok(&[
            "simulate",
            "--preset",
            "conventional",
            "--seed",
            "2",
            "--length-m",
            "4",
            "--set",
            "run.headland_m=0.5",
            "--render",
            "--fps",
            "10",
            "--force",
            "-o",
            s(&run),
        ]);
        run
    })
}

/// The boxes of the simulated detector, as the geometry-level graph has them.
const TOPIC: [&str; 2] = ["--detections-topic", "/side/detections"];

fn map_json(bag: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["map", s(bag), "-o", s(out), "--force", "--json"];
    args.extend_from_slice(extra);
    serde_json::from_str(&ok(&args)).unwrap()
}

/// A copy of `bag` as a rosbag2 folder at `dir`, its messages passed through
/// `edit` (which may drop one by returning `None`).
fn rewrite(bag: &Path, dir: &Path, mut edit: impl FnMut(&str, Vec<u8>) -> Option<Vec<u8>>) {
    let source = Bag::open(bag).unwrap();
    let mut writer = BagWriter::create(dir).unwrap();
    let mut handles = std::collections::BTreeMap::new();
    for m in &source.messages {
        let Some(data) = edit(&m.topic, m.data.clone()) else {
            continue;
        };
        let handle = match handles.get(&m.topic) {
            Some(h) => *h,
            None => {
                let h = writer.add_topic(&m.topic, &m.type_name).unwrap();
                handles.insert(m.topic.clone(), h);
                h
            }
        };
        writer.write(handle, m.log_time, &data).unwrap();
    }
    writer.finish().unwrap();
}

#[test]
fn a_rendered_bag_maps_close_to_the_graph_of_the_same_run() {
    let run = rendered();
    let out = common::scratch("fieldrun", "close");
    let bag = map_json(&run.join("bag"), &out.join("map"), &TOPIC);
    let m = &bag["metrics"];
    let result = out.join("joint.result.json");
    ok(&["optimize", s(&run.join("graph.json")), "-o", s(&result)]);
    let graph: serde_json::Value =
        serde_json::from_str(&ok(&["eval", s(&result), "--json"])).unwrap();
    let (eps_bag, eps_graph) = (
        m["eps1_cm"].as_f64().unwrap(),
        graph["eps1_cm"].as_f64().unwrap(),
    );
    assert!(
        eps_bag < 1.5 * eps_graph + 0.1,
        "ε1 bag {eps_bag} graph {eps_graph}"
    );
    for key in ["recall", "precision"] {
        let (a, b) = (m[key].as_f64().unwrap(), graph[key].as_f64().unwrap());
        assert!((a - b).abs() < 0.08, "{key}: bag {a} graph {b}");
    }
    assert!(m["abs_rmse_cm"].as_f64().unwrap() < 15.0, "{m}");
    for stage in ["read", "keyframes", "frames", "matches", "build", "solve"] {
        assert!(
            bag["stages"][stage]["seconds"].as_f64().is_some(),
            "{stage}: {bag}"
        );
    }
    // The result is what `eval` reads back from the written files.
    let again: serde_json::Value = serde_json::from_str(&ok(&[
        "eval",
        s(&out.join("map/joint.result.json")),
        "--json",
    ]))
    .unwrap();
    assert_eq!(again["eps1_cm"], m["eps1_cm"]);
}

#[test]
fn the_same_bag_gives_the_same_graph_and_map() {
    let run = rendered();
    let out = common::scratch("fieldrun", "same");
    map_json(&run.join("bag"), &out.join("a"), &TOPIC);
    map_json(&run.join("bag"), &out.join("b"), &TOPIC);
    let read = |p: PathBuf| std::fs::read(p).unwrap();
    assert!(read(out.join("a/graph.json")) == read(out.join("b/graph.json")));
    let stalks = |p: PathBuf| {
        let v: serde_json::Value = serde_json::from_slice(&read(p)).unwrap();
        (v["stalks"].clone(), v["poses"].clone())
    };
    assert_eq!(
        stalks(out.join("a/joint.result.json")),
        stalks(out.join("b/joint.result.json"))
    );
}

#[test]
fn bags_without_cameras_or_odometry_get_named_errors() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/bags");
    let out = common::scratch("fieldrun", "named");
    for (bag, topic) in [
        ("nav2_turtlebot.mcap", "/side/detections"),
        ("wbag_split", "/odom"),
        ("talker", "/odom"),
    ] {
        let e = err(&[
            "map",
            s(&shipped.join(bag)),
            "-o",
            s(&out.join(bag)),
            TOPIC[0],
            TOPIC[1],
        ]);
        assert!(e.contains(topic) && !e.contains("panicked"), "{bag}: {e}");
        // With the detector, the side camera's frames are what it lacks.
        let e = err(&["map", s(&shipped.join(bag)), "-o", s(&out.join(bag))]);
        assert!(
            e.contains("/side/color/image_raw") && !e.contains("/side/detections"),
            "{bag}: {e}"
        );
    }
    let run = rendered();
    for dropped in ["/odom", "/tf_static"] {
        let bag = out.join(format!("without{}", dropped.replace('/', "_")));
        rewrite(&run.join("bag"), &bag, |topic, data| {
            (topic != dropped).then_some(data)
        });
        let e = err(&["map", s(&bag), "-o", s(&out.join("x"))]);
        assert!(
            e.contains(dropped) && !e.contains("panicked"),
            "{dropped}: {e}"
        );
    }
}

#[test]
fn a_truncated_bag_maps_what_it_holds_and_says_where_it_stopped() {
    let run = rendered();
    let out = common::scratch("fieldrun", "truncated");
    let mcap = run.join("bag/bag_0.mcap");
    let bytes = std::fs::read(&mcap).unwrap();
    let cut = out.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let whole = map_json(&run.join("bag"), &out.join("whole"), &TOPIC);
    let part = map_json(
        &cut,
        &out.join("part"),
        &["--truth", s(&run.join("truth.json")), TOPIC[0], TOPIC[1]],
    );
    let stops = part["stops"].as_array().unwrap();
    assert_eq!(stops.len(), 1, "{part}");
    assert!(stops[0].as_str().unwrap().contains("cut.mcap"), "{stops:?}");
    let (k_whole, k_part) = (
        whole["keyframes"].as_u64().unwrap(),
        part["keyframes"].as_u64().unwrap(),
    );
    assert!(
        k_part < k_whole && k_part > k_whole / 3,
        "{k_part} of {k_whole}"
    );
}

#[test]
fn a_corrupt_frame_is_skipped_and_counted() {
    let run = rendered();
    let out = common::scratch("fieldrun", "corrupt");
    let bag = out.join("bag");
    let mut side_frames = 0u64;
    rewrite(&run.join("bag"), &bag, |topic, mut data| {
        if topic == "/side/color/image_raw/compressed" {
            side_frames += 1;
            if side_frames % 10 == 5 {
                // Keep the CDR valid; the JPEG inside loses its start marker.
                let soi = data
                    .windows(3)
                    .position(|w| w == [0xff, 0xd8, 0xff])
                    .unwrap();
                data[soi..soi + 3].fill(0);
            }
        }
        Some(data)
    });
    // With the detector, which reads every side frame: it skips and counts
    // the corrupt ones as well.
    let clean = map_json(&run.join("bag"), &out.join("clean"), &[]);
    let summary = map_json(
        &bag,
        &out.join("map"),
        &["--truth", s(&run.join("truth.json"))],
    );
    let detector = &summary["stages"]["detector"]["counts"];
    assert_eq!(
        detector["undecodable"].as_u64(),
        Some(side_frames / 10 + u64::from(side_frames % 10 >= 5)),
        "{detector}"
    );
    let frames = &summary["stages"]["frames"]["counts"];
    let clean_frames = &clean["stages"]["frames"]["counts"];
    let skipped = frames["undecodable"].as_u64().unwrap()
        + clean_frames["side_frames"].as_u64().unwrap()
        - frames["side_frames"].as_u64().unwrap();
    assert!(skipped >= 1, "{frames}");
    assert!(
        summary["metrics"]["eps1_cm"].as_f64().unwrap() < 2.0,
        "{summary}"
    );
}

#[test]
fn both_rows_map_from_two_side_cameras() {
    let dir = common::scratch("fieldrun", "two");
    let run = dir.join("run");
    ok(&[
        "simulate",
        "--preset",
        "conventional",
        "--seed",
        "4",
        "--length-m",
        "3",
        "--set",
        "run.headland_m=0.5",
        "--set",
        "cameras.side_cameras=2",
        "--render",
        "--fps",
        "10",
        "--force",
        "-o",
        s(&run),
    ]);
    let summary = map_json(&run.join("bag"), &dir.join("map"), &["--two-sides"]);
    let graph: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("map/graph.json")).unwrap()).unwrap();
    let cameras: Vec<&str> = graph["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(cameras, ["front", "side", "side_left"]);
    let on_left = graph["factors"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["kind"] == "stalk_detection" && f["measurement"]["camera"] == 2)
        .count();
    assert!(on_left > 20, "{on_left} boxes of the left row");
    let m = &summary["metrics"];
    assert!(
        m["eps1_cm"].as_f64().unwrap() < 1.2 && m["recall"].as_f64().unwrap() > 0.9,
        "{m}"
    );
}
