//! Stage 1: every measurement and option is checked before anything is built, so
//! a bad record is refused with its index instead of surfacing as a bad factor.

use std::collections::BTreeSet;

use nalgebra::Vector3;

use super::{BuildError, BuilderOptions};
use crate::frontend::observations::Measurements;
use crate::graph::Unit3;

pub(super) fn check(m: &Measurements, options: &BuilderOptions) -> Result<(), BuildError> {
    check_rig_and_motion(m)?;
    check_records(m)?;
    check_options(options)
}

/// The cameras, the first-pose prior and the odometry records.
fn check_rig_and_motion(m: &Measurements) -> Result<(), BuildError> {
    let n = m.keyframe_stamps.len();
    if n == 0 {
        return Err(BuildError::NoKeyframes);
    }
    for camera in std::iter::once(&m.front).chain(&m.sides) {
        if camera.body_from_camera().is_none() || !camera.intrinsics.is_valid() {
            return Err(BuildError::BadCamera(camera.name.clone()));
        }
    }
    m.first_pose
        .world_from_body
        .to_se3()
        .ok_or(BuildError::BadPrior)?;
    for (index, o) in m.odometry.iter().enumerate() {
        if o.from >= n
            || o.to >= n
            || o.relative.to_se3().is_none()
            || !o.sigmas.iter().all(|s| s.is_finite() && *s > 0.0)
        {
            return Err(BuildError::BadOdometry {
                index,
                from: o.from,
                to: o.to,
                keyframes: n,
            });
        }
    }
    Ok(())
}

/// One check of a record's field: `Err` says why it is refused.
type Check = Result<(), String>;

fn finite(values: &[f64], what: &str) -> Check {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(format!("{what} is not finite"))
    }
}

fn sigma(v: f64) -> Check {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("1-σ {v} is not a positive number"))
    }
}

fn unit(v: &Vector3<f64>) -> Check {
    if Unit3::new(*v).is_some() {
        Ok(())
    } else {
        Err("the vector is zero or not finite".to_string())
    }
}

/// Detections, matches, plane observations, gravity and GNSS: each names a
/// keyframe and camera that exist and carries finite numbers and positive σ.
fn check_records(m: &Measurements) -> Result<(), BuildError> {
    let n = m.keyframe_stamps.len();
    let sides = m.sides.len();
    let bad = |what, index, why: String| Err(BuildError::BadRecord { what, index, why });
    let keyframe = |k: usize| {
        if k < n {
            Ok(())
        } else {
            Err(format!("keyframe {k} does not exist (0..{n})"))
        }
    };
    let camera = |c: usize| {
        if c < sides {
            Ok(())
        } else {
            Err(format!(
                "side camera {c} does not exist ({sides} side cameras)"
            ))
        }
    };
    let mut ids = BTreeSet::new();
    for (i, d) in m.detections.iter().enumerate() {
        let in_order = if ids.insert(d.id) {
            Ok(())
        } else {
            Err(format!("id {} is used twice", d.id))
        };
        if let Err(why) = keyframe(d.keyframe)
            .and(camera(d.camera))
            .and(sigma(d.sigma_px))
            .and(finite(&d.bbox, "the box"))
            .and(in_order)
        {
            return bad("detection", i, why);
        }
    }
    for (i, f) in m.matches.iter().enumerate() {
        if let Err(why) = keyframe(f.frame_a)
            .and(keyframe(f.frame_b))
            .and(camera(f.camera))
        {
            return bad("match set", i, why);
        }
    }
    for (i, o) in m.ground_planes.iter().enumerate() {
        if let Err(why) = keyframe(o.keyframe)
            .and(unit(&o.normal))
            .and(finite(&[o.d], "d"))
            .and(sigma(o.sigma_normal))
            .and(sigma(o.sigma_d))
        {
            return bad("ground-plane observation", i, why);
        }
    }
    for (i, o) in m.corn_lines.iter().enumerate() {
        if let Err(why) = keyframe(o.keyframe)
            .and(unit(&o.direction))
            .and(sigma(o.sigma))
        {
            return bad("corn-line observation", i, why);
        }
    }
    for (i, o) in m.gravity.iter().enumerate() {
        if let Err(why) = keyframe(o.keyframe).and(unit(&o.up)).and(sigma(o.sigma)) {
            return bad("gravity observation", i, why);
        }
    }
    for (i, o) in m.gnss.iter().enumerate() {
        if let Err(why) = keyframe(o.keyframe)
            .and(finite(o.position.as_slice(), "the position"))
            .and(sigma(o.sigma))
        {
            return bad("GNSS fix", i, why);
        }
    }
    if !m
        .first_pose
        .sigmas
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
    {
        return Err(BuildError::BadPrior);
    }
    Ok(())
}

fn check_options(options: &BuilderOptions) -> Result<(), BuildError> {
    if !(options.segment_m > 0.0) {
        return Err(BuildError::BadOptions(format!(
            "segment length {} m must be > 0 (inf for one segment)",
            options.segment_m
        )));
    }
    if let Some(sigma) = options.odometry_scale_sigma {
        if !(sigma > 0.0 && sigma.is_finite()) {
            return Err(BuildError::BadOptions(format!(
                "the odometry scale prior's 1-σ {sigma} must be finite and > 0"
            )));
        }
    }
    Ok(())
}
