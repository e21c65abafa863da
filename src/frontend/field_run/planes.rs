//! The front camera's ground plane and corn line at a keyframe, from its RGB-D
//! frame the paper's way ([`crate::frontend::ground_plane`]), with σ from the
//! fit and a gate that drops a fit the data do not support.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::frontend::ground_plane::GroundFit;
use crate::frontend::observations::{CornLineObservation, GroundPlaneObservation};

/// When a fit is dropped, and the σ floors.
#[derive(Clone, Debug, PartialEq)]
pub struct PlaneGate {
    /// Fewest RANSAC inliers (soil points on the plane).
    pub min_inliers: usize,
    /// Largest angle between the fitted normal and the accelerometer's up (rad).
    pub max_tilt_from_up_rad: f64,
    /// The σ reported are at least these: a single frame's fit also carries the
    /// ground's own undulation and the soil mask's edges, which its scatter
    /// does not show (normal rad, offset m, corn line rad).
    pub min_sigma_normal: f64,
    pub min_sigma_d: f64,
    pub min_sigma_line: f64,
}

impl Default for PlaneGate {
    fn default() -> Self {
        PlaneGate {
            min_inliers: 200,
            max_tilt_from_up_rad: 20f64.to_radians(),
            min_sigma_normal: 0.01,
            min_sigma_d: 0.005,
            min_sigma_line: 0.015,
        }
    }
}

/// Why a fit was dropped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Dropped {
    FewInliers,
    Tilted,
}

/// The observations of one fit (front camera frame), or why it was dropped.
/// `up` is the world's up in the front camera frame, where known.
pub fn observe(
    keyframe: usize,
    fit: &GroundFit,
    up: Option<&Vector3<f64>>,
    gate: &PlaneGate,
) -> Result<(GroundPlaneObservation, CornLineObservation), Dropped> {
    if fit.inliers < gate.min_inliers || fit.voxels.len() < 3 {
        return Err(Dropped::FewInliers);
    }
    if let Some(up) = up {
        let cos = fit.normal.dot(up) / (fit.normal.norm() * up.norm()).max(1e-12);
        if !(cos.clamp(-1.0, 1.0).acos() <= gate.max_tilt_from_up_rad) {
            return Err(Dropped::Tilted);
        }
    }
    let (sigma_normal, sigma_d, sigma_line) = fit_sigmas(&fit.voxels);
    Ok((
        GroundPlaneObservation {
            keyframe,
            normal: fit.normal,
            d: fit.d,
            sigma_normal: sigma_normal.max(gate.min_sigma_normal),
            sigma_d: sigma_d.max(gate.min_sigma_d),
        },
        CornLineObservation {
            keyframe,
            direction: fit.row_direction,
            sigma: sigma_line.max(gate.min_sigma_line),
        },
    ))
}

/// The run's own frame-to-frame scatter of the ground normals and the corn lines
/// (rad, per tangent axis): the angle between consecutive keyframes'
/// observations, the second turned into the first's camera by the odometry
/// (`a_from_b[i]` takes observation i + 1's camera frame to observation i's).
/// Two independent errors of σ per axis differ by a Rayleigh angle whose median
/// is σ·√2·√(2 ln 2), so σ = median / 1.665. `None` with fewer than 10 pairs.
pub fn run_scatter(
    ground: &[GroundPlaneObservation],
    lines: &[CornLineObservation],
    a_from_b: &[Option<nalgebra::Rotation3<f64>>],
) -> Option<(f64, f64)> {
    let angle = |a: &Vector3<f64>, b: &Vector3<f64>| {
        (a.dot(b) / (a.norm() * b.norm()).max(1e-12))
            .clamp(-1.0, 1.0)
            .acos()
    };
    let (mut normals, mut directions) = (Vec::new(), Vec::new());
    for i in 0..ground.len().saturating_sub(1) {
        let (Some(Some(r)), true) = (
            a_from_b.get(i),
            ground[i + 1].keyframe == ground[i].keyframe + 1,
        ) else {
            continue;
        };
        normals.push(angle(&ground[i].normal, &(r * ground[i + 1].normal)));
        if let (Some(la), Some(lb)) = (lines.get(i), lines.get(i + 1)) {
            directions.push(angle(&la.direction, &(r * lb.direction)));
        }
    }
    if normals.len() < 10 || directions.len() < 10 {
        return None;
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let rayleigh = std::f64::consts::SQRT_2 * (2.0 * std::f64::consts::LN_2).sqrt();
    Some((median(normals) / rayleigh, median(directions) / rayleigh))
}

/// The statistical σ of a PCA plane and line fit over `points` with
/// eigenvalues λ₀ ≤ λ₁ ≤ λ₂ of their scatter (per point): the normal tilts
/// about the plane's short axis by √(λ₀/(N·λ₁)), the offset by √(λ₀/N), the
/// line turns within the plane by √(λ₁/(N·λ₂)) (small-angle least squares).
pub fn fit_sigmas(points: &[Vector3<f64>]) -> (f64, f64, f64) {
    let n = points.len() as f64;
    if points.len() < 3 {
        return (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    }
    let mean = points.iter().sum::<Vector3<f64>>() / n;
    let mut scatter = Matrix3::zeros();
    for p in points {
        let q = p - mean;
        scatter += q * q.transpose();
    }
    let mut l: Vec<f64> = SymmetricEigen::new(scatter / n)
        .eigenvalues
        .iter()
        .copied()
        .collect();
    l.sort_by(f64::total_cmp);
    let (l0, l1, l2) = (l[0].max(0.0), l[1].max(1e-12), l[2].max(1e-12));
    (
        (l0 / (n * l1)).sqrt(),
        (l0 / n).sqrt(),
        (l1 / (n * l2)).sqrt(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a 2 m × 0.5 m strip with 1 cm of normal noise (deterministic):
    /// the σ follow the closed forms' size, and a tilted or thin fit is dropped.
    #[test]
    fn sigmas_follow_the_scatter_and_the_gate_drops_bad_fits() {
        let mut points = Vec::new();
        for i in 0..40 {
            for j in 0..10 {
                let noise = 0.01 * (((i * 7 + j * 3) % 11) as f64 / 5.0 - 1.0);
                points.push(Vector3::new(0.05 * i as f64, 0.05 * j as f64, noise));
            }
        }
        let (sn, sd, sl) = fit_sigmas(&points);
        let rms_noise = 0.01 * 0.63; // of the pattern above, ≈ 6 mm
        assert!(
            (sd - rms_noise / 20.0).abs() < 0.5 * rms_noise / 20.0,
            "{sd}"
        );
        // Across the 0.5 m side (sd 0.144 m): σ_n ≈ 6.3 mm / (0.144·20).
        assert!(sn > 0.001 && sn < 0.004, "{sn}");
        assert!(sl > 0.0 && sl < 0.02, "{sl}");
        let fit = GroundFit {
            normal: Vector3::z(),
            d: 0.3,
            row_direction: Vector3::x(),
            centroid: Vector3::zeros(),
            soil_points: 400,
            inliers: 400,
            voxels: points.clone(),
        };
        let gate = PlaneGate::default();
        let (g, l) = observe(3, &fit, Some(&Vector3::z()), &gate).unwrap();
        assert_eq!((g.keyframe, l.keyframe), (3, 3));
        assert!(g.sigma_normal >= gate.min_sigma_normal && l.sigma >= gate.min_sigma_line);
        let tilted = Vector3::new(0.5, 0.0, 1.0);
        assert_eq!(observe(3, &fit, Some(&tilted), &gate), Err(Dropped::Tilted));
        let thin = GroundFit { inliers: 10, ..fit };
        assert_eq!(observe(3, &thin, None, &gate), Err(Dropped::FewInliers));
    }
}
