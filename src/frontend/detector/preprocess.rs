//! The detector's input tensor from an RGB frame: resized by area averaging
//! (each input pixel weighted by its overlap, as OpenCV's `INTER_AREA`; at the
//! training frames' exact 2× it is the 2×2 mean the training script's PIL
//! `Image.BOX` takes), rounded to 8 bits as training saw it, scaled and
//! normalised per channel, in NCHW order.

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
    // One table per channel: an 8-bit value's normalised float.
    let table: [[f32; 256]; 3] = std::array::from_fn(|c| {
        std::array::from_fn(|v| (v as f32 * format.scale - format.mean[c]) / format.std[c])
    });
    let mut out = vec![0.0f32; 3 * plane];
    for (i, px) in resized.chunks_exact(3).enumerate() {
        for c in 0..3 {
            out[c * plane + i] = table[c][usize::from(px[c])];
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
    if w % width == 0 && h % height == 0 {
        return resize_by_blocks(frame, w / width, h / height);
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

/// An integer factor: the mean of each `kx`×`ky` block, rounded half up, in
/// integers (the same values as the general path, a tenth of its time).
fn resize_by_blocks(frame: &ColorFrame, kx: usize, ky: usize) -> Vec<u8> {
    let w = frame.width as usize;
    let (width, height) = (w / kx, frame.height as usize / ky);
    let n = (kx * ky) as u32;
    let mut sums = vec![0u32; width * 3];
    let mut out = Vec::with_capacity(width * height * 3);
    for oy in 0..height {
        sums.iter_mut().for_each(|v| *v = 0);
        for row in frame.rgb[oy * ky * w * 3..(oy + 1) * ky * w * 3].chunks_exact(w * 3) {
            for (x, px) in row.chunks_exact(3).enumerate() {
                let o = (x / kx) * 3;
                for c in 0..3 {
                    sums[o + c] += u32::from(px[c]);
                }
            }
        }
        out.extend(sums.iter().map(|&v| ((2 * v + n) / (2 * n)) as u8));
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
    fn the_integer_path_equals_the_general_one() {
        // 6×4 → 3×2 and 2×1 by blocks, against the overlap-weighted path.
        let rgb: Vec<u8> = (0..6 * 4 * 3)
            .map(|i| ((i * 37 + 11) % 256) as u8)
            .collect();
        let f = frame(6, 4, rgb);
        for (w, h) in [(3, 2), (2, 1), (6, 2)] {
            let (xs, ys) = (footprints(6, w), footprints(4, h));
            let mut general = Vec::new();
            for row in &ys {
                for col in &xs {
                    for c in 0..3 {
                        let (mut sum, mut total) = (0.0, 0.0);
                        for &(y, wy) in row {
                            for &(x, wx) in col {
                                sum += wy * wx * f64::from(f.rgb[(y * 6 + x) * 3 + c]);
                                total += wy * wx;
                            }
                        }
                        general.push((sum / total).round() as u8);
                    }
                }
            }
            assert_eq!(resize_area(&f, w, h), general, "{w}×{h}");
        }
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
