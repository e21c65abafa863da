//! The side cameras' boxes and track ids from their own frames, in place of a
//! detections topic: the stalk detector ([`crate::frontend::detector`]) on
//! every n-th side frame and a tracker ([`crate::frontend::tracking`]), run
//! during pass 1 of [`super::read_field_run`] as the frames stream by. What
//! comes out has the detections topic's shape, so the keyframes, SIFT-in-box,
//! SfM and builder path downstream is the same.

use std::time::Instant;

use crate::bag::cdr::{self, Decoded};
use crate::bag::{image, BagMessage};
use crate::frontend::detector::boxes::suppress_stacked;
use crate::frontend::detector::{Detector, DetectorError};
use crate::frontend::tracking::{
    grey_of, GreyFrame, OpticalFlowOptions, SortOptions, TrackedFrames, Tracker, TrackerKind,
};

/// A box with this share of its columns inside a better box's is that
/// stalk's part box ([`suppress_stacked`]).
const STACKED_COVER: f64 = 0.7;

/// How the side frames become tracks.
#[derive(Clone, Debug, PartialEq)]
pub struct VisionOptions {
    pub tracker: TrackerKind,
    /// The detector runs on every n-th side frame (1: every frame); SORT steps
    /// from detected frame to detected frame, optical flow through every frame.
    pub detection_stride: usize,
    pub sort: SortOptions,
    pub optical_flow: OpticalFlowOptions,
}

impl Default for VisionOptions {
    fn default() -> Self {
        VisionOptions {
            tracker: TrackerKind::Sort,
            detection_stride: 1,
            sort: SortOptions::side_camera(),
            optical_flow: OpticalFlowOptions::default(),
        }
    }
}

/// A loaded detector and how its boxes are tracked.
pub struct SideVision {
    pub detector: Detector,
    pub options: VisionOptions,
}

/// Where the side cameras' boxes and tracks come from.
pub enum BoxSource<'a> {
    /// The bag's detection topics (`Topics::detections`), track ids in `id`.
    Topics,
    /// The detector and a tracker on the side cameras' frames.
    Vision(&'a mut SideVision),
}

/// Why the side frames could not be tracked.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    #[error(transparent)]
    Detector(#[from] DetectorError),
    #[error("tracker: {0}")]
    Tracker(String),
}

/// One side camera's pass over its frames.
pub(super) struct CameraVision {
    tracker: Tracker,
    tracked: TrackedFrames,
    index: usize,
    last_stamp: Option<u64>,
    pub counts: VisionCounts,
}

/// What the detector and the tracker did, and their time (s).
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct VisionCounts {
    pub frames: usize,
    pub detected_frames: usize,
    pub boxes: usize,
    pub undecodable: usize,
    pub out_of_order: usize,
    pub decode_s: f64,
    pub detect_s: f64,
    pub track_s: f64,
}

impl CameraVision {
    pub fn new(options: &VisionOptions) -> CameraVision {
        CameraVision {
            tracker: Tracker::new(options.tracker, &options.sort, &options.optical_flow),
            tracked: TrackedFrames::default(),
            index: 0,
            last_stamp: None,
            counts: VisionCounts::default(),
        }
    }

    /// One colour message of this camera.
    pub fn frame(&mut self, m: &BagMessage, vision: &mut SideVision) -> Result<(), VisionError> {
        let index = self.index;
        self.index += 1;
        self.counts.frames += 1;
        let detect = index % vision.options.detection_stride.max(1) == 0;
        if !detect && !self.tracker.needs_pixels() {
            return Ok(());
        }
        let t0 = Instant::now();
        let frame = match cdr::decode(&m.type_name, &m.data) {
            Some(Ok(Decoded::Image(img))) => image::decode_color(&img)
                .ok()
                .map(|f| (img.header.stamp.nanoseconds(), f)),
            _ => None,
        };
        self.counts.decode_s += t0.elapsed().as_secs_f64();
        let Some((stamp, frame)) = frame else {
            self.counts.undecodable += 1;
            return Ok(());
        };
        // The trackers need time to run forwards.
        if self.last_stamp.is_some_and(|last| stamp <= last) {
            self.counts.out_of_order += 1;
            return Ok(());
        }
        self.last_stamp = Some(stamp);
        let boxes: Option<Vec<[f64; 4]>> = if detect {
            let t1 = Instant::now();
            let found = suppress_stacked(vision.detector.detect(&frame)?, STACKED_COVER);
            self.counts.detect_s += t1.elapsed().as_secs_f64();
            self.counts.detected_frames += 1;
            self.counts.boxes += found.len();
            Some(found.iter().map(|d| d.bbox).collect())
        } else {
            None
        };
        let t2 = Instant::now();
        let grey = self.tracker.needs_pixels().then(|| grey_of(&frame.rgb));
        let grey = grey.as_deref().map(|pixels| GreyFrame {
            width: frame.width,
            height: frame.height,
            pixels,
        });
        let tracked = self
            .tracker
            .step(grey, boxes.as_deref())
            .map_err(VisionError::Tracker)?;
        if boxes.is_some() || self.tracker.needs_pixels() {
            self.tracked.push(stamp, tracked);
        }
        self.counts.track_s += t2.elapsed().as_secs_f64();
        Ok(())
    }

    /// The camera's boxes per frame with their track names, as a detections
    /// topic gives them; offline, every confirmed track is kept whole.
    pub fn finish(
        self,
    ) -> (
        Vec<(u64, Vec<(String, [f64; 4])>)>,
        TrackedFrames,
        VisionCounts,
    ) {
        let kept = self.tracked.confirmed_only();
        let frames = kept
            .frames
            .iter()
            .map(|(t, boxes)| {
                (
                    *t,
                    boxes.iter().map(|(id, b)| (id.to_string(), *b)).collect(),
                )
            })
            .collect();
        (frames, kept, self.counts)
    }
}
