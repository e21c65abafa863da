//! The text exports: stalks as CSV (local ENU) and GeoJSON (WGS84, RFC 7946), the
//! keyframe trajectory in the TUM format that evo reads.

use std::fmt::Write as _;

use nalgebra::Vector3;
use serde_json::json;

use super::ExportError;
use crate::geo::GeoOrigin;
use crate::graph::{Key, Value};
use crate::mapping::{MapResult, StalkEstimate};

fn sigma_cells(s: &StalkEstimate) -> String {
    s.sigma()
        .map_or(",,".into(), |[a, b, c]| format!("{a:.6},{b:.6},{c:.6}"))
}

/// One row per mapped stalk: ID, ENU position (m), 1-σ per axis (m; empty
/// without covariances), track length (detections) and side camera.
pub fn stalks_csv(result: &MapResult) -> String {
    let mut out = String::from(
        "id,east_m,north_m,up_m,sigma_east_m,sigma_north_m,sigma_up_m,track_length,camera\n",
    );
    for s in &result.stalks {
        let [e, n, u] = s.ground_point;
        let _ = writeln!(
            out,
            "{},{e:.6},{n:.6},{u:.6},{},{},{}",
            s.key,
            sigma_cells(s),
            s.detections.len(),
            s.camera
        );
    }
    out
}

/// [longitude, latitude, height] of a local ENU point, RFC 7946's order.
fn position(origin: &GeoOrigin, enu: &Vector3<f64>) -> [f64; 3] {
    let (lat, lon, h) = origin.to_geodetic(enu);
    [lon, lat, h]
}

/// A FeatureCollection: one Point per stalk (its ENU position and 1-σ kept as
/// properties) and the keyframe trajectory as a LineString.
pub fn stalks_geojson(result: &MapResult, origin: &GeoOrigin) -> String {
    let mut features = Vec::new();
    for s in &result.stalks {
        let enu = Vector3::from(s.ground_point);
        let mut properties = json!({
            "id": s.key,
            "kind": "stalk",
            "camera": s.camera,
            "track_length": s.detections.len(),
            "east_m": enu.x,
            "north_m": enu.y,
            "up_m": enu.z,
        });
        if let Some([a, b, c]) = s.sigma() {
            properties["sigma_east_m"] = a.into();
            properties["sigma_north_m"] = b.into();
            properties["sigma_up_m"] = c.into();
        }
        features.push(json!({
            "type": "Feature",
            "geometry": { "type": "Point", "coordinates": position(origin, &enu) },
            "properties": properties,
        }));
    }
    let track: Vec<[f64; 3]> = trajectory(result)
        .iter()
        .map(|(_, x)| position(origin, &x.translation))
        .collect();
    if track.len() >= 2 {
        features.push(json!({
            "type": "Feature",
            "geometry": { "type": "LineString", "coordinates": track },
            "properties": { "kind": "trajectory", "keyframes": track.len() },
        }));
    }
    json!({
        "type": "FeatureCollection",
        "features": features,
        "properties": {
            "origin": origin,
            "config": result.config.name(),
        },
    })
    .to_string()
}

/// The keyframe poses (world_from_body) in keyframe order.
pub fn trajectory(result: &MapResult) -> Vec<(u64, crate::graph::SE3)> {
    result
        .pose_values()
        .iter()
        .filter_map(|(k, v)| match (k.letter(), v) {
            ('x', Value::SE3(x)) => Some((k.index(), *x)),
            _ => None,
        })
        .collect()
}

/// `timestamp tx ty tz qx qy qz qw` per keyframe, world_from_body, stamps in
/// seconds from the graph file.
pub fn trajectory_tum(result: &MapResult, stamps: &[f64]) -> Result<String, ExportError> {
    let mut out = String::from("# timestamp tx ty tz qx qy qz qw (world_from_body)\n");
    for (i, x) in trajectory(result) {
        let stamp = stamps.get(i as usize).ok_or_else(|| {
            ExportError::Missing(format!(
                "keyframe {} has no time stamp in the graph file ({} stamps)",
                Key::new('x', i),
                stamps.len()
            ))
        })?;
        let t = x.translation;
        let [w, qx, qy, qz] = x.rotation.to_quaternion();
        let _ = writeln!(
            out,
            "{stamp:.9} {:.9} {:.9} {:.9} {qx:.12} {qy:.12} {qz:.12} {w:.12}",
            t.x, t.y, t.z
        );
    }
    Ok(out)
}
