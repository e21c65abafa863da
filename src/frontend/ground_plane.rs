//! The ground plane and corn line from one front-camera RGB-D frame, the paper's
//! way (ROW-SLAM, Sec. III-C "Corn plane estimation"): back-project the depth to
//! a point cloud, keep the soil by colour thresholding, fit a plane with RANSAC,
//! downsample the inliers (they crowd near the camera), and run PCA on them. The
//! row is narrow (≈70 cm), so the eigenvector of the smallest eigenvalue is the
//! ground normal n_g and that of the largest the corn-line direction v_l.
//!
//! Everything is in the camera's optical frame (x right, y down, z forward). The
//! normal is turned toward the camera (d > 0 in n·x + d = 0) and v_l along +z.
//! Deterministic: RANSAC draws from a fixed-seed stream.

use nalgebra::{Matrix3, SymmetricEigen, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::graph::camera::Intrinsics;

/// The knobs of [`fit_ground`]; the defaults suit a D435 at 640×480 looking
/// down the row.
#[derive(Clone, Debug, PartialEq)]
pub struct GroundFitOptions {
    /// Use every `stride`-th pixel in each direction.
    pub stride: usize,
    /// Depth range kept (m).
    pub min_depth_m: f64,
    pub max_depth_m: f64,
    /// A pixel is soil when its excess green 2g − r − b (chromaticities) is below
    /// this; vegetation is well above 0.1 (Woebbecke et al. 1995).
    pub max_excess_green: f64,
    pub ransac_iterations: usize,
    /// RANSAC inlier distance (m).
    pub inlier_distance_m: f64,
    /// Voxel edge of the inlier downsampling (m).
    pub voxel_m: f64,
    /// The fewest soil points worth fitting.
    pub min_points: usize,
}

impl Default for GroundFitOptions {
    fn default() -> Self {
        GroundFitOptions {
            stride: 4,
            min_depth_m: 0.3,
            max_depth_m: 4.0,
            max_excess_green: 0.05,
            ransac_iterations: 200,
            inlier_distance_m: 0.02,
            voxel_m: 0.05,
            min_points: 50,
        }
    }
}

/// One frame's ground plane n·x + d = 0 and corn-line direction (camera frame).
#[derive(Clone, Debug, PartialEq)]
pub struct GroundFit {
    pub normal: Vector3<f64>,
    pub d: f64,
    pub row_direction: Vector3<f64>,
    /// The inliers' mean point (m): where the plane is best pinned.
    pub centroid: Vector3<f64>,
    pub soil_points: usize,
    pub inliers: usize,
    /// The voxel means after downsampling: the PCA's points.
    pub voxels: Vec<Vector3<f64>>,
}

/// Fits the ground in one RGB8 + depth (mm, 0 = hole) frame; `None` when too
/// little soil is seen.
pub fn fit_ground(
    rgb: &[u8],
    depth_mm: &[u16],
    intrinsics: &Intrinsics,
    options: &GroundFitOptions,
) -> Option<GroundFit> {
    let soil = soil_points(rgb, depth_mm, intrinsics, options);
    if soil.len() < options.min_points.max(3) {
        return None;
    }
    let (normal, d) = ransac_plane(&soil, options)?;
    let inliers: Vec<Vector3<f64>> = soil
        .iter()
        .filter(|p| (normal.dot(p) + d).abs() <= options.inlier_distance_m)
        .copied()
        .collect();
    let voxels = downsample(&inliers, options.voxel_m);
    if voxels.len() < 3 {
        return None;
    }
    let centroid = voxels.iter().sum::<Vector3<f64>>() / voxels.len() as f64;
    let mut scatter = Matrix3::zeros();
    for p in &voxels {
        let q = p - centroid;
        scatter += q * q.transpose();
    }
    let eigen = SymmetricEigen::new(scatter);
    let order = {
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
        idx
    };
    let mut normal: Vector3<f64> = eigen.eigenvectors.column(order[0]).into_owned();
    let mut row_direction: Vector3<f64> = eigen.eigenvectors.column(order[2]).into_owned();
    // The camera (the origin) is above the ground: n·0 + d > 0.
    if -normal.dot(&centroid) < 0.0 {
        normal = -normal;
    }
    if row_direction.z < 0.0 {
        row_direction = -row_direction;
    }
    Some(GroundFit {
        d: -normal.dot(&centroid),
        normal,
        row_direction,
        centroid,
        soil_points: soil.len(),
        inliers: inliers.len(),
        voxels,
    })
}

/// Excess green 2g − r − b of chromaticities r, g, b (sum 1); 0 for black.
pub fn excess_green(r: u8, g: u8, b: u8) -> f64 {
    let sum = f64::from(r) + f64::from(g) + f64::from(b);
    if sum <= 0.0 {
        return 0.0;
    }
    (2.0 * f64::from(g) - f64::from(r) - f64::from(b)) / sum
}

/// The back-projected pixels that are soil-coloured and within the depth range.
fn soil_points(
    rgb: &[u8],
    depth_mm: &[u16],
    k: &Intrinsics,
    o: &GroundFitOptions,
) -> Vec<Vector3<f64>> {
    let (w, h) = (k.width as usize, k.height as usize);
    if rgb.len() < w * h * 3 || depth_mm.len() < w * h {
        return Vec::new();
    }
    let mut points = Vec::new();
    for v in (0..h).step_by(o.stride.max(1)) {
        for u in (0..w).step_by(o.stride.max(1)) {
            let i = v * w + u;
            let z = f64::from(depth_mm[i]) * 1e-3;
            if !(z >= o.min_depth_m && z <= o.max_depth_m) {
                continue;
            }
            if excess_green(rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]) > o.max_excess_green {
                continue;
            }
            points.push(k.ray(&Vector2::new(u as f64, v as f64)) * z);
        }
    }
    points
}

/// The plane through three sampled points with the most inliers (Fischler and
/// Bolles 1981), as (unit normal, d).
fn ransac_plane(points: &[Vector3<f64>], o: &GroundFitOptions) -> Option<(Vector3<f64>, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x6772_6f75_6e64);
    let mut best: Option<(usize, Vector3<f64>, f64)> = None;
    for _ in 0..o.ransac_iterations {
        let a = points[rng.random_range(0..points.len())];
        let b = points[rng.random_range(0..points.len())];
        let c = points[rng.random_range(0..points.len())];
        let Some(normal) = (b - a).cross(&(c - a)).try_normalize(1e-9) else {
            continue;
        };
        let d = -normal.dot(&a);
        let count = points
            .iter()
            .filter(|p| (normal.dot(p) + d).abs() <= o.inlier_distance_m)
            .count();
        if best.as_ref().is_none_or(|(n, _, _)| count > *n) {
            best = Some((count, normal, d));
        }
    }
    best.map(|(_, normal, d)| (normal, d))
}

/// The mean point of every occupied voxel, in a fixed order.
fn downsample(points: &[Vector3<f64>], voxel: f64) -> Vec<Vector3<f64>> {
    let mut cells: std::collections::BTreeMap<(i64, i64, i64), (Vector3<f64>, usize)> =
        std::collections::BTreeMap::new();
    for p in points {
        let key = (
            (p.x / voxel).floor() as i64,
            (p.y / voxel).floor() as i64,
            (p.z / voxel).floor() as i64,
        );
        let cell = cells.entry(key).or_insert((Vector3::zeros(), 0));
        cell.0 += p;
        cell.1 += 1;
    }
    cells.values().map(|(sum, n)| sum / *n as f64).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic frame: soil on the plane n·x + d = 0 (brown), and a green
    /// "plant" band nearer to the camera on the left that must be ignored.
    fn frame(normal: Vector3<f64>, d: f64, k: &Intrinsics) -> (Vec<u8>, Vec<u16>) {
        let (w, h) = (k.width as usize, k.height as usize);
        let mut rgb = vec![0u8; w * h * 3];
        let mut depth = vec![0u16; w * h];
        for v in 0..h {
            for u in 0..w {
                let ray = k.ray(&Vector2::new(u as f64, v as f64));
                let i = v * w + u;
                let plant = u < w / 5;
                let t = -d / normal.dot(&ray);
                if plant {
                    rgb[3 * i..3 * i + 3].copy_from_slice(&[60, 140, 40]);
                    depth[i] = 700;
                } else if t > 0.0 && t * ray.z < 5.0 {
                    rgb[3 * i..3 * i + 3].copy_from_slice(&[120, 90, 60]);
                    depth[i] = (t * ray.z * 1e3).round() as u16;
                }
            }
        }
        (rgb, depth)
    }

    #[test]
    fn recovers_a_tilted_plane_and_ignores_green_pixels() {
        let k = Intrinsics::d435_640x480();
        // The camera 0.3 m above the ground, tilted 18° down, rolled slightly.
        let normal = Vector3::new(0.03, -0.95, -0.31).normalize();
        let (rgb, depth) = frame(normal, 0.3, &k);
        let fit = fit_ground(&rgb, &depth, &k, &GroundFitOptions::default()).unwrap();
        let angle = fit.normal.dot(&normal).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(angle < 0.05, "normal off by {angle}°");
        assert!((fit.d - 0.3).abs() < 2e-3, "d = {}", fit.d);
        assert!(fit.row_direction.dot(&normal).abs() < 1e-6);
        assert!(fit.row_direction.z > 0.5, "{}", fit.row_direction);
    }

    #[test]
    fn a_frame_without_soil_gives_none() {
        let k = Intrinsics::d435_640x480();
        let rgb = vec![0u8; 640 * 480 * 3]
            .chunks(3)
            .flat_map(|_| [50u8, 160, 40])
            .collect::<Vec<_>>();
        let depth = vec![800u16; 640 * 480];
        assert!(fit_ground(&rgb, &depth, &k, &GroundFitOptions::default()).is_none());
    }

    #[test]
    fn excess_green_separates_soil_from_leaves() {
        assert!(excess_green(120, 90, 60) < 0.05);
        assert!(excess_green(60, 140, 40) > 0.3);
        assert_eq!(excess_green(0, 0, 0), 0.0);
    }
}
