//! The detector over one camera's frames of a bag, in stamp order.
//!
//! Frame `i` (0-based, by header stamp) is COCO image id `i + 1`, the id that
//! `simulate --render --export-coco` gives the same side frame, so a bag's
//! detections score against its run's export.

use std::path::Path;
use std::time::Instant;

use crate::bag::cdr::{self, Decoded};
use crate::bag::image::{self, ColorFrame};
use crate::bag::stream::BagStream;
use crate::bag::BagError;
use crate::frontend::field_run::topics::CameraTopics;

use super::{Detection, Detector, DetectorError};

/// One frame's detections.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameDetections {
    pub stamp_ns: u64,
    pub width: u32,
    pub height: u32,
    /// `None` where the frame could not be decoded.
    pub detections: Option<Vec<Detection>>,
}

/// What a pass over a bag found, with its cost.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FramesReport {
    pub frames: Vec<FrameDetections>,
    pub undecodable: usize,
    /// Seconds spent reading and decoding the frames, and in the detector
    /// (pre- and post-processing included).
    pub decode_s: f64,
    pub detect_s: f64,
}

/// Why a bag could not be run through the detector.
#[derive(Debug, thiserror::Error)]
pub enum FramesError {
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error(transparent)]
    Detector(#[from] DetectorError),
    #[error("{}: no frames on {topic} (or {topic}/compressed)", path.display())]
    NoFrames {
        path: std::path::PathBuf,
        topic: String,
    },
}

/// One colour frame of a bag: its header stamp (the log time where the
/// message does not decode) and the decoded image or why it is not one.
pub struct BagFrame {
    pub stamp_ns: u64,
    pub frame: Result<ColorFrame, image::ImageError>,
}

/// The colour frames of `camera` in the bag at `path`, in log order, decoded
/// one at a time.
pub fn color_frames(
    path: &Path,
    camera: &CameraTopics,
) -> Result<impl Iterator<Item = BagFrame>, BagError> {
    let camera = camera.clone();
    Ok(BagStream::open(path)?
        .filter(move |m| camera.is_color(&m.topic))
        .map(|m| match cdr::decode(&m.type_name, &m.data) {
            Some(Ok(Decoded::Image(img))) => BagFrame {
                stamp_ns: img.header.stamp.nanoseconds(),
                frame: image::decode_color(&img),
            },
            // A frame that cannot be read keeps its place (and its image id).
            _ => BagFrame {
                stamp_ns: m.log_time,
                frame: Err(image::ImageError::Encoding(m.type_name.clone())),
            },
        }))
}

/// Runs `detector` on every colour frame of `camera` in the bag at `path`.
pub fn detect_frames(
    path: &Path,
    camera: &CameraTopics,
    detector: &mut Detector,
) -> Result<FramesReport, FramesError> {
    let mut report = FramesReport::default();
    let mut frames = color_frames(path, camera)?;
    loop {
        let t0 = Instant::now();
        let Some(BagFrame { stamp_ns, frame }) = frames.next() else {
            break;
        };
        report.decode_s += t0.elapsed().as_secs_f64();
        let Ok(frame) = frame else {
            report.undecodable += 1;
            report.frames.push(FrameDetections {
                stamp_ns,
                width: 0,
                height: 0,
                detections: None,
            });
            continue;
        };
        let t1 = Instant::now();
        let detections = detector.detect(&frame)?;
        report.detect_s += t1.elapsed().as_secs_f64();
        report.frames.push(FrameDetections {
            stamp_ns,
            width: frame.width,
            height: frame.height,
            detections: Some(detections),
        });
    }
    if report.frames.is_empty() {
        return Err(FramesError::NoFrames {
            path: path.to_path_buf(),
            topic: camera.color.clone(),
        });
    }
    report.frames.sort_by_key(|f| f.stamp_ns);
    Ok(report)
}
