//! The simulated field: ground surface, row centre line, stalks and weed stems.
//!
//! Geometry only, in the world frame before `run.offset` (metres, radians, z up,
//! rows along +x). The ground is z(x, y) = gx·x + gy·y + A·sin(kx + φ)·cos(ky + ψ),
//! a tilted plane with a gentle undulation; its unit normal points up. The rover's
//! row centre line is y = A_c·sin(2πx/λ_c + φ_c) on the ground; the two rows it
//! drives between lie half a row spacing either side of it along the corn-plane
//! normal n_p = n_g × v_l (n_g the ground normal, v_l the centre line's unit
//! tangent, so n_p ≈ +y): the right row (−1) at −n_p, the left row (+1) at +n_p.
//!
//! Stalks are planted along each row for x ∈ [0, length] (gaps, doubles), each
//! displaced by N(0, scatter²) along n_p and N(0, roughness²) along n_g. A stem's
//! axis leans from the ground normal at its foot; in wind it sways about its foot.
//! The renderer reuses this model; the sensors only read it.

use nalgebra::{Vector2, Vector3};
use rand_chacha::ChaCha8Rng;

use super::random::{self, Stream};
use super::{Scenario, SimError};

/// The ground height field and its normal.
#[derive(Clone, Debug, PartialEq)]
pub struct Ground {
    /// Plane slope (dz/dx, dz/dy).
    pub slope: Vector2<f64>,
    pub undulation_amplitude_m: f64,
    /// 2π / wavelength (rad/m).
    pub undulation_wavenumber: f64,
    pub phase_x: f64,
    pub phase_y: f64,
}

impl Ground {
    /// z(x, y) (m).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let k = self.undulation_wavenumber;
        self.slope.x * x
            + self.slope.y * y
            + self.undulation_amplitude_m
                * (k * x + self.phase_x).sin()
                * (k * y + self.phase_y).cos()
    }

    /// (∂z/∂x, ∂z/∂y).
    pub fn gradient(&self, x: f64, y: f64) -> Vector2<f64> {
        let (k, a) = (self.undulation_wavenumber, self.undulation_amplitude_m);
        let (sx, cx) = (k * x + self.phase_x).sin_cos();
        let (sy, cy) = (k * y + self.phase_y).sin_cos();
        Vector2::new(
            self.slope.x + a * k * cx * cy,
            self.slope.y - a * k * sx * sy,
        )
    }

    /// [`Ground::height`] and [`Ground::gradient`] together, from one pair of
    /// sin_cos (the same values bit for bit; half the trigonometry).
    pub fn height_and_gradient(&self, x: f64, y: f64) -> (f64, Vector2<f64>) {
        let (k, a) = (self.undulation_wavenumber, self.undulation_amplitude_m);
        let (sx, cx) = (k * x + self.phase_x).sin_cos();
        let (sy, cy) = (k * y + self.phase_y).sin_cos();
        let height = self.slope.x * x + self.slope.y * y + a * sx * cy;
        let gradient = Vector2::new(
            self.slope.x + a * k * cx * cy,
            self.slope.y - a * k * sx * sy,
        );
        (height, gradient)
    }

    /// The unit normal at (x, y), pointing up.
    pub fn normal(&self, x: f64, y: f64) -> Vector3<f64> {
        let g = self.gradient(x, y);
        Vector3::new(-g.x, -g.y, 1.0).normalize()
    }

    /// The ground point above or below (x, y).
    pub fn point(&self, x: f64, y: f64) -> Vector3<f64> {
        Vector3::new(x, y, self.height(x, y))
    }
}

/// The rover's row centre line y(x) (m).
#[derive(Clone, Debug, PartialEq)]
pub struct CentreLine {
    pub amplitude_m: f64,
    /// 2π / wavelength (rad/m).
    pub wavenumber: f64,
    pub phase: f64,
}

impl CentreLine {
    pub fn y(&self, x: f64) -> f64 {
        self.amplitude_m * (self.wavenumber * x + self.phase).sin()
    }

    /// dy/dx.
    pub fn slope(&self, x: f64) -> f64 {
        self.amplitude_m * self.wavenumber * (self.wavenumber * x + self.phase).cos()
    }
}

/// The wind every stem sways in.
#[derive(Clone, Debug, PartialEq)]
pub struct Wind {
    /// Horizontal unit direction the wind pushes toward.
    pub direction: Vector3<f64>,
    /// 2π / period (rad/s).
    pub angular_frequency: f64,
}

/// A thin vertical-ish cylinder standing on the ground: a stalk or a weed stem.
#[derive(Clone, Debug, PartialEq)]
pub struct Stem {
    /// Where the axis meets the ground (m).
    pub ground_point: Vector3<f64>,
    /// Unit axis at rest (leaning from the ground normal).
    pub axis: Vector3<f64>,
    pub diameter_m: f64,
    pub height_m: f64,
    /// Sway amplitude (rad) and phase (rad) in the wind.
    pub sway_rad: f64,
    pub sway_phase: f64,
}

impl Stem {
    /// The unit axis at time t (s): the rest axis tilted toward the wind by
    /// sway·sin(ωt + phase).
    pub fn axis_at(&self, wind: &Wind, t: f64) -> Vector3<f64> {
        if self.sway_rad == 0.0 {
            return self.axis;
        }
        let theta = self.sway_rad * (wind.angular_frequency * t + self.sway_phase).sin();
        let a = self.axis;
        match (wind.direction - a * wind.direction.dot(&a)).try_normalize(1e-9) {
            Some(across) => a * theta.cos() + across * theta.sin(),
            None => a,
        }
    }

    /// The axis point `h` metres from the ground point at time t.
    pub fn point_at(&self, wind: &Wind, t: f64, h: f64) -> Vector3<f64> {
        self.ground_point + self.axis_at(wind, t) * h
    }
}

/// A corn stalk (its stem and its truth record).
#[derive(Clone, Debug, PartialEq)]
pub struct Stalk {
    pub id: u64,
    /// −1 the right row, +1 the left row.
    pub row: i32,
    pub stem: Stem,
    /// Lean from the ground normal (rad) toward an azimuth (rad, from +x to +y).
    pub lean_rad: f64,
    pub lean_azimuth_rad: f64,
}

/// A weed stem near a row (not in the truth: a detector false positive if seen).
#[derive(Clone, Debug, PartialEq)]
pub struct Weed {
    pub row: i32,
    pub stem: Stem,
}

/// The whole field of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub ground: Ground,
    pub centre: CentreLine,
    pub row_spacing_m: f64,
    pub wind: Wind,
    /// Right row first, then the left; each sorted by ground-point x; id = index.
    pub stalks: Vec<Stalk>,
    /// Sorted the same way as the stalks.
    pub weeds: Vec<Weed>,
    stalk_rows: [std::ops::Range<usize>; 2],
    weed_rows: [std::ops::Range<usize>; 2],
}

/// The two rows, right first.
pub const ROWS: [i32; 2] = [-1, 1];

impl Scene {
    /// The field of `scenario` for `seed` (deterministic; see [`random`]); the
    /// scenario is validated first.
    pub fn build(scenario: &Scenario, seed: u64) -> Result<Scene, SimError> {
        scenario.validate()?;
        let f = &scenario.field;
        let mut rng = random::stream(seed, Stream::Ground);
        let tau = std::f64::consts::TAU;
        let (slope, azimuth) = (
            f.slope_deg.to_radians().tan(),
            f.slope_azimuth_deg.to_radians(),
        );
        let ground = Ground {
            slope: Vector2::new(azimuth.cos(), azimuth.sin()) * slope,
            undulation_amplitude_m: f.undulation_amplitude_m,
            undulation_wavenumber: tau / f.undulation_wavelength_m,
            phase_x: random::uniform(&mut rng, 0.0, tau),
            phase_y: random::uniform(&mut rng, 0.0, tau),
        };
        let centre = CentreLine {
            amplitude_m: f.curvature_amplitude_m,
            wavenumber: tau / f.curvature_wavelength_m,
            phase: random::uniform(&mut rng, 0.0, tau),
        };
        let wind_azimuth = scenario.wind.azimuth_deg.to_radians();
        let wind = Wind {
            direction: Vector3::new(wind_azimuth.cos(), wind_azimuth.sin(), 0.0),
            angular_frequency: tau / scenario.wind.period_s,
        };
        let mut scene = Scene {
            ground,
            centre,
            row_spacing_m: f.row_spacing_m,
            wind,
            stalks: Vec::new(),
            weeds: Vec::new(),
            stalk_rows: [0..0, 0..0],
            weed_rows: [0..0, 0..0],
        };
        let mut stalk_rng = random::stream(seed, Stream::Stalks);
        let mut weed_rng = random::stream(seed, Stream::Weeds);
        for (r, row) in ROWS.iter().enumerate() {
            let mut stalks = scene.plant_row(scenario, *row, &mut stalk_rng);
            stalks.sort_by(|a, b| a.stem.ground_point.x.total_cmp(&b.stem.ground_point.x));
            let start = scene.stalks.len();
            for (i, mut stalk) in stalks.into_iter().enumerate() {
                stalk.id = (start + i) as u64;
                scene.stalks.push(stalk);
            }
            scene.stalk_rows[r] = start..scene.stalks.len();

            let mut weeds = scene.weed_row(scenario, *row, &mut weed_rng);
            weeds.sort_by(|a, b| a.ground_point.x.total_cmp(&b.ground_point.x));
            let start = scene.weeds.len();
            scene
                .weeds
                .extend(weeds.into_iter().map(|stem| Weed { row: *row, stem }));
            scene.weed_rows[r] = start..scene.weeds.len();
        }
        Ok(scene)
    }

    /// The centre-line point on the ground at x.
    pub fn centre_point(&self, x: f64) -> Vector3<f64> {
        self.ground.point(x, self.centre.y(x))
    }

    /// d(centre point)/dx: its norm is the arc length per unit x.
    fn centre_derivative(&self, x: f64) -> Vector3<f64> {
        let y = self.centre.y(x);
        let dy = self.centre.slope(x);
        let g = self.ground.gradient(x, y);
        Vector3::new(1.0, dy, g.x + g.y * dy)
    }

    /// The row direction v_l at x: the centre line's unit tangent (along +x).
    pub fn row_direction(&self, x: f64) -> Vector3<f64> {
        self.centre_derivative(x).normalize()
    }

    /// The corn-plane normal n_g × v_l at ground point p with the row direction at x.
    pub fn corn_normal(&self, p: &Vector3<f64>, x: f64) -> Vector3<f64> {
        let n = self.ground.normal(p.x, p.y);
        let v = self.row_direction(x);
        n.cross(&v).try_normalize(1e-12).unwrap_or_else(Vector3::y)
    }

    /// The point of row `row` (−1 right, +1 left) at centre-line parameter x, on the
    /// ground.
    pub fn row_point(&self, row: i32, x: f64) -> Vector3<f64> {
        let c = self.centre_point(x);
        let q = c + self.corn_normal(&c, x) * (f64::from(row) * 0.5 * self.row_spacing_m);
        self.ground.point(q.x, q.y)
    }

    /// Signed distance (m) of p from row `row`'s line along the corn-plane normal:
    /// the lateral scatter a stalk was drawn with (to second order).
    pub fn lateral_offset(&self, row: i32, p: &Vector3<f64>) -> f64 {
        let mut x = p.x;
        for _ in 0..4 {
            let r = self.row_point(row, x);
            let v = self.row_direction(x);
            x += (p - r).dot(&v) * v.x;
        }
        let r = self.row_point(row, x);
        (p - r).dot(&self.corn_normal(&r, x))
    }

    /// Indices of the stalks whose ground point has x in [lo, hi].
    pub fn stalks_between(&self, lo: f64, hi: f64) -> Vec<usize> {
        between(&self.stalk_rows, lo, hi, |i| {
            self.stalks[i].stem.ground_point.x
        })
    }

    /// Indices of the weeds whose ground point has x in [lo, hi].
    pub fn weeds_between(&self, lo: f64, hi: f64) -> Vec<usize> {
        between(&self.weed_rows, lo, hi, |i| {
            self.weeds[i].stem.ground_point.x
        })
    }

    /// The stalks of one row (ids not yet assigned), in planting order.
    fn plant_row(&self, s: &Scenario, row: i32, rng: &mut ChaCha8Rng) -> Vec<Stalk> {
        let f = &s.field;
        let mut stems = Vec::new();
        let mut x = random::uniform(rng, 0.0, f.stalk_spacing_mean_m);
        while x <= s.run.length_m {
            if !random::chance(rng, f.gap_probability) {
                stems.push(self.stalk_at(s, row, x, rng));
                if random::chance(rng, f.double_probability) {
                    let x2 = x + random::uniform(rng, 0.01, f.double_offset_max_m);
                    if x2 <= s.run.length_m {
                        stems.push(self.stalk_at(s, row, x2, rng));
                    }
                }
            }
            let step = (f.stalk_spacing_mean_m + f.stalk_spacing_sd_m * random::normal(rng))
                .max(0.25 * f.stalk_spacing_mean_m);
            x += step / self.centre_derivative(x).norm();
        }
        stems
    }

    /// A stalk planted at centre-line parameter x of `row` (id 0 for now).
    fn stalk_at(&self, s: &Scenario, row: i32, x: f64, rng: &mut ChaCha8Rng) -> Stalk {
        let f = &s.field;
        let r = self.row_point(row, x);
        let n = self.ground.normal(r.x, r.y);
        let n_p = self.corn_normal(&r, x);
        let ground_point = r
            + n_p * (f.lateral_scatter_m * random::normal(rng))
            + n * (f.ground_roughness_m * random::normal(rng));
        let diameter_m = random::uniform(rng, f.diameter_min_m, f.diameter_max_m);
        let height_m = (stage_height_factor(s.render.growth_stage)
            * (f.height_mean_m + f.height_sd_m * random::normal(rng)))
        .max(0.2);
        let lean =
            truncated_half_normal(rng, f.lean_sd_deg.to_radians(), f.lean_max_deg.to_radians());
        let azimuth = random::uniform(rng, 0.0, std::f64::consts::TAU);
        let sway_rad = s.wind.sway_deg.to_radians() * random::uniform(rng, 0.5, 1.5);
        let sway_phase = random::uniform(rng, 0.0, std::f64::consts::TAU);
        let foot_normal = self.ground.normal(ground_point.x, ground_point.y);
        Stalk {
            id: 0,
            row,
            stem: Stem {
                ground_point,
                axis: lean_axis(&foot_normal, lean, azimuth),
                diameter_m,
                height_m,
                sway_rad,
                sway_phase,
            },
            lean_rad: lean,
            lean_azimuth_rad: azimuth,
        }
    }

    fn weed_row(&self, s: &Scenario, row: i32, rng: &mut ChaCha8Rng) -> Vec<Stem> {
        let w = &s.weeds;
        let limit = 0.3 * self.row_spacing_m;
        let mut stems = Vec::new();
        let mut x = random::exponential(rng, w.per_m);
        while x <= s.run.length_m {
            let r = self.row_point(row, x);
            let offset = (w.lateral_sd_m * random::normal(rng)).clamp(-limit, limit);
            let q = r + self.corn_normal(&r, x) * offset;
            let ground_point = self.ground.point(q.x, q.y);
            let diameter_m = random::uniform(rng, w.diameter_min_m, w.diameter_max_m);
            let height_m = random::uniform(rng, w.height_min_m, w.height_max_m);
            let lean = random::uniform(rng, 0.0, w.lean_max_deg.to_radians());
            let azimuth = random::uniform(rng, 0.0, std::f64::consts::TAU);
            let sway_rad = 2.0 * s.wind.sway_deg.to_radians() * random::uniform(rng, 0.5, 1.5);
            let sway_phase = random::uniform(rng, 0.0, std::f64::consts::TAU);
            let normal = self.ground.normal(q.x, q.y);
            stems.push(Stem {
                ground_point,
                axis: lean_axis(&normal, lean, azimuth),
                diameter_m,
                height_m,
                sway_rad,
                sway_phase,
            });
            x += random::exponential(rng, w.per_m);
        }
        stems
    }
}

/// Stalk height relative to V8 (`field.height_mean_m` is the V8 height): +17 %
/// per leaf stage, so V5 ≈ 0.5× and V12 ≈ 1.7× (corn grows roughly linearly
/// through the vegetative stages; Abendroth et al., "Corn Growth and
/// Development", Iowa State PMR 1009, 2011).
pub fn stage_height_factor(stage: u32) -> f64 {
    (1.0 + 0.17 * (f64::from(stage) - 8.0)).max(0.4)
}

/// |N(0, sd²)| redrawn until ≤ max (at most 16 times, then max).
fn truncated_half_normal(rng: &mut ChaCha8Rng, sd: f64, max: f64) -> f64 {
    if !(sd > 0.0) || !(max > 0.0) {
        return 0.0;
    }
    for _ in 0..16 {
        let v = (sd * random::normal(rng)).abs();
        if v <= max {
            return v;
        }
    }
    max
}

/// The normal tilted by `lean` toward the horizontal direction `azimuth`.
fn lean_axis(normal: &Vector3<f64>, lean: f64, azimuth: f64) -> Vector3<f64> {
    let toward = Vector3::new(azimuth.cos(), azimuth.sin(), 0.0);
    match (toward - normal * toward.dot(normal)).try_normalize(1e-12) {
        Some(t) => normal * lean.cos() + t * lean.sin(),
        None => *normal,
    }
}

/// The indices in `rows` (each sorted by x) whose x lies in [lo, hi].
fn between(
    rows: &[std::ops::Range<usize>; 2],
    lo: f64,
    hi: f64,
    x_of: impl Fn(usize) -> f64,
) -> Vec<usize> {
    let mut out = Vec::new();
    for range in rows {
        let (mut a, mut b) = (range.start, range.end);
        while a < b {
            let m = a + (b - a) / 2;
            if x_of(m) < lo {
                a = m + 1;
            } else {
                b = m;
            }
        }
        out.extend((a..range.end).take_while(|&i| x_of(i) <= hi));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(preset: &str) -> Scene {
        Scene::build(&Scenario::preset(preset).unwrap(), 3).unwrap()
    }

    #[test]
    fn the_ground_normal_is_perpendicular_to_the_surface() {
        let g = scene("conventional").ground;
        let (x, y, h) = (4.3, -0.2, 1e-6);
        let tx = g.point(x + h, y) - g.point(x - h, y);
        let ty = g.point(x, y + h) - g.point(x, y - h);
        let n = g.normal(x, y);
        assert!(n.dot(&tx).abs() < 1e-9 && n.dot(&ty).abs() < 1e-9 && n.z > 0.0);
    }

    #[test]
    fn consistent_rows_are_parallel_lines_a_row_spacing_apart() {
        let s = scene("consistent");
        let (a, b) = (s.row_point(-1, 2.0), s.row_point(1, 2.0));
        let n_p = s.corn_normal(&a, 2.0);
        assert!(n_p.y > 0.99, "n_p = n_g × v_l is about +y: {n_p}");
        assert!(((b - a).dot(&n_p) - s.row_spacing_m).abs() < 1e-12);
        let along = s.row_point(-1, 9.0) - a;
        assert!(
            along.dot(&n_p).abs() < 1e-12,
            "the right row drifts off its plane"
        );
        assert!(along.dot(&s.ground.normal(0.0, 0.0)).abs() < 1e-12);
    }

    #[test]
    fn stalks_grow_with_the_stage_and_v8_is_the_field_height() {
        let mean_height = |stage: u32| {
            let mut s = Scenario::preset("conventional").unwrap();
            s.render.growth_stage = stage;
            let scene = Scene::build(&s, 3).unwrap();
            scene.stalks.iter().map(|s| s.stem.height_m).sum::<f64>() / scene.stalks.len() as f64
        };
        let (v5, v8, v12) = (mean_height(5), mean_height(8), mean_height(12));
        assert!((v8 - 1.0).abs() < 0.05, "V8 {v8}");
        assert!(v5 < 0.6 * v8 && v12 > 1.5 * v8, "V5 {v5}, V12 {v12}");
    }

    #[test]
    fn a_leaning_axis_leans_by_its_angle() {
        let n = Vector3::new(0.05, -0.03, 1.0).normalize();
        let a = lean_axis(&n, 0.1, 1.0);
        assert!((a.dot(&n).acos() - 0.1).abs() < 1e-12 && (a.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn stalks_between_returns_exactly_the_window() {
        let s = scene("conventional");
        let got = s.stalks_between(5.0, 6.0);
        let want: Vec<usize> = (0..s.stalks.len())
            .filter(|&i| (5.0..=6.0).contains(&s.stalks[i].stem.ground_point.x))
            .collect();
        assert!(!want.is_empty());
        assert_eq!(got, want);
    }
}
