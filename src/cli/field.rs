//! The corn-row commands `simulate`, `eval` and `ablate` (`optimize` has its own module).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};

use crate::eval::ablation::ablation_rows;
use crate::eval::table::{csv, markdown, Row};
use crate::eval::tum::{self, TumTrajectory};
use crate::eval::{evaluate, Metrics, StalkError};
use crate::frontend::builder::{BuilderOptions, SfmEstimator};
use crate::frontend::convex_distance::{ConvexOptions, DataTerm};
use crate::frontend::cut_boxes::CutBoxes;
use crate::graph::io::{GraphFile, GraphSelection};
use crate::graph::{FactorKind, RobustKernel};
use crate::mapping::{parse_kinds, Config, MapResult};
use crate::run_folder::RunFolder;
use crate::sim::recording::{self, RecordOptions};
use crate::sim::{Scenario, Truth};

#[derive(Args)]
pub struct SimulateArgs {
    /// A built-in scenario: conventional, organic, windy, consistent.
    #[arg(long, conflicts_with = "scenario")]
    preset: Option<String>,
    /// A scenario file (TOML; see `datasets/scenarios/`).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Override a parameter: `detector.miss_rate=0.2` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Row length (m); overrides the scenario's run.length_m.
    #[arg(long)]
    length_m: Option<f64>,
    /// Shift the whole field by X,Y,Z metres (world frame).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    offset: Option<String>,
    /// Plane segment length for the graph (m); `inf` for one plane per side.
    /// The longest one where segments follow the row's bend.
    #[arg(long, default_value_t = 5.0)]
    segment_m: f64,
    /// Shorten the segments where the row bends, so each flat plane stays
    /// within 4 mm of it; `false` keeps every segment at --segment-m.
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set, num_args = 0..=1, default_missing_value = "true")]
    follow_bend: bool,
    /// Make each camera's mounting a variable (`e<camera>`) held by a prior.
    #[arg(long)]
    refine_extrinsics: bool,
    /// The plane-distance estimator: the paper's RANSAC per frame pair, or the
    /// convex fit of all pairs of a side (L1 or Huber data term, TV between segments).
    #[arg(long, value_enum, default_value = "ransac")]
    sfm_estimator: SfmArg,
    /// The convex estimator's total-variation weight (px per metre of step).
    #[arg(long, default_value_t = 50.0)]
    sfm_tv_weight: f64,
    /// The odometry's scale error is a variable `k0` with a zero-mean prior of
    /// this 1-σ (0.03 = 3 %); 0 keeps the scale fixed.
    #[arg(long, value_name = "SIGMA", default_value_t = crate::frontend::builder::DEFAULT_ODOMETRY_SCALE_SIGMA)]
    odometry_scale: f64,
    /// Start the joint solve from the pose-graph solution of the odometry, the
    /// prior and GNSS (stalks and planes placed from it); `false` starts from
    /// the raw odometry chain, which the paper's estimate always uses.
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set, num_args = 0..=1, default_missing_value = "true")]
    pose_graph_start: bool,
    /// Give every keyframe a `gravity` factor: the body's up direction read from
    /// the IMU's accelerometer (roll and pitch); `false` leaves them out.
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set, num_args = 0..=1, default_missing_value = "true")]
    gravity: bool,
    /// Move each SfM distance from the stems' facing surface (where the features
    /// are) back to their axes, by π/4 of the stems' radius read from the boxes'
    /// widths; `false` keeps the features' distance, as the paper does.
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set, num_args = 0..=1, default_missing_value = "true")]
    stem_offset: bool,
    /// What a box cut by the left or right image border measures: the uncut
    /// edge less half its track's median width (the default), or its centre.
    #[arg(long, value_enum, default_value = "uncut-edge")]
    cut_boxes: CutBoxesArg,
    /// Every camera's intrinsics: d435 (640×480, the default), d435-424x240,
    /// or terrasentia (the real rover's rectified 832×468 camera).
    #[arg(long, value_name = "MODEL")]
    camera_model: Option<String>,
    /// Render the three cameras and write `RUN/bag/`, a ROS 2 bag (rosbag2
    /// folder, MCAP) with images, depth, IMU, odometry, GNSS and detections.
    #[arg(long)]
    render: bool,
    /// Camera frame rate of the rendered bag (Hz).
    #[arg(long, default_value_t = 30.0, requires = "render")]
    fps: f64,
    /// Raw sensor_msgs/Image frames instead of JPEG / PNG CompressedImage.
    #[arg(long, requires = "render")]
    raw_images: bool,
    /// JPEG quality of the compressed colour frames (1-100).
    #[arg(long, default_value_t = 90, requires = "render")]
    jpeg_quality: u8,
    /// Also write the side-camera frames with COCO stalk boxes to DIR.
    #[arg(long, value_name = "DIR", requires = "render")]
    export_coco: Option<PathBuf>,
    /// Replace RUN if it exists.
    #[arg(long)]
    force: bool,
    /// The run folder to write.
    #[arg(short, long)]
    output: PathBuf,
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum SfmArg {
    Ransac,
    /// Convex, L1 data term.
    L1,
    /// Convex, Huber data term (k = 2 px).
    Huber,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum CutBoxesArg {
    UncutEdge,
    Centre,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ConfigArg {
    Paper,
    Joint,
}

#[derive(Args, Clone)]
pub struct SelectionArgs {
    /// Leave out a factor kind (repeatable): odometry, ground_plane, corn_line,
    /// stalk_detection, stalk_on_plane, stalk_on_ground, plane_perpendicular,
    /// plane_parallel, plane_smoothness, sfm_distance, pose_prior, gnss, gravity.
    #[arg(long = "disable", value_name = "KIND")]
    disable: Vec<String>,
    /// Robust kernel per kind: `stalk_detection=cauchy:2`, `sfm_distance=none`.
    #[arg(long = "kernel", value_name = "KIND=SPEC")]
    kernels: Vec<String>,
}

impl SelectionArgs {
    pub(super) fn selection(&self) -> anyhow::Result<GraphSelection> {
        let disabled = parse_kinds(&self.disable).map_err(anyhow::Error::msg)?;
        let mut kernels = Vec::new();
        for spec in &self.kernels {
            let (kind, k) = spec
                .split_once('=')
                .with_context(|| format!("--kernel '{spec}': expected KIND=SPEC"))?;
            let kind = FactorKind::from_name(kind)
                .with_context(|| format!("--kernel '{spec}': unknown factor kind '{kind}'"))?;
            let kernel = if k == "none" {
                None
            } else {
                Some(
                    RobustKernel::parse(k)
                        .map_err(|e| anyhow::anyhow!("--kernel '{spec}': {e}"))?,
                )
            };
            kernels.push((kind, kernel));
        }
        Ok(GraphSelection { disabled, kernels })
    }
}

#[derive(Args)]
pub struct EvalArgs {
    /// Result files written by `optimize` (one table row each).
    #[arg(required_unless_present = "tum")]
    results: Vec<PathBuf>,
    /// Instead: the ATE of this TUM trajectory against `--ref` (as `evo_ape tum
    /// REF EST --align`).
    #[arg(
        long,
        value_name = "EST",
        requires = "reference",
        conflicts_with = "results"
    )]
    tum: Option<PathBuf>,
    /// The reference TUM trajectory for `--tum`.
    #[arg(long = "ref", value_name = "REF")]
    reference: Option<PathBuf>,
    /// The truth (default: truth.json beside the graph).
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Write every matched stalk's error, 1-σ and NEES as CSV here (`-`: stdout).
    #[arg(long, value_name = "CSV")]
    stalks: Option<PathBuf>,
    /// Draw the stalk error along the row (one series per result) as PNG.
    #[arg(long, value_name = "PNG")]
    plot: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct AblateArgs {
    graph: PathBuf,
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Kernel overrides applied to every joint row.
    #[arg(long = "kernel", value_name = "KIND=SPEC")]
    kernels: Vec<String>,
    /// Also write the table as CSV here.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Also draw the table as bar charts (ε1, absolute RMSE, ε2) in this PNG.
    #[arg(long, value_name = "PNG")]
    plot: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

fn parse_offset(text: &str) -> anyhow::Result<[f64; 3]> {
    let parts: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--offset '{text}': expected X,Y,Z in metres"))?;
    match parts[..] {
        [x, y, z] if parts.iter().all(|v| v.is_finite()) => Ok([x, y, z]),
        _ => bail!("--offset '{text}': expected three finite numbers X,Y,Z"),
    }
}

pub fn simulate_command(args: SimulateArgs) -> anyhow::Result<()> {
    let mut scenario = match (&args.preset, &args.scenario) {
        (_, Some(path)) => Scenario::from_toml_file(path)?,
        (Some(name), None) => Scenario::preset(name)?,
        (None, None) => Scenario::preset("conventional")?,
    };
    for s in &args.sets {
        scenario.set(s)?;
    }
    if let Some(l) = args.length_m {
        scenario.set(&format!("run.length_m={l:?}"))?;
    }
    if let Some(model) = &args.camera_model {
        let k = crate::graph::camera::Intrinsics::named(model).with_context(|| {
            format!("--camera-model '{model}': expected d435, d435-424x240 or terrasentia")
        })?;
        let c = &mut scenario.cameras;
        (c.front_intrinsics, c.side_intrinsics, c.back_intrinsics) = (k, k, k);
    }
    if let Some(o) = &args.offset {
        let [x, y, z] = parse_offset(o)?;
        scenario.set(&format!("run.offset=[{x:?}, {y:?}, {z:?}]"))?;
    }
    if !(args.odometry_scale.is_finite() && args.odometry_scale >= 0.0) {
        bail!(
            "--odometry-scale must be a 1-σ ≥ 0 (0 keeps the scale fixed), not {}",
            args.odometry_scale
        );
    }
    let convex = |data| {
        SfmEstimator::Convex(ConvexOptions {
            data,
            tv_weight: args.sfm_tv_weight,
        })
    };
    let options = BuilderOptions {
        segment_m: args.segment_m,
        segments_follow_bend: args.follow_bend,
        refine_extrinsics: args.refine_extrinsics,
        odometry_scale_sigma: (args.odometry_scale > 0.0).then_some(args.odometry_scale),
        pose_graph_start: args.pose_graph_start,
        gravity: args.gravity,
        stem_surface_offset: args.stem_offset,
        cut_boxes: match args.cut_boxes {
            CutBoxesArg::UncutEdge => CutBoxes::UncutEdge,
            CutBoxesArg::Centre => CutBoxes::Centre,
        },
        sfm_estimator: match args.sfm_estimator {
            SfmArg::Ransac => SfmEstimator::Ransac,
            SfmArg::L1 => convex(DataTerm::L1),
            SfmArg::Huber => convex(DataTerm::Huber(2.0)),
        },
        ..Default::default()
    };
    let mut folder = RunFolder::simulate(&scenario, args.seed, &options)?;
    let mut recorded = None;
    if args.render {
        let record = RecordOptions {
            fps: args.fps,
            compressed: !args.raw_images,
            jpeg_quality: args.jpeg_quality,
            coco: args.export_coco.clone(),
            ..Default::default()
        };
        let times = recording::frame_times(&folder.run, args.fps);
        folder.set_frames(
            recording::true_frames(&folder.run, args.seed, args.fps)?,
            recording::frame_detections(&folder.run, args.seed, &times)?,
        )?;
        let started = std::time::Instant::now();
        folder.write_with(&args.output, args.force, |staging| {
            let mut progress = |done: usize, total: usize| {
                eprint!("\rrendering: {done}/{total} frames");
                if done == total {
                    eprintln!();
                }
            };
            let summary = recording::record(
                &folder.run,
                args.seed,
                &staging.join("bag"),
                &record,
                &mut progress,
            )?;
            recorded = Some((summary, started.elapsed().as_secs_f64()));
            Ok(())
        })?;
    } else {
        folder.write(&args.output, args.force)?;
    }
    let (run, report) = (&folder.run, &folder.report);
    if args.json {
        let bag = recorded.as_ref().map(
            |(summary, seconds)| serde_json::json!({ "summary": summary, "seconds": seconds }),
        );
        println!(
            "{}",
            serde_json::json!({ "run": args.output, "seed": args.seed, "build": report, "bag": bag })
        );
    } else {
        println!(
            "{}: {} keyframes, {} stalks ({} true), {} detections, {} SfM distances ({} pairs below the translation threshold, {} without consensus), {} short tracks left out",
            args.output.display(), report.keyframes, report.stalks, run.truth.stalks.len(), report.detections,
            report.sfm_estimates, report.sfm_small_translation, report.sfm_no_consensus, report.short_tracks_dropped
        );
        if let Some((summary, seconds)) = &recorded {
            println!(
                "{}: {} frames × {} cameras, {} messages, {:.1} MB in {seconds:.1} s",
                args.output.join("bag").display(),
                summary.frames,
                summary.camera_frames / summary.frames.max(1),
                summary.messages,
                summary.bag_bytes as f64 / 1e6
            );
        }
    }
    Ok(())
}

pub(super) fn config(c: ConfigArg) -> Config {
    match c {
        ConfigArg::Paper => Config::Paper,
        ConfigArg::Joint => Config::Joint,
    }
}

pub(super) fn read_graph(path: &Path) -> anyhow::Result<GraphFile> {
    Ok(GraphFile::read(path)?)
}

fn truth_beside(graph: &Path, truth: Option<&Path>) -> anyhow::Result<Truth> {
    let path = match truth {
        Some(t) => t.to_path_buf(),
        None => graph.parent().unwrap_or(Path::new(".")).join("truth.json"),
    };
    Truth::read(&path).map_err(anyhow::Error::from)
}

/// The graph a result came from: as recorded, else beside the result.
pub(super) fn graph_of(result_path: &Path, result: &MapResult) -> anyhow::Result<PathBuf> {
    let recorded = PathBuf::from(&result.graph);
    let beside = result_path
        .parent()
        .unwrap_or(Path::new("."))
        .join("graph.json");
    [recorded.clone(), beside]
        .into_iter()
        .find(|p| p.exists())
        .with_context(|| {
            format!(
                "{}: its graph file '{}' is not found (nor graph.json beside it)",
                result_path.display(),
                recorded.display()
            )
        })
}

pub fn eval_command(args: EvalArgs) -> anyhow::Result<()> {
    if let (Some(est), Some(reference)) = (&args.tum, &args.reference) {
        let (e, r) = (TumTrajectory::read(est)?, TumTrajectory::read(reference)?);
        let (ate, pairs) = tum::ate(&r, &e)?;
        if args.json {
            println!(
                "{}",
                serde_json::json!({ "ate_m": ate, "pairs": pairs, "est": est, "ref": reference })
            );
        } else {
            println!(
                "ATE {ate:.9} m over {pairs} associated poses (SE(3)-aligned; {} vs {})",
                est.display(),
                reference.display()
            );
        }
        return Ok(());
    }
    let mut rows = Vec::new();
    let mut stalk_rows = Vec::new();
    for path in &args.results {
        let result = MapResult::read(path)?;
        let graph_path = graph_of(path, &result)?;
        let graph = read_graph(&graph_path)?;
        let truth = truth_beside(&graph_path, args.truth.as_deref())?;
        let m = evaluate(&result, &graph, &truth).with_context(|| format!("{}", path.display()))?;
        if args.json {
            // One JSON object per result, one per line.
            println!("{}", serde_json::to_string(&m)?);
        }
        stalk_rows.push((path.clone(), m.stalks.clone()));
        rows.push(Row {
            name: m.config.clone(),
            metrics: Ok(m),
        });
    }
    if let Some(png) = &args.plot {
        let series: Vec<(String, Vec<StalkError>)> = rows
            .iter()
            .zip(&stalk_rows)
            .map(|(r, (_, s))| (r.name.clone(), s.clone()))
            .collect();
        crate::plots::stalk_error_chart(&series, png)?;
    }
    if let Some(out) = &args.stalks {
        let text = stalks_csv(&stalk_rows);
        if out.as_os_str() == "-" {
            print!("{text}");
            return Ok(());
        }
        crate::graph::io::write_atomically(out, text.as_bytes())
            .with_context(|| format!("{}: cannot write", out.display()))?;
    }
    if !args.json {
        print!("{}", markdown(&rows));
    }
    Ok(())
}

/// Per-stalk errors of each result as CSV (metres; empty cells where no covariance).
fn stalks_csv(results: &[(PathBuf, Vec<StalkError>)]) -> String {
    let mut out = String::from(
        "result,key,truth_id,along_m,error_x_m,error_y_m,error_z_m,sigma_x_m,sigma_y_m,sigma_z_m,nees\n",
    );
    for (path, stalks) in results {
        for s in stalks {
            let [ex, ey, ez] = s.error_m;
            let sigma = s.sigma_m.map_or(",,".to_string(), |[a, b, c]| {
                format!("{a:.6},{b:.6},{c:.6}")
            });
            let nees = s.nees.map_or(String::new(), |v| format!("{v:.6}"));
            out += &format!(
                "{},{},{},{:.4},{ex:.6},{ey:.6},{ez:.6},{sigma},{nees}\n",
                path.display(),
                s.key,
                s.truth_id,
                s.along_m
            );
        }
    }
    out
}

pub fn ablate_command(args: AblateArgs) -> anyhow::Result<()> {
    let file = read_graph(&args.graph)?;
    let truth = truth_beside(&args.graph, args.truth.as_deref())?;
    let kernels = SelectionArgs {
        disable: Vec::new(),
        kernels: args.kernels.clone(),
    }
    .selection()?;
    let rows = ablation_rows(&file, &args.graph.to_string_lossy(), &truth, &kernels);
    if let Some(path) = &args.csv {
        crate::graph::io::write_atomically(path, csv(&rows).as_bytes())
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if let Some(png) = &args.plot {
        let bars: Vec<(String, Result<Metrics, String>)> = rows
            .iter()
            .map(|r| (r.name.clone(), r.metrics.clone()))
            .collect();
        crate::plots::ablation_chart(&bars, png)?;
    }
    if args.json {
        let json: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| match &r.metrics {
                Ok(m) => {
                    let mut v = serde_json::to_value(m).unwrap_or_default();
                    v["name"] = r.name.clone().into();
                    v
                }
                Err(e) => serde_json::json!({ "name": r.name, "error": e }),
            })
            .collect();
        println!("{}", serde_json::Value::Array(json));
    } else {
        print!("{}", markdown(&rows));
    }
    Ok(())
}
