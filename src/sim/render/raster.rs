//! A triangle rasterizer with a z-buffer, in f32, writing a visibility buffer:
//! per pixel the camera depth, the triangle that won and its perspective-correct
//! barycentric coordinates, so shading runs once per pixel afterwards.
//!
//! Pixel (i, j) covers [i, i+1) × [j, j+1) and is sampled at its centre, the
//! convention of [`crate::graph::Intrinsics::project`]. Triangles are tested with
//! edge functions over their bounding box (Pineda 1988) and clipped against a
//! near plane first (Sutherland–Hodgman), carrying the original barycentrics so
//! attributes stay exact. Ties go to the triangle drawn first, so the result does
//! not depend on anything but the input order.

/// No triangle in this pixel.
pub(super) const NONE: u32 = u32::MAX;

use super::shading::{ceil32, floor32};

/// Surfaces nearer than this are clipped (m).
pub(super) const NEAR_M: f32 = 0.02;

/// The visibility buffer of one frame.
pub(super) struct GBuffer {
    pub width: usize,
    pub height: usize,
    /// Inverse camera depth (1/m), 0 where nothing was drawn.
    pub inv_z: Vec<f32>,
    /// The winning triangle's index in the frame's triangle list, or [`NONE`].
    pub tri: Vec<u32>,
    /// Barycentrics (b1, b2) of the winner's vertices 1 and 2 (b0 = 1 − b1 − b2).
    pub bary: Vec<[f32; 2]>,
}

/// The pinhole projection in f32.
#[derive(Clone, Copy, Debug)]
pub(super) struct Projector {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

impl GBuffer {
    pub fn new(width: usize, height: usize) -> GBuffer {
        GBuffer {
            width,
            height,
            inv_z: vec![0.0; width * height],
            tri: vec![NONE; width * height],
            bary: vec![[0.0; 2]; width * height],
        }
    }

    /// The camera depth (m) at pixel index i, +∞ where nothing was drawn.
    #[inline]
    pub fn depth(&self, i: usize) -> f32 {
        1.0 / self.inv_z[i]
    }

    /// Draws the triangle `id` with camera-frame vertices `v`.
    pub fn draw(&mut self, proj: &Projector, v: &[[f32; 3]; 3], id: u32) {
        let behind = v.iter().filter(|p| p[2] < NEAR_M).count();
        if behind == 3 {
            return;
        }
        const IDENTITY: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        if behind == 0 {
            self.fill(proj, v, &IDENTITY, id);
            return;
        }
        // Clip the polygon against z = NEAR_M, carrying barycentrics.
        let mut poly: [([f32; 3], [f32; 3]); 4] = [([0.0; 3], [0.0; 3]); 4];
        let mut count = 0;
        for k in 0..3 {
            let (a, b) = ((v[k], IDENTITY[k]), (v[(k + 1) % 3], IDENTITY[(k + 1) % 3]));
            let (a_in, b_in) = (a.0[2] >= NEAR_M, b.0[2] >= NEAR_M);
            if a_in {
                poly[count] = a;
                count += 1;
            }
            if a_in != b_in {
                let t = (NEAR_M - a.0[2]) / (b.0[2] - a.0[2]);
                let lerp = |p: [f32; 3], q: [f32; 3]| [0, 1, 2].map(|i| p[i] + (q[i] - p[i]) * t);
                poly[count] = (lerp(a.0, b.0), lerp(a.1, b.1));
                count += 1;
            }
        }
        for k in 1..count.saturating_sub(1) {
            let (p, q, r) = (poly[0], poly[k], poly[k + 1]);
            self.fill(proj, &[p.0, q.0, r.0], &[p.1, q.1, r.1], id);
        }
    }

    /// Fills a triangle entirely in front of the near plane; `attr` are the
    /// original barycentrics of its vertices.
    fn fill(&mut self, proj: &Projector, v: &[[f32; 3]; 3], attr: &[[f32; 3]; 3], id: u32) {
        let w = [1.0 / v[0][2], 1.0 / v[1][2], 1.0 / v[2][2]];
        let s = [0, 1, 2].map(|k| {
            [
                proj.fx * v[k][0] * w[k] + proj.cx,
                proj.fy * v[k][1] * w[k] + proj.cy,
            ]
        });
        let area =
            (s[1][0] - s[0][0]) * (s[2][1] - s[0][1]) - (s[1][1] - s[0][1]) * (s[2][0] - s[0][0]);
        if !(area.abs() > 1e-12) {
            return;
        }
        let (wf, hf) = (self.width as f32, self.height as f32);
        let min_x = s[0][0].min(s[1][0]).min(s[2][0]);
        let max_x = s[0][0].max(s[1][0]).max(s[2][0]);
        let min_y = s[0][1].min(s[1][1]).min(s[2][1]);
        let max_y = s[0][1].max(s[1][1]).max(s[2][1]);
        if max_x < 0.0 || max_y < 0.0 || min_x >= wf || min_y >= hf {
            return;
        }
        // Pixels whose centres can lie inside: centre i + 0.5 ∈ [min, max].
        let x0 = ceil32(min_x - 0.5).max(0.0) as usize;
        let x1 = (floor32(max_x - 0.5).min(wf - 1.0)) as isize;
        let y0 = ceil32(min_y - 0.5).max(0.0) as usize;
        let y1 = (floor32(max_y - 0.5).min(hf - 1.0)) as isize;
        if x1 < x0 as isize || y1 < y0 as isize {
            return;
        }
        let (x1, y1) = (x1 as usize, y1 as usize);
        // Edge function k is opposite vertex k: E_k(p) = A_k·x + (B_k·y + C_k),
        // unnormalised and oriented by the sign of the area: the two triangles
        // sharing an edge compute exactly opposite values on it, so no pixel
        // centre falls between them. E_k / |area| is vertex k's barycentric.
        let sign = area.signum();
        let inv_area = 1.0 / area.abs();
        let edge = |a: [f32; 2], b: [f32; 2]| {
            let ea = sign * (a[1] - b[1]);
            let eb = sign * (b[0] - a[0]);
            let ec = sign * (a[0] * b[1] - a[1] * b[0]);
            (ea, eb, ec)
        };
        let e = [edge(s[1], s[2]), edge(s[2], s[0]), edge(s[0], s[1])];
        // Perspective-correct attributes: interpolate attr·w and w in the screen.
        let aw = [0, 1, 2].map(|k| [attr[k][1] * w[k], attr[k][2] * w[k]]);
        let width = self.width;
        for y in y0..=y1 {
            let py = y as f32 + 0.5;
            // The span of pixel centres inside all three edges on this row.
            let (mut lo, mut hi) = (x0 as f32 + 0.5, x1 as f32 + 0.5);
            for ek in &e {
                let rest = ek.1 * py + ek.2;
                if ek.0 > 0.0 {
                    lo = lo.max(-rest / ek.0);
                } else if ek.0 < 0.0 {
                    hi = hi.min(-rest / ek.0);
                } else if rest < 0.0 {
                    hi = lo - 1.0;
                }
            }
            if hi < lo {
                continue;
            }
            // One pixel of slack each side; the edge test below decides.
            let xs = (floor32(lo - 0.5) as isize - 1).max(x0 as isize) as usize;
            let xe = ((ceil32(hi - 0.5) as isize + 1).min(x1 as isize)).max(xs as isize - 1);
            if xe < xs as isize {
                continue;
            }
            let xe = xe as usize;
            let rest = [0, 1, 2].map(|k| e[k].1 * py + e[k].2);
            let row = y * width;
            for x in xs..=xe {
                let px = x as f32 + 0.5;
                let l = [0, 1, 2].map(|k| e[k].0 * px + rest[k]);
                if l[0] >= 0.0 && l[1] >= 0.0 && l[2] >= 0.0 {
                    let l = l.map(|v| v * inv_area);
                    // Compare inverse depths: no division unless the pixel wins.
                    let ww = l[0] * w[0] + l[1] * w[1] + l[2] * w[2];
                    let idx = row + x;
                    if ww > self.inv_z[idx] && ww <= 1.0 / NEAR_M {
                        self.inv_z[idx] = ww;
                        self.tri[idx] = id;
                        let z = 1.0 / ww;
                        let b1 = (l[0] * aw[0][0] + l[1] * aw[1][0] + l[2] * aw[2][0]) * z;
                        let b2 = (l[0] * aw[0][1] + l[1] * aw[1][1] + l[2] * aw[2][1]) * z;
                        self.bary[idx] = [b1, b2];
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn proj() -> Projector {
        Projector {
            fx: 100.0,
            fy: 100.0,
            cx: 50.0,
            cy: 50.0,
        }
    }

    #[test]
    fn a_square_of_two_triangles_fills_exactly_its_pixels() {
        let mut g = GBuffer::new(100, 100);
        // At depth 1, x ∈ [−0.1, 0.1] ↦ u ∈ [40, 60]: 20 × 20 pixels.
        let (a, b, c, d) = (
            [-0.1, -0.1, 1.0],
            [0.1, -0.1, 1.0],
            [0.1, 0.1, 1.0],
            [-0.1, 0.1, 1.0],
        );
        g.draw(&proj(), &[a, b, c], 0);
        g.draw(&proj(), &[a, c, d], 1);
        let filled = g.tri.iter().filter(|&&t| t != NONE).count();
        assert_eq!(filled, 400);
        assert!((0..g.tri.len())
            .filter(|&i| g.tri[i] != NONE)
            .all(|i| (g.depth(i) - 1.0).abs() < 1e-6));
    }

    #[test]
    fn nearer_wins_and_barycentrics_are_perspective_correct() {
        let mut g = GBuffer::new(100, 100);
        let far = [[-1.0, -1.0, 2.0], [1.0, -1.0, 2.0], [0.0, 1.0, 2.0]];
        let tilted = [[-0.2, -0.2, 0.5], [0.2, -0.2, 1.5], [0.0, 0.3, 1.0]];
        g.draw(&proj(), &far, 0);
        g.draw(&proj(), &tilted, 1);
        let k = 50 * 100 + 50;
        assert_eq!(g.tri[k], 1);
        let [b1, b2] = g.bary[k];
        let b0 = 1.0 - b1 - b2;
        let p = [0, 1, 2].map(|i| b0 * tilted[0][i] + b1 * tilted[1][i] + b2 * tilted[2][i]);
        // The interpolated point lies on the pixel's ray at the stored depth.
        assert!((p[2] - g.depth(k)).abs() < 1e-4);
        assert!((100.0 * p[0] / p[2] + 50.0 - 50.5).abs() < 1e-3);
    }

    #[test]
    fn a_triangle_through_the_near_plane_is_clipped() {
        let mut g = GBuffer::new(100, 100);
        g.draw(
            &proj(),
            &[[-0.1, 0.0, -0.5], [0.1, 0.0, 1.0], [0.0, 0.2, 1.0]],
            7,
        );
        assert!(g.tri.contains(&7));
        assert!((0..g.tri.len()).all(|i| !(g.depth(i) < NEAR_M)));
    }
}
