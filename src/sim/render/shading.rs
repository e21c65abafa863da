//! Procedural textures and light: hashes and value noise, the plant materials,
//! sun flecks through the canopy, sky and haze, and the linear → sRGB encoding.
//!
//! Everything here is a pure function of world coordinates, surface coordinates
//! and seeds, so a surface looks the same from every frame (no flicker) and the
//! same inputs give the same bytes. Colours are linear RGB in [0, 1] until
//! [`Encoder`] turns them into sRGB bytes (IEC 61966-2-1 transfer curve).

use nalgebra::Vector3;

use super::params::RenderParams;

/// SplitMix64's finaliser (Steele, Lea, Flood 2014): a fast, well-mixed hash.
#[inline]
pub(super) fn mix64(mut x: u64) -> u64 {
    x ^= x >> 30;
    x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x ^= x >> 27;
    x = x.wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// A hash of three integers under a seed.
#[inline]
pub(super) fn hash3(seed: u64, a: u64, b: u64, c: u64) -> u64 {
    mix64(
        seed ^ mix64(
            a.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ b.wrapping_mul(0xc2b2_ae3d_27d4_eb4f) ^ c,
        ),
    )
}

/// The top 24 bits of a hash as a uniform number in [0, 1).
#[inline]
pub(super) fn unit(h: u64) -> f32 {
    (h >> 40) as f32 * (1.0 / 16_777_216.0)
}

/// A small deterministic generator for building meshes and textures (SplitMix64).
pub(super) struct Rng(u64);

impl Rng {
    pub fn new(seed: u64, salt: u64) -> Rng {
        Rng(mix64(seed ^ mix64(salt.wrapping_add(0x51_7cc1_b727_220a))))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix64(self.0)
    }

    /// U[lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0);
        lo + (hi - lo) * u
    }

    /// Approximately N(0, 1): the sum of four uniforms (Irwin–Hall), rescaled.
    pub fn normal(&mut self) -> f64 {
        let s: f64 = (0..4).map(|_| self.uniform(0.0, 1.0)).sum();
        (s - 2.0) * 3f64.sqrt()
    }
}

/// `x.floor()` without the libm call the baseline x86-64 target makes for it (no
/// SSE4.1 `roundss`): truncation, then one step down for negative non-integers.
/// Beyond 2^23 every f32 is an integer already.
#[inline]
pub(super) fn floor32(x: f32) -> f32 {
    if x.abs() < 8_388_608.0 {
        let t = x as i32 as f32;
        if t > x {
            t - 1.0
        } else {
            t
        }
    } else {
        x
    }
}

/// `x.ceil()`, as [`floor32`].
#[inline]
pub(super) fn ceil32(x: f32) -> f32 {
    -floor32(-x)
}

/// `x.floor()` for f64, as [`floor32`] (every f64 beyond 2^52 is an integer).
#[inline]
pub(super) fn floor64(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        let t = x as i64 as f64;
        if t > x {
            t - 1.0
        } else {
            t
        }
    } else {
        x
    }
}

#[inline]
fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// Value noise in [0, 1] on an integer lattice of period `period` (cells) in both
/// axes, at lattice coordinates (x, y): tiles seamlessly.
pub(super) fn value_noise_periodic(seed: u64, x: f32, y: f32, period: i64) -> f32 {
    let (xf, yf) = (floor32(x), floor32(y));
    let (tx, ty) = (smooth(x - xf), smooth(y - yf));
    let (i, j) = (xf as i64, yf as i64);
    let v = |a: i64, b: i64| {
        unit(hash3(
            seed,
            a.rem_euclid(period) as u64,
            b.rem_euclid(period) as u64,
            0,
        ))
    };
    let top = v(i, j) + (v(i + 1, j) - v(i, j)) * tx;
    let bottom = v(i, j + 1) + (v(i + 1, j + 1) - v(i, j + 1)) * tx;
    top + (bottom - top) * ty
}

/// 1-D value noise in [0, 1] (period 2^32 cells).
#[inline]
pub(super) fn value_noise_1d(seed: u64, x: f32) -> f32 {
    let xf = floor32(x);
    let i = xf as i64 as u64;
    let t = smooth(x - xf);
    let a = unit(hash3(seed, i, 0, 1));
    let b = unit(hash3(seed, i.wrapping_add(1), 0, 1));
    a + (b - a) * t
}

/// The surfaces a plant is made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Material {
    /// A corn stalk: (u around, v = node coordinate, nodes at integers).
    Stalk,
    /// A corn leaf: (u along 0..1, v across −1..1).
    Leaf,
    /// A thin weed stem: (u around, v height).
    WeedStem,
    /// A broad weed leaf: (u along, v across).
    WeedLeaf,
    /// A grass blade: (u along, v across).
    Grass,
}

impl Material {
    /// Surfaces too thin for stereo matching to hold on (see `depth_noise`).
    pub fn is_thin(self) -> bool {
        !matches!(self, Material::Stalk)
    }
}

/// The light at world points: sky, sun, canopy shade and sun flecks.
pub(super) struct Light {
    sun: Vector3<f32>,
    /// The sun's ground-plane offset per metre of height (for projecting flecks).
    sun_shift: [f32; 2],
    fleck: FleckMap,
    closure: f32,
    darkening: f32,
    exposure: f32,
    sky: [f32; 3],
    haze: [f32; 3],
    inv_haze_distance: f32,
}

/// A tiling map of where sun flecks fall, in [0, 1] (1 = sunlit), 512² texels.
struct FleckMap {
    texel_m: f32,
    data: Vec<f32>,
}

/// Texels per side (a power of two: wrapping is a mask).
const FLECK_SIZE: usize = 512;

impl FleckMap {
    fn new(seed: u64, fraction: f32, fleck_size_m: f32) -> FleckMap {
        // Three octaves of periodic noise, thresholded at the quantile that leaves
        // `fraction` of the texels lit, with a soft edge (penumbra).
        let texel_m = fleck_size_m / 6.0;
        let n = FLECK_SIZE;
        let mut raw = vec![0f32; n * n];
        for (k, r) in raw.iter_mut().enumerate() {
            let (x, y) = ((k % n) as f32, (k / n) as f32);
            let mut v = 0.0;
            let mut total = 0.0;
            for (octave, cells) in [(0u64, 64i64), (1, 128), (2, 256)] {
                let s = cells as f32 / n as f32;
                let w = 1.0 / (1 << octave) as f32;
                v += w * value_noise_periodic(seed ^ octave, x * s, y * s, cells);
                total += w;
            }
            *r = v / total;
        }
        let mut sorted = raw.clone();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let q = ((1.0 - fraction.clamp(0.0, 1.0)) * (sorted.len() - 1) as f32) as usize;
        let threshold = sorted.get(q).copied().unwrap_or(0.5);
        let soft = 0.03;
        let data = raw
            .iter()
            .map(|v| ((v - threshold) / soft * 0.5 + 0.5).clamp(0.0, 1.0))
            .collect();
        FleckMap { texel_m, data }
    }

    fn sample(&self, x: f32, y: f32) -> f32 {
        let n = FLECK_SIZE;
        let (u, v) = (x / self.texel_m - 0.5, y / self.texel_m - 0.5);
        let (uf, vf) = (floor32(u), floor32(v));
        let (tx, ty) = (u - uf, v - vf);
        let mask = n - 1;
        let i = (uf as i64 as usize) & mask;
        let j = (vf as i64 as usize) & mask;
        let (i1, j1) = ((i + 1) & mask, (j + 1) & mask);
        let d = &self.data;
        let top = d[j * n + i] + (d[j * n + i1] - d[j * n + i]) * tx;
        let bottom = d[j1 * n + i] + (d[j1 * n + i1] - d[j1 * n + i]) * tx;
        top + (bottom - top) * ty
    }
}

/// The top of the shade the canopy casts (m): below it the air darkens.
const CANOPY_TOP_M: f32 = 1.2;

impl Light {
    pub fn new(params: &RenderParams, seed: u64) -> Light {
        let l = &params.light;
        let (el, az) = (
            l.sun_elevation_deg.to_radians() as f32,
            l.sun_azimuth_deg.to_radians() as f32,
        );
        let sun = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        let f3 = |c: [f64; 3]| [c[0] as f32, c[1] as f32, c[2] as f32];
        Light {
            sun,
            sun_shift: [sun.x / sun.z, sun.y / sun.z],
            fleck: FleckMap::new(
                mix64(seed ^ 0xf1ec),
                l.fleck_fraction as f32,
                l.fleck_size_m as f32,
            ),
            closure: params.canopy_closure() as f32,
            darkening: l.canopy_darkening as f32,
            exposure: l.exposure as f32,
            sky: f3(l.sky_colour),
            haze: f3(l.haze_colour),
            inv_haze_distance: (1.0 / l.haze_distance_m) as f32,
        }
    }

    /// The irradiance factor at world point p (relative to the x, y origin `o`)
    /// on a surface with unit normal n: sky light darkened below the canopy plus
    /// sun where a fleck falls. `z` is the point's height above the ground.
    pub fn irradiance(&self, p: [f32; 3], n: &Vector3<f32>, height: f32) -> f32 {
        let below = (1.0 - height / CANOPY_TOP_M).clamp(0.0, 1.0);
        let shade = 1.0 - self.darkening * self.closure * below;
        let sky = (0.55 + 0.45 * n.z) * shade;
        let cover = (0.35 + 0.65 * self.closure) * below.max(0.3);
        let lit = if cover > 0.0 {
            let f = self.fleck.sample(
                p[0] - self.sun_shift[0] * p[2],
                p[1] - self.sun_shift[1] * p[2],
            );
            1.0 - cover + cover * f
        } else {
            1.0
        };
        let sun = 1.1 * n.dot(&self.sun).max(0.0) * lit;
        (0.45 * sky + sun) * self.exposure
    }

    /// The sky seen along unit world direction d.
    pub fn sky(&self, d: &Vector3<f32>) -> [f32; 3] {
        let up = d.z.clamp(0.0, 1.0);
        let t = up.sqrt();
        let e = self.exposure * 1.3;
        [0, 1, 2].map(|i| (self.haze[i] * (1.0 - t) + self.sky[i] * t) * e * 1.6)
    }

    /// `colour` seen through `distance` metres of haze.
    #[inline]
    pub fn haze(&self, colour: [f32; 3], distance: f32) -> [f32; 3] {
        let a = (-distance * self.inv_haze_distance).exp();
        let e = self.exposure;
        [0, 1, 2].map(|i| colour[i] * a + self.haze[i] * e * (1.0 - a))
    }
}

/// The linear albedo of a plant surface at surface coordinates (u, v); `seed`
/// and `tint` vary it per part. `height` is above the ground (m).
pub(super) fn plant_albedo(material: Material, u: f32, v: f32, seed: u32, tint: f32) -> [f32; 3] {
    let s = u64::from(seed);
    match material {
        Material::Stalk => {
            // Green-yellow with fine vertical streaks (vascular bundles), nodes
            // every ≈17 cm: a dark band with a paler collar just above it.
            let streak = value_noise_1d(s, u * 40.0) * 0.6 + value_noise_1d(s ^ 7, u * 130.0) * 0.4;
            // v is the node coordinate: nodes (where leaves attach) at integer v.
            let f = v - floor32(v);
            let node = if f < 0.05 {
                0.62
            } else if f < 0.12 {
                1.18
            } else {
                1.0
            };
            let foot = (-v).clamp(0.0, 1.0);
            let k = (0.8 + 0.4 * streak) * node * (1.0 + tint);
            [(0.30 + 0.10 * foot) * k, (0.40 - 0.06 * foot) * k, 0.13 * k]
        }
        Material::Leaf => {
            // Dark green, a pale midrib, parallel veins, a slightly paler margin,
            // and a little yellowing toward the tip of older leaves.
            let a = v.abs();
            let vein = 0.9 + 0.1 * (a * 60.0 + value_noise_1d(s, u * 8.0) * 3.0).sin();
            let mottle = 0.85 + 0.3 * value_noise_1d(s ^ 3, u * 25.0 + v * 3.0);
            let (mut r, mut g, mut b) = (0.10, 0.26, 0.05);
            if a < 0.07 {
                (r, g, b) = (0.30, 0.42, 0.17);
            } else if a > 0.9 {
                (r, g, b) = (0.16, 0.30, 0.08);
            }
            let yellow = (tint.max(0.0) * (u - 0.5).max(0.0) * 2.0).min(1.0);
            let k = vein * mottle * (1.0 + 0.5 * tint);
            [(r + 0.18 * yellow) * k, (g + 0.05 * yellow) * k, b * k]
        }
        Material::WeedStem => {
            let k = 0.85 + 0.3 * value_noise_1d(s, v * 60.0);
            [0.16 * k, 0.28 * k, 0.08 * k]
        }
        Material::WeedLeaf => {
            let a = v.abs();
            let vein = if a < 0.08 { 1.35 } else { 1.0 };
            let k = vein * (0.85 + 0.3 * value_noise_1d(s, u * 12.0 + a * 9.0)) * (1.0 + tint);
            [0.08 * k, 0.24 * k, 0.06 * k]
        }
        Material::Grass => {
            let k = (0.85 + 0.3 * value_noise_1d(s, u * 20.0)) * (1.0 + tint);
            [0.17 * k, 0.33 * k, 0.09 * k]
        }
    }
}

/// Linear radiance → 8-bit sRGB through a 4096-entry table (a power per pixel
/// would cost more than the rest of the shading).
pub(super) struct Encoder {
    table: Vec<u8>,
}

const ENCODER_STEPS: usize = 4096;

impl Encoder {
    pub fn new() -> Encoder {
        let table = (0..ENCODER_STEPS)
            .map(|i| {
                let c = i as f64 / (ENCODER_STEPS - 1) as f64;
                let s = if c <= 0.003_130_8 {
                    12.92 * c
                } else {
                    1.055 * c.powf(1.0 / 2.4) - 0.055
                };
                (s * 255.0).round().clamp(0.0, 255.0) as u8
            })
            .collect();
        Encoder { table }
    }

    #[inline]
    pub fn encode(&self, c: f32) -> u8 {
        // In [0.5, 4095.5] (NaN → 0): the i32 cast and the mask are exact, and
        // cheaper than a saturating usize cast and a bounds check.
        let i = (c.clamp(0.0, 1.0) * (ENCODER_STEPS - 1) as f32 + 0.5) as i32 as usize;
        self.table[i & (ENCODER_STEPS - 1)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_noise_tiles_and_stays_in_range() {
        for k in 0..50 {
            let (x, y) = (k as f32 * 0.37, k as f32 * 0.61);
            let a = value_noise_periodic(3, x, y, 16);
            let b = value_noise_periodic(3, x + 16.0, y - 32.0, 16);
            assert!((a - b).abs() < 1e-5 && (0.0..=1.0).contains(&a));
        }
    }

    #[test]
    fn flecks_cover_the_asked_fraction() {
        let map = FleckMap::new(1, 0.3, 0.06);
        let lit = map.data.iter().filter(|&&v| v > 0.5).count() as f64;
        let fraction = lit / map.data.len() as f64;
        assert!((fraction - 0.3).abs() < 0.03, "{fraction}");
    }

    #[test]
    fn plants_are_green_and_the_encoder_is_srgb() {
        for m in [
            Material::Stalk,
            Material::Leaf,
            Material::WeedLeaf,
            Material::Grass,
        ] {
            let c = plant_albedo(m, 0.3, 0.3, 5, 0.0);
            assert!(c[1] > c[0] && c[1] > c[2], "{m:?}: {c:?}");
        }
        let e = Encoder::new();
        assert_eq!((e.encode(0.0), e.encode(1.0)), (0, 255));
        assert!((i32::from(e.encode(0.5)) - 188).abs() <= 1);
    }
}
