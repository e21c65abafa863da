//! The ROW-SLAM estimator (the paper's pipeline after detection and SfM), used as
//! the joint optimizer's initializer and on its own as the `paper` configuration.
//!
//! From a graph file's records: poses by chaining odometry from the first-pose
//! prior; per keyframe the ground plane from the front camera and the corn-plane
//! normal n_p = n_g × v_l (paper eq. 1); per side frame the corn plane at the SfM
//! distance d_p (median over the frame's pairs); each detection's box-centroid ray
//! intersected with its frame's corn plane ("3D Localization"), averaged over the
//! track. Documented fallbacks: a keyframe with no plane observation or no SfM
//! distance takes the nearest keyframe's (same camera); a ray that misses its plane
//! (behind the camera) is left out of its track's mean.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use crate::graph::io::{GraphFile, Measurement};
use crate::graph::{FactorKind, Key, Plane3, Unit3, SE3, SO3};

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum InitError {
    #[error("no pose prior: the first keyframe has nothing to start the odometry chain from")]
    NoPrior,
    #[error(
        "keyframe {0} is not reached by the odometry chain from the prior (a gap in the odometry)"
    )]
    Unreached(Key),
    #[error("no ground-plane observation in the whole run: the ground cannot be placed")]
    NoGround,
    #[error("no corn-line observation in the whole run: the corn-plane normal cannot be found")]
    NoCornLine,
    #[error("camera {0} has detections but no SfM plane distance anywhere: its corn plane cannot be placed")]
    NoPlaneDistance(usize),
    #[error("camera {camera} does not exist in the graph file")]
    NoCamera { camera: usize },
    #[error("a pose in the odometry chain is not finite at {0}")]
    NotFinite(Key),
}

/// One stalk as the paper places it.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperStalk {
    /// The mean of the per-frame ray ∩ corn-plane points (the paper's estimate).
    pub centroid: Vector3<f64>,
    /// The centroid dropped along the ground normal onto the ground plane.
    pub ground_point: Vector3<f64>,
    /// Detection ids used (rays that met their plane).
    pub detections: Vec<usize>,
    pub camera: usize,
}

#[derive(Clone, Debug)]
pub struct PaperEstimate {
    /// Keyframe poses keyed by x keys, from odometry.
    pub poses: BTreeMap<Key, SE3>,
    /// Per keyframe: the world ground plane seen from it (or its nearest).
    pub ground: BTreeMap<Key, Plane3>,
    /// Per keyframe and camera: the world corn plane.
    pub corn: BTreeMap<(Key, usize), Plane3>,
    pub stalks: BTreeMap<Key, PaperStalk>,
}

/// Poses from the prior and odometry (breadth-first over between records, so the
/// order of records does not matter).
pub fn odometry_poses(file: &GraphFile) -> Result<BTreeMap<Key, SE3>, InitError> {
    let mut poses = BTreeMap::new();
    let mut edges: BTreeMap<Key, Vec<(Key, SE3)>> = BTreeMap::new();
    let mut all = std::collections::BTreeSet::new();
    for r in &file.factors {
        let keys: Vec<Key> = r.keys.iter().filter_map(|k| Key::parse(k)).collect();
        match &r.measurement {
            Measurement::PosePrior { pose }
                if poses.is_empty() && keys.len() == 1 && keys[0].letter() == 'x' =>
            {
                let x = pose.to_se3().ok_or(InitError::NotFinite(keys[0]))?;
                poses.insert(keys[0], x);
            }
            Measurement::Between { relative }
                if keys.len() >= 2 && r.kind == FactorKind::Odometry.name() =>
            {
                let z = relative.to_se3().ok_or(InitError::NotFinite(keys[1]))?;
                edges.entry(keys[0]).or_default().push((keys[1], z));
                edges
                    .entry(keys[1])
                    .or_default()
                    .push((keys[0], z.inverse()));
            }
            _ => {}
        }
        all.extend(keys.iter().filter(|k| k.letter() == 'x'));
    }
    let Some((&start, _)) = poses.iter().next() else {
        return Err(InitError::NoPrior);
    };
    let mut queue = std::collections::VecDeque::from([start]);
    while let Some(k) = queue.pop_front() {
        let x = poses[&k];
        for (next, z) in edges.get(&k).into_iter().flatten() {
            if !poses.contains_key(next) {
                poses.insert(*next, x.compose(z));
                queue.push_back(*next);
            }
        }
    }
    if let Some(k) = all.iter().find(|k| !poses.contains_key(k)) {
        return Err(InitError::Unreached(*k));
    }
    Ok(poses)
}

/// The value at `key`, or at the nearest key (by index) that has one.
pub fn nearest<V: Copy>(map: &BTreeMap<Key, V>, key: Key) -> Option<V> {
    if let Some(v) = map.get(&key) {
        return Some(*v);
    }
    let after = map.range(key..).next();
    let before = map.range(..key).next_back();
    match (before, after) {
        (Some((kb, vb)), Some((ka, va))) => {
            Some(if key.index() - kb.index() <= ka.index() - key.index() {
                *vb
            } else {
                *va
            })
        }
        (Some((_, v)), None) | (None, Some((_, v))) => Some(*v),
        (None, None) => None,
    }
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// What the front camera saw at each keyframe, in the world frame.
#[derive(Clone, Debug, Default)]
pub struct FrameObservations {
    /// The ground plane fitted at the keyframe.
    pub ground: BTreeMap<Key, Plane3>,
    /// The row direction v_l (unit, along the direction of travel).
    pub lines: BTreeMap<Key, Vector3<f64>>,
}

/// World-frame planes seen from the keyframes: ground (n_g, through the camera's
/// fitted plane) and the row direction v_l, both rotated by the odometry pose.
pub fn plane_observations(
    file: &GraphFile,
    poses: &BTreeMap<Key, SE3>,
) -> Result<FrameObservations, InitError> {
    let mut ground = BTreeMap::new();
    let mut lines = BTreeMap::new();
    for r in &file.factors {
        let Some(x) = r.keys.first().and_then(|k| Key::parse(k)) else {
            continue;
        };
        let Some(pose) = poses.get(&x) else { continue };
        match &r.measurement {
            Measurement::GroundPlane { camera, normal, d } => {
                let cam = world_from_camera(file, pose, *camera)?;
                let n = Vector3::from(*normal);
                let Some(n_c) = Unit3::new(n) else { continue };
                // n_c·p + d = 0 in the camera: the camera centre is d/|n| from the
                // plane. A fit gives the normal up to sign: keep it pointing up.
                let mut n_w = cam.rotation.act(n_c.vector());
                let mut d_unit = d / n.norm();
                if n_w.dot(&pose.rotation.act(&Vector3::z())) < 0.0 {
                    n_w = -n_w;
                    d_unit = -d_unit;
                }
                let n_w = Unit3::new(n_w).ok_or(InitError::NotFinite(x))?;
                ground
                    .entry(x)
                    .or_insert(Plane3::from_anchor(n_w, cam.translation, d_unit));
            }
            Measurement::CornLine { camera, direction } => {
                let cam = world_from_camera(file, pose, *camera)?;
                if let Some(v) = Unit3::new(cam.rotation.act(&Vector3::from(*direction))) {
                    // A PCA gives the direction up to sign: keep it along travel.
                    let forward = v.vector().dot(&pose.rotation.act(&Vector3::x())) >= 0.0;
                    lines
                        .entry(x)
                        .or_insert(if forward { *v.vector() } else { -v.vector() });
                }
            }
            _ => {}
        }
    }
    if ground.is_empty() {
        return Err(InitError::NoGround);
    }
    if lines.is_empty() {
        return Err(InitError::NoCornLine);
    }
    Ok(FrameObservations { ground, lines })
}

pub fn world_from_camera(file: &GraphFile, pose: &SE3, camera: usize) -> Result<SE3, InitError> {
    let body_from_camera = file
        .cameras
        .get(camera)
        .and_then(|c| c.body_from_camera())
        .ok_or(InitError::NoCamera { camera })?;
    Ok(pose.compose(&body_from_camera))
}

/// n_p = n_g × v_l (paper eq. 1), unit; v_l along the direction of travel, so n_p
/// points to the left of the rover.
pub fn corn_normal(ground_normal: &Vector3<f64>, line: &Vector3<f64>) -> Option<Unit3> {
    Unit3::new(ground_normal.cross(line))
}

/// The paper's estimate from a graph file.
pub fn paper_estimate(file: &GraphFile) -> Result<PaperEstimate, InitError> {
    paper_estimate_from(file, odometry_poses(file)?)
}

/// The paper's estimate with the keyframe poses given (e.g. the odometry chain
/// aligned to GNSS, [`align_to_gnss`]).
pub fn paper_estimate_from(
    file: &GraphFile,
    poses: BTreeMap<Key, SE3>,
) -> Result<PaperEstimate, InitError> {
    let FrameObservations {
        ground: ground_obs,
        lines,
    } = plane_observations(file, &poses)?;
    // SfM distances per (camera, keyframe): the median over the frame's pairs.
    let mut distances: BTreeMap<usize, BTreeMap<Key, Vec<f64>>> = BTreeMap::new();
    for r in &file.factors {
        if let Measurement::PlaneDistance {
            camera, distance, ..
        } = &r.measurement
        {
            if let Some(x) = r.keys.first().and_then(|k| Key::parse(k)) {
                distances
                    .entry(*camera)
                    .or_default()
                    .entry(x)
                    .or_default()
                    .push(*distance);
            }
        }
    }
    let distances: BTreeMap<usize, BTreeMap<Key, f64>> = distances
        .into_iter()
        .map(|(c, m)| {
            (
                c,
                m.into_iter()
                    .map(|(k, mut v)| (k, median(&mut v)))
                    .collect(),
            )
        })
        .collect();
    let mut ground = BTreeMap::new();
    let mut corn = BTreeMap::new();
    // Per stalk: Σ points, the detections and keyframes they came from, the camera.
    struct Track {
        sum: Vector3<f64>,
        detections: Vec<usize>,
        frames: Vec<Key>,
        camera: usize,
    }
    let mut sums: BTreeMap<Key, Track> = BTreeMap::new();
    for r in &file.factors {
        let Measurement::StalkDetection {
            camera,
            detection,
            bbox,
            centre_u,
            ..
        } = &r.measurement
        else {
            continue;
        };
        let keys = r.model_keys();
        let [x, s, ..] = keys[..] else { continue };
        let Some(pose) = poses.get(&x) else { continue };
        let g = nearest(&ground_obs, x).ok_or(InitError::NoGround)?;
        ground.insert(x, g);
        let plane = match corn.get(&(x, *camera)) {
            Some(p) => *p,
            None => {
                let cam = world_from_camera(file, pose, *camera)?;
                let line = nearest(&lines, x).ok_or(InitError::NoCornLine)?;
                let n = corn_normal(g.normal().vector(), &line).ok_or(InitError::NotFinite(x))?;
                let d_p = distances
                    .get(camera)
                    .and_then(|m| nearest(m, x))
                    .ok_or(InitError::NoPlaneDistance(*camera))?;
                let p = Plane3::from_anchor(n, cam.translation, d_p);
                corn.insert((x, *camera), p);
                p
            }
        };
        let cam = world_from_camera(file, pose, *camera)?;
        let k = file.cameras[*camera].intrinsics;
        let centre = crate::graph::camera::detection_point(bbox, *centre_u);
        let ray = cam.rotation.act(&k.ray(&centre));
        // n·(t + λr) + d = 0 with n·t + d = d_p at the camera centre.
        let along = plane.normal().vector().dot(&ray);
        let lambda = -plane.distance(&cam.translation) / along;
        if !(lambda > 0.0 && lambda.is_finite()) {
            continue;
        }
        let track = sums.entry(s).or_insert(Track {
            sum: Vector3::zeros(),
            detections: Vec::new(),
            frames: Vec::new(),
            camera: *camera,
        });
        track.sum += cam.translation + ray * lambda;
        track.detections.push(*detection);
        track.frames.push(x);
    }
    let mut stalks = BTreeMap::new();
    for (
        s,
        Track {
            sum,
            detections,
            frames,
            camera,
        },
    ) in sums
    {
        let centroid = sum / detections.len() as f64;
        // Every frame of a track had its ground plane stored above.
        let mut frames = frames;
        frames.sort();
        let Some(g) = ground.get(&frames[frames.len() / 2]) else {
            continue;
        };
        let ground_point = centroid - g.normal().vector() * g.distance(&centroid);
        stalks.insert(
            s,
            PaperStalk {
                centroid,
                ground_point,
                detections,
                camera,
            },
        );
    }
    Ok(PaperEstimate {
        poses,
        ground,
        corn,
        stalks,
    })
}

/// The odometry chain moved onto the GNSS fixes by the 2-D similarity (scale,
/// heading, shift; Umeyama 1991 in the plane) that best maps the chain's
/// positions at the fixes onto them, the height shifted by the mean residual.
/// The odometry's scale error and heading drift are what a long row accumulates
/// (DESIGN: 1–2 % of distance), and headland fixes at both ends pin both; with
/// fixes spanning less than `min_span_m` (one headland) the chain is kept.
/// `fixes` are (keyframe index, world position).
pub fn align_to_gnss(
    poses: &[SE3],
    fixes: &[(usize, Vector3<f64>)],
    min_span_m: f64,
) -> Option<Vec<SE3>> {
    let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = fixes
        .iter()
        .filter_map(|(k, g)| poses.get(*k).map(|p| (p.translation, *g)))
        .collect();
    if pairs.len() < 3 {
        return None;
    }
    let n = pairs.len() as f64;
    let p_mean = pairs.iter().map(|(p, _)| p).sum::<Vector3<f64>>() / n;
    let g_mean = pairs.iter().map(|(_, g)| g).sum::<Vector3<f64>>() / n;
    let span = pairs
        .iter()
        .map(|(_, g)| (g - g_mean).xy().norm())
        .fold(0.0, f64::max);
    if !(2.0 * span >= min_span_m) {
        return None;
    }
    let (mut a, mut b, mut norm) = (0.0, 0.0, 0.0);
    for (p, g) in &pairs {
        let (p, g) = ((p - p_mean).xy(), (g - g_mean).xy());
        a += p.dot(&g);
        b += p.x * g.y - p.y * g.x;
        norm += p.norm_squared();
    }
    if !(norm > 0.0) {
        return None;
    }
    let theta = b.atan2(a);
    let scale = (a * a + b * b).sqrt() / norm;
    let turn = SO3::exp(&Vector3::new(0.0, 0.0, theta));
    let mut shift = g_mean - turn.act(&p_mean) * scale;
    shift.z = pairs
        .iter()
        .map(|(p, g)| g.z - (turn.act(p) * scale).z)
        .sum::<f64>()
        / n;
    if !(scale.is_finite() && shift.iter().all(|v| v.is_finite())) {
        return None;
    }
    Some(
        poses
            .iter()
            .map(|x| {
                SE3::new(
                    turn.compose(&x.rotation),
                    turn.act(&x.translation) * scale + shift,
                )
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain off by a known scale, heading and shift is put back exactly.
    #[test]
    fn align_to_gnss_undoes_a_similarity() {
        let truth: Vec<SE3> = (0..200)
            .map(|i| {
                let x = i as f64 * 0.1;
                SE3::new(
                    SO3::exp(&Vector3::new(0.0, 0.0, 0.02 * (x * 0.3).sin())),
                    Vector3::new(x, 0.3 * (x * 0.2).sin(), 0.01 * x),
                )
            })
            .collect();
        let turn = SO3::exp(&Vector3::new(0.0, 0.0, 0.05));
        let drifted: Vec<SE3> = truth
            .iter()
            .map(|p| {
                SE3::new(
                    turn.compose(&p.rotation),
                    turn.act(&p.translation) * 1.02 + Vector3::new(0.4, -0.2, 0.1),
                )
            })
            .collect();
        let fixes: Vec<(usize, Vector3<f64>)> = [0, 5, 10, 190, 195, 199]
            .iter()
            .map(|&k| (k, truth[k].translation))
            .collect();
        let aligned = align_to_gnss(&drifted, &fixes, 5.0).unwrap();
        for (a, t) in aligned.iter().zip(&truth) {
            assert!((a.translation - t.translation).norm() < 1e-9);
            assert!(SO3::log(&a.rotation.inverse().compose(&t.rotation)).norm() < 1e-9);
        }
        // Fixes at one end only pin nothing along the row: the chain is kept.
        assert!(align_to_gnss(&drifted, &fixes[..3], 5.0).is_none());
    }
}
