//! From the network's outputs to boxes: the score threshold, the centre-net
//! decoding of peaks and their edge distances, and greedy non-maximum
//! suppression.

/// One detected stalk: [x_min, y_min, x_max, y_max] in the frame's pixel edges.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    pub bbox: [f64; 4],
    pub score: f64,
}

/// A centre-net model's outputs for one frame: `scores` (H×W, zero except at
/// the peaks the graph kept) and `ltrb` (4×H×W: distances from each cell's
/// centre to the box's left, top, right and bottom edges, input pixels).
pub struct CenterNetOutput<'a> {
    pub scores: &'a [f32],
    pub ltrb: &'a [f32],
    pub width: usize,
    pub height: usize,
    /// Input pixels per output cell; cell (i, j)'s centre is at
    /// (stride·(j + ½), stride·(i + ½)) in input pixel edges.
    pub stride: f64,
}

/// The boxes above `threshold`, at most `top_k` before suppression, scaled from
/// the input to the frame by (`sx`, `sy`) and clipped to it (`frame_w`×`frame_h`).
pub fn decode_center_net(
    out: &CenterNetOutput,
    threshold: f32,
    top_k: usize,
    (sx, sy): (f64, f64),
    (frame_w, frame_h): (f64, f64),
) -> Vec<Detection> {
    let plane = out.width * out.height;
    let mut peaks: Vec<(usize, f32)> = out
        .scores
        .iter()
        .enumerate()
        .filter(|&(_, &s)| s > threshold)
        .map(|(i, &s)| (i, s))
        .collect();
    // Highest first; ties in the order of the cells, as the training script's
    // stable sort.
    peaks.sort_by(|a, b| b.1.total_cmp(&a.1));
    peaks.truncate(top_k);
    peaks
        .into_iter()
        .map(|(i, s)| {
            let (row, col) = (i / out.width, i % out.width);
            let cx = out.stride * (col as f64 + 0.5);
            let cy = out.stride * (row as f64 + 0.5);
            let d = |k: usize| f64::from(out.ltrb[k * plane + i]);
            Detection {
                bbox: [
                    ((cx - d(0)) * sx).clamp(0.0, frame_w),
                    ((cy - d(1)) * sy).clamp(0.0, frame_h),
                    ((cx + d(2)) * sx).clamp(0.0, frame_w),
                    ((cy + d(3)) * sy).clamp(0.0, frame_h),
                ],
                score: f64::from(s),
            }
        })
        .collect()
}

/// Intersection over union of two boxes (0 when either is empty).
pub fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Greedy non-maximum suppression: highest score first, dropping every box
/// that overlaps a kept one by more than `max_iou`; empty boxes are dropped.
pub fn suppress(mut boxes: Vec<Detection>, max_iou: f64) -> Vec<Detection> {
    boxes.retain(|d| d.bbox[2] > d.bbox[0] && d.bbox[3] > d.bbox[1] && d.score.is_finite());
    boxes.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Detection> = Vec::with_capacity(boxes.len());
    for d in boxes {
        if kept.iter().all(|k| iou(&k.bbox, &d.bbox) <= max_iou) {
            kept.push(d);
        }
    }
    kept
}

/// One box per stalk for tracking: the detector sometimes boxes a stalk twice,
/// whole and the part below a leaf, overlapping by less than NMS's IoU. A box
/// whose columns lie at least `min_cover` inside those of a higher-scoring box
/// it overlaps is dropped (`boxes` sorted by score, as [`suppress`] leaves
/// them). Stalks side by side in the image are one box to the detector anyway.
pub fn suppress_stacked(boxes: Vec<Detection>, min_cover: f64) -> Vec<Detection> {
    let mut kept: Vec<Detection> = Vec::with_capacity(boxes.len());
    for d in boxes {
        let stacked = kept.iter().any(|k| {
            let cols = (k.bbox[2].min(d.bbox[2]) - k.bbox[0].max(d.bbox[0])).max(0.0);
            let rows = k.bbox[3].min(d.bbox[3]) - k.bbox[1].max(d.bbox[1]);
            let narrower = (d.bbox[2] - d.bbox[0]).min(k.bbox[2] - k.bbox[0]);
            rows > 0.0 && narrower > 0.0 && cols >= min_cover * narrower
        });
        if !stacked {
            kept.push(d);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stalks_part_box_under_its_whole_box_goes() {
        let d = |b: [f64; 4], score: f64| Detection { bbox: b, score };
        // Frame 188 of a conventional row: whole stalk, and its lower part.
        let whole = d([33.0, 0.0, 83.0, 361.0], 0.9);
        let part = d([37.0, 160.0, 84.0, 357.0], 0.6);
        assert!(iou(&whole.bbox, &part.bbox) <= 0.5, "NMS keeps both");
        let next = d([200.0, 0.0, 240.0, 350.0], 0.5);
        let kept = suppress_stacked(vec![whole.clone(), part, next.clone()], 0.7);
        assert_eq!(kept, vec![whole, next]);
        // Boxes that share few columns are two stalks.
        let a = d([0.0, 0.0, 40.0, 300.0], 0.9);
        let b = d([25.0, 0.0, 65.0, 300.0], 0.8);
        assert_eq!(suppress_stacked(vec![a, b], 0.7).len(), 2);
    }

    #[test]
    fn iou_of_boxes_by_hand() {
        // 10×10 and 10×10 sharing a 5×10 strip: 50 / 150.
        let a = [0.0, 0.0, 10.0, 10.0];
        assert!((iou(&a, &[5.0, 0.0, 15.0, 10.0]) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(iou(&a, &[20.0, 0.0, 30.0, 10.0]), 0.0);
        assert_eq!(iou(&a, &a), 1.0);
    }

    #[test]
    fn suppression_keeps_the_best_of_each_overlapping_group() {
        let d = |x: f64, s: f64| Detection {
            bbox: [x, 0.0, x + 10.0, 100.0],
            score: s,
        };
        let kept = suppress(
            vec![d(0.0, 0.6), d(1.0, 0.9), d(30.0, 0.5), d(2.0, 0.1)],
            0.5,
        );
        assert_eq!(kept, vec![d(1.0, 0.9), d(30.0, 0.5)]);
    }

    #[test]
    fn a_peak_decodes_to_its_cells_centre_plus_its_distances() {
        // 2×3 cells at stride 4; the peak at row 1, column 2: centre (10, 6).
        let mut scores = vec![0.0f32; 6];
        scores[5] = 0.8;
        scores[0] = 0.05;
        let mut ltrb = vec![0.0f32; 24];
        for (k, v) in [1.0f32, 2.0, 3.0, 4.0].into_iter().enumerate() {
            ltrb[k * 6 + 5] = v;
        }
        let out = CenterNetOutput {
            scores: &scores,
            ltrb: &ltrb,
            width: 3,
            height: 2,
            stride: 4.0,
        };
        let d = decode_center_net(&out, 0.1, 100, (2.0, 2.0), (24.0, 16.0));
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].bbox, [18.0, 8.0, 24.0, 16.0]); // x_max 26 clipped to 24
        assert!((d[0].score - 0.8).abs() < 1e-6);
    }
}
