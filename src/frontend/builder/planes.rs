//! Stage 3: the front camera's ground-plane and corn-line observations, one
//! record each on the keyframe's pose and its segment's plane (a corn line
//! constrains every side's corn plane).

use super::corn_key;
use crate::frontend::observations::Measurements;
use crate::graph::io::{GraphFile, Measurement};
use crate::graph::key::{G, X};
use crate::graph::{FactorKind, SO3};

pub(super) fn add_plane_observations(file: &mut GraphFile, m: &Measurements, segment: &[u64]) {
    let sides = m.sides.len();
    let x = |i: usize| X(i as u64).key();
    // A plane fit and a PCA give their vectors up to sign: orient the ground normal
    // up and the row direction forward in the body frame, as the model assumes.
    let front_rotation = m
        .front
        .body_from_camera()
        .map_or(SO3::identity(), |b| b.rotation);
    for o in &m.ground_planes {
        let sig = vec![o.sigma_normal, o.sigma_normal, o.sigma_d];
        let up = front_rotation.act(&o.normal).z >= 0.0;
        let sign = if up { 1.0 } else { -1.0 };
        let meas = Measurement::GroundPlane {
            camera: 0,
            normal: (o.normal * sign).into(),
            d: o.d * sign,
        };
        file.add(
            FactorKind::GroundPlane,
            &[x(o.keyframe), G(segment[o.keyframe]).key()],
            meas,
            sig,
            None,
        );
    }
    for o in &m.corn_lines {
        let forward = front_rotation.act(&o.direction).x >= 0.0;
        let direction = if forward { o.direction } else { -o.direction };
        for c in 0..sides {
            let meas = Measurement::CornLine {
                camera: 0,
                direction: direction.into(),
            };
            file.add(
                FactorKind::CornLine,
                &[x(o.keyframe), corn_key(segment[o.keyframe], c, sides)],
                meas,
                vec![o.sigma],
                None,
            );
        }
    }
}
