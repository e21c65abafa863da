//! The stalk detector as a user runs it: the shipped model on a freshly rendered
//! row (a seed it was never trained on) scored against the row's truth boxes,
//! COCO scores equal to pycocotools', the same output as Python onnxruntime
//! with numpy post-processing for both model signatures, deterministic, and a
//! named error for every model or runtime that cannot be used.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use common::{err, ok, s};
use rowslam::bag::image::ColorFrame;
use rowslam::frontend::detector::{frames, Detector, DetectorError, DetectorOptions};

fn python() -> PathBuf {
    common::tools_python().expect("the test venv (scripts/setup_python.sh) is needed")
}

fn model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/models/stalk_detector.onnx")
}

fn test_model(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/models")
        .join(name)
}

/// A 3 m conventional row at 10 Hz, seed 77, with its COCO export (once).
fn rendered() -> &'static (PathBuf, PathBuf) {
    static RUN: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = common::scratch("detector", "row");
        let (run, coco) = (dir.join("run"), dir.join("coco"));
        ok(&[
            "simulate",
            "--preset",
            "conventional",
            "--seed",
            "77",
            "--length-m",
            "3",
            "--set",
            "run.headland_m=0.5",
            "--render",
            "--fps",
            "10",
            "--export-coco",
            s(&coco),
            "--force",
            "-o",
            s(&run),
        ]);
        (run, coco)
    })
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{e}: {text}"))
}

/// The JSON a script of `scripts/` prints, run by the test venv's Python.
fn script_json(script: &str, args: &[&str]) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts")
        .join(script);
    let out = Command::new(python())
        .arg(&script)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}: {}",
        script.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    json(&String::from_utf8_lossy(&out.stdout))
}

/// pycocotools' scores of `detections` against `truth`.
fn pycocotools(truth: &Path, detections: &Path) -> serde_json::Value {
    script_json("coco_eval.py", &[s(truth), s(detections)])
}

fn assert_same_scores(ours: &serde_json::Value, theirs: &serde_json::Value, what: &str) {
    for key in ["ap", "ap50", "ap75", "ar100"] {
        let (a, b) = (ours[key].as_f64().unwrap(), theirs[key].as_f64().unwrap());
        assert!(
            (a - b).abs() <= 1e-4,
            "{what}: {key} {a} (rowslam) vs {b} (pycocotools)"
        );
    }
}

#[test]
fn the_shipped_model_finds_the_stalks_of_an_unseen_row_and_scores_as_pycocotools_does() {
    let (run, coco) = rendered();
    let dir = common::scratch("detector", "scores");
    let detections = dir.join("detections.json");
    ok(&[
        "detect",
        s(run),
        "--model",
        s(&model()),
        "-o",
        s(&detections),
    ]);
    let truth = coco.join("annotations.json");
    let ours = json(&ok(&[
        "eval-detections",
        s(&truth),
        s(&detections),
        "--json",
    ]));
    let theirs = pycocotools(&truth, &detections);
    assert_same_scores(&ours, &theirs, "the model's detections");
    assert!(ours["truth_boxes"].as_u64().unwrap() > 200, "{ours}");
    // The truth is the renderer's id buffer; a model that stopped finding
    // stalks, or a decoder off by a cell, fails here.
    assert!(ours["ap50"].as_f64().unwrap() >= 0.95, "{ours}");
    assert!(ours["ap"].as_f64().unwrap() >= 0.75, "{ours}");

    // The same frames again: the same boxes, byte for byte.
    let again = dir.join("again.json");
    ok(&["detect", s(run), "--model", s(&model()), "-o", s(&again)]);
    assert_eq!(
        std::fs::read(&detections).unwrap(),
        std::fs::read(&again).unwrap()
    );
}

#[test]
fn coco_scores_equal_pycocotools_on_perturbed_truth_boxes() {
    // Every case COCOeval distinguishes: boxes shifted by up to a third of
    // their width (IoU across all thresholds), misses, duplicates, false
    // positives, detections on crowd boxes, ties in score, images with none.
    let (_, coco) = rendered();
    let truth = coco.join("annotations.json");
    let gt = json(&std::fs::read_to_string(&truth).unwrap());
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut dets = Vec::new();
    let crowd = gt["annotations"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["iscrowd"] == 1)
        .count();
    assert!(crowd > 0, "the export marks slivers as crowd");
    for a in gt["annotations"].as_array().unwrap() {
        let b: Vec<f64> = a["bbox"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let image = a["image_id"].as_u64().unwrap();
        if uniform() < 0.15 {
            continue; // missed
        }
        let copies = if uniform() < 0.1 { 2 } else { 1 };
        for _ in 0..copies {
            let shift = (uniform() - 0.5) * 0.7 * b[2];
            let grow = 1.0 + (uniform() - 0.5) * 0.4;
            let score = (uniform() * 20.0).round() / 20.0; // ties
            dets.push(serde_json::json!({
                "image_id": image, "category_id": 1, "score": score,
                "bbox": [b[0] + shift, b[1], b[2] * grow, b[3]],
            }));
        }
        if uniform() < 0.1 {
            dets.push(serde_json::json!({
                "image_id": image, "category_id": 1, "score": uniform(),
                "bbox": [uniform() * 600.0, uniform() * 300.0, 20.0 + 40.0 * uniform(), 100.0],
            }));
        }
    }
    let dir = common::scratch("detector", "perturbed");
    let path = dir.join("detections.json");
    std::fs::write(&path, serde_json::to_vec(&dets).unwrap()).unwrap();
    let ours = json(&ok(&["eval-detections", s(&truth), s(&path), "--json"]));
    let theirs = pycocotools(&truth, &path);
    assert_same_scores(&ours, &theirs, "perturbed truth");
    let ap = ours["ap"].as_f64().unwrap();
    assert!(
        ap > 0.1 && ap < 0.9,
        "a test set between the extremes: AP {ap}"
    );
}

/// The rendered row's side frames (640×480, twice the model's input).
fn side_frames() -> Vec<ColorFrame> {
    let (run, _) = rendered();
    let side = rowslam::frontend::field_run::topics::CameraTopics::realsense("side");
    frames::color_frames(&run.join("bag"), &side)
        .unwrap()
        .map(|f| f.frame.unwrap())
        .collect()
}

fn first_side_frame() -> ColorFrame {
    side_frames().swap_remove(0)
}

/// A frame with stalks in view: the one of the row's middle.
fn middle_side_frame() -> ColorFrame {
    let mut frames = side_frames();
    let middle = frames.len() / 2;
    frames.swap_remove(middle)
}

/// Rust and Python onnxruntime + numpy agree on one frame's boxes.
fn compare_with_python(model: &Path, frame: &ColorFrame, threshold: f64) -> usize {
    let options = DetectorOptions {
        score_threshold: threshold,
        ..DetectorOptions::default()
    };
    let mut detector = Detector::load(model, options).unwrap();
    let ours = detector.detect(frame).unwrap();
    let dir = common::scratch("detector", "python");
    let raw = dir.join(format!(
        "{}.rgb",
        model.file_stem().unwrap().to_string_lossy()
    ));
    std::fs::write(&raw, &frame.rgb).unwrap();
    let theirs = script_json(
        "onnx_reference.py",
        &[
            s(model),
            s(&raw),
            &frame.width.to_string(),
            &frame.height.to_string(),
            &threshold.to_string(),
        ],
    );
    let theirs = theirs.as_array().unwrap();
    assert_eq!(ours.len(), theirs.len(), "{ours:?}\nvs {theirs:?}");
    for (a, b) in ours.iter().zip(theirs) {
        let score = b["score"].as_f64().unwrap();
        assert!((a.score - score).abs() < 1e-4, "{a:?} vs {b}");
        for k in 0..4 {
            let v = b["bbox"][k].as_f64().unwrap();
            assert!((a.bbox[k] - v).abs() < 0.05, "{a:?} vs {b}");
        }
    }
    ours.len()
}

#[test]
fn the_centre_net_model_gives_python_onnxruntimes_boxes() {
    let n = compare_with_python(&model(), &middle_side_frame(), 0.05);
    assert!(n > 0, "the middle of the row has stalks in view");
}

#[test]
fn a_torchvision_faster_rcnn_export_loads_and_gives_python_onnxruntimes_boxes() {
    // tests/data/models/faster_rcnn_tiny.onnx: random weights, 2 classes
    // (scripts/make_test_models.py); the signature is what matters.
    let model = test_model("faster_rcnn_tiny.onnx");
    let n = compare_with_python(&model, &first_side_frame(), 0.0);
    assert!(n > 0);
    let (run, _) = rendered();
    let out = ok(&[
        "detect",
        s(run),
        "--model",
        s(&model),
        "--class-id",
        "1",
        "--json",
    ]);
    let summary = json(&out);
    assert!(
        summary["detector"]
            .as_str()
            .unwrap()
            .contains("Faster R-CNN"),
        "{summary}"
    );
    // A class the model does not have finds nothing.
    let none = json(&ok(&[
        "detect",
        s(run),
        "--model",
        s(&model),
        "--class-id",
        "7",
        "--json",
    ]));
    assert_eq!(none["detections"], 0);
}

#[test]
fn models_and_runtimes_that_cannot_be_used_are_named_errors_before_any_frame() {
    let dir = common::scratch("detector", "errors");
    let (run, _) = rendered();
    let corrupt = dir.join("corrupt.onnx");
    let mut bytes = std::fs::read(model()).unwrap();
    bytes.truncate(bytes.len() / 3);
    std::fs::write(&corrupt, &bytes).unwrap();
    let cases: Vec<(PathBuf, &str)> = vec![
        (
            dir.join("missing.onnx"),
            "cannot load the model: no such file",
        ),
        (corrupt.clone(), "cannot load the model"),
        (
            test_model("wrong_input.onnx"),
            "not a supported detector: the input must be float32",
        ),
        (
            test_model("centernet_no_metadata.onnx"),
            "needs metadata rowslam.format",
        ),
    ];
    for (path, expected) in cases {
        let e = err(&["detect", s(run), "--model", s(&path)]);
        assert!(
            e.contains(s(&path)) && e.contains(expected),
            "{}: {e}",
            path.display()
        );
    }
    // No runtime library: named with the path tried.
    let out = Command::new(env!("CARGO_BIN_EXE_rowslam"))
        .args(["detect", s(run), "--model", s(&model())])
        .env("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so")
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && e.contains("ONNX Runtime: ORT_DYLIB_PATH=/nonexistent/libonnxruntime.so"),
        "{e}"
    );
    // A bag without the camera: named, after the model loaded.
    let e = err(&["detect", s(run), "--model", s(&model()), "--camera", "nope"]);
    assert!(e.contains("no frames on /nope/color/image_raw"), "{e}");
}

#[test]
fn a_frame_whose_bytes_do_not_match_its_size_is_a_named_error() {
    let mut detector = Detector::load(&model(), DetectorOptions::default()).unwrap();
    let frame = ColorFrame {
        width: 640,
        height: 480,
        rgb: vec![0; 100],
    };
    match detector.detect(&frame) {
        Err(e @ DetectorError::Frame { .. }) => assert!(e.to_string().contains("640×480")),
        other => panic!("{other:?}"),
    }
    // Any size that is a frame at all runs (resized to the input).
    let odd = ColorFrame {
        width: 424,
        height: 240,
        rgb: vec![90; 424 * 240 * 3],
    };
    assert!(detector.detect(&odd).unwrap().is_empty());
}

#[test]
fn sort_on_the_models_boxes_follows_each_true_stalk_with_one_track() {
    // The detector's boxes of the unseen row, tracked by SORT with the image's
    // motion compensated; each box labelled with the truth box it overlaps
    // (IoU ≥ 0.5) from the COCO export.
    use rowslam::frontend::tracking::{Sort, SortOptions};
    use std::collections::BTreeMap;
    let (run, coco) = rendered();
    let dir = common::scratch("detector", "sort");
    let detections = dir.join("detections.json");
    ok(&[
        "detect",
        s(run),
        "--score-threshold",
        "0.3",
        "-o",
        s(&detections),
    ]);
    let dets = json(&std::fs::read_to_string(&detections).unwrap());
    let gt = json(&std::fs::read_to_string(coco.join("annotations.json")).unwrap());
    let xyxy = |v: &serde_json::Value| {
        let b: Vec<f64> = v
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        [b[0], b[1], b[0] + b[2], b[1] + b[3]]
    };
    let mut by_image: BTreeMap<u64, Vec<[f64; 4]>> = BTreeMap::new();
    for d in dets.as_array().unwrap() {
        by_image
            .entry(d["image_id"].as_u64().unwrap())
            .or_default()
            .push(xyxy(&d["bbox"]));
    }
    let mut truth: BTreeMap<u64, Vec<([f64; 4], u64)>> = BTreeMap::new();
    for a in gt["annotations"].as_array().unwrap() {
        truth
            .entry(a["image_id"].as_u64().unwrap())
            .or_default()
            .push((xyxy(&a["bbox"]), a["stalk_id"].as_u64().unwrap()));
    }
    let images = gt["images"].as_array().unwrap().len() as u64;
    let mut sort = Sort::new(SortOptions::default());
    // track → (true stalk → boxes)
    let mut tracks: BTreeMap<u64, BTreeMap<u64, usize>> = BTreeMap::new();
    for image in 1..=images {
        let boxes = by_image.get(&image).cloned().unwrap_or_default();
        for (b, id) in boxes.iter().zip(sort.update(&boxes)) {
            let label = truth.get(&image).and_then(|t| {
                t.iter()
                    .find(|(g, _)| rowslam::frontend::detector::boxes::iou(b, g) >= 0.5)
                    .map(|(_, s)| *s)
            });
            if let (Some(id), Some(stalk)) = (id, label) {
                *tracks.entry(id).or_default().entry(stalk).or_default() += 1;
            }
        }
    }
    let total: usize = tracks.values().flat_map(|t| t.values()).sum();
    let majority: usize = tracks
        .values()
        .map(|t| t.values().max().copied().unwrap_or(0))
        .sum();
    let mut tracks_per_stalk: BTreeMap<u64, usize> = BTreeMap::new();
    for t in tracks.values() {
        let (stalk, _) = t.iter().max_by_key(|(_, n)| **n).unwrap();
        *tracks_per_stalk.entry(*stalk).or_default() += 1;
    }
    let purity = majority as f64 / total as f64;
    let per_stalk = tracks.len() as f64 / tracks_per_stalk.len() as f64;
    eprintln!(
        "SORT: {total} boxes, {} tracks, {} stalks, purity {purity:.4}",
        tracks.len(),
        tracks_per_stalk.len()
    );
    assert!(total > 150, "{total} tracked boxes");
    assert!(
        purity >= 0.98,
        "a track's boxes are one stalk's: purity {purity}"
    );
    assert!(
        per_stalk <= 1.5,
        "tracks per stalk {per_stalk}: {tracks_per_stalk:?}"
    );
}
