//! Stage 7: the relations between planes and stalks, and every initial value.
//!
//! The values are the paper's estimate ([`initializer::paper_estimate_from`]):
//! per segment the consensus of the frames' planes (the median offset at the
//! segment's centre, the mean normal), each stalk's ground point. The relations
//! (stalk on its corn plane and on the ground, corn ⟂ ground, the two corn planes
//! parallel at the row spacing, smoothness between segments) are added for the
//! planes that got a value.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::Vector3;

use super::{corn_key, BuildError, BuildReport, BuilderOptions, Factors, Layout};
use crate::frontend::initializer::{self, PaperEstimate};
use crate::graph::io::{GraphFile, Measurement};
use crate::graph::key::{E, G, X};
use crate::graph::{FactorKind, Key, Plane3, Unit3, Value, Values, SE3};

pub(super) fn add(
    factors: Factors,
    start: Option<&Values>,
    options: &BuilderOptions,
) -> Result<(GraphFile, BuildReport), BuildError> {
    let Factors {
        mut file,
        mut report,
        chain,
        layout,
    } = factors;
    let x = |i: usize| X(i as u64).key();
    report.pose_graph_start = start.is_some();
    let poses: BTreeMap<Key, SE3> = match start {
        Some(values) => {
            // The odometry's scale as the start found it.
            for (k, v) in values.iter().filter(|(k, _)| k.letter() == 'k') {
                file.insert(k, v);
            }
            (0..chain.len())
                .filter_map(|i| values.get(X(i as u64)).map(|p| (x(i), *p)))
                .collect()
        }
        None => (0..chain.len()).map(|i| (x(i), chain[i])).collect(),
    };
    let paper = initializer::paper_estimate_from(&file, poses)?;
    let planes = SegmentPlanes::new(&file, &paper, &chain, &layout);
    add_relations(&mut file, &planes, &chain, &layout, options);
    add_values(&mut file, &paper, &planes, &chain, &layout);
    if options.refine_extrinsics {
        add_extrinsics(&mut file, options);
    }
    // What `GraphFile::read` would refuse is refused here, before it is written.
    file.check("the built graph")
        .map_err(|e| BuildError::Graph(e.to_string()))?;
    Ok((file, report))
}

/// The initial plane of every segment: ground planes for every segment, corn
/// planes for every (segment, side) that a stalk or a factor uses.
struct SegmentPlanes {
    /// The mean position of each segment's keyframes: where its planes are anchored.
    centres: BTreeMap<u64, Vector3<f64>>,
    ground: BTreeMap<u64, Plane3>,
    corn: BTreeMap<(u64, usize), Plane3>,
}

impl SegmentPlanes {
    fn new(file: &GraphFile, paper: &PaperEstimate, poses: &[SE3], layout: &Layout) -> Self {
        let centres = segment_centres(poses, &layout.segment);
        let seg_of = |key: &Key| layout.segment.get(key.index() as usize).copied();
        let mut ground_frames: BTreeMap<u64, Vec<Plane3>> = BTreeMap::new();
        for (x, g) in &paper.ground {
            if let Some(k) = seg_of(x) {
                ground_frames.entry(k).or_default().push(*g);
            }
        }
        let mut corn_frames: BTreeMap<(u64, usize), Vec<Plane3>> = BTreeMap::new();
        for ((x, cam), p) in &paper.corn {
            if let Some(k) = seg_of(x) {
                corn_frames.entry((k, cam - 1)).or_default().push(*p);
            }
        }
        let ground = ground_planes(&centres, &ground_frames);
        let corn = corn_planes(file, &centres, &corn_frames, layout);
        SegmentPlanes {
            centres,
            ground,
            corn,
        }
    }
}

/// Every segment's ground plane: its frames' consensus, or (a segment that no
/// frame saw) its nearest neighbour's, moved to its centre.
fn ground_planes(
    centres: &BTreeMap<u64, Vector3<f64>>,
    frames: &BTreeMap<u64, Vec<Plane3>>,
) -> BTreeMap<u64, Plane3> {
    let mut own: BTreeMap<u64, Plane3> = BTreeMap::new();
    for (k, c) in centres {
        if let Some(p) = frames.get(k).and_then(|ps| consensus_plane(ps, c)) {
            own.insert(*k, p);
        }
    }
    centres
        .iter()
        .filter_map(|(k, centre)| {
            let p = own.get(k).copied().or_else(|| nearest_segment(&own, *k))?;
            Some((
                *k,
                Plane3::from_anchor(*p.normal(), *centre, p.distance(centre)),
            ))
        })
        .collect()
}

/// The corn plane of each (segment, side) that holds a stalk or is used by a
/// factor: its frames' consensus, or its nearest segment's.
fn corn_planes(
    file: &GraphFile,
    centres: &BTreeMap<u64, Vector3<f64>>,
    frames: &BTreeMap<(u64, usize), Vec<Plane3>>,
    layout: &Layout,
) -> BTreeMap<(u64, usize), Plane3> {
    let used: BTreeSet<Key> = file
        .factors
        .iter()
        .flat_map(|r| r.keys.iter().filter_map(|k| Key::parse(k)))
        .collect();
    let mut corn: BTreeMap<(u64, usize), Plane3> = BTreeMap::new();
    for c in 0..layout.sides {
        let by_segment: BTreeMap<u64, Plane3> = centres
            .iter()
            .filter_map(|(k, centre)| Some((*k, consensus_plane(frames.get(&(*k, c))?, centre)?)))
            .collect();
        for (k, centre) in centres {
            let key = corn_key(*k, c, layout.sides);
            let stalks_here = layout
                .stalk_segment
                .values()
                .any(|&(sk, sc)| sk == *k && sc == c);
            if !(stalks_here || used.contains(&key)) {
                continue;
            }
            if let Some(p) = by_segment
                .get(k)
                .copied()
                .or_else(|| nearest_segment(&by_segment, *k))
            {
                corn.insert(
                    (*k, c),
                    Plane3::from_anchor(*p.normal(), *centre, p.distance(centre)),
                );
            }
        }
    }
    corn
}

/// The mean position of the keyframes of each segment.
fn segment_centres(poses: &[SE3], segment: &[u64]) -> BTreeMap<u64, Vector3<f64>> {
    let mut sums: BTreeMap<u64, (Vector3<f64>, f64)> = BTreeMap::new();
    for (x, k) in poses.iter().zip(segment) {
        let e = sums.entry(*k).or_insert((Vector3::zeros(), 0.0));
        e.0 += x.translation;
        e.1 += 1.0;
    }
    sums.into_iter().map(|(k, (s, n))| (k, s / n)).collect()
}

/// The plane through the median offset of `planes` at `centre`, with their mean normal.
fn consensus_plane(planes: &[Plane3], centre: &Vector3<f64>) -> Option<Plane3> {
    let sum: Vector3<f64> = planes.iter().map(|p| p.normal().vector()).sum();
    let n = Unit3::new(sum)?;
    let mut offsets: Vec<f64> = planes.iter().map(|p| p.distance(centre)).collect();
    offsets.sort_by(f64::total_cmp);
    let mid = offsets.len() / 2;
    let offset = if offsets.len() % 2 == 1 {
        offsets[mid]
    } else {
        0.5 * (offsets[mid - 1] + offsets[mid])
    };
    Some(Plane3::from_anchor(n, *centre, offset))
}

fn nearest_segment<V: Copy>(map: &BTreeMap<u64, V>, k: u64) -> Option<V> {
    map.iter()
        .min_by_key(|(j, _)| j.abs_diff(k))
        .map(|(_, v)| *v)
}

/// Stalk-on-plane, stalk-on-ground, perpendicular, parallel and smoothness records.
fn add_relations(
    file: &mut GraphFile,
    planes: &SegmentPlanes,
    poses: &[SE3],
    layout: &Layout,
    options: &BuilderOptions,
) {
    let sides = layout.sides;
    for (s, (k, c)) in &layout.stalk_segment {
        file.add(
            FactorKind::StalkOnPlane,
            &[*s, corn_key(*k, *c, sides)],
            Measurement::PointOnPlane,
            vec![options.stalk_on_plane_sigma],
            None,
        );
        file.add(
            FactorKind::StalkOnGround,
            &[*s, G(*k).key()],
            Measurement::PointOnPlane,
            vec![options.stalk_on_ground_sigma],
            None,
        );
    }
    for (k, c) in planes.corn.keys() {
        file.add(
            FactorKind::PlanePerpendicular,
            &[corn_key(*k, *c, sides), G(*k).key()],
            Measurement::Perpendicular,
            vec![options.perpendicular_sigma],
            None,
        );
    }
    if let (Some(spacing), true) = (options.row_spacing_m, sides >= 2) {
        for (k, centre) in &planes.centres {
            let (Some(a), Some(b)) = (planes.corn.get(&(*k, 1)), planes.corn.get(&(*k, 0))) else {
                continue;
            };
            // The sign of the offset follows the planes' shared orientation.
            let offset = spacing * (a.distance(centre) - b.distance(centre)).signum();
            let [sn, so] = options.parallel_sigmas;
            let meas = Measurement::ParallelPlanes {
                reference: (*centre).into(),
                offset,
            };
            file.add(
                FactorKind::PlaneParallel,
                &[corn_key(*k, 1, sides), corn_key(*k, 0, sides)],
                meas,
                vec![sn, sn, sn, so],
                None,
            );
        }
    }
    add_smoothness(file, planes, poses, layout, options);
}

/// A smoothness record between each pair of consecutive segments' planes, at
/// the point where the segments meet.
fn add_smoothness(
    file: &mut GraphFile,
    planes: &SegmentPlanes,
    poses: &[SE3],
    layout: &Layout,
    options: &BuilderOptions,
) {
    let [sn, so] = options.smoothness_sigmas;
    let smooth = |file: &mut GraphFile, a: Key, b: Key, ka: u64, kb: u64| {
        // Where the segments meet: the first keyframe of the later one.
        let boundary = layout
            .segment
            .iter()
            .position(|s| *s == kb)
            .map_or(planes.centres[&ka], |i| poses[i].translation);
        let meas = Measurement::ParallelPlanes {
            reference: boundary.into(),
            offset: 0.0,
        };
        file.add(
            FactorKind::PlaneSmoothness,
            &[a, b],
            meas,
            vec![sn, sn, sn, so],
            None,
        );
    };
    let ground_keys: Vec<u64> = planes.ground.keys().copied().collect();
    for w in ground_keys.windows(2) {
        smooth(file, G(w[0]).key(), G(w[1]).key(), w[0], w[1]);
    }
    let sides = layout.sides;
    for c in 0..sides {
        let ks: Vec<u64> = planes
            .corn
            .keys()
            .filter(|(_, cc)| *cc == c)
            .map(|(k, _)| *k)
            .collect();
        for w in ks.windows(2) {
            smooth(
                file,
                corn_key(w[0], c, sides),
                corn_key(w[1], c, sides),
                w[0],
                w[1],
            );
        }
    }
}

/// Poses, planes and stalks (the paper's ground points); a stalk whose every
/// ray missed has no value to start from, and its factors are dropped.
fn add_values(
    file: &mut GraphFile,
    paper: &PaperEstimate,
    planes: &SegmentPlanes,
    poses: &[SE3],
    layout: &Layout,
) {
    for (i, x) in poses.iter().enumerate() {
        file.insert(
            X(i as u64).key(),
            &Value::SE3(paper.poses.get(&X(i as u64).key()).copied().unwrap_or(*x)),
        );
    }
    for (k, g) in &planes.ground {
        file.insert(G(*k).key(), &Value::Plane3(*g));
    }
    for ((k, c), p) in &planes.corn {
        file.insert(corn_key(*k, *c, layout.sides), &Value::Plane3(*p));
    }
    for s in layout.stalk_segment.keys() {
        if let Some(st) = paper.stalks.get(s) {
            file.insert(*s, &Value::Point3(st.ground_point));
        }
    }
    let valued: BTreeSet<String> = file.variables.iter().map(|v| v.key.clone()).collect();
    file.factors
        .retain(|r| r.keys.iter().all(|k| valued.contains(k)));
}

/// Puts camera c's `e<c>` key second in each of its factors, with its calibrated
/// mounting as the initial value and the prior.
fn add_extrinsics(file: &mut GraphFile, options: &BuilderOptions) {
    let mut used = BTreeSet::new();
    for r in &mut file.factors {
        let camera = match r.measurement {
            Measurement::GroundPlane { camera, .. }
            | Measurement::CornLine { camera, .. }
            | Measurement::StalkDetection { camera, .. }
            | Measurement::PlaneDistance { camera, .. } => camera,
            _ => continue,
        };
        r.keys.insert(1, E(camera as u64).to_string());
        used.insert(camera);
    }
    for camera in used {
        let Some(mounting) = file.cameras[camera].body_from_camera() else {
            continue;
        };
        let e = E(camera as u64).key();
        file.insert(e, &Value::SE3(mounting));
        let meas = Measurement::PosePrior {
            pose: (&mounting).into(),
        };
        file.add(
            FactorKind::ExtrinsicPrior,
            &[e],
            meas,
            options.extrinsic_sigmas.to_vec(),
            None,
        );
    }
}
