//! A RealSense D400-like depth model: the true depth per pixel becomes the 16-bit
//! millimetre image an aligned depth stream gives, with noise and holes.
//!
//! - Noise: σ_z = z²·subpixel / (fx·baseline), Intel's depth RMS error formula
//!   (Grunnet-Jepsen et al., "Tuning depth cameras for best performance", Intel
//!   RealSense white paper, and the D400 series datasheet), drawn per pixel.
//! - Holes (0): outside [min_depth, max_depth] (the D435's Min-Z is ≈0.2 m at
//!   640×480, 0.28 m at 1280×720); near depth discontinuities, where the stereo
//!   window straddles two surfaces or one imager is occluded; in blocks on thin
//!   surfaces (leaves, weeds), where matching fails; and random dropouts.
//!
//! Every draw is a hash of (noise seed, pixel), never of thread or time, so a frame
//! is reproducible bit for bit. The Gaussian is the Irwin–Hall sum of four 12-bit
//! uniforms (variance exact, tails cut at ±3.46σ), much cheaper than Box–Muller.

use super::params::DepthParams;
use super::shading::{hash3, mix64};

/// Pixel-aligned inputs of the depth model.
pub(super) struct DepthInput<'a> {
    pub width: usize,
    pub height: usize,
    /// True camera depth (m); +∞ where nothing was hit.
    pub z: &'a [f32],
    /// Whether the pixel shows a thin surface (leaf, weed).
    pub thin: &'a [bool],
    /// Focal length (px) of the depth image.
    pub fx: f64,
}

/// `x.round()` (half away from zero) without the libm call: truncate, then step
/// by the exact remainder. Beyond 2^52 every f64 is an integer already.
#[inline]
fn round(x: f64) -> f64 {
    if !(x.abs() < 4_503_599_627_370_496.0) {
        return x;
    }
    let t = x as i64 as f64;
    let r = x - t;
    // Branch-free: the remainder is a coin flip, a branch on it mispredicts.
    t + f64::from(u8::from(r >= 0.5)) - f64::from(u8::from(r <= -0.5))
}

/// The noise-free depth in mm: 0 outside the range or where nothing was hit.
fn quantise(z: f64, d: &DepthParams) -> u16 {
    if z.is_finite() && z >= d.min_depth_m && z <= d.max_depth_m {
        round(z * 1000.0).clamp(1.0, 65535.0) as u16
    } else {
        0
    }
}

/// The depth image (mm, 0 = hole) for `input` under `d`, seeded by `seed`.
pub(super) fn depth_image(input: &DepthInput, d: &DepthParams, seed: u64) -> Vec<u16> {
    let (w, h, z) = (input.width, input.height, input.z);
    if !d.noise {
        return z.iter().map(|&v| quantise(f64::from(v), d)).collect();
    }
    let edge = edge_band(input, d);
    let k = d.subpixel / (input.fx * d.baseline_m);
    let p_edge = (d.edge_hole_probability * 65536.0) as u64;
    let p_thin = (d.thin_hole_probability * 65536.0) as u64;
    let p_drop = (d.dropout_probability * 65536.0) as u64;
    let mut out = vec![0u16; w * h];
    let seed_mixed = mix64(seed ^ 0x0de9);
    for y in 0..h {
        // The 3×3 thin-surface block's hash, kept while x stays in one block.
        let mut block: Option<(usize, u64)> = None;
        let row = y * w..(y + 1) * w;
        let pixels = z[row.clone()]
            .iter()
            .zip(&edge[row.clone()])
            .zip(&input.thin[row.clone()])
            .zip(&mut out[row]);
        for (x, (((&zf, &on_edge), &thin), o)) in pixels.enumerate() {
            let zt = f64::from(zf);
            if !zt.is_finite() {
                continue;
            }
            let i = y * w + x;
            let hash = mix64(seed_mixed ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
            let holes = mix64(hash);
            let mut hole = on_edge & ((holes & 0xffff) < p_edge);
            if thin {
                let bx = x / 3;
                let b = match block {
                    Some((cached, b)) if cached == bx => b,
                    _ => {
                        let b = hash3(seed, bx as u64, (y / 3) as u64, 0x7415);
                        block = Some((bx, b));
                        b
                    }
                };
                hole |= (b & 0xffff) < p_thin;
            }
            hole |= ((holes >> 16) & 0xffff) < p_drop;
            let s: u64 = (0..4).map(|b| (hash >> (12 * b)) & 0xfff).sum();
            let normal = (s as f64 + 2.0 - 2.0 * 4096.0) / 4096.0 * 3f64.sqrt();
            // Holes are random draws: select, don't branch, on them.
            let value = quantise(zt + k * zt * zt * normal, d);
            *o = if hole { 0 } else { value };
        }
    }
    out
}

/// Pixels within `edge_hole_px` of a depth jump larger than `edge_threshold`·z
/// (or of the boundary of anything drawn against empty sky).
fn edge_band(input: &DepthInput, d: &DepthParams) -> Vec<bool> {
    let (w, h, z) = (input.width, input.height, input.z);
    let thr = d.edge_threshold as f32;
    let mut mark = vec![false; w * h];
    for y in 0..h {
        let row = &z[y * w..(y + 1) * w];
        let up = (y > 0).then(|| &z[(y - 1) * w..y * w]);
        let down = (y + 1 < h).then(|| &z[(y + 1) * w..(y + 2) * w]);
        for (x, m) in mark[y * w..(y + 1) * w].iter_mut().enumerate() {
            let zi = row[x];
            if !zi.is_finite() {
                continue;
            }
            let jump = |zj: f32| zj.is_finite() && (zi - zj) > thr * zi;
            // `|`, not `||`: four cheap tests beat unpredictable branches.
            *m = (x > 0 && jump(row[x - 1]))
                | (x + 1 < w && jump(row[x + 1]))
                | up.is_some_and(|u| jump(u[x]))
                | down.is_some_and(|v| jump(v[x]));
        }
    }
    let r = d.edge_hole_px as usize;
    if r == 0 {
        return mark;
    }
    // Separable dilation by r: rows (a run of 2r + 1 around each mark), then
    // columns (each row ORs the r rows above and below it; row-wise for the cache).
    let mut rows = vec![false; w * h];
    for y in 0..h {
        let (src, dst) = (&mark[y * w..(y + 1) * w], &mut rows[y * w..(y + 1) * w]);
        for (x, _) in src.iter().enumerate().filter(|(_, &m)| m) {
            dst[x.saturating_sub(r)..(x + r + 1).min(w)].fill(true);
        }
    }
    let mut out = vec![false; w * h];
    for y in 0..h {
        let dst = &mut out[y * w..(y + 1) * w];
        for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
            for (o, &v) in dst.iter_mut().zip(&rows[yy * w..(yy + 1) * w]) {
                *o |= v;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::render::RenderParams;

    fn flat(z: f32, w: usize, h: usize) -> (Vec<f32>, Vec<bool>) {
        (vec![z; w * h], vec![false; w * h])
    }

    #[test]
    fn noise_matches_intels_rms_formula() {
        let d = RenderParams::default().depth;
        let (w, h) = (200, 200);
        for z_m in [0.5f32, 1.5, 3.0] {
            let (z, thin) = flat(z_m, w, h);
            let input = DepthInput {
                width: w,
                height: h,
                z: &z,
                thin: &thin,
                fx: 615.0,
            };
            let mm = depth_image(&input, &d, 9);
            let vals: Vec<f64> = mm
                .iter()
                .filter(|&&v| v > 0)
                .map(|&v| f64::from(v) / 1000.0)
                .collect();
            let n = vals.len() as f64;
            let mean = vals.iter().sum::<f64>() / n;
            let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
            let want = f64::from(z_m).powi(2) * d.subpixel / (615.0 * d.baseline_m);
            // Quantisation to 1 mm adds 1/12 mm² of variance.
            let want = (want * want + 1e-6 / 12.0).sqrt();
            assert!(
                (sd / want - 1.0).abs() < 0.2,
                "z {z_m}: sd {sd} want {want}"
            );
            assert!((mean - f64::from(z_m)).abs() < 3.0 * want / n.sqrt() + 5e-4);
            let holes = mm.iter().filter(|&&v| v == 0).count() as f64 / (w * h) as f64;
            assert!(holes < 3.0 * d.dropout_probability + 1e-3, "{holes}");
        }
    }

    #[test]
    fn holes_fall_below_min_depth_and_on_edges() {
        let d = RenderParams::default().depth;
        let (w, h) = (40, 40);
        let (mut z, thin) = flat(2.0, w, h);
        for y in 0..h {
            for x in 0..20 {
                z[y * w + x] = 0.15; // nearer than Min-Z
            }
            for x in 20..24 {
                z[y * w + x] = 1.0;
            }
        }
        let input = DepthInput {
            width: w,
            height: h,
            z: &z,
            thin: &thin,
            fx: 615.0,
        };
        let mm = depth_image(&input, &d, 1);
        assert!((0..h).all(|y| (0..20).all(|x| mm[y * w + x] == 0)));
        let edge_holes = (0..h).filter(|y| mm[y * w + 24] == 0).count();
        assert!(edge_holes > h / 2, "{edge_holes}");
        let far = (0..h).filter(|y| mm[y * w + 35] > 0).count();
        assert!(far > h * 9 / 10);
    }

    #[test]
    fn the_same_seed_gives_the_same_image_and_another_differs() {
        let d = RenderParams::default().depth;
        let (z, thin) = flat(1.0, 64, 64);
        let input = DepthInput {
            width: 64,
            height: 64,
            z: &z,
            thin: &thin,
            fx: 615.0,
        };
        assert_eq!(depth_image(&input, &d, 3), depth_image(&input, &d, 3));
        assert_ne!(depth_image(&input, &d, 3), depth_image(&input, &d, 4));
    }
}
