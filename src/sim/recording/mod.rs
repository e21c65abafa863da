//! A rendered field run written as a real ROS 2 bag (`RUN/bag/`, a rosbag2
//! folder with one MCAP file), with the topics of DESIGN.md "Field-run format":
//! for each camera (front, side [, side_left], back) colour, aligned depth and
//! camera info at `fps`; `/back/imu` at the IMU rate; `/odom` (the drifting
//! odometry the graph was built from) at the keyframes; the simulated detector's
//! boxes and track IDs on `/side/detections` at every side frame; `/gnss/fix` at
//! the headlands; `/tf_static` once; and the visible part of every stalk as
//! `/truth/side/detections` on every side frame.
//!
//! - [`messages`]: topic names, stamps and the message values;
//! - [`encode`]: JPEG colour and compressedDepth PNG;
//! - [`coco`]: the side frames as a COCO detection dataset.
//!
//! Frames are rendered and encoded in parallel a chunk at a time, then written
//! in time order, interleaved with the small messages, so the bag is the same
//! whatever the thread count.

pub mod coco;
pub mod encode;
pub mod messages;

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::bag::cdr;
use crate::bag::writer::{BagWriter, TopicHandle};
use crate::bag::BagError;
use crate::graph::camera::Intrinsics;
use crate::graph::io::PoseRecord;
use crate::graph::SE3;
use crate::sim::render::{visible_boxes, RenderScene, View};
use crate::sim::rover::{RoverPath, Trajectory};
use crate::sim::sensors::{detector, imu, rig::Rig};
use crate::sim::{Scene, SimError, SimulatedRun, TrueDetection, TrueFrame};
use messages::{stamp_ns, CameraTopics};

/// How a run is recorded.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordOptions {
    /// Camera frame rate (Hz).
    pub fps: f64,
    /// CompressedImage (JPEG colour, PNG depth) rather than raw Image messages.
    pub compressed: bool,
    pub jpeg_quality: u8,
    /// Also write the side frames as a COCO dataset here.
    pub coco: Option<PathBuf>,
    /// Truth boxes smaller than this many visible pixels are left out.
    pub min_box_pixels: u32,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            fps: 30.0,
            compressed: true,
            jpeg_quality: 90,
            coco: None,
            min_box_pixels: 20,
        }
    }
}

/// What was written.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RecordSummary {
    pub frames: usize,
    pub camera_frames: usize,
    pub messages: u64,
    pub bag_bytes: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error("{camera} frame at {t:.3} s: {error}")]
    Encode {
        camera: String,
        t: f64,
        error: encode::EncodeError,
    },
    #[error("{path}: {error}")]
    Coco {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("the frame rate must be positive and finite, got {0}")]
    FrameRate(f64),
}

/// Frames rendered and encoded together before they are written: large enough
/// that the cores rarely idle at a chunk's end waiting for its last frame.
const CHUNK_FRAMES: usize = 32;

/// The frame times (s) of a run at `fps`: every 1/fps from 0 to the last keyframe.
pub fn frame_times(run: &SimulatedRun, fps: f64) -> Vec<f64> {
    let duration = run
        .measurements
        .keyframe_stamps
        .last()
        .copied()
        .unwrap_or(0.0);
    let count = (duration * fps + 1e-9).floor().max(0.0) as usize + 1;
    (0..count).map(|i| i as f64 / fps).collect()
}

/// The true body pose at every frame of `run` at `fps`, in the world frame of
/// its truth (after `run.offset`).
pub fn true_frames(run: &SimulatedRun, seed: u64, fps: f64) -> Result<Vec<TrueFrame>, RecordError> {
    if !(fps > 0.0 && fps.is_finite()) {
        return Err(RecordError::FrameRate(fps));
    }
    let scene = Scene::build(&run.scenario, seed)?;
    let path = RoverPath::new(&run.scenario, &scene, seed)?;
    let offset = nalgebra::Vector3::from(run.scenario.run.offset);
    Ok(frame_times(run, fps)
        .into_iter()
        .map(|t| {
            let pose = path.pose_at(t);
            let shifted = SE3::new(pose.rotation, pose.translation + offset);
            TrueFrame {
                stamp_ns: stamp_ns(t),
                world_from_body: PoseRecord::from(&shifted),
            }
        })
        .collect())
}

/// The simulated detector and tracker on every side frame at `frame_times`, as
/// a detector running at the camera's rate would publish them on
/// `/<side>/detections`, with the true stalk of each box (for the truth only).
pub fn frame_detections(
    run: &SimulatedRun,
    seed: u64,
    frame_times: &[f64],
) -> Result<Vec<TrueDetection>, RecordError> {
    let scene = Scene::build(&run.scenario, seed)?;
    let path = RoverPath::new(&run.scenario, &scene, seed)?;
    let rig = Rig::new(&run.scenario)?;
    // The detector's episodes (miss bursts, leaf occlusions, the gap that breaks
    // a track) are counted in keyframes; at the camera's rate they keep their
    // length in time, so a faster camera does not break tracks more often.
    let mut scenario = run.scenario.clone();
    let fps = match frame_times {
        [a, b, ..] if b > a => 1.0 / (b - a),
        _ => scenario.run.keyframe_rate_hz,
    };
    let per_keyframe = (fps / scenario.run.keyframe_rate_hz).max(1e-9);
    let d = &mut scenario.detector;
    d.miss_burst_frames *= per_keyframe;
    d.occlusion_frames *= per_keyframe;
    d.track_break_frames = (f64::from(d.track_break_frames) * per_keyframe).round() as u32;
    let frames = Trajectory {
        stamps: frame_times.to_vec(),
        world_from_body: frame_times.iter().map(|t| path.pose_at(*t)).collect(),
    };
    let detected = detector::simulate(&scenario, &scene, &frames, &rig, seed);
    Ok(detected
        .detections
        .iter()
        .map(|d| TrueDetection {
            stamp_ns: stamp_ns(frame_times[d.keyframe]),
            camera: d.camera,
            track: d.track,
            bbox: d.bbox,
            stalk: detected.labels.get(d.id).copied().flatten(),
        })
        .collect())
}

/// One camera of the rig as the recorder uses it.
struct RigCamera {
    topics: CameraTopics,
    intrinsics: Intrinsics,
    body_from_camera: SE3,
    /// Index into the run's side cameras, for detections.
    side: Option<usize>,
    truth_topic: Option<TopicHandle>,
    handles: [TopicHandle; 3],
}

/// A camera frame, encoded.
struct Encoded {
    color: Vec<u8>,
    depth: Vec<u8>,
    /// The side frame's JPEG when a COCO folder is written.
    coco_jpeg: Option<Vec<u8>>,
    boxes: Vec<coco::LabelledBox>,
}

/// Renders `run` (simulated with `seed`) into the rosbag2 folder `bag_dir`;
/// `progress(done, total)` is called after each chunk of frames.
pub fn record(
    run: &SimulatedRun,
    seed: u64,
    bag_dir: &Path,
    options: &RecordOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RecordSummary, RecordError> {
    if !(options.fps > 0.0 && options.fps.is_finite()) {
        return Err(RecordError::FrameRate(options.fps));
    }
    let scenario = &run.scenario;
    let scene = Scene::build(scenario, seed)?;
    let path = RoverPath::new(scenario, &scene, seed)?;
    let rig = Rig::new(scenario)?;
    let renderer = RenderScene::new(&scene, &scenario.render, seed)?;
    let mut writer = BagWriter::create(bag_dir)?;
    let mut coco = match &options.coco {
        Some(dir) => Some(
            coco::CocoWriter::create(dir).map_err(|error| RecordError::Coco {
                path: dir.clone(),
                error,
            })?,
        ),
        None => None,
    };

    let cameras = rig_cameras(&rig, options.compressed, &mut writer)?;
    let times = frame_times(run, options.fps);
    let mut small = small_messages(run, seed, (&rig, &path), &times, &cameras, &mut writer)?;
    small.sort_by_key(|m| (m.0, m.1));

    let mut sink = Sink {
        writer: &mut writer,
        coco: coco.as_mut(),
        small: &small,
        next_small: 0,
        messages: 0,
        cameras: &cameras,
        options,
    };
    let render_chunk = |chunk_index: usize| -> Vec<Result<Encoded, RecordError>> {
        let first = chunk_index * CHUNK_FRAMES;
        let chunk = &times[first..(first + CHUNK_FRAMES).min(times.len())];
        let jobs: Vec<(usize, usize)> = (0..chunk.len())
            .flat_map(|f| (0..cameras.len()).map(move |c| (f, c)))
            .collect();
        jobs.par_iter()
            .map(|&(f, c)| {
                render_one(
                    &renderer,
                    &path,
                    &cameras[c],
                    first + f,
                    chunk[f],
                    seed,
                    options,
                )
            })
            .collect()
    };
    // A pipeline: chunk k is written (one thread, serial) while chunk k + 1 is
    // rendered, so the writer's zstd and I/O do not leave a core idle. The
    // bytes written are the same, in the same order.
    let chunks = times.len().div_ceil(CHUNK_FRAMES);
    let mut pending: Option<(usize, Vec<Result<Encoded, RecordError>>)> = None;
    for chunk_index in 0..=chunks {
        let (written, rendered) = rayon::join(
            || match pending.take() {
                Some((k, encoded)) => sink.write_chunk(&times, k, encoded),
                None => Ok(()),
            },
            || (chunk_index < chunks).then(|| render_chunk(chunk_index)),
        );
        written?;
        if chunk_index > 0 {
            progress((chunk_index * CHUNK_FRAMES).min(times.len()), times.len());
        }
        pending = rendered.map(|encoded| (chunk_index, encoded));
    }
    let (next_small, mut messages) = (sink.next_small, sink.messages);
    for (t, _, handle, data) in &small[next_small..] {
        writer.write(*handle, *t, data)?;
        messages += 1;
    }
    writer.finish()?;
    let bag_bytes = std::fs::metadata(bag_dir.join("bag_0.mcap"))
        .map(|m| m.len())
        .unwrap_or(0);
    if let Some(coco) = coco {
        coco.finish().map_err(|error| RecordError::Coco {
            path: options.coco.clone().unwrap_or_default(),
            error,
        })?;
    }
    Ok(RecordSummary {
        frames: times.len(),
        camera_frames: times.len() * cameras.len(),
        messages,
        bag_bytes,
    })
}

fn rig_cameras(
    rig: &Rig,
    compressed: bool,
    writer: &mut BagWriter,
) -> Result<Vec<RigCamera>, BagError> {
    let image_type = if compressed {
        "sensor_msgs/msg/CompressedImage"
    } else {
        "sensor_msgs/msg/Image"
    };
    let mut mounts = vec![(&rig.front, &rig.body_from_front, None)];
    for (i, (camera, pose)) in rig.sides.iter().zip(&rig.body_from_sides).enumerate() {
        mounts.push((camera, pose, Some(i)));
    }
    mounts.push((&rig.back, &rig.body_from_back, None));
    let mut cameras = Vec::new();
    for (camera, pose, side) in mounts {
        let topics = CameraTopics::new(&camera.name, compressed);
        let handles = [
            writer.add_topic(&topics.color, image_type)?,
            writer.add_topic(&topics.depth, image_type)?,
            writer.add_topic(&topics.info, "sensor_msgs/msg/CameraInfo")?,
        ];
        let truth_topic = match side {
            Some(_) => Some(writer.add_topic(
                &format!("/truth/{}/detections", camera.name),
                "vision_msgs/msg/Detection2DArray",
            )?),
            None => None,
        };
        cameras.push(RigCamera {
            topics,
            intrinsics: camera.intrinsics,
            body_from_camera: *pose,
            side,
            truth_topic,
            handles,
        });
    }
    Ok(cameras)
}

/// Where rendered chunks go: the bag (camera messages interleaved with the small
/// messages by time) and the COCO folder.
struct Sink<'a> {
    writer: &'a mut BagWriter,
    coco: Option<&'a mut coco::CocoWriter>,
    small: &'a [Small],
    next_small: usize,
    messages: u64,
    cameras: &'a [RigCamera],
    options: &'a RecordOptions,
}

impl Sink<'_> {
    /// Writes chunk `chunk_index` of `times`, rendered as `encoded` (frame-major).
    fn write_chunk(
        &mut self,
        times: &[f64],
        chunk_index: usize,
        encoded: Vec<Result<Encoded, RecordError>>,
    ) -> Result<(), RecordError> {
        let first = chunk_index * CHUNK_FRAMES;
        let n = self.cameras.len();
        for (k, result) in encoded.into_iter().enumerate() {
            let (f, c) = (k / n, k % n);
            let t_ns = stamp_ns(times[first + f]);
            while self.next_small < self.small.len() && self.small[self.next_small].0 <= t_ns {
                let (t, _, handle, data) = &self.small[self.next_small];
                self.writer.write(*handle, *t, data)?;
                self.messages += 1;
                self.next_small += 1;
            }
            let out = result?;
            let camera = &self.cameras[c];
            let info = messages::camera_info(t_ns, &camera.topics.frame_id, &camera.intrinsics);
            self.writer
                .write(camera.handles[2], t_ns, &cdr::encode_camera_info(&info))?;
            self.writer.write(camera.handles[0], t_ns, &out.color)?;
            self.writer.write(camera.handles[1], t_ns, &out.depth)?;
            self.messages += 3;
            if let Some(topic) = camera.truth_topic {
                let detections: Vec<cdr::Detection2D> = out
                    .boxes
                    .iter()
                    .map(|b| {
                        let id = b.stalk_id.to_string();
                        messages::detection(t_ns, &camera.topics.frame_id, &b.bbox, 1.0, id)
                    })
                    .collect();
                let header = messages::array_header(t_ns, &camera.topics.frame_id);
                self.writer
                    .write(topic, t_ns, &cdr::encode_detections(&header, &detections))?;
                self.messages += 1;
                if let (Some(coco), Some(jpeg)) = (self.coco.as_mut(), &out.coco_jpeg) {
                    let k = &camera.intrinsics;
                    coco.add(t_ns, k.width, k.height, jpeg, &out.boxes)
                        .map_err(|error| RecordError::Coco {
                            path: self.options.coco.clone().unwrap_or_default(),
                            error,
                        })?;
                }
            }
        }
        Ok(())
    }
}

/// Renders and encodes one camera frame.
fn render_one(
    renderer: &RenderScene,
    path: &RoverPath,
    camera: &RigCamera,
    frame: usize,
    t: f64,
    seed: u64,
    options: &RecordOptions,
) -> Result<Encoded, RecordError> {
    let view = View {
        intrinsics: camera.intrinsics,
        world_from_camera: path.pose_at(t).compose(&camera.body_from_camera),
        time_s: t,
        noise_seed: noise_seed(seed, frame, &camera.topics.name),
    };
    let image = renderer.render(&view);
    let boxes = if camera.side.is_some() {
        visible_boxes(&image, options.min_box_pixels)
            .into_iter()
            .map(|b| coco::LabelledBox {
                stalk_id: b.stalk_id,
                bbox: [b.x_min, b.y_min, b.x_max, b.y_max],
                pixels: b.pixels,
            })
            .collect()
    } else {
        Vec::new()
    };
    let (w, h) = (image.width, image.height);
    let t_ns = stamp_ns(t);
    let frame_id = &camera.topics.frame_id;
    let fail = |error| RecordError::Encode {
        camera: camera.topics.name.clone(),
        t,
        error,
    };
    let header = messages::array_header(t_ns, frame_id);
    let wants_coco = options.coco.is_some() && camera.side.is_some();
    if options.compressed {
        let jpeg = encode::jpeg(&image.rgb, w, h, options.jpeg_quality).map_err(fail)?;
        let coco_jpeg = wants_coco.then(|| jpeg.clone());
        let depth = encode::compressed_depth(&image.depth_mm, w, h).map_err(fail)?;
        let color = cdr::encode_compressed_image(&cdr::Image {
            header: header.clone(),
            height: 0,
            width: 0,
            encoding: String::new(),
            is_bigendian: false,
            step: 0,
            format: encode::JPEG_FORMAT.to_string(),
            data: jpeg,
        });
        let depth = cdr::encode_compressed_image(&cdr::Image {
            header,
            height: 0,
            width: 0,
            encoding: String::new(),
            is_bigendian: false,
            step: 0,
            format: encode::DEPTH_FORMAT.to_string(),
            data: depth,
        });
        Ok(Encoded {
            color,
            depth,
            coco_jpeg,
            boxes,
        })
    } else {
        let coco_jpeg = if wants_coco {
            Some(encode::jpeg(&image.rgb, w, h, options.jpeg_quality).map_err(fail)?)
        } else {
            None
        };
        let color = cdr::encode_image(&cdr::Image {
            header: header.clone(),
            height: h,
            width: w,
            encoding: "rgb8".to_string(),
            is_bigendian: false,
            step: w * 3,
            format: String::new(),
            data: image.rgb,
        });
        let depth = cdr::encode_image(&cdr::Image {
            header,
            height: h,
            width: w,
            encoding: "16UC1".to_string(),
            is_bigendian: false,
            step: w * 2,
            format: String::new(),
            data: image
                .depth_mm
                .iter()
                .flat_map(|d| d.to_le_bytes())
                .collect(),
        });
        Ok(Encoded {
            color,
            depth,
            coco_jpeg,
            boxes,
        })
    }
}

/// A per-frame, per-camera noise seed (splitmix64 of its parts).
fn noise_seed(seed: u64, frame: usize, camera: &str) -> u64 {
    let mut h = seed ^ (frame as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    for b in camera.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x1000_0000_01B3);
    }
    h ^= h >> 30;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 27;
    h = h.wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^ (h >> 31)
}

/// Message = (ROS ns, order within a stamp, topic, CDR bytes).
type Small = (u64, u8, TopicHandle, Vec<u8>);

/// Every message that is not a camera frame, unsorted.
fn small_messages(
    run: &SimulatedRun,
    seed: u64,
    (rig, path): (&Rig, &RoverPath),
    frame_times: &[f64],
    cameras: &[RigCamera],
    writer: &mut BagWriter,
) -> Result<Vec<Small>, RecordError> {
    let s = &run.scenario;
    let m = &run.measurements;
    let mut out: Vec<Small> = Vec::new();

    let tf = writer.add_topic("/tf_static", "tf2_msgs/msg/TFMessage")?;
    let t0 = stamp_ns(0.0);
    let mut transforms: Vec<cdr::TransformStamped> = cameras
        .iter()
        .map(|c| {
            messages::transform(
                t0,
                messages::BODY_FRAME,
                &c.topics.frame_id,
                &c.body_from_camera,
            )
        })
        .collect();
    transforms.push(messages::transform(
        t0,
        messages::BODY_FRAME,
        messages::IMU_FRAME,
        &rig.body_from_back,
    ));
    transforms.push(messages::transform(
        t0,
        messages::BODY_FRAME,
        messages::GNSS_FRAME,
        &SE3::identity(),
    ));
    out.push((t0, 0, tf, cdr::encode_tf(&transforms)));

    let imu_topic = writer.add_topic("/back/imu", "sensor_msgs/msg/Imu")?;
    let duration = m.keyframe_stamps.last().copied().unwrap_or(0.0);
    let (gyro_sd, accel_sd) = (
        s.imu.gyro_noise_density * s.imu.rate_hz.sqrt(),
        s.imu.accel_noise_density * s.imu.rate_hz.sqrt(),
    );
    for sample in imu::simulate(s, path, &rig.body_from_back, duration, seed) {
        let msg = messages::imu(&sample, gyro_sd, accel_sd);
        out.push((stamp_ns(sample.t), 1, imu_topic, cdr::encode_imu(&msg)));
    }

    let odom_topic = writer.add_topic("/odom", "nav_msgs/msg/Odometry")?;
    let mut odom_from_body = SE3::identity();
    let mut variances = [0.0; 6];
    out.push((
        stamp_ns(0.0),
        2,
        odom_topic,
        cdr::encode_odometry(&messages::odometry(
            stamp_ns(0.0),
            &odom_from_body,
            [0.0; 6],
            &variances,
        )),
    ));
    for step in &m.odometry {
        let Some(relative) = step.relative.to_se3() else {
            continue;
        };
        let (t_from, t_to) = (m.keyframe_stamps[step.from], m.keyframe_stamps[step.to]);
        let dt = (t_to - t_from).max(1e-9);
        odom_from_body = odom_from_body.compose(&relative);
        for (v, sigma) in variances.iter_mut().zip(&step.sigmas) {
            *v += sigma * sigma;
        }
        let xi = relative.log();
        let twist = [
            relative.translation.x / dt,
            relative.translation.y / dt,
            relative.translation.z / dt,
            xi[0] / dt,
            xi[1] / dt,
            xi[2] / dt,
        ];
        let t = stamp_ns(t_to);
        let msg = messages::odometry(t, &odom_from_body, twist, &variances);
        out.push((t, 2, odom_topic, cdr::encode_odometry(&msg)));
    }

    if !m.gnss.is_empty() {
        let topic = writer.add_topic("/gnss/fix", "sensor_msgs/msg/NavSatFix")?;
        for fix in &m.gnss {
            let t = stamp_ns(m.keyframe_stamps[fix.keyframe]);
            let msg = messages::nav_sat_fix(t, &run.truth.origin, &fix.position, fix.sigma);
            out.push((t, 3, topic, cdr::encode_nav_sat_fix(&msg)));
        }
    }

    let detected = frame_detections(run, seed, frame_times)?;
    for camera in cameras {
        let Some(side) = camera.side else { continue };
        let topic = writer.add_topic(
            &format!("/{}/detections", camera.topics.name),
            "vision_msgs/msg/Detection2DArray",
        )?;
        let frame_id = &camera.topics.frame_id;
        for stamp in frame_times {
            let t = stamp_ns(*stamp);
            let detections: Vec<cdr::Detection2D> = detected
                .iter()
                .filter(|d| d.stamp_ns == t && d.camera == side)
                .map(|d| messages::detection(t, frame_id, &d.bbox, 1.0, d.track.to_string()))
                .collect();
            let header = messages::array_header(t, frame_id);
            out.push((t, 4, topic, cdr::encode_detections(&header, &detections)));
        }
    }
    Ok(out)
}
