//! Side-camera stalk detections with tracker IDs, and the true stalk behind each.
//!
//! At every keyframe, for each side camera, every stem (stalk or weed) whose
//! projected axis enters the image within `max_range_m` depth is a candidate with
//! its silhouette box (see [`super::boxes`]). Then:
//! - **boxes** (`exact_centres` false): the silhouette less the parts nearer stems
//!   hide, less a leaf occlusion when one is on (a Markov chain per stalk of
//!   stationary rate `occlusion_rate` and mean episode `occlusion_frames`, hiding a
//!   fraction of the box from one side); each edge + N(0, edge_jitter_px²), clipped
//!   to the image. With `exact_centres`, the box keeps the silhouette's size but is
//!   centred on the projected axis point at the box's mid-height plus
//!   N(0, sigma_px²) per axis, inside the image by construction.
//! - **misses**: a two-state Markov chain per stem, stationary miss rate
//!   `miss_rate`, mean run `miss_burst_frames`; boxes under `min_box_px` are lost.
//! - **weed tracks**: whole weed stems, picked at random, until their detections
//!   make `weed_track_rate` of all detections; their own tracks, label none.
//! - **mis-association**: `mis_association_rate` of all detections are boxes, in a
//!   real stalk's track, of the nearest other stem in the frame; the label is what
//!   the box covers (that stalk's id, or none for a weed).
//! - **tracks**: one ID per stem and camera, a new one after `track_break_frames`
//!   or more frames without a detection.
//!
//! Detection ids run 0..n by keyframe, camera, then box left edge.

use std::collections::{BTreeMap, BTreeSet};

use rand_chacha::ChaCha8Rng;

use super::boxes::{self, Silhouette, View};
use super::rig::Rig;
use crate::frontend::observations::Detection;
use crate::frontend::Intrinsics;
use crate::sim::random::{self, Stream};
use crate::sim::rover::Trajectory;
use crate::sim::scene::{Scene, Stem};
use crate::sim::Scenario;

/// A stem of the scene: a stalk or a weed, by index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Object {
    Stalk(usize),
    Weed(usize),
}

impl Object {
    pub fn stem<'a>(&self, scene: &'a Scene) -> Option<&'a Stem> {
        match *self {
            Object::Stalk(i) => scene.stalks.get(i).map(|s| &s.stem),
            Object::Weed(i) => scene.weeds.get(i).map(|w| &w.stem),
        }
    }
}

/// The detections and, per detection, what its box really covers.
#[derive(Clone, Debug, Default)]
pub(crate) struct DetectorOutput {
    pub detections: Vec<Detection>,
    /// The stem the box covers, index = detection id.
    pub covers: Vec<Object>,
    /// The visible part of that stem's axis (heights above its ground point, m).
    pub heights: Vec<(f64, f64)>,
    /// The true stalk id, `None` for a weed (index = detection id).
    pub labels: Vec<Option<u64>>,
}

/// One stem seen (or missed) in one frame of one camera.
#[derive(Clone, Debug)]
struct Seen {
    object: Object,
    /// Its visible box before jitter; `None` when nothing of it shows.
    bbox: Option<[f64; 4]>,
    heights: (f64, f64),
    missed: bool,
}

#[derive(Clone, Debug)]
struct Frame {
    keyframe: usize,
    camera: usize,
    seen: Vec<Seen>,
}

/// A two-state Markov chain "on" (missed, occluded) with stationary probability
/// `rate` and mean on-run `run` frames.
#[derive(Clone, Copy, Debug)]
struct Chain {
    rate: f64,
    enter: f64,
    leave: f64,
}

impl Chain {
    fn new(rate: f64, run: f64) -> Chain {
        let leave = 1.0 / run.max(1.0);
        let enter = if rate < 1.0 {
            rate * leave / (1.0 - rate)
        } else {
            1.0
        };
        Chain { rate, enter, leave }
    }

    fn step(&self, state: Option<bool>, rng: &mut ChaCha8Rng) -> bool {
        match state {
            None => random::chance(rng, self.rate),
            Some(true) => !random::chance(rng, self.leave),
            Some(false) => random::chance(rng, self.enter),
        }
    }
}

/// A leaf hiding `fraction` of a box from one side (0 top, 1 bottom, 2 left, 3 right).
#[derive(Clone, Copy, Debug)]
struct Leaf {
    side: usize,
    fraction: f64,
}

#[derive(Clone, Copy, Debug, Default)]
struct StemState {
    missed: Option<bool>,
    leaf: Option<Option<Leaf>>,
}

/// A detection before its id and track are known.
#[derive(Clone, Debug)]
struct Pending {
    keyframe: usize,
    camera: usize,
    tracked: Object,
    covers: Object,
    bbox: [f64; 4],
    heights: (f64, f64),
}

pub(crate) fn simulate(
    s: &Scenario,
    scene: &Scene,
    trajectory: &Trajectory,
    rig: &Rig,
    seed: u64,
) -> DetectorOutput {
    let d = &s.detector;
    let mut rng = random::stream(seed, Stream::Detector);
    let frames = see(s, scene, trajectory, rig, &mut rng);

    // Real detections, then whole weed tracks up to their share.
    let real: Vec<(usize, usize)> = detected(&frames, |o| matches!(o, Object::Stalk(_)));
    let weeds = pick_weeds(&frames, real.len(), d.weed_track_rate, &mut rng);
    let n_weed: usize = frames
        .iter()
        .map(|f| {
            f.seen
                .iter()
                .filter(|x| !x.missed && x.bbox.is_some() && weeds.contains(&(f.camera, x.object)))
                .count()
        })
        .sum();

    // Mis-association among the real detections with a neighbour in view.
    let neighbours: Vec<Option<usize>> = real
        .iter()
        .map(|&(f, i)| nearest_other(&frames[f].seen, i))
        .collect();
    let eligible = neighbours.iter().filter(|n| n.is_some()).count();
    let share = d.mis_association_rate * (real.len() + n_weed) as f64 / eligible.max(1) as f64;
    let mut swapped = BTreeMap::new();
    for (&(f, i), neighbour) in real.iter().zip(&neighbours) {
        if let Some(j) = neighbour {
            if random::chance(&mut rng, share) {
                swapped.insert((f, i), *j);
            }
        }
    }

    let mut pending = Vec::new();
    for (f, frame) in frames.iter().enumerate() {
        for (i, seen) in frame.seen.iter().enumerate() {
            let is_weed_track = matches!(seen.object, Object::Weed(_))
                && weeds.contains(&(frame.camera, seen.object));
            let is_stalk = matches!(seen.object, Object::Stalk(_));
            if seen.missed || seen.bbox.is_none() || !(is_stalk || is_weed_track) {
                continue;
            }
            let covered = &frame.seen[swapped.get(&(f, i)).copied().unwrap_or(i)];
            if let Some(bbox) = covered.bbox {
                pending.push(Pending {
                    keyframe: frame.keyframe,
                    camera: frame.camera,
                    tracked: seen.object,
                    covers: covered.object,
                    bbox,
                    heights: covered.heights,
                });
            }
        }
    }
    let mut kept: Vec<Pending> = pending
        .into_iter()
        .filter_map(|mut p| {
            let k = &rig.sides.get(p.camera)?.intrinsics;
            p.bbox = jitter(s, k, p.bbox, &mut rng)?;
            Some(p)
        })
        .collect();
    kept.sort_by(|a, b| {
        (a.keyframe, a.camera)
            .cmp(&(b.keyframe, b.camera))
            .then(a.bbox[0].total_cmp(&b.bbox[0]))
            .then(a.bbox[1].total_cmp(&b.bbox[1]))
            .then(a.tracked.cmp(&b.tracked))
    });
    number(scene, kept, d.sigma_px, d.track_break_frames)
}

/// Every candidate stem of every frame, with misses and visible boxes drawn.
fn see(
    s: &Scenario,
    scene: &Scene,
    trajectory: &Trajectory,
    rig: &Rig,
    rng: &mut ChaCha8Rng,
) -> Vec<Frame> {
    let d = &s.detector;
    let misses = Chain::new(d.miss_rate, d.miss_burst_frames);
    let leaves = Chain::new(d.occlusion_rate, d.occlusion_frames);
    let mut states: BTreeMap<(usize, Object), StemState> = BTreeMap::new();
    let mut frames = Vec::new();
    for (keyframe, (time, world_from_body)) in trajectory
        .stamps
        .iter()
        .zip(&trajectory.world_from_body)
        .enumerate()
    {
        for (camera, (cam, body_from_cam)) in rig.sides.iter().zip(&rig.body_from_sides).enumerate()
        {
            let view = View::new(
                world_from_body.compose(body_from_cam),
                cam.intrinsics,
                *time,
            );
            let candidates = candidates(s, scene, &view);
            let mut seen = Vec::with_capacity(candidates.len());
            for (index, (object, silhouette)) in candidates.iter().enumerate() {
                let state = states.entry((camera, *object)).or_default();
                let missed = misses.step(state.missed, rng);
                state.missed = Some(missed);
                let mut leaf = None;
                if matches!(object, Object::Stalk(_)) && !d.exact_centres {
                    let on = leaves.step(state.leaf.map(|l| l.is_some()), rng);
                    leaf = match (on, state.leaf.flatten()) {
                        (false, _) => None,
                        (true, Some(kept)) => Some(kept),
                        (true, None) => Some(Leaf {
                            side: random::index(rng, 4),
                            fraction: random::uniform(rng, 0.1, d.occlusion_max_fraction),
                        }),
                    };
                    state.leaf = Some(leaf);
                }
                let bbox = if d.exact_centres {
                    Some(centred(silhouette))
                } else {
                    let others = candidates
                        .iter()
                        .enumerate()
                        .filter(|(j, _)| *j != index)
                        .map(|(_, (_, o))| o);
                    boxes::unhidden(silhouette, others).map(|b| occlude(b, leaf))
                };
                let bbox = bbox.filter(|b| big_enough(b, &cam.intrinsics, d.min_box_px));
                seen.push(Seen {
                    object: *object,
                    bbox,
                    heights: silhouette.heights,
                    missed,
                });
            }
            frames.push(Frame {
                keyframe,
                camera,
                seen,
            });
        }
    }
    frames
}

/// The stems in view, stalks then weeds, each in index order.
fn candidates(s: &Scenario, scene: &Scene, view: &View) -> Vec<(Object, Silhouette)> {
    let d = &s.detector;
    let k = &view.intrinsics;
    let (w, h) = (f64::from(k.width), f64::from(k.height));
    // With exact centres the box must stay inside the image after its noise.
    let margin = if d.exact_centres {
        5.0 * d.sigma_px + 1.0
    } else {
        0.0
    };
    let x = view.centre().x;
    let reach = d.max_range_m + 1.0;
    let stalks = scene
        .stalks_between(x - reach, x + reach)
        .into_iter()
        .map(Object::Stalk);
    let weeds = scene
        .weeds_between(x - reach, x + reach)
        .into_iter()
        .map(Object::Weed);
    stalks
        .chain(weeds)
        .filter_map(|object| {
            let stem = object.stem(scene)?;
            let sil =
                boxes::silhouette(view, stem, &scene.wind, (margin, h - margin), d.max_range_m)?;
            let inside = if d.exact_centres {
                let b = centred(&sil);
                b[0] >= margin && b[2] <= w - margin
            } else {
                let (a, b) = (sil.axis[0].x, sil.axis[1].x);
                a.max(b) >= 0.0 && a.min(b) <= w
            };
            inside.then_some((object, sil))
        })
        .collect()
}

/// The silhouette's box, moved to centre on the projected axis.
fn centred(sil: &Silhouette) -> [f64; 4] {
    let c = sil.axis_centre();
    let half_w = 0.5 * (sil.bbox[2] - sil.bbox[0]);
    let half_h = 0.5 * (sil.bbox[3] - sil.bbox[1]);
    [c.x - half_w, c.y - half_h, c.x + half_w, c.y + half_h]
}

fn occlude(b: [f64; 4], leaf: Option<Leaf>) -> [f64; 4] {
    let Some(leaf) = leaf else { return b };
    let [u0, v0, u1, v1] = b;
    let (dw, dh) = (leaf.fraction * (u1 - u0), leaf.fraction * (v1 - v0));
    match leaf.side {
        0 => [u0, v0 + dh, u1, v1],
        1 => [u0, v0, u1, v1 - dh],
        2 => [u0 + dw, v0, u1, v1],
        _ => [u0, v0, u1 - dw, v1],
    }
}

/// Whether the part of a box inside the image is at least `min` px each way.
fn big_enough(b: &[f64; 4], k: &Intrinsics, min: f64) -> bool {
    let w = b[2].min(f64::from(k.width)) - b[0].max(0.0);
    let h = b[3].min(f64::from(k.height)) - b[1].max(0.0);
    w >= min.max(1e-9) && h >= min.max(1e-9)
}

/// (frame, seen) of every detected candidate whose object passes `keep`.
fn detected(frames: &[Frame], keep: impl Fn(&Object) -> bool) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (f, frame) in frames.iter().enumerate() {
        for (i, seen) in frame.seen.iter().enumerate() {
            if !seen.missed && seen.bbox.is_some() && keep(&seen.object) {
                out.push((f, i));
            }
        }
    }
    out
}

/// Weed stems (per camera) taken as stalk tracks, in random order until their
/// detections are `rate` of all.
fn pick_weeds(
    frames: &[Frame],
    n_real: usize,
    rate: f64,
    rng: &mut ChaCha8Rng,
) -> BTreeSet<(usize, Object)> {
    let mut counts: BTreeMap<(usize, Object), usize> = BTreeMap::new();
    for frame in frames {
        for seen in &frame.seen {
            if matches!(seen.object, Object::Weed(_)) && !seen.missed && seen.bbox.is_some() {
                *counts.entry((frame.camera, seen.object)).or_default() += 1;
            }
        }
    }
    let mut order: Vec<((usize, Object), usize)> = counts.into_iter().collect();
    for i in (1..order.len()).rev() {
        order.swap(i, random::index(rng, i + 1));
    }
    let target = if rate < 1.0 {
        rate / (1.0 - rate) * n_real as f64
    } else {
        0.0
    };
    let mut total = 0.0;
    let mut picked = BTreeSet::new();
    for (key, count) in order {
        let count = count as f64;
        if total + 0.5 * count > target {
            continue;
        }
        total += count;
        picked.insert(key);
    }
    picked
}

/// The other visible stem nearest (in box-centre u) to seen[i], if any.
fn nearest_other(seen: &[Seen], i: usize) -> Option<usize> {
    let centre = |b: &[f64; 4]| 0.5 * (b[0] + b[2]);
    let u = centre(&seen.get(i)?.bbox?);
    seen.iter()
        .enumerate()
        .filter(|(j, s)| *j != i && s.bbox.is_some())
        .filter_map(|(j, s)| Some((j, (centre(&s.bbox?) - u).abs())))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(j, _)| j)
}

/// The jittered box clipped to the image, or `None` when too small or, with exact
/// centres, pushed out of the image by its noise.
fn jitter(s: &Scenario, k: &Intrinsics, b: [f64; 4], rng: &mut ChaCha8Rng) -> Option<[f64; 4]> {
    let d = &s.detector;
    let (w, h) = (f64::from(k.width), f64::from(k.height));
    let b = if d.exact_centres {
        let shift = random::normal2(rng, d.sigma_px);
        let b = [
            b[0] + shift.x,
            b[1] + shift.y,
            b[2] + shift.x,
            b[3] + shift.y,
        ];
        if b[0] < 0.0 || b[1] < 0.0 || b[2] > w || b[3] > h {
            return None;
        }
        b
    } else {
        let e: [f64; 4] = std::array::from_fn(|_| d.edge_jitter_px * random::normal(rng));
        let (u0, u1) = (b[0] + e[0], b[2] + e[2]);
        let (v0, v1) = (b[1] + e[1], b[3] + e[3]);
        [
            u0.min(u1).clamp(0.0, w),
            v0.min(v1).clamp(0.0, h),
            u0.max(u1).clamp(0.0, w),
            v0.max(v1).clamp(0.0, h),
        ]
    };
    let min = d.min_box_px.max(1e-9);
    (b[2] - b[0] >= min && b[3] - b[1] >= min).then_some(b)
}

/// Ids in order, and tracks: one per (camera, tracked stem) until a long gap.
fn number(scene: &Scene, kept: Vec<Pending>, sigma_px: f64, break_after: u32) -> DetectorOutput {
    let mut out = DetectorOutput::default();
    let mut tracks: BTreeMap<(usize, Object), (u64, usize)> = BTreeMap::new();
    let mut next_track = 0_u64;
    for p in kept {
        let key = (p.camera, p.tracked);
        let track = match tracks.get(&key) {
            Some(&(id, last))
                if break_after == 0
                    || p.keyframe.saturating_sub(last + 1) < break_after as usize =>
            {
                id
            }
            _ => {
                next_track += 1;
                next_track - 1
            }
        };
        tracks.insert(key, (track, p.keyframe));
        out.detections.push(Detection {
            id: out.detections.len(),
            keyframe: p.keyframe,
            camera: p.camera,
            track,
            bbox: p.bbox,
            sigma_px,
        });
        out.labels.push(match p.covers {
            Object::Stalk(i) => scene.stalks.get(i).map(|s| s.id),
            Object::Weed(_) => None,
        });
        out.covers.push(p.covers);
        out.heights.push(p.heights);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chain_is_on_at_its_rate_in_runs_of_its_length() {
        let chain = Chain::new(0.15, 3.0);
        let mut rng = random::stream(1, Stream::Detector);
        let (mut state, mut on, mut runs) = (None, 0, 0);
        let n = 200_000;
        for _ in 0..n {
            let next = chain.step(state, &mut rng);
            if next && state != Some(true) {
                runs += 1;
            }
            on += usize::from(next);
            state = Some(next);
        }
        let rate = on as f64 / n as f64;
        let run = on as f64 / runs as f64;
        assert!((rate - 0.15).abs() < 0.01, "rate {rate}");
        assert!((run - 3.0).abs() < 0.15, "mean run {run}");
    }
}
