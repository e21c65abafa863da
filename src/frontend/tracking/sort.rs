//! SORT, the box tracker (Bewley, Ge, Ott, Ramos and Upcroft, "Simple Online and
//! Realtime Tracking", ICIP 2016; the constants are those of the authors'
//! reference implementation, github.com/abewley/sort): a constant-velocity
//! Kalman filter per track on the box's centre, area and aspect ratio, and a
//! Hungarian assignment of detections to the predicted boxes on IoU.
//!
//! One addition, for a side camera sliding past the row: every stalk moves
//! across the image alike, ≈ 30 px per frame at 10 Hz, more than a narrow
//! stalk's width, so a new track (zero velocity) would never overlap its
//! stalk's next box. Before the assignment the predicted boxes are shifted by the
//! frame's image motion, voted from the detections themselves (the horizontal
//! shift that lines up most of the previous frame's boxes with this frame's),
//! as camera-motion compensation does in BoT-SORT (Aharon et al., 2022).

use nalgebra::{SMatrix, SVector};

type State = SVector<f64, 7>;
type Cov = SMatrix<f64, 7, 7>;

/// SORT's parameters (defaults: the reference implementation's; for a side
/// camera passing a row, [`SortOptions::side_camera`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SortOptions {
    /// Frames a track survives without a detection.
    pub max_age: u32,
    /// Consecutive hits before a track's boxes are reported.
    pub min_hits: u32,
    /// Least IoU of an assignment.
    pub iou_threshold: f64,
    /// The IoU of the boxes' columns only, not of the boxes (see [`Overlap`]).
    pub overlap: Overlap,
    /// Shift the predictions by the voted image motion (see the module docs).
    pub motion_compensation: bool,
}

impl Default for SortOptions {
    fn default() -> Self {
        SortOptions {
            max_age: 1,
            min_hits: 3,
            iou_threshold: 0.3,
            overlap: Overlap::Box,
            motion_compensation: true,
        }
    }
}

impl SortOptions {
    /// Measured on rendered 10 Hz rows of every preset (seed 1004, apart from
    /// the test seeds; docs/results/vision-map.md): the reference's IoU ≥ 0.3
    /// and one frame of grace split a stalk's track wherever a leaf cut its box
    /// (duplicates 8–17 %); IoU ≥ 0.1 over the boxes' columns and three frames
    /// of grace keep one track per stalk (duplicates 0 %) with no more wrong
    /// merges.
    pub fn side_camera() -> SortOptions {
        SortOptions {
            max_age: 3,
            min_hits: 3,
            iou_threshold: 0.1,
            overlap: Overlap::Columns,
            motion_compensation: true,
        }
    }
}

/// What the assignment's IoU is taken over.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Overlap {
    /// The boxes (SORT's).
    Box,
    /// The boxes' column spans: a stalk stands upright and leaves hide more or
    /// less of it from frame to frame, so its box's height jumps while its
    /// columns move smoothly.
    Columns,
}

/// IoU of two boxes, or of their column spans.
fn overlap(kind: Overlap, a: &[f64; 4], b: &[f64; 4]) -> f64 {
    match kind {
        Overlap::Box => crate::frontend::detector::boxes::iou(a, b),
        Overlap::Columns => {
            let inter = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
            let union = (a[2] - a[0]) + (b[2] - b[0]) - inter;
            if union > 0.0 {
                inter / union
            } else {
                0.0
            }
        }
    }
}

/// One track's Kalman filter: x = (u, v, s, r, u̇, v̇, ṡ), u, v the box centre,
/// s its area, r its aspect ratio (held constant).
#[derive(Clone, Debug)]
struct KalmanBox {
    x: State,
    p: Cov,
    id: u64,
    time_since_update: u32,
    hit_streak: u32,
}

fn to_z(b: &[f64; 4]) -> SVector<f64, 4> {
    let (w, h) = (b[2] - b[0], b[3] - b[1]);
    SVector::<f64, 4>::new(b[0] + w / 2.0, b[1] + h / 2.0, w * h, w / h)
}

fn to_box(x: &State) -> [f64; 4] {
    let w = (x[2] * x[3]).max(0.0).sqrt();
    let h = if w > 0.0 { x[2] / w } else { 0.0 };
    [
        x[0] - w / 2.0,
        x[1] - h / 2.0,
        x[0] + w / 2.0,
        x[1] + h / 2.0,
    ]
}

fn transition() -> Cov {
    let mut f = Cov::identity();
    f[(0, 4)] = 1.0;
    f[(1, 5)] = 1.0;
    f[(2, 6)] = 1.0;
    f
}

impl KalmanBox {
    fn new(b: &[f64; 4], id: u64) -> KalmanBox {
        let z = to_z(b);
        let mut x = State::zeros();
        x.fixed_rows_mut::<4>(0).copy_from(&z);
        // P = 10·diag(1, 1, 1, 1, 1000, 1000, 1000): unknown velocities.
        let p = Cov::from_diagonal(&State::from([10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4]));
        KalmanBox {
            x,
            p,
            id,
            time_since_update: 0,
            hit_streak: 0,
        }
    }

    fn predict(&mut self) {
        if self.x[6] + self.x[2] <= 0.0 {
            self.x[6] = 0.0; // the area may not shrink below zero
        }
        let f = transition();
        let q = Cov::from_diagonal(&State::from([1.0, 1.0, 1.0, 1.0, 0.01, 0.01, 1e-4]));
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + q;
        if self.time_since_update > 0 {
            self.hit_streak = 0;
        }
        self.time_since_update += 1;
    }

    fn update(&mut self, b: &[f64; 4]) {
        let h = SMatrix::<f64, 4, 7>::identity();
        let r = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(1.0, 1.0, 10.0, 10.0));
        let s = h * self.p * h.transpose() + r;
        let Some(s_inv) = s.try_inverse() else {
            return;
        };
        let k = self.p * h.transpose() * s_inv;
        self.x += k * (to_z(b) - h * self.x);
        self.p = (Cov::identity() - k * h) * self.p;
        self.time_since_update = 0;
        self.hit_streak += 1;
    }
}

/// The tracker: feed it each frame's boxes in order.
#[derive(Clone, Debug, Default)]
pub struct Sort {
    pub options: SortOptions,
    tracks: Vec<KalmanBox>,
    next_id: u64,
    frames: u64,
    previous: Vec<[f64; 4]>,
    /// The last voted image motion (px), once a vote has succeeded.
    shift: Option<f64>,
}

impl Sort {
    pub fn new(options: SortOptions) -> Sort {
        Sort {
            options,
            ..Sort::default()
        }
    }

    /// One frame's boxes ([x_min, y_min, x_max, y_max]); for each, the id of
    /// its track when that track is reported (SORT's rule: updated this frame
    /// and `min_hits` hits in a row, or within the first `min_hits` frames).
    pub fn update(&mut self, boxes: &[[f64; 4]]) -> Vec<Option<u64>> {
        self.update_with_ids(boxes)
            .into_iter()
            .map(|(id, reported)| reported.then_some(id))
            .collect()
    }

    /// As [`Sort::update`], with every box's track id, reported or not: offline,
    /// a track confirmed later keeps the boxes SORT held back before
    /// `min_hits` (see [`super::TrackedFrames::confirmed_only`]).
    pub fn update_with_ids(&mut self, boxes: &[[f64; 4]]) -> Vec<(u64, bool)> {
        self.frames += 1;
        for t in &mut self.tracks {
            t.predict();
        }
        self.tracks
            .retain(|t| t.x.iter().all(|v| v.is_finite()) && t.x[2] > 0.0);
        let shift = if self.options.motion_compensation {
            match voted_shift(&self.previous, boxes, self.shift) {
                Some(s) => {
                    self.shift = Some(s);
                    s
                }
                None => self.shift.unwrap_or(0.0),
            }
        } else {
            0.0
        };
        // The image's motion moves every state; the filters' velocities keep
        // only the stalks' own motion in the image (≈ 0).
        for t in &mut self.tracks {
            t.x[0] += shift;
        }
        let predicted: Vec<[f64; 4]> = self.tracks.iter().map(|t| to_box(&t.x)).collect();
        let mut track_of = vec![usize::MAX; boxes.len()];
        let (kind, threshold) = (self.options.overlap, self.options.iou_threshold);
        for (d, t) in assign(boxes, &predicted, |a, b| overlap(kind, a, b), threshold) {
            self.tracks[t].update(&boxes[d]);
            track_of[d] = t;
        }
        for (d, b) in boxes.iter().enumerate() {
            if track_of[d] == usize::MAX {
                let mut t = KalmanBox::new(b, self.next_id);
                t.hit_streak = 1;
                self.next_id += 1;
                track_of[d] = self.tracks.len();
                self.tracks.push(t);
            }
        }
        let min_hits = self.options.min_hits;
        let early = self.frames <= u64::from(min_hits);
        let out = track_of
            .iter()
            .map(|&i| {
                let t = &self.tracks[i];
                let reported = t.time_since_update == 0 && (t.hit_streak >= min_hits || early);
                (t.id, reported)
            })
            .collect();
        let max_age = self.options.max_age;
        self.tracks.retain(|t| t.time_since_update <= max_age);
        self.previous = boxes.to_vec();
        out
    }
}

/// Detections to tracks: the Hungarian assignment maximising the summed IoU
/// (pathfinding's Kuhn–Munkres, on IoU in millionths), pairs under `threshold`
/// dropped, as SORT's `associate_detections_to_trackers`.
fn assign(
    dets: &[[f64; 4]],
    tracks: &[[f64; 4]],
    overlap: impl Fn(&[f64; 4], &[f64; 4]) -> f64,
    threshold: f64,
) -> Vec<(usize, usize)> {
    use pathfinding::prelude::{kuhn_munkres, Matrix};
    if dets.is_empty() || tracks.is_empty() {
        return Vec::new();
    }
    let iou = |d: usize, t: usize| overlap(&dets[d], &tracks[t]);
    let weight = |v: f64| (v * 1e6).round() as i64;
    // Kuhn–Munkres wants no more rows than columns.
    let pairs: Vec<(usize, usize)> = if dets.len() <= tracks.len() {
        let m = Matrix::from_fn(dets.len(), tracks.len(), |(d, t)| weight(iou(d, t)));
        kuhn_munkres(&m).1.into_iter().enumerate().collect()
    } else {
        let m = Matrix::from_fn(tracks.len(), dets.len(), |(t, d)| weight(iou(d, t)));
        kuhn_munkres(&m)
            .1
            .into_iter()
            .enumerate()
            .map(|(t, d)| (d, t))
            .collect()
    };
    pairs
        .into_iter()
        .filter(|&(d, t)| iou(d, t) >= threshold)
        .collect()
}

/// The horizontal image motion from `before` to `after`, `None` where the boxes
/// cannot tell. Each shift between two box centres is supported by the boxes of
/// `before` it brings within a quarter of their width of a box of `after`. A
/// row's stalks are nearly evenly spaced, so a shift by one spacing less is
/// supported almost as well:
/// - once a motion is known (`prior`), the rover's speed changes little from
///   frame to frame, so only shifts within 25 px + half the prior of it count,
///   and the best supported wins (ties: the nearest the prior);
/// - before, of the shifts within one box of the best support the one nearest
///   zero wins.
///
/// Without two supporting boxes (or the one box of each frame) there is no vote.
fn voted_shift(before: &[[f64; 4]], after: &[[f64; 4]], prior: Option<f64>) -> Option<f64> {
    let centre = |b: &[f64; 4]| 0.5 * (b[0] + b[2]);
    let window = |p: f64| 25.0 + 0.5 * p.abs();
    let candidates: Vec<(usize, f64)> = before
        .iter()
        .flat_map(|a| after.iter().map(move |b| centre(b) - centre(a)))
        .filter(|shift| prior.is_none_or(|p| (shift - p).abs() <= window(p)))
        .map(|shift| {
            let support = before
                .iter()
                .filter(|p| {
                    let tol = 0.25 * (p[2] - p[0]).max(4.0);
                    after
                        .iter()
                        .any(|q| (centre(q) - centre(p) - shift).abs() <= tol)
                })
                .count();
            (support, shift)
        })
        .collect();
    let best = candidates.iter().map(|c| c.0).max()?;
    let single = before.len() == 1 && after.len() == 1;
    if best < 2 && !single {
        return None;
    }
    let slack = if prior.is_some() { 0 } else { 1 };
    let centre_of_search = prior.unwrap_or(0.0);
    candidates
        .iter()
        .filter(|c| c.0 + slack >= best && (c.0 >= 2 || single))
        .map(|c| c.1)
        .min_by(|a, b| {
            (a - centre_of_search)
                .abs()
                .total_cmp(&(b - centre_of_search).abs())
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_kalman_step_by_hand() {
        // From P0 = diag(10, …, 1e4, …): predicted P_uu = 10 + 1e4 + 1 = 10011;
        // the gain on u is 10011 / (10011 + 1); the box moved 6 px right.
        let mut k = KalmanBox::new(&[0.0, 0.0, 10.0, 40.0], 0);
        k.predict();
        assert!((k.p[(0, 0)] - 10011.0).abs() < 1e-9);
        k.update(&[6.0, 0.0, 16.0, 40.0]);
        let gain = 10011.0 / 10012.0;
        assert!((k.x[0] - (5.0 + gain * 6.0)).abs() < 1e-9, "{}", k.x[0]);
        // The velocity learns from the cross-covariance P_u̇u = 1e4: 1e4/10012 · 6.
        assert!((k.x[4] - 1e4 / 10012.0 * 6.0).abs() < 1e-9, "{}", k.x[4]);
    }

    /// Stalks 25 px wide every 150 px, sliding `speed` px per frame.
    fn row(frame: usize, speed: f64) -> Vec<[f64; 4]> {
        (0..8)
            .map(|i| 600.0 - 150.0 * i as f64 + speed * frame as f64)
            .filter(|x| *x > 0.0 && *x < 615.0)
            .map(|x| [x, 50.0, x + 25.0, 400.0])
            .collect()
    }

    fn ids_per_stalk(options: SortOptions, speed: f64) -> (usize, usize) {
        let mut sort = Sort::new(options);
        let mut seen = std::collections::BTreeMap::<i64, std::collections::BTreeSet<u64>>::new();
        for f in 0..40 {
            let boxes = row(f, speed);
            for (b, id) in boxes.iter().zip(sort.update(&boxes)) {
                let stalk = ((b[0] - speed * f as f64 - 600.0) / 150.0).round() as i64;
                if let Some(id) = id {
                    seen.entry(stalk).or_default().insert(id);
                }
            }
        }
        let ids: usize = seen.values().map(|s| s.len()).sum();
        (seen.len(), ids)
    }

    #[test]
    fn sliding_stalks_keep_one_id_each_with_motion_compensation() {
        let (stalks, ids) = ids_per_stalk(SortOptions::default(), 30.0);
        assert!(stalks >= 6, "{stalks}");
        assert_eq!(ids, stalks, "one id per stalk");
        // Without it, a narrow stalk moving more than its width per frame is a
        // new track every frame: fragments in the first frames (SORT reports
        // every track then), and nothing reported after.
        let plain = SortOptions {
            motion_compensation: false,
            ..SortOptions::default()
        };
        let (stalks_plain, ids_plain) = ids_per_stalk(plain, 30.0);
        assert!(
            stalks_plain < stalks && ids_plain > stalks_plain,
            "{stalks_plain} {ids_plain}"
        );
    }

    #[test]
    fn slow_boxes_track_as_plain_sort_does() {
        let plain = SortOptions {
            motion_compensation: false,
            ..SortOptions::default()
        };
        let (stalks, ids) = ids_per_stalk(plain, 3.0);
        assert_eq!(ids, stalks);
    }

    #[test]
    fn a_track_lost_for_more_than_max_age_frames_comes_back_as_a_new_id() {
        let mut sort = Sort::new(SortOptions::default());
        let b = [[100.0, 0.0, 130.0, 300.0]];
        let first: Vec<_> = (0..4).map(|_| sort.update(&b)[0]).collect();
        assert!(first.iter().all(|id| *id == Some(0)));
        sort.update(&[]);
        sort.update(&[]);
        // Gone past max_age = 1: a new track, reported after min_hits hits.
        assert_eq!(sort.update(&b)[0], None);
        assert_eq!(sort.update(&b)[0], None);
        assert_eq!(sort.update(&b)[0], Some(1));
    }

    #[test]
    fn the_voted_shift_is_the_motion_most_boxes_share() {
        let before = [
            [0.0, 0.0, 20.0, 1.0],
            [100.0, 0.0, 120.0, 1.0],
            [300.0, 0.0, 320.0, 1.0],
        ];
        let after = [
            [33.0, 0.0, 53.0, 1.0],
            [131.0, 0.0, 151.0, 1.0],
            [250.0, 0.0, 270.0, 1.0],
        ];
        let s = voted_shift(&before, &after, None).unwrap();
        assert!((s - 31.0).abs() < 2.1, "{s}");
        assert_eq!(voted_shift(&before, &[], Some(12.0)), None);
        // Evenly spaced boxes: one spacing less is as well supported; the
        // motion nearest the last frame's wins.
        let even = |x0: f64| {
            [
                [x0, 0.0, x0 + 20.0, 1.0],
                [x0 + 150.0, 0.0, x0 + 170.0, 1.0],
                [x0 + 300.0, 0.0, x0 + 320.0, 1.0],
            ]
        };
        assert_eq!(voted_shift(&even(0.0), &even(30.0), None), Some(30.0));
        assert_eq!(
            voted_shift(&even(0.0), &even(30.0), Some(-110.0)),
            Some(-120.0)
        );
        // Once the motion is known, a shift far from it does not count, however
        // well supported: here one spacing less (−120) than the true 30 px,
        // with three boxes behind it against the true shift's two.
        let before = [
            [0.0, 0.0, 20.0, 1.0],
            [150.0, 0.0, 170.0, 1.0],
            [300.0, 0.0, 320.0, 1.0],
            [450.0, 0.0, 470.0, 1.0],
        ];
        let after = [
            [30.0, 0.0, 50.0, 1.0],
            [180.0, 0.0, 200.0, 1.0],
            [330.0 + 20.0, 0.0, 350.0 + 20.0, 1.0],
            [-120.0 + 0.0, 0.0, -100.0, 1.0],
        ];
        assert_eq!(voted_shift(&before, &after, Some(28.0)), Some(30.0));
    }
}
