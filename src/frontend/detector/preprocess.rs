//! The detector's input tensor from an RGB frame: resized by area averaging (a
//! box filter, as the training script's PIL `Image.BOX`), rounded to 8 bits as
//! training saw it, scaled and normalised per channel, in NCHW order.

use crate::bag::image::ColorFrame;

/// What a model expects of its input, from its metadata.
#[derive(Clone, Debug, PartialEq)]
pub struct InputFormat {
    pub width: usize,
    pub height: usize,
    /// Multiplies the 8-bit value before the mean is taken off (1/255).
    pub scale: f32,
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

/// The frame as a 1×3×H×W tensor's values.
pub fn input_tensor(frame: &ColorFrame, format: &InputFormat) -> Vec<f32> {
    let resized = resize_area(frame, format.width, format.height);
    let plane = format.width * format.height;
    let mut out = vec![0.0f32; 3 * plane];
    for (i, px) in resized.chunks_exact(3).enumerate() {
        for c in 0..3 {
            out[c * plane + i] = (f32::from(px[c]) * format.scale - format.mean[c]) / format.std[c];
        }
    }
    out
}

/// RGB8 resized to `width`×`height`: each output pixel the mean of the input
/// pixels under its footprint, partial pixels weighted by their overlap.
pub fn resize_area(frame: &ColorFrame, width: usize, height: usize) -> Vec<u8> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    if (w, h) == (width, height) {
        return frame.rgb.clone();
    }
    let xs = footprints(w, width);
    let ys = footprints(h, height);
    let mut out = vec![0u8; width * height * 3];
    for (oy, row_weights) in ys.iter().enumerate() {
        for (ox, col_weights) in xs.iter().enumerate() {
            let mut sum = [0.0f64; 3];
            let mut total = 0.0;
            for &(y, wy) in row_weights {
                for &(x, wx) in col_weights {
                    let k = (y * w + x) * 3;
                    let wgt = wy * wx;
                    for c in 0..3 {
                        sum[c] += wgt * f64::from(frame.rgb[k + c]);
                    }
                    total += wgt;
                }
            }
            let o = (oy * width + ox) * 3;
            for c in 0..3 {
                out[o + c] = (sum[c] / total).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    out
}

/// For each of `n_out` output pixels, the input pixels it covers and by how much.
fn footprints(n_in: usize, n_out: usize) -> Vec<Vec<(usize, f64)>> {
    let step = n_in as f64 / n_out as f64;
    (0..n_out)
        .map(|o| {
            let (a, b) = (o as f64 * step, (o + 1) as f64 * step);
            let first = a.floor() as usize;
            let last = (b.ceil() as usize).min(n_in).max(first + 1);
            (first..last)
                .map(|i| {
                    let overlap = (b.min(i as f64 + 1.0) - a.max(i as f64)).max(0.0);
                    (i.min(n_in - 1), overlap)
                })
                .filter(|&(_, wgt)| wgt > 0.0)
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(width: u32, height: u32, rgb: Vec<u8>) -> ColorFrame {
        ColorFrame { width, height, rgb }
    }

    #[test]
    fn halving_averages_each_two_by_two_block() {
        // 4×2 → 2×1: blocks (0, 10, 20, 30) and (100, 110, 120, 131) per channel.
        let grey = [0u8, 10, 100, 110, 20, 30, 120, 131];
        let rgb = grey.iter().flat_map(|&g| [g, g / 2, 255 - g]).collect();
        let out = resize_area(&frame(4, 2, rgb), 2, 1);
        assert_eq!(out, vec![15, 8, 240, 115, 58, 140]);
    }

    #[test]
    fn a_fractional_factor_weights_partial_pixels_by_overlap() {
        // 3 → 2 pixels: [0, 1.5) and [1.5, 3): (0·1 + 30·0.5)/1.5 = 10 and (30·0.5 + 90)/1.5 = 70.
        let rgb = [0u8, 30, 90].iter().flat_map(|&g| [g, g, g]).collect();
        assert_eq!(
            resize_area(&frame(3, 1, rgb), 2, 1),
            vec![10, 10, 10, 70, 70, 70]
        );
    }

    #[test]
    fn the_tensor_is_planar_and_normalised() {
        let format = InputFormat {
            width: 1,
            height: 1,
            scale: 1.0 / 255.0,
            mean: [0.5, 0.0, 1.0],
            std: [0.5, 1.0, 2.0],
        };
        let t = input_tensor(&frame(1, 1, vec![255, 0, 51]), &format);
        assert!(
            (t[0] - 1.0).abs() < 1e-6 && t[1] == 0.0 && (t[2] - (0.2 - 1.0) / 2.0).abs() < 1e-6
        );
    }
}
