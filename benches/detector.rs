//! The stalk detector's time per 640×480 side frame, pre- and post-processing
//! included (resize, normalisation, ONNX Runtime on 2 threads, decoding, NMS),
//! over every side frame of a rendered 10 m conventional row at 10 Hz (467
//! frames); the target is ≤ 16 ms (≥ 60 FPS). Beside it, when present, the
//! paper's kind of detector: a torchvision Faster R-CNN MobileNetV3-Large FPN
//! export (not shipped: `python scripts/make_test_models.py --paper-model`
//! writes it to `$CARGO_TARGET_DIR/bench-runs/`), timed on every 10th frame,
//! interleaved with ours so both see the same machine load.
//!
//! ```sh
//! cargo bench --bench detector
//! ROWSLAM_BENCH_MODEL=M.onnx ROWSLAM_BENCH_FASTER_RCNN=F.onnx cargo bench --bench detector
//! ```

#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use rowslam::bag::image::ColorFrame;
use rowslam::frontend::detector::{frames, Detector, DetectorOptions};

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target"))
}

/// The side frames of the bench row (rendered once into bench-runs/).
fn frames() -> Vec<ColorFrame> {
    let run = target_dir().join("bench-runs/conventional-5-10m-10hz");
    if !run.join("bag/metadata.yaml").exists() {
        eprintln!("rendering {} (once; about a minute)", run.display());
        let out = Command::new(env!("CARGO_BIN_EXE_rowslam"))
            .args([
                "simulate",
                "--preset",
                "conventional",
                "--seed",
                "5",
                "--length-m",
                "10",
            ])
            .args([
                "--render",
                "--fps",
                "10",
                "--force",
                "-o",
                run.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let side = rowslam::frontend::field_run::topics::CameraTopics::realsense("side");
    frames::color_frames(&run.join("bag"), &side)
        .unwrap()
        .filter_map(|f| f.frame.ok())
        .collect()
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let frames = frames();
    assert!(frames.len() >= 300, "{} frames", frames.len());
    let ours_path = std::env::var_os("ROWSLAM_BENCH_MODEL").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/models/stalk_detector.onnx"),
        PathBuf::from,
    );
    let theirs_path = std::env::var_os("ROWSLAM_BENCH_FASTER_RCNN").map_or_else(
        || target_dir().join("bench-runs/fasterrcnn_mobilenet_v3_large_fpn.onnx"),
        PathBuf::from,
    );
    let options = DetectorOptions {
        threads: 2,
        ..DetectorOptions::default()
    };
    let mut ours = Detector::load(&ours_path, options.clone()).unwrap();
    let mut theirs = theirs_path
        .exists()
        .then(|| Detector::load(&theirs_path, options).unwrap());
    // Warm-up: the first runs allocate and tune.
    for f in frames.iter().take(5) {
        ours.detect(f).unwrap();
    }
    if let Some(t) = theirs.as_mut() {
        t.detect(&frames[0]).unwrap();
    }
    let (mut t_ours, mut t_theirs) = (Vec::new(), Vec::new());
    for (i, f) in frames.iter().enumerate() {
        let t0 = Instant::now();
        ours.detect(f).unwrap();
        t_ours.push(t0.elapsed().as_secs_f64() * 1e3);
        if let Some(t) = theirs.as_mut().filter(|_| i % 10 == 0) {
            let t0 = Instant::now();
            t.detect(f).unwrap();
            t_theirs.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    // The pre-processing alone (resize and normalisation), for the breakdown.
    let format = rowslam::frontend::detector::InputFormat {
        width: 320,
        height: 240,
        scale: 1.0 / 255.0,
        mean: [0.485, 0.456, 0.406],
        std: [0.229, 0.224, 0.225],
    };
    let t_pre: Vec<f64> = frames
        .iter()
        .map(|f| {
            let t0 = Instant::now();
            std::hint::black_box(rowslam::frontend::detector::preprocess::input_tensor(
                f, &format,
            ));
            t0.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    println!("| detector | frames | median (ms) | p10 (ms) | p90 (ms) | FPS at the median |");
    println!("|---|---:|---:|---:|---:|---:|");
    let row = |name: &str, t: &[f64]| {
        println!(
            "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.0} |",
            t.len(),
            quantile(t, 0.5),
            quantile(t, 0.1),
            quantile(t, 0.9),
            1e3 / quantile(t, 0.5)
        );
    };
    row(&format!("rowslam ({})", ours.describe()), &t_ours);
    row("of which the resize and normalisation to 320×240", &t_pre);
    if theirs.is_some() {
        row("torchvision Faster R-CNN MobileNetV3-Large FPN", &t_theirs);
    } else {
        println!(
            "(no Faster R-CNN export at {}: `python scripts/make_test_models.py --paper-model`)",
            theirs_path.display()
        );
    }
}
