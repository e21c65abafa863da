//! `rowslam detect RUN|BAG` (the stalk detector on a bag's side frames, COCO
//! results out) and `rowslam eval-detections GT.json DETECTIONS.json` (COCO AP).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;

use crate::eval::coco::{self, CocoDetection};
use crate::frontend::detector::{default_model, frames, Detector, DetectorOptions};
use crate::frontend::field_run::topics::CameraTopics;

#[derive(Args)]
pub struct DetectArgs {
    /// A run folder (its `bag/`) or a bag (rosbag2 folder, metadata.yaml or .mcap).
    input: PathBuf,
    /// The ONNX model: rowslam's centre-net or a torchvision Faster R-CNN export.
    /// [default: datasets/models/stalk_detector.onnx, the shipped model]
    #[arg(long)]
    model: Option<PathBuf>,
    /// The camera whose colour frames are read (`/NAME/color/image_raw`).
    #[arg(long, default_value = "side")]
    camera: String,
    /// Boxes scoring at or under this are dropped (COCO scoring wants a low one).
    #[arg(long, default_value_t = 0.05)]
    score_threshold: f64,
    /// The stalk class of a multi-class model.
    #[arg(long, default_value_t = 1)]
    class_id: i64,
    /// ONNX Runtime threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Write the detections here as a COCO results list (image ids as
    /// `simulate --export-coco` numbers the same frames).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct EvalDetectionsArgs {
    /// COCO annotations (`simulate --export-coco DIR` writes DIR/annotations.json).
    truth: PathBuf,
    /// COCO results list (`rowslam detect -o`).
    detections: PathBuf,
    /// One JSON object: ap, ap50, ap75, ar100 (fractions) and the counts.
    #[arg(long)]
    json: bool,
}

/// The bag of a run folder, or the path itself.
fn bag_of(input: &Path) -> PathBuf {
    let bag = input.join("bag");
    if input.is_dir() && bag.exists() {
        bag
    } else {
        input.to_path_buf()
    }
}

pub fn detect_command(args: DetectArgs) -> anyhow::Result<()> {
    let options = DetectorOptions {
        score_threshold: args.score_threshold,
        class_id: args.class_id,
        threads: args.threads,
        ..DetectorOptions::default()
    };
    // The model first: a bad one is named before any frame is read.
    let model = args.model.clone().unwrap_or_else(default_model);
    let mut detector = Detector::load(&model, options)?;
    let bag = bag_of(&args.input);
    let camera = CameraTopics::realsense(&args.camera);
    let report = frames::detect_frames(&bag, &camera, &mut detector)?;
    let results: Vec<CocoDetection> = report
        .frames
        .iter()
        .enumerate()
        .flat_map(|(i, f)| {
            f.detections.iter().flatten().map(move |d| CocoDetection {
                image_id: i as u64 + 1,
                category_id: 1,
                bbox: [
                    d.bbox[0],
                    d.bbox[1],
                    d.bbox[2] - d.bbox[0],
                    d.bbox[3] - d.bbox[1],
                ],
                score: d.score,
            })
        })
        .collect();
    if let Some(out) = &args.output {
        let text = serde_json::to_vec(&results)?;
        crate::graph::io::write_atomically(out, &text)
            .with_context(|| format!("cannot write {}", out.display()))?;
    }
    let n = report.frames.len();
    let ms = 1e3 * report.detect_s / n.max(1) as f64;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "bag": bag,
                "model": model,
                "detector": detector.describe(),
                "frames": n,
                "undecodable": report.undecodable,
                "detections": results.len(),
                "detect_ms_per_frame": ms,
                "decode_s": report.decode_s,
            })
        );
    } else {
        println!(
            "{}: {n} frames of /{}, {} detections ({}), {ms:.1} ms per frame in the detector{}",
            bag.display(),
            args.camera,
            results.len(),
            detector.describe(),
            if report.undecodable > 0 {
                format!(", {} frames undecodable", report.undecodable)
            } else {
                String::new()
            }
        );
    }
    Ok(())
}

pub fn eval_detections_command(args: EvalDetectionsArgs) -> anyhow::Result<()> {
    let s = coco::evaluate_files(&args.truth, &args.detections)?;
    if args.json {
        println!("{}", serde_json::to_string(&s)?);
    } else {
        println!("| images | truth boxes | crowd | detections | AP | AP50 | AP75 | AR100 |");
        println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
        println!(
            "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
            s.images, s.truth_boxes, s.crowd_boxes, s.detections, s.ap, s.ap50, s.ap75, s.ar100
        );
    }
    Ok(())
}
