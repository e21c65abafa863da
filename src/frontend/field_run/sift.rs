//! SIFT features inside a frame's stalk boxes (OpenCV's SIFT, Lowe 2004), and
//! their matches between two frames of one track: mutual nearest neighbours
//! that also pass Lowe's ratio test, the paper's SfM input.

use opencv::core::{KeyPoint, Mat, Vector};
use opencv::features2d::SIFT;
use opencv::prelude::*;

/// The features of one box: pixel positions and 128-float descriptors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoxFeatures {
    pub points: Vec<[f32; 2]>,
    pub descriptors: Vec<[f32; 128]>,
}

/// A SIFT detector kept across frames.
pub struct SiftExtractor {
    sift: opencv::core::Ptr<SIFT>,
    /// Strongest keypoints kept per box.
    per_box: usize,
}

impl SiftExtractor {
    /// OpenCV's SIFT with 3 layers per octave, edge threshold 10 and σ 1.6 (its
    /// defaults) and the given contrast threshold (OpenCV's default 0.04).
    pub fn new(per_box: usize, contrast: f64) -> opencv::Result<SiftExtractor> {
        Ok(SiftExtractor {
            sift: SIFT::create(0, 3, contrast, 10.0, 1.6)?,
            per_box,
        })
    }

    /// The features inside each of `boxes` ([u0, v0, u1, v1] px) of a grey
    /// frame, one list per box; a keypoint in two boxes counts for both.
    pub fn in_boxes(
        &mut self,
        grey: &[u8],
        width: u32,
        height: u32,
        boxes: &[[f64; 4]],
    ) -> opencv::Result<Vec<BoxFeatures>> {
        let (w, h) = (width as usize, height as usize);
        if boxes.is_empty() || grey.len() != w * h {
            return Ok(vec![BoxFeatures::default(); boxes.len()]);
        }
        let clamp = |b: &[f64; 4]| -> [usize; 4] {
            let u = |x: f64| (x.max(0.0) as usize).min(w);
            let v = |y: f64| (y.max(0.0) as usize).min(h);
            [
                u(b[0].floor()),
                v(b[1].floor()),
                u(b[2].ceil()),
                v(b[3].ceil()),
            ]
        };
        let mut mask = vec![0u8; w * h];
        for b in boxes {
            let [u0, v0, u1, v1] = clamp(b);
            for row in v0..v1 {
                mask[row * w + u0..row * w + u1].fill(255);
            }
        }
        let image = Mat::new_rows_cols_with_data(height as i32, width as i32, grey)?;
        let mask = Mat::new_rows_cols_with_data(height as i32, width as i32, &mask)?;
        let mut keypoints = Vector::<KeyPoint>::new();
        let mut descriptors = Mat::default();
        self.sift
            .detect_and_compute(&image, &mask, &mut keypoints, &mut descriptors, false)?;
        let flat: &[f32] = if keypoints.is_empty() {
            &[]
        } else {
            descriptors.data_typed::<f32>()?
        };
        let mut out = vec![BoxFeatures::default(); boxes.len()];
        let mut order: Vec<(usize, f32)> = keypoints
            .iter()
            .enumerate()
            .map(|(i, k)| (i, k.response()))
            .collect();
        // Strongest first, ties by index: deterministic.
        order.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        for (i, _) in order {
            let k = keypoints.get(i)?;
            let (x, y) = (f64::from(k.pt().x), f64::from(k.pt().y));
            let Some(d) = flat.get(128 * i..128 * (i + 1)) else {
                continue;
            };
            for (b, features) in boxes.iter().zip(out.iter_mut()) {
                let inside = x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3];
                if inside && features.points.len() < self.per_box {
                    features.points.push([k.pt().x, k.pt().y]);
                    let mut descriptor = [0f32; 128];
                    descriptor.copy_from_slice(d);
                    features.descriptors.push(descriptor);
                }
            }
        }
        Ok(out)
    }
}

fn distance2(a: &[f32; 128], b: &[f32; 128]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Index and squared distance of the nearest and the second-nearest of `set`.
fn two_nearest(d: &[f32; 128], set: &[[f32; 128]]) -> Option<(usize, f32, f32)> {
    let mut best = (usize::MAX, f32::INFINITY, f32::INFINITY);
    for (j, e) in set.iter().enumerate() {
        let dist = distance2(d, e);
        if dist < best.1 {
            best = (j, dist, best.1);
        } else if dist < best.2 {
            best.2 = dist;
        }
    }
    (best.0 != usize::MAX).then_some(best)
}

/// Matches (index in `a`, index in `b`): each the other's nearest neighbour
/// (cross-check), with the nearest closer than `ratio` × the second nearest
/// (Lowe's ratio test, 0.8 in his paper).
pub fn match_features(a: &BoxFeatures, b: &BoxFeatures, ratio: f32) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (i, d) in a.descriptors.iter().enumerate() {
        let Some((j, d1, d2)) = two_nearest(d, &b.descriptors) else {
            continue;
        };
        // Squared distances: compare with ratio².
        if d2.is_finite() && d1 >= ratio * ratio * d2 {
            continue;
        }
        let back = two_nearest(&b.descriptors[j], &a.descriptors).map(|n| n.0);
        if back == Some(i) {
            out.push((i, j));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textured patch shifted by (5, 3) px between two frames: the matches
    /// inside the box carry the shift.
    #[test]
    fn features_in_a_box_match_across_a_shift() {
        let (w, h) = (160u32, 120u32);
        let texture = |x: i64, y: i64| -> u8 {
            let v = ((x * 7919 + y * 104_729) ^ (x * y * 31)) as u64;
            let n = v.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 56;
            // Blocks of 4 px so SIFT finds blobs at a few scales.
            if (x / 4 + y / 4) % 3 == 0 {
                n as u8
            } else {
                (255 - n) as u8 / 2
            }
        };
        let frame = |dx: i64, dy: i64| -> Vec<u8> {
            (0..h as i64)
                .flat_map(|y| (0..w as i64).map(move |x| texture(x - dx, y - dy)))
                .collect()
        };
        let mut sift = SiftExtractor::new(200, 0.04).unwrap();
        let a = sift
            .in_boxes(&frame(0, 0), w, h, &[[20.0, 20.0, 100.0, 100.0]])
            .unwrap();
        let b = sift
            .in_boxes(&frame(5, 3), w, h, &[[25.0, 23.0, 105.0, 103.0]])
            .unwrap();
        assert!(a[0].points.len() > 10, "{} keypoints", a[0].points.len());
        let m = match_features(&a[0], &b[0], 0.8);
        assert!(m.len() > 5, "{} matches", m.len());
        let good = m
            .iter()
            .filter(|(i, j)| {
                let (p, q) = (a[0].points[*i], b[0].points[*j]);
                ((q[0] - p[0]) - 5.0).abs() < 1.0 && ((q[1] - p[1]) - 3.0).abs() < 1.0
            })
            .count();
        assert!(good as f64 >= 0.9 * m.len() as f64, "{good} of {}", m.len());
        assert!(a[0].points.iter().all(|p| p[0] >= 20.0 && p[0] <= 100.0));
    }
}
