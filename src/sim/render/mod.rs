//! A deterministic pure-Rust RGB-D renderer of the simulated corn field: colour
//! (sRGB8), aligned depth (mm, RealSense-like noise) and a per-pixel stalk id,
//! for any camera pose and time.
//!
//! - [`params`]: every parameter ([`RenderParams`], the `[render]` section).
//! - `plants`: corn, weed and background-row meshes, built once per run.
//! - `soil`: the ground height field hit per pixel, its relief and texture.
//! - `raster`: the z-buffered triangle rasterizer (a visibility buffer).
//! - `shading`: materials, sun flecks, sky, haze and sRGB encoding.
//! - `depth_noise`: the D435-like depth model.
//!
//! A frame is drawn in three passes: plants near the camera's frustum are moved
//! by the wind at `time_s` and rasterized into a visibility buffer (depth,
//! triangle, barycentrics); the ground's depth is solved per pixel and the nearer
//! surface wins; each pixel is then shaded once. The same scene, params, seed and
//! view give a byte-identical [`Frame`]; nothing depends on threads or the clock,
//! so callers may render frames in parallel.
//!
//! ```
//! use rowslam::graph::{Intrinsics, SE3, SO3};
//! use rowslam::sim::render::{visible_boxes, RenderParams, RenderScene, View};
//! use rowslam::sim::{Scenario, Scene};
//! use nalgebra::{Matrix3, Vector3};
//!
//! let mut scenario = Scenario::preset("conventional").unwrap();
//! scenario.set("run.length_m=2").unwrap();
//! let scene = Scene::build(&scenario, 1).unwrap();
//! let render = RenderScene::new(&scene, &RenderParams::default(), 1).unwrap();
//! // A camera 0.35 m from the right row at 0.2 m height, looking at it (−y).
//! let r = Matrix3::from_columns(&[Vector3::x(), -Vector3::z(), -Vector3::y()]);
//! let z = scene.ground.height(1.0, 0.0) + 0.2;
//! let view = View {
//!     intrinsics: Intrinsics::d435_640x480(),
//!     world_from_camera: SE3::new(SO3::from_matrix_unchecked(r), Vector3::new(1.0, -0.03, z)),
//!     time_s: 0.0,
//!     noise_seed: 5,
//! };
//! let frame = render.render(&view);
//! assert_eq!(frame.rgb.len(), 640 * 480 * 3);
//! assert!(!visible_boxes(&frame, 50).is_empty());
//! ```

mod depth_noise;
pub mod params;
mod plants;
mod raster;
mod shading;
mod soil;

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};

pub use params::{DepthParams, LeafLook, LightParams, RenderParams, SoilLook, WeedLook};

use crate::graph::{Intrinsics, SE3};
use crate::sim::scene::{Ground, Scene, Wind};
use crate::sim::SimError;
use plants::Meshes;
use raster::{GBuffer, Projector, NONE};
use shading::{plant_albedo, Encoder, Light, Material};
use soil::SoilTexture;

/// Where the ground is solved up to (m of camera depth); haze hides the rest.
const GROUND_FAR_M: f64 = 40.0;

/// The static geometry and textures of one run, built once; `Send + Sync`.
pub struct RenderScene {
    params: RenderParams,
    ground: Ground,
    wind: Wind,
    meshes: Meshes,
    soil: SoilTexture,
    light: Light,
    encoder: Encoder,
}

/// One camera view: intrinsics, the pose of the optical frame (x right, y down,
/// z forward) in the world, the time the wind is sampled at (s), and the seed of
/// this frame's depth noise.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    pub intrinsics: Intrinsics,
    pub world_from_camera: SE3,
    pub time_s: f64,
    pub noise_seed: u64,
}

/// One rendered frame, all buffers row-major and pixel-aligned.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// sRGB8, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    /// Depth along the optical axis (mm), with sensor noise; 0 = no depth.
    pub depth_mm: Vec<u16>,
    /// 0 where no scene stalk's stem is visible, else the truth stalk id + 1
    /// (leaves, weeds and background rows are 0).
    pub stalk_id: Vec<u32>,
}

/// The image box of the visible part of one stalk.
#[derive(Clone, Debug, PartialEq)]
pub struct VisibleBox {
    pub stalk_id: u64,
    /// Pixel edges: pixel column i spans [i, i + 1).
    pub x_min: f64,
    pub y_min: f64,
    pub x_max: f64,
    pub y_max: f64,
    /// Pixels of the stalk visible.
    pub pixels: u32,
}

/// The boxes of the visible part of every stalk in `frame` (from its id buffer)
/// with at least `min_pixels` pixels, sorted by stalk id.
pub fn visible_boxes(frame: &Frame, min_pixels: u32) -> Vec<VisibleBox> {
    let w = frame.width as usize;
    let mut boxes: BTreeMap<u32, [u32; 5]> = BTreeMap::new();
    for (i, &id) in frame.stalk_id.iter().enumerate() {
        if id == 0 || w == 0 {
            continue;
        }
        let (x, y) = ((i % w) as u32, (i / w) as u32);
        let b = boxes.entry(id).or_insert([x, y, x, y, 0]);
        b[0] = b[0].min(x);
        b[1] = b[1].min(y);
        b[2] = b[2].max(x);
        b[3] = b[3].max(y);
        b[4] += 1;
    }
    boxes
        .into_iter()
        .filter(|(_, b)| b[4] >= min_pixels)
        .map(|(id, b)| VisibleBox {
            stalk_id: u64::from(id - 1),
            x_min: f64::from(b[0]),
            y_min: f64::from(b[1]),
            x_max: f64::from(b[2] + 1),
            y_max: f64::from(b[3] + 1),
            pixels: b[4],
        })
        .collect()
}

/// A part as placed in one frame: its rotation to the world (for normals) and
/// the height of its plant's foot.
struct PlacedPart {
    part: u32,
    world_rotation: Matrix3<f32>,
    foot_z: f32,
}

/// Everything of a frame before the depth noise.
struct Composite {
    rgb: Vec<u8>,
    /// True camera depth (m), +∞ where nothing was hit.
    z: Vec<f32>,
    thin: Vec<bool>,
    stalk_id: Vec<u32>,
}

/// The rotation taking unit vector a to unit vector b (Rodrigues).
fn rotation_between(a: &Vector3<f64>, b: &Vector3<f64>) -> Matrix3<f64> {
    let v = a.cross(b);
    let c = a.dot(b);
    if c < -0.999_999 {
        return Matrix3::identity();
    }
    let k = crate::graph::lie::so3::hat(&v);
    Matrix3::identity() + k + k * k * (1.0 / (1.0 + c))
}

/// The rotation by `angle` about unit `axis`.
fn rotation_about(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let k = crate::graph::lie::so3::hat(axis);
    Matrix3::identity() + k * angle.sin() + k * k * (1.0 - angle.cos())
}

impl RenderScene {
    /// Builds the meshes and textures of `scene` under `params` (validated
    /// first); `seed` draws everything the scene does not fix (leaf angles,
    /// background rows, ground weeds, soil texture).
    pub fn new(scene: &Scene, params: &RenderParams, seed: u64) -> Result<RenderScene, SimError> {
        params.validate()?;
        let meshes = Meshes::build(scene, params, shading::mix64(seed ^ 0x9e11));
        let soil = SoilTexture::new(&params.soil, shading::mix64(seed ^ 0x5011));
        Ok(RenderScene {
            params: params.clone(),
            ground: scene.ground.clone(),
            wind: scene.wind.clone(),
            meshes,
            soil,
            light: Light::new(params, seed),
            encoder: Encoder::new(),
        })
    }

    pub fn params(&self) -> &RenderParams {
        &self.params
    }

    /// Renders `view`: colour, noisy depth and the stalk-id buffer.
    pub fn render(&self, view: &View) -> Frame {
        let k = &view.intrinsics;
        let c = self.composite(view);
        let depth_mm = depth_noise::depth_image(
            &depth_noise::DepthInput {
                width: k.width as usize,
                height: k.height as usize,
                z: &c.z,
                thin: &c.thin,
                fx: k.fx,
            },
            &self.params.depth,
            view.noise_seed,
        );
        Frame {
            width: k.width,
            height: k.height,
            rgb: c.rgb,
            depth_mm,
            stalk_id: c.stalk_id,
        }
    }

    /// The noise-free depth along the optical axis (m) per pixel of `view`, +∞
    /// where nothing is hit: what [`RenderScene::render`] adds noise to.
    pub fn true_depth_m(&self, view: &View) -> Vec<f32> {
        self.composite(view).z
    }

    fn composite(&self, view: &View) -> Composite {
        let k = &view.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        if !k.is_valid() {
            return Composite {
                rgb: vec![0; w * h * 3],
                z: vec![f32::INFINITY; w * h],
                thin: vec![false; w * h],
                stalk_id: vec![0; w * h],
            };
        }
        let world_from_camera = &view.world_from_camera;
        let r_wc = *world_from_camera.rotation.matrix();
        let centre = world_from_camera.translation;
        let ray = |u: f64, v: f64| r_wc * Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);

        let (g, tris, placed) = self.rasterize_plants(view);
        let soil_z = soil::ground_depth(&self.ground, &centre, &ray, w, h, GROUND_FAR_M);

        let n0 = self.ground.normal(centre.x, centre.y);
        let n0f = Vector3::new(n0.x as f32, n0.y as f32, n0.z as f32);
        let relief_mean = 0.5 * self.params.soil.relief_m as f32;
        let d00 = ray(0.5, 0.5);
        let (du, dv) = (ray(1.5, 0.5) - d00, ray(0.5, 1.5) - d00);
        let fx = k.fx as f32;
        let mut out = Composite {
            rgb: vec![0; w * h * 3],
            z: vec![f32::INFINITY; w * h],
            thin: vec![false; w * h],
            stalk_id: vec![0; w * h],
        };
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let d = d00 + du * x as f64 + dv * y as f64;
                let df = Vector3::new(d.x as f32, d.y as f32, d.z as f32);
                let len = df.norm();
                let zp = g.depth(i);
                let zs = soil_z[i];
                let mut colour = None;
                let mut z = zp;
                if zs.is_finite() && zs <= zp + 0.01 {
                    let p = centre + d * f64::from(zs);
                    let cos = (-df.dot(&n0f) / len).max(1e-3);
                    let footprint = zs * len / (fx * cos.sqrt());
                    let s = self.soil.sample(p.x, p.y, footprint);
                    let relief = (s.height_m - relief_mean) * (cos / 0.25).min(1.0);
                    let zr = zs - relief / (len * cos);
                    if zr < zp {
                        z = zr;
                        let pf = [p.x as f32, p.y as f32, p.z as f32];
                        let e = self.light.irradiance(pf, &n0f, 0.0);
                        colour = Some(s.albedo.map(|a| a * e));
                    }
                }
                if colour.is_none() && g.tri[i] != NONE {
                    let (placed_index, tri) = tris[g.tri[i] as usize];
                    let pp = &placed[placed_index as usize];
                    let part = &self.meshes.parts[pp.part as usize];
                    let [b1, b2] = g.bary[i];
                    let b0 = 1.0 - b1 - b2;
                    let t = self.meshes.tris[tri as usize];
                    let verts = &self.meshes.verts;
                    let (va, vb, vc) = (
                        &verts[t[0] as usize],
                        &verts[t[1] as usize],
                        &verts[t[2] as usize],
                    );
                    let u = b0 * va.uv[0] + b1 * vb.uv[0] + b2 * vc.uv[0];
                    let v = b0 * va.uv[1] + b1 * vb.uv[1] + b2 * vc.uv[1];
                    let nl = Vector3::new(
                        b0 * va.n[0] + b1 * vb.n[0] + b2 * vc.n[0],
                        b0 * va.n[1] + b1 * vb.n[1] + b2 * vc.n[1],
                        b0 * va.n[2] + b1 * vb.n[2] + b2 * vc.n[2],
                    );
                    let mut n = (pp.world_rotation * nl).try_normalize(1e-12).unwrap_or(n0f);
                    if n.dot(&df) > 0.0 {
                        n = -n;
                    }
                    let p = centre + d * f64::from(zp);
                    let pf = [p.x as f32, p.y as f32, p.z as f32];
                    let e = self.light.irradiance(pf, &n, pf[2] - pp.foot_z);
                    let albedo = plant_albedo(part.material, u, v, part.seed, part.tint);
                    colour = Some(albedo.map(|a| a * e));
                    out.thin[i] = part.material.is_thin();
                    if part.material == Material::Stalk {
                        out.stalk_id[i] = part.object;
                    }
                }
                let rgb = match colour {
                    Some(c) => {
                        out.z[i] = z;
                        self.light.haze(c, z * len)
                    }
                    None => self.light.sky(&(df / len)),
                };
                for (ch, value) in rgb.iter().enumerate() {
                    out.rgb[3 * i + ch] = self.encoder.encode(*value);
                }
            }
        }
        out
    }

    /// Rasterizes the plants near the view: the visibility buffer, per frame
    /// triangle (placed part, mesh triangle), and the placed parts.
    fn rasterize_plants(&self, view: &View) -> (GBuffer, Vec<(u32, u32)>, Vec<PlacedPart>) {
        let k = &view.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        let mut g = GBuffer::new(w, h);
        let mut tris = Vec::new();
        let mut placed = Vec::new();
        let world_from_camera = &view.world_from_camera;
        let camera_from_world = world_from_camera.inverse();
        let r_cw = *camera_from_world.rotation.matrix();
        let t_cw = camera_from_world.translation;
        let r_wc = *world_from_camera.rotation.matrix();
        let centre = world_from_camera.translation;
        let max_d = self.params.max_distance_m;
        // The frustum's x extent out to max_d, widened by the largest plant.
        let (mut x_lo, mut x_hi) = (centre.x, centre.x);
        for (u, v) in [
            (0.0, 0.0),
            (k.width as f64, 0.0),
            (0.0, k.height as f64),
            (k.width as f64, k.height as f64),
        ] {
            let d = r_wc * Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
            let x = centre.x + d.x * max_d;
            x_lo = x_lo.min(x);
            x_hi = x_hi.max(x);
        }
        let margin = 1.5;
        let plants = &self.meshes.plants;
        let first = plants.partition_point(|p| p.foot.x < x_lo - margin);
        let last = plants.partition_point(|p| p.foot.x <= x_hi + margin);
        // Inward unit normals of the four side planes of the frustum.
        let planes = [
            Vector3::new(k.fx, 0.0, k.cx),
            Vector3::new(-k.fx, 0.0, k.width as f64 - k.cx),
            Vector3::new(0.0, k.fy, k.cy),
            Vector3::new(0.0, -k.fy, k.height as f64 - k.cy),
        ]
        .map(|n| n.normalize());
        let proj = Projector {
            fx: k.fx as f32,
            fy: k.fy as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
        };
        let omega = self.wind.angular_frequency;
        let t = view.time_s;
        let mut cam_verts: Vec<[f32; 3]> = Vec::new();
        for plant in &plants[first..last] {
            let sway = match &plant.stem {
                Some(stem) => rotation_between(&stem.axis, &stem.axis_at(&self.wind, t)),
                None => Matrix3::identity(),
            };
            let c_local = Vector3::new(
                f64::from(plant.centre[0]),
                f64::from(plant.centre[1]),
                f64::from(plant.centre[2]),
            );
            let c_cam = r_cw * (plant.foot + sway * c_local) + t_cw;
            // Flutter moves leaf tips by up to ≈0.5 rad·length: pad the sphere.
            let r = f64::from(plant.radius) * 1.3 + 0.02;
            if c_cam.z < -r || c_cam.z - r > max_d || planes.iter().any(|n| n.dot(&c_cam) < -r) {
                continue;
            }
            let coarse = c_cam.z > self.params.leaves.lod_distance_m;
            for part_index in plant.parts[0]..plant.parts[1] {
                let part = &self.meshes.parts[part_index as usize];
                let flutter = if part.amplitude != 0.0 {
                    let ph = f64::from(part.phase);
                    let angle = f64::from(part.amplitude)
                        * ((omega * t + ph).sin() + 0.4 * (2.3 * omega * t + 1.7 * ph).sin());
                    let axis = Vector3::new(
                        f64::from(part.axis[0]),
                        f64::from(part.axis[1]),
                        f64::from(part.axis[2]),
                    );
                    rotation_about(&axis, angle)
                } else {
                    Matrix3::identity()
                };
                let pivot = Vector3::new(
                    f64::from(part.pivot[0]),
                    f64::from(part.pivot[1]),
                    f64::from(part.pivot[2]),
                );
                let world_rotation = sway * flutter;
                let a = r_cw * world_rotation;
                let b = r_cw * (plant.foot + sway * pivot - world_rotation * pivot) + t_cw;
                let af: Matrix3<f32> = a.cast();
                let bf = [b.x as f32, b.y as f32, b.z as f32];
                let v0 = part.verts[0] as usize;
                cam_verts.clear();
                cam_verts.extend(
                    self.meshes.verts[v0..part.verts[1] as usize]
                        .iter()
                        .map(|v| {
                            let p = v.p;
                            [0, 1, 2].map(|r| {
                                af[(r, 0)] * p[0] + af[(r, 1)] * p[1] + af[(r, 2)] * p[2] + bf[r]
                            })
                        }),
                );
                let placed_index = placed.len() as u32;
                placed.push(PlacedPart {
                    part: part_index,
                    world_rotation: world_rotation.cast(),
                    foot_z: plant.foot.z as f32,
                });
                let range = if coarse { part.coarse } else { part.tris };
                for tri in range[0]..range[1] {
                    let ids = self.meshes.tris[tri as usize];
                    let v = ids.map(|i| cam_verts[i as usize - v0]);
                    let id = tris.len() as u32;
                    g.draw(&proj, &v, id);
                    tris.push((placed_index, tri));
                }
            }
        }
        (g, tris, placed)
    }
}

#[cfg(test)]
mod tests;
