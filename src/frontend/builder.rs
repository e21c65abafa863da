//! The builder: the one place where measurements become factors.
//!
//! [`build_graph`] turns a run's [`Measurements`] into a graph file: keyframe poses
//! X(i); ground planes G(k) and corn planes P(k·n_sides + c) per segment k of
//! `segment_m` metres of path (rows bend and fields tilt), side camera c; stalks
//! S(j), one per track of ≥ `min_track_length` boxes. It runs the paper's SfM
//! estimator on the matched pixels to get the plane-distance factors, then the
//! paper's estimator ([`super::initializer`]) for the initial values. Camera 0 of
//! the file is the front camera, camera 1 + c side camera c.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::convex_distance::{solve_segments, ConvexOptions, DistanceRow};
use super::cut_boxes::{uncut_centres, CutBoxes};
use super::initializer::{self, InitError, PaperEstimate};
use super::observations::Measurements;
use super::sfm_distance::{estimate_plane_distance, linearized_rows, SfmError, SfmOptions};
use crate::graph::io::{GraphFile, Measurement};
use crate::graph::key::{E, G, P, S, X};
use crate::graph::{FactorKind, Key, Plane3, RobustKernel, Unit3, Value, SE3, SO3};

#[derive(Clone, Debug, PartialEq)]
pub struct BuilderOptions {
    /// Length of path per plane segment (m); `f64::INFINITY` for one plane per side.
    pub segment_m: f64,
    /// Tracks with fewer boxes are left out (a single view has no parallax).
    pub min_track_length: usize,
    /// The field's nominal row spacing (m), for the parallel-planes factor.
    pub row_spacing_m: Option<f64>,
    /// 1-σ of a stalk off its corn plane (m): the lateral scatter of planting.
    pub stalk_on_plane_sigma: f64,
    /// 1-σ of a stalk's ground point off the ground plane (m).
    pub stalk_on_ground_sigma: f64,
    /// 1-σ of the corn plane's tilt from perpendicular to the ground (rad).
    pub perpendicular_sigma: f64,
    /// 1-σ of the two corn planes' normals (rad) and spacing (m).
    pub parallel_sigmas: [f64; 2],
    /// 1-σ of the change of a plane's normal (rad) and offset (m) between segments.
    pub smoothness_sigmas: [f64; 2],
    /// Floor on the SfM distance's 1-σ (m): its own estimate sees only the few
    /// stalks in view, whose lateral scatter (≈2.5 cm) it cannot average out.
    pub sfm_sigma_floor: f64,
    /// Default Cauchy(8): redescending, so boxes of a neighbouring stalk or weed
    /// that the tracker put in the wrong track lose their pull (Huber's stays).
    /// Its width is 8σ because a true box's centre scatters far more than its
    /// edges' 3 px jitter (occlusion, lean, sway; the mean whitened residual at the
    /// solution is ≈ 3σ): with Cauchy(3) a typical inlier sat at the kernel's knee,
    /// where IRLS over-states the curvature, and long rows converged slowly
    /// (README, "Field scale").
    pub detection_kernel: Option<RobustKernel>,
    /// What a box cut by the image border measures: by default the uncut edge
    /// less half the track's width ([`super::cut_boxes`]; ε1 0.67 → 0.59 cm on
    /// 30 m conventional rows, README "Boxes cut by the image border").
    pub cut_boxes: CutBoxes,
    pub sfm_kernel: Option<RobustKernel>,
    pub sfm: SfmOptions,
    /// With `Some(σ)`, the odometry's scale error is a variable `k0` (translation
    /// × (1 + k0)) with a zero-mean prior of this 1-σ; `None` keeps it fixed at 0.
    /// Default 3 %: wheel odometry's scale is off by a percent or two, which over
    /// a long row the joint solve otherwise pays for by bending the trajectory
    /// (README, "Field scale").
    pub odometry_scale_sigma: Option<f64>,
    /// How each frame pair's d_p is estimated: the paper's RANSAC per pair, or
    /// the convex L1/Huber + total-variation fit of all pairs of a side at once.
    pub sfm_estimator: SfmEstimator,
    /// Refine each camera's mounting: an `e<camera>` variable (body_from_camera)
    /// in every camera factor, held near the calibration by an `extrinsic_prior`.
    pub refine_extrinsics: bool,
    /// 1-σ of that prior (ω rad, ρ m).
    pub extrinsic_sigmas: [f64; 6],
    /// Start the joint solve from the trajectory that the odometry, the prior and
    /// the GNSS fixes alone give (a pose-graph solve, [`pose_graph_start`]), with
    /// the stalks and planes placed from it by the paper's estimator; false
    /// starts from the raw odometry chain. The paper's own estimate
    /// (`--config paper`) always uses the raw chain.
    pub pose_graph_start: bool,
    /// Add a `gravity` factor at every keyframe with a gravity observation
    /// (roll and pitch from the accelerometer, [`super::gravity`]). On by default:
    /// the wheel odometry's pitch drift otherwise bends a long row up or down by
    /// metres, which only the ground planes' weak curvature holds (README, "Field scale").
    pub gravity: bool,
}

/// The default 1-σ of the odometry's scale error `k0`.
pub const DEFAULT_ODOMETRY_SCALE_SIGMA: f64 = 0.03;

/// The odometry's scale error, when it is a variable.
pub const ODOMETRY_SCALE: crate::graph::TypedKey<f64> = crate::graph::TypedKey::new('k', 0);

/// The plane-distance estimator behind the `sfm_distance` records.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SfmEstimator {
    /// The paper's: one-point RANSAC and Gauss-Newton per frame pair.
    Ransac,
    /// [`super::convex_distance`]: one offset per plane segment and side from
    /// every match of the side, evaluated at each pair's frame.
    Convex(ConvexOptions),
}

impl Default for BuilderOptions {
    fn default() -> Self {
        BuilderOptions {
            segment_m: 5.0,
            min_track_length: 2,
            row_spacing_m: Some(0.76),
            stalk_on_plane_sigma: 0.03,
            stalk_on_ground_sigma: 0.01,
            perpendicular_sigma: 0.02,
            parallel_sigmas: [0.02, 0.03],
            smoothness_sigmas: [0.02, 0.01],
            sfm_sigma_floor: 0.025,
            detection_kernel: Some(RobustKernel::Cauchy(8.0)),
            cut_boxes: CutBoxes::UncutEdge,
            sfm_kernel: Some(RobustKernel::Huber(1.345)),
            sfm: SfmOptions::default(),
            sfm_estimator: SfmEstimator::Ransac,
            odometry_scale_sigma: Some(DEFAULT_ODOMETRY_SCALE_SIGMA),
            refine_extrinsics: false,
            extrinsic_sigmas: [0.01; 6],
            pose_graph_start: true,
            gravity: true,
        }
    }
}

/// What the builder did with the measurements.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct BuildReport {
    pub keyframes: usize,
    pub segments: usize,
    pub stalks: usize,
    pub detections: usize,
    pub short_tracks_dropped: usize,
    pub sfm_estimates: usize,
    pub sfm_small_translation: usize,
    pub sfm_no_consensus: usize,
    /// The joint solve starts from the pose-graph solution.
    pub pose_graph_start: bool,
}

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum BuildError {
    #[error("no keyframes")]
    NoKeyframes,
    #[error("camera '{0}' has a bad mounting pose or intrinsics")]
    BadCamera(String),
    #[error("odometry record {index} ({from} → {to}) is not finite or names a keyframe outside 0..{keyframes}")]
    BadOdometry {
        index: usize,
        from: usize,
        to: usize,
        keyframes: usize,
    },
    #[error("the first-pose prior is not finite or has a 1-σ that is not positive")]
    BadPrior,
    #[error("{what} {index}: {why}")]
    BadRecord {
        what: &'static str,
        index: usize,
        why: String,
    },
    #[error("builder options: {0}")]
    BadOptions(String),
    #[error("the graph the builder made does not check: {0}")]
    Graph(String),
    #[error("initializer: {0}")]
    Init(InitError),
}

impl From<InitError> for BuildError {
    fn from(e: InitError) -> Self {
        BuildError::Init(e)
    }
}

/// Most plane segments a run may have (keeps every plane key far inside its range).
const MAX_SEGMENTS: f64 = 1e6;

/// Segment of each keyframe: path length along the odometry chain / segment_m.
fn segments(poses: &[SE3], segment_m: f64) -> Result<Vec<u64>, BuildError> {
    let mut length = 0.0;
    let mut out = Vec::with_capacity(poses.len());
    for (i, x) in poses.iter().enumerate() {
        if i > 0 {
            length += (x.translation - poses[i - 1].translation).norm();
        }
        let k = if segment_m.is_finite() {
            (length / segment_m).floor()
        } else {
            0.0
        };
        if !(k < MAX_SEGMENTS) {
            return Err(BuildError::BadOptions(format!(
                "segment length {segment_m} m cuts the {length:.1} m path into more than {MAX_SEGMENTS} segments"
            )));
        }
        out.push(k as u64);
    }
    Ok(out)
}

fn check(m: &Measurements) -> Result<(), BuildError> {
    let n = m.keyframe_stamps.len();
    if n == 0 {
        return Err(BuildError::NoKeyframes);
    }
    for camera in std::iter::once(&m.front).chain(&m.sides) {
        if camera.body_from_camera().is_none() || !camera.intrinsics.is_valid() {
            return Err(BuildError::BadCamera(camera.name.clone()));
        }
    }
    m.first_pose
        .world_from_body
        .to_se3()
        .ok_or(BuildError::BadPrior)?;
    for (index, o) in m.odometry.iter().enumerate() {
        if o.from >= n
            || o.to >= n
            || o.relative.to_se3().is_none()
            || !o.sigmas.iter().all(|s| s.is_finite() && *s > 0.0)
        {
            return Err(BuildError::BadOdometry {
                index,
                from: o.from,
                to: o.to,
                keyframes: n,
            });
        }
    }
    let sides = m.sides.len();
    let bad = |what, index, why: String| Err(BuildError::BadRecord { what, index, why });
    let keyframe = |k: usize| {
        if k < n {
            Ok(())
        } else {
            Err(format!("keyframe {k} does not exist (0..{n})"))
        }
    };
    let camera = |c: usize| {
        if c < sides {
            Ok(())
        } else {
            Err(format!(
                "side camera {c} does not exist ({sides} side cameras)"
            ))
        }
    };
    let sigma = |v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(format!("1-σ {v} is not a positive number"))
        }
    };
    let unit = |v: &nalgebra::Vector3<f64>| {
        if Unit3::new(*v).is_some() {
            Ok(())
        } else {
            Err("the vector is zero or not finite".to_string())
        }
    };
    let mut ids = std::collections::BTreeSet::new();
    for (i, d) in m.detections.iter().enumerate() {
        let finite = if d.bbox.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err("the box is not finite".to_string())
        };
        let in_order = if ids.insert(d.id) {
            Ok(())
        } else {
            Err(format!("id {} is used twice", d.id))
        };
        if let Err(why) = keyframe(d.keyframe)
            .and(camera(d.camera))
            .and(sigma(d.sigma_px))
            .and(finite)
            .and(in_order)
        {
            return bad("detection", i, why);
        }
    }
    for (i, f) in m.matches.iter().enumerate() {
        if let Err(why) = keyframe(f.frame_a)
            .and(keyframe(f.frame_b))
            .and(camera(f.camera))
        {
            return bad("match set", i, why);
        }
    }
    for (i, o) in m.ground_planes.iter().enumerate() {
        let finite = if o.d.is_finite() {
            Ok(())
        } else {
            Err("d is not finite".to_string())
        };
        if let Err(why) = keyframe(o.keyframe)
            .and(unit(&o.normal))
            .and(finite)
            .and(sigma(o.sigma_normal))
            .and(sigma(o.sigma_d))
        {
            return bad("ground-plane observation", i, why);
        }
    }
    for (i, o) in m.corn_lines.iter().enumerate() {
        if let Err(why) = keyframe(o.keyframe)
            .and(unit(&o.direction))
            .and(sigma(o.sigma))
        {
            return bad("corn-line observation", i, why);
        }
    }
    for (i, o) in m.gravity.iter().enumerate() {
        if let Err(why) = keyframe(o.keyframe).and(unit(&o.up)).and(sigma(o.sigma)) {
            return bad("gravity observation", i, why);
        }
    }
    for (i, o) in m.gnss.iter().enumerate() {
        let finite = if o.position.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err("the position is not finite".to_string())
        };
        if let Err(why) = keyframe(o.keyframe).and(finite).and(sigma(o.sigma)) {
            return bad("GNSS fix", i, why);
        }
    }
    if !m
        .first_pose
        .sigmas
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
    {
        return Err(BuildError::BadPrior);
    }
    Ok(())
}

/// A match's world corn-plane normal at frame a, world_from_a and b_from_a.
type PairGeometry = (Vector3<f64>, SE3, SE3);

/// Per segment and side: Σ of the frames' normals, Σ of their camera centres,
/// and the number of frames.
type SegmentSums = (Vector3<f64>, Vector3<f64>, f64);

/// The key of corn plane (segment k, side camera c).
pub fn corn_key(k: u64, c: usize, sides: usize) -> Key {
    P(k * sides as u64 + c as u64).key()
}

pub fn build_graph(
    m: &Measurements,
    options: &BuilderOptions,
) -> Result<(GraphFile, BuildReport), BuildError> {
    check(m)?;
    if !(options.segment_m > 0.0) {
        return Err(BuildError::BadOptions(format!(
            "segment length {} m must be > 0 (inf for one segment)",
            options.segment_m
        )));
    }
    if let Some(sigma) = options.odometry_scale_sigma {
        if !(sigma > 0.0 && sigma.is_finite()) {
            return Err(BuildError::BadOptions(format!(
                "the odometry scale prior's 1-σ {sigma} must be finite and > 0"
            )));
        }
    }
    let sides = m.sides.len();
    let mut cameras = vec![m.front.clone()];
    cameras.extend(m.sides.iter().cloned());
    let mut file = GraphFile::new(cameras, options.row_spacing_m);
    file.keyframe_stamps = m.keyframe_stamps.clone();
    let mut report = BuildReport {
        keyframes: m.keyframe_stamps.len(),
        ..Default::default()
    };
    let x = |i: usize| X(i as u64).key();

    // Motion: the prior and odometry, and from them the keyframe segments.
    let prior = m.first_pose.world_from_body;
    file.add(
        FactorKind::PosePrior,
        &[x(0)],
        Measurement::PosePrior { pose: prior },
        m.first_pose.sigmas.to_vec(),
        None,
    );
    let scale = ODOMETRY_SCALE.key();
    for o in &m.odometry {
        let keys = match options.odometry_scale_sigma {
            Some(_) => vec![x(o.from), x(o.to), scale],
            None => vec![x(o.from), x(o.to)],
        };
        file.add(
            FactorKind::Odometry,
            &keys,
            Measurement::Between {
                relative: o.relative,
            },
            o.sigmas.to_vec(),
            None,
        );
    }
    if let Some(sigma) = options.odometry_scale_sigma {
        file.add(
            FactorKind::OdometryScale,
            &[scale],
            Measurement::ScalarPrior { value: 0.0 },
            vec![sigma],
            None,
        );
        file.insert(scale, &Value::Scalar(0.0));
    }
    let chain = initializer::odometry_poses(&file)?;
    let poses: Vec<SE3> = (0..m.keyframe_stamps.len())
        .map(|i| chain.get(&x(i)).copied().ok_or(InitError::Unreached(x(i))))
        .collect::<Result<_, _>>()?;
    let segment = segments(&poses, options.segment_m)?;
    report.segments = segment.last().map_or(0, |k| *k as usize + 1);

    // Planes seen by the front camera.
    // A plane fit and a PCA give their vectors up to sign: orient the ground normal
    // up and the row direction forward in the body frame, as the model assumes.
    let front_rotation = m
        .front
        .body_from_camera()
        .map_or(SO3::identity(), |b| b.rotation);
    for o in &m.ground_planes {
        let sig = vec![o.sigma_normal, o.sigma_normal, o.sigma_d];
        let up = front_rotation.act(&o.normal).z >= 0.0;
        let sign = if up { 1.0 } else { -1.0 };
        let meas = Measurement::GroundPlane {
            camera: 0,
            normal: (o.normal * sign).into(),
            d: o.d * sign,
        };
        file.add(
            FactorKind::GroundPlane,
            &[x(o.keyframe), G(segment[o.keyframe]).key()],
            meas,
            sig,
            None,
        );
    }
    for o in &m.corn_lines {
        let forward = front_rotation.act(&o.direction).x >= 0.0;
        let direction = if forward { o.direction } else { -o.direction };
        for c in 0..sides {
            let meas = Measurement::CornLine {
                camera: 0,
                direction: direction.into(),
            };
            file.add(
                FactorKind::CornLine,
                &[x(o.keyframe), corn_key(segment[o.keyframe], c, sides)],
                meas,
                vec![o.sigma],
                None,
            );
        }
    }
    for g in &m.gnss {
        let meas = Measurement::Gnss {
            lever_arm: [0.0; 3],
            position: g.position.into(),
        };
        file.add(
            FactorKind::Gnss,
            &[x(g.keyframe)],
            meas,
            vec![g.sigma; 3],
            None,
        );
    }

    if options.gravity {
        for o in &m.gravity {
            file.add(
                FactorKind::Gravity,
                &[x(o.keyframe)],
                Measurement::Gravity { up: o.up.into() },
                vec![o.sigma; 2],
                None,
            );
        }
    }

    // Tracks → stalks, numbered in order of first appearance.
    let mut tracks: BTreeMap<(usize, u64), Vec<usize>> = BTreeMap::new();
    for (i, d) in m.detections.iter().enumerate() {
        tracks.entry((d.camera, d.track)).or_default().push(i);
    }
    let mut ordered: Vec<(&(usize, u64), &Vec<usize>)> = tracks.iter().collect();
    ordered.sort_by_key(|(_, dets)| dets[0]);
    let mut stalk_segment = BTreeMap::new();
    for (&(camera, track), dets) in ordered {
        if dets.len() < options.min_track_length {
            report.short_tracks_dropped += 1;
            continue;
        }
        let s = S(report.stalks as u64).key();
        report.stalks += 1;
        let mut frames: Vec<usize> = dets.iter().map(|i| m.detections[*i].keyframe).collect();
        frames.sort_unstable();
        let k = segment[frames[frames.len() / 2]];
        stalk_segment.insert(s, (k, camera));
        let centres = match options.cut_boxes {
            CutBoxes::UncutEdge => {
                let boxes: Vec<[f64; 4]> = dets.iter().map(|&i| m.detections[i].bbox).collect();
                uncut_centres(&boxes, f64::from(m.sides[camera].intrinsics.width))
            }
            CutBoxes::Centre => vec![None; dets.len()],
        };
        for (&i, centre_u) in dets.iter().zip(centres) {
            let d = &m.detections[i];
            let meas = Measurement::StalkDetection {
                camera: 1 + camera,
                frame: d.keyframe,
                detection: d.id,
                track,
                bbox: d.bbox,
                centre_u,
            };
            file.add(
                FactorKind::StalkDetection,
                &[x(d.keyframe), s, G(k).key()],
                meas,
                vec![d.sigma_px],
                options.detection_kernel,
            );
            report.detections += 1;
        }
    }

    // SfM plane distances, with n_p from the front camera at frame a.
    let initializer::FrameObservations {
        ground: ground_obs,
        lines,
    } = initializer::plane_observations(&file, &chain)?;
    // Per pair: the world corn-plane normal at frame a, world_from_a, b_from_a.
    let geometry = |f: &crate::frontend::observations::FrameMatches| -> Result<Option<PairGeometry>, BuildError> {
        let a = x(f.frame_a);
        let (Some(g), Some(line)) = (
            initializer::nearest(&ground_obs, a).map(|p| *p.normal().vector()),
            initializer::nearest(&lines, a),
        ) else {
            return Ok(None);
        };
        let Some(n_world) = initializer::corn_normal(&g, &line) else {
            return Ok(None);
        };
        let cam = 1 + f.camera;
        let world_from_a = initializer::world_from_camera(&file, &poses[f.frame_a], cam)?;
        let world_from_b = initializer::world_from_camera(&file, &poses[f.frame_b], cam)?;
        Ok(Some((*n_world.vector(), world_from_a, world_from_b.between(&world_from_a))))
    };
    let geometries: Vec<Option<PairGeometry>> =
        m.matches.iter().map(geometry).collect::<Result<_, _>>()?;
    // The convex estimator fits one plane per segment and side: its normal is the
    // mean of the frames' normals, its offset D measured at the mean camera centre
    // (so a normal's noise is not multiplied by the distance from the origin).
    let mut segment_frames: BTreeMap<(usize, u64), SegmentSums> = BTreeMap::new();
    if matches!(options.sfm_estimator, SfmEstimator::Convex(_)) {
        for (f, g) in m.matches.iter().zip(&geometries) {
            if let Some((n, world_from_a, _)) = g {
                let e = segment_frames
                    .entry((f.camera, segment[f.frame_a]))
                    .or_insert((Vector3::zeros(), Vector3::zeros(), 0.0));
                e.0 += n;
                e.1 += world_from_a.translation;
                e.2 += 1.0;
            }
        }
    }
    let mut convex_pairs: BTreeMap<usize, Vec<ConvexPair>> = BTreeMap::new();
    for (f, g) in m.matches.iter().zip(&geometries) {
        let Some((n_frame, world_from_a, b_from_a)) = *g else {
            continue;
        };
        let (n_world, anchor) = match segment_frames.get(&(f.camera, segment[f.frame_a])) {
            Some((n, c, count)) => (n.normalize(), c / *count),
            None => (n_frame, world_from_a.translation),
        };
        let n_a = world_from_a.rotation.inverse().act(&n_world);
        let k = m.sides[f.camera].intrinsics;
        let (r, c) = (b_from_a.rotation.matrix(), &b_from_a.translation);
        let result = match options.sfm_estimator {
            SfmEstimator::Ransac => estimate_plane_distance(&f.pairs, &k, r, c, &n_a, &options.sfm)
                .map(|est| Some((est.distance, est.sigma))),
            SfmEstimator::Convex(_) => {
                linearized_rows(&f.pairs, &k, r, c, &n_a, &options.sfm).map(|(d0, rows)| {
                    convex_pairs.entry(f.camera).or_default().push(ConvexPair {
                        frame_a: f.frame_a,
                        frame_b: f.frame_b,
                        segment: segment[f.frame_a],
                        normal_dot_centre: n_world.dot(&(world_from_a.translation - anchor)),
                        d0,
                        rows,
                    });
                    None
                })
            }
        };
        match result {
            Ok(Some((distance, sigma))) => {
                report.sfm_estimates += 1;
                add_plane_distance(
                    &mut file,
                    options,
                    f.camera,
                    f.frame_a,
                    f.frame_b,
                    segment[f.frame_a],
                    sides,
                    distance,
                    sigma,
                );
            }
            Ok(None) => {}
            Err(SfmError::SmallTranslation { .. }) => report.sfm_small_translation += 1,
            Err(_) => report.sfm_no_consensus += 1,
        }
    }
    if let SfmEstimator::Convex(convex) = options.sfm_estimator {
        for (camera, pairs) in &convex_pairs {
            for (pair, distance, sigma) in convex_distances(pairs, &convex, &options.sfm)? {
                match (distance, sigma) {
                    (Some(d), Some(s)) => {
                        report.sfm_estimates += 1;
                        add_plane_distance(
                            &mut file,
                            options,
                            *camera,
                            pair.frame_a,
                            pair.frame_b,
                            pair.segment,
                            sides,
                            d,
                            s,
                        );
                    }
                    _ => report.sfm_no_consensus += 1,
                }
            }
        }
    }

    // Initial values from the paper's estimate.
    let start = if options.pose_graph_start {
        pose_graph_start(&file, &poses, &m.gnss)?
    } else {
        None
    };
    report.pose_graph_start = start.is_some();
    if let Some(values) = &start {
        // The odometry's scale as the pose graph found it.
        for (k, v) in values.iter().filter(|(k, _)| k.letter() == 'k') {
            file.insert(k, v);
        }
    }
    let paper = match &start {
        Some(values) => {
            let start_poses: BTreeMap<Key, SE3> = (0..poses.len())
                .filter_map(|i| values.get(X(i as u64)).map(|p| (x(i), *p)))
                .collect();
            initializer::paper_estimate_from(&file, start_poses)?
        }
        None => initializer::paper_estimate(&file)?,
    };
    add_relations_and_values(
        &mut file,
        &paper,
        &poses,
        &segment,
        &stalk_segment,
        sides,
        options,
    );
    if options.refine_extrinsics {
        add_extrinsics(&mut file, options);
    }
    // What `GraphFile::read` would refuse is refused here, before it is written.
    file.check("the built graph")
        .map_err(|e| BuildError::Graph(e.to_string()))?;
    Ok((file, report))
}

/// The trajectory the motion factors alone give: odometry (and its scale
/// variable), the first-pose prior, GNSS and gravity, solved by LM from the odometry
/// chain moved onto the fixes ([`initializer::align_to_gnss`], which removes the
/// chain's gross scale and heading error so the solve starts in the right basin).
/// A long row drifts by metres before its far headland's fixes; starting the
/// joint solve from this instead of the raw chain spares it that long-range
/// correction. `None` without GNSS fixes (nothing to add to the chain).
fn pose_graph_start(
    file: &GraphFile,
    chain: &[SE3],
    gnss: &[crate::frontend::observations::GnssFix],
) -> Result<Option<crate::graph::Values>, BuildError> {
    if gnss.is_empty() {
        return Ok(None);
    }
    let motion = [
        FactorKind::Odometry,
        FactorKind::PosePrior,
        FactorKind::Gnss,
        FactorKind::Gravity,
        FactorKind::OdometryScale,
    ];
    let selection = crate::graph::io::GraphSelection {
        disabled: FactorKind::ALL
            .into_iter()
            .filter(|k| !motion.contains(k))
            .collect(),
        kernels: Vec::new(),
    };
    let graph = file
        .to_graph(&selection)
        .map_err(|e| BuildError::Graph(e.to_string()))?;
    let fixes: Vec<(usize, Vector3<f64>)> = gnss.iter().map(|f| (f.keyframe, f.position)).collect();
    let guess = initializer::align_to_gnss(chain, &fixes, 5.0).unwrap_or_else(|| chain.to_vec());
    let mut initial = crate::graph::Values::new();
    for (i, pose) in guess.iter().enumerate() {
        initial.insert_value(X(i as u64).key(), Value::SE3(*pose));
    }
    if let Ok(values) = file.values() {
        for (k, v) in values.iter().filter(|(k, _)| k.letter() == 'k') {
            initial.insert_value(k, *v);
        }
    }
    let solution = crate::solvers::optimize(
        &graph,
        &initial,
        &std::collections::BTreeSet::new(),
        &crate::solvers::SolverOptions::default(),
    )
    .map_err(|e| BuildError::Graph(format!("the pose-graph start: {e}")))?;
    Ok(Some(solution.values))
}

/// Puts camera c's `e<c>` key second in each of its factors, with its calibrated
/// mounting as the initial value and the prior.
fn add_extrinsics(file: &mut GraphFile, options: &BuilderOptions) {
    let mut used = std::collections::BTreeSet::new();
    for r in &mut file.factors {
        let camera = match r.measurement {
            Measurement::GroundPlane { camera, .. }
            | Measurement::CornLine { camera, .. }
            | Measurement::StalkDetection { camera, .. }
            | Measurement::PlaneDistance { camera, .. } => camera,
            _ => continue,
        };
        r.keys.insert(1, E(camera as u64).to_string());
        used.insert(camera);
    }
    for camera in used {
        let Some(mounting) = file.cameras[camera].body_from_camera() else {
            continue;
        };
        let e = E(camera as u64).key();
        file.insert(e, &Value::SE3(mounting));
        let meas = Measurement::PosePrior {
            pose: (&mounting).into(),
        };
        file.add(
            FactorKind::ExtrinsicPrior,
            &[e],
            meas,
            options.extrinsic_sigmas.to_vec(),
            None,
        );
    }
}

/// The mean position of the keyframes of each segment: where its planes are anchored.
fn segment_centres(poses: &[SE3], segment: &[u64]) -> BTreeMap<u64, Vector3<f64>> {
    let mut sums: BTreeMap<u64, (Vector3<f64>, f64)> = BTreeMap::new();
    for (x, k) in poses.iter().zip(segment) {
        let e = sums.entry(*k).or_insert((Vector3::zeros(), 0.0));
        e.0 += x.translation;
        e.1 += 1.0;
    }
    sums.into_iter().map(|(k, (s, n))| (k, s / n)).collect()
}

/// The plane through the median offset of `planes` at `centre`, with their mean normal.
fn consensus_plane(planes: &[Plane3], centre: &Vector3<f64>) -> Option<Plane3> {
    let sum: Vector3<f64> = planes.iter().map(|p| p.normal().vector()).sum();
    let n = Unit3::new(sum)?;
    let mut offsets: Vec<f64> = planes.iter().map(|p| p.distance(centre)).collect();
    offsets.sort_by(f64::total_cmp);
    let mid = offsets.len() / 2;
    let offset = if offsets.len() % 2 == 1 {
        offsets[mid]
    } else {
        0.5 * (offsets[mid - 1] + offsets[mid])
    };
    Some(Plane3::from_anchor(n, *centre, offset))
}

fn nearest_segment<V: Copy>(map: &BTreeMap<u64, V>, k: u64) -> Option<V> {
    map.iter()
        .min_by_key(|(j, _)| j.abs_diff(k))
        .map(|(_, v)| *v)
}

fn add_relations_and_values(
    file: &mut GraphFile,
    paper: &PaperEstimate,
    poses: &[SE3],
    segment: &[u64],
    stalk_segment: &BTreeMap<Key, (u64, usize)>,
    sides: usize,
    options: &BuilderOptions,
) {
    let centres = segment_centres(poses, segment);
    let seg_of = |key: &Key| segment.get(key.index() as usize).copied();
    // Ground planes per segment from the frames' ground observations.
    let mut ground_frames: BTreeMap<u64, Vec<Plane3>> = BTreeMap::new();
    for (x, g) in &paper.ground {
        if let Some(k) = seg_of(x) {
            ground_frames.entry(k).or_default().push(*g);
        }
    }
    let mut ground: BTreeMap<u64, Plane3> = BTreeMap::new();
    for (k, c) in &centres {
        if let Some(p) = ground_frames.get(k).and_then(|ps| consensus_plane(ps, c)) {
            ground.insert(*k, p);
        }
    }
    // Corn planes per segment and side from the frames' corn planes.
    let mut corn_frames: BTreeMap<(u64, usize), Vec<Plane3>> = BTreeMap::new();
    for ((x, cam), p) in &paper.corn {
        if let Some(k) = seg_of(x) {
            corn_frames.entry((k, cam - 1)).or_default().push(*p);
        }
    }
    let used: std::collections::BTreeSet<Key> = file
        .factors
        .iter()
        .flat_map(|r| r.keys.iter().filter_map(|k| Key::parse(k)))
        .collect();
    let mut corn: BTreeMap<(u64, usize), Plane3> = BTreeMap::new();
    for c in 0..sides {
        let by_segment: BTreeMap<u64, Plane3> = centres
            .iter()
            .filter_map(|(k, centre)| {
                Some((*k, consensus_plane(corn_frames.get(&(*k, c))?, centre)?))
            })
            .collect();
        for (k, centre) in &centres {
            let key = corn_key(*k, c, sides);
            let stalks_here = stalk_segment.values().any(|&(sk, sc)| sk == *k && sc == c);
            if !(stalks_here || used.contains(&key)) {
                continue;
            }
            // A segment with no frame plane of its own takes its nearest neighbour's.
            if let Some(p) = by_segment
                .get(k)
                .copied()
                .or_else(|| nearest_segment(&by_segment, *k))
            {
                corn.insert(
                    (*k, c),
                    Plane3::from_anchor(*p.normal(), *centre, p.distance(centre)),
                );
            }
        }
    }
    // Keep ground segments with a value even if nothing but relations touch them.
    let ground_fallback: BTreeMap<u64, Plane3> = centres
        .iter()
        .filter_map(|(k, centre)| {
            let p = ground
                .get(k)
                .copied()
                .or_else(|| nearest_segment(&ground, *k))?;
            Some((
                *k,
                Plane3::from_anchor(*p.normal(), *centre, p.distance(centre)),
            ))
        })
        .collect();

    // Relations.
    for (s, (k, c)) in stalk_segment {
        file.add(
            FactorKind::StalkOnPlane,
            &[*s, corn_key(*k, *c, sides)],
            Measurement::PointOnPlane,
            vec![options.stalk_on_plane_sigma],
            None,
        );
        file.add(
            FactorKind::StalkOnGround,
            &[*s, G(*k).key()],
            Measurement::PointOnPlane,
            vec![options.stalk_on_ground_sigma],
            None,
        );
    }
    for (k, c) in corn.keys() {
        file.add(
            FactorKind::PlanePerpendicular,
            &[corn_key(*k, *c, sides), G(*k).key()],
            Measurement::Perpendicular,
            vec![options.perpendicular_sigma],
            None,
        );
    }
    if let (Some(spacing), true) = (options.row_spacing_m, sides >= 2) {
        for (k, centre) in &centres {
            let (Some(a), Some(b)) = (corn.get(&(*k, 1)), corn.get(&(*k, 0))) else {
                continue;
            };
            // The sign of the offset follows the planes' shared orientation.
            let offset = spacing * (a.distance(centre) - b.distance(centre)).signum();
            let [sn, so] = options.parallel_sigmas;
            let meas = Measurement::ParallelPlanes {
                reference: (*centre).into(),
                offset,
            };
            file.add(
                FactorKind::PlaneParallel,
                &[corn_key(*k, 1, sides), corn_key(*k, 0, sides)],
                meas,
                vec![sn, sn, sn, so],
                None,
            );
        }
    }
    let [sn, so] = options.smoothness_sigmas;
    let smooth = |file: &mut GraphFile, a: Key, b: Key, ka: u64, kb: u64| {
        // Where the segments meet: the first keyframe of the later one.
        let boundary = segment
            .iter()
            .position(|s| *s == kb)
            .map_or(centres[&ka], |i| poses[i].translation);
        let meas = Measurement::ParallelPlanes {
            reference: boundary.into(),
            offset: 0.0,
        };
        file.add(
            FactorKind::PlaneSmoothness,
            &[a, b],
            meas,
            vec![sn, sn, sn, so],
            None,
        );
    };
    let ground_keys: Vec<u64> = ground_fallback.keys().copied().collect();
    for w in ground_keys.windows(2) {
        smooth(file, G(w[0]).key(), G(w[1]).key(), w[0], w[1]);
    }
    for c in 0..sides {
        let ks: Vec<u64> = corn
            .keys()
            .filter(|(_, cc)| *cc == c)
            .map(|(k, _)| *k)
            .collect();
        for w in ks.windows(2) {
            smooth(
                file,
                corn_key(w[0], c, sides),
                corn_key(w[1], c, sides),
                w[0],
                w[1],
            );
        }
    }

    // Values: poses, planes, stalks (the paper's ground points).
    for (i, x) in poses.iter().enumerate() {
        file.insert(
            X(i as u64).key(),
            &Value::SE3(paper.poses.get(&X(i as u64).key()).copied().unwrap_or(*x)),
        );
    }
    for (k, g) in &ground_fallback {
        file.insert(G(*k).key(), &Value::Plane3(*g));
    }
    for ((k, c), p) in &corn {
        file.insert(corn_key(*k, *c, sides), &Value::Plane3(*p));
    }
    for s in stalk_segment.keys() {
        if let Some(st) = paper.stalks.get(s) {
            file.insert(*s, &Value::Point3(st.ground_point));
        }
    }
    // Stalks whose every ray missed: drop their factors (no value to start from).
    let valued: std::collections::BTreeSet<String> =
        file.variables.iter().map(|v| v.key.clone()).collect();
    file.factors
        .retain(|r| r.keys.iter().all(|k| valued.contains(k)));
}

/// One frame pair's rows for the convex estimator.
struct ConvexPair {
    frame_a: usize,
    frame_b: usize,
    segment: u64,
    /// n·(c − anchor): the segment plane's offset D gives d_p = n·(c − anchor) + D
    /// at camera 1.
    normal_dot_centre: f64,
    d0: f64,
    /// (e, ∂e/∂d_p) per pixel coordinate, at d0.
    rows: Vec<(f64, f64)>,
}

/// A pair with its plane distance d_p and that distance's 1-σ, where known.
type ConvexDistance<'a> = (&'a ConvexPair, Option<f64>, Option<f64>);

/// The convex fit of one side's pairs, then per pair d_p = n·(c − anchor) +
/// D_segment and its 1-σ as the RANSAC path computes it (inlier RMS over
/// √Σ∂e²); `None` with fewer inlier matches than that path needs.
fn convex_distances<'a>(
    pairs: &'a [ConvexPair],
    convex: &ConvexOptions,
    sfm: &SfmOptions,
) -> Result<Vec<ConvexDistance<'a>>, BuildError> {
    let mut used: Vec<u64> = pairs.iter().map(|p| p.segment).collect();
    used.sort_unstable();
    used.dedup();
    let index = |s: u64| used.binary_search(&s).unwrap_or(0);
    let mut rows = Vec::new();
    for p in pairs {
        for &(e, j) in &p.rows {
            // e + j·(d_p − d0) with d_p = n·c + D.
            rows.push(DistanceRow {
                segment: index(p.segment),
                slope: j,
                offset: e + j * (p.normal_dot_centre - p.d0),
            });
        }
    }
    let offsets = solve_segments(&rows, used.len(), convex)
        .map_err(|e| BuildError::BadOptions(format!("convex SfM estimator: {e}")))?;
    Ok(pairs
        .iter()
        .map(|p| {
            let d = p.normal_dot_centre + offsets[index(p.segment)];
            let residuals: Vec<(f64, f64)> = p
                .rows
                .iter()
                .map(|&(e, j)| (e + j * (d - p.d0), j))
                .collect();
            // The pair's inliers to the fitted plane, as RANSAC counts them: a
            // pair the fit does not explain (L1 breaks down beyond half outliers)
            // gives no distance rather than a wrong one.
            let inliers: Vec<&(f64, f64)> = residuals
                .iter()
                .filter(|r| r.0.abs() < sfm.inlier_px)
                .collect();
            let jtj: f64 = inliers.iter().map(|r| r.1 * r.1).sum();
            // Two rows per match.
            if inliers.len() < 2 * sfm.min_inliers || !(jtj > 0.0) {
                return (p, None, None);
            }
            let rms =
                (inliers.iter().map(|r| r.0 * r.0).sum::<f64>() / inliers.len() as f64).sqrt();
            (p, Some(d), Some(rms.max(1e-3) / jtj.sqrt()))
        })
        .collect())
}

/// One `sfm_distance` record: pose x(frame_a) and the side's corn plane of its segment.
#[allow(clippy::too_many_arguments)]
fn add_plane_distance(
    file: &mut GraphFile,
    options: &BuilderOptions,
    camera: usize,
    frame_a: usize,
    frame_b: usize,
    segment: u64,
    sides: usize,
    distance: f64,
    sigma: f64,
) {
    let meas = Measurement::PlaneDistance {
        camera: 1 + camera,
        distance,
        partner: frame_b,
    };
    file.add(
        FactorKind::SfmDistance,
        &[X(frame_a as u64).key(), corn_key(segment, camera, sides)],
        meas,
        vec![sigma.max(options.sfm_sigma_floor)],
        options.sfm_kernel,
    );
}
