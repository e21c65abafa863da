//! The paper's optical-flow tracking baseline (ROW-SLAM §III-B.1, Table III
//! "optical flow tracking"): each box's centroid is carried from frame to frame
//! by the iterative pyramidal Lucas-Kanade method (Bouguet 2001; OpenCV's
//! `calcOpticalFlowPyrLK`), and every track id is re-initialised every
//! k = 200 frames.
//!
//! The paper detects only on the re-initialisation frames; a side camera sees
//! a stalk for ≈ 20 frames at 10 Hz, so that would leave most stalks of a row
//! untracked. Here the detector's boxes are also used between: a box whose
//! area holds a track's carried centroid continues that track (nearest first),
//! any other box starts one. The track's centroid stays the flow's, not the
//! box's: its drift in the image, the baseline's weakness in the paper's
//! comparison, is kept. A track no box holds for `max_age` detected frames in
//! a row ends.

use opencv::core::{Mat, Point2f, Size, TermCriteria, TermCriteria_Type, Vector};

use super::GreyFrame;

/// The baseline's parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct OpticalFlowOptions {
    /// Every track id is re-initialised every this many frames (the paper's k).
    pub reinit_frames: u64,
    /// Lucas-Kanade's window (px) and pyramid levels (OpenCV's defaults).
    pub window_px: i32,
    pub levels: i32,
    /// Detected frames in a row a track may go without a box holding its
    /// centroid.
    pub max_age: u32,
}

impl Default for OpticalFlowOptions {
    fn default() -> Self {
        OpticalFlowOptions {
            reinit_frames: 200,
            window_px: 21,
            levels: 3,
            max_age: 1,
        }
    }
}

#[derive(Clone, Debug)]
struct FlowTrack {
    id: u64,
    centre: [f32; 2],
    /// The last box's width and height (px).
    size: [f64; 2],
    missed: u32,
}

impl FlowTrack {
    fn bbox(&self) -> [f64; 4] {
        let (u, v) = (f64::from(self.centre[0]), f64::from(self.centre[1]));
        let (w, h) = (self.size[0] / 2.0, self.size[1] / 2.0);
        [u - w, v - h, u + w, v + h]
    }
}

/// The tracker: feed it every frame in order.
#[derive(Debug, Default)]
pub struct OpticalFlowTracker {
    pub options: OpticalFlowOptions,
    tracks: Vec<FlowTrack>,
    previous: Option<(u32, u32, Vec<u8>)>,
    frames: u64,
    next_id: u64,
}

impl OpticalFlowTracker {
    pub fn new(options: OpticalFlowOptions) -> OpticalFlowTracker {
        OpticalFlowTracker {
            options,
            ..OpticalFlowTracker::default()
        }
    }

    /// One frame and its boxes (`None` where the detector skipped it): every
    /// live track's box, centred on its carried centroid.
    pub fn step(
        &mut self,
        grey: GreyFrame,
        boxes: Option<&[[f64; 4]]>,
    ) -> opencv::Result<Vec<(u64, [f64; 4])>> {
        let reinit = self.frames % self.options.reinit_frames.max(1) == 0;
        self.frames += 1;
        if reinit {
            self.tracks.clear();
        } else {
            self.flow(grey)?;
        }
        self.previous = Some((grey.width, grey.height, grey.pixels.to_vec()));
        if let Some(boxes) = boxes {
            self.associate(boxes);
        }
        Ok(self.tracks.iter().map(|t| (t.id, t.bbox())).collect())
    }

    /// Carries every centroid from the previous frame into `grey`; a point the
    /// flow loses, or that leaves the image, ends its track.
    fn flow(&mut self, grey: GreyFrame) -> opencv::Result<()> {
        let Some((w, h, before)) = &self.previous else {
            return Ok(());
        };
        if self.tracks.is_empty() || (*w, *h) != (grey.width, grey.height) {
            self.tracks.clear();
            return Ok(());
        }
        let prev = Mat::new_rows_cols_with_data(*h as i32, *w as i32, before)?;
        let next =
            Mat::new_rows_cols_with_data(grey.height as i32, grey.width as i32, grey.pixels)?;
        let points: Vector<Point2f> = self
            .tracks
            .iter()
            .map(|t| Point2f::new(t.centre[0], t.centre[1]))
            .collect();
        let mut moved = Vector::<Point2f>::new();
        let mut status = Vector::<u8>::new();
        let mut error = Vector::<f32>::new();
        let criteria = TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            30,
            0.01,
        )?;
        opencv::video::calc_optical_flow_pyr_lk(
            &prev,
            &next,
            &points,
            &mut moved,
            &mut status,
            &mut error,
            Size::new(self.options.window_px, self.options.window_px),
            self.options.levels,
            criteria,
            0,
            1e-4,
        )?;
        let (fw, fh) = (grey.width as f32, grey.height as f32);
        let mut kept = Vec::with_capacity(self.tracks.len());
        for (i, mut t) in std::mem::take(&mut self.tracks).into_iter().enumerate() {
            let p = moved.get(i)?;
            let inside = p.x >= 0.0 && p.y >= 0.0 && p.x < fw && p.y < fh;
            if status.get(i)? == 1 && inside && p.x.is_finite() && p.y.is_finite() {
                t.centre = [p.x, p.y];
                kept.push(t);
            }
        }
        self.tracks = kept;
        Ok(())
    }

    /// Each box continues the track whose centroid it holds, nearest its
    /// centre first (ties by box, then track order); other boxes start tracks.
    fn associate(&mut self, boxes: &[[f64; 4]]) {
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (d, b) in boxes.iter().enumerate() {
            let (cu, cv) = (0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]));
            for (t, track) in self.tracks.iter().enumerate() {
                let (u, v) = (f64::from(track.centre[0]), f64::from(track.centre[1]));
                if u >= b[0] && u <= b[2] && v >= b[1] && v <= b[3] {
                    pairs.push(((u - cu).hypot(v - cv), d, t));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut box_taken = vec![false; boxes.len()];
        let mut track_taken = vec![false; self.tracks.len()];
        for (_, d, t) in pairs {
            if box_taken[d] || track_taken[t] {
                continue;
            }
            box_taken[d] = true;
            track_taken[t] = true;
            let b = &boxes[d];
            self.tracks[t].size = [b[2] - b[0], b[3] - b[1]];
            self.tracks[t].missed = 0;
        }
        for (t, taken) in track_taken.iter().enumerate() {
            if !taken {
                self.tracks[t].missed += 1;
            }
        }
        let max_age = self.options.max_age;
        self.tracks.retain(|t| t.missed <= max_age);
        for (d, b) in boxes.iter().enumerate() {
            if !box_taken[d] {
                self.tracks.push(FlowTrack {
                    id: self.next_id,
                    centre: [(0.5 * (b[0] + b[2])) as f32, (0.5 * (b[1] + b[3])) as f32],
                    size: [b[2] - b[0], b[3] - b[1]],
                    missed: 0,
                });
                self.next_id += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textured frame shifted `dx` px: vertical stripes of varying width
    /// with a smooth vertical ramp, so LK has gradients in both directions.
    fn frame(dx: f64, w: u32, h: u32) -> Vec<u8> {
        let mut out = vec![0u8; (w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                let u = f64::from(x) - dx;
                let v = f64::from(y);
                let s = 0.5
                    + 0.25 * (u / 7.0).sin()
                    + 0.15 * (u / 3.1 + v / 11.0).sin()
                    + 0.1 * (v / 5.3).cos();
                out[(y * w + x) as usize] = (s.clamp(0.0, 1.0) * 255.0) as u8;
            }
        }
        out
    }

    #[test]
    fn a_centroid_follows_the_image_and_keeps_its_id_until_the_reinit() {
        let (w, h) = (200, 120);
        let options = OpticalFlowOptions {
            reinit_frames: 5,
            ..OpticalFlowOptions::default()
        };
        let mut lk = OpticalFlowTracker::new(options);
        let mut ids = Vec::new();
        for f in 0..7 {
            let dx = 4.0 * f as f64;
            let pixels = frame(dx, w, h);
            let grey = GreyFrame {
                width: w,
                height: h,
                pixels: &pixels,
            };
            let b = [50.0 + dx, 30.0, 70.0 + dx, 90.0];
            let out = lk.step(grey, Some(&[b])).unwrap();
            assert_eq!(out.len(), 1, "frame {f}: {out:?}");
            let (id, got) = out[0];
            // The flowed centroid is within half a pixel of the true one.
            assert!((got[0] - b[0]).abs() < 0.5, "frame {f}: {got:?} vs {b:?}");
            ids.push(id);
        }
        assert_eq!(ids, vec![0, 0, 0, 0, 0, 1, 1], "re-initialised at frame 5");
    }

    #[test]
    fn a_box_away_from_every_centroid_starts_a_track_and_a_lost_one_ends() {
        let (w, h) = (200, 120);
        let mut lk = OpticalFlowTracker::new(OpticalFlowOptions::default());
        let pixels = frame(0.0, w, h);
        let grey = GreyFrame {
            width: w,
            height: h,
            pixels: &pixels,
        };
        let a = [20.0, 30.0, 40.0, 90.0];
        let b = [120.0, 30.0, 140.0, 90.0];
        assert_eq!(lk.step(grey, Some(&[a])).unwrap().len(), 1);
        let two = lk.step(grey, Some(&[a, b])).unwrap();
        assert_eq!(two.iter().map(|t| t.0).collect::<Vec<_>>(), vec![0, 1]);
        // Track 0 unheld for more than max_age = 1 detected frames ends.
        lk.step(grey, Some(&[b])).unwrap();
        let last = lk.step(grey, Some(&[b])).unwrap();
        assert_eq!(last.iter().map(|t| t.0).collect::<Vec<_>>(), vec![1]);
        // A frame the detector skipped carries the tracks as they are.
        assert_eq!(lk.step(grey, None).unwrap().len(), 1);
    }
}
