//! Bundle adjustment: the Snavely reprojection factor against numerical
//! derivatives, the BAL reader's errors, the Schur path against plain Cholesky,
//! and (when ../shared is beside the clone) the published Ceres costs.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rowslam::graph::factors::SnavelyReprojectionFactor;
use rowslam::graph::io::bal::{camera_key, point_key, BalProblem};
use rowslam::graph::testing::{analytic_jacobian, numerical_jacobian};
use rowslam::graph::{Key, SnavelyCamera, Value, SE3, SO3};
use rowslam::solvers::{optimize, LinearSolverKind, SolverOptions};

fn random_camera(rng: &mut ChaCha8Rng) -> SnavelyCamera {
    let w = Vector3::from_fn(|_, _| rng.random_range(-0.3..0.3));
    SnavelyCamera {
        camera_from_world: SE3::new(
            SO3::exp(&w),
            Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ),
        ),
        focal: rng.random_range(400.0..600.0),
        k1: rng.random_range(-0.2..0.2),
        k2: rng.random_range(-0.05..0.05),
    }
}

/// A point 4–8 m in front of `camera` (BAL cameras look down −z).
fn point_in_front(rng: &mut ChaCha8Rng, camera: &SnavelyCamera) -> Vector3<f64> {
    let in_camera = Vector3::new(
        rng.random_range(-1.5..1.5),
        rng.random_range(-1.5..1.5),
        -rng.random_range(4.0..8.0),
    );
    camera
        .camera_from_world
        .inverse()
        .transform_point(&in_camera)
}

#[test]
fn reprojection_jacobian_matches_numerical() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..200 {
        let cam = random_camera(&mut rng);
        let x = point_in_front(&mut rng, &cam);
        let pixel = cam.project(&x).unwrap() + Vector2::new(3.0, -2.0);
        let f = SnavelyReprojectionFactor::new(camera_key(0).key(), point_key(0).key(), pixel);
        let values = [Value::SnavelyCamera(cam), Value::Point3(x)];
        let (r, j) = analytic_jacobian(&f, &values);
        assert!((r - Vector2::new(-3.0, 2.0)).norm() < 1e-9);
        let num = numerical_jacobian(&f, &values, 1e-6);
        let err = (&j - &num).amax() / (1.0 + num.amax());
        assert!(err < 1e-6, "relative Jacobian error {err}\n{j}\n{num}");
    }
}

/// Writes a BAL text problem: `cams` cameras, `points` points each seen by 3–5
/// cameras with pixel noise `sigma`, initial values perturbed.
fn synthetic_bal(seed: u64, cams: usize, points: usize, sigma: f64) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let cameras: Vec<SnavelyCamera> = (0..cams).map(|_| random_camera(&mut rng)).collect();
    let noise = Normal::new(0.0, sigma).unwrap();
    let mut obs = String::new();
    let mut count = 0;
    let mut xs = Vec::new();
    for j in 0..points {
        let home = j % cams;
        let x = point_in_front(&mut rng, &cameras[home]);
        let seen: BTreeSet<usize> = (0..rng.random_range(3..=5))
            .map(|k| (home + k) % cams)
            .collect();
        for &i in &seen {
            let Some(p) = cameras[i].project(&x) else {
                continue;
            };
            let _ = writeln!(
                obs,
                "{i} {j} {} {}",
                p.x + noise.sample(&mut rng),
                p.y + noise.sample(&mut rng)
            );
            count += 1;
        }
        xs.push(x);
    }
    let mut s = format!("{cams} {points} {count}\n{obs}");
    for c in &cameras {
        let w = c.camera_from_world.rotation.log();
        let t = c.camera_from_world.translation;
        let jitter = |rng: &mut ChaCha8Rng, v: f64, size: f64| v + rng.random_range(-size..size);
        for v in [w.x, w.y, w.z] {
            let _ = writeln!(s, "{}", jitter(&mut rng, v, 0.01));
        }
        for v in [t.x, t.y, t.z] {
            let _ = writeln!(s, "{}", jitter(&mut rng, v, 0.05));
        }
        let _ = writeln!(s, "{}\n{}\n{}", jitter(&mut rng, c.focal, 5.0), c.k1, c.k2);
    }
    for x in &xs {
        for v in x.iter() {
            let _ = writeln!(s, "{}", v + rng.random_range(-0.05..0.05));
        }
    }
    s
}

fn marquardt(linear: LinearSolverKind) -> SolverOptions {
    SolverOptions {
        damping: rowslam::solvers::Damping::Marquardt,
        initial_lambda: 1e-4,
        linear_solver: linear,
        ..Default::default()
    }
}

#[test]
fn schur_and_cholesky_reach_the_same_bundle_adjustment() {
    let text = synthetic_bal(3, 8, 300, 0.5);
    let problem = BalProblem::parse(Path::new("synthetic.txt"), &text).unwrap();
    let graph = problem.graph();
    let initial = problem.values();
    // The cost as the BAL convention defines it, computed without the factor code.
    let by_hand: f64 = problem
        .observations
        .iter()
        .map(|o| {
            let p = problem.cameras[o.camera]
                .project(&problem.points[o.point])
                .unwrap();
            0.5 * (p - o.pixel).norm_squared()
        })
        .sum();
    let initial_cost = graph.cost(&initial).unwrap();
    assert!((initial_cost - by_hand).abs() < 1e-9 * by_hand);

    let fixed = BTreeSet::new();
    let schur = optimize(
        &graph,
        &initial,
        &fixed,
        &marquardt(LinearSolverKind::Schur),
    )
    .unwrap();
    let chol = optimize(
        &graph,
        &initial,
        &fixed,
        &marquardt(LinearSolverKind::Cholesky),
    )
    .unwrap();
    assert_eq!(schur.report.landmarks_eliminated, 300);
    assert_eq!(schur.report.reduced_unknowns, 8 * 9);
    assert!(schur.report.termination.is_converged(), "{}", schur.report);
    // 0.5 px noise: at the optimum about ½·σ²·(2·observations − unknowns).
    let obs = problem.observations.len() as f64;
    let expected = 0.5 * 0.25 * (2.0 * obs - (8.0 * 9.0 + 900.0));
    let (a, b) = (schur.report.final_cost, chol.report.final_cost);
    assert!(
        a < 1.5 * expected && a > 0.5 * expected,
        "cost {a}, expected ≈ {expected}"
    );
    assert!((a - b).abs() <= 1e-6 * a, "schur {a} vs cholesky {b}");
    // The same estimate, point by point.
    for j in 0..problem.points.len() {
        let k: Key = point_key(j).key();
        let (Some(Value::Point3(p)), Some(Value::Point3(q))) =
            (schur.values.value(k), chol.values.value(k))
        else {
            panic!("point {j} missing")
        };
        assert!((p - q).norm() < 1e-4, "point {j}: {p} vs {q}");
    }
}

#[test]
fn bad_bal_files_are_named_errors() {
    let cases = [
        ("", "file ends where the camera count was expected"),
        ("1 1 1\n0 0 1.0\n", "file ends where observation y"),
        ("1 1 1\n0 5 1 1\n", "point index 5 is out of range"),
        ("1 1 1\n0 0 1 x\n", "'x' is not a finite number"),
        (
            "2 1 1\n0 0 1 1\n1 2 3 4 5 6 7 8 9\n",
            "file ends where camera parameter",
        ),
        (
            "1 1 1\n0 0 1 1\n0 0 0 0 0 0 1 0 0\n1 2 3 4\n",
            "unexpected '4'",
        ),
        ("0 1 1\n", "at least one camera"),
        // Huge counts reserve nothing they cannot fill: the file just ends.
        ("1 1 4000000000\n0 0 1 1\n", "file ends where camera index"),
        ("1 1 18446744073709551614\n", "file ends where camera index"),
        (
            "18446744073709551614 1 1\n0 0 1 1\n",
            "file ends where camera parameter",
        ),
    ];
    for (text, message) in cases {
        let err = BalProblem::parse(Path::new("broken.txt"), text)
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("broken.txt:"), "{err}");
        assert!(err.contains(message), "{err:?} lacks {message:?}");
    }
    let missing = BalProblem::read(Path::new("no/such/problem.txt"))
        .unwrap_err()
        .to_string();
    assert!(missing.starts_with("no/such/problem.txt:"), "{missing}");
}

/// The published Ceres optima (../shared/bench/README.md) are reached with the
/// Schur path; skipped when the data is not beside the clone.
#[test]
fn real_bal_problem_reaches_the_ceres_cost() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/bal/problem-21-11315-pre.txt");
    if !path.exists() {
        eprintln!("skipped: {} not found", path.display());
        return;
    }
    let problem = BalProblem::read(&path).unwrap();
    let solution = optimize(
        &problem.graph(),
        &problem.values(),
        &BTreeSet::new(),
        &marquardt(LinearSolverKind::Schur),
    )
    .unwrap();
    let ceres = 30378.65;
    assert!(
        solution.report.final_cost <= ceres * (1.0 + 1e-6),
        "{}",
        solution.report
    );
    // Written back in BAL format and read again, the cost is unchanged.
    let again = BalProblem::parse(&path, &problem.to_bal_string(&solution.values)).unwrap();
    let cost = again.graph().cost(&again.values()).unwrap();
    assert!((cost - solution.report.final_cost).abs() < 1e-6 * cost);
}

/// A step cap on the points: no step moves a point farther than the cap, and the
/// solve still reaches the uncapped optimum (in more iterations).
#[test]
fn capped_point_steps_reach_the_same_optimum() {
    let text = synthetic_bal(5, 6, 120, 0.5);
    let problem = BalProblem::parse(Path::new("synthetic.txt"), &text).unwrap();
    let (graph, initial) = (problem.graph(), problem.values());
    let free = optimize(
        &graph,
        &initial,
        &BTreeSet::new(),
        &marquardt(LinearSolverKind::Schur),
    )
    .unwrap();
    let capped_options = SolverOptions {
        max_point_step: Some(0.005),
        ..marquardt(LinearSolverKind::Schur)
    };
    let capped = optimize(&graph, &initial, &BTreeSet::new(), &capped_options).unwrap();
    let (a, b) = (free.report.final_cost, capped.report.final_cost);
    assert!((a - b).abs() <= 1e-4 * a, "free {a}, capped {b}");
    assert!(capped.report.iterations > free.report.iterations);
    // The first accepted step moved no point more than the cap.
    let first = optimize(
        &graph,
        &initial,
        &BTreeSet::new(),
        &SolverOptions {
            max_iterations: 1,
            ..capped_options
        },
    )
    .unwrap();
    for j in 0..problem.points.len() {
        let k = point_key(j).key();
        let (Some(Value::Point3(p)), Some(Value::Point3(q))) =
            (initial.value(k), first.values.value(k))
        else {
            panic!()
        };
        assert!(
            (p - q).norm() <= 0.005 + 1e-12,
            "point {j} moved {}",
            (p - q).norm()
        );
    }
    assert!(SolverOptions {
        max_point_step: Some(0.0),
        ..Default::default()
    }
    .validate()
    .is_err());
}

/// Inner iterations with the cameras held finish every point alone: each lands
/// where LM over the points only (cameras fixed) puts it, and a pass reports the
/// graph's own cost before and after (every factor here sees one point). A whole
/// solve with them reaches the optimum of a solve without.
#[test]
fn inner_iterations_finish_each_point_alone() {
    use rowslam::solvers::inner_iterations::InnerIterations;
    let text = synthetic_bal(7, 6, 120, 0.5);
    let problem = BalProblem::parse(Path::new("synthetic.txt"), &text).unwrap();
    let (graph, initial) = (problem.graph(), problem.values());
    let cameras: BTreeSet<Key> = (0..6).map(|i| camera_key(i).key()).collect();
    let points_only = optimize(
        &graph,
        &initial,
        &cameras,
        &SolverOptions {
            relative_tolerance: 1e-14,
            absolute_tolerance: 1e-14,
            ..marquardt(LinearSolverKind::Cholesky)
        },
    )
    .unwrap();

    let keys: Vec<Key> = initial.keys().collect();
    let mut state: Vec<Value> = initial.iter().map(|(_, v)| *v).collect();
    let mut inner =
        InnerIterations::new(&graph, &keys, &state, |i| !cameras.contains(&keys[i]), None);
    assert_eq!(inner.len(), 120);
    let mut cost = graph.cost(&initial).unwrap();
    for _ in 0..10 {
        let pass = inner.run(&graph, &mut state);
        let mut values = initial.clone();
        for (k, v) in keys.iter().zip(&state) {
            values.insert_value(*k, *v);
        }
        let after = graph.cost(&values).unwrap();
        assert!(
            (pass.before - cost).abs() <= 1e-9 * cost,
            "{} vs {cost}",
            pass.before
        );
        assert!(
            (pass.after - after).abs() <= 1e-9 * after,
            "{} vs {after}",
            pass.after
        );
        assert!(after <= cost);
        cost = after;
    }
    let reference = points_only.report.final_cost;
    assert!(
        (cost - reference).abs() <= 1e-9 * reference,
        "{cost} vs {reference}"
    );
    for (k, v) in keys.iter().zip(&state) {
        let (Value::Point3(p), Some(Value::Point3(q))) = (v, points_only.values.value(*k)) else {
            continue;
        };
        // 1e-4: a point seen from nearly one direction is flat along its ray.
        assert!((p - q).norm() < 1e-4, "{k}: {p} vs {q}");
    }

    // With a cap, no point moves farther than it in one pass.
    let start: Vec<Value> = initial.iter().map(|(_, v)| *v).collect();
    let mut capped = start.clone();
    InnerIterations::new(
        &graph,
        &keys,
        &start,
        |i| !cameras.contains(&keys[i]),
        Some(1e-3),
    )
    .run(&graph, &mut capped);
    let mut moved = 0.0f64;
    for (a, b) in start.iter().zip(&capped) {
        if let (Value::Point3(p), Value::Point3(q)) = (a, b) {
            moved = moved.max((p - q).norm());
        }
    }
    assert!(moved <= 1e-3 + 1e-12 && moved > 0.9e-3, "moved {moved}");

    let with = |inner_iterations| {
        optimize(
            &graph,
            &initial,
            &BTreeSet::new(),
            &SolverOptions {
                inner_iterations,
                ..marquardt(LinearSolverKind::Schur)
            },
        )
        .unwrap()
        .report
    };
    let (a, b) = (with(true), with(false));
    assert!(a.termination.is_converged(), "{a}");
    assert!(
        (a.final_cost - b.final_cost).abs() <= 1e-6 * b.final_cost,
        "with {} without {}",
        a.final_cost,
        b.final_cost
    );
}
