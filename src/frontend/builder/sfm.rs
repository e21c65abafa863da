//! Stage 6: the paper's SfM plane distances. For each frame pair of a side
//! camera's matches, the distance d_p of the corn plane from camera a (paper
//! eqs. 2–8), with n_p from the front camera's planes at frame a; estimated per
//! pair by RANSAC, or for all pairs of a side at once by the convex fit.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::{corn_key, BuildError, BuildReport, BuilderOptions, SfmEstimator};
use crate::frontend::convex_distance::{solve_segments, ConvexOptions, DistanceRow};
use crate::frontend::cut_boxes::cut_sides;
use crate::frontend::observations::{FrameMatches, Measurements};
use crate::frontend::sfm_distance::{
    estimate_plane_distance, linearized_rows, SfmError, SfmOptions,
};
use crate::frontend::{initializer, stem_surface};
use crate::graph::io::{GraphFile, Measurement};
use crate::graph::key::X;
use crate::graph::{FactorKind, SE3};

/// A match's world corn-plane normal at frame a, world_from_a and b_from_a.
type PairGeometry = (Vector3<f64>, SE3, SE3);

/// Per segment and side: Σ of the frames' normals, Σ of their camera centres,
/// and the number of frames.
type SegmentSums = (Vector3<f64>, Vector3<f64>, f64);

/// The two keyframes of a match set, its side camera and the segment of frame a.
#[derive(Clone, Copy, Debug)]
struct FramePair {
    camera: usize,
    frame_a: usize,
    frame_b: usize,
    segment: u64,
}

pub(super) fn add_plane_distances(
    file: &mut GraphFile,
    m: &Measurements,
    options: &BuilderOptions,
    chain: &[SE3],
    segment: &[u64],
    stem_up: &[Vector3<f64>],
    report: &mut BuildReport,
) -> Result<(), BuildError> {
    let sides = m.sides.len();
    let geometries = pair_geometries(file, m, chain)?;
    // The convex estimator fits one plane per segment and side: its normal is the
    // mean of the frames' normals, its offset D measured at the mean camera centre
    // (so a normal's noise is not multiplied by the distance from the origin).
    let segment_frames = match options.sfm_estimator {
        SfmEstimator::Convex(_) => segment_sums(m, &geometries, segment),
        SfmEstimator::Ransac => BTreeMap::new(),
    };
    let mut convex_pairs: BTreeMap<usize, Vec<ConvexPair>> = BTreeMap::new();
    let mut estimates: Vec<PairDistance> = Vec::new();
    for (f, g) in m.matches.iter().zip(&geometries) {
        let Some((n_frame, world_from_a, b_from_a)) = *g else {
            continue;
        };
        let pair = FramePair {
            camera: f.camera,
            frame_a: f.frame_a,
            frame_b: f.frame_b,
            segment: segment[f.frame_a],
        };
        let (n_world, anchor) = match segment_frames.get(&(f.camera, pair.segment)) {
            Some((n, c, count)) => (n.normalize(), c / *count),
            None => (n_frame, world_from_a.translation),
        };
        let n_a = world_from_a.rotation.inverse().act(&n_world);
        let up_world = chain[f.frame_a].rotation.act(&stem_up[f.frame_a]);
        let up_a = world_from_a.rotation.inverse().act(&up_world);
        let k = m.sides[f.camera].intrinsics;
        let (r, c) = (b_from_a.rotation.matrix(), &b_from_a.translation);
        let result = match options.sfm_estimator {
            SfmEstimator::Ransac => estimate_plane_distance(&f.pairs, &k, r, c, &n_a, &options.sfm)
                .map(|est| Some((est.distance, est.sigma))),
            SfmEstimator::Convex(_) => {
                linearized_rows(&f.pairs, &k, r, c, &n_a, &options.sfm).map(|(d0, rows)| {
                    convex_pairs.entry(f.camera).or_default().push(ConvexPair {
                        pair,
                        normal_a: n_a,
                        up_a,
                        normal_dot_centre: n_world.dot(&(world_from_a.translation - anchor)),
                        d0,
                        rows,
                    });
                    None
                })
            }
        };
        match result {
            Ok(Some((distance, sigma))) => estimates.push(PairDistance {
                pair,
                normal_a: n_a,
                up_a,
                distance,
                sigma,
            }),
            Ok(None) => {}
            Err(SfmError::SmallTranslation { .. }) => report.sfm_small_translation += 1,
            Err(_) => report.sfm_no_consensus += 1,
        }
    }
    if let SfmEstimator::Convex(convex) = options.sfm_estimator {
        for pairs in convex_pairs.values() {
            for (pair, distance, sigma) in convex_distances(pairs, &convex, &options.sfm)? {
                match (distance, sigma) {
                    (Some(distance), Some(sigma)) => estimates.push(PairDistance {
                        pair: pair.pair,
                        normal_a: pair.normal_a,
                        up_a: pair.up_a,
                        distance,
                        sigma,
                    }),
                    _ => report.sfm_no_consensus += 1,
                }
            }
        }
    }
    let radii = if options.stem_surface_offset {
        stem_radii(m, &estimates)
    } else {
        BTreeMap::new()
    };
    for e in &estimates {
        let distance = match radii.get(&e.pair.camera) {
            Some(r) => stem_surface::axis_distance(e.distance, *r),
            None => e.distance,
        };
        report.sfm_estimates += 1;
        add_plane_distance(file, options, sides, &e.pair, distance, e.sigma);
    }
    report.stem_radius_m = (0..sides).map(|c| radii.get(&c).copied()).collect();
    Ok(())
}

/// A frame pair's SfM distance of the features' plane from camera a, its 1-σ,
/// and the plane's normal in camera a.
struct PairDistance {
    pair: FramePair,
    normal_a: Vector3<f64>,
    /// The stems' direction in camera a.
    up_a: Vector3<f64>,
    distance: f64,
    sigma: f64,
}

/// Per side camera, the median radius of the stems in its boxes at the frames
/// with an SfM distance ([`stem_surface`]); boxes cut by the image border are
/// left out (their width is not the stem's).
fn stem_radii(m: &Measurements, estimates: &[PairDistance]) -> BTreeMap<usize, f64> {
    let mut boxes: BTreeMap<(usize, usize), Vec<[f64; 4]>> = BTreeMap::new();
    for d in &m.detections {
        boxes
            .entry((d.camera, d.keyframe))
            .or_default()
            .push(d.bbox);
    }
    let mut radii: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for e in estimates {
        let camera = e.pair.camera;
        let k = &m.sides[camera].intrinsics;
        let width = f64::from(k.width);
        for b in boxes.get(&(camera, e.pair.frame_a)).into_iter().flatten() {
            if cut_sides(b, width) != (false, false) {
                continue;
            }
            if let Some(r) = stem_surface::radius_in_box(b, &e.normal_a, e.distance, &e.up_a, k) {
                radii.entry(camera).or_default().push(r);
            }
        }
    }
    radii
        .into_iter()
        .filter_map(|(c, r)| Some((c, stem_surface::median_radius(r)?)))
        .collect()
}

/// Per match set: the world corn-plane normal at frame a (from the nearest
/// front-camera ground plane and corn line), world_from_a and b_from_a along the
/// odometry chain; `None` where the front camera saw no planes.
fn pair_geometries(
    file: &GraphFile,
    m: &Measurements,
    chain: &[SE3],
) -> Result<Vec<Option<PairGeometry>>, BuildError> {
    let x = |i: usize| X(i as u64).key();
    let poses = (0..chain.len()).map(|i| (x(i), chain[i])).collect();
    let initializer::FrameObservations {
        ground: ground_obs,
        lines,
    } = initializer::plane_observations(file, &poses)?;
    let geometry = |f: &FrameMatches| -> Result<Option<PairGeometry>, BuildError> {
        let a = x(f.frame_a);
        let (Some(g), Some(line)) = (
            initializer::nearest(&ground_obs, a).map(|p| *p.normal().vector()),
            initializer::nearest(&lines, a),
        ) else {
            return Ok(None);
        };
        let Some(n_world) = initializer::corn_normal(&g, &line) else {
            return Ok(None);
        };
        let cam = 1 + f.camera;
        let world_from_a = initializer::world_from_camera(file, &chain[f.frame_a], cam)?;
        let world_from_b = initializer::world_from_camera(file, &chain[f.frame_b], cam)?;
        Ok(Some((
            *n_world.vector(),
            world_from_a,
            world_from_b.between(&world_from_a),
        )))
    };
    m.matches.iter().map(geometry).collect()
}

/// The convex estimator's per-(side, segment) sums of normals and camera centres.
fn segment_sums(
    m: &Measurements,
    geometries: &[Option<PairGeometry>],
    segment: &[u64],
) -> BTreeMap<(usize, u64), SegmentSums> {
    let mut sums: BTreeMap<(usize, u64), SegmentSums> = BTreeMap::new();
    for (f, g) in m.matches.iter().zip(geometries) {
        if let Some((n, world_from_a, _)) = g {
            let e = sums.entry((f.camera, segment[f.frame_a])).or_insert((
                Vector3::zeros(),
                Vector3::zeros(),
                0.0,
            ));
            e.0 += n;
            e.1 += world_from_a.translation;
            e.2 += 1.0;
        }
    }
    sums
}

/// One frame pair's rows for the convex estimator.
struct ConvexPair {
    pair: FramePair,
    /// The plane's normal and the stems' direction in camera a.
    normal_a: Vector3<f64>,
    up_a: Vector3<f64>,
    /// n·(c − anchor): the segment plane's offset D gives d_p = n·(c − anchor) + D
    /// at camera 1.
    normal_dot_centre: f64,
    d0: f64,
    /// (e, ∂e/∂d_p) per pixel coordinate, at d0.
    rows: Vec<(f64, f64)>,
}

/// A pair with its plane distance d_p and that distance's 1-σ, where known.
type ConvexDistance<'a> = (&'a ConvexPair, Option<f64>, Option<f64>);

/// The convex fit of one side's pairs, then per pair d_p = n·(c − anchor) +
/// D_segment and its 1-σ as the RANSAC path computes it (inlier RMS over
/// √Σ∂e²); `None` with fewer inlier matches than that path needs.
fn convex_distances<'a>(
    pairs: &'a [ConvexPair],
    convex: &ConvexOptions,
    sfm: &SfmOptions,
) -> Result<Vec<ConvexDistance<'a>>, BuildError> {
    let mut used: Vec<u64> = pairs.iter().map(|p| p.pair.segment).collect();
    used.sort_unstable();
    used.dedup();
    let index = |s: u64| used.binary_search(&s).unwrap_or(0);
    let mut rows = Vec::new();
    for p in pairs {
        for &(e, j) in &p.rows {
            // e + j·(d_p − d0) with d_p = n·c + D.
            rows.push(DistanceRow {
                segment: index(p.pair.segment),
                slope: j,
                offset: e + j * (p.normal_dot_centre - p.d0),
            });
        }
    }
    let offsets = solve_segments(&rows, used.len(), convex)
        .map_err(|e| BuildError::BadOptions(format!("convex SfM estimator: {e}")))?;
    Ok(pairs
        .iter()
        .map(|p| {
            let d = p.normal_dot_centre + offsets[index(p.pair.segment)];
            let residuals: Vec<(f64, f64)> = p
                .rows
                .iter()
                .map(|&(e, j)| (e + j * (d - p.d0), j))
                .collect();
            // The pair's inliers to the fitted plane, as RANSAC counts them: a
            // pair the fit does not explain (L1 breaks down beyond half outliers)
            // gives no distance rather than a wrong one.
            let inliers: Vec<&(f64, f64)> = residuals
                .iter()
                .filter(|r| r.0.abs() < sfm.inlier_px)
                .collect();
            let jtj: f64 = inliers.iter().map(|r| r.1 * r.1).sum();
            // Two rows per match.
            if inliers.len() < 2 * sfm.min_inliers || !(jtj > 0.0) {
                return (p, None, None);
            }
            let rms =
                (inliers.iter().map(|r| r.0 * r.0).sum::<f64>() / inliers.len() as f64).sqrt();
            (p, Some(d), Some(rms.max(1e-3) / jtj.sqrt()))
        })
        .collect())
}

/// One `sfm_distance` record: pose x(frame_a) and the side's corn plane of its segment.
fn add_plane_distance(
    file: &mut GraphFile,
    options: &BuilderOptions,
    sides: usize,
    pair: &FramePair,
    distance: f64,
    sigma: f64,
) {
    let meas = Measurement::PlaneDistance {
        camera: 1 + pair.camera,
        distance,
        partner: pair.frame_b,
    };
    file.add(
        FactorKind::SfmDistance,
        &[
            X(pair.frame_a as u64).key(),
            corn_key(pair.segment, pair.camera, sides),
        ],
        meas,
        vec![sigma.max(options.sfm_sigma_floor)],
        options.sfm_kernel,
    );
}
