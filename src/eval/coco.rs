//! COCO box detection scores: AP (IoU 0.50:0.05:0.95), AP50, AP75 and AR100,
//! as pycocotools' `COCOeval(gt, dt, "bbox")` computes them (cocodataset.org,
//! "Detection evaluation"; pycocotools/cocoeval.py), area range "all", at most
//! 100 detections per image. Re-implemented so that `rowslam eval-detections`
//! needs no Python; tests/detector.rs checks it against pycocotools.
//!
//! Per image and category: truth boxes marked `iscrowd` are "ignored" (a
//! detection matched to one is neither a hit nor a miss, and its IoU is the
//! intersection over the detection's own area); detections, highest score
//! first, take the unmatched truth box of highest IoU at or above the
//! threshold, preferring ones not ignored. Per category: detections of every
//! image sorted by score, precision made monotone, read at the 101 recall
//! points 0, 0.01, …, 1. AP averages over thresholds, recall points and the
//! categories that have truth.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The four scores, as fractions (pycocotools' `stats[0]`, `[1]`, `[2]`, `[8]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CocoScores {
    pub ap: f64,
    pub ap50: f64,
    pub ap75: f64,
    pub ar100: f64,
    pub images: usize,
    /// Truth boxes not `iscrowd`.
    pub truth_boxes: usize,
    pub crowd_boxes: usize,
    pub detections: usize,
}

/// Why the files could not be scored.
#[derive(Debug, thiserror::Error)]
pub enum CocoError {
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
}

#[derive(Clone, Debug, Deserialize)]
struct GtFile {
    images: Vec<GtImage>,
    annotations: Vec<GtBox>,
}

#[derive(Clone, Debug, Deserialize)]
struct GtImage {
    id: u64,
}

#[derive(Clone, Debug, Deserialize)]
struct GtBox {
    image_id: u64,
    category_id: u64,
    /// [x, y, width, height].
    bbox: [f64; 4],
    area: f64,
    #[serde(default)]
    iscrowd: u8,
}

/// One detection as a COCO results file has it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CocoDetection {
    pub image_id: u64,
    pub category_id: u64,
    /// [x, y, width, height].
    pub bbox: [f64; 4],
    pub score: f64,
}

/// Scores the results file `detections` against the truth file `truth`.
pub fn evaluate_files(truth: &Path, detections: &Path) -> Result<CocoScores, CocoError> {
    let read = |path: &Path| {
        std::fs::read(path).map_err(|e| CocoError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    };
    let gt: GtFile = serde_json::from_slice(&read(truth)?).map_err(|e| CocoError::File {
        path: truth.to_path_buf(),
        message: format!("not a COCO annotation file: {e}"),
    })?;
    let dt: Vec<CocoDetection> =
        serde_json::from_slice(&read(detections)?).map_err(|e| CocoError::File {
            path: detections.to_path_buf(),
            message: format!("not a COCO results list: {e}"),
        })?;
    let problem = |path: &Path, message: String| CocoError::File {
        path: path.to_path_buf(),
        message,
    };
    let images: Vec<u64> = gt.images.iter().map(|i| i.id).collect();
    let known: std::collections::BTreeSet<u64> = images.iter().copied().collect();
    for (i, a) in gt.annotations.iter().enumerate() {
        if !known.contains(&a.image_id) {
            return Err(problem(
                truth,
                format!("annotation {i} is on unknown image {}", a.image_id),
            ));
        }
        if !a.bbox.iter().chain([&a.area]).all(|v| v.is_finite()) {
            return Err(problem(
                truth,
                format!("annotation {i} has a non-finite box or area"),
            ));
        }
    }
    for (i, d) in dt.iter().enumerate() {
        if !known.contains(&d.image_id) {
            return Err(problem(
                detections,
                format!(
                    "detection {i} is on image {}, which the truth does not have",
                    d.image_id
                ),
            ));
        }
        if !d.bbox.iter().chain([&d.score]).all(|v| v.is_finite()) {
            return Err(problem(
                detections,
                format!("detection {i} has a non-finite box or score"),
            ));
        }
    }
    let truth_boxes: Vec<TruthBox> = gt
        .annotations
        .iter()
        .map(|a| TruthBox {
            image_id: a.image_id,
            category_id: a.category_id,
            bbox: a.bbox,
            area: a.area,
            crowd: a.iscrowd != 0,
        })
        .collect();
    Ok(evaluate(&images, &truth_boxes, &dt))
}

/// One truth box.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthBox {
    pub image_id: u64,
    pub category_id: u64,
    /// [x, y, width, height].
    pub bbox: [f64; 4],
    /// The annotation's area (for COCO's area ranges; "all" keeps every box).
    pub area: f64,
    pub crowd: bool,
}

const MAX_DETECTIONS: usize = 100;
const AREA_ALL: (f64, f64) = (0.0, 1e10);

/// COCOeval's IoU thresholds: numpy's linspace(0.5, 0.95, 10).
fn iou_thresholds() -> [f64; 10] {
    let step = (0.95 - 0.5) / 9.0;
    std::array::from_fn(|i| if i == 9 { 0.95 } else { 0.5 + i as f64 * step })
}

/// COCOeval's recall points: linspace(0, 1, 101).
fn recall_points() -> Vec<f64> {
    (0..=100)
        .map(|i| if i == 100 { 1.0 } else { i as f64 * 0.01 })
        .collect()
}

/// One image's matches for one category: per threshold, whether each of its
/// detections (highest score first) matched and whether it is ignored.
struct ImageMatches {
    scores: Vec<f64>,
    matched: Vec<Vec<bool>>,
    ignored: Vec<Vec<bool>>,
    truth_not_ignored: usize,
}

/// The scores of detections on `images` against `truth`.
pub fn evaluate(images: &[u64], truth: &[TruthBox], detections: &[CocoDetection]) -> CocoScores {
    let mut image_ids = images.to_vec();
    image_ids.sort_unstable();
    image_ids.dedup();
    let mut categories: Vec<u64> = truth
        .iter()
        .map(|t| t.category_id)
        .chain(detections.iter().map(|d| d.category_id))
        .collect();
    categories.sort_unstable();
    categories.dedup();
    let mut gt: BTreeMap<(u64, u64), Vec<&TruthBox>> = BTreeMap::new();
    for t in truth {
        gt.entry((t.image_id, t.category_id)).or_default().push(t);
    }
    let mut dt: BTreeMap<(u64, u64), Vec<&CocoDetection>> = BTreeMap::new();
    for d in detections {
        dt.entry((d.image_id, d.category_id)).or_default().push(d);
    }
    let thresholds = iou_thresholds();
    let recalls = recall_points();
    // precision[t][k] over recall points, recall[t][k]; None where no truth.
    let mut precision: Vec<Vec<Option<Vec<f64>>>> = vec![Vec::new(); thresholds.len()];
    let mut recall: Vec<Vec<Option<f64>>> = vec![Vec::new(); thresholds.len()];
    for &category in &categories {
        let per_image: Vec<ImageMatches> = image_ids
            .iter()
            .filter_map(|&image| {
                let g = gt.get(&(image, category)).map_or(&[][..], |v| &v[..]);
                let d = dt.get(&(image, category)).map_or(&[][..], |v| &v[..]);
                match_image(g, d, &thresholds)
            })
            .collect();
        let truth_count: usize = per_image.iter().map(|m| m.truth_not_ignored).sum();
        // All images' detections by score; a stable sort keeps image order on ties.
        let mut order: Vec<(usize, usize)> = per_image
            .iter()
            .enumerate()
            .flat_map(|(i, m)| (0..m.scores.len()).map(move |j| (i, j)))
            .collect();
        order.sort_by(|a, b| per_image[b.0].scores[b.1].total_cmp(&per_image[a.0].scores[a.1]));
        for (t, _) in thresholds.iter().enumerate() {
            if truth_count == 0 {
                precision[t].push(None);
                recall[t].push(None);
                continue;
            }
            let (mut tp, mut fp) = (0.0f64, 0.0f64);
            let mut rc = Vec::with_capacity(order.len());
            let mut pr = Vec::with_capacity(order.len());
            for &(i, j) in &order {
                if per_image[i].ignored[t][j] {
                    // Neither counted: cumsums repeat their last value.
                } else if per_image[i].matched[t][j] {
                    tp += 1.0;
                } else {
                    fp += 1.0;
                }
                rc.push(tp / truth_count as f64);
                pr.push(tp / (tp + fp + f64::EPSILON));
            }
            recall[t].push(Some(rc.last().copied().unwrap_or(0.0)));
            for i in (1..pr.len()).rev() {
                if pr[i] > pr[i - 1] {
                    pr[i - 1] = pr[i];
                }
            }
            let q: Vec<f64> = recalls
                .iter()
                .map(|&r| {
                    let idx = rc.partition_point(|&x| x < r);
                    pr.get(idx).copied().unwrap_or(0.0)
                })
                .collect();
            // numpy's loop stops at the first recall point past the curve:
            // every later point is 0 too, as `pr.get` gives (rc is sorted).
            precision[t].push(Some(q));
        }
    }
    let mean = |values: Vec<f64>| {
        if values.is_empty() {
            -1.0
        } else {
            values.iter().sum::<f64>() / values.len() as f64
        }
    };
    let ap_over = |ts: &[usize]| {
        mean(
            ts.iter()
                .flat_map(|&t| precision[t].iter().flatten().flatten().copied())
                .collect(),
        )
    };
    let all: Vec<usize> = (0..thresholds.len()).collect();
    CocoScores {
        ap: ap_over(&all),
        ap50: ap_over(&[0]),
        ap75: ap_over(&[5]),
        ar100: mean(recall.iter().flatten().flatten().copied().collect()),
        images: image_ids.len(),
        truth_boxes: truth.iter().filter(|t| !t.crowd).count(),
        crowd_boxes: truth.iter().filter(|t| t.crowd).count(),
        detections: detections.len(),
    }
}

/// COCOeval.evaluateImg for one image and category, area range "all".
fn match_image(
    gt: &[&TruthBox],
    dt: &[&CocoDetection],
    thresholds: &[f64],
) -> Option<ImageMatches> {
    if gt.is_empty() && dt.is_empty() {
        return None;
    }
    let ignore = |g: &TruthBox| g.crowd || g.area < AREA_ALL.0 || g.area > AREA_ALL.1;
    // Truth not ignored first (stable), detections by score (stable), at most 100.
    let mut gt: Vec<&TruthBox> = gt.to_vec();
    gt.sort_by_key(|g| ignore(g));
    let mut dt: Vec<&CocoDetection> = dt.to_vec();
    dt.sort_by(|a, b| b.score.total_cmp(&a.score));
    dt.truncate(MAX_DETECTIONS);
    let ious: Vec<Vec<f64>> = dt
        .iter()
        .map(|d| {
            gt.iter()
                .map(|g| box_iou(&d.bbox, &g.bbox, g.crowd))
                .collect()
        })
        .collect();
    let gt_ignored: Vec<bool> = gt.iter().map(|g| ignore(g)).collect();
    let mut matched = vec![vec![false; dt.len()]; thresholds.len()];
    let mut ignored = vec![vec![false; dt.len()]; thresholds.len()];
    for (t, &threshold) in thresholds.iter().enumerate() {
        let mut gt_taken = vec![false; gt.len()];
        for (di, d) in dt.iter().enumerate() {
            let mut best_iou = threshold.min(1.0 - 1e-10);
            let mut best: Option<usize> = None;
            for gi in 0..gt.len() {
                if gt_taken[gi] && !gt[gi].crowd {
                    continue;
                }
                // Matched to a box that counts: stop before the ignored ones.
                if best.is_some_and(|m| !gt_ignored[m]) && gt_ignored[gi] {
                    break;
                }
                if ious[di][gi] < best_iou {
                    continue;
                }
                best_iou = ious[di][gi];
                best = Some(gi);
            }
            match best {
                Some(m) => {
                    ignored[t][di] = gt_ignored[m];
                    matched[t][di] = true;
                    gt_taken[m] = true;
                }
                None => {
                    // Unmatched detections outside the area range are ignored.
                    let area = d.bbox[2] * d.bbox[3];
                    ignored[t][di] = area < AREA_ALL.0 || area > AREA_ALL.1;
                }
            }
        }
    }
    Some(ImageMatches {
        scores: dt.iter().map(|d| d.score).collect(),
        matched,
        ignored,
        truth_not_ignored: gt_ignored.iter().filter(|i| !**i).count(),
    })
}

/// COCO's box IoU ([x, y, w, h]); against a crowd box, intersection over the
/// detection's area.
fn box_iou(d: &[f64; 4], g: &[f64; 4], crowd: bool) -> f64 {
    let w = ((d[0] + d[2]).min(g[0] + g[2]) - d[0].max(g[0])).max(0.0);
    let h = ((d[1] + d[3]).min(g[1] + g[3]) - d[1].max(g[1])).max(0.0);
    let inter = w * h;
    let union = if crowd {
        d[2] * d[3]
    } else {
        d[2] * d[3] + g[2] * g[3] - inter
    };
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(image_id: u64, bbox: [f64; 4], crowd: bool) -> TruthBox {
        TruthBox {
            image_id,
            category_id: 1,
            bbox,
            area: bbox[2] * bbox[3],
            crowd,
        }
    }

    fn det(image_id: u64, bbox: [f64; 4], score: f64) -> CocoDetection {
        CocoDetection {
            image_id,
            category_id: 1,
            bbox,
            score,
        }
    }

    #[test]
    fn perfect_detections_score_one() {
        let gt = [
            truth(1, [0.0, 0.0, 10.0, 50.0], false),
            truth(2, [5.0, 5.0, 20.0, 40.0], false),
        ];
        let dt = [
            det(1, [0.0, 0.0, 10.0, 50.0], 0.9),
            det(2, [5.0, 5.0, 20.0, 40.0], 0.8),
        ];
        let s = evaluate(&[1, 2], &gt, &dt);
        for v in [s.ap, s.ap50, s.ap75, s.ar100] {
            assert!((v - 1.0).abs() < 1e-12, "{s:?}");
        }
    }

    #[test]
    fn a_box_at_iou_two_thirds_counts_below_0_7_by_hand() {
        // IoU = 10·40 / (10·60) = 2/3: a hit at thresholds 0.50–0.65 (4 of 10).
        let gt = [truth(1, [0.0, 0.0, 10.0, 60.0], false)];
        let dt = [det(1, [0.0, 0.0, 10.0, 40.0], 0.9)];
        let s = evaluate(&[1], &gt, &dt);
        // Precision is tp / (tp + fp + ε), as pycocotools (np.spacing(1)).
        assert!((s.ap50 - 1.0).abs() < 1e-12);
        assert_eq!(s.ap75, 0.0);
        assert!((s.ap - 0.4).abs() < 1e-12);
        assert!((s.ar100 - 0.4).abs() < 1e-12);
    }

    #[test]
    fn a_false_positive_above_the_hit_halves_the_precision_by_hand() {
        // Ranked: miss (0.9), hit (0.8). Precision at recall 1 is 1/2, made
        // monotone back to recall 0: AP50 = 0.5; the second truth box is never
        // found, so recall tops at 1/2 and 50 of 101 points read 0.5.
        let gt = [
            truth(1, [0.0, 0.0, 10.0, 10.0], false),
            truth(1, [50.0, 0.0, 10.0, 10.0], false),
        ];
        let dt = [
            det(1, [100.0, 0.0, 10.0, 10.0], 0.9),
            det(1, [0.0, 0.0, 10.0, 10.0], 0.8),
        ];
        let s = evaluate(&[1], &gt, &dt);
        assert!((s.ap50 - 0.5 * 51.0 / 101.0).abs() < 1e-12, "{}", s.ap50);
        assert!((s.ar100 - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_detection_on_a_crowd_box_is_neither_hit_nor_miss() {
        let gt = [
            truth(1, [0.0, 0.0, 10.0, 10.0], false),
            truth(1, [50.0, 0.0, 4.0, 10.0], true),
        ];
        let dt = [
            det(1, [50.0, 0.0, 4.0, 10.0], 0.95),
            det(1, [0.0, 0.0, 10.0, 10.0], 0.9),
        ];
        let s = evaluate(&[1], &gt, &dt);
        assert!((s.ap - 1.0).abs() < 1e-12 && s.ar100 == 1.0, "{s:?}");
        assert_eq!((s.truth_boxes, s.crowd_boxes), (1, 1));
    }

    #[test]
    fn no_detections_score_zero_and_no_truth_scores_minus_one() {
        let gt = [truth(1, [0.0, 0.0, 10.0, 10.0], false)];
        assert_eq!(evaluate(&[1], &gt, &[]).ap, 0.0);
        assert_eq!(
            evaluate(&[1], &[], &[det(1, [0.0, 0.0, 1.0, 1.0], 0.5)]).ap,
            -1.0
        );
    }
}
