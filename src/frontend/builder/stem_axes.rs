//! The direction the stems stand in, per keyframe, for the slant of their images.
//!
//! The paper's corn plane contains the ground's normal (n_p = n_g × v_l), that is,
//! the model has stalks stand perpendicular to the ground, not to gravity. On a
//! 3° slope the two differ by 3°, which slants every stem's image alike: a box at
//! one image border then reads wider than the model of a gravity-vertical stem
//! says and one at the other narrower, and the cut boxes' centres come out biased
//! to one side. So the stems' direction is the ground's normal, averaged over each
//! plane segment (in the world frame, along the odometry chain) to smooth the
//! per-frame fit's noise; the world's up (accelerometer, else the chain's) where a
//! segment has no ground plane.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::BuildError;
use crate::frontend::initializer;
use crate::frontend::observations::Measurements;
use crate::graph::io::GraphFile;
use crate::graph::key::X;
use crate::graph::SE3;

/// The stems' direction in the body frame at each keyframe (unit).
pub(super) fn stem_up_in_body(
    file: &GraphFile,
    m: &Measurements,
    chain: &[SE3],
    segment: &[u64],
) -> Result<Vec<Vector3<f64>>, BuildError> {
    let poses = (0..chain.len())
        .map(|i| (X(i as u64).key(), chain[i]))
        .collect();
    let ground = initializer::plane_observations(file, &poses)?.ground;
    let mut sums: BTreeMap<u64, Vector3<f64>> = BTreeMap::new();
    for (key, plane) in &ground {
        if let Some(k) = segment.get(key.index() as usize) {
            *sums.entry(*k).or_insert_with(Vector3::zeros) += plane.normal().vector();
        }
    }
    let up = world_up_in_body(m, chain);
    Ok(chain
        .iter()
        .enumerate()
        .map(|(i, pose)| {
            segment
                .get(i)
                .and_then(|k| sums.get(k))
                .and_then(|n| n.try_normalize(1e-12))
                .map_or(up[i], |n| pose.rotation.inverse().act(&n))
        })
        .collect())
}

/// The world's up in the body frame at each keyframe: the accelerometer's, where
/// the keyframe has a gravity observation, else the odometry chain's.
fn world_up_in_body(m: &Measurements, chain: &[SE3]) -> Vec<Vector3<f64>> {
    let mut up: Vec<Vector3<f64>> = chain
        .iter()
        .map(|x| x.rotation.inverse().act(&Vector3::z()))
        .collect();
    for g in &m.gravity {
        if let (Some(slot), Some(u)) = (up.get_mut(g.keyframe), g.up.try_normalize(1e-12)) {
            *slot = u;
        }
    }
    up
}
