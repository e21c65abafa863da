//! Where on a stem the SfM features sit, and the plane distance of the axes.
//!
//! A stem's features lie on the half of its cylinder that faces the camera, in
//! front of the axis that the corn plane, the stalk variables and the boxes'
//! centres describe. Spread evenly across the stem's image width (u ∝ r·sin φ
//! uniform on [−r, r]), a feature at angle φ sits r·cos φ in front of the axis:
//! on average E[cos φ] = π/4 of the radius. A plane fitted through them is that
//! much nearer the camera than the axes' plane, and since the boxes see the axes,
//! the joint solve would otherwise shrink the row to reconcile the two (the
//! odometry scale `k0` absorbed −2 % on the `consistent` preset without GNSS).
//!
//! The radius is the data's own: a box w px wide at depth z spans a stem of
//! radius w·z/(2·f_x), z being where the box centre's ray meets the SfM plane.

use std::f64::consts::FRAC_PI_4;

use nalgebra::{Vector2, Vector3};

use crate::graph::camera::{box_centre, Intrinsics};

/// The mean offset of a stem's features in front of its axis, in radii.
pub const MEAN_SURFACE_OFFSET: f64 = FRAC_PI_4;

/// The radius (m) of the stem in a box `bbox` ([u0, v0, u1, v1], px) whose centre's
/// ray meets the plane of unit normal `normal` at `distance` (m) from the camera,
/// the stem standing along `up` (all in the camera frame); `None` when the ray
/// misses the plane or the box is no wider than the axis's own slant.
///
/// A vertical axis seen by a tilted camera projects slanted (toward the vertical
/// vanishing point), so a box spans the axis's u-extent over its height plus the
/// stem's width: w = |Δu_axis| + 2·f_x·r/z.
pub fn radius_in_box(
    bbox: &[f64; 4],
    normal: &Vector3<f64>,
    distance: f64,
    up: &Vector3<f64>,
    k: &Intrinsics,
) -> Option<f64> {
    let centre = box_centre(bbox);
    let ray = k.ray(&centre);
    let along = normal.dot(&ray).abs();
    if !(along > 1e-6) {
        return None;
    }
    let depth = distance.abs() / along;
    let slant = axis_slant(k, up, &centre);
    let stem_px = (bbox[2] - bbox[0]) - (slant * (bbox[3] - bbox[1])).abs();
    let radius = stem_px * depth / (2.0 * k.fx);
    (radius.is_finite() && radius > 0.0).then_some(radius)
}

/// du/dv of the image of a stem standing along `up` (camera frame) through
/// `pixel`: the line toward the vertical's vanishing point. From the ray's
/// point p at depth 1, d/dε of the projection of p + ε·up at ε = 0. Zero where
/// the stem's image runs along a row (no vertical extent to measure).
pub fn axis_slant(k: &Intrinsics, up: &Vector3<f64>, pixel: &Vector2<f64>) -> f64 {
    let ray = k.ray(pixel);
    let (x, y) = (ray.x, ray.y);
    let du = k.fx * (up.x - x * up.z);
    let dv = k.fy * (up.y - y * up.z);
    if dv.abs() > 1e-9 * du.abs().max(1.0) {
        du / dv
    } else {
        0.0
    }
}

/// The median of the radii, robust to occluded (narrower) and merged (wider) boxes.
pub fn median_radius(mut radii: Vec<f64>) -> Option<f64> {
    if radii.is_empty() {
        return None;
    }
    radii.sort_by(f64::total_cmp);
    Some(radii[radii.len() / 2])
}

/// The signed distance of the axes' plane from a camera whose features' plane
/// is at `feature_distance` (m), for stems of radius `radius` (m): farther by π/4·r.
pub fn axis_distance(feature_distance: f64, radius: f64) -> f64 {
    feature_distance + feature_distance.signum() * MEAN_SURFACE_OFFSET * radius
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Features spread evenly in u across a stem's image width, seen head on:
    /// their mean depth is π/4·r in front of the axis (a Monte Carlo of the
    /// cylinder, independent of the closed form).
    #[test]
    fn features_even_across_the_width_sit_a_quarter_pi_radius_in_front() {
        let (r, n) = (0.012, 100_000);
        let mean_offset: f64 = (0..n)
            .map(|i| {
                let u = -r + 2.0 * r * (i as f64 + 0.5) / n as f64;
                (r * r - u * u).sqrt()
            })
            .sum::<f64>()
            / n as f64;
        assert!((mean_offset / r - MEAN_SURFACE_OFFSET).abs() < 1e-4);
        let d = -0.3;
        assert!((axis_distance(d, r) - (d - MEAN_SURFACE_OFFSET * r)).abs() < 1e-15);
    }

    /// The slant against the projection of two points of a vertical axis.
    #[test]
    fn the_slant_is_that_of_two_projected_axis_points() {
        let k = Intrinsics {
            fy: 600.0,
            ..Intrinsics::d435_640x480()
        };
        let t: f64 = 0.4;
        let up = Vector3::new(0.0, -t.cos(), t.sin());
        let p = Vector3::new(0.1, 0.05, 0.4);
        let q = p + up * 1e-6;
        let (a, b) = (k.project(&p).unwrap(), k.project(&q).unwrap());
        let expected = (b.x - a.x) / (b.y - a.y);
        assert!(
            (axis_slant(&k, &up, &a) - expected).abs() < 1e-6,
            "{expected}"
        );
        assert!(expected.abs() > 0.01);
    }

    #[test]
    fn a_box_as_wide_as_its_stem_gives_back_the_radius() {
        let k = Intrinsics::d435_640x480();
        let (r, depth) = (0.011, 0.4);
        let w = 2.0 * k.fx * r / depth;
        // Straight ahead of a camera whose up is −y: the axis projects vertical.
        let bbox = [320.0 - w / 2.0, 100.0, 320.0 + w / 2.0, 380.0];
        let normal = Vector3::new(0.0, 0.0, 1.0);
        let up = Vector3::new(0.0, -1.0, 0.0);
        let got = radius_in_box(&bbox, &normal, depth, &up, &k).unwrap();
        assert!((got - r).abs() < 1e-12);
        assert_eq!(median_radius(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median_radius(vec![]), None);
    }

    /// A camera tilted down 30° sees a vertical stem off-centre slanted: the box
    /// of its projected cylinder (measured here by projecting the silhouette
    /// edges at both ends) is wider than 2·f·r/z, and the slant is taken off.
    #[test]
    fn the_slant_of_a_vertical_stem_in_a_tilted_camera_is_not_its_width() {
        let k = Intrinsics::d435_640x480();
        let tilt: f64 = 30f64.to_radians();
        // Camera frame: x right, y down, z forward, pitched down by `tilt`.
        let up = Vector3::new(0.0, -tilt.cos(), tilt.sin());
        let normal = Vector3::new(0.0, tilt.sin(), tilt.cos()); // horizontal, toward the row
        let (r, d) = (0.012, 0.35);
        // The stem axis: 0.15 m to the right at horizontal distance d, heights −0.1..0.2
        // relative to the camera; camera-frame points.
        let right = Vector3::new(1.0, 0.0, 0.0);
        let point = |h: f64| right * 0.15 + normal * d + up * h;
        let project = |x: &Vector3<f64>| (k.fx * x.x / x.z + k.cx, k.fy * x.y / x.z + k.cy);
        let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for i in 0..=100 {
            let p = point(-0.1 + 0.3 * i as f64 / 100.0);
            let (u, v) = project(&p);
            let half = k.fx * r / p.z;
            u0 = u0.min(u - half);
            u1 = u1.max(u + half);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        let bbox = [u0, v0, u1, v1];
        let naive = (u1 - u0) * d / (2.0 * k.fx);
        let got = radius_in_box(&bbox, &normal, d, &up, &k).unwrap();
        assert!(naive > 1.2 * r, "the slant widens the box: {naive}");
        assert!((got - r).abs() < 0.15 * r, "{got} vs {r}");
    }
}
