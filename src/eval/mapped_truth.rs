//! The truth of a map made from a bag (`rowslam map`), for evaluation only: the
//! frontend never sees it. From the rendered run's `truth.json` and the bag's
//! `/truth/<side>/detections` (the visible part of every stalk, with its ID):
//! - the true pose at each of the map's keyframes, by stamp (`truth.frames`);
//! - each detection's label: where the run's truth lists the boxes its
//!   simulated detector published (`side_detections`), that box's true stalk,
//!   as the geometry-level graph's detections are labelled (DESIGN.md
//!   "Metrics"); for any other detector the truth box of the same frame it
//!   overlaps with IoU ≥ 0.5, else none (a false positive);
//! - the stalks seen: on ≥ 2 keyframes, by those labels where the simulator
//!   gave them, else by the truth boxes;
//! all in the map's ENU frame (its origin may be another fix than the truth's).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use crate::bag::cdr::{self, Decoded};
use crate::bag::stream::BagStream;
use crate::frontend::observations::Measurements;
use crate::geo::GeoOrigin;
use crate::graph::io::PoseRecord;
use crate::sim::Truth;

/// How the mapped detections get their true stalks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Labels {
    /// The simulated detector's own label of each box it published, where the
    /// run's truth lists them (`side_detections`); else as `Overlap`.
    Simulator,
    /// The truth box of the same frame the box overlaps with IoU ≥
    /// [`MIN_IOU`] (any other detector: rowslam's, a user's).
    Overlap,
}

/// A truth box counts for a detection from this IoU on.
pub const MIN_IOU: f64 = 0.5;

/// Intersection over union of two boxes [u0, v0, u1, v1].
pub fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let area = |r: &[f64; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Why the truth of a mapped run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum MappedTruthError {
    #[error(transparent)]
    Bag(#[from] crate::bag::BagError),
    #[error("{0}")]
    Mismatch(String),
}

/// The truth of the map made from `m` (keyframe stamps in absolute seconds),
/// whose world is ENU at `origin`; `truth_topics[c]` holds side camera c's truth
/// boxes in `bag`.
pub fn mapped_truth(
    run: &Truth,
    m: &Measurements,
    origin: Option<&GeoOrigin>,
    bag: &Path,
    truth_topics: &[String],
    labels: Labels,
) -> Result<Truth, MappedTruthError> {
    if run.frames.is_empty() {
        return Err(MappedTruthError::Mismatch(
            "the run's truth.json has no per-frame poses (not a rendered run)".into(),
        ));
    }
    let keyframe_ns: Vec<u64> = m
        .keyframe_stamps
        .iter()
        .map(|t| (t * 1e9).round() as u64)
        .collect();
    let index: BTreeMap<u64, usize> = keyframe_ns
        .iter()
        .enumerate()
        .map(|(k, t)| (*t, k))
        .collect();
    // (camera, keyframe) → the truth boxes there.
    let mut boxes: BTreeMap<(usize, usize), Vec<(u64, [f64; 4])>> = BTreeMap::new();
    for msg in BagStream::open(bag)? {
        let Some(camera) = truth_topics.iter().position(|t| *t == msg.topic) else {
            continue;
        };
        let Some(Ok(Decoded::Detections(d))) = cdr::decode(&msg.type_name, &msg.data) else {
            continue;
        };
        let (header, list) = *d;
        let t = header.stamp.nanoseconds();
        let Some(k) = nearest_keyframe(&index, t) else {
            continue;
        };
        let entry = boxes.entry((camera, k)).or_default();
        for b in list {
            let Ok(id) = b.id.parse::<u64>() else {
                continue;
            };
            let (cx, cy, w, h) = (b.center[0], b.center[1], b.size[0], b.size[1]);
            entry.push((id, [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0]));
        }
    }
    let simulated = match labels {
        Labels::Simulator => simulated_labels(run, &index),
        Labels::Overlap => BTreeMap::new(),
    };
    let detection_stalks: Vec<Option<u64>> = if simulated.is_empty() {
        m.detections.iter().map(|d| iou_label(&boxes, d)).collect()
    } else {
        m.detections
            .iter()
            .map(|d| {
                simulated
                    .get(&(d.camera, d.keyframe))?
                    .iter()
                    .find(|(b, _)| b.iter().zip(&d.bbox).all(|(x, y)| (x - y).abs() < 1e-6))?
                    .1
            })
            .collect()
    };
    let mut frames_of: BTreeMap<u64, BTreeSet<usize>> = BTreeMap::new();
    if simulated.is_empty() {
        for ((_, k), list) in &boxes {
            for (id, _) in list {
                frames_of.entry(*id).or_default().insert(*k);
            }
        }
    } else {
        for ((_, k), list) in &simulated {
            for (_, stalk) in list {
                if let Some(id) = stalk {
                    frames_of.entry(*id).or_default().insert(*k);
                }
            }
        }
    }
    let seen = frames_of
        .into_iter()
        .filter(|(_, f)| f.len() >= 2)
        .map(|(id, _)| id)
        .collect();
    let to_map = |p: &nalgebra::Vector3<f64>| match origin {
        Some(o) => {
            let (lat, lon, h) = run.origin.to_geodetic(p);
            o.to_enu(lat, lon, h)
        }
        None => *p,
    };
    let frame_poses: BTreeMap<u64, PoseRecord> = run
        .frames
        .iter()
        .map(|f| (f.stamp_ns, f.world_from_body))
        .collect();
    let trajectory = keyframe_ns
        .iter()
        .map(|t| {
            let (_, pose) = frame_poses
                .range(t.saturating_sub(1_000_000)..=t + 1_000_000)
                .min_by_key(|(s, _)| s.abs_diff(*t))
                .ok_or_else(|| {
                    MappedTruthError::Mismatch(format!(
                        "no true frame within 1 ms of keyframe stamp {t} ns"
                    ))
                })?;
            let mut pose = *pose;
            pose.translation = to_map(&pose.translation.into()).into();
            Ok(pose)
        })
        .collect::<Result<Vec<_>, MappedTruthError>>()?;
    let mut stalks = run.stalks.clone();
    for s in &mut stalks {
        s.ground_point = to_map(&s.ground_point);
    }
    Ok(Truth {
        origin: origin.copied().unwrap_or(run.origin),
        stalks,
        trajectory,
        detection_stalks,
        detection_keyframes: m.detections.iter().map(|d| d.keyframe).collect(),
        seed: run.seed,
        odometry_scale_error: None,
        frames: Vec::new(),
        side_detections: Vec::new(),
        seen_stalks: Some(seen),
        ..run.clone()
    })
}

/// The truth box of `d`'s frame it overlaps most, with IoU ≥ [`MIN_IOU`].
fn iou_label(
    boxes: &BTreeMap<(usize, usize), Vec<(u64, [f64; 4])>>,
    d: &crate::frontend::observations::Detection,
) -> Option<u64> {
    boxes
        .get(&(d.camera, d.keyframe))?
        .iter()
        .map(|(id, b)| (*id, iou(&d.bbox, b)))
        .filter(|(_, o)| *o >= MIN_IOU)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(id, _)| id)
}

/// The simulated detector's boxes at the keyframes with their true stalks:
/// (camera, keyframe) → (box, stalk).
fn simulated_labels(
    run: &Truth,
    index: &BTreeMap<u64, usize>,
) -> BTreeMap<(usize, usize), Vec<([f64; 4], Option<u64>)>> {
    let mut out: BTreeMap<(usize, usize), Vec<([f64; 4], Option<u64>)>> = BTreeMap::new();
    for d in &run.side_detections {
        if let Some(k) = nearest_keyframe(index, d.stamp_ns) {
            out.entry((d.camera, k))
                .or_default()
                .push((d.bbox, d.stalk));
        }
    }
    out
}

/// The keyframe whose stamp is within 1 ms of `t`.
fn nearest_keyframe(index: &BTreeMap<u64, usize>, t: u64) -> Option<usize> {
    index
        .range(t.saturating_sub(1_000_000)..=t + 1_000_000)
        .min_by_key(|(s, _)| s.abs_diff(t))
        .map(|(_, k)| *k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_by_hand() {
        let a = [0.0, 0.0, 10.0, 10.0];
        assert_eq!(iou(&a, &a), 1.0);
        // Half overlap along u: 50 / (100 + 100 − 50).
        assert!((iou(&a, &[5.0, 0.0, 15.0, 10.0]) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(iou(&a, &[20.0, 0.0, 30.0, 10.0]), 0.0);
    }
}
