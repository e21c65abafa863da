//! The front camera's ground-plane and corn-line observations at every keyframe.
//!
//! Ground plane: the tangent plane of the ground `planes.lookahead_m` (m) ahead of
//! the body origin, as (n_c, d_c) = (Rᵀn, d + n·t) in the front camera frame for
//! world_from_front = (R, t), n up; observed as n_c ⊕ N(0, σ_n²) per tangent axis
//! (great-circle retraction, rad) and d_c + N(0, σ_d²) (m). Corn line: the row
//! centre line's unit tangent at the same x (along the direction of travel), in the
//! front camera frame, ⊕ N(0, σ_l²) per tangent axis. On the consistent preset's
//! single plane and straight rows both are exact up to that noise.

use nalgebra::Vector3;

use super::rig::Rig;
use crate::frontend::observations::{CornLineObservation, GroundPlaneObservation};
use crate::graph::Unit3;
use crate::sim::random::{self, Stream};
use crate::sim::rover::Trajectory;
use crate::sim::scene::Scene;
use crate::sim::{Scenario, SimError};

pub(crate) type PlaneObservations = (Vec<GroundPlaneObservation>, Vec<CornLineObservation>);

pub(crate) fn simulate(
    s: &Scenario,
    scene: &Scene,
    trajectory: &Trajectory,
    rig: &Rig,
    seed: u64,
) -> Result<PlaneObservations, SimError> {
    let p = &s.planes;
    let mut rng = random::stream(seed, Stream::Planes);
    let mut grounds = Vec::new();
    let mut lines = Vec::new();
    for (k, world_from_body) in trajectory.world_from_body.iter().enumerate() {
        let world_from_cam = world_from_body.compose(&rig.body_from_front);
        let cam_rotation = world_from_cam.rotation.matrix().transpose();
        let forward = world_from_body.rotation.act(&Vector3::x());
        let ahead = Vector3::new(forward.x, forward.y, 0.0)
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::x)
            * p.lookahead_m;
        let (x, y) = (
            world_from_body.translation.x + ahead.x,
            world_from_body.translation.y + ahead.y,
        );
        let n = scene.ground.normal(x, y);
        let d = -n.dot(&scene.ground.point(x, y));
        let n_cam = cam_rotation * n;
        let d_cam = d + n.dot(&world_from_cam.translation);
        let normal = perturb(&n_cam, p.ground_sigma_normal_rad, &mut rng, k)?;
        grounds.push(GroundPlaneObservation {
            keyframe: k,
            normal,
            d: d_cam + p.ground_sigma_d_m * random::normal(&mut rng),
            sigma_normal: p.ground_sigma_normal_rad,
            sigma_d: p.ground_sigma_d_m,
        });
        let v_cam = cam_rotation * scene.row_direction(x);
        lines.push(CornLineObservation {
            keyframe: k,
            direction: perturb(&v_cam, p.corn_line_sigma_rad, &mut rng, k)?,
            sigma: p.corn_line_sigma_rad,
        });
    }
    Ok((grounds, lines))
}

/// `v` ⊕ N(0, σ²) per tangent axis on the unit sphere.
fn perturb(
    v: &Vector3<f64>,
    sigma: f64,
    rng: &mut rand_chacha::ChaCha8Rng,
    keyframe: usize,
) -> Result<Vector3<f64>, SimError> {
    let unit = Unit3::new(*v)
        .ok_or_else(|| SimError::Geometry(format!("no plane direction at keyframe {keyframe}")))?;
    Ok(*unit.retract(&random::normal2(rng, sigma)).vector())
}
