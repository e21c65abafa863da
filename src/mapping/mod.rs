//! From measurements to a map: [`build_graph`] (the frontend's factors, the
//! pose-graph start, the initial values), then [`run`], a configuration on a
//! graph file, and the result file it writes.
//!
//! - `paper`: the ROW-SLAM estimator alone ([`crate::frontend::initializer`]).
//! - `joint`: sparse LM over every selected factor from the graph's initial
//!   values (the paper's estimate, as the builder wrote them).
//!
//! The result file (`OUT`, JSON, format `rowslam-result`) holds the configuration,
//! the optimized poses and planes, every stalk (ground point, the 3-D point used for
//! the re-projection error, its detections), the solve report and the cost per
//! factor kind, in the same versioned family as the graph file.

pub mod build;
pub mod off_plane;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::Instant;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::frontend::initializer::{self, InitError};
use crate::graph::io::graph_file::{ValueRecord, VariableRecord};
use crate::graph::io::{
    read_versioned, GraphFile, GraphFileError, GraphSelection, Measurement, VersionedError,
};
use crate::graph::{FactorKind, Key, Value, Values};
use crate::solvers::covariance::marginal_covariances;
use crate::solvers::{optimize, SolverOptions, StepTrial};

pub use build::{build_graph, pose_graph_start};

pub const RESULT_FORMAT: &str = "rowslam-result";
pub const RESULT_VERSION: u32 = 1;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Config {
    Paper,
    Joint,
}

impl Config {
    pub fn name(&self) -> &'static str {
        match self {
            Config::Paper => "paper",
            Config::Joint => "joint",
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error(transparent)]
    File(#[from] GraphFileError),
    #[error("paper estimator: {0}")]
    Init(InitError),
    #[error("solver: {0}")]
    Solver(crate::solvers::SolverError),
    #[error(transparent)]
    ResultFile(#[from] VersionedError),
}

// Written by hand, not `#[from]`: the message already carries the cause, and a
// `source` would print it twice in an error chain.
impl From<InitError> for MapError {
    fn from(e: InitError) -> Self {
        MapError::Init(e)
    }
}

impl From<crate::solvers::SolverError> for MapError {
    fn from(e: crate::solvers::SolverError) -> Self {
        MapError::Solver(e)
    }
}

/// One stalk of a map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StalkEstimate {
    pub key: String,
    /// Graph-file camera index of its detections.
    pub camera: usize,
    /// Where its axis meets the ground (m, world).
    pub ground_point: [f64; 3],
    /// The 3-D point re-projected for ε2: the paper's mean ray ∩ corn-plane point,
    /// or the joint's point on the stalk axis at that point's height.
    pub centroid: [f64; 3],
    pub detections: Vec<usize>,
    /// Marginal covariance of `ground_point` (m², world frame), when asked for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<[[f64; 3]; 3]>,
}

impl StalkEstimate {
    /// 1-σ of each world coordinate (m), when the covariance is known.
    pub fn sigma(&self) -> Option<[f64; 3]> {
        self.covariance
            .map(|c| [c[0][0].sqrt(), c[1][1].sqrt(), c[2][2].sqrt()])
    }
}

/// How the solve went (the joint configuration only).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolveSummary {
    pub termination: String,
    pub usable: bool,
    pub iterations: usize,
    pub initial_cost: f64,
    pub final_cost: f64,
    /// Linear solves tried (accepted steps and rejected ones).
    #[serde(default)]
    pub linear_solves: usize,
    /// λ values passed over after a rejection (their step would repeat it).
    #[serde(default)]
    pub skipped_trials: usize,
    /// Cost after each accepted step, from the initial one.
    #[serde(default)]
    pub cost_history: Vec<f64>,
    /// Every tried step (λ, predicted and actual decrease, step length and the
    /// variable that moved most).
    #[serde(default)]
    pub trials: Vec<StepTrial>,
    /// Where the solve's time went (s): linearization (cost included), symbolic
    /// analysis, numeric factorization, triangular solves.
    #[serde(default)]
    pub linearize_seconds: f64,
    #[serde(default)]
    pub symbolic_seconds: f64,
    #[serde(default)]
    pub factorize_seconds: f64,
    #[serde(default)]
    pub triangular_solve_seconds: f64,
}

impl SolveSummary {
    /// The summary of a solve's report.
    fn of(report: &crate::solvers::SolveReport) -> Self {
        SolveSummary {
            termination: report.termination.to_string(),
            usable: report.is_usable(),
            iterations: report.iterations,
            initial_cost: report.initial_cost,
            final_cost: report.final_cost,
            linear_solves: report.linear_solves,
            skipped_trials: report.skipped_trials,
            cost_history: report.cost_history.clone(),
            trials: report.trials.clone(),
            linearize_seconds: report.linearize_seconds,
            symbolic_seconds: report.symbolic_seconds,
            factorize_seconds: report.factorize_seconds,
            triangular_solve_seconds: report.solve_seconds,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapResult {
    pub format: String,
    pub version: u32,
    /// The graph file this came from, as given on the command line.
    pub graph: String,
    pub config: Config,
    pub disabled: Vec<String>,
    /// Kernel overrides as `kind=spec` (`none` for no kernel).
    pub kernels: Vec<String>,
    pub poses: Vec<VariableRecord>,
    pub planes: Vec<VariableRecord>,
    /// Joint with refined mountings: each camera's `e<camera>` (body_from_camera).
    #[serde(default)]
    pub extrinsics: Vec<VariableRecord>,
    pub stalks: Vec<StalkEstimate>,
    /// Joint only: estimates left out of the map because they sit farther than
    /// `off_plane::REJECT_SIGMAS` σ from their corn plane after the solve (weed
    /// stems, which grow between the rows), σ being `off_plane_sigma_m`.
    #[serde(default)]
    pub rejected: Vec<StalkEstimate>,
    /// Joint only: the stalks' scatter about their corn planes that the
    /// rejection used (m): [`off_plane::planting_sigma`] of the solution's robust
    /// estimate and the `stalk_on_plane` records' σ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub off_plane_sigma_m: Option<f64>,
    pub solve: Option<SolveSummary>,
    /// Cost ½Σρ per factor kind at the result (selected factors).
    pub cost_by_kind: BTreeMap<String, f64>,
    pub solve_seconds: f64,
    /// Scalar variables by key, e.g. `k0`, the odometry's scale error when the
    /// graph makes it a variable (translation × (1 + k0)).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub scalars: BTreeMap<String, f64>,
    /// Marginal covariances of poses, planes and mountings in their tangent
    /// spaces (poses: right perturbation (ω, ρ), rad and m; planes: the Plane3
    /// tangent (normal 2, distance 1)), row-major, by key; stalks carry theirs.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub covariances: BTreeMap<String, Vec<Vec<f64>>>,
    /// Time spent on the covariances (s), not part of `solve_seconds`.
    #[serde(default)]
    pub covariance_seconds: f64,
    /// Why covariances were asked for but could not be computed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance_error: Option<String>,
}

impl MapResult {
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let text = serde_json::to_string(self).map_err(std::io::Error::other)?;
        crate::graph::io::write_atomically(path, text.as_bytes())
    }

    pub fn read(path: &Path) -> Result<Self, MapError> {
        Ok(read_versioned(path, RESULT_FORMAT, RESULT_VERSION)?)
    }

    /// Keyframe poses in key order.
    pub fn pose_values(&self) -> Values {
        records_to_values(&self.poses)
    }

    pub fn plane_values(&self) -> Values {
        records_to_values(&self.planes)
    }

    /// Refined camera mountings (`e<camera>`), empty unless refined.
    pub fn extrinsic_values(&self) -> Values {
        records_to_values(&self.extrinsics)
    }
}

fn records_to_values(records: &[VariableRecord]) -> Values {
    let mut values = Values::new();
    for r in records {
        if let (Some(k), Some(v)) = (Key::parse(&r.key), r.value.to_value()) {
            values.insert_value(k, v);
        }
    }
    values
}

fn record(key: Key, value: &Value) -> Option<VariableRecord> {
    Some(VariableRecord {
        key: key.to_string(),
        value: ValueRecord::from_value(value)?,
    })
}

/// A stalk's detections as the graph holds them.
struct StalkTrack {
    /// Graph-file camera index.
    camera: usize,
    ground: Key,
    /// (detection id, keyframe, box, the axis u of a cut box).
    boxes: Vec<(usize, usize, [f64; 4], Option<f64>)>,
}

/// Every stalk's detections, from the graph's detection records.
fn stalk_tracks(file: &GraphFile) -> BTreeMap<Key, StalkTrack> {
    let mut out: BTreeMap<Key, StalkTrack> = BTreeMap::new();
    for r in &file.factors {
        if let Measurement::StalkDetection {
            camera,
            frame,
            detection,
            bbox,
            centre_u,
            ..
        } = r.measurement
        {
            if let [_, s, g] = r.model_keys()[..] {
                out.entry(s)
                    .or_insert(StalkTrack {
                        camera,
                        ground: g,
                        boxes: Vec::new(),
                    })
                    .boxes
                    .push((detection, frame, bbox, centre_u));
            }
        }
    }
    out
}

/// Height above the ground point of the stalk axis s + t·u nearest the boxes'
/// centroid rays, averaged (where no paper estimate gives the height).
fn axis_height_from_rays(
    file: &GraphFile,
    values: &Values,
    track: &StalkTrack,
    s: &Vector3<f64>,
    u: &Vector3<f64>,
) -> f64 {
    let mut heights = Vec::new();
    for (_, frame, bbox, centre_u) in &track.boxes {
        let (Some(Value::SE3(x)), Some(cam)) = (
            values.value(Key::new('x', *frame as u64)),
            file.cameras.get(track.camera),
        ) else {
            continue;
        };
        let Some(body_from_camera) = cam.body_from_camera() else {
            continue;
        };
        let world_from_camera = x.compose(&body_from_camera);
        let centre = crate::graph::camera::detection_point(bbox, *centre_u);
        let r = world_from_camera.rotation.act(&cam.intrinsics.ray(&centre));
        let (w0, b, rr) = (s - world_from_camera.translation, u.dot(&r), r.dot(&r));
        let denom = rr - b * b; // |u| = 1
        if denom > 1e-12 {
            heights.push((b * r.dot(&w0) - rr * u.dot(&w0)) / denom);
        }
    }
    if heights.is_empty() {
        0.0
    } else {
        heights.iter().sum::<f64>() / heights.len() as f64
    }
}

/// The corn-plane key and σ of each stalk's stalk-on-plane factor.
fn stalk_plane_keys(file: &GraphFile) -> BTreeMap<Key, (Key, f64)> {
    let mut out = BTreeMap::new();
    for r in &file.factors {
        if r.kind != FactorKind::StalkOnPlane.name() {
            continue;
        }
        if let (Some(s), Some(p), Some(sigma)) = (
            r.keys.first().and_then(|k| Key::parse(k)),
            r.keys.get(1).and_then(|k| Key::parse(k)),
            r.sigmas.first(),
        ) {
            out.entry(s).or_insert((p, *sigma));
        }
    }
    out
}

/// The longest move of a stalk in one LM step by default (m): a step that would
/// throw a stalk farther is shortened (docs/results/field-scale.md: without it, stalks
/// thrown by an early large step lose their boxes to the Cauchy kernel).
pub const DEFAULT_MAX_STALK_STEP_M: f64 = 3.0;

/// The solver settings the joint configuration uses unless told otherwise.
pub fn joint_solver_options() -> SolverOptions {
    SolverOptions {
        max_point_step: Some(DEFAULT_MAX_STALK_STEP_M),
        // docs/results/field-scale.md: stalks carried by their host keyframe's step.
        carry_points: true,
        // docs/results/field-scale.md: each step ends with every stalk re-minimized alone.
        inner_iterations: true,
        // docs/results/field-scale.md: a step that undoes the last is shortened.
        aitken_reversals: true,
        ..SolverOptions::default()
    }
}

/// Runs `config` on a graph file.
pub fn run(
    file: &GraphFile,
    graph_name: &str,
    config: Config,
    selection: &GraphSelection,
    solver: &SolverOptions,
    covariances: bool,
) -> Result<MapResult, MapError> {
    let start = Instant::now();
    // The joint configuration uses the paper's centroids only for their heights
    // (ε2's point); it runs without them from a graph's own initial values.
    let paper = initializer::paper_estimate(file);
    let paper_seconds = start.elapsed().as_secs_f64();
    let tracks = stalk_tracks(file);
    let mut result = empty_result(graph_name, config, selection);
    match config {
        Config::Paper => {
            let paper = paper?;
            result.poses = paper
                .poses
                .iter()
                .filter_map(|(k, x)| record(*k, &Value::SE3(*x)))
                .collect();
            result.stalks = paper
                .stalks
                .iter()
                .map(|(k, s)| StalkEstimate {
                    key: k.to_string(),
                    camera: s.camera,
                    ground_point: s.ground_point.into(),
                    centroid: s.centroid.into(),
                    // Every box of the track, for ε2, also those whose ray missed.
                    detections: track_detections(&tracks, k),
                    covariance: None,
                })
                .collect();
            result.solve_seconds = paper_seconds;
        }
        Config::Joint => {
            joint(
                file,
                selection,
                solver,
                covariances,
                paper.ok(),
                &tracks,
                &mut result,
            )?;
        }
    }
    Ok(result)
}

/// A result with its provenance filled in and nothing estimated yet.
fn empty_result(graph_name: &str, config: Config, selection: &GraphSelection) -> MapResult {
    MapResult {
        format: RESULT_FORMAT.into(),
        version: RESULT_VERSION,
        graph: graph_name.into(),
        config,
        disabled: selection
            .disabled
            .iter()
            .map(|k| k.name().to_string())
            .collect(),
        kernels: selection
            .kernels
            .iter()
            .map(|(k, v)| {
                format!(
                    "{}={}",
                    k.name(),
                    v.map_or("none".to_string(), |v| v.spec())
                )
            })
            .collect(),
        poses: Vec::new(),
        planes: Vec::new(),
        extrinsics: Vec::new(),
        stalks: Vec::new(),
        rejected: Vec::new(),
        off_plane_sigma_m: None,
        solve: None,
        cost_by_kind: BTreeMap::new(),
        solve_seconds: 0.0,
        scalars: BTreeMap::new(),
        covariances: BTreeMap::new(),
        covariance_seconds: 0.0,
        covariance_error: None,
    }
}

/// The detection ids of stalk `k`'s track.
fn track_detections(tracks: &BTreeMap<Key, StalkTrack>, k: &Key) -> Vec<usize> {
    tracks
        .get(k)
        .map_or(Vec::new(), |t| t.boxes.iter().map(|b| b.0).collect())
}

/// The joint configuration: LM over the selected factors from the graph's
/// initial values, then the map read off the solution.
fn joint(
    file: &GraphFile,
    selection: &GraphSelection,
    solver: &SolverOptions,
    covariances: bool,
    paper: Option<initializer::PaperEstimate>,
    tracks: &BTreeMap<Key, StalkTrack>,
    result: &mut MapResult,
) -> Result<(), MapError> {
    let graph = file.to_graph(selection)?;
    let all = file.values()?;
    let in_graph: BTreeSet<Key> = graph.keys().into_iter().collect();
    let mut initial = Values::new();
    for (k, v) in all.iter().filter(|(k, _)| in_graph.contains(k)) {
        initial.insert_value(k, *v);
    }
    let solution = optimize(&graph, &initial, &BTreeSet::new(), solver)?;
    let report = &solution.report;
    result.solve = Some(SolveSummary::of(report));
    result.solve_seconds = report.total_seconds;
    if let Ok(costs) = graph.cost_by_kind(&solution.values) {
        result.cost_by_kind = costs
            .into_iter()
            .map(|(k, c)| (k.name().to_string(), c))
            .collect();
    }
    let t = Instant::now();
    let marginals = if covariances {
        match marginal_covariances(&graph, &solution.values, &BTreeSet::new()) {
            Ok(m) => Some(m),
            Err(e) => {
                result.covariance_error = Some(e.to_string());
                None
            }
        }
    } else {
        None
    };
    if let Some(m) = &marginals {
        for (k, c) in m.iter().filter(|(k, _)| k.letter() != 's') {
            let rows = (0..c.nrows())
                .map(|r| c.row(r).iter().copied().collect())
                .collect();
            result.covariances.insert(k.to_string(), rows);
        }
    }
    result.covariance_seconds = t.elapsed().as_secs_f64();
    // Variables the selection left out keep their initial values.
    let mut values = all.clone();
    for (k, v) in solution.values.iter() {
        values.insert_value(k, *v);
    }
    let plane_of = stalk_plane_keys(file);
    // Each stalk's signed distance from its corn plane and that record's σ.
    let off_plane_of: BTreeMap<Key, (f64, f64)> = values
        .iter()
        .filter_map(|(k, v)| match v {
            Value::Point3(s) if k.letter() == 's' => {
                let (plane, sigma) = plane_of.get(&k)?;
                Some((k, (off_plane_distance(&values, *plane, s)?, *sigma)))
            }
            _ => None,
        })
        .collect();
    let distances: Vec<f64> = off_plane_of.values().map(|(d, _)| *d).collect();
    let scatter = off_plane::scatter(&distances);
    result.off_plane_sigma_m = plane_of
        .values()
        .next()
        .map(|p| off_plane::planting_sigma(scatter, p.1));
    for (k, v) in values.iter() {
        match (k.letter(), v) {
            ('x', _) => result.poses.extend(record(k, v)),
            ('e', _) => result.extrinsics.extend(record(k, v)),
            ('g' | 'p', _) => result.planes.extend(record(k, v)),
            (_, Value::Scalar(value)) => {
                result.scalars.insert(k.to_string(), *value);
            }
            ('s', Value::Point3(s)) => {
                let Some(track) = tracks.get(&k) else {
                    continue;
                };
                let Some(Value::Plane3(g)) = values.value(track.ground) else {
                    continue;
                };
                let up = g.normal().vector();
                // The point on the axis at the height of the paper's centroid
                // above the ground (DESIGN.md ε2), or of the rays' nearest points.
                // The height is the paper's own (centroid over its ground point):
                // the paper's poses, odometry only, sit in another frame.
                let h = match paper.as_ref().and_then(|p| p.stalks.get(&k)) {
                    Some(p) => g.distance(&p.centroid) - g.distance(&p.ground_point),
                    None => axis_height_from_rays(file, &values, track, s, up),
                };
                let estimate = StalkEstimate {
                    key: k.to_string(),
                    camera: track.camera,
                    ground_point: (*s).into(),
                    centroid: (s + up * h).into(),
                    detections: track_detections(tracks, &k),
                    covariance: marginals
                        .as_ref()
                        .and_then(|m| m.get(k))
                        .map(|c| [0, 1, 2].map(|r| [0, 1, 2].map(|q| c[(r, q)]))),
                };
                // Weed stems grow between the rows: an estimate too far from its
                // corn plane is left out of the map.
                if off_plane_of.get(&k).is_some_and(|(d, sigma)| {
                    off_plane::is_off_plane(*d, off_plane::planting_sigma(scatter, *sigma))
                }) {
                    result.rejected.push(estimate);
                } else {
                    result.stalks.push(estimate);
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// The signed distance of stalk `s` from the corn plane `plane`, where that has a value.
fn off_plane_distance(values: &Values, plane: Key, s: &Vector3<f64>) -> Option<f64> {
    match values.value(plane) {
        Some(Value::Plane3(p)) => Some(p.distance(s)),
        _ => None,
    }
}

/// Parses `--disable` names.
pub fn parse_kinds(names: &[String]) -> Result<BTreeSet<FactorKind>, String> {
    names
        .iter()
        .map(|n| {
            FactorKind::from_name(n).ok_or_else(|| {
                format!(
                    "unknown factor kind '{n}' (one of: {})",
                    FactorKind::ALL.map(|k| k.name()).join(", ")
                )
            })
        })
        .collect()
}
