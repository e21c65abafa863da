//! Box trackers: each stalk's boxes across one side camera's frames share one
//! track id, which the builder turns into one stalk landmark.
//!
//! - [`sort`]: SORT, the paper's tracker (a Kalman filter per box, Hungarian
//!   assignment on IoU), with the image's motion compensated;
//! - [`optical_flow`]: the paper's optical-flow baseline (box centroids carried
//!   by pyramidal Lucas-Kanade, every id re-initialised every k frames).
//!
//! [`Tracker`] runs either over a camera's frames in order and [`TrackedFrames`]
//! keeps what it reported.

pub mod optical_flow;
pub mod sort;

use std::collections::BTreeSet;

pub use optical_flow::{OpticalFlowOptions, OpticalFlowTracker};
pub use sort::{Sort, SortOptions};

/// A grey frame, row-major, one byte per pixel.
#[derive(Clone, Copy, Debug)]
pub struct GreyFrame<'a> {
    pub width: u32,
    pub height: u32,
    pub pixels: &'a [u8],
}

/// ITU-R BT.601 luma of an RGB frame, in 8-bit fixed point.
pub fn grey_of(rgb: &[u8]) -> Vec<u8> {
    rgb.chunks_exact(3)
        .map(|p| ((u32::from(p[0]) * 77 + u32::from(p[1]) * 150 + u32::from(p[2]) * 29) >> 8) as u8)
        .collect()
}

/// Which tracker links the boxes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrackerKind {
    Sort,
    OpticalFlow,
}

/// A tracker over one camera's frames, fed in stamp order.
pub enum Tracker {
    Sort(Sort),
    OpticalFlow(OpticalFlowTracker),
}

/// One tracked box: its track id, the box [u0, v0, u1, v1] (px), and whether
/// the tracker reports it yet (SORT holds a track back until `min_hits`).
pub type TrackedBox = (u64, [f64; 4], bool);

impl Tracker {
    pub fn new(kind: TrackerKind, sort: &SortOptions, flow: &OpticalFlowOptions) -> Tracker {
        match kind {
            TrackerKind::Sort => Tracker::Sort(Sort::new(sort.clone())),
            TrackerKind::OpticalFlow => Tracker::OpticalFlow(OpticalFlowTracker::new(flow.clone())),
        }
    }

    /// Whether [`Tracker::step`] needs every frame's pixels (optical flow) or
    /// only the frames the detector ran on, and no pixels (SORT).
    pub fn needs_pixels(&self) -> bool {
        matches!(self, Tracker::OpticalFlow(_))
    }

    /// One frame: its pixels (where [`Tracker::needs_pixels`]) and the
    /// detector's boxes (`None` on a frame the detector skipped). Returns the
    /// frame's tracked boxes; SORT tracks nothing on a skipped frame.
    pub fn step(
        &mut self,
        grey: Option<GreyFrame>,
        boxes: Option<&[[f64; 4]]>,
    ) -> Result<Vec<TrackedBox>, String> {
        match self {
            Tracker::Sort(sort) => Ok(match boxes {
                Some(boxes) => boxes
                    .iter()
                    .zip(sort.update_with_ids(boxes))
                    .map(|(b, (id, reported))| (id, *b, reported))
                    .collect(),
                None => Vec::new(),
            }),
            Tracker::OpticalFlow(flow) => {
                let grey = grey.ok_or("the optical-flow tracker needs every frame's pixels")?;
                let out = flow.step(grey, boxes).map_err(|e| format!("OpenCV: {e}"))?;
                Ok(out.into_iter().map(|(id, b)| (id, b, true)).collect())
            }
        }
    }
}

/// A camera's tracked frames, and the tracks reported at least once.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackedFrames {
    /// (stamp ns, boxes with their track ids), in the order fed.
    pub frames: Vec<(u64, Vec<(u64, [f64; 4])>)>,
    pub reported: BTreeSet<u64>,
    /// Boxes of tracks never reported.
    pub held_back: usize,
}

impl TrackedFrames {
    pub fn push(&mut self, stamp_ns: u64, boxes: Vec<TrackedBox>) {
        for (id, _, reported) in &boxes {
            if *reported {
                self.reported.insert(*id);
            }
        }
        self.frames.push((
            stamp_ns,
            boxes.into_iter().map(|(id, b, _)| (id, b)).collect(),
        ));
    }

    /// Offline, a track is kept whole once it is reported: SORT's first
    /// `min_hits − 1` boxes of a confirmed track come back, and tracks never
    /// confirmed (isolated false positives) go.
    pub fn confirmed_only(mut self) -> TrackedFrames {
        let mut held_back = 0;
        for (_, boxes) in &mut self.frames {
            let before = boxes.len();
            boxes.retain(|(id, _)| self.reported.contains(id));
            held_back += before - boxes.len();
        }
        self.held_back = held_back;
        self
    }

    /// Distinct track ids among the kept boxes.
    pub fn tracks(&self) -> usize {
        let ids: BTreeSet<u64> = self
            .frames
            .iter()
            .flat_map(|(_, b)| b.iter().map(|(id, _)| *id))
            .collect();
        ids.len()
    }

    pub fn boxes(&self) -> usize {
        self.frames.iter().map(|(_, b)| b.len()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_confirmed_track_keeps_its_first_boxes_and_an_unconfirmed_one_goes() {
        let mut f = TrackedFrames::default();
        let b = [0.0, 0.0, 1.0, 1.0];
        f.push(1, vec![(7, b, false), (9, b, false)]);
        f.push(2, vec![(7, b, false)]);
        f.push(3, vec![(7, b, true)]);
        let kept = f.confirmed_only();
        assert_eq!(kept.boxes(), 3);
        assert_eq!(kept.tracks(), 1);
        assert_eq!(kept.held_back, 1);
    }

    #[test]
    fn grey_is_bt601_luma() {
        assert_eq!(
            grey_of(&[255, 255, 255, 0, 0, 0, 255, 0, 0]),
            vec![255, 0, 76]
        );
    }
}
