//! The ground: where each pixel's ray meets the scene's height field, plus a few
//! millimetres of relief, and the soil's texture (bare loam, clods, stones and crop
//! residue) as a world-anchored tiling map with mip levels.
//!
//! The ray–height-field intersection is solved exactly (Newton's method on
//! f(t) = c_z + t·d_z − z(c_xy + t·d_xy)) on a grid every [`GRID_PX`] pixels and
//! interpolated in between as inverse depth, which is exact for a plane (1/z is
//! affine in the image for a plane) and within micrometres for the scene's gentle
//! undulation; cells that straddle the horizon are solved per pixel. The texture
//! tile is 2.56 m square at 1.25 mm per texel: stones and straw are 3–100 mm, so a
//! ground-facing camera finds many static, high-contrast features in it.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::params::SoilLook;
use super::shading::{floor64, hash3, mix64, unit, value_noise_periodic, Rng};
use crate::sim::scene::Ground;

/// Grid pitch of the exact intersections (px).
pub(super) const GRID_PX: usize = 8;

/// The distance along `d` (not normalised: t is in units of |d|) at which the ray
/// from `c` meets the ground, if within (0, t_max].
pub(super) fn intersect(
    ground: &Ground,
    c: &Vector3<f64>,
    d: &Vector3<f64>,
    t_max: f64,
) -> Option<f64> {
    solve(ground, c, d, None, t_max)
}

/// Safeguarded Newton on f(t) = c_z + t·d_z − z(c_xy + t·d_xy) inside the bracket
/// the ground's bounding planes (its plane ± the undulation amplitude) give: f ≥ 0
/// where the ray meets the upper plane, ≤ 0 at the lower one. A Newton step that
/// leaves the bracket is replaced by bisection, so it always converges; `guess`
/// (a neighbour's interpolated t) starts it near the answer.
fn solve(
    ground: &Ground,
    c: &Vector3<f64>,
    d: &Vector3<f64>,
    guess: Option<f64>,
    t_max: f64,
) -> Option<f64> {
    let a = ground.undulation_amplitude_m.abs();
    let above = c.z - ground.slope.x * c.x - ground.slope.y * c.y;
    let descent = -(d.z - ground.slope.x * d.x - ground.slope.y * d.y);
    if !(descent > 0.0) {
        // The ray never comes down toward the ground's plane.
        return None;
    }
    // 1 µm beyond the bounding planes: on a plane field (a = 0) the bracket would
    // otherwise be a single point whose f rounds to either sign.
    let margin = a + 1e-6;
    let mut lo = ((above - margin) / descent).max(0.0);
    let mut hi = (above + margin) / descent;
    if !(hi > 0.0) || lo > t_max {
        return None;
    }
    let f = |t: f64| {
        let p = c + d * t;
        p.z - ground.height(p.x, p.y)
    };
    if f(lo) < 0.0 {
        // The camera is under the ground surface.
        return None;
    }
    let mut t = guess.unwrap_or(0.5 * (lo + hi)).clamp(lo, hi);
    for _ in 0..40 {
        let p = c + d * t;
        let (height, g) = ground.height_and_gradient(p.x, p.y);
        let value = p.z - height;
        if value > 0.0 {
            lo = t;
        } else {
            hi = t;
        }
        let slope = d.z - g.x * d.x - g.y * d.y;
        let newton = t - value / slope;
        let next = if slope < 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        let done = (next - t).abs() < 1e-9 * t.max(1.0) || hi - lo < 1e-9 * t.max(1.0);
        t = next;
        if done {
            break;
        }
    }
    (t > 0.0 && t <= t_max).then_some(t)
}

/// Newton from a neighbour's guess.
fn refine(ground: &Ground, c: &Vector3<f64>, d: &Vector3<f64>, t0: f64, t_max: f64) -> Option<f64> {
    solve(ground, c, d, Some(t0), t_max)
}

/// The largest interpolation error allowed (m) at depth z (m): 0.5 mm + 2e-4·z²,
/// a tenth of the D435's depth noise at every range (see `depth_noise`).
pub(super) fn tolerance(z: f64) -> f64 {
    5e-4 + 2e-4 * z * z
}

/// Per pixel, the camera depth (m) of the smooth ground, or +∞ where the ray
/// misses it within `t_max` m of depth. `ray(u, v)` is the world ray at pixel
/// coordinates (u, v) with unit camera depth.
///
/// Exact solutions on a grid every [`GRID_PX`] pixels; each cell is filled by
/// interpolating inverse depth, after checking its centre against an exact
/// solution and splitting it in four where they differ by more than
/// [`tolerance`] (grazing rays over the undulation, far ahead).
pub(super) fn ground_depth(
    ground: &Ground,
    centre: &Vector3<f64>,
    ray: &impl Fn(f64, f64) -> Vector3<f64>,
    width: usize,
    height: usize,
    t_max: f64,
) -> Vec<f32> {
    let gw = width.div_ceil(GRID_PX) + 1;
    let gh = height.div_ceil(GRID_PX) + 1;
    let mut inv = vec![0f64; gw * gh];
    for j in 0..gh {
        for i in 0..gw {
            let (u, v) = ((i * GRID_PX) as f64 + 0.5, (j * GRID_PX) as f64 + 0.5);
            inv[j * gw + i] = intersect(ground, centre, &ray(u, v), t_max).map_or(0.0, |t| 1.0 / t);
        }
    }
    let mut out = vec![f32::INFINITY; width * height];
    let mut fill = CellFill {
        ground,
        centre,
        ray,
        width,
        height,
        t_max,
        out: &mut out,
    };
    for cj in 0..gh - 1 {
        for ci in 0..gw - 1 {
            let corners = [
                inv[cj * gw + ci],
                inv[cj * gw + ci + 1],
                inv[(cj + 1) * gw + ci],
                inv[(cj + 1) * gw + ci + 1],
            ];
            fill.cell(ci * GRID_PX, cj * GRID_PX, GRID_PX, corners);
        }
    }
    out
}

struct CellFill<'a, R> {
    ground: &'a Ground,
    centre: &'a Vector3<f64>,
    ray: &'a R,
    width: usize,
    height: usize,
    t_max: f64,
    out: &'a mut [f32],
}

impl<R: Fn(f64, f64) -> Vector3<f64>> CellFill<'_, R> {
    /// Inverse depth at pixel coordinates (u, v), from a guess (0 = none).
    fn solve(&self, u: f64, v: f64, guess: f64) -> f64 {
        let d = (self.ray)(u, v);
        let t = if guess > 0.0 {
            refine(self.ground, self.centre, &d, 1.0 / guess, self.t_max)
        } else {
            intersect(self.ground, self.centre, &d, self.t_max)
        };
        t.map_or(0.0, |t| 1.0 / t)
    }

    /// Fills the size × size pixels at (x0, y0) whose corner inverse depths
    /// (top-left, top-right, bottom-left, bottom-right) are `c`.
    fn cell(&mut self, x0: usize, y0: usize, size: usize, c: [f64; 4]) {
        if x0 >= self.width || y0 >= self.height {
            return;
        }
        let all_hit = c.iter().all(|&w| w > 0.0);
        if !all_hit {
            if c.iter().any(|&w| w > 0.0) {
                for y in y0..(y0 + size).min(self.height) {
                    for x in x0..(x0 + size).min(self.width) {
                        let w = self.solve(x as f64 + 0.5, y as f64 + 0.5, 0.0);
                        self.out[y * self.width + x] = if w > 0.0 {
                            (1.0 / w) as f32
                        } else {
                            f32::INFINITY
                        };
                    }
                }
            }
            return;
        }
        let half = size / 2;
        if size >= 2 {
            let mid = 0.25 * (c[0] + c[1] + c[2] + c[3]);
            let (uc, vc) = ((x0 + half) as f64 + 0.5, (y0 + half) as f64 + 0.5);
            let exact = self.solve(uc, vc, mid);
            if exact > 0.0 && (1.0 / mid - 1.0 / exact).abs() > tolerance(1.0 / exact) {
                let (x1, y1) = ((x0 + half) as f64 + 0.5, (y0 + half) as f64 + 0.5);
                let (xs, ys) = (x0 as f64 + 0.5, y0 as f64 + 0.5);
                let (xe, ye) = ((x0 + size) as f64 + 0.5, (y0 + size) as f64 + 0.5);
                let top = self.solve(x1, ys, 0.5 * (c[0] + c[1]));
                let bottom = self.solve(x1, ye, 0.5 * (c[2] + c[3]));
                let left = self.solve(xs, y1, 0.5 * (c[0] + c[2]));
                let right = self.solve(xe, y1, 0.5 * (c[1] + c[3]));
                self.cell(x0, y0, half, [c[0], top, left, exact]);
                self.cell(x0 + half, y0, half, [top, c[1], exact, right]);
                self.cell(x0, y0 + half, half, [left, exact, c[2], bottom]);
                self.cell(x0 + half, y0 + half, half, [exact, right, bottom, c[3]]);
                return;
            }
        }
        for y in y0..(y0 + size).min(self.height) {
            let ty = (y - y0) as f64 / size as f64;
            let l = c[0] + (c[2] - c[0]) * ty;
            let r = c[1] + (c[3] - c[1]) * ty;
            for x in x0..(x0 + size).min(self.width) {
                let tx = (x - x0) as f64 / size as f64;
                self.out[y * self.width + x] = (1.0 / (l + (r - l) * tx)) as f32;
            }
        }
    }
}

/// Texels per side of the finest level (a power of two).
const TILE: usize = 2048;
/// Texel size of the finest level (m).
pub(super) const TEXEL_M: f64 = 0.00125;

/// One mip level: RGBA8, the alpha channel the relief height (0..255 ↦ 0..1).
struct Level {
    size: usize,
    texel_m: f32,
    data: Vec<[u8; 4]>,
}

/// The soil's tiling texture and relief, with mip levels for distant ground.
pub(super) struct SoilTexture {
    levels: Vec<Level>,
    relief_m: f32,
}

/// A texel sample: linear albedo and relief height (m).
pub(super) struct SoilSample {
    pub albedo: [f32; 3],
    pub height_m: f32,
}

impl SoilTexture {
    pub fn new(look: &SoilLook, seed: u64) -> SoilTexture {
        let n = TILE;
        let base = [
            look.colour[0] as f32,
            look.colour[1] as f32,
            look.colour[2] as f32,
        ];
        // Albedo multiplier and height per texel from periodic fBm: clods at
        // 5–40 cm, crumbs at 2–6 mm, a per-texel speckle of fine grit.
        let mut tex: Vec<[f32; 4]> = (0..n * n)
            .into_par_iter()
            .map(|k| {
                let (x, y) = ((k % n) as f32, (k / n) as f32);
                let mut v = 0.0;
                let mut total = 0.0;
                let mut amp = 1.0;
                for (o, cells) in [8i64, 32, 128, 512, 1024].iter().enumerate() {
                    let s = *cells as f32 / n as f32;
                    v += amp * value_noise_periodic(seed ^ (o as u64 + 11), x * s, y * s, *cells);
                    total += amp;
                    amp *= 0.62;
                }
                let v = v / total;
                let grit = unit(hash3(seed, k as u64, 5, 9));
                let moist =
                    value_noise_periodic(seed ^ 99, x * 4.0 / n as f32, y * 4.0 / n as f32, 4);
                let k_light = (0.55 + 0.9 * v) * (0.9 + 0.2 * grit) * (0.8 + 0.35 * moist);
                // Cracks between clods: dark where the crumb noise has a valley.
                let crack = value_noise_periodic(
                    seed ^ 77,
                    x * 256.0 / n as f32,
                    y * 256.0 / n as f32,
                    256,
                );
                let dark = if (crack - 0.5).abs() < 0.03 {
                    0.55
                } else {
                    1.0
                };
                let red = 1.0 + 0.12 * (moist - 0.5);
                [
                    base[0] * k_light * dark * red,
                    base[1] * k_light * dark,
                    base[2] * k_light * dark * (2.0 - red),
                    v * dark,
                ]
            })
            .collect();
        let area = (n as f64 * TEXEL_M).powi(2);
        let mut rng = Rng::new(seed, 0x5011);
        let stones = (look.stones_per_m2 * area).round() as usize;
        for _ in 0..stones {
            stamp_stone(&mut tex, &mut rng);
        }
        let straws = (look.residue_per_m2 * area).round() as usize;
        for _ in 0..straws {
            stamp_straw(&mut tex, &mut rng);
        }
        let to_u8 = |c: f32| (c * 255.0).round().clamp(0.0, 255.0) as u8;
        let finest: Vec<[u8; 4]> = tex
            .iter()
            .map(|t| [to_u8(t[0]), to_u8(t[1]), to_u8(t[2]), to_u8(t[3])])
            .collect();
        let mut levels = vec![Level {
            size: n,
            texel_m: TEXEL_M as f32,
            data: finest,
        }];
        while let Some(last) = levels.last() {
            if last.size <= 16 {
                break;
            }
            let s = last.size / 2;
            let mut data = vec![[0u8; 4]; s * s];
            for (k, d) in data.iter_mut().enumerate() {
                let (i, j) = (k % s, k / s);
                for (c, out) in d.iter_mut().enumerate() {
                    let sum: u32 = [(0, 0), (1, 0), (0, 1), (1, 1)]
                        .iter()
                        .map(|(a, b)| u32::from(last.data[(2 * j + b) * last.size + 2 * i + a][c]))
                        .sum();
                    *out = ((sum + 2) / 4) as u8;
                }
            }
            let texel_m = last.texel_m * 2.0;
            levels.push(Level {
                size: s,
                texel_m,
                data,
            });
        }
        for level in &mut levels {
            let mut tiled = vec![[0u8; 4]; level.data.len()];
            for (k, t) in level.data.iter().enumerate() {
                tiled[tiled_index(level.size, k % level.size, k / level.size)] = *t;
            }
            level.data = tiled;
        }
        SoilTexture {
            levels,
            relief_m: look.relief_m as f32,
        }
    }

    /// The texture at world (x, y) for a pixel footprint of `footprint_m` metres.
    pub fn sample(&self, x: f64, y: f64, footprint_m: f32) -> SoilSample {
        let mut level = &self.levels[0];
        for l in &self.levels {
            level = l;
            if l.texel_m * 1.5 >= footprint_m {
                break;
            }
        }
        // Texel coordinates in f64 (sub-texel precision hundreds of metres out);
        // sizes are powers of two, so wrapping is a mask.
        let inv = 1.0 / f64::from(level.texel_m);
        let (u, v) = (x * inv - 0.5, y * inv - 0.5);
        let (uf, vf) = (floor64(u), floor64(v));
        let (tx, ty) = ((u - uf) as f32, (v - vf) as f32);
        let mask = level.size as i64 - 1;
        let i0 = ((uf as i64) & mask) as usize;
        let j0 = ((vf as i64) & mask) as usize;
        let (i1, j1) = ((i0 + 1) & mask as usize, (j0 + 1) & mask as usize);
        let s = level.size;
        let d = &level.data;
        let (a, b, c, e) = (
            d[tiled_index(s, i0, j0)],
            d[tiled_index(s, i1, j0)],
            d[tiled_index(s, i0, j1)],
            d[tiled_index(s, i1, j1)],
        );
        let (w00, w10, w01, w11) = (
            (1.0 - tx) * (1.0 - ty),
            tx * (1.0 - ty),
            (1.0 - tx) * ty,
            tx * ty,
        );
        let ch = |k: usize| {
            (f32::from(a[k]) * w00
                + f32::from(b[k]) * w10
                + f32::from(c[k]) * w01
                + f32::from(e[k]) * w11)
                * (1.0 / 255.0)
        };
        SoilSample {
            albedo: [ch(0), ch(1), ch(2)],
            height_m: ch(3) * self.relief_m,
        }
    }
}

/// Where texel (i, j) of a level `size` texels square is stored: in 32 × 32
/// tiles (4 KiB, one page) made of 4 × 4 blocks (64 B, one cache line), so the
/// pixels of an image row, which cross the texture in any direction, touch few
/// pages and lines (row-major, a step in j is a new page at the finest level).
/// Levels under 32 texels are row-major.
#[inline]
fn tiled_index(size: usize, i: usize, j: usize) -> usize {
    if size < 32 {
        return j * size + i;
    }
    let tile = (j >> 5) * (size >> 5) + (i >> 5);
    let (ti, tj) = (i & 31, j & 31);
    let block = (tj >> 2) * 8 + (ti >> 2);
    tile * 1024 + block * 16 + (tj & 3) * 4 + (ti & 3)
}

/// Writes `f(texel, dx, dy)` over a square of radius `r` texels about (cx, cy),
/// wrapping around the tile.
fn stamp(
    tex: &mut [[f32; 4]],
    cx: f64,
    cy: f64,
    r: f64,
    mut f: impl FnMut(&mut [f32; 4], f64, f64),
) {
    let n = TILE as i64;
    let (x0, x1) = ((cx - r).floor() as i64, (cx + r).ceil() as i64);
    let (y0, y1) = ((cy - r).floor() as i64, (cy + r).ceil() as i64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let k = (y.rem_euclid(n) * n + x.rem_euclid(n)) as usize;
            if let Some(t) = tex.get_mut(k) {
                f(t, x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
            }
        }
    }
}

/// A stone: a grey-tan ellipse, lit from one side, raised, with a dark rim.
fn stamp_stone(tex: &mut [[f32; 4]], rng: &mut Rng) {
    let n = TILE as f64;
    let (cx, cy) = (rng.uniform(0.0, n), rng.uniform(0.0, n));
    let r_m = (rng.uniform(0.002f64.ln(), 0.014f64.ln())).exp();
    let r = r_m / TEXEL_M;
    let aspect = rng.uniform(0.55, 1.0);
    let angle = rng.uniform(0.0, std::f64::consts::PI);
    let (s, c) = angle.sin_cos();
    let grey = rng.uniform(0.28, 0.55) as f32;
    let warm = rng.uniform(1.0, 1.2) as f32;
    let colour = [grey * warm, grey * (0.5 + 0.5 * warm), grey * 0.9];
    let seed = rng.next_u64();
    stamp(tex, cx, cy, r * 1.3, |t, dx, dy| {
        let a = (dx * c + dy * s) / r;
        let b = (-dx * s + dy * c) / (r * aspect);
        let q = (a * a + b * b).sqrt();
        if q < 1.0 {
            let light = (1.0 + 0.45 * (-(a + b) * 0.7) as f32)
                * (0.9
                    + 0.2
                        * unit(mix64(
                            seed ^ (dx as i64 as u64) ^ ((dy as i64 as u64) << 20),
                        )));
            let dome = (1.0 - q * q) as f32;
            for k in 0..3 {
                t[k] = colour[k] * light;
            }
            t[3] = (0.6 + 0.4 * dome).max(t[3]);
        } else if q < 1.3 {
            for v in t.iter_mut().take(3) {
                *v *= 0.6;
            }
        }
    });
}

/// A piece of residue: a pale straw or grey-brown stalk fragment with streaks.
fn stamp_straw(tex: &mut [[f32; 4]], rng: &mut Rng) {
    let n = TILE as f64;
    let (cx, cy) = (rng.uniform(0.0, n), rng.uniform(0.0, n));
    let half = rng.uniform(0.01, 0.05) / TEXEL_M;
    let half_w = rng.uniform(0.0007, 0.0022) / TEXEL_M;
    let angle = rng.uniform(0.0, std::f64::consts::PI);
    let (s, c) = angle.sin_cos();
    let old = rng.uniform(0.0, 1.0) < 0.35;
    let k = rng.uniform(0.75, 1.1) as f32;
    // Straw is pale tan with red ≥ green, so a greenness threshold keeps it soil.
    let colour = if old {
        [0.30 * k, 0.25 * k, 0.17 * k]
    } else {
        [0.66 * k, 0.56 * k, 0.34 * k]
    };
    let seed = rng.next_u64();
    stamp(tex, cx, cy, half + half_w + 1.0, |t, dx, dy| {
        let a = dx * c + dy * s;
        let b = -dx * s + dy * c;
        if a.abs() <= half && b.abs() <= half_w {
            let streak = 0.85 + 0.3 * unit(mix64(seed ^ ((b * 3.0).floor() as i64 as u64)));
            for i in 0..3 {
                t[i] = colour[i] * streak;
            }
            t[3] = 0.8;
        } else if a.abs() <= half + 1.0 && b.abs() <= half_w + 1.0 {
            for v in t.iter_mut().take(3) {
                *v *= 0.7;
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Scenario, Scene};

    #[test]
    fn newton_meets_the_height_field() {
        let scene = Scene::build(&Scenario::preset("conventional").unwrap(), 4).unwrap();
        let c = Vector3::new(3.0, 0.1, scene.ground.height(3.0, 0.1) + 0.4);
        for d in [
            Vector3::new(1.0, 0.1, -0.3),
            Vector3::new(0.0, 0.0, -1.0),
            Vector3::new(1.0, -0.4, -0.02),
        ] {
            let t = intersect(&scene.ground, &c, &d, 100.0).unwrap();
            let p = c + d * t;
            assert!((p.z - scene.ground.height(p.x, p.y)).abs() < 1e-7);
        }
        assert!(intersect(&scene.ground, &c, &Vector3::new(1.0, 0.0, 0.2), 100.0).is_none());
    }

    #[test]
    fn soil_is_brown_and_far_from_origin_samples_match() {
        let look = super::super::RenderParams::default().soil;
        let tex = SoilTexture::new(&look, 3);
        let (mut r, mut g, mut b) = (0.0, 0.0, 0.0);
        for k in 0..1000 {
            let s = tex.sample(k as f64 * 0.0137, k as f64 * 0.0291, 0.001);
            r += s.albedo[0];
            g += s.albedo[1];
            b += s.albedo[2];
        }
        assert!(r > g && g > b, "{r} {g} {b}");
        let tile = TILE as f64 * TEXEL_M;
        let a = tex.sample(0.3, 0.2, 0.001);
        let far = tex.sample(0.3 + 117.0 * tile, 0.2 - 3.0 * tile, 0.001);
        assert!((a.albedo[0] - far.albedo[0]).abs() < 1e-3);
    }
}
