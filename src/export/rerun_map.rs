//! The optimized map as a rerun recording (`.rrd`), for `rerun map.rrd`.
//!
//! Entities (world frame: local ENU, z up):
//! - `world/trajectory` the keyframe path, `world/keyframes` its points;
//! - `world/rover` world_from_body per keyframe on the `keyframe` timeline, with
//!   each camera below it (`world/rover/<camera>`: its mounting and pinhole);
//! - `world/ground_planes`, `world/corn_planes` each plane as a patch around its
//!   anchor (a segment long);
//! - `world/stalks` cylinders labelled with their IDs, `world/stalks/covariance`
//!   their 1-σ ellipsoids (when the result has covariances), `world/rejected` the
//!   estimates left out as weed stems;
//! - `residuals/<kind>` every factor's whitened error (σ) on the `keyframe`
//!   timeline, `residuals/cost_by_kind` the cost per kind as a bar chart, and
//!   `residuals/table` the same as text.

use std::path::Path;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rerun::{
    BarChart, Color, Cylinders3D, Ellipsoids3D, LineStrips3D, Mesh3D, Pinhole, Points3D,
    Quaternion, RecordingStreamBuilder, Scalars, TextDocument, Transform3D, ViewCoordinates,
};

use super::files::trajectory;
use super::ExportError;
use crate::graph::io::{GraphFile, GraphSelection};
use crate::graph::{FactorKind, Plane3, RobustKernel, Value, SE3};
use crate::mapping::MapResult;

/// Drawn height of a stalk (m): the map holds ground points, not heights.
const STALK_HEIGHT_M: f32 = 1.0;
const STALK_RADIUS_M: f32 = 0.01;
/// Plane patches: along the row (a segment) and across it / up it (m).
const PATCH_LENGTH_M: f64 = 5.0;
const GROUND_WIDTH_M: f64 = 1.6;
const CORN_HEIGHT_M: f64 = 1.2;

fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quaternion(r: &Matrix3<f64>) -> Quaternion {
    let q = UnitQuaternion::from_matrix(r);
    Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

fn rerun_error(e: impl std::fmt::Display) -> ExportError {
    ExportError::Rerun(e.to_string())
}

/// The keyframe heading (body x axis) nearest to `p`.
fn heading_near(poses: &[(u64, SE3)], p: &Vector3<f64>) -> Vector3<f64> {
    poses
        .iter()
        .min_by(|a, b| {
            (a.1.translation - p)
                .norm_squared()
                .total_cmp(&(b.1.translation - p).norm_squared())
        })
        .map_or(Vector3::x(), |(_, x)| x.rotation.matrix().column(0).into())
}

/// A rectangle in `plane` around the foot of its anchor: `u` along the row and
/// the in-plane axis across it, half sizes `hu`, `hv`. Two triangles.
fn patch(
    plane: &Plane3,
    u: &Vector3<f64>,
    hu: f64,
    hv: f64,
    vertices: &mut Vec<[f32; 3]>,
    triangles: &mut Vec<[u32; 3]>,
) {
    let n = plane.normal().vector();
    let centre = plane.anchor() - n * plane.distance(plane.anchor());
    let u = (u - n * n.dot(u)).normalize();
    let v = n.cross(&u);
    let base = vertices.len() as u32;
    for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        vertices.push(f32x3(&(centre + u * (a * hu) + v * (b * hv))));
    }
    triangles.push([base, base + 1, base + 2]);
    triangles.push([base, base + 2, base + 3]);
}

/// Writes the map of `result` to `path` (through a temporary file and a rename,
/// so a failure leaves no half-written map where one was).
pub fn write_rrd(
    result: &MapResult,
    graph: Option<&GraphFile>,
    path: &Path,
) -> Result<(), ExportError> {
    crate::graph::io::replace_atomically(path, |tmp| log_map(result, graph, tmp))
}

fn log_map(result: &MapResult, graph: Option<&GraphFile>, path: &Path) -> Result<(), ExportError> {
    let rec = RecordingStreamBuilder::new("rowslam")
        .save(path)
        .map_err(rerun_error)?;
    rec.log_static("world", &ViewCoordinates::RIGHT_HAND_Z_UP())
        .map_err(rerun_error)?;

    let poses = trajectory(result);
    let positions: Vec<[f32; 3]> = poses.iter().map(|(_, x)| f32x3(&x.translation)).collect();
    rec.log_static(
        "world/trajectory",
        &LineStrips3D::new([positions.clone()]).with_colors([Color::from_rgb(230, 160, 20)]),
    )
    .map_err(rerun_error)?;
    rec.log_static(
        "world/keyframes",
        &Points3D::new(positions)
            .with_radii([0.01])
            .with_colors([Color::from_rgb(230, 160, 20)]),
    )
    .map_err(rerun_error)?;

    // The rover and its cameras, keyframe by keyframe.
    if let Some(g) = graph {
        let refined = result.extrinsic_values();
        for (c, cam) in g.cameras.iter().enumerate() {
            let mount = match refined.value(crate::graph::Key::new('e', c as u64)) {
                Some(Value::SE3(e)) => Some(*e),
                _ => cam.body_from_camera(),
            };
            let Some(mount) = mount else { continue };
            let entity = format!("world/rover/{}", cam.name);
            rec.log_static(
                entity.as_str(),
                &Transform3D::from_translation_rotation(
                    f32x3(&mount.translation),
                    quaternion(mount.rotation.matrix()),
                ),
            )
            .map_err(rerun_error)?;
            let k = &cam.intrinsics;
            rec.log_static(
                entity.as_str(),
                &Pinhole::from_focal_length_and_resolution(
                    [k.fx as f32, k.fy as f32],
                    [k.width as f32, k.height as f32],
                )
                .with_principal_point([k.cx as f32, k.cy as f32])
                .with_image_plane_distance(0.2),
            )
            .map_err(rerun_error)?;
        }
    }
    for (i, x) in &poses {
        rec.set_time_sequence("keyframe", *i as i64);
        rec.log(
            "world/rover",
            &Transform3D::from_translation_rotation(
                f32x3(&x.translation),
                quaternion(x.rotation.matrix()),
            ),
        )
        .map_err(rerun_error)?;
    }
    rec.reset_time();

    // Planes as patches.
    let planes = result.plane_values();
    for (letter, entity, color) in [
        (
            'g',
            "world/ground_planes",
            Color::from_unmultiplied_rgba(140, 100, 60, 120),
        ),
        (
            'p',
            "world/corn_planes",
            Color::from_unmultiplied_rgba(60, 170, 60, 110),
        ),
    ] {
        let (mut vertices, mut triangles) = (Vec::new(), Vec::new());
        for (k, v) in planes.iter() {
            let Value::Plane3(plane) = v else { continue };
            if k.letter() != letter {
                continue;
            }
            let heading = heading_near(&poses, plane.anchor());
            let half_across = if letter == 'g' {
                GROUND_WIDTH_M
            } else {
                CORN_HEIGHT_M
            } / 2.0;
            patch(
                plane,
                &heading,
                PATCH_LENGTH_M / 2.0,
                half_across,
                &mut vertices,
                &mut triangles,
            );
        }
        if !triangles.is_empty() {
            let colors = vec![color; vertices.len()];
            rec.log_static(
                entity,
                &Mesh3D::new(vertices)
                    .with_triangle_indices(triangles)
                    .with_vertex_colors(colors),
            )
            .map_err(rerun_error)?;
        }
    }

    // Stalks as labelled cylinders standing on their ground points.
    let stalks = &result.stalks;
    if !stalks.is_empty() {
        let centres: Vec<[f32; 3]> = stalks
            .iter()
            .map(|s| {
                let g = Vector3::from(s.ground_point);
                f32x3(&(g + Vector3::z() * (STALK_HEIGHT_M as f64 / 2.0)))
            })
            .collect();
        rec.log_static(
            "world/stalks",
            &Cylinders3D::from_lengths_and_radii(
                vec![STALK_HEIGHT_M; stalks.len()],
                vec![STALK_RADIUS_M; stalks.len()],
            )
            .with_centers(centres)
            .with_labels(stalks.iter().map(|s| s.key.clone()))
            .with_colors([Color::from_rgb(240, 220, 80)]),
        )
        .map_err(rerun_error)?;
        let with_cov: Vec<_> = stalks
            .iter()
            .filter_map(|s| s.covariance.map(|c| (s, c)))
            .collect();
        if !with_cov.is_empty() {
            let mut centres = Vec::new();
            let mut half_sizes = Vec::new();
            let mut rotations = Vec::new();
            for (s, c) in &with_cov {
                let m = Matrix3::from_fn(|r, q| c[r][q]);
                let eig = m.symmetric_eigen();
                let mut axes = eig.eigenvectors;
                if axes.determinant() < 0.0 {
                    axes.column_mut(2).neg_mut();
                }
                centres.push(f32x3(&Vector3::from(s.ground_point)));
                half_sizes.push(eig.eigenvalues.map(|v| v.max(0.0).sqrt() as f32).into());
                rotations.push(quaternion(&axes));
            }
            let half_sizes: Vec<[f32; 3]> = half_sizes;
            rec.log_static(
                "world/stalks/covariance",
                &Ellipsoids3D::from_centers_and_half_sizes(centres, half_sizes)
                    .with_quaternions(rotations)
                    .with_labels(with_cov.iter().map(|(s, _)| format!("{} 1σ", s.key)))
                    .with_colors([Color::from_unmultiplied_rgba(80, 160, 255, 160)]),
            )
            .map_err(rerun_error)?;
        }
    }
    if !result.rejected.is_empty() {
        rec.log_static(
            "world/rejected",
            &Points3D::new(
                result
                    .rejected
                    .iter()
                    .map(|s| f32x3(&Vector3::from(s.ground_point))),
            )
            .with_radii([0.015])
            .with_labels(result.rejected.iter().map(|s| s.key.clone()))
            .with_colors([Color::from_rgb(220, 40, 40)]),
        )
        .map_err(rerun_error)?;
    }

    if let Some(g) = graph {
        log_residuals(&rec, result, g)?;
    }
    // Residuals per factor kind.
    if !result.cost_by_kind.is_empty() {
        let costs: Vec<f64> = result.cost_by_kind.values().copied().collect();
        rec.log_static("residuals/cost_by_kind", &BarChart::new(costs))
            .map_err(rerun_error)?;
        let mut table = String::from("| factor kind | cost ½Σρ |\n|---|---:|\n");
        for (kind, cost) in &result.cost_by_kind {
            table += &format!("| {kind} | {cost:.6e} |\n");
        }
        rec.log_static("residuals/table", &TextDocument::from_markdown(table))
            .map_err(rerun_error)?;
    }
    rec.flush_blocking().map_err(rerun_error)?;
    drop(rec);
    Ok(())
}

/// Every factor's whitened error ‖R·r‖ (in standard deviations, before its
/// kernel) at the result, as `residuals/<kind>` on the `keyframe` timeline at the
/// factor's first keyframe: where along the row each kind disagrees.
fn log_residuals(
    rec: &rerun::RecordingStream,
    result: &MapResult,
    file: &GraphFile,
) -> Result<(), ExportError> {
    let selection = result_selection(result);
    let graph = file
        .to_graph(&selection)
        .map_err(|e| ExportError::Missing(format!("the result's graph: {e}")))?;
    let mut values = result.pose_values();
    for source in [result.plane_values(), result.extrinsic_values()] {
        for (k, v) in source.iter() {
            values.insert_value(k, *v);
        }
    }
    for s in result.stalks.iter().chain(&result.rejected) {
        if let Some(k) = crate::graph::Key::parse(&s.key) {
            values.insert_value(k, Value::Point3(Vector3::from(s.ground_point)));
        }
    }
    for (k, v) in &result.scalars {
        if let Some(k) = crate::graph::Key::parse(k) {
            values.insert_value(k, Value::Scalar(*v));
        }
    }
    let mut rows: Vec<(u64, &'static str, f64)> = Vec::new();
    for entry in graph.entries() {
        // Factors on variables the result does not hold (a stalk left out) are skipped.
        let Ok(error) = entry.whitened_error(&values) else {
            continue;
        };
        let frame = entry
            .factor
            .keys()
            .iter()
            .find(|k| k.letter() == 'x')
            .map_or(0, |k| k.index());
        rows.push((frame, entry.kind.name(), error));
    }
    rows.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(b.1)));
    for (frame, kind, error) in rows {
        rec.set_time_sequence("keyframe", frame as i64);
        rec.log(format!("residuals/{kind}"), &Scalars::single(error))
            .map_err(rerun_error)?;
    }
    rec.reset_time();
    Ok(())
}

/// The factor selection a result was solved with.
fn result_selection(result: &MapResult) -> GraphSelection {
    let disabled = result
        .disabled
        .iter()
        .filter_map(|n| FactorKind::from_name(n))
        .collect();
    let kernels = result
        .kernels
        .iter()
        .filter_map(|spec| {
            let (kind, k) = spec.split_once('=')?;
            let kind = FactorKind::from_name(kind)?;
            match k {
                "none" => Some((kind, None)),
                k => RobustKernel::parse(k).ok().map(|k| (kind, Some(k))),
            }
        })
        .collect();
    GraphSelection { disabled, kernels }
}
