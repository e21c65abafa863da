//! Objective checks that a rendered run (`RUN/bag/`) looks to a vision frontend
//! like the field it was rendered from, read back from the bag as a user would:
//!
//! - **ground normal**: the paper's ground-plane method
//!   ([`crate::frontend::ground_plane`]) on the front RGB-D frame nearest each
//!   keyframe, against the best plane through the true surface over the soil the
//!   fit used, and against the true normal at the fit's centroid;
//! - **truth boxes**: every `/truth/<side>/detections` box against the stalk it
//!   names, projected with the true pose: the axis must cross the box, and the
//!   depth image inside the box must see the stalk's surface at its true range.
//!
//! The feature check of the back camera (SIFT, epipolar lines) is in
//! `scripts/check_render.py`, with OpenCV.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{bail, Context};
use nalgebra::{Vector2, Vector3};
use serde::Serialize;

use crate::bag::cdr::{self, Decoded};
use crate::bag::Bag;
use crate::frontend::ground_plane::{fit_ground, GroundFitOptions};
use crate::graph::camera::Intrinsics;
use crate::graph::SE3;
use crate::sim::sensors::rig::Rig;
use crate::sim::{Scenario, Scene, Truth};

/// The realism numbers of one run.
#[derive(Clone, Debug, Serialize)]
pub struct Realism {
    pub front_frames: usize,
    pub ground_fits: usize,
    /// The fitted normal against the best plane through the true surface over
    /// the soil the fit used (its error, the ground's curvature aside).
    pub ground_normal_median_deg: f64,
    pub ground_normal_p95_deg: f64,
    /// Against the true surface normal at the inliers' centroid (curvature in).
    pub centroid_normal_median_deg: f64,
    pub centroid_normal_p95_deg: f64,
    pub truth_boxes: usize,
    /// Share of boxes inside the bounding box of their stalk's projected surface.
    pub boxes_in_silhouette: f64,
    /// Median |box centre u − projected axis u| at the box's centre row (px).
    pub box_axis_offset_median_px: f64,
    /// Median |depth − true range| at the box's axis pixel, where depth is valid (m).
    pub box_depth_error_median_m: f64,
}

/// Checks `run_dir` (scenario.toml, truth.json with its seed and frames, bag/).
pub fn check(run_dir: &Path) -> anyhow::Result<Realism> {
    let scenario = Scenario::from_toml_file(&run_dir.join("scenario.toml"))?;
    let truth_path = run_dir.join("truth.json");
    let truth = Truth::read(&truth_path)?;
    let seed = truth
        .seed
        .with_context(|| format!("{}: no seed recorded", truth_path.display()))?;
    let scene = Scene::build(&scenario, seed)?;
    let offset = Vector3::from(scenario.run.offset);
    for (s, t) in scene.stalks.iter().zip(&truth.stalks) {
        if (s.stem.ground_point + offset - t.ground_point).norm() > 1e-9 {
            bail!(
                "{}: stalk {} is not where scenario.toml and seed {seed} put it",
                truth_path.display(),
                t.id
            );
        }
    }
    let rig = Rig::new(&scenario)?;
    let bag = Bag::open(&run_dir.join("bag"))?;
    let poses: BTreeMap<u64, SE3> = truth
        .frames
        .iter()
        .filter_map(|f| {
            let mut pose = f.world_from_body.to_se3()?;
            // Back to the scene's frame (before run.offset).
            pose.translation -= offset;
            Some((f.stamp_ns, pose))
        })
        .collect();
    if poses.is_empty() {
        bail!("{}: no rendered frames recorded", truth_path.display());
    }
    let start = crate::sim::recording::messages::RUN_START_NS;
    let keyframe_ns: Vec<u64> = (0..scenario.keyframe_count())
        .map(|k| start + (k as f64 / scenario.run.keyframe_rate_hz * 1e9).round() as u64)
        .collect();

    let ground = ground_errors(&bag, &poses, &keyframe_ns, &rig, &scene)?;
    let boxes = box_checks(&bag, &poses, &rig, &scene, start)?;
    let (plane, at_centroid) = &ground.1;
    let on_axis = boxes.iter().filter(|b| b.on_axis).count();
    let offsets: Vec<f64> = boxes.iter().map(|b| b.offset_px).collect();
    let depths: Vec<f64> = boxes.iter().filter_map(|b| b.depth_error_m).collect();
    Ok(Realism {
        front_frames: ground.0,
        ground_fits: plane.len(),
        ground_normal_median_deg: quantile(plane, 0.5),
        ground_normal_p95_deg: quantile(plane, 0.95),
        centroid_normal_median_deg: quantile(at_centroid, 0.5),
        centroid_normal_p95_deg: quantile(at_centroid, 0.95),
        truth_boxes: boxes.len(),
        boxes_in_silhouette: on_axis as f64 / boxes.len().max(1) as f64,
        box_axis_offset_median_px: quantile(&offsets, 0.5),
        box_depth_error_median_m: quantile(&depths, 0.5),
    })
}

/// The q-quantile (nearest rank) of `values`; NaN when empty.
fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    v[i]
}

/// A colour or depth frame decoded from the bag ([`crate::bag::image`]), of
/// the size of camera `k` (the checks index its pixels by that size).
fn decode_color(image: &cdr::Image, k: &Intrinsics) -> anyhow::Result<Vec<u8>> {
    let what = || format!("colour frame at {} s", image.header.stamp.seconds());
    let f = crate::bag::image::decode_color(image).with_context(what)?;
    sized(f.width, f.height, k).with_context(what)?;
    Ok(f.rgb)
}

fn decode_depth(image: &cdr::Image, k: &Intrinsics) -> anyhow::Result<Vec<u16>> {
    let what = || format!("depth frame at {} s", image.header.stamp.seconds());
    let f = crate::bag::image::decode_depth(image).with_context(what)?;
    sized(f.width, f.height, k).with_context(what)?;
    Ok(f.mm)
}

fn sized(width: u32, height: u32, k: &Intrinsics) -> anyhow::Result<()> {
    if (width, height) != (k.width, k.height) {
        bail!(
            "the frame is {width}×{height}, the scenario's camera {}×{}",
            k.width,
            k.height
        );
    }
    Ok(())
}

/// The images of one topic by stamp.
fn images(bag: &Bag, topic: &str) -> anyhow::Result<BTreeMap<u64, cdr::Image>> {
    let mut out = BTreeMap::new();
    for m in bag.messages.iter().filter(|m| m.topic == topic) {
        match bag.decode(m) {
            Some(Ok(Decoded::Image(image))) => {
                out.insert(m.log_time, *image);
            }
            Some(Err(e)) => return Err(e.into()),
            _ => bail!("{topic}: not an image topic"),
        }
    }
    Ok(out)
}

fn topic_prefix(bag: &Bag, camera: &str, what: &str) -> anyhow::Result<String> {
    let topics = bag.topics();
    let raw = format!("/{camera}/{what}/image_raw");
    for candidate in [
        raw.clone(),
        format!("{raw}/compressed"),
        format!("{raw}/compressedDepth"),
    ] {
        if topics.contains_key(&candidate) {
            return Ok(candidate);
        }
    }
    bail!("the bag has no {raw} topic")
}

/// Normal errors (degrees) against the true surface's plane over the soil seen,
/// and against its normal at the inliers' centroid.
type NormalErrors = (Vec<f64>, Vec<f64>);

/// (front frames looked at, their normal errors).
fn ground_errors(
    bag: &Bag,
    poses: &BTreeMap<u64, SE3>,
    keyframe_ns: &[u64],
    rig: &Rig,
    scene: &Scene,
) -> anyhow::Result<(usize, NormalErrors)> {
    let colors = images(bag, &topic_prefix(bag, "front", "color")?)?;
    let depths = images(bag, &topic_prefix(bag, "front", "aligned_depth_to_color")?)?;
    let k = rig.front.intrinsics;
    let options = GroundFitOptions::default();
    let mut looked = 0;
    let mut errors = (Vec::new(), Vec::new());
    // The frame nearest each keyframe, each frame once.
    let stamps: std::collections::BTreeSet<u64> = keyframe_ns
        .iter()
        .filter_map(|&t| nearest(&colors, t).map(|(s, _)| *s))
        .collect();
    for stamp in stamps {
        let Some(color) = colors.get(&stamp) else {
            continue;
        };
        let (Some(depth), Some(body)) = (depths.get(&stamp), poses.get(&stamp)) else {
            continue;
        };
        looked += 1;
        let rgb = decode_color(color, &k)?;
        let depth = decode_depth(depth, &k)?;
        let Some(fit) = fit_ground(&rgb, &depth, &k, &options) else {
            continue;
        };
        let world_from_cam = body.compose(&rig.body_from_front);
        let to_cam = world_from_cam.rotation.inverse();
        let angle = |n: &Vector3<f64>| fit.normal.dot(n).clamp(-1.0, 1.0).acos().to_degrees();
        // The best plane through the true surface where the camera saw soil:
        // each voxel moved vertically onto the field's height field.
        let surface: Vec<Vector3<f64>> = fit
            .voxels
            .iter()
            .map(|p| {
                let w = world_from_cam.transform_point(p);
                scene.ground.point(w.x, w.y)
            })
            .collect();
        if let Some(n) = plane_normal(&surface) {
            errors.0.push(angle(&to_cam.act(&n)));
        }
        let c = world_from_cam.transform_point(&fit.centroid);
        errors
            .1
            .push(angle(&to_cam.act(&scene.ground.normal(c.x, c.y))));
    }
    Ok((looked, errors))
}

/// The unit normal (z up) of the least-squares plane through `points` (PCA).
fn plane_normal(points: &[Vector3<f64>]) -> Option<Vector3<f64>> {
    if points.len() < 3 {
        return None;
    }
    let c = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let scatter = points.iter().fold(nalgebra::Matrix3::zeros(), |m, p| {
        m + (p - c) * (p - c).transpose()
    });
    let eigen = nalgebra::SymmetricEigen::new(scatter);
    let i = eigen.eigenvalues.imin();
    let n: Vector3<f64> = eigen.eigenvectors.column(i).into_owned();
    Some(if n.z < 0.0 { -n } else { n })
}

fn nearest<V>(map: &BTreeMap<u64, V>, t: u64) -> Option<(&u64, &V)> {
    let after = map.range(t..).next();
    let before = map.range(..t).next_back();
    match (before, after) {
        (Some(b), Some(a)) => Some(if t - b.0 <= a.0 - t { b } else { a }),
        (b, a) => b.or(a),
    }
}

struct BoxCheck {
    on_axis: bool,
    offset_px: f64,
    depth_error_m: Option<f64>,
}

fn box_checks(
    bag: &Bag,
    poses: &BTreeMap<u64, SE3>,
    rig: &Rig,
    scene: &Scene,
    start_ns: u64,
) -> anyhow::Result<Vec<BoxCheck>> {
    let mut out = Vec::new();
    for (camera, body_from_camera) in rig.sides.iter().zip(&rig.body_from_sides) {
        let topic = format!("/truth/{}/detections", camera.name);
        let depths = images(
            bag,
            &topic_prefix(bag, &camera.name, "aligned_depth_to_color")?,
        )?;
        let k = camera.intrinsics;
        for m in bag.messages.iter().filter(|m| m.topic == topic) {
            let Some(Ok(Decoded::Detections(array))) = bag.decode(m) else {
                bail!(
                    "{topic}: message at {} ns is not a Detection2DArray",
                    m.log_time
                );
            };
            let detections = array.1;
            let (Some(body), Some(depth)) = (poses.get(&m.log_time), depths.get(&m.log_time))
            else {
                continue;
            };
            let depth = decode_depth(depth, &k)?;
            let world_from_cam = body.compose(body_from_camera);
            let t = (m.log_time - start_ns) as f64 * 1e-9;
            for d in &detections {
                let Ok(id) = d.id.parse::<usize>() else {
                    bail!("{topic}: box id '{}' is not a stalk id", d.id);
                };
                let Some(stalk) = scene.stalks.get(id) else {
                    bail!("{topic}: no stalk {id}");
                };
                out.push(check_box(
                    d,
                    &stalk.stem,
                    scene,
                    t,
                    &world_from_cam,
                    &k,
                    &depth,
                ));
            }
        }
    }
    Ok(out)
}

/// The axis pixel on image row `v`, that axis point's range, from 400 samples
/// up the axis; `None` for a row the axis does not reach.
fn axis_at_row(
    stem: &crate::sim::scene::Stem,
    scene: &Scene,
    t: f64,
    cam_from_world: &SE3,
    k: &Intrinsics,
    v: f64,
) -> Option<(Vector2<f64>, f64)> {
    let steps = 400;
    let mut best: Option<(f64, Vector2<f64>, f64)> = None;
    for i in 0..=steps {
        let h = stem.height_m * i as f64 / steps as f64;
        let p = cam_from_world.transform_point(&stem.point_at(&scene.wind, t, h));
        let Some(px) = k.project(&p) else { continue };
        let gap = (px.y - v).abs();
        if best.as_ref().is_none_or(|b| gap < b.0) {
            best = Some((gap, px, p.norm()));
        }
    }
    best.filter(|b| b.0 <= 2.0).map(|b| (b.1, b.2))
}

/// The image bounding box [u0, v0, u1, v1] of the stalk's true surface (a
/// cylinder tapering from its diameter to 0.6 of it at the top, as rendered),
/// clipped to the image: the visible part of the stalk must lie inside it.
fn projected_bounds(
    stem: &crate::sim::scene::Stem,
    scene: &Scene,
    t: f64,
    cam_from_world: &SE3,
    k: &Intrinsics,
) -> Option<[f64; 4]> {
    let axis = stem.axis_at(&scene.wind, t);
    let side = axis
        .cross(&Vector3::z())
        .try_normalize(1e-9)
        .unwrap_or(Vector3::x());
    let other = axis.cross(&side);
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for i in 0..=100 {
        // From 5 cm below the ground point, as the renderer starts the stalk so
        // that it meets the uneven soil (feet sit ±1 cm off the mean surface).
        let h = -0.05 + (stem.height_m + 0.05) * i as f64 / 100.0;
        let r = 0.5 * stem.diameter_m * (1.0 - 0.4 * h.max(0.0) / stem.height_m);
        for j in 0..24 {
            let a = std::f64::consts::TAU * j as f64 / 24.0;
            let p = stem.ground_point + axis * h + (side * a.cos() + other * a.sin()) * r;
            let Some(px) = k.project(&cam_from_world.transform_point(&p)) else {
                continue;
            };
            b = [
                b[0].min(px.x),
                b[1].min(px.y),
                b[2].max(px.x),
                b[3].max(px.y),
            ];
        }
    }
    let (w, h) = (f64::from(k.width), f64::from(k.height));
    let clipped = [b[0].max(0.0), b[1].max(0.0), b[2].min(w), b[3].min(h)];
    (clipped[0] < clipped[2] && clipped[1] < clipped[3]).then_some(clipped)
}

/// Whether the box lies inside the bounding box of the stalk's projected true
/// surface (2 px of slack for facets and rounding), the box centre's offset
/// from the axis on its centre row, and the depth error on the axis there.
fn check_box(
    d: &cdr::Detection2D,
    stem: &crate::sim::scene::Stem,
    scene: &Scene,
    t: f64,
    world_from_cam: &SE3,
    k: &Intrinsics,
    depth: &[u16],
) -> BoxCheck {
    let cam_from_world = world_from_cam.inverse();
    let (cu, cv) = (d.center[0], d.center[1]);
    let (half_w, half_h) = (d.size[0] * 0.5, d.size[1] * 0.5);
    let slack = 2.0;
    let inside = projected_bounds(stem, scene, t, &cam_from_world, k).is_some_and(|b| {
        cu - half_w >= b[0] - slack
            && cv - half_h >= b[1] - slack
            && cu + half_w <= b[2] + slack
            && cv + half_h <= b[3] + slack
    });
    // A centre row below the foot (the stalk into uneven soil) has no axis point.
    let Some((px, range)) = axis_at_row(stem, scene, t, &cam_from_world, k, cv) else {
        return BoxCheck {
            on_axis: inside,
            offset_px: f64::NAN,
            depth_error_m: None,
        };
    };
    let (u, v) = (px.x.round(), px.y.round());
    let depth_error_m = if u >= 0.0 && v >= 0.0 && u < k.width as f64 && v < k.height as f64 {
        let z = f64::from(depth[v as usize * k.width as usize + u as usize]) * 1e-3;
        // Depth is z, not range: compare with the axis point's z less the
        // stalk's radius (the surface faces the camera).
        let ray = k.ray(&Vector2::new(px.x, px.y));
        let true_z = range / ray.norm() - stem.diameter_m * 0.5;
        (z > 0.0).then(|| (z - true_z).abs())
    } else {
        None
    };
    BoxCheck {
        on_axis: inside,
        offset_px: (px.x - cu).abs(),
        depth_error_m,
    }
}
