//! From a recorded field run (a ROS 2 bag) to [`Measurements`], reading nothing
//! but what a rover records: odometry, IMU, GNSS, the cameras' frames and
//! calibration, and the side cameras' boxes with their track IDs: from a
//! detections topic, or from the side frames by the stalk detector and a
//! tracker ([`vision`]).
//!
//! Two passes over the bag, each streamed ([`crate::bag::stream`]), so memory
//! is bounded by what the stages keep, not by the bag:
//! 1. **read**: the small messages (calibration, `/odom`, IMU, GNSS,
//!    detections) and the stamps of the camera frames, and where the boxes
//!    come from vision, the detector and tracker on the side frames as they
//!    stream by; keyframes are chosen from them ([`keyframes`]);
//! 2. **frames**: only the frames synchronised with a keyframe are decoded —
//!    the front RGB-D frame gives the ground plane and corn line ([`planes`]),
//!    each side frame the SIFT features inside its boxes ([`sift`]);
//!
//! then **matches** between a track's keyframes, **gravity** from the IMU and
//! the **world** frame (local ENU at the first fix, or `origin`) that the first
//! pose's prior and the GNSS fixes are expressed in.

pub mod calibration;
pub mod keyframes;
pub mod planes;
pub mod sift;
pub mod topics;
pub mod vision;
mod world;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector3;
use serde::Serialize;

use crate::bag::cdr::{self, Decoded};
use crate::bag::stream::BagStream;
use crate::bag::{image, BagError, BagMessage};
use crate::frontend::gravity::{gravity_observations, GravityOptions};
use crate::frontend::ground_plane::{fit_ground, GroundFitOptions};
use crate::frontend::observations::{Detection, FrameMatches, Measurements};
use crate::geo::GeoOrigin;
use crate::graph::camera::Intrinsics;
use crate::graph::io::PoseRecord;
use crate::graph::{Camera, SE3};
use calibration::{intrinsics_of, se3_of, TransformTree};
use keyframes::{choose_keyframes, odometry_steps, KeyframeRule, OdomSample, OdomTrack};
use planes::PlaneGate;
use sift::{match_features, BoxFeatures, SiftExtractor};
use topics::Topics;
use vision::{BoxSource, CameraVision, VisionError};

/// How a field run is read.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldRunOptions {
    pub topics: Topics,
    pub keyframes: KeyframeRule,
    /// Frames of another camera belong to a keyframe within this (s).
    pub sync_tolerance_s: f64,
    /// The local ENU frame's origin; default the first GNSS fix.
    pub origin: Option<GeoOrigin>,
    /// The 1-σ of a box centre the detections are given (px).
    pub box_sigma_px: f64,
    pub ground: GroundFitOptions,
    pub gate: PlaneGate,
    /// Keyframe gaps between the side frames whose features are matched.
    pub frame_gaps: Vec<usize>,
    /// Strongest SIFT keypoints kept per box, SIFT's contrast threshold, and
    /// Lowe's ratio.
    pub sift_per_box: usize,
    pub sift_contrast: f64,
    pub sift_ratio: f32,
    /// The accelerometer's bias over the run, 1-σ per axis (m/s²).
    pub accel_bias_sd_mps2: f64,
}

impl Default for FieldRunOptions {
    fn default() -> Self {
        FieldRunOptions {
            topics: Topics::default(),
            keyframes: KeyframeRule {
                distance_m: 0.05,
                rotation_rad: 2f64.to_radians(),
            },
            sync_tolerance_s: 0.02,
            origin: None,
            box_sigma_px: 3.0,
            ground: GroundFitOptions::default(),
            gate: PlaneGate::default(),
            frame_gaps: vec![1, 2, 3],
            sift_per_box: 60,
            // Half OpenCV's 0.04: stems are smooth, and on weedy rows the
            // default left too few matches per pair for the SfM distance.
            sift_contrast: 0.02,
            sift_ratio: 0.8,
            accel_bias_sd_mps2: 0.02,
        }
    }
}

/// Why a bag could not be read into measurements.
#[derive(Debug, thiserror::Error)]
pub enum FieldRunError {
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error("{path}: no messages on {missing}")]
    MissingTopics { path: PathBuf, missing: String },
    #[error("{path}: no messages on {topic} ({what})")]
    MissingTopic {
        path: PathBuf,
        topic: String,
        what: String,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    #[error("{path}: OpenCV: {message}")]
    OpenCv { path: PathBuf, message: String },
    #[error("{path}: the side frames: {source}")]
    Vision {
        path: PathBuf,
        #[source]
        source: VisionError,
    },
}

/// One stage's time and counts.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StageReport {
    pub seconds: f64,
    pub counts: BTreeMap<String, usize>,
}

/// What reading the bag did, stage by stage.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FieldRunReport {
    pub stages: BTreeMap<String, StageReport>,
    /// Files that ended early: where (last log time, ns) and why.
    pub stops: Vec<String>,
    /// The first keyframe's stamp (ns): keyframe stamps are absolute seconds.
    pub first_keyframe_ns: Option<u64>,
    /// The time the bag spans, first to last message (s).
    pub bag_duration_s: f64,
    pub origin: Option<GeoOrigin>,
}

impl FieldRunReport {
    /// Records stage `name`, begun at `start`, with its counts.
    pub fn stage(&mut self, name: &str, start: Instant, counts: &[(&str, usize)]) {
        self.stages.insert(
            name.to_string(),
            StageReport {
                seconds: start.elapsed().as_secs_f64(),
                counts: counts.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            },
        );
    }
}

/// A camera's calibration and the stamps (ns) of its frames.
#[derive(Clone, Debug, Default)]
struct CameraStreams {
    info: Option<(Intrinsics, String)>,
    color: Vec<u64>,
    depth: Vec<u64>,
}

/// Pass 1's harvest.
#[derive(Default)]
struct Small {
    tf: TransformTree,
    odom: Vec<OdomSample>,
    body_frame: Option<String>,
    imu: Vec<(f64, Vector3<f64>)>,
    imu_frame: Option<String>,
    accel_sd: Option<f64>,
    gnss: Vec<world::Fix>,
    front: CameraStreams,
    sides: Vec<CameraStreams>,
    /// Per side camera: (stamp ns, boxes with their track names), sorted.
    detections: Vec<Vec<(u64, Vec<(String, [f64; 4])>)>>,
    skipped: usize,
}

/// Reads `path` into measurements, the side cameras' boxes from `boxes`;
/// `progress(done, total)` follows the keyframes' frames through the second
/// pass.
pub fn read_field_run(
    path: &Path,
    options: &FieldRunOptions,
    mut boxes: BoxSource,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Measurements, FieldRunReport), FieldRunError> {
    let mut report = FieldRunReport::default();
    let t = Instant::now();
    let mut small = read_small(path, options, &mut boxes, &mut report)?;
    let vision_s: f64 = ["detector", "tracker"]
        .iter()
        .filter_map(|k| report.stages.get(*k))
        .map(|s| s.seconds)
        .sum();
    report.stage(
        "read",
        t,
        &[
            ("odometry", small.odom.len()),
            ("imu", small.imu.len()),
            ("gnss", small.gnss.len()),
            ("front_frames", small.front.color.len()),
            (
                "side_frames",
                small.sides.iter().map(|s| s.color.len()).sum(),
            ),
            (
                "detection_messages",
                small.detections.iter().map(Vec::len).sum(),
            ),
            ("undecodable", small.skipped),
        ],
    );
    // The detector's and tracker's time is theirs, not the read's.
    if let Some(read) = report.stages.get_mut("read") {
        read.seconds = (read.seconds - vision_s).max(0.0);
    }
    let rig = rig_of(path, &small, options)?;

    let t = Instant::now();
    let track = OdomTrack::new(std::mem::take(&mut small.odom));
    let candidates: Vec<u64> = small.detections[0]
        .iter()
        .map(|(t, _)| *t)
        .filter(|t| nearest(&small.sides[0].color, *t, options.sync_tolerance_s).is_some())
        .collect();
    let keyframes = choose_keyframes(&track, &candidates, &options.keyframes);
    if keyframes.len() < 2 {
        return Err(FieldRunError::Invalid {
            path: path.to_path_buf(),
            message: format!(
                "{} keyframes: the odometry covers {} of the {} side frames with detections",
                keyframes.len(),
                candidates
                    .iter()
                    .filter(|t| track.at(**t).is_some())
                    .count(),
                candidates.len()
            ),
        });
    }
    let odometry = odometry_steps(&track, &keyframes);
    let detections = keyframe_detections(
        &small,
        &keyframes,
        options.box_sigma_px,
        options.sync_tolerance_s,
    );
    report.first_keyframe_ns = keyframes.first().copied();
    report.stage(
        "keyframes",
        t,
        &[
            ("keyframes", keyframes.len()),
            ("detections", detections.len()),
        ],
    );

    let t = Instant::now();
    let stamps: Vec<f64> = keyframes.iter().map(|t| *t as f64 * 1e-9).collect();
    let window_s = median_gap(&stamps).clamp(0.02, 1.0);
    let gravity_options = GravityOptions {
        window_s,
        min_samples: 5,
        white_sd_mps2: small.accel_sd.unwrap_or(0.05),
        bias_sd_mps2: options.accel_bias_sd_mps2,
        gravity_mps2: 9.80665,
        max_dynamic_mps2: 1.0,
    };
    small.imu.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (gravity, skipped_windows) = gravity_observations(
        &small.imu,
        &stamps,
        &rig.body_from_imu.rotation,
        &gravity_options,
    );
    report.stage(
        "gravity",
        t,
        &[
            ("observations", gravity.len()),
            ("windows_skipped", skipped_windows.len()),
        ],
    );

    let t = Instant::now();
    let frames = read_frames(
        path,
        (&small, &rig),
        &keyframes,
        &detections,
        &gravity,
        options,
        progress,
    )?;
    report.stage(
        "frames",
        t,
        &[
            ("ground_planes", frames.ground.len()),
            ("planes_without_frame", frames.without_frame),
            ("planes_few_inliers", frames.few_inliers),
            ("planes_tilted", frames.tilted),
            ("side_frames", frames.side_frames),
            (
                "keypoints",
                frames.features.values().map(|f| f.points.len()).sum(),
            ),
            ("undecodable", frames.undecodable),
        ],
    );
    let t = Instant::now();
    let matches = frame_matches(&frames.features, keyframes.len(), rig.sides.len(), options);
    report.stage(
        "matches",
        t,
        &[
            ("frame_pairs", matches.len()),
            ("matches", matches.iter().map(|m| m.pairs.len()).sum()),
        ],
    );

    let t = Instant::now();
    let chain: Vec<SE3> = keyframes
        .iter()
        .filter_map(|k| track.at(*k).map(|(p, _)| p))
        .collect();
    let placed = world::place(&chain, &stamps, &small.gnss, &gravity, options.origin);
    report.origin = placed.origin;
    report.stage(
        "world",
        t,
        &[
            ("gnss_fixes", placed.gnss.len()),
            ("heading_fixes", placed.heading_fixes),
        ],
    );

    let (mut ground_planes, mut corn_lines): (Vec<_>, Vec<_>) = frames.ground.into_iter().unzip();
    // σ no smaller than the run's own frame-to-frame scatter.
    let front_mount = rig.front.body_from_camera().unwrap_or_else(SE3::identity);
    let a_from_b: Vec<Option<nalgebra::Rotation3<f64>>> = ground_planes
        .windows(2)
        .map(|w| {
            let (a, b) = (chain.get(w[0].keyframe)?, chain.get(w[1].keyframe)?);
            let cam_a = a.compose(&front_mount).rotation;
            let cam_b = b.compose(&front_mount).rotation;
            Some(nalgebra::Rotation3::from_matrix_unchecked(
                *cam_a.inverse().compose(&cam_b).matrix(),
            ))
        })
        .collect();
    if let Some((sigma_normal, sigma_line)) =
        planes::run_scatter(&ground_planes, &corn_lines, &a_from_b)
    {
        for g in &mut ground_planes {
            g.sigma_normal = g.sigma_normal.max(sigma_normal);
        }
        for l in &mut corn_lines {
            l.sigma = l.sigma.max(sigma_line);
        }
    }
    let m = Measurements {
        front: rig.front,
        sides: rig.sides,
        keyframe_stamps: stamps,
        first_pose: placed.first_pose,
        odometry,
        ground_planes,
        corn_lines,
        detections,
        matches,
        gnss: placed.gnss,
        gravity,
    };
    Ok((m, report))
}

/// The cameras and the IMU's mounting.
struct Rig {
    front: Camera,
    sides: Vec<Camera>,
    body_from_imu: SE3,
}

fn rig_of(path: &Path, small: &Small, options: &FieldRunOptions) -> Result<Rig, FieldRunError> {
    let topics = &options.topics;
    let body = small
        .body_frame
        .clone()
        .unwrap_or_else(|| "base_link".into());
    let invalid = |message: String| FieldRunError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    if small.tf.is_empty() {
        return Err(FieldRunError::MissingTopic {
            path: path.to_path_buf(),
            topic: topics.tf_static.clone(),
            what: "tf2_msgs/TFMessage with the sensors' mountings".into(),
        });
    }
    let camera = |name: &str, streams: &CameraStreams, info_topic: &str| {
        let (intrinsics, frame) =
            streams
                .info
                .clone()
                .ok_or_else(|| FieldRunError::MissingTopic {
                    path: path.to_path_buf(),
                    topic: info_topic.to_string(),
                    what: "sensor_msgs/CameraInfo".into(),
                })?;
        let mount = small.tf.lookup(&body, &frame).ok_or_else(|| {
            invalid(format!(
                "{}: no transform from '{body}' to '{frame}'",
                topics.tf_static
            ))
        })?;
        Ok::<Camera, FieldRunError>(Camera {
            name: name.to_string(),
            intrinsics,
            body_from_camera: PoseRecord::from(&mount),
        })
    };
    let front = camera("front", &small.front, &topics.front.info)?;
    let names = ["side", "side_left"];
    let sides = small
        .sides
        .iter()
        .zip(&topics.sides)
        .enumerate()
        .map(|(i, (s, t))| camera(names[i.min(1)], s, &t.info))
        .collect::<Result<Vec<_>, _>>()?;
    let imu_frame = small.imu_frame.clone().unwrap_or_default();
    let body_from_imu = small.tf.lookup(&body, &imu_frame).ok_or_else(|| {
        invalid(format!(
            "{}: no transform from '{body}' to the IMU's '{imu_frame}'",
            topics.tf_static
        ))
    })?;
    Ok(Rig {
        front,
        sides,
        body_from_imu,
    })
}

/// Pass 1: everything but the frames' pixels.
fn read_small(
    path: &Path,
    options: &FieldRunOptions,
    boxes: &mut BoxSource,
    report: &mut FieldRunReport,
) -> Result<Small, FieldRunError> {
    let topics = &options.topics;
    let n_sides = topics.sides.len();
    let mut small = Small {
        sides: vec![CameraStreams::default(); n_sides],
        detections: vec![Vec::new(); n_sides],
        ..Small::default()
    };
    let mut cameras: Vec<CameraVision> = match boxes {
        BoxSource::Topics => Vec::new(),
        BoxSource::Vision(v) => (0..n_sides)
            .map(|_| CameraVision::new(&v.options))
            .collect(),
    };
    let mut stream = BagStream::open(path)?;
    let mut span: Option<(u64, u64)> = None;
    for m in stream.by_ref() {
        span = Some(span.map_or((m.log_time, m.log_time), |(a, b)| {
            (a.min(m.log_time), b.max(m.log_time))
        }));
        let decoded = || cdr::decode(&m.type_name, &m.data);
        if m.topic == topics.tf_static {
            if let Some(Ok(Decoded::Tf(t))) = decoded() {
                small.tf.add(&t);
            }
        } else if m.topic == topics.odometry {
            match decoded() {
                Some(Ok(Decoded::Odometry(o))) => {
                    small.body_frame.get_or_insert(o.child_frame_id.clone());
                    if let Some(pose) = se3_of(&o.pose) {
                        let c = &o.pose_covariance;
                        // ROS orders (x, y, z, rot x, rot y, rot z); ours (ω, ρ).
                        small.odom.push(OdomSample {
                            t_ns: o.header.stamp.nanoseconds(),
                            pose,
                            variances: [c[21], c[28], c[35], c[0], c[7], c[14]],
                        });
                    }
                }
                _ => small.skipped += 1,
            }
        } else if m.topic == topics.imu {
            match decoded() {
                Some(Ok(Decoded::Imu(i))) => {
                    small.imu_frame.get_or_insert(i.header.frame_id.clone());
                    let var = i.linear_acceleration_covariance[0];
                    if small.accel_sd.is_none() && var > 0.0 {
                        small.accel_sd = Some(var.sqrt());
                    }
                    small.imu.push((
                        i.header.stamp.nanoseconds() as f64 * 1e-9,
                        Vector3::from(i.linear_acceleration),
                    ));
                }
                _ => small.skipped += 1,
            }
        } else if m.topic == topics.gnss {
            match decoded() {
                Some(Ok(Decoded::NavSatFix(f))) => small.gnss.extend(world::Fix::of(&f)),
                _ => small.skipped += 1,
            }
        } else if let (BoxSource::Topics, Some(c)) =
            (&boxes, topics.detections.iter().position(|t| *t == m.topic))
        {
            match decoded() {
                Some(Ok(Decoded::Detections(d))) if c < n_sides => {
                    let (header, boxes) = *d;
                    let boxes = boxes
                        .iter()
                        .filter(|b| b.size[0] > 0.0 && b.size[1] > 0.0)
                        .map(|b| {
                            let (cx, cy, w, h) = (b.center[0], b.center[1], b.size[0], b.size[1]);
                            (
                                b.id.clone(),
                                [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0],
                            )
                        })
                        .collect();
                    small.detections[c].push((header.stamp.nanoseconds(), boxes));
                }
                _ => small.skipped += 1,
            }
        } else {
            if let BoxSource::Vision(vision) = boxes {
                if let Some(c) = topics.sides.iter().position(|t| t.is_color(&m.topic)) {
                    cameras[c]
                        .frame(&m, vision)
                        .map_err(|source| FieldRunError::Vision {
                            path: path.to_path_buf(),
                            source,
                        })?;
                }
            }
            camera_message(&m, topics, &mut small);
        }
    }
    if !cameras.is_empty() {
        vision_stages(std::mem::take(&mut cameras), &mut small, report);
    }
    report.bag_duration_s = span.map_or(0.0, |(a, b)| (b - a) as f64 * 1e-9);
    report.stops = stream
        .stops()
        .iter()
        .map(|s| {
            format!(
                "{}: stopped after log time {} ns: {}",
                s.path.display(),
                s.last_log_time.map_or("(none)".into(), |t| t.to_string()),
                s.message
            )
        })
        .collect();
    for d in &mut small.detections {
        d.sort_by_key(|(t, _)| *t);
    }
    for s in small.sides.iter_mut().chain([&mut small.front]) {
        s.color.sort_unstable();
        s.depth.sort_unstable();
    }
    // Every required topic the bag lacks, named at once.
    let mut missing: Vec<String> = Vec::new();
    let mut need = |absent: bool, topic: &str, what: &str| {
        if absent {
            missing.push(format!("{topic} ({what})"));
        }
    };
    need(
        small.odom.is_empty(),
        &topics.odometry,
        "nav_msgs/Odometry; a bag without odometry cannot be mapped yet",
    );
    need(small.imu.is_empty(), &topics.imu, "sensor_msgs/Imu");
    need(
        small.front.color.is_empty(),
        &topics.front.color,
        "the front camera's colour frames",
    );
    need(
        small.front.depth.is_empty(),
        &topics.front.depth,
        "the front camera's aligned depth frames",
    );
    for (c, t) in topics.sides.iter().enumerate() {
        need(
            small.sides[c].color.is_empty(),
            &t.color,
            "the side camera's colour frames",
        );
        need(
            matches!(boxes, BoxSource::Topics) && small.detections[c].is_empty(),
            &topics.detections[c],
            "vision_msgs/Detection2DArray (or map with the detector)",
        );
    }
    if !missing.is_empty() {
        return Err(FieldRunError::MissingTopics {
            path: path.to_path_buf(),
            missing: missing.join(", "),
        });
    }
    Ok(small)
}

/// The side cameras' tracked boxes into `small.detections`, and the detector's
/// and tracker's stages (time and counts, summed over the cameras).
fn vision_stages(cameras: Vec<CameraVision>, small: &mut Small, report: &mut FieldRunReport) {
    let mut counts = vision::VisionCounts::default();
    let (mut tracks, mut kept, mut held_back) = (0, 0, 0);
    for (c, camera) in cameras.into_iter().enumerate() {
        let (frames, tracked, n) = camera.finish();
        small.detections[c] = frames;
        tracks += tracked.tracks();
        kept += tracked.boxes();
        held_back += tracked.held_back;
        counts.frames += n.frames;
        counts.detected_frames += n.detected_frames;
        counts.boxes += n.boxes;
        counts.undecodable += n.undecodable;
        counts.out_of_order += n.out_of_order;
        counts.decode_s += n.decode_s;
        counts.detect_s += n.detect_s;
        counts.track_s += n.track_s;
    }
    let stage = |seconds: f64, counts: &[(&str, usize)]| StageReport {
        seconds,
        counts: counts.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
    };
    report.stages.insert(
        "detector".into(),
        stage(
            counts.decode_s + counts.detect_s,
            &[
                ("side_frames", counts.frames),
                ("detected_frames", counts.detected_frames),
                ("boxes", counts.boxes),
                ("undecodable", counts.undecodable),
                ("out_of_order", counts.out_of_order),
                // Of the stage's time, the frames' decoding (the rest is the
                // detector's, pre- and post-processing included).
                ("decode_ms", (counts.decode_s * 1e3).round() as usize),
            ],
        ),
    );
    report.stages.insert(
        "tracker".into(),
        stage(
            counts.track_s,
            &[
                ("tracks", tracks),
                ("boxes", kept),
                ("boxes_of_unconfirmed_tracks", held_back),
            ],
        ),
    );
}

/// Camera info and frame stamps of the front and side cameras.
fn camera_message(m: &BagMessage, topics: &Topics, small: &mut Small) {
    let cameras = std::iter::once((&topics.front, &mut small.front))
        .chain(topics.sides.iter().zip(small.sides.iter_mut()));
    for (t, streams) in cameras {
        if m.topic == t.info {
            if streams.info.is_none() {
                match cdr::decode(&m.type_name, &m.data) {
                    Some(Ok(Decoded::CameraInfo(info))) => {
                        if let Ok(k) = intrinsics_of(&info) {
                            streams.info = Some((k, info.header.frame_id.clone()));
                        }
                    }
                    _ => small.skipped += 1,
                }
            }
        } else if t.is_color(&m.topic) || t.is_depth(&m.topic) {
            match cdr::decode_header(&m.data) {
                Ok(h) if t.is_color(&m.topic) => streams.color.push(h.stamp.nanoseconds()),
                Ok(h) => streams.depth.push(h.stamp.nanoseconds()),
                Err(_) => small.skipped += 1,
            }
        } else {
            continue;
        }
        return;
    }
}

/// The stamp in `sorted` nearest `t`, within `tolerance_s`.
fn nearest(sorted: &[u64], t: u64, tolerance_s: f64) -> Option<u64> {
    let i = sorted.partition_point(|s| *s < t);
    let best = [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|j| sorted.get(j))
        .min_by_key(|s| s.abs_diff(t))?;
    ((best.abs_diff(t) as f64) * 1e-9 <= tolerance_s).then_some(*best)
}

fn median_gap(stamps: &[f64]) -> f64 {
    let mut gaps: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
    if gaps.is_empty() {
        return 0.1;
    }
    gaps.sort_by(f64::total_cmp);
    gaps[gaps.len() / 2]
}

/// The boxes at each keyframe, numbered in keyframe, camera and message order;
/// track names become numbers in order of first appearance per camera.
fn keyframe_detections(
    small: &Small,
    keyframes: &[u64],
    sigma_px: f64,
    tolerance_s: f64,
) -> Vec<Detection> {
    let mut out = Vec::new();
    let stamps_of: Vec<Vec<u64>> = small
        .detections
        .iter()
        .map(|m| m.iter().map(|(s, _)| *s).collect())
        .collect();
    let mut track_numbers: Vec<BTreeMap<String, u64>> =
        vec![BTreeMap::new(); small.detections.len()];
    for (k, t) in keyframes.iter().enumerate() {
        for (camera, messages) in small.detections.iter().enumerate() {
            // The first side camera's keyframes are its own stamps; another
            // camera's frame is the one within the synchronisation tolerance.
            let stamps = &stamps_of[camera];
            let Some(i) =
                nearest(stamps, *t, tolerance_s).and_then(|s| stamps.binary_search(&s).ok())
            else {
                continue;
            };
            for (name, bbox) in &messages[i].1 {
                let numbers = &mut track_numbers[camera];
                let next = numbers.len() as u64;
                let track = name
                    .parse::<u64>()
                    .unwrap_or_else(|_| *numbers.entry(name.clone()).or_insert(next));
                out.push(Detection {
                    id: out.len(),
                    keyframe: k,
                    camera,
                    track,
                    bbox: *bbox,
                    sigma_px,
                });
            }
        }
    }
    out
}

/// Pass 2's harvest.
#[derive(Default)]
struct Frames {
    ground: Vec<(
        crate::frontend::observations::GroundPlaneObservation,
        crate::frontend::observations::CornLineObservation,
    )>,
    without_frame: usize,
    few_inliers: usize,
    tilted: usize,
    side_frames: usize,
    undecodable: usize,
    /// (camera, keyframe, track) → the features in that box.
    features: BTreeMap<(usize, usize, u64), BoxFeatures>,
}

/// Pass 2: the frames synchronised with the keyframes.
fn read_frames(
    path: &Path,
    (small, rig): (&Small, &Rig),
    keyframes: &[u64],
    detections: &[Detection],
    gravity: &[crate::frontend::observations::GravityObservation],
    options: &FieldRunOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Frames, FieldRunError> {
    let topics = &options.topics;
    let tol = options.sync_tolerance_s;
    // Frame stamp → the keyframes it serves.
    let mut front_color: BTreeMap<u64, usize> = BTreeMap::new();
    let mut front_depth: BTreeMap<u64, usize> = BTreeMap::new();
    let mut side_color: Vec<BTreeMap<u64, Vec<usize>>> = vec![BTreeMap::new(); rig.sides.len()];
    let mut frames = Frames::default();
    for (k, t) in keyframes.iter().enumerate() {
        match (
            nearest(&small.front.color, *t, tol),
            nearest(&small.front.depth, *t, tol),
        ) {
            (Some(c), Some(d)) => {
                front_color.insert(c, k);
                front_depth.insert(d, k);
            }
            _ => frames.without_frame += 1,
        }
        for (c, s) in small.sides.iter().enumerate() {
            if let Some(s) = nearest(&s.color, *t, tol) {
                side_color[c].entry(s).or_default().push(k);
            }
        }
    }
    let mut boxes_at: BTreeMap<(usize, usize), Vec<(u64, [f64; 4])>> = BTreeMap::new();
    for d in detections {
        boxes_at
            .entry((d.camera, d.keyframe))
            .or_default()
            .push((d.track, d.bbox));
    }
    let up_of: BTreeMap<usize, Vector3<f64>> = gravity.iter().map(|g| (g.keyframe, g.up)).collect();
    let front_from_body = rig
        .front
        .body_from_camera()
        .map(|m| m.rotation.inverse())
        .unwrap_or_else(crate::graph::SO3::identity);
    let opencv_error = |e: opencv::Error| FieldRunError::OpenCv {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut sift =
        SiftExtractor::new(options.sift_per_box, options.sift_contrast).map_err(opencv_error)?;
    // A front colour frame waits here for its depth frame (and vice versa).
    let mut pending_color: BTreeMap<usize, image::ColorFrame> = BTreeMap::new();
    let mut pending_depth: BTreeMap<usize, image::DepthFrame> = BTreeMap::new();
    let total = front_color.len() + side_color.iter().map(BTreeMap::len).sum::<usize>();
    let mut done = 0;
    for m in BagStream::open(path)? {
        let is_front_color = topics.front.is_color(&m.topic);
        let is_front_depth = topics.front.is_depth(&m.topic);
        let side = topics.sides.iter().position(|t| t.is_color(&m.topic));
        if !is_front_color && !is_front_depth && side.is_none() {
            continue;
        }
        let Ok(header) = cdr::decode_header(&m.data) else {
            continue;
        };
        let t = header.stamp.nanoseconds();
        let wanted = if is_front_color {
            front_color.contains_key(&t)
        } else if is_front_depth {
            front_depth.contains_key(&t)
        } else {
            side.is_some_and(|c| side_color[c].contains_key(&t))
        };
        if !wanted {
            continue;
        }
        if !is_front_depth {
            done += 1;
            progress(done, total);
        }
        let Some(Ok(Decoded::Image(img))) = cdr::decode(&m.type_name, &m.data) else {
            frames.undecodable += 1;
            continue;
        };
        if is_front_color || is_front_depth {
            let k = if is_front_color {
                front_color[&t]
            } else {
                front_depth[&t]
            };
            if is_front_color {
                match image::decode_color(&img) {
                    Ok(f) => {
                        pending_color.insert(k, f);
                    }
                    Err(_) => frames.undecodable += 1,
                }
            } else {
                match image::decode_depth(&img) {
                    Ok(f) => {
                        pending_depth.insert(k, f);
                    }
                    Err(_) => frames.undecodable += 1,
                }
            }
            if let (Some(c), Some(d)) = (pending_color.get(&k), pending_depth.get(&k)) {
                let k_intr = &rig.front.intrinsics;
                let sized = |w: u32, h: u32| w == k_intr.width && h == k_intr.height;
                if sized(c.width, c.height) && sized(d.width, d.height) {
                    let up = up_of.get(&k).map(|u| front_from_body.act(u));
                    match fit_ground(&c.rgb, &d.mm, k_intr, &options.ground) {
                        None => frames.few_inliers += 1,
                        Some(fit) => match planes::observe(k, &fit, up.as_ref(), &options.gate) {
                            Ok(obs) => frames.ground.push(obs),
                            Err(planes::Dropped::FewInliers) => frames.few_inliers += 1,
                            Err(planes::Dropped::Tilted) => frames.tilted += 1,
                        },
                    }
                } else {
                    frames.undecodable += 1;
                }
                pending_color.remove(&k);
                pending_depth.remove(&k);
            }
        } else if let Some(c) = side {
            let Ok(frame) = image::decode_color(&img) else {
                frames.undecodable += 1;
                continue;
            };
            frames.side_frames += 1;
            let grey = crate::frontend::tracking::grey_of(&frame.rgb);
            for &k in &side_color[c][&t] {
                let Some(boxes) = boxes_at.get(&(c, k)) else {
                    continue;
                };
                let rects: Vec<[f64; 4]> = boxes.iter().map(|b| b.1).collect();
                let found = sift
                    .in_boxes(&grey, frame.width, frame.height, &rects)
                    .map_err(opencv_error)?;
                for ((track, _), f) in boxes.iter().zip(found) {
                    frames.features.insert((c, k, *track), f);
                }
            }
        }
    }
    frames.ground.sort_by_key(|(g, _)| g.keyframe);
    Ok(frames)
}

/// Matches between the keyframes `frame_gaps` apart of each side camera, over
/// the tracks boxed in both.
fn frame_matches(
    features: &BTreeMap<(usize, usize, u64), BoxFeatures>,
    keyframes: usize,
    sides: usize,
    options: &FieldRunOptions,
) -> Vec<FrameMatches> {
    let mut out = Vec::new();
    for camera in 0..sides {
        for a in 0..keyframes {
            for gap in &options.frame_gaps {
                let b = a + gap;
                if b >= keyframes {
                    continue;
                }
                let mut pairs = Vec::new();
                for ((_, _, track), fa) in features.range((camera, a, 0)..=(camera, a, u64::MAX)) {
                    let Some(fb) = features.get(&(camera, b, *track)) else {
                        continue;
                    };
                    for (i, j) in match_features(fa, fb, options.sift_ratio) {
                        let (p, q) = (fa.points[i], fb.points[j]);
                        pairs.push([p[0], p[1], q[0], q[1]].map(f64::from));
                    }
                }
                if !pairs.is_empty() {
                    out.push(FrameMatches {
                        camera,
                        frame_a: a,
                        frame_b: b,
                        pairs,
                    });
                }
            }
        }
    }
    out
}
