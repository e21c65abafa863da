//! Pixel matches inside boxes between side frames: the SfM input.
//!
//! For each side camera and each frame pair (i, i + g), g in `features.frame_gaps`,
//! every stem that a box covers in both frames gives up to `matches_per_box`
//! matches: points on the half of its cylinder facing camera i, at heights it shows
//! in frame i, carried with the stem (swaying in wind) to time i + g, seen from
//! camera i + g too, projected into both frames + N(0, pixel_sigma_px²) per axis
//! (px), kept when inside both boxes. A `leaf_fraction` of the points are instead on
//! a leaf just in front of the stem that moved by N(0, leaf_motion_m²) per axis
//! between the frames; an `outlier_fraction` of the pairs are replaced by a random
//! point in a random box of each frame.

use std::collections::BTreeMap;

use nalgebra::{Vector2, Vector3};
use rand_chacha::ChaCha8Rng;

use super::boxes::View;
use super::detector::{DetectorOutput, Object};
use super::rig::Rig;
use crate::frontend::observations::FrameMatches;
use crate::sim::random::{self, Stream};
use crate::sim::rover::Trajectory;
use crate::sim::scene::{Scene, Stem};
use crate::sim::Scenario;

/// How far round the cylinder from the line of sight a point may be (rad).
const MAX_ANGLE: f64 = 1.2;

pub(crate) fn simulate(
    s: &Scenario,
    scene: &Scene,
    trajectory: &Trajectory,
    rig: &Rig,
    detections: &DetectorOutput,
    seed: u64,
) -> Vec<FrameMatches> {
    let f = &s.features;
    let mut rng = random::stream(seed, Stream::Features);
    // (camera, keyframe) → detection ids, in id order.
    let mut by_frame: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for d in &detections.detections {
        by_frame
            .entry((d.camera, d.keyframe))
            .or_default()
            .push(d.id);
    }
    let n = trajectory.world_from_body.len();
    let view = |camera: usize, k: usize| -> Option<View> {
        let body_from_cam = rig.body_from_sides.get(camera)?;
        let cam = rig.sides.get(camera)?;
        Some(View::new(
            trajectory.world_from_body.get(k)?.compose(body_from_cam),
            cam.intrinsics,
            *trajectory.stamps.get(k)?,
        ))
    };
    let mut out = Vec::new();
    for camera in 0..rig.sides.len() {
        for a in 0..n {
            let Some(ids_a) = by_frame.get(&(camera, a)) else {
                continue;
            };
            for &gap in &f.frame_gaps {
                let b = a + gap as usize;
                let Some(ids_b) = by_frame.get(&(camera, b)) else {
                    continue;
                };
                let (Some(view_a), Some(view_b)) = (view(camera, a), view(camera, b)) else {
                    continue;
                };
                let pair = Pair {
                    scene,
                    detections,
                    view_a: &view_a,
                    view_b: &view_b,
                };
                let mut pairs = Vec::new();
                for &i in ids_a {
                    let covers = detections.covers[i];
                    let first_in_a = ids_a.iter().find(|&&x| detections.covers[x] == covers);
                    let in_b = ids_b.iter().find(|&&x| detections.covers[x] == covers);
                    if let (Some(&first), Some(&j)) = (first_in_a, in_b) {
                        if first == i {
                            pair.stem_matches(s, covers, i, j, &mut rng, &mut pairs);
                        }
                    }
                }
                for p in pairs.iter_mut() {
                    if random::chance(&mut rng, f.outlier_fraction) {
                        *p = random_pair(detections, ids_a, ids_b, &mut rng);
                    }
                }
                if !pairs.is_empty() {
                    out.push(FrameMatches {
                        camera,
                        frame_a: a,
                        frame_b: b,
                        pairs,
                    });
                }
            }
        }
    }
    out
}

/// Two frames of one camera.
struct Pair<'a> {
    scene: &'a Scene,
    detections: &'a DetectorOutput,
    view_a: &'a View,
    view_b: &'a View,
}

impl Pair<'_> {
    /// Matches on stem `object`, inside detection boxes `i` (frame a), `j` (frame b).
    fn stem_matches(
        &self,
        s: &Scenario,
        object: Object,
        i: usize,
        j: usize,
        rng: &mut ChaCha8Rng,
        out: &mut Vec<[f64; 4]>,
    ) {
        let f = &s.features;
        let Some(stem) = object.stem(self.scene) else {
            return;
        };
        let (Some(det_a), Some(det_b)) = (
            self.detections.detections.get(i),
            self.detections.detections.get(j),
        ) else {
            return;
        };
        let heights = self.detections.heights[i];
        let wanted = f.matches_per_box as usize;
        let mut found = 0;
        for _ in 0..4 * wanted {
            if found == wanted {
                break;
            }
            let leaf = random::chance(rng, f.leaf_fraction);
            let Some((p_a, p_b)) = self.surface_points(stem, heights, leaf, s, rng) else {
                continue;
            };
            let (Some(px_a), Some(px_b)) = (self.view_a.project(&p_a), self.view_b.project(&p_b))
            else {
                continue;
            };
            let px_a = px_a + random::normal2(rng, f.pixel_sigma_px);
            let px_b = px_b + random::normal2(rng, f.pixel_sigma_px);
            if inside(&det_a.bbox, &px_a) && inside(&det_b.bbox, &px_b) {
                out.push([px_a.x, px_a.y, px_b.x, px_b.y]);
                found += 1;
            }
        }
    }

    /// A point on the stem facing camera a, and where it is at frame b (world, m).
    fn surface_points(
        &self,
        stem: &Stem,
        (h_lo, h_hi): (f64, f64),
        leaf: bool,
        s: &Scenario,
        rng: &mut ChaCha8Rng,
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let wind = &self.scene.wind;
        let h = random::uniform(rng, h_lo, h_hi);
        let angle = random::uniform(rng, -MAX_ANGLE, MAX_ANGLE);
        let axis_a = stem.axis_at(wind, self.view_a.time);
        let axis_b = stem.axis_at(wind, self.view_b.time);
        let on_axis_a = stem.ground_point + axis_a * h;
        let to_camera = self.view_a.centre() - on_axis_a;
        let toward = (to_camera - axis_a * to_camera.dot(&axis_a)).try_normalize(1e-12)?;
        let radial_a = toward * angle.cos() + axis_a.cross(&toward) * angle.sin();
        let radial_b = (radial_a - axis_b * radial_a.dot(&axis_b)).try_normalize(1e-12)?;
        let radius = 0.5 * stem.diameter_m;
        let p_a = on_axis_a + radial_a * radius;
        let p_b = stem.ground_point + axis_b * h + radial_b * radius;
        if leaf {
            let lift = toward * random::uniform(rng, 0.005, 0.03);
            let moved = random::normal3(rng, s.features.leaf_motion_m);
            return Some((p_a + lift, p_b + lift + moved));
        }
        let facing_b = radial_b.dot(&(self.view_b.centre() - p_b)) > 0.0;
        facing_b.then_some((p_a, p_b))
    }
}

fn inside(b: &[f64; 4], p: &Vector2<f64>) -> bool {
    p.x >= b[0] && p.x <= b[2] && p.y >= b[1] && p.y <= b[3]
}

/// A random point in a random box of each frame.
fn random_pair(
    detections: &DetectorOutput,
    ids_a: &[usize],
    ids_b: &[usize],
    rng: &mut ChaCha8Rng,
) -> [f64; 4] {
    let mut point = |ids: &[usize]| -> Vector2<f64> {
        let id = ids.get(random::index(rng, ids.len())).copied().unwrap_or(0);
        match detections.detections.get(id) {
            Some(d) => Vector2::new(
                random::uniform(rng, d.bbox[0], d.bbox[2]),
                random::uniform(rng, d.bbox[1], d.bbox[3]),
            ),
            None => Vector2::zeros(),
        }
    };
    let a = point(ids_a);
    let b = point(ids_b);
    [a.x, a.y, b.x, b.y]
}
