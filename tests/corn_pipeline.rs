//! The corn-row pipeline end to end on simulated runs, against their truth:
//! simulate → build the graph → paper / joint → metrics; a row 500 m out; and the
//! degenerate inputs, each a named error or a documented fallback.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::Vector3;
use rowslam::eval::{evaluate, Metrics};
use rowslam::frontend::builder::{BuildError, BuilderOptions};
use rowslam::frontend::cut_boxes::CutBoxes;
use rowslam::frontend::initializer::InitError;
use rowslam::graph::io::{GraphFile, GraphSelection, Measurement};
use rowslam::mapping::build_graph;
use rowslam::mapping::{run, Config, MapResult};
use rowslam::sim::{simulate, Scenario, SimulatedRun};
use rowslam::solvers::SolverOptions;

fn sim(preset: &str, seed: u64, length: f64, sets: &[&str]) -> SimulatedRun {
    let mut s = Scenario::preset(preset).unwrap();
    s.set(&format!("run.length_m={length:?}")).unwrap();
    for a in sets {
        s.set(a).unwrap();
    }
    simulate(&s, seed).unwrap()
}

fn solve(file: &GraphFile, config: Config) -> MapResult {
    run(
        file,
        "graph.json",
        config,
        &GraphSelection::default(),
        &SolverOptions::default(),
        false,
    )
    .unwrap()
}

/// The joint configuration on `file` with `options`.
fn solve_joint(file: &GraphFile, options: &SolverOptions) -> MapResult {
    run(
        file,
        "graph.json",
        Config::Joint,
        &GraphSelection::default(),
        options,
        false,
    )
    .unwrap()
}

/// Two joint solves at one optimum: final costs within `relative` of each other
/// and every stalk within `metres`.
fn assert_same_optimum(a: &MapResult, b: &MapResult, relative: f64, metres: f64) {
    let (ca, cb) = (
        a.solve.as_ref().unwrap().final_cost,
        b.solve.as_ref().unwrap().final_cost,
    );
    assert!((ca - cb).abs() <= relative * ca, "{ca} {cb}");
    assert_eq!(a.stalks.len(), b.stalks.len());
    for (p, q) in a.stalks.iter().zip(&b.stalks) {
        let d = Vector3::from(p.ground_point) - Vector3::from(q.ground_point);
        assert!(d.norm() < metres, "{}: {d}", p.key);
    }
}

fn both(run_: &SimulatedRun) -> (Metrics, Metrics, MapResult) {
    let (file, _) = build_graph(&run_.measurements, &BuilderOptions::default()).unwrap();
    let paper = solve(&file, Config::Paper);
    let joint = solve(&file, Config::Joint);
    assert!(joint.solve.as_ref().unwrap().usable, "{:?}", joint.solve);
    (
        evaluate(&paper, &file, &run_.truth).unwrap(),
        evaluate(&joint, &file, &run_.truth).unwrap(),
        joint,
    )
}

#[test]
fn joint_beats_the_paper_estimator_against_the_truth() {
    let r = sim("conventional", 3, 12.0, &[]);
    let (paper, joint, _) = both(&r);
    println!("paper {paper:?}\njoint {joint:?}");
    assert!(joint.eps1_pairs > 20);
    assert!(
        joint.abs_rmse_cm < 0.7 * paper.abs_rmse_cm,
        "abs RMSE joint {} vs paper {}",
        joint.abs_rmse_cm,
        paper.abs_rmse_cm
    );
    assert!(
        joint.eps1_cm < paper.eps1_cm,
        "ε1 joint {} vs paper {}",
        joint.eps1_cm,
        paper.eps1_cm
    );
    assert!(joint.recall > 0.8 && joint.precision > 0.7, "{joint:?}");
    assert!(joint.ate_m < paper.ate_m);
}

/// A box cut by the image border measured from its uncut edge (the default) maps
/// the stalks closer to the truth than its centre does: ε1 on each of three 30 m
/// rows, and 5 % on their mean (≈ 12 % measured, README "Boxes cut by the image
/// border"). The same measurements go into both graphs.
#[test]
fn cut_boxes_measured_from_their_uncut_edge_map_stalks_closer_to_the_truth() {
    let (mut centre, mut edge) = (Vec::new(), Vec::new());
    for seed in 1..=3 {
        let r = sim("conventional", seed, 30.0, &[]);
        for (cut_boxes, eps1) in [
            (CutBoxes::Centre, &mut centre),
            (CutBoxes::UncutEdge, &mut edge),
        ] {
            let options = BuilderOptions {
                cut_boxes,
                ..Default::default()
            };
            let (file, _) = build_graph(&r.measurements, &options).unwrap();
            let moved = file
                .factors
                .iter()
                .filter(|f| {
                    matches!(
                        f.measurement,
                        Measurement::StalkDetection {
                            centre_u: Some(_),
                            ..
                        }
                    )
                })
                .count();
            assert_eq!(moved > 0, cut_boxes == CutBoxes::UncutEdge, "{moved}");
            let joint = solve(&file, Config::Joint);
            eps1.push(evaluate(&joint, &file, &r.truth).unwrap().eps1_cm);
        }
    }
    for (c, e) in centre.iter().zip(&edge) {
        assert!(e < c, "ε1 uncut edge {edge:?} against centre {centre:?}");
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(mean(&edge) < 0.95 * mean(&centre), "{edge:?} {centre:?}");
}

/// On a slope along the row the stems stand on the ground's normal, 4° off
/// gravity, and their images slant alike. A cut box's centre from its uncut
/// edge then lands on the stem's projected axis at both image borders (within
/// the edges' jitter); a stem model along gravity is 6–13 px off.
#[test]
fn cut_boxes_centre_on_the_axis_at_both_borders_of_a_slope() {
    let slope = 4f64.to_radians();
    let r = sim(
        "conventional",
        3,
        20.0,
        &[
            "field.slope_deg=4",
            "field.slope_azimuth_deg=0",
            "field.undulation_amplitude_m=0",
            "field.lean_sd_deg=0",
            "field.lean_max_deg=0",
            "detector.occlusion_rate=0",
        ],
    );
    let axis = Vector3::new(-slope.tan(), 0.0, 1.0).normalize();
    let (file, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    let (mut left, mut right) = (Vec::new(), Vec::new());
    for f in &file.factors {
        let Measurement::StalkDetection {
            camera,
            frame,
            detection,
            bbox,
            centre_u: Some(u),
            ..
        } = f.measurement
        else {
            continue;
        };
        let Some(Some(id)) = r.truth.detection_stalks.get(detection) else {
            continue;
        };
        let stalk = &r.truth.stalks[*id as usize];
        let cam = &file.cameras[camera];
        let k = cam.intrinsics;
        let world_from_camera = r.truth.trajectory[frame]
            .to_se3()
            .unwrap()
            .compose(&cam.body_from_camera().unwrap());
        let camera_from_world = world_from_camera.inverse();
        let foot = camera_from_world.transform_point(&stalk.ground_point);
        let up = camera_from_world.rotation.act(&axis);
        // The axis point at the box's mid-height row v: solve for h in
        // (foot + h·up).y / (foot + h·up).z = (v − cy)/fy.
        let a = (0.5 * (bbox[1] + bbox[3]) - k.cy) / k.fy;
        let h = (a * foot.z - foot.y) / (up.y - a * up.z);
        let q = foot + h * up;
        let offset = u - (k.fx * q.x / q.z + k.cx);
        if bbox[0] <= 1.0 {
            left.push(offset);
        } else if bbox[2] >= f64::from(k.width) - 1.0 {
            right.push(offset);
        }
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    assert!(
        left.len() > 10 && right.len() > 10,
        "{} {}",
        left.len(),
        right.len()
    );
    let (l, rt) = (median(left), median(right));
    assert!(
        l.abs() < 2.5 && rt.abs() < 2.5,
        "cut-box centre − axis: left {l:.2} px, right {rt:.2} px"
    );
}

#[test]
fn the_consistent_preset_is_recovered_to_its_noise() {
    let r = sim("consistent", 5, 10.0, &[]);
    let (_, joint, _) = both(&r);
    println!("{joint:?}");
    // Nothing unmodelled: spacing along the row is right to millimetres, and the
    // absolute error is the trajectory's (odometry between the headland fixes).
    assert!(joint.eps1_cm < 0.5, "{joint:?}");
    assert!(joint.ate_unaligned_m < 0.03, "{joint:?}");
    assert!(
        joint.abs_rmse_cm < 100.0 * joint.ate_unaligned_m + 1.0,
        "{joint:?}"
    );
    // The box centres scatter by σ = 3 px about the axis; horizontally the fit sees that.
    assert!(joint.eps2_u_px < 6.0, "{joint:?}");
    assert!(joint.recall > 0.95 && joint.precision > 0.95, "{joint:?}");
}

#[test]
fn a_row_500_m_out_solves_to_the_same_stalks() {
    let at_origin = sim("conventional", 7, 6.0, &[]);
    let far = sim("conventional", 7, 6.0, &["run.offset=[500.0, 0.0, 0.0]"]);
    let (_, _, a) = both(&at_origin);
    let (_, _, b) = both(&far);
    assert_eq!(a.stalks.len(), b.stalks.len());
    let worst = a
        .stalks
        .iter()
        .zip(&b.stalks)
        .map(|(p, q)| {
            (Vector3::from(q.ground_point)
                - Vector3::new(500.0, 0.0, 0.0)
                - Vector3::from(p.ground_point))
            .norm()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "largest difference {worst:e} m");
}

#[test]
fn building_is_deterministic() {
    let r = sim("organic", 2, 5.0, &[]);
    let (a, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    let (b, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
}

#[test]
fn degenerate_inputs_are_named_errors_or_documented_fallbacks() {
    let r = sim("conventional", 4, 5.0, &[]);
    let opts = BuilderOptions::default();

    // A plane fit and a PCA report their vectors up to sign; the graph is the same.
    let mut m = r.measurements.clone();
    for o in m.ground_planes.iter_mut().step_by(2) {
        o.normal = -o.normal;
        o.d = -o.d;
    }
    for o in m.corn_lines.iter_mut().step_by(3) {
        o.direction = -o.direction;
    }
    let (flipped, _) = build_graph(&m, &opts).unwrap();
    let (plain, _) = build_graph(&r.measurements, &opts).unwrap();
    assert_eq!(
        serde_json::to_string(&flipped).unwrap(),
        serde_json::to_string(&plain).unwrap()
    );

    // Records the graph file could not hold, and options that make no segments.
    let mut m = r.measurements.clone();
    m.detections[5].sigma_px = 0.0;
    let e = build_graph(&m, &opts).unwrap_err();
    assert!(
        matches!(
            e,
            BuildError::BadRecord {
                what: "detection",
                index: 5,
                ..
            }
        ),
        "{e}"
    );
    let mut m = r.measurements.clone();
    m.detections[7].id = m.detections[6].id;
    assert!(matches!(
        build_graph(&m, &opts).unwrap_err(),
        BuildError::BadRecord { index: 7, .. }
    ));
    let mut m = r.measurements.clone();
    m.ground_planes[2].normal = Vector3::zeros();
    assert!(matches!(
        build_graph(&m, &opts).unwrap_err(),
        BuildError::BadRecord {
            what: "ground-plane observation",
            index: 2,
            ..
        }
    ));
    for segment_m in [0.0, -1.0, f64::NAN, 1e-30] {
        let o = BuilderOptions {
            segment_m,
            ..BuilderOptions::default()
        };
        let e = build_graph(&r.measurements, &o).unwrap_err();
        assert!(matches!(e, BuildError::BadOptions(_)), "{segment_m}: {e}");
    }
    // A keyframe no odometry reaches.
    let mut m = r.measurements.clone();
    m.odometry.pop();
    let e = build_graph(&m, &opts).unwrap_err();
    assert!(
        matches!(e, BuildError::Init(InitError::Unreached(_))),
        "{e}"
    );

    // NaN in odometry.
    let mut m = r.measurements.clone();
    m.odometry[3].relative.translation[0] = f64::NAN;
    let e = build_graph(&m, &opts).unwrap_err();
    assert!(matches!(e, BuildError::BadOdometry { index: 3, .. }), "{e}");

    // A plane with no observations at all.
    let mut m = r.measurements.clone();
    m.ground_planes.clear();
    let e = build_graph(&m, &opts).unwrap_err();
    assert!(matches!(e, BuildError::Init(InitError::NoGround)), "{e}");
    let mut m = r.measurements.clone();
    m.matches.clear();
    let e = build_graph(&m, &opts).unwrap_err();
    assert!(
        matches!(e, BuildError::Init(InitError::NoPlaneDistance(_))),
        "{e}"
    );

    // Ground observations on only a few keyframes: the others take the nearest.
    let mut m = r.measurements.clone();
    m.ground_planes.retain(|o| o.keyframe % 10 == 0);
    let (file, _) = build_graph(&m, &opts).unwrap();
    assert!(solve(&file, Config::Joint).solve.unwrap().usable);

    // A stalk seen once: its track is left out of the graph, counted in the report.
    let mut m = r.measurements.clone();
    let first = m.detections[0];
    m.detections
        .retain(|d| d.track != first.track || d.id == first.id);
    let (file, report) = build_graph(&m, &opts).unwrap();
    assert!(report.short_tracks_dropped >= 1);
    let paper = solve(&file, Config::Paper);
    assert!(paper
        .stalks
        .iter()
        .all(|s| !s.detections.contains(&first.id)));

    // The rover standing still: no SfM pair has the baseline, so the distance is
    // missing and the error says so.
    let mut m = r.measurements.clone();
    for f in &mut m.matches {
        f.frame_b = f.frame_a;
    }
    let e = build_graph(&m, &opts).unwrap_err();
    assert!(
        matches!(e, BuildError::Init(InitError::NoPlaneDistance(_))),
        "{e}"
    );
}

/// The shipped run is what its documented command makes, byte for byte.
#[test]
fn the_shipped_run_regenerates_byte_for_byte() {
    let dir =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/field/conventional-10m");
    let mut scenario = Scenario::preset("conventional").unwrap();
    scenario.set("run.length_m=10.0").unwrap();
    let folder =
        rowslam::run_folder::RunFolder::simulate(&scenario, 1, &BuilderOptions::default()).unwrap();
    for (name, bytes) in &folder.files {
        let shipped = std::fs::read(dir.join(name)).unwrap();
        assert!(
            shipped == *bytes,
            "{name} differs from `rowslam simulate --preset conventional --seed 1 --length-m 10`"
        );
    }
}

#[test]
fn an_existing_run_folder_is_kept_unless_forced_and_only_a_run_folder_is_replaced() {
    let dir = std::env::temp_dir().join(format!("rowslam-run-folder-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut scenario = Scenario::preset("consistent").unwrap();
    scenario.set("run.length_m=2.0").unwrap();
    let folder =
        rowslam::run_folder::RunFolder::simulate(&scenario, 1, &BuilderOptions::default()).unwrap();
    folder.write(&dir, false).unwrap();
    let e = folder.write(&dir, false).unwrap_err().to_string();
    assert!(e.contains("exists") && e.contains("--force"), "{e}");
    // A result written beside the graph is part of a run folder: replaced with it.
    std::fs::write(dir.join("joint.result.json"), "{}").unwrap();
    folder.write(&dir, true).unwrap();
    assert!(dir.join("graph.json").exists() && !dir.join("joint.result.json").exists());
    // Anything else means this is not a run folder: --force refuses and keeps it.
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let e = folder.write(&dir, true).unwrap_err().to_string();
    assert!(
        e.contains("not a run folder") && e.contains("notes.txt"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "mine"
    );
    // A plain file is never replaced.
    let file = dir.join("graph.json");
    let e = folder.write(&file, true).unwrap_err().to_string();
    assert!(e.contains("not a folder"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
    let leftovers: Vec<_> = std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .contains(&format!("rowslam-run-folder-{}.", std::process::id()))
        })
        .collect();
    assert!(leftovers.is_empty(), "staging folders left behind");
}

/// In the consistent preset every measurement is drawn from the Gaussian its record
/// reports, so at the optimum the whitened residuals of the kinds that the unknowns
/// barely absorb have unit variance, and the whole cost is χ² with m − n degrees
/// of freedom (the SfM distances are the one kind not drawn from a Gaussian).
#[test]
fn the_consistent_preset_fits_its_noise_models() {
    let r = sim("consistent", 3, 20.0, &[]);
    let (file, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    let mut selection = GraphSelection::default();
    for kind in [
        rowslam::graph::FactorKind::StalkDetection,
        rowslam::graph::FactorKind::SfmDistance,
    ] {
        selection.kernels.push((kind, None));
    }
    let map = run(
        &file,
        "graph.json",
        Config::Joint,
        &selection,
        &SolverOptions::default(),
        false,
    )
    .unwrap();
    let residuals = |kind: &str| -> usize {
        file.factors
            .iter()
            .filter(|f| f.kind == kind)
            .map(|f| f.sigmas.len())
            .sum()
    };
    for kind in ["ground_plane", "corn_line"] {
        let chi2 = 2.0 * map.cost_by_kind[kind] / residuals(kind) as f64;
        assert!((0.85..1.15).contains(&chi2), "{kind}: 2F/m = {chi2}");
    }
    let m: usize = file.factors.iter().map(|f| f.sigmas.len()).sum();
    let n: usize = file
        .variables
        .iter()
        .map(|v| match v.value {
            rowslam::graph::io::graph_file::ValueRecord::SE3 { .. } => 6,
            _ => 3,
        })
        .sum();
    let total: f64 = map.cost_by_kind.values().sum();
    let ratio = 2.0 * total / (m - n) as f64;
    assert!((0.8..1.25).contains(&ratio), "2F/(m − n) = {ratio}");
}

/// With the camera mountings as variables (held by their priors), the joint solve
/// still lands on the truth, and the mountings stay within their prior's reach.
#[test]
fn extrinsic_refinement_keeps_the_map() {
    let r = sim("conventional", 6, 8.0, &[]);
    let options = BuilderOptions {
        refine_extrinsics: true,
        ..BuilderOptions::default()
    };
    let (file, _) = build_graph(&r.measurements, &options).unwrap();
    assert!(file.factors.iter().any(|f| f.kind == "extrinsic_prior"));
    assert!(file
        .factors
        .iter()
        .any(|f| f.kind == "stalk_detection" && f.keys[1] == "e1"));
    let back = GraphFile::parse(&serde_json::to_string(&file).unwrap(), "graph.json").unwrap();
    let joint = solve(&back, Config::Joint);
    let paper = solve(&back, Config::Paper);
    let (pj, jj) = (
        evaluate(&paper, &back, &r.truth).unwrap(),
        evaluate(&joint, &back, &r.truth).unwrap(),
    );
    let (plain, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    let jp = evaluate(&solve(&plain, Config::Joint), &plain, &r.truth).unwrap();
    println!("paper {pj:?}\nrefined {jj:?}\nfixed {jp:?}");
    assert!(jj.abs_rmse_cm < 0.7 * pj.abs_rmse_cm && jj.eps1_cm < pj.eps1_cm);
    assert!(
        (jj.abs_rmse_cm - jp.abs_rmse_cm).abs() < 1.0,
        "refining moved the map by more than 1 cm RMSE"
    );
}

/// The joint configuration needs only the graph's own initial values: a graph with
/// no SfM distances (so no paper estimate) still solves, and each stalk's ε2 point
/// comes from the rays' nearest points on its axis.
#[test]
fn joint_runs_without_the_paper_estimate() {
    let r = sim("conventional", 8, 6.0, &[]);
    let (mut file, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    let with_paper = solve(&file, Config::Joint);
    file.factors.retain(|f| f.kind != "sfm_distance");
    let e = run(
        &file,
        "graph.json",
        Config::Paper,
        &GraphSelection::default(),
        &SolverOptions::default(),
        false,
    )
    .unwrap_err();
    assert!(e.to_string().contains("SfM"), "{e}");
    let joint = solve(&file, Config::Joint);
    assert!(joint.solve.as_ref().unwrap().usable);
    let m = evaluate(&joint, &file, &r.truth).unwrap();
    let m_paper_heights = evaluate(&with_paper, &file, &r.truth).unwrap();
    println!("{m:?}\n{m_paper_heights:?}");
    assert!(m.abs_rmse_cm < 5.0 && m.recall > 0.9, "{m:?}");
    // Both ways of finding the height put the ε2 point where the boxes are.
    assert!(m.eps2_u_px < 1.2 * m_paper_heights.eps2_u_px + 1.0, "{m:?}");
}

/// The Schur path (stalks eliminated) reaches the joint optimum of plain Cholesky
/// on a corn row, with the same stalks.
#[test]
fn schur_and_cholesky_agree_on_a_corn_row() {
    let r = sim("conventional", 6, 12.0, &[]);
    let (file, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    let solve_with = |linear_solver| {
        solve_joint(
            &file,
            &SolverOptions {
                linear_solver,
                ..SolverOptions::default()
            },
        )
    };
    let chol = solve_with(rowslam::solvers::LinearSolverKind::Cholesky);
    let schur = solve_with(rowslam::solvers::LinearSolverKind::Schur);
    assert_same_optimum(&chol, &schur, 1e-6, 1e-4);
}

/// The carried stalk retraction (the joint default) changes LM's path, not the
/// problem: every stalk gets a host keyframe among the poses that see it, and
/// both retractions, run to convergence, end at the same optimum (on the
/// Cholesky and the Schur path).
#[test]
fn carried_and_plain_stalk_retractions_reach_the_same_optimum() {
    use rowslam::graph::Value;
    use rowslam::solvers::carried::choose_hosts;
    use rowslam::solvers::LinearSolverKind;
    use std::collections::BTreeSet;

    let r = sim("conventional", 6, 12.0, &[]);
    let (file, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    let graph = file.to_graph(&GraphSelection::default()).unwrap();
    let values = file.values().unwrap();
    let hosts = choose_hosts(&graph, &values, &BTreeSet::new());
    let mut stalks = 0;
    for (k, v) in values.iter() {
        if !matches!(v, Value::Point3(_)) {
            continue;
        }
        stalks += 1;
        let host = hosts[&k];
        let sees = graph.entries().iter().any(|e| {
            let keys = e.factor.keys();
            keys.contains(&k) && keys.contains(&host)
        });
        assert!(host.letter() == 'x' && sees, "{k}: {host}");
    }
    assert!(stalks > 20 && hosts.len() == stalks);

    let solve_with = |carry_points, linear_solver| {
        solve_joint(
            &file,
            &SolverOptions {
                carry_points,
                linear_solver,
                relative_tolerance: 1e-12,
                ..SolverOptions::default()
            },
        )
    };
    let plain = solve_with(false, LinearSolverKind::Cholesky);
    for linear in [LinearSolverKind::Cholesky, LinearSolverKind::Schur] {
        let carried = solve_with(true, linear);
        assert!(carried.solve.as_ref().unwrap().usable);
        assert_same_optimum(&plain, &carried, 1e-8, 1e-5);
    }
}

/// Inner iterations (every stalk re-minimized alone after each step) change the
/// path, not the optimum, and on a row that the joint step alone takes a dozen
/// iterations over they take fewer.
#[test]
fn inner_iterations_reach_the_same_optimum_in_fewer_steps() {
    let r = sim("conventional", 4, 30.0, &[]);
    let (file, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    let solve_with = |inner_iterations, relative_tolerance| {
        solve_joint(
            &file,
            &SolverOptions {
                inner_iterations,
                relative_tolerance,
                ..rowslam::mapping::joint_solver_options()
            },
        )
    };
    let (with, without) = (solve_with(true, 1e-12), solve_with(false, 1e-12));
    assert_same_optimum(&with, &without, 1e-8, 1e-5);
    let iterations = |m: &MapResult| m.solve.as_ref().unwrap().iterations;
    let (with, without) = (solve_with(true, 1e-6), solve_with(false, 1e-6));
    assert!(
        iterations(&with) < iterations(&without),
        "{} vs {}",
        iterations(&with),
        iterations(&without)
    );
}

/// Covariances of a consistent run: every stalk gets one, positive definite and
/// of centimetre size, and the result file keeps them for eval.
#[test]
fn joint_covariances_cover_every_stalk() {
    let r = sim("consistent", 2, 10.0, &[]);
    let (file, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    let map = run(
        &file,
        "graph.json",
        Config::Joint,
        &GraphSelection::default(),
        &SolverOptions::default(),
        true,
    )
    .unwrap();
    assert!(map.covariance_error.is_none(), "{:?}", map.covariance_error);
    assert!(!map.stalks.is_empty());
    for s in &map.stalks {
        let c = s.covariance.unwrap();
        let m = nalgebra::Matrix3::from_fn(|i, j| c[i][j]);
        assert!(m.cholesky().is_some(), "{}: {m}", s.key);
        let sigma = s.sigma().unwrap();
        assert!(
            sigma.iter().all(|v| *v > 1e-4 && *v < 0.2),
            "{}: {sigma:?}",
            s.key
        );
    }
    assert!(map.covariances.keys().any(|k| k.starts_with('x')));
    let m = evaluate(&map, &file, &r.truth).unwrap();
    assert_eq!(m.nees_stalks, m.matched);
    assert!(m.nees_mean > 0.5 && m.nees_mean < 10.0, "{}", m.nees_mean);
}

/// With the odometry's scale as a variable, the joint solve estimates the
/// simulated 1.5 % scale error (the odometry reads 1.015 × the true distance, so
/// k0 ≈ 1/1.015 − 1) from the headland GNSS fixes and the planes.
#[test]
fn the_odometry_scale_variable_recovers_the_scale_error() {
    let r = sim(
        "conventional",
        3,
        20.0,
        &["odometry.scale_random_walk_per_sqrt_m=0.0"],
    );
    let options = BuilderOptions {
        odometry_scale_sigma: Some(0.03),
        ..BuilderOptions::default()
    };
    let (file, _) = build_graph(&r.measurements, &options).unwrap();
    let map = solve(&file, Config::Joint);
    let k0 = map.scalars["k0"];
    let expected = 1.0 / 1.015 - 1.0;
    assert!(
        (k0 - expected).abs() < 0.006,
        "k0 = {k0}, expected ≈ {expected}"
    );
    let bad = BuilderOptions {
        odometry_scale_sigma: Some(0.0),
        ..BuilderOptions::default()
    };
    assert!(matches!(
        build_graph(&r.measurements, &bad),
        Err(BuildError::BadOptions(_))
    ));
}

/// truth.json's odometry scale error is the simulated one: the odometry reads
/// 1.015 × the true distance, so its path is 1.5 % long.
#[test]
fn the_truth_records_the_odometry_scale_error() {
    let r = sim(
        "conventional",
        3,
        20.0,
        &["odometry.scale_random_walk_per_sqrt_m=0.0"],
    );
    let e = r.truth.odometry_scale_error.unwrap();
    assert!((e.abs() - 0.015).abs() < 0.002, "{e}");
}

/// Without GNSS after the first fix, on the preset where nothing is unmodelled
/// (both rows seen, their spacing known, so the scale is observable), the joint
/// solve keeps the odometry's scale: the SfM distances are the stems' axes', not
/// their facing surface's, and the cut boxes are centred by their own width.
/// Before, the row came out 2.4 % short here.
#[test]
fn without_gnss_the_consistent_row_keeps_its_scale() {
    let r = sim("consistent", 2, 30.0, &["gnss.rate_hz=0.001"]);
    let (file, _) = build_graph(&r.measurements, &BuilderOptions::default()).unwrap();
    let map = solve(&file, Config::Joint);
    assert!(
        map.scalars.contains_key("k0"),
        "the scale is a variable here"
    );
    let m = evaluate(&map, &file, &r.truth).unwrap();
    let (estimate, truth) = (m.odometry_scale.unwrap(), m.odometry_scale_true.unwrap());
    assert!(
        (estimate - truth).abs() < 0.01,
        "odometry scale {estimate:+.4} vs true {truth:+.4}"
    );
    assert!(m.eps1_cm < 0.3, "ε1 {} cm", m.eps1_cm);
}

/// One side camera and no GNSS after the first fix: nothing but the odometry
/// measures distance along the row, so the builder keeps its scale; with the
/// headland fixes the scale is a variable.
#[test]
fn the_scale_is_a_variable_only_where_the_run_can_tell_it() {
    let alone = sim("conventional", 2, 20.0, &["gnss.rate_hz=0.001"]);
    let (file, _) = build_graph(&alone.measurements, &BuilderOptions::default()).unwrap();
    assert!(!file.variables.iter().any(|v| v.key == "k0"));
    let map = solve(&file, Config::Joint);
    let m = evaluate(&map, &file, &alone.truth).unwrap();
    assert_eq!(m.odometry_scale, None);
    let fixed = sim("conventional", 2, 20.0, &[]);
    let (file, _) = build_graph(&fixed.measurements, &BuilderOptions::default()).unwrap();
    assert!(file.variables.iter().any(|v| v.key == "k0"));
}

/// A row bending at ≈ 53 m radius gets plane segments about half as long as a
/// straight one (≈ 2.5 m against 5 m) from the same builder options.
#[test]
fn plane_segments_follow_a_bending_row() {
    let segments = |sets: &[&str]| {
        let r = sim("conventional", 1, 30.0, sets);
        build_graph(&r.measurements, &BuilderOptions::default())
            .unwrap()
            .1
            .segments as f64
    };
    let straight = segments(&["field.curvature_amplitude_m=0.0"]);
    let bending = segments(&["field.curvature_amplitude_m=0.3"]);
    assert!(bending >= 1.6 * straight, "{bending} vs {straight}");
    let fixed = {
        let r = sim(
            "conventional",
            1,
            30.0,
            &["field.curvature_amplitude_m=0.3"],
        );
        let options = BuilderOptions {
            segments_follow_bend: false,
            ..BuilderOptions::default()
        };
        build_graph(&r.measurements, &options).unwrap().1.segments as f64
    };
    assert!((fixed - straight).abs() <= 1.0, "{fixed} vs {straight}");
}
