//! Where a stem shows in a side-camera image: its silhouette box and what of it
//! nearer stems hide.
//!
//! A stem is a cylinder of its diameter along its (possibly swaying) axis, from its
//! ground point up to its height. The visible part of the axis is the segment in
//! front of the camera (depth ≥ 5 cm) whose projection lies between two image rows
//! (the image's top and bottom, or a band inside them); its silhouette box spans the
//! projected segment widened by the projected radius f·r/z at each end (px), and at
//! the foot down to the near edge of the base disc.

use nalgebra::{Vector2, Vector3};

use crate::frontend::Intrinsics;
use crate::graph::SE3;
use crate::sim::scene::{Stem, Wind};

/// Points closer than this to the camera plane are behind it (m).
const NEAR_M: f64 = 0.05;

/// A side camera at one keyframe.
#[derive(Clone, Debug)]
pub(crate) struct View {
    pub world_from_cam: SE3,
    pub cam_from_world: SE3,
    pub intrinsics: Intrinsics,
    /// Keyframe time (s): where swaying stems are.
    pub time: f64,
}

impl View {
    pub fn new(world_from_cam: SE3, intrinsics: Intrinsics, time: f64) -> View {
        View {
            cam_from_world: world_from_cam.inverse(),
            world_from_cam,
            intrinsics,
            time,
        }
    }

    /// The pixel of a world point; `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        self.intrinsics
            .project(&self.cam_from_world.transform_point(p))
    }

    /// The camera centre in the world (m).
    pub fn centre(&self) -> Vector3<f64> {
        self.world_from_cam.translation
    }
}

/// A stem's visible silhouette in one view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Silhouette {
    /// [u_min, v_min, u_max, v_max] (px), not clipped horizontally.
    pub bbox: [f64; 4],
    /// Depth of the visible segment's midpoint (m).
    pub depth: f64,
    /// The visible part of the axis, as heights above the ground point (m).
    pub heights: (f64, f64),
    /// The projected ends of the visible axis segment (px).
    pub axis: [Vector2<f64>; 2],
}

impl Silhouette {
    /// The midpoint of the projected visible axis: a point of the projected axis.
    pub fn axis_centre(&self) -> Vector2<f64> {
        (self.axis[0] + self.axis[1]) * 0.5
    }
}

/// The silhouette of `stem` in `view` between image rows `v_lo` and `v_hi` (px),
/// or `None` when no part of it is in that band, in front and within `max_depth` m.
pub(crate) fn silhouette(
    view: &View,
    stem: &Stem,
    wind: &Wind,
    (v_lo, v_hi): (f64, f64),
    max_depth: f64,
) -> Option<Silhouette> {
    let k = &view.intrinsics;
    let axis = stem.axis_at(wind, view.time);
    let bottom = view.cam_from_world.transform_point(&stem.ground_point);
    let top = view
        .cam_from_world
        .transform_point(&(stem.ground_point + axis * stem.height_m));
    // Keep t ∈ [0, 1] of bottom + t·(top − bottom) where each f(p) ≥ 0, f linear:
    // depth ≥ NEAR_M, v ≥ v_lo and v ≤ v_hi (for depth > 0).
    let constraints = |p: &Vector3<f64>| {
        [
            p.z - NEAR_M,
            k.fy * p.y + (k.cy - v_lo) * p.z,
            -(k.fy * p.y + (k.cy - v_hi) * p.z),
        ]
    };
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (f0, f1) in constraints(&bottom).into_iter().zip(constraints(&top)) {
        if f0 < 0.0 && f1 < 0.0 {
            return None;
        }
        if f0 < 0.0 {
            t0 = t0.max(f0 / (f0 - f1));
        } else if f1 < 0.0 {
            t1 = t1.min(f0 / (f0 - f1));
        }
    }
    if !(t1 > t0) {
        return None;
    }
    let q0 = bottom + (top - bottom) * t0;
    let q1 = bottom + (top - bottom) * t1;
    let depth = 0.5 * (q0.z + q1.z);
    if depth > max_depth {
        return None;
    }
    let (p0, p1) = (k.project(&q0)?, k.project(&q1)?);
    let radius = 0.5 * stem.diameter_m;
    let (w0, w1) = (k.fx * radius / q0.z, k.fx * radius / q1.z);
    let mut bbox = [
        (p0.x - w0).min(p1.x - w1),
        p0.y.min(p1.y),
        (p0.x + w0).max(p1.x + w1),
        p0.y.max(p1.y),
    ];
    if t0 == 0.0 {
        // The foot is in view: the box reaches the near edge of the base disc.
        let to_camera = view.centre() - stem.ground_point;
        if let Some(r) = (to_camera - axis * to_camera.dot(&axis)).try_normalize(1e-12) {
            if let Some(edge) = view.project(&(stem.ground_point + r * radius)) {
                bbox[3] = bbox[3].max(edge.y.min(v_hi));
            }
        }
    }
    Some(Silhouette {
        bbox,
        depth,
        heights: (t0 * stem.height_m, t1 * stem.height_m),
        axis: [p0, p1],
    })
}

/// The widest horizontal span of `target`'s box that no nearer silhouette covering
/// at least half its height hides; `None` when it is hidden entirely.
pub(crate) fn unhidden<'a>(
    target: &Silhouette,
    others: impl Iterator<Item = &'a Silhouette>,
) -> Option<[f64; 4]> {
    let [u0, v0, u1, v1] = target.bbox;
    let mut spans = vec![(u0, u1)];
    for other in others {
        let overlap = other.bbox[3].min(v1) - other.bbox[1].max(v0);
        if !(other.depth < target.depth - 0.01) || overlap < 0.5 * (v1 - v0) {
            continue;
        }
        let (a, b) = (other.bbox[0], other.bbox[2]);
        spans = spans
            .into_iter()
            .flat_map(|(lo, hi)| {
                let left = (lo, hi.min(a));
                let right = (lo.max(b), hi);
                [left, right].into_iter().filter(|(l, h)| h > l)
            })
            .collect();
    }
    spans
        .into_iter()
        .max_by(|x, y| (x.1 - x.0).total_cmp(&(y.1 - y.0)))
        .map(|(lo, hi)| [lo, v0, hi, v1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frontend::camera::mount;

    /// A level camera at the origin looking along +y, with a vertical stem `depth`
    /// metres in front of it, its foot 0.1 m below.
    fn setup(depth: f64) -> (View, Stem, Wind) {
        let world_from_cam = mount(Vector3::zeros(), Vector3::y(), Vector3::z()).unwrap();
        let view = View::new(world_from_cam, Intrinsics::d435_640x480(), 0.0);
        let stem = Stem {
            ground_point: Vector3::new(0.0, depth, -0.1),
            axis: Vector3::z(),
            diameter_m: 0.02,
            height_m: 1.0,
            sway_rad: 0.0,
            sway_phase: 0.0,
        };
        let wind = Wind {
            direction: Vector3::x(),
            angular_frequency: 1.0,
        };
        (view, stem, wind)
    }

    #[test]
    fn a_stem_straight_ahead_is_a_centred_box_of_its_projected_width() {
        let (view, stem, wind) = setup(0.4);
        let s = silhouette(&view, &stem, &wind, (0.0, 480.0), 1.0).unwrap();
        let k = Intrinsics::d435_640x480();
        assert!((0.5 * (s.bbox[0] + s.bbox[2]) - k.cx).abs() < 1e-9);
        assert!((s.bbox[2] - s.bbox[0] - k.fx * 0.02 / 0.4).abs() < 1e-9);
        // From the image top down to the foot at v = cy + fy·0.1/0.4, and on to the
        // near edge of its base disc, 1 cm closer.
        assert!(s.bbox[1].abs() < 1e-9);
        assert!(s.bbox[3] > k.cy + k.fy * 0.25 && s.bbox[3] <= k.cy + k.fy * 0.1 / 0.39 + 1e-9);
        assert!(s.heights.0 == 0.0 && s.heights.1 > 0.1 && s.heights.1 < 1.0);
    }

    #[test]
    fn a_stem_beyond_range_or_out_of_the_band_is_not_seen() {
        let (view, stem, wind) = setup(1.5);
        assert!(silhouette(&view, &stem, &wind, (0.0, 480.0), 1.0).is_none());
        let (view, stem, wind) = setup(0.4);
        assert!(silhouette(&view, &stem, &wind, (479.0, 480.0), 1.0).is_none());
    }

    #[test]
    fn a_nearer_stem_hides_what_it_covers() {
        let (view, far_stem, wind) = setup(0.5);
        let far = silhouette(&view, &far_stem, &wind, (0.0, 480.0), 1.0).unwrap();
        let (_, mut near_stem, _) = setup(0.3);
        near_stem.ground_point.x = 0.01; // covers the right part of the far box
        let near = silhouette(&view, &near_stem, &wind, (0.0, 480.0), 1.0).unwrap();
        let seen = unhidden(&far, [near].iter()).unwrap();
        assert!(seen[2] - seen[0] < far.bbox[2] - far.bbox[0]);
        assert!(seen[2] <= near.bbox[0] + 1e-9 || seen[0] >= near.bbox[2] - 1e-9);
        near_stem.ground_point.x = 0.0;
        near_stem.diameter_m = 0.05;
        let wide = silhouette(&view, &near_stem, &wind, (0.0, 480.0), 1.0).unwrap();
        assert!(unhidden(&far, [wide].iter()).is_none());
        assert_eq!(
            unhidden(&wide, [far].iter()),
            Some(wide.bbox),
            "a farther stem hides nothing"
        );
    }
}
