//! `rowslam map BAG -o OUT`: a recorded field run to its graph and map. Reads
//! the bag ([`crate::frontend::field_run`]; the side cameras' boxes from the
//! stalk detector and a tracker, or from a detections topic), builds
//! `OUT/graph.json`, solves it
//! into `OUT/<config>.result.json`, and, where the bag is a rendered run's
//! (`RUN/bag` beside `RUN/truth.json`), writes `OUT/truth.json` for `eval` and
//! prints the metrics.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use serde::Serialize;

use super::field::{config, ConfigArg};
use crate::eval::evaluate;
use crate::eval::mapped_truth::{mapped_truth, Labels};
use crate::frontend::builder::BuilderOptions;
use crate::frontend::detector::{default_model, Detector, DetectorOptions};
use crate::frontend::field_run::topics::Topics;
use crate::frontend::field_run::vision::{BoxSource, SideVision, VisionOptions};
use crate::frontend::field_run::{read_field_run, FieldRunOptions, StageReport};
use crate::frontend::tracking::sort::Overlap;
use crate::frontend::tracking::{OpticalFlowOptions, SortOptions, TrackerKind};
use crate::geo::GeoOrigin;
use crate::graph::io::{write_atomically, GraphSelection};
use crate::mapping::{build_graph, joint_solver_options, run};
use crate::sim::Truth;

#[derive(Args)]
pub struct MapArgs {
    /// A rosbag2 folder or an MCAP file.
    bag: PathBuf,
    /// The output folder: graph.json, <config>.result.json (and truth.json).
    #[arg(short, long)]
    output: PathBuf,
    /// Boxes and track IDs from this topic (vision_msgs/Detection2DArray, IDs
    /// in `id`) instead of the detector; with --two-sides the left camera's is
    /// `/side_left/detections`.
    #[arg(long, value_name = "TOPIC", conflicts_with_all = ["detector", "tracker", "detection_stride"])]
    detections_topic: Option<String>,
    /// The stalk detector (ONNX) on the side frames: the default, with the
    /// shipped model unless MODEL is given.
    #[arg(long, value_name = "MODEL.onnx", num_args = 0..=1)]
    detector: Option<Option<PathBuf>>,
    /// How the detector's boxes become tracks: SORT, or the paper's
    /// optical-flow baseline (pyramidal Lucas-Kanade).
    #[arg(long, value_enum, default_value = "sort")]
    tracker: TrackerArg,
    /// Run the detector on every n-th side frame (the tracks carried between).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    detection_stride: u32,
    /// The detector's score threshold.
    #[arg(long, default_value_t = DetectorOptions::default().score_threshold)]
    score_threshold: f64,
    /// SORT: detected frames a track survives without a box (the reference
    /// implementation's: 1).
    #[arg(long, default_value_t = SortOptions::side_camera().max_age)]
    sort_max_age: u32,
    /// SORT: hits in a row before a track counts; offline, its earlier boxes
    /// are kept once it does.
    #[arg(long, default_value_t = SortOptions::side_camera().min_hits)]
    sort_min_hits: u32,
    /// SORT: the least IoU of a box with its track's prediction (the
    /// reference's: 0.3).
    #[arg(long, default_value_t = SortOptions::side_camera().iou_threshold)]
    sort_iou: f64,
    /// SORT: the IoU of the boxes' column spans, or of the boxes (the
    /// reference's).
    #[arg(long, value_enum, default_value = "columns")]
    sort_overlap: OverlapArg,
    /// The optical-flow tracker re-initialises every track id every k frames.
    #[arg(long, default_value_t = OpticalFlowOptions::default().reinit_frames)]
    lk_reinit_frames: u64,
    #[arg(long, value_enum, default_value = "joint")]
    config: ConfigArg,
    /// Topic names (TOML, keys as in docs/cli.md); default DESIGN.md's.
    #[arg(long, value_name = "TOPICS.toml")]
    topics: Option<PathBuf>,
    /// Both rows: side cameras `side` and `side_left`.
    #[arg(long)]
    two_sides: bool,
    /// A keyframe after this much travel (m)...
    #[arg(long, default_value_t = 0.05)]
    keyframe_m: f64,
    /// ...or this much rotation (deg).
    #[arg(long, default_value_t = 2.0)]
    keyframe_deg: f64,
    /// The 1-σ of a box centre (px) in the detection factors.
    #[arg(long, default_value_t = FieldRunOptions::default().box_sigma_px)]
    box_sigma_px: f64,
    /// The local ENU origin LAT,LON,ALT (default the first GNSS fix).
    #[arg(long)]
    origin: Option<String>,
    /// Shorten the plane segments where the row bends (as `simulate
    /// --follow-bend`).
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set, num_args = 0..=1, default_missing_value = "true")]
    follow_bend: bool,
    /// The run's truth (default `truth.json` beside the bag folder, if any).
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Replace OUT's graph and result files.
    #[arg(long)]
    force: bool,
    /// One JSON object: stages with seconds and counts, files, metrics.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum TrackerArg {
    /// SORT (Bewley et al. 2016) with the image's motion compensated.
    Sort,
    /// Box centroids carried by pyramidal Lucas-Kanade, ids re-initialised
    /// every --lk-reinit-frames.
    Lk,
}

#[derive(Clone, Copy, ValueEnum)]
enum OverlapArg {
    Columns,
    Box,
}

#[derive(Serialize)]
struct Summary {
    bag: PathBuf,
    /// Where the boxes came from: `topic TOPIC`, or the model and tracker.
    boxes: String,
    stages: std::collections::BTreeMap<String, StageReport>,
    stops: Vec<String>,
    keyframes: usize,
    stalks: usize,
    /// The time the bag spans (s) and the wall time of the whole command (s).
    bag_duration_s: f64,
    wall_s: f64,
    /// The process's peak resident memory (MB; Linux, from /proc).
    #[serde(skip_serializing_if = "Option::is_none")]
    peak_rss_mb: Option<f64>,
    files: Vec<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    metrics: Option<crate::eval::Metrics>,
}

pub fn map_command(args: MapArgs) -> anyhow::Result<()> {
    let mut topics = match &args.topics {
        Some(path) => Topics::from_toml_file(path).map_err(anyhow::Error::msg)?,
        None if args.two_sides => Topics::two_sides(),
        None => Topics::default(),
    };
    if let Some(topic) = &args.detections_topic {
        topics.detections[0] = topic.clone();
    }
    let origin = args
        .origin
        .as_deref()
        .map(GeoOrigin::parse)
        .transpose()
        .map_err(anyhow::Error::msg)?;
    if !(args.keyframe_m > 0.0 && args.keyframe_deg > 0.0) {
        bail!("--keyframe-m and --keyframe-deg must be positive");
    }
    let out = &args.output;
    let config = config(args.config);
    let result_path = out.join(format!("{}.result.json", config.name()));
    for f in [out.join("graph.json"), result_path.clone()] {
        if f.exists() && !args.force {
            bail!("{}: exists; pass --force to replace it", f.display());
        }
    }
    let options = FieldRunOptions {
        topics,
        keyframes: crate::frontend::field_run::keyframes::KeyframeRule {
            distance_m: args.keyframe_m,
            rotation_rad: args.keyframe_deg.to_radians(),
        },
        origin,
        box_sigma_px: args.box_sigma_px,
        ..FieldRunOptions::default()
    };
    // The model first: a bad one, or no ONNX Runtime, is named before any
    // frame is read.
    let mut vision = match &args.detections_topic {
        Some(_) => None,
        None => {
            let model = args
                .detector
                .clone()
                .flatten()
                .unwrap_or_else(default_model);
            let detector = Detector::load(
                &model,
                DetectorOptions {
                    score_threshold: args.score_threshold,
                    ..DetectorOptions::default()
                },
            )?;
            Some(SideVision {
                detector,
                options: VisionOptions {
                    tracker: match args.tracker {
                        TrackerArg::Sort => TrackerKind::Sort,
                        TrackerArg::Lk => TrackerKind::OpticalFlow,
                    },
                    detection_stride: args.detection_stride as usize,
                    sort: SortOptions {
                        max_age: args.sort_max_age,
                        min_hits: args.sort_min_hits,
                        iou_threshold: args.sort_iou,
                        overlap: match args.sort_overlap {
                            OverlapArg::Columns => Overlap::Columns,
                            OverlapArg::Box => Overlap::Box,
                        },
                        ..SortOptions::side_camera()
                    },
                    optical_flow: OpticalFlowOptions {
                        reinit_frames: args.lk_reinit_frames.max(1),
                        ..OpticalFlowOptions::default()
                    },
                    ..VisionOptions::default()
                },
            })
        }
    };
    let boxes_from = match (&args.detections_topic, &vision) {
        (Some(topic), _) => format!("topic {topic}"),
        (None, Some(v)) => format!(
            "{}, tracker {}, detection stride {}",
            v.detector.describe(),
            match args.tracker {
                TrackerArg::Sort => "sort",
                TrackerArg::Lk => "lk",
            },
            args.detection_stride
        ),
        (None, None) => unreachable!("the detector is loaded when no topic is given"),
    };
    let show = !args.json && std::io::stderr().is_terminal();
    let started = Instant::now();
    let mut last_shown = 0.0;
    let mut progress = |done: usize, total: usize| {
        let elapsed = started.elapsed().as_secs_f64();
        if show && (elapsed - last_shown > 0.5 || done == total) && total > 0 {
            last_shown = elapsed;
            let eta = elapsed / done.max(1) as f64 * (total - done) as f64;
            eprint!("\rframes {done}/{total}, {elapsed:.0} s, ETA {eta:.0} s   ");
            if done == total {
                eprintln!();
            }
        }
    };
    let boxes = match vision.as_mut() {
        Some(v) => BoxSource::Vision(v),
        None => BoxSource::Topics,
    };
    let (m, mut report) = read_field_run(&args.bag, &options, boxes, &mut progress)?;

    let t = Instant::now();
    let builder = BuilderOptions {
        segments_follow_bend: args.follow_bend,
        ..BuilderOptions::default()
    };
    let (mut graph, build) = build_graph(&m, &builder).with_context(|| {
        format!(
            "{}: building the graph from {} keyframes, {} detections, {} ground planes, \
             {} matched frame pairs ({} matches)",
            args.bag.display(),
            m.keyframe_stamps.len(),
            m.detections.len(),
            m.ground_planes.len(),
            m.matches.len(),
            m.matches.iter().map(|f| f.pairs.len()).sum::<usize>()
        )
    })?;
    graph.origin = report.origin;
    report.stage(
        "build",
        t,
        &[("stalks", build.stalks), ("factors", graph.factors.len())],
    );

    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let graph_path = out.join("graph.json");
    write_atomically(&graph_path, &serde_json::to_vec(&graph)?)
        .with_context(|| format!("{}: cannot write", graph_path.display()))?;
    let t = Instant::now();
    let result = run(
        &graph,
        &graph_path.to_string_lossy(),
        config,
        &GraphSelection::default(),
        &joint_solver_options(),
        false,
    )
    .with_context(|| format!("{}: {} configuration", graph_path.display(), config.name()))?;
    result
        .write(&result_path)
        .with_context(|| format!("{}: cannot write", result_path.display()))?;
    report.stage(
        "solve",
        t,
        &[
            ("stalks", result.stalks.len()),
            ("rejected", result.rejected.len()),
        ],
    );
    let mut files = vec![graph_path.clone(), result_path.clone()];

    let truth_path = args.truth.clone().or_else(|| {
        let beside = bag_folder(&args.bag).parent()?.join("truth.json");
        beside.exists().then_some(beside)
    });
    let mut metrics = None;
    if let Some(path) = truth_path {
        let t = Instant::now();
        let run_truth = Truth::read(&path)?;
        let truth_topics: Vec<String> = options
            .topics
            .detections
            .iter()
            .map(|d| format!("/truth{d}"))
            .collect();
        let truth = mapped_truth(
            &run_truth,
            &m,
            report.origin.as_ref(),
            &args.bag,
            &truth_topics,
            if args.detections_topic.is_some() {
                Labels::Simulator
            } else {
                Labels::Overlap
            },
        )
        .with_context(|| format!("{}: the truth of the mapped run", path.display()))?;
        let truth_out = out.join("truth.json");
        write_atomically(&truth_out, &serde_json::to_vec(&truth)?)
            .with_context(|| format!("{}: cannot write", truth_out.display()))?;
        files.push(truth_out);
        metrics = Some(evaluate(&result, &graph, &truth)?);
        report.stage("evaluate", t, &[]);
    }
    let summary = Summary {
        bag: args.bag.clone(),
        boxes: boxes_from,
        stages: report.stages.clone(),
        stops: report.stops.clone(),
        keyframes: m.keyframe_stamps.len(),
        stalks: result.stalks.len(),
        bag_duration_s: report.bag_duration_s,
        wall_s: started.elapsed().as_secs_f64(),
        peak_rss_mb: peak_rss_mb(),
        files,
        metrics,
    };
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print_summary(&summary);
    }
    Ok(())
}

/// VmHWM of /proc/self/status (Linux), in MB.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The bag's folder (a rosbag2 folder, or the folder of an MCAP file).
fn bag_folder(bag: &Path) -> PathBuf {
    if bag.is_dir() {
        bag.to_path_buf()
    } else {
        bag.parent().unwrap_or(Path::new(".")).to_path_buf()
    }
}

fn print_summary(s: &Summary) {
    println!(
        "{}: {} keyframes, {} stalks mapped; {:.1} s of bag in {:.1} s ({:.1}× real time){}",
        s.bag.display(),
        s.keyframes,
        s.stalks,
        s.bag_duration_s,
        s.wall_s,
        s.bag_duration_s / s.wall_s.max(1e-9),
        s.peak_rss_mb
            .map_or(String::new(), |m| format!(", peak memory {m:.0} MB"))
    );
    println!("boxes: {}", s.boxes);
    println!("| stage | seconds | counts |");
    println!("|---|---:|---|");
    let order = [
        "read",
        "detector",
        "tracker",
        "keyframes",
        "gravity",
        "frames",
        "matches",
        "world",
        "build",
        "solve",
        "evaluate",
    ];
    for name in order {
        if let Some(st) = s.stages.get(name) {
            let counts: Vec<String> = st.counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
            println!("| {name} | {:.2} | {} |", st.seconds, counts.join(", "));
        }
    }
    for stop in &s.stops {
        println!("stopped early: {stop}");
    }
    if let Some(m) = &s.metrics {
        println!(
            "ε1 {:.2} cm, ε2 {:.1} px, abs RMSE {:.1} cm, recall {:.3}, precision {:.3}, ATE {:.3} m",
            m.eps1_cm, m.eps2_px, m.abs_rmse_cm, m.recall, m.precision, m.ate_m
        );
    }
    for f in &s.files {
        println!("wrote {}", f.display());
    }
}
