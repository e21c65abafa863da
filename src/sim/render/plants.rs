//! The plants as triangle meshes, built once per run: corn (a tapered stalk and
//! curved leaves at its nodes), the scene's weed stems, visual-only ground weeds
//! (broadleaf rosettes, grass tufts, small upright stems) and visual-only
//! background rows.
//!
//! Each plant is a set of rigid parts (the stalk, each leaf) with vertices relative
//! to the plant's foot in the world's orientation at rest. A frame moves a plant by
//! its stem's wind sway about the foot ([`Stem::axis_at`]) and each leaf by its own
//! flutter about its collar, so geometry is never rebuilt per frame.
//!
//! Corn shape, after the V-stage descriptions of Abendroth et al., "Corn Growth and
//! Development" (Iowa State PMR 1009, 2011): a V(n) plant shows n collared leaves
//! plus about two unfolding in the whorl, alternate (distichous) leaves on opposite
//! sides of the stalk, the longest in mid-canopy, lower ones drooping more.

use nalgebra::Vector3;

use super::params::RenderParams;
use super::shading::{Material, Rng};
use crate::sim::scene::{Scene, Stem};

/// A mesh vertex: position relative to the plant's foot (m), unit normal, and the
/// surface coordinates the material reads.
#[derive(Clone, Copy, Debug)]
pub(super) struct Vertex {
    pub p: [f32; 3],
    pub n: [f32; 3],
    pub uv: [f32; 2],
}

/// A rigid part of a plant.
#[derive(Clone, Debug)]
pub(super) struct Part {
    /// Triangle ranges (start, end) into [`Meshes::tris`]: full detail and coarse.
    pub tris: [u32; 2],
    pub coarse: [u32; 2],
    /// The vertex range (start, end) its triangles use.
    pub verts: [u32; 2],
    /// Flutter: a rotation about `axis` through `pivot` (relative to the foot) by
    /// `amplitude`·(sin(ωt + phase) + 0.4·sin(2.3ωt + 1.7·phase)).
    pub pivot: [f32; 3],
    pub axis: [f32; 3],
    pub amplitude: f32,
    pub phase: f32,
    pub material: Material,
    /// Truth stalk id + 1 for a scene stalk's stalk part, else 0.
    pub object: u32,
    pub seed: u32,
    pub tint: f32,
}

/// A plant: its foot, its stem (when it sways), its parts and a bounding sphere.
#[derive(Clone, Debug)]
pub(super) struct Plant {
    pub foot: Vector3<f64>,
    pub stem: Option<Stem>,
    pub parts: [u32; 2],
    /// Bounding sphere relative to the foot, at rest (m).
    pub centre: [f32; 3],
    pub radius: f32,
}

/// All plant geometry of a run; `plants` sorted by foot x.
#[derive(Default)]
pub(super) struct Meshes {
    pub verts: Vec<Vertex>,
    pub tris: Vec<[u32; 3]>,
    pub parts: Vec<Part>,
    pub plants: Vec<Plant>,
}

/// A leaf-like ribbon: a curve starting at `start` whose direction turns from
/// `theta0` to `theta1` (rad from `up`) toward the horizontal `out`.
struct Ribbon {
    start: Vector3<f64>,
    up: Vector3<f64>,
    out: Vector3<f64>,
    length: f64,
    width: f64,
    theta0: f64,
    theta1: f64,
    /// How far the edges rise above the midrib, per unit half-width.
    fold: f64,
    /// Width profile: 0 a corn leaf (narrow collar, acute tip), 1 an oval.
    oval: bool,
    segments: usize,
}

impl Meshes {
    /// Everything of `scene` the renderer draws, plus the visual-only plants.
    pub fn build(scene: &Scene, params: &RenderParams, seed: u64) -> Meshes {
        let mut m = Meshes::default();
        let mut rng = Rng::new(seed, 0x91a7);
        for stalk in &scene.stalks {
            let object = u32::try_from(stalk.id + 1).unwrap_or(u32::MAX);
            m.corn(scene, &stalk.stem, object, params, &mut rng);
        }
        m.background_rows(scene, params, &mut rng);
        for weed in &scene.weeds {
            m.weed_stem(&weed.stem, params.weeds.stem_leaf_pairs, true, &mut rng);
        }
        m.ground_weeds(scene, params, &mut rng);
        m.plants.sort_by(|a, b| a.foot.x.total_cmp(&b.foot.x));
        m
    }

    fn begin(&mut self) -> usize {
        self.parts.len()
    }

    fn end(&mut self, first_part: usize, foot: Vector3<f64>, stem: Option<Stem>) {
        let parts = [first_part as u32, self.parts.len() as u32];
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for part in &self.parts[first_part..] {
            for v in &self.verts[part.verts[0] as usize..part.verts[1] as usize] {
                for i in 0..3 {
                    lo[i] = lo[i].min(v.p[i]);
                    hi[i] = hi[i].max(v.p[i]);
                }
            }
        }
        let centre = [0, 1, 2].map(|i| 0.5 * (lo[i] + hi[i]));
        let radius = (0..3).map(|i| (hi[i] - lo[i]).powi(2)).sum::<f32>().sqrt() * 0.5;
        self.plants.push(Plant {
            foot,
            stem,
            parts,
            centre,
            radius,
        });
    }

    fn part(&mut self, material: Material, object: u32, rng: &mut Rng, tint: f32) -> Part {
        let v = self.verts.len() as u32;
        let t = self.tris.len() as u32;
        Part {
            tris: [t, t],
            coarse: [t, t],
            verts: [v, v],
            pivot: [0.0; 3],
            axis: [1.0, 0.0, 0.0],
            amplitude: 0.0,
            phase: 0.0,
            material,
            object,
            seed: (rng.next_u64() >> 32) as u32,
            tint,
        }
    }

    /// A tapered cylinder along `axis` from the foot, `sides` facets, radius
    /// `r0`·(1 − taper·h/H); v is h / `v_unit` (nodes at integer v for a stalk).
    #[allow(clippy::too_many_arguments)]
    fn cylinder(
        &mut self,
        part: &mut Part,
        axis: &Vector3<f64>,
        r0: f64,
        height: f64,
        taper: f64,
        sides: usize,
        v_unit: f64,
    ) {
        let (e1, e2) = basis(axis);
        // Vertices out at r/cos(π/2N)-ish so the facets' silhouette averages to r.
        let scale = 2.0 / (1.0 + (std::f64::consts::PI / sides as f64).cos());
        let base = self.verts.len() as u32;
        for (h, r) in [
            (-0.05, r0 * (1.0 + taper * 0.05 / height)),
            (height, r0 * (1.0 - taper)),
        ] {
            for k in 0..=sides {
                let a = std::f64::consts::TAU * k as f64 / sides as f64;
                let radial = e1 * a.cos() + e2 * a.sin();
                let p = axis * h + radial * (r * scale);
                self.verts.push(vertex(
                    &p,
                    &radial,
                    [k as f32 / sides as f32, (h / v_unit) as f32],
                ));
            }
        }
        let ring = (sides + 1) as u32;
        for k in 0..sides as u32 {
            let (a, b) = (base + k, base + k + 1);
            self.tris.push([a, b, a + ring]);
            self.tris.push([b, b + ring, a + ring]);
        }
        part.verts[1] = self.verts.len() as u32;
        part.tris[1] = self.tris.len() as u32;
        part.coarse = part.tris;
    }

    /// Appends a ribbon's vertices and triangles (full, and coarse on every third ring).
    fn ribbon(&mut self, part: &mut Part, r: &Ribbon) {
        let out = (r.out - r.up * r.out.dot(&r.up))
            .try_normalize(1e-9)
            .unwrap_or_else(|| basis(&r.up).0);
        let across = r.up.cross(&out);
        let base = self.verts.len() as u32;
        let mut p = r.start;
        let m = r.segments.max(1);
        for i in 0..=m {
            let s = i as f64 / m as f64;
            if i > 0 {
                let sm = (i as f64 - 0.5) / m as f64;
                let th = r.theta0 + (r.theta1 - r.theta0) * sm.powf(1.6);
                p += (r.up * th.cos() + out * th.sin()) * (r.length / m as f64);
            }
            let th = r.theta0 + (r.theta1 - r.theta0) * s.powf(1.6);
            let normal = r.up * th.sin() - out * th.cos();
            let half = 0.5
                * r.width
                * if r.oval {
                    (std::f64::consts::PI * s).sin().max(0.08)
                } else {
                    (std::f64::consts::PI * s.powf(0.75))
                        .sin()
                        .max(0.25 * (1.0 - s))
                };
            let lift = normal * (r.fold * half);
            let u = s as f32;
            self.verts.push(vertex(
                &(p - across * half + lift),
                &(normal + across * r.fold).normalize(),
                [u, -1.0],
            ));
            self.verts.push(vertex(&p, &normal, [u, 0.0]));
            self.verts.push(vertex(
                &(p + across * half + lift),
                &(normal - across * r.fold).normalize(),
                [u, 1.0],
            ));
        }
        let quad = |tris: &mut Vec<[u32; 3]>, i: u32, j: u32| {
            let (a, b) = (base + 3 * i, base + 3 * j);
            tris.push([a, a + 1, b]);
            tris.push([a + 1, b + 1, b]);
            tris.push([a + 1, a + 2, b + 1]);
            tris.push([a + 2, b + 2, b + 1]);
        };
        let first = self.tris.len() as u32;
        for i in 0..m as u32 {
            quad(&mut self.tris, i, i + 1);
        }
        let coarse_first = self.tris.len() as u32;
        let mut i = 0;
        while (i as usize) < m {
            let j = (i + 3).min(m as u32);
            quad(&mut self.tris, i, j);
            i = j;
        }
        part.verts[1] = self.verts.len() as u32;
        part.tris = [first, coarse_first];
        part.coarse = [coarse_first, self.tris.len() as u32];
    }

    /// One corn plant on `stem`: the stalk and `growth_stage + 2` leaves.
    fn corn(
        &mut self,
        scene: &Scene,
        stem: &Stem,
        object: u32,
        params: &RenderParams,
        rng: &mut Rng,
    ) {
        let first = self.begin();
        let height = stem.height_m;
        let axis = stem.axis;
        let n = params.growth_stage as usize + 2;
        let first_node = 0.10_f64.min(0.3 * height);
        let pitch = ((0.9 * height - first_node) / (n - 1) as f64).max(0.03);
        let r0 = 0.5 * stem.diameter_m;
        let taper = 0.4;
        let stalk_tint = (0.06 * rng.normal()) as f32;
        let mut stalk = self.part(Material::Stalk, object, rng, stalk_tint);
        self.cylinder(&mut stalk, &axis, r0, height, taper, 12, pitch);
        // Node coordinate v = (h − first node)/pitch: shift the ring's v.
        let shift = (first_node / pitch) as f32;
        for v in &mut self.verts[stalk.verts[0] as usize..stalk.verts[1] as usize] {
            v.uv[1] -= shift;
        }
        self.parts.push(stalk);

        let look = &params.leaves;
        let stage = f64::from(params.growth_stage);
        let longest = look.length_scale * (0.30 + 0.075 * (stage - 5.0));
        let c = scene.ground.point(stem.ground_point.x, stem.ground_point.y);
        let across_row = scene.corn_normal(&c, stem.ground_point.x);
        let phi0 = across_row.y.atan2(across_row.x) + rng.uniform(-0.4, 0.4);
        let sway = look.sway_deg.to_radians() as f32;
        for k in 0..n {
            let rank = k as f64 / (n - 1) as f64;
            let h = first_node + pitch * k as f64;
            let phi = phi0 + std::f64::consts::PI * k as f64 + 0.25 * rng.normal();
            let out = Vector3::new(phi.cos(), phi.sin(), 0.0);
            let out = (out - axis * out.dot(&axis))
                .try_normalize(1e-9)
                .unwrap_or_else(|| basis(&axis).0);
            let profile =
                0.45 + 0.55 * (std::f64::consts::PI * (k as f64 + 1.0) / (n as f64 + 1.0)).sin();
            let length = longest * profile * rng.uniform(0.9, 1.1);
            let theta0 = (40.0 - 22.0 * rank + 6.0 * rng.normal()).to_radians();
            let droop = look.droop * (55.0 + 45.0 * (1.0 - rank) + 10.0 * rng.normal()).max(0.0);
            let senescent = if params.growth_stage >= 10 && k < 2 {
                0.6
            } else {
                0.0
            };
            let tint = (look.colour_variation * rng.normal()) as f32 + senescent;
            let mut leaf = self.part(Material::Leaf, 0, rng, tint);
            let r_h = r0 * (1.0 - taper * h / height);
            let start = axis * h + out * r_h;
            self.ribbon(
                &mut leaf,
                &Ribbon {
                    start,
                    up: axis,
                    out,
                    length,
                    width: look.width_ratio * length,
                    theta0,
                    theta1: theta0 + droop.to_radians(),
                    fold: 0.25,
                    oval: false,
                    segments: 6,
                },
            );
            leaf.pivot = f32v(&start);
            leaf.axis = f32v(&axis.cross(&out));
            leaf.amplitude = sway * rng.uniform(0.6, 1.4) as f32;
            leaf.phase = rng.uniform(0.0, std::f64::consts::TAU) as f32;
            self.parts.push(leaf);
        }
        let sways = stem.sway_rad != 0.0;
        self.end(first, stem.ground_point, sways.then(|| stem.clone()));
    }

    /// Visual-only rows beyond the two the rover drives between.
    fn background_rows(&mut self, scene: &Scene, params: &RenderParams, rng: &mut Rng) {
        let stalks = &scene.stalks;
        if stalks.is_empty() {
            return;
        }
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for s in stalks {
            lo = lo.min(s.stem.ground_point.x);
            hi = hi.max(s.stem.ground_point.x);
        }
        let spacing = (2.0 * (hi - lo) / stalks.len() as f64).clamp(0.05, 1.0);
        for k in 1..=params.background_rows {
            for side in [-1.0, 1.0] {
                let offset = side * (f64::from(k) + 0.5) * scene.row_spacing_m;
                let mut x = lo + rng.uniform(0.0, spacing);
                while x <= hi {
                    let c = scene.centre_point(x);
                    let q = c + scene.corn_normal(&c, x) * (offset + 0.025 * rng.normal());
                    let foot = scene.ground.point(q.x, q.y);
                    let like = &stalks[(rng.next_u64() % stalks.len() as u64) as usize].stem;
                    let normal = scene.ground.normal(foot.x, foot.y);
                    let lean = Vector3::new(rng.normal(), rng.normal(), 0.0) * 0.04;
                    let stem = Stem {
                        ground_point: foot,
                        axis: (normal + lean).normalize(),
                        diameter_m: like.diameter_m,
                        height_m: like.height_m,
                        sway_rad: like.sway_rad,
                        sway_phase: rng.uniform(0.0, std::f64::consts::TAU),
                    };
                    self.corn(scene, &stem, 0, params, rng);
                    x += spacing * (1.0 + 0.18 * rng.normal()).max(0.3);
                }
            }
        }
    }

    /// A weed stem with `pairs` pairs of small oval leaves.
    fn weed_stem(&mut self, stem: &Stem, pairs: u32, sways: bool, rng: &mut Rng) {
        let first = self.begin();
        let mut part = self.part(Material::WeedStem, 0, rng, 0.0);
        let axis = stem.axis;
        self.cylinder(
            &mut part,
            &axis,
            0.5 * stem.diameter_m,
            stem.height_m,
            0.3,
            6,
            1.0,
        );
        self.parts.push(part);
        let phi0 = rng.uniform(0.0, std::f64::consts::TAU);
        for k in 0..pairs {
            let h = stem.height_m * (0.35 + 0.6 * (f64::from(k) + 0.5) / f64::from(pairs));
            for side in [0.0, std::f64::consts::PI] {
                let phi = phi0 + side + 1.6 * f64::from(k);
                let out = Vector3::new(phi.cos(), phi.sin(), 0.0);
                let length = rng.uniform(0.025, 0.07) * (1.2 - 0.5 * h / stem.height_m);
                let tint = (0.12 * rng.normal()) as f32;
                let mut leaf = self.part(Material::WeedLeaf, 0, rng, tint);
                let theta0 = rng.uniform(45.0, 70.0).to_radians();
                self.ribbon(
                    &mut leaf,
                    &Ribbon {
                        start: axis * h,
                        up: axis,
                        out,
                        length,
                        width: length * rng.uniform(0.4, 0.6),
                        theta0,
                        theta1: theta0 + 0.4,
                        fold: 0.1,
                        oval: true,
                        segments: 3,
                    },
                );
                self.parts.push(leaf);
            }
        }
        self.end(
            first,
            stem.ground_point,
            (sways && stem.sway_rad != 0.0).then(|| stem.clone()),
        );
    }

    /// Visual-only weeds on the ground between and beyond the rows.
    fn ground_weeds(&mut self, scene: &Scene, params: &RenderParams, rng: &mut Rng) {
        let w = &params.weeds;
        let Some((lo, hi)) = x_extent(scene) else {
            return;
        };
        let half_width = (f64::from(params.background_rows) + 1.0) * scene.row_spacing_m;
        let (x0, x1) = (lo - 1.0, hi + 1.0);
        let count = (w.ground_per_m2 * (x1 - x0) * 2.0 * half_width).round() as usize;
        for _ in 0..count {
            let x = rng.uniform(x0, x1);
            let y = scene.centre.y(x) + rng.uniform(-half_width, half_width);
            let foot = scene.ground.point(x, y);
            let up = scene.ground.normal(x, y);
            let kind = rng.uniform(0.0, 1.0);
            let size = w.size_scale * rng.uniform(0.6, 1.4);
            if kind < w.rosette_fraction {
                self.rosette(foot, up, size, rng);
            } else if kind < w.rosette_fraction + w.grass_fraction {
                self.grass(foot, up, size, rng);
            } else {
                let lean = Vector3::new(rng.normal(), rng.normal(), 0.0) * 0.15;
                let stem = Stem {
                    ground_point: foot,
                    axis: (up + lean).normalize(),
                    diameter_m: 0.003,
                    height_m: 0.06 + 0.12 * size,
                    sway_rad: 0.0,
                    sway_phase: 0.0,
                };
                self.weed_stem(&stem, 2, false, rng);
            }
        }
    }

    /// A broadleaf rosette: 5–9 oval leaves spread nearly flat.
    fn rosette(&mut self, foot: Vector3<f64>, up: Vector3<f64>, size: f64, rng: &mut Rng) {
        let first = self.begin();
        let leaves = 5 + (rng.next_u64() % 5) as usize;
        let phi0 = rng.uniform(0.0, std::f64::consts::TAU);
        let tint = (0.15 * rng.normal()) as f32;
        for k in 0..leaves {
            let phi = phi0 + std::f64::consts::TAU * k as f64 / leaves as f64 + 0.3 * rng.normal();
            let out = Vector3::new(phi.cos(), phi.sin(), 0.0);
            let length = 0.07 * size * rng.uniform(0.7, 1.3);
            let mut leaf = self.part(Material::WeedLeaf, 0, rng, tint);
            let theta0 = rng.uniform(55.0, 80.0).to_radians();
            self.ribbon(
                &mut leaf,
                &Ribbon {
                    start: up * 0.004,
                    up,
                    out,
                    length,
                    width: length * rng.uniform(0.45, 0.7),
                    theta0,
                    theta1: theta0 + 0.35,
                    fold: 0.12,
                    oval: true,
                    segments: 3,
                },
            );
            self.parts.push(leaf);
        }
        self.end(first, foot, None);
    }

    /// A grass tuft: 6–12 narrow arching blades.
    fn grass(&mut self, foot: Vector3<f64>, up: Vector3<f64>, size: f64, rng: &mut Rng) {
        let first = self.begin();
        let blades = 6 + (rng.next_u64() % 7) as usize;
        let tint = (0.12 * rng.normal()) as f32;
        for _ in 0..blades {
            let phi = rng.uniform(0.0, std::f64::consts::TAU);
            let out = Vector3::new(phi.cos(), phi.sin(), 0.0);
            let length = 0.15 * size * rng.uniform(0.5, 1.3);
            let mut blade = self.part(Material::Grass, 0, rng, tint);
            let theta0 = rng.uniform(5.0, 35.0).to_radians();
            self.ribbon(
                &mut blade,
                &Ribbon {
                    start: out * 0.005,
                    up,
                    out,
                    length,
                    width: 0.006 * size.sqrt(),
                    theta0,
                    theta1: theta0 + rng.uniform(0.6, 1.4),
                    fold: 0.0,
                    oval: false,
                    segments: 3,
                },
            );
            self.parts.push(blade);
        }
        self.end(first, foot, None);
    }
}

/// The x range of the scene's stalks.
fn x_extent(scene: &Scene) -> Option<(f64, f64)> {
    let xs = scene.stalks.iter().map(|s| s.stem.ground_point.x);
    let lo = xs.clone().fold(f64::INFINITY, f64::min);
    let hi = xs.fold(f64::NEG_INFINITY, f64::max);
    (lo <= hi).then_some((lo, hi))
}

/// Two unit vectors completing `a` to a right-handed orthonormal basis.
pub(super) fn basis(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if a.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = a.cross(&helper).normalize();
    let e2 = a.cross(&e1);
    (e1, e2)
}

fn f32v(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn vertex(p: &Vector3<f64>, n: &Vector3<f64>, uv: [f32; 2]) -> Vertex {
    Vertex {
        p: f32v(p),
        n: f32v(n),
        uv,
    }
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    use super::*;
    use crate::sim::Scenario;

    #[test]
    fn leaf_count_and_length_grow_with_the_stage() {
        let mut s = Scenario::preset("conventional").unwrap();
        s.run.length_m = 2.0;
        let scene = Scene::build(&s, 2).unwrap();
        let mut reach = Vec::new();
        for stage in [5, 12] {
            let mut p = RenderParams::default();
            p.growth_stage = stage;
            p.background_rows = 0;
            p.weeds.ground_per_m2 = 0.0;
            let m = Meshes::build(&scene, &p, 1);
            let corn = m
                .plants
                .iter()
                .find(|pl| m.parts[pl.parts[0] as usize].object > 0)
                .unwrap();
            assert_eq!(corn.parts[1] - corn.parts[0], stage + 3);
            reach.push(corn.radius);
        }
        assert!(reach[1] > reach[0] * 1.3, "{reach:?}");
    }
}
