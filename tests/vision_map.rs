//! `rowslam map` with its own vision: the shipped stalk detector on the side
//! frames and a tracker (SORT, or the paper's optical-flow baseline) in place
//! of the bag's detections topic, scored against the rendered run's truth.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use common::{err, ok, s};

/// One rendered run for every test here: a 4 m conventional row at 10 Hz.
fn rendered() -> &'static PathBuf {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let run = common::scratch("vision", "run").join("run");
        ok(&[
            "simulate",
            "--preset",
            "conventional",
            "--seed",
            "5",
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

fn map_json(bag: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["map", s(bag), "-o", s(out), "--force", "--json"];
    args.extend_from_slice(extra);
    serde_json::from_str(&ok(&args)).unwrap()
}

fn metric(summary: &serde_json::Value, key: &str) -> f64 {
    summary["metrics"][key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key}: {summary}"))
}

#[test]
fn the_detector_and_sort_map_a_rendered_row_close_to_its_truth() {
    let run = rendered();
    let out = common::scratch("vision", "sort");
    // The default: no --detections-topic, so the shipped detector and SORT.
    let a = map_json(&run.join("bag"), &out.join("a"), &[]);
    assert!(
        a["boxes"].as_str().unwrap().contains("centre-net")
            && a["boxes"].as_str().unwrap().contains("tracker sort"),
        "{}",
        a["boxes"]
    );
    let detector = &a["stages"]["detector"]["counts"];
    let side_frames = a["stages"]["read"]["counts"]["side_frames"]
        .as_u64()
        .unwrap();
    assert_eq!(detector["detected_frames"].as_u64(), Some(side_frames));
    let tracker = &a["stages"]["tracker"]["counts"];
    assert!(tracker["tracks"].as_u64().unwrap() >= 10, "{tracker}");
    // Against the truth: labels by IoU ≥ 0.5 with the rendered truth boxes.
    let (eps1, recall, precision, duplicates) = (
        metric(&a, "eps1_cm"),
        metric(&a, "recall"),
        metric(&a, "precision"),
        metric(&a, "duplicates"),
    );
    assert!(eps1 < 1.0, "ε1 {eps1} cm");
    assert!(recall >= 0.9 && precision >= 0.9, "{}", a["metrics"]);
    assert!(duplicates <= 0.05, "{}", a["metrics"]);
    // Deterministic: the same bag, the same graph, byte for byte.
    map_json(&run.join("bag"), &out.join("b"), &[]);
    let read = |p: PathBuf| std::fs::read(p).unwrap();
    assert!(read(out.join("a/graph.json")) == read(out.join("b/graph.json")));
    // With the detector on every 2nd frame, half the frames are detected.
    let half = map_json(
        &run.join("bag"),
        &out.join("c"),
        &["--detection-stride", "2"],
    );
    let detected = half["stages"]["detector"]["counts"]["detected_frames"]
        .as_u64()
        .unwrap();
    assert_eq!(detected, side_frames.div_ceil(2));
    assert!(metric(&half, "eps1_cm") < 1.5, "{}", half["metrics"]);
}

#[test]
fn the_optical_flow_baseline_maps_the_same_row() {
    let run = rendered();
    let out = common::scratch("vision", "lk");
    let lk = map_json(&run.join("bag"), &out.join("lk"), &["--tracker", "lk"]);
    assert!(lk["boxes"].as_str().unwrap().contains("tracker lk"));
    assert!(
        lk["stages"]["tracker"]["counts"]["tracks"]
            .as_u64()
            .unwrap()
            >= 10
    );
    assert!(metric(&lk, "eps1_cm") < 2.0, "{}", lk["metrics"]);
    assert!(metric(&lk, "recall") >= 0.8, "{}", lk["metrics"]);
}

#[test]
fn a_model_or_runtime_that_cannot_be_used_is_named_before_any_frame_is_read() {
    let dir = common::scratch("vision", "errors");
    // The bag does not exist: an error about the model proves it came first.
    let no_bag = dir.join("no-such-bag");
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/models");
    for (model, expected) in [
        (
            dir.join("missing.onnx"),
            "cannot load the model: no such file",
        ),
        (models.join("wrong_input.onnx"), "not a supported detector"),
    ] {
        let e = err(&[
            "map",
            s(&no_bag),
            "-o",
            s(&dir.join("out")),
            "--detector",
            s(&model),
        ]);
        assert!(e.contains(s(&model)) && e.contains(expected), "{e}");
        assert!(!dir.join("out").exists(), "nothing written");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_rowslam"))
        .args(["map", s(&no_bag), "-o", s(&dir.join("out"))])
        .env("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so")
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("ORT_DYLIB_PATH=/nonexistent/libonnxruntime.so"),
        "{e}"
    );
    // The topic and the detector are one choice or the other.
    let e = err(&[
        "map",
        s(&no_bag),
        "-o",
        s(&dir.join("out")),
        "--detections-topic",
        "/side/detections",
        "--tracker",
        "lk",
    ]);
    assert!(e.contains("cannot be used with"), "{e}");
}
