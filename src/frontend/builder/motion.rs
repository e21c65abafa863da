//! Stages 2 and 4: the factors on the trajectory alone. The first-pose prior,
//! the odometry with its optional scale variable `k0`, and the plane segment of
//! each keyframe along the chain; then the absolute fixes, GNSS and gravity.

use super::{BuildError, BuilderOptions, ODOMETRY_SCALE};
use crate::frontend::initializer::{self, InitError};
use crate::frontend::observations::Measurements;
use crate::frontend::row_bend;
use crate::graph::io::{GraphFile, Measurement};
use crate::graph::key::X;
use crate::graph::{FactorKind, Value, SE3};

/// Most plane segments a run may have (keeps every plane key far inside its range).
const MAX_SEGMENTS: f64 = 1e6;

fn x(i: usize) -> crate::graph::Key {
    X(i as u64).key()
}

/// The prior and odometry records; returns the odometry chain's poses and each
/// keyframe's segment.
pub(super) fn add_odometry(
    file: &mut GraphFile,
    m: &Measurements,
    options: &BuilderOptions,
) -> Result<(Vec<SE3>, Vec<u64>), BuildError> {
    file.add(
        FactorKind::PosePrior,
        &[x(0)],
        Measurement::PosePrior {
            pose: m.first_pose.world_from_body,
        },
        m.first_pose.sigmas.to_vec(),
        None,
    );
    let scale = ODOMETRY_SCALE.key();
    let scale_sigma = options
        .odometry_scale_sigma
        .filter(|_| scale_observable(m, options));
    for o in &m.odometry {
        let keys = match scale_sigma {
            Some(_) => vec![x(o.from), x(o.to), scale],
            None => vec![x(o.from), x(o.to)],
        };
        file.add(
            FactorKind::Odometry,
            &keys,
            Measurement::Between {
                relative: o.relative,
            },
            o.sigmas.to_vec(),
            None,
        );
    }
    if let Some(sigma) = scale_sigma {
        file.add(
            FactorKind::OdometryScale,
            &[scale],
            Measurement::ScalarPrior { value: 0.0 },
            vec![sigma],
            None,
        );
        file.insert(scale, &Value::Scalar(0.0));
    }
    // The same chain `--config paper` starts from, read back from the records.
    let chain = initializer::odometry_poses(file)?;
    let poses: Vec<SE3> = (0..m.keyframe_stamps.len())
        .map(|i| chain.get(&x(i)).copied().ok_or(InitError::Unreached(x(i))))
        .collect::<Result<_, _>>()?;
    let segment_m = if options.segments_follow_bend {
        bend_segment_length(m, &poses, options.segment_m)
    } else {
        options.segment_m
    };
    let segment = segments(&poses, segment_m)?;
    Ok((poses, segment))
}

/// The segment length that keeps each flat plane within
/// [`row_bend::SAGITTA_TOLERANCE_M`] of a bending row, at most `longest`.
fn bend_segment_length(m: &Measurements, poses: &[SE3], longest: f64) -> f64 {
    if !longest.is_finite() {
        return longest;
    }
    let front = m.front.body_from_camera().map(|b| b.rotation);
    let mut row_in_body = vec![None; poses.len()];
    for o in &m.corn_lines {
        if let (Some(slot), Some(r)) = (row_in_body.get_mut(o.keyframe), front) {
            let d = r.act(&o.direction);
            // A PCA's direction comes up to sign: forward, as the model has it.
            *slot = Some(if d.x >= 0.0 { d } else { -d });
        }
    }
    match row_bend::curvature(&row_bend::row_headings(poses, &row_in_body)) {
        Some(k) => row_bend::segment_length(k, longest),
        None => longest,
    }
}

/// GNSS fixes this far apart (m) hold the odometry's scale to well under a
/// percent (2 cm fixes: ≈ 0.6 %).
pub const MIN_GNSS_BASELINE_M: f64 = 5.0;

/// Whether anything but the odometry itself measures distance along the row:
/// GNSS fixes at least [`MIN_GNSS_BASELINE_M`] apart, or both rows seen with
/// their spacing known (`plane_parallel`). Otherwise the scale is not
/// observable: the SfM distances and the boxes' parallax both scale with the
/// odometry, so a scale variable would be moved only by whatever the model gets
/// wrong (on weedy rows it collapsed the row to a few percent of its length),
/// and the odometry's own scale is the best estimate there is.
fn scale_observable(m: &Measurements, options: &BuilderOptions) -> bool {
    let both_rows = m.sides.len() >= 2 && options.row_spacing_m.is_some();
    let gnss_span = m.gnss.first().is_some_and(|first| {
        m.gnss
            .iter()
            .any(|g| (g.position - first.position).norm() >= MIN_GNSS_BASELINE_M)
    });
    both_rows || gnss_span
}

/// Segment of each keyframe: path length along the odometry chain / segment_m.
fn segments(poses: &[SE3], segment_m: f64) -> Result<Vec<u64>, BuildError> {
    let mut length = 0.0;
    let mut out = Vec::with_capacity(poses.len());
    for (i, x) in poses.iter().enumerate() {
        if i > 0 {
            length += (x.translation - poses[i - 1].translation).norm();
        }
        let k = if segment_m.is_finite() {
            (length / segment_m).floor()
        } else {
            0.0
        };
        if !(k < MAX_SEGMENTS) {
            return Err(BuildError::BadOptions(format!(
                "segment length {segment_m} m cuts the {length:.1} m path into more than {MAX_SEGMENTS} segments"
            )));
        }
        out.push(k as u64);
    }
    Ok(out)
}

/// A `gnss` record per fix and, when `options.gravity`, a `gravity` record per
/// accelerometer window.
pub(super) fn add_gnss_and_gravity(
    file: &mut GraphFile,
    m: &Measurements,
    options: &BuilderOptions,
) {
    for g in &m.gnss {
        let meas = Measurement::Gnss {
            lever_arm: [0.0; 3],
            position: g.position.into(),
        };
        file.add(
            FactorKind::Gnss,
            &[x(g.keyframe)],
            meas,
            vec![g.sigma; 3],
            None,
        );
    }
    if options.gravity {
        for o in &m.gravity {
            file.add(
                FactorKind::Gravity,
                &[x(o.keyframe)],
                Measurement::Gravity { up: o.up.into() },
                vec![o.sigma; 2],
                None,
            );
        }
    }
}
