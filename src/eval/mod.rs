//! Accuracy of a map against the truth of a simulated run (DESIGN.md "Metrics").
//!
//! Association: an estimated stalk takes the true stalk that most of its detections
//! came from (ties to the lower ID); of several estimates with one label the one
//! with most detections is the match, the rest are duplicates; estimates whose
//! majority is "no stalk" are false positives. Then: ε1 (cm, the paper's metric
//! error over consecutive matched true stalks of a row, along PCA lines of the
//! estimated and true trajectories), ε2 (px, the paper's centroid re-projection
//! error), absolute horizontal error (cm, no alignment), recall, precision,
//! duplicates, count error and ATE (m, with and without SE(3) Umeyama alignment).

pub mod ablation;
pub mod alignment;
pub mod coco;
pub mod mapped_truth;
pub mod table;
pub mod tum;

use std::collections::BTreeMap;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::graph::io::{GraphFile, Measurement};
use crate::graph::{Key, Value, Values, SE3};
use crate::mapping::MapResult;
use crate::sim::Truth;

/// The metrics of one map; keys as the `eval --json` output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    pub config: String,
    pub eps1_cm: f64,
    /// Consecutive matched pairs ε1 averages over.
    pub eps1_pairs: usize,
    pub eps2_px: f64,
    /// ε2's horizontal part alone (px): across the stalk, where the detection
    /// factor measures; the vertical part follows how much of the stalk is visible.
    pub eps2_u_px: f64,
    pub abs_mean_cm: f64,
    pub abs_rmse_cm: f64,
    pub recall: f64,
    pub precision: f64,
    pub duplicates: f64,
    pub count_error: f64,
    pub ate_m: f64,
    pub ate_unaligned_m: f64,
    pub solve_seconds: f64,
    pub estimates: usize,
    pub matched: usize,
    pub true_seen: usize,
    /// Mean normalized estimation error squared eᵀΣ⁻¹e of the matched stalks'
    /// ground points (3 DOF; 3 on average when the covariances are right), NaN
    /// without covariances.
    #[serde(default = "nan")]
    pub nees_mean: f64,
    /// Matched stalks with a covariance.
    #[serde(default)]
    pub nees_stalks: usize,
    /// Median horizontal 1-σ, √(σx² + σy²), of the matched stalks (cm).
    #[serde(default = "nan")]
    pub sigma_h_cm: f64,
    /// The configuration's estimate of the odometry's scale error, in the
    /// truth's convention (odometry path ÷ true path − 1): 1/(1 + k0) − 1 where
    /// the result has the scale variable `k0`.
    #[serde(default)]
    pub odometry_scale: Option<f64>,
    /// The run's true odometry scale error (`truth.json`), where it records one.
    #[serde(default)]
    pub odometry_scale_true: Option<f64>,
    /// Every matched stalk's error, in the order along the row.
    #[serde(skip)]
    pub stalks: Vec<StalkError>,
}

fn nan() -> f64 {
    f64::NAN
}

/// One matched stalk: its error against the truth and its claimed uncertainty.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StalkError {
    pub key: String,
    pub truth_id: u64,
    /// The true stalk's position along the row (m from the trajectory's centre).
    pub along_m: f64,
    /// Estimate − truth of the ground point (m, world).
    pub error_m: [f64; 3],
    pub sigma_m: Option<[f64; 3]>,
    pub nees: Option<f64>,
}

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum EvalError {
    #[error("truth and map disagree: {0}")]
    Mismatch(String),
}

/// A line through `points` along their principal direction, oriented from the
/// first point toward the last.
struct Line {
    origin: Vector3<f64>,
    direction: Vector3<f64>,
}

impl Line {
    fn fit(points: &[Vector3<f64>]) -> Option<Line> {
        if points.len() < 2 {
            return None;
        }
        let mean = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
        let cov = points.iter().fold(nalgebra::Matrix3::zeros(), |acc, p| {
            acc + (p - mean) * (p - mean).transpose()
        });
        let eig = cov.symmetric_eigen();
        let (i, _) = eig
            .eigenvalues
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))?;
        if !(eig.eigenvalues[i] > 1e-12 * points.len() as f64) {
            return None; // the points do not spread along any line
        }
        let mut direction: Vector3<f64> = eig.eigenvectors.column(i).into();
        if direction.dot(&(points[points.len() - 1] - points[0])) < 0.0 {
            direction = -direction;
        }
        Some(Line {
            origin: mean,
            direction,
        })
    }

    fn along(&self, p: &Vector3<f64>) -> f64 {
        self.direction.dot(&(p - self.origin))
    }
}

fn rms(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.iter().sum::<f64>() / values.len() as f64
}

/// Evaluates `map` (made from `graph`) against `truth`.
pub fn evaluate(map: &MapResult, graph: &GraphFile, truth: &Truth) -> Result<Metrics, EvalError> {
    if let Some(bad) = map
        .stalks
        .iter()
        .flat_map(|s| &s.detections)
        .find(|d| **d >= truth.detection_stalks.len())
    {
        return Err(EvalError::Mismatch(format!(
            "detection {bad} is not in the truth ({} detections)",
            truth.detection_stalks.len()
        )));
    }
    let Association { match_of, labelled } = associate(map, truth);
    let matched = match_of.len();
    let duplicates = labelled - matched;
    let seen = seen_stalks(graph, truth);
    let recall = if seen.is_empty() {
        f64::NAN
    } else {
        seen.iter().filter(|id| match_of.contains_key(id)).count() as f64 / seen.len() as f64
    };
    let estimates = map.stalks.len();
    let ratio = |a: usize, b: usize| {
        if b == 0 {
            f64::NAN
        } else {
            a as f64 / b as f64
        }
    };

    let poses = map.pose_values();
    let trajectory = trajectory_errors(&poses, truth)?;
    let eps1 = eps1_errors(map, truth, &trajectory, &match_of);

    // Absolute horizontal error.
    let truth_by_id: BTreeMap<u64, Vector3<f64>> = truth
        .stalks
        .iter()
        .map(|s| (s.id, s.ground_point))
        .collect();
    let abs: Vec<f64> = match_of
        .iter()
        .filter_map(|(id, &i)| {
            let t = truth_by_id.get(id)?;
            let e = Vector3::from(map.stalks[i].ground_point);
            Some(Vector2::new(e.x - t.x, e.y - t.y).norm())
        })
        .collect();

    let (reproj, reproj_u) = reprojection_errors(map, graph, &poses, &match_of);
    let stalks = stalk_errors(map, &truth_by_id, &trajectory.true_line, &match_of);
    let nees: Vec<f64> = stalks.iter().filter_map(|s| s.nees).collect();
    let mut sigma_h: Vec<f64> = stalks
        .iter()
        .filter_map(|s| s.sigma_m.map(|v| 100.0 * v[0].hypot(v[1])))
        .collect();
    sigma_h.sort_by(f64::total_cmp);
    let sigma_h_cm = if sigma_h.is_empty() {
        f64::NAN
    } else {
        sigma_h[sigma_h.len() / 2]
    };

    Ok(Metrics {
        nees_mean: mean(&nees),
        nees_stalks: nees.len(),
        sigma_h_cm,
        stalks,
        config: map.config.name().to_string(),
        eps1_cm: 100.0 * mean(&eps1),
        eps1_pairs: eps1.len(),
        eps2_px: mean(&reproj),
        eps2_u_px: mean(&reproj_u),
        abs_mean_cm: 100.0 * mean(&abs),
        abs_rmse_cm: 100.0 * rms(&abs),
        recall,
        precision: ratio(matched, estimates),
        duplicates: ratio(duplicates, estimates),
        count_error: if seen.is_empty() {
            f64::NAN
        } else {
            (estimates as f64 - seen.len() as f64) / seen.len() as f64
        },
        ate_m: trajectory.ate_m,
        ate_unaligned_m: trajectory.ate_unaligned_m,
        solve_seconds: map.solve_seconds,
        estimates,
        matched,
        true_seen: seen.len(),
        odometry_scale: map
            .scalars
            .get(&crate::frontend::builder::ODOMETRY_SCALE.key().to_string())
            .map(|k0| 1.0 / (1.0 + k0) - 1.0),
        odometry_scale_true: truth.odometry_scale_error,
    })
}

/// Which estimate stands for which true stalk.
struct Association {
    /// True stalk id → the index of its matched estimate.
    match_of: BTreeMap<u64, usize>,
    /// Estimates whose majority label is a true stalk.
    labelled: usize,
}

/// Each estimate takes the label most of its detections carry (on a tie a real
/// stalk beats "none", then the lower id); of several estimates with one label
/// the one with most detections is the match.
fn associate(map: &MapResult, truth: &Truth) -> Association {
    let label_of = |det: usize| truth.detection_stalks.get(det).copied().flatten();
    let labels: Vec<Option<u64>> = map
        .stalks
        .iter()
        .map(|s| {
            let mut votes: BTreeMap<Option<u64>, usize> = BTreeMap::new();
            for d in &s.detections {
                *votes.entry(label_of(*d)).or_default() += 1;
            }
            // Most votes; on a tie a real stalk beats "none", then the lower ID.
            let rank = |l: &Option<u64>| (l.is_some(), std::cmp::Reverse(*l));
            votes
                .iter()
                .max_by(|a, b| a.1.cmp(b.1).then(rank(a.0).cmp(&rank(b.0))))
                .and_then(|(l, _)| *l)
        })
        .collect();
    let mut match_of: BTreeMap<u64, usize> = BTreeMap::new();
    for (i, label) in labels.iter().enumerate() {
        let Some(l) = label else { continue };
        match match_of.get(l) {
            Some(&j) if map.stalks[j].detections.len() >= map.stalks[i].detections.len() => {}
            _ => {
                match_of.insert(*l, i);
            }
        }
    }
    let labelled = labels.iter().filter(|l| l.is_some()).count();
    Association { match_of, labelled }
}

/// True stalks seen in ≥ 2 frames: from the truth's keyframe of every detection
/// when it has them (tracks the graph left out count too), else from the graph.
fn seen_stalks(graph: &GraphFile, truth: &Truth) -> Vec<u64> {
    if let Some(seen) = &truth.seen_stalks {
        return seen.clone();
    }
    let label_of = |det: usize| truth.detection_stalks.get(det).copied().flatten();
    let mut frames_of: BTreeMap<u64, std::collections::BTreeSet<usize>> = BTreeMap::new();
    if truth.detection_keyframes.len() == truth.detection_stalks.len() {
        for (label, frame) in truth
            .detection_stalks
            .iter()
            .zip(&truth.detection_keyframes)
        {
            if let Some(l) = label {
                frames_of.entry(*l).or_default().insert(*frame);
            }
        }
    } else {
        for r in &graph.factors {
            if let Measurement::StalkDetection {
                detection, frame, ..
            } = r.measurement
            {
                if let Some(l) = label_of(detection) {
                    frames_of.entry(l).or_default().insert(frame);
                }
            }
        }
    }
    truth
        .stalks
        .iter()
        .map(|s| s.id)
        .filter(|id| frames_of.get(id).is_some_and(|f| f.len() >= 2))
        .collect()
}

/// The keyframe positions of the map and the truth, their PCA lines and the ATE.
struct TrajectoryErrors {
    est_line: Line,
    true_line: Line,
    ate_m: f64,
    ate_unaligned_m: f64,
}

fn trajectory_errors(poses: &Values, truth: &Truth) -> Result<TrajectoryErrors, EvalError> {
    let mut est_positions = Vec::new();
    let mut true_positions = Vec::new();
    for (i, t) in truth.trajectory.iter().enumerate() {
        let (Some(Value::SE3(x)), Some(tx)) = (
            poses.value(crate::graph::key::X(i as u64).key()),
            t.to_se3(),
        ) else {
            continue;
        };
        est_positions.push(x.translation);
        true_positions.push(tx.translation);
    }
    if est_positions.len() < 2 {
        return Err(EvalError::Mismatch(
            "fewer than two keyframes shared by the map and the truth".into(),
        ));
    }
    let ate_m = alignment::umeyama(&est_positions, &true_positions)
        .map(|(r, t)| {
            rms(&est_positions
                .iter()
                .zip(&true_positions)
                .map(|(e, g)| (r * e + t - g).norm())
                .collect::<Vec<_>>())
        })
        .unwrap_or(f64::NAN);
    let ate_unaligned_m = rms(&est_positions
        .iter()
        .zip(&true_positions)
        .map(|(e, g)| (e - g).norm())
        .collect::<Vec<_>>());

    // ε1 over consecutive true stalks of each row.
    let (Some(est_line), Some(true_line)) = (Line::fit(&est_positions), Line::fit(&true_positions))
    else {
        return Err(EvalError::Mismatch("the trajectory has no extent".into()));
    };
    Ok(TrajectoryErrors {
        est_line,
        true_line,
        ate_m,
        ate_unaligned_m,
    })
}

/// ε1's terms: over consecutive true stalks of each row, the error of the
/// matched estimates' spacing along the estimated trajectory's line.
fn eps1_errors(
    map: &MapResult,
    truth: &Truth,
    trajectory: &TrajectoryErrors,
    match_of: &BTreeMap<u64, usize>,
) -> Vec<f64> {
    let (est_line, true_line) = (&trajectory.est_line, &trajectory.true_line);
    let mut eps1 = Vec::new();
    let mut rows: BTreeMap<i32, Vec<(f64, u64)>> = BTreeMap::new();
    for s in &truth.stalks {
        rows.entry(s.row)
            .or_default()
            .push((true_line.along(&s.ground_point), s.id));
    }
    for stalks in rows.values_mut() {
        stalks.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in stalks.windows(2) {
            let (Some(&a), Some(&b)) = (match_of.get(&w[0].1), match_of.get(&w[1].1)) else {
                continue;
            };
            let u = |i: usize| est_line.along(&Vector3::from(map.stalks[i].ground_point));
            eps1.push(((u(b) - u(a)) - (w[1].0 - w[0].0)).abs());
        }
    }

    eps1
}

/// ε2's terms: each matched estimate's 3-D point projected into every frame of
/// its track, against the box centre (px), and the horizontal part alone.
fn reprojection_errors(
    map: &MapResult,
    graph: &GraphFile,
    poses: &Values,
    match_of: &BTreeMap<u64, usize>,
) -> (Vec<f64>, Vec<f64>) {
    let boxes: BTreeMap<usize, (usize, usize, [f64; 4])> = graph
        .factors
        .iter()
        .filter_map(|r| match r.measurement {
            Measurement::StalkDetection {
                camera,
                frame,
                detection,
                bbox,
                ..
            } => Some((detection, (camera, frame, bbox))),
            _ => None,
        })
        .collect();
    let extrinsics = map.extrinsic_values();
    let mut reproj = Vec::new();
    let mut reproj_u = Vec::new();
    for &i in match_of.values() {
        let s = &map.stalks[i];
        let point = Vector3::from(s.centroid);
        for d in &s.detections {
            let Some(&(camera, frame, bbox)) = boxes.get(d) else {
                continue;
            };
            let Some(Value::SE3(x)) = poses.value(Key::new('x', frame as u64)) else {
                continue;
            };
            let Some(cam) = graph.cameras.get(camera) else {
                continue;
            };
            // The configuration's own mounting when it refined one.
            let refined = match extrinsics.value(Key::new('e', camera as u64)) {
                Some(Value::SE3(e)) => Some(*e),
                _ => None,
            };
            let Some(body_from_camera) = refined.or_else(|| cam.body_from_camera()) else {
                continue;
            };
            let world_from_camera: SE3 = x.compose(&body_from_camera);
            let Some(px) = cam
                .intrinsics
                .project(&world_from_camera.inverse().transform_point(&point))
            else {
                continue;
            };
            let centre = crate::graph::camera::box_centre(&bbox);
            reproj.push((px - centre).norm());
            reproj_u.push((px.x - centre.x).abs());
        }
    }

    (reproj, reproj_u)
}

/// Each matched stalk's error against its own covariance, in the order along the row.
fn stalk_errors(
    map: &MapResult,
    truth_by_id: &BTreeMap<u64, Vector3<f64>>,
    true_line: &Line,
    match_of: &BTreeMap<u64, usize>,
) -> Vec<StalkError> {
    let mut stalks = Vec::new();
    for (id, &i) in match_of {
        let Some(t) = truth_by_id.get(id) else {
            continue;
        };
        let est = &map.stalks[i];
        let e = Vector3::from(est.ground_point) - t;
        let nees = est.covariance.and_then(|c| {
            let m = nalgebra::Matrix3::from_fn(|r, q| c[r][q]);
            m.cholesky().map(|l| e.dot(&l.solve(&e)))
        });
        stalks.push(StalkError {
            key: est.key.clone(),
            truth_id: *id,
            along_m: true_line.along(t),
            error_m: e.into(),
            sigma_m: est.sigma(),
            nees,
        });
    }
    stalks.sort_by(|a, b| a.along_m.total_cmp(&b.along_m));
    stalks
}
