//! Stage 5: tracks become stalks. Each track of ≥ `min_track_length` boxes is a
//! stalk S(j), numbered in order of first appearance, with one detection record
//! per box on (pose, stalk, the ground plane of the track's middle segment).

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::{BuildReport, BuilderOptions};
use crate::frontend::cut_boxes::{uncut_centres, CutBoxes};
use crate::frontend::observations::{Detection, Measurements};
use crate::frontend::stem_surface::axis_slant;
use crate::graph::camera::box_centre;
use crate::graph::io::{GraphFile, Measurement};
use crate::graph::key::{G, S, X};
use crate::graph::{FactorKind, Key};

/// Adds the detections; returns each stalk's segment and side camera.
pub(super) fn add_detections(
    file: &mut GraphFile,
    m: &Measurements,
    options: &BuilderOptions,
    segment: &[u64],
    stem_up: &[Vector3<f64>],
    report: &mut BuildReport,
) -> BTreeMap<Key, (u64, usize)> {
    let mut tracks: BTreeMap<(usize, u64), Vec<usize>> = BTreeMap::new();
    for (i, d) in m.detections.iter().enumerate() {
        tracks.entry((d.camera, d.track)).or_default().push(i);
    }
    let mut ordered: Vec<(&(usize, u64), &Vec<usize>)> = tracks.iter().collect();
    ordered.sort_by_key(|(_, dets)| dets[0]);
    let mut stalk_segment = BTreeMap::new();
    for (&(camera, track), dets) in ordered {
        if dets.len() < options.min_track_length {
            report.short_tracks_dropped += 1;
            continue;
        }
        let s = S(report.stalks as u64).key();
        report.stalks += 1;
        let mut frames: Vec<usize> = dets.iter().map(|i| m.detections[*i].keyframe).collect();
        frames.sort_unstable();
        let k = segment[frames[frames.len() / 2]];
        stalk_segment.insert(s, (k, camera));
        let centres = match options.cut_boxes {
            CutBoxes::UncutEdge => {
                let boxes: Vec<[f64; 4]> = dets.iter().map(|&i| m.detections[i].bbox).collect();
                let slants: Vec<f64> = dets
                    .iter()
                    .map(|&i| box_slant(m, stem_up, &m.detections[i]))
                    .collect();
                uncut_centres(&boxes, &slants, f64::from(m.sides[camera].intrinsics.width))
            }
            CutBoxes::Centre => vec![None; dets.len()],
        };
        for (&i, centre_u) in dets.iter().zip(centres) {
            let d = &m.detections[i];
            let meas = Measurement::StalkDetection {
                camera: 1 + camera,
                frame: d.keyframe,
                detection: d.id,
                track,
                bbox: d.bbox,
                centre_u,
            };
            file.add(
                FactorKind::StalkDetection,
                &[X(d.keyframe as u64).key(), s, G(k).key()],
                meas,
                vec![d.sigma_px],
                options.detection_kernel,
            );
            report.detections += 1;
        }
    }
    stalk_segment
}

/// du/dv of a stem's image (standing along `up`, body frame) at the centre of
/// detection `d`'s box.
fn box_slant(m: &Measurements, up: &[Vector3<f64>], d: &Detection) -> f64 {
    let side = &m.sides[d.camera];
    let (Some(mount), Some(up_body)) = (side.body_from_camera(), up.get(d.keyframe)) else {
        return 0.0;
    };
    let up_camera = mount.rotation.inverse().act(up_body);
    axis_slant(&side.intrinsics, &up_camera, &box_centre(&d.bbox))
}
