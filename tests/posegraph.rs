//! Pose-graph solves checked against independent truth: GTSAM's costs on real
//! benchmark files and on tiny files it scored, exact recovery of noise-free
//! synthetic graphs, and the errors a user gets for bad input.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{DMatrix, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rowslam::graph::factors::{BetweenSE2, BetweenSE3, PriorSE3};
use rowslam::graph::io::g2o::{vertex_key, G2oProblem};
use rowslam::graph::key::{x2, X};
use rowslam::graph::{FactorGraph, FactorKind, NoiseModel, Values, SE2, SE3, SO3};
use rowslam::solvers::initialization::chordal_initialization;
use rowslam::solvers::{optimize, Method, SolverError, SolverOptions};

fn dataset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("datasets/posegraph")
        .join(name)
}

fn test_data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn reference(name: &str, field: &str) -> f64 {
    let text = std::fs::read_to_string(dataset("reference_costs.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json[name][field].as_f64().unwrap()
}

fn solve_file(path: &Path, chordal: bool) -> (G2oProblem, rowslam::solvers::Solution) {
    let problem = G2oProblem::read(path).unwrap();
    let graph = problem.graph().unwrap();
    let mut initial = problem.initial_values().unwrap();
    if chordal {
        initial = chordal_initialization(&problem, &initial).unwrap();
    }
    let fixed: BTreeSet<_> = problem.gauge_keys().into_iter().collect();
    let solution = optimize(&graph, &initial, &fixed, &SolverOptions::default()).unwrap();
    (problem, solution)
}

#[test]
fn costs_follow_gtsams_convention_on_files_it_scored() {
    for (file, gtsam) in [
        ("se3_full_information.g2o", 22.435681712058948),
        ("se2_full_information.g2o", 13.81674501392007),
        ("indefinite_information.g2o", 1143097.2634342527),
    ] {
        let problem = G2oProblem::read(test_data(file)).unwrap();
        let cost = problem
            .graph()
            .unwrap()
            .cost(&problem.file_values())
            .unwrap();
        assert!(
            (cost - gtsam).abs() <= 1e-12 * gtsam,
            "{file}: {cost} vs GTSAM {gtsam}"
        );
    }
    let problem = G2oProblem::read(test_data("indefinite_information.g2o")).unwrap();
    assert_eq!(problem.indefinite_edges(), vec![3]);
}

/// Three real files (intel, MIT, CSAIL) and one synthetic, from the file's guess:
/// the final cost equals GTSAM 4.3 LM's to 1e-6 relative. MIT's solve passes over
/// a λ whose step would have repeated a rejected one, and still lands there.
#[test]
fn real_files_reach_gtsams_costs() {
    for name in ["intel.g2o", "MIT.g2o", "CSAIL.g2o", "smallGrid3D.g2o"] {
        let (_, solution) = solve_file(&dataset(name), false);
        if name == "MIT.g2o" {
            assert!(solution.report.skipped_trials >= 1, "{}", solution.report);
        }
        let gtsam = reference(name, "gtsam_lm");
        let cost = solution.report.final_cost;
        assert!(
            solution.report.is_usable(),
            "{name}: {}",
            solution.report.termination
        );
        assert!(
            cost <= gtsam * (1.0 + 1e-6),
            "{name}: {cost} > GTSAM {gtsam}"
        );
        assert!(
            cost >= gtsam * (1.0 - 1e-6),
            "{name}: {cost} suspiciously below GTSAM {gtsam}"
        );
    }
}

/// MIT's file guess leads to the local minimum 385.12; the chordal start finds a
/// far lower one, and never a higher one on the other shipped files.
#[test]
fn chordal_start_is_never_worse_on_shipped_files() {
    for name in [
        "intel.g2o",
        "MIT.g2o",
        "CSAIL.g2o",
        "smallGrid3D.g2o",
        "tinyGrid3D.g2o",
    ] {
        let (_, from_file) = solve_file(&dataset(name), false);
        let (_, chordal) = solve_file(&dataset(name), true);
        let (a, b) = (from_file.report.final_cost, chordal.report.final_cost);
        assert!(b <= a * (1.0 + 1e-9), "{name}: chordal {b} > file {a}");
    }
    let (_, mit) = solve_file(&dataset("MIT.g2o"), true);
    assert!(
        mit.report.final_cost < 262.66,
        "MIT from chordal: {}",
        mit.report.final_cost
    );
}

fn random_rotation(rng: &mut ChaCha8Rng) -> SO3 {
    SO3::exp(&Vector3::new(
        rng.random_range(-3.0..3.0),
        rng.random_range(-3.0..3.0),
        rng.random_range(-3.0..3.0),
    ))
}

/// Noise-free graphs with arbitrary rotations and loop closures: the chordal start
/// alone recovers the truth (cost ~0), whatever the file's guess was.
#[test]
fn chordal_initialization_recovers_noise_free_graphs() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = 40;
    let truth3: Vec<SE3> = (0..n)
        .map(|i| {
            let t = Vector3::new(
                rng.random_range(-20.0..20.0),
                rng.random_range(-20.0..20.0),
                i as f64 * 0.3,
            );
            SE3::new(random_rotation(&mut rng), t)
        })
        .collect();
    let truth2: Vec<SE2> = (0..n)
        .map(|_| {
            SE2::new(
                rng.random_range(-20.0..20.0),
                rng.random_range(-20.0..20.0),
                rng.random_range(-3.1..3.1),
            )
        })
        .collect();
    let mut text3 = String::new();
    let mut text2 = String::new();
    for i in 0..n {
        // A useless guess: identity everywhere but the anchor.
        let (t, q) = if i == 0 {
            (truth3[0].translation, truth3[0].rotation.to_quaternion())
        } else {
            (Vector3::zeros(), [1.0, 0.0, 0.0, 0.0])
        };
        text3.push_str(&format!(
            "VERTEX_SE3:QUAT {i} {} {} {} {} {} {} {}\n",
            t.x, t.y, t.z, q[1], q[2], q[3], q[0]
        ));
        let p = if i == 0 { truth2[0] } else { SE2::identity() };
        text2.push_str(&format!(
            "VERTEX_SE2 {i} {} {} {}\n",
            p.translation.x,
            p.translation.y,
            p.theta()
        ));
    }
    let mut edges = Vec::new();
    for i in 0..n - 1 {
        edges.push((i, i + 1));
    }
    for _ in 0..30 {
        let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
        if a != b {
            edges.push((a, b));
        }
    }
    for (a, b) in edges {
        let z = truth3[a].between(&truth3[b]);
        let q = z.rotation.to_quaternion();
        let t = z.translation;
        text3.push_str(&format!(
            "EDGE_SE3:QUAT {a} {b} {} {} {} {} {} {} {} 100 0 0 0 0 0 100 0 0 0 0 100 0 0 0 400 0 0 400 0 400\n",
            t.x, t.y, t.z, q[1], q[2], q[3], q[0]
        ));
        let z2 = truth2[a].between(&truth2[b]);
        text2.push_str(&format!(
            "EDGE_SE2 {a} {b} {} {} {} 100 0 0 100 0 400\n",
            z2.translation.x,
            z2.translation.y,
            z2.theta()
        ));
    }
    let p3 = G2oProblem::parse(Path::new("synthetic3.g2o"), &text3).unwrap();
    let init3 = chordal_initialization(&p3, &p3.file_values()).unwrap();
    assert!(p3.graph().unwrap().cost(&init3).unwrap() < 1e-12);
    for (i, truth) in truth3.iter().enumerate() {
        let Some(rowslam::graph::Value::SE3(est)) = init3.value(vertex_key(i as u64)) else {
            panic!()
        };
        assert!(truth.between(est).log().amax() < 1e-8, "pose {i}");
    }
    let p2 = G2oProblem::parse(Path::new("synthetic2.g2o"), &text2).unwrap();
    let init2 = chordal_initialization(&p2, &p2.file_values()).unwrap();
    assert!(p2.graph().unwrap().cost(&init2).unwrap() < 1e-12);
}

#[test]
fn written_results_read_back_to_the_same_cost_bit_for_bit() {
    let (problem, solution) = solve_file(&dataset("smallGrid3D.g2o"), false);
    let dir = tempdir();
    let out = dir.join("result.g2o");
    problem.write(&out, &solution.values).unwrap();
    let back = G2oProblem::read(&out).unwrap();
    let cost = problem.graph().unwrap().cost(&back.file_values()).unwrap();
    let expected = problem.graph().unwrap().cost(&solution.values).unwrap();
    assert!(
        (cost - expected).abs() <= 1e-12 * expected,
        "{cost} vs {expected}"
    );
    assert!((expected - solution.report.final_cost).abs() <= 1e-9 * expected);
}

fn tempdir() -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "rowslam-test-{}-{}",
        std::process::id(),
        rand::random::<u32>()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn two_pose_chain() -> (FactorGraph, Values) {
    let mut graph = FactorGraph::new();
    let noise = NoiseModel::isotropic(6, 0.1).unwrap();
    graph.add(
        BetweenSE3::new(X(0), X(1), SE3::identity()),
        noise.clone(),
        None,
        FactorKind::Odometry,
    );
    graph.add(
        BetweenSE3::new(X(1), X(2), SE3::identity()),
        noise,
        None,
        FactorKind::Odometry,
    );
    let mut values = Values::new();
    for i in 0..3 {
        values.insert(X(i), SE3::identity());
    }
    (graph, values)
}

/// The chain with a prior on x0.
fn anchored_chain() -> (FactorGraph, Values) {
    let (mut graph, values) = two_pose_chain();
    graph.add(
        PriorSE3::new(X(0), SE3::identity()),
        NoiseModel::unit(6),
        None,
        FactorKind::PosePrior,
    );
    (graph, values)
}

#[test]
fn a_free_gauge_is_named_before_factorizing() {
    let (graph, values) = two_pose_chain();
    let err = optimize(&graph, &values, &BTreeSet::new(), &SolverOptions::default()).unwrap_err();
    assert!(
        matches!(err, SolverError::FreeGauge { size: 3, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("x0"), "{err}");
    // Fixing one pose, or a prior, anchors it.
    let fixed: BTreeSet<_> = [X(0).key()].into_iter().collect();
    assert!(optimize(&graph, &values, &fixed, &SolverOptions::default()).is_ok());
}

#[test]
fn unconstrained_variables_are_named() {
    let (graph, mut values) = anchored_chain();
    values.insert(X(7), SE3::identity());
    let err = optimize(&graph, &values, &BTreeSet::new(), &SolverOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("x7") && err.to_string().contains("no factor"),
        "{err}"
    );

    // A pose whose only factor has no information on its yaw: rank-deficient.
    let (mut graph, mut values) = anchored_chain();
    let mut info = DMatrix::identity(6, 6);
    info[(2, 2)] = 0.0;
    let (blind, _) = NoiseModel::from_information_like_gtsam(&info).unwrap();
    graph.add(
        BetweenSE3::new(X(2), X(3), SE3::identity()),
        blind,
        None,
        FactorKind::Odometry,
    );
    values.insert(X(3), SE3::identity());
    let err = optimize(&graph, &values, &BTreeSet::new(), &SolverOptions::default()).unwrap_err();
    assert!(matches!(err, SolverError::Unconstrained { .. }), "{err}");
    assert!(
        err.to_string().contains("x3") && err.to_string().contains("1 of its 6"),
        "{err}"
    );
}

#[test]
fn non_finite_values_and_missing_values_are_named() {
    let (graph, mut values) = two_pose_chain();
    values.insert(
        X(1),
        SE3::new(SO3::identity(), Vector3::new(f64::NAN, 0.0, 0.0)),
    );
    let fixed: BTreeSet<_> = [X(0).key()].into_iter().collect();
    let err = optimize(&graph, &values, &fixed, &SolverOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("x1") && err.to_string().contains("non-finite"),
        "{err}"
    );
    // A value missing for a key a factor uses.
    let (graph, _) = two_pose_chain();
    let mut values = Values::new();
    values.insert(X(0), SE3::identity());
    let err = optimize(&graph, &values, &fixed, &SolverOptions::default()).unwrap_err();
    assert!(err.to_string().contains("x1"), "{err}");
}

#[test]
fn gauss_newton_and_lm_agree_on_a_2d_graph() {
    let path = dataset("intel.g2o");
    let problem = G2oProblem::read(&path).unwrap();
    let graph = problem.graph().unwrap();
    let fixed: BTreeSet<_> = problem.gauge_keys().into_iter().collect();
    let init = problem.initial_values().unwrap();
    let lm = optimize(&graph, &init, &fixed, &SolverOptions::default()).unwrap();
    let gn = optimize(
        &graph,
        &init,
        &fixed,
        &SolverOptions {
            method: Method::GaussNewton,
            ..Default::default()
        },
    )
    .unwrap();
    let (a, b) = (lm.report.final_cost, gn.report.final_cost);
    assert!((a - b).abs() < 1e-6 * a, "LM {a} GN {b}");
}

/// The tried steps retrace the solve: the first starts at the initial cost and
/// the last accepted one ends at the solution's cost, both recomputed from the
/// graph; accepted candidates are the cost history in order, rejected ones raised
/// the cost and are retried at the same iteration with a larger λ; gain ratios are
/// the actual over the predicted decrease. MIT.g2o from its file rejects steps.
#[test]
fn trials_retrace_the_solve() {
    let problem = G2oProblem::read(dataset("MIT.g2o")).unwrap();
    let graph = problem.graph().unwrap();
    let initial = problem.initial_values().unwrap();
    let (_, solution) = solve_file(&dataset("MIT.g2o"), false);
    let report = &solution.report;
    let trials = &report.trials;
    assert_eq!(trials.len(), report.linear_solves);
    assert!((trials[0].cost - graph.cost(&initial).unwrap()).abs() < 1e-9 * trials[0].cost);
    let accepted: Vec<_> = trials.iter().filter(|t| t.accepted).collect();
    assert_eq!(accepted.len(), report.iterations);
    let final_cost = graph.cost(&solution.values).unwrap();
    let last = accepted.last().unwrap();
    assert!((last.candidate_cost - final_cost).abs() < 1e-9 * final_cost);
    for (t, h) in accepted.iter().zip(&report.cost_history[1..]) {
        assert_eq!(t.candidate_cost, *h);
    }
    let rejected: Vec<_> = trials.iter().filter(|t| !t.accepted).collect();
    assert!(!rejected.is_empty());
    for pair in trials.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if a.accepted {
            assert_eq!(b.cost, a.candidate_cost);
            assert_eq!(b.iteration, a.iteration + 1);
        } else {
            assert!(a.candidate_cost > a.cost || !a.candidate_cost.is_finite());
            assert_eq!((b.cost, b.iteration), (a.cost, a.iteration));
            assert!(b.lambda > a.lambda);
        }
    }
    for t in trials {
        let ratio = (t.cost - t.candidate_cost) / t.predicted_decrease;
        assert!((t.gain_ratio - ratio).abs() < 1e-12 * ratio.abs().max(1.0));
        assert!(t.largest_step > 0.0 && t.largest_step <= t.step_norm);
        assert!(t.step_cosine.abs() <= 1.0 + 1e-12);
        let key = t.largest_key.as_str();
        assert!(graph.keys().iter().any(|k| k.to_string() == key), "{key}");
    }
}

// ---- the command line ----

fn rowslam(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rowslam"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn malformed_files_are_named_errors_not_panics() {
    let dir = tempdir();
    let cases = [
        (
            "short.g2o",
            "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1\n",
            "short.g2o:3",
        ),
        ("word.g2o", "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 x\n", "short"),
        ("empty.g2o", "", "no VERTEX or EDGE"),
        ("binary.g2o", "\u{0}\u{1}\u{2}", "unknown record"),
        (
            "missing.g2o",
            "VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 9 1 0 0 1 0 0 1 0 1\n",
            "vertex 9",
        ),
    ];
    for (name, text, expect) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let out = rowslam(&["g2o", "solve", path.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
        let expect = if name == "word.g2o" {
            "word.g2o:1"
        } else {
            expect
        };
        assert!(stderr.contains(expect), "{name}: {stderr}");
    }
    let out = rowslam(&["g2o", "solve", dir.join("nope.g2o").to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope.g2o"));
}

#[test]
fn one_and_two_threads_give_identical_bits() {
    let dir = tempdir();
    for name in ["smallGrid3D.g2o", "intel.g2o"] {
        let mut outputs = Vec::new();
        for threads in ["1", "2"] {
            let out_file = dir.join(format!("{name}.{threads}.g2o"));
            let out = rowslam(&[
                "g2o",
                "solve",
                dataset(name).to_str().unwrap(),
                "--threads",
                threads,
                "--json",
                "-o",
                out_file.to_str().unwrap(),
            ]);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let mut json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            // Everything but the clocks and the thread count itself must match.
            for key in ["solve_seconds", "init_seconds", "threads"] {
                json.as_object_mut().unwrap().remove(key);
            }
            let report = json["report"].as_object_mut().unwrap();
            report.retain(|k, _| !k.ends_with("_seconds") && k != "threads");
            for trial in report["trials"].as_array_mut().unwrap() {
                trial.as_object_mut().unwrap().remove("seconds");
            }
            outputs.push((json, std::fs::read(&out_file).unwrap()));
        }
        assert_eq!(outputs[0].0, outputs[1].0, "{name}: reports differ");
        assert!(outputs[0].1 == outputs[1].1, "{name}: estimates differ");
    }
}

/// `--trace` prints a header and one line per tried step, rejected ones marked.
#[test]
fn trace_prints_every_tried_step() {
    let out = rowslam(&[
        "g2o",
        "solve",
        dataset("MIT.g2o").to_str().unwrap(),
        "--trace",
        "--json",
    ]);
    assert!(out.status.success());
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let trials = json["report"]["trials"].as_array().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = stderr.lines().collect();
    assert!(
        lines[0].contains("gain") && lines[0].contains("cos prev"),
        "{stderr}"
    );
    assert_eq!(lines.len(), 1 + trials.len(), "{stderr}");
    let rejected = trials.iter().filter(|t| t["accepted"] == false).count();
    assert_eq!(
        lines.iter().filter(|l| l.ends_with("rejected")).count(),
        rejected
    );
}

/// With GTSAM installed (ROWSLAM_PYTHON names a Python that has it; .ci/run sets it),
/// the benchmark's own scorer re-computes the cost of what we wrote.
#[test]
fn gtsam_scores_the_written_results_at_the_reported_cost() {
    let Some(python) = std::env::var_os("ROWSLAM_PYTHON") else {
        eprintln!("ROWSLAM_PYTHON not set: GTSAM cross-check skipped");
        return;
    };
    let scorer = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/bench/score_g2o.py");
    assert!(
        scorer.exists(),
        "ROWSLAM_PYTHON is set but {} is missing",
        scorer.display()
    );
    let dir = tempdir();
    for name in ["intel.g2o", "MIT.g2o", "CSAIL.g2o", "smallGrid3D.g2o"] {
        let out_file = dir.join(name);
        let out = rowslam(&[
            "g2o",
            "solve",
            dataset(name).to_str().unwrap(),
            "--init",
            "chordal",
            "--json",
            "-o",
            out_file.to_str().unwrap(),
        ]);
        assert!(out.status.success());
        let ours: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let scored = Command::new(&python)
            .arg(&scorer)
            .arg(dataset(name))
            .arg(&out_file)
            .output()
            .unwrap();
        assert!(
            scored.status.success(),
            "{}",
            String::from_utf8_lossy(&scored.stderr)
        );
        let theirs: serde_json::Value = serde_json::from_slice(&scored.stdout).unwrap();
        let (a, b) = (
            ours["final_cost"].as_f64().unwrap(),
            theirs["cost"].as_f64().unwrap(),
        );
        assert!(
            (a - b).abs() <= 1e-9 * a.max(1.0),
            "{name}: ours {a}, GTSAM {b}"
        );
    }
}

/// A simulated 2-D run with 20 % gross outliers among the loop closures: with a
/// Cauchy kernel the estimate stays near the ground truth; without one it does not.
#[test]
fn robust_kernels_reject_outlier_loop_closures() {
    let n = 120u64;
    // Ground truth: a lawnmower path of rows 1 m apart.
    let truth: Vec<SE2> = (0..n)
        .map(|i| {
            let row = (i / 30) as f64;
            let along = (i % 30) as f64 * 0.5;
            let (x, th) = if (i / 30) % 2 == 0 {
                (along, 0.0)
            } else {
                (14.5 - along, std::f64::consts::PI)
            };
            SE2::new(x, row, th)
        })
        .collect();
    let sigma = [0.02, 0.02, 0.01];
    let noisy = |z: SE2, rng: &mut ChaCha8Rng| {
        let e = nalgebra::Vector3::new(
            rng.random_range(-1.0..1.0) * sigma[0],
            rng.random_range(-1.0..1.0) * sigma[1],
            rng.random_range(-1.0..1.0) * sigma[2],
        );
        z.compose(&SE2::exp(&e))
    };
    let solve = |kernel: Option<rowslam::graph::RobustKernel>, rng: &mut ChaCha8Rng| {
        let mut graph = FactorGraph::new();
        let noise = NoiseModel::diagonal(&sigma).unwrap();
        let mut initial = Values::new();
        let mut pose = truth[0];
        initial.insert(x2(0), pose);
        for i in 0..n - 1 {
            let z = noisy(truth[i as usize].between(&truth[i as usize + 1]), rng);
            graph.add(
                BetweenSE2::new(x2(i), x2(i + 1), z),
                noise.clone(),
                None,
                FactorKind::Odometry,
            );
            pose = pose.compose(&z);
            initial.insert(x2(i + 1), pose);
        }
        for k in 0..60 {
            let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
            if a == b {
                continue;
            }
            let z = if k % 5 == 0 {
                SE2::new(
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-3.0..3.0),
                )
            } else {
                noisy(truth[a as usize].between(&truth[b as usize]), rng)
            };
            graph.add(
                BetweenSE2::new(x2(a), x2(b), z),
                noise.clone(),
                kernel,
                FactorKind::LoopClosure,
            );
        }
        let fixed: BTreeSet<_> = [x2(0).key()].into_iter().collect();
        let solution = optimize(&graph, &initial, &fixed, &SolverOptions::default()).unwrap();
        let err: f64 = (0..n)
            .map(|i| {
                (solution.values.get(x2(i)).unwrap().translation - truth[i as usize].translation)
                    .norm_squared()
            })
            .sum::<f64>()
            / n as f64;
        err.sqrt()
    };
    let robust = solve(
        Some(rowslam::graph::RobustKernel::Cauchy(1.0)),
        &mut ChaCha8Rng::seed_from_u64(4),
    );
    let plain = solve(None, &mut ChaCha8Rng::seed_from_u64(4));
    eprintln!("position RMSE: robust {robust:.4} m, no kernel {plain:.4} m");
    assert!(robust < 0.1, "robust RMSE {robust} m");
    assert!(
        plain > 20.0 * robust,
        "plain {plain} m vs robust {robust} m"
    );
}

#[test]
fn a_disconnected_pose_graph_is_named_by_both_starts() {
    let text = "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nVERTEX_SE2 2 5 0 0\nVERTEX_SE2 3 6 0 0\n\
                EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\nEDGE_SE2 2 3 1 0 0 1 0 0 1 0 1\n";
    let problem = G2oProblem::parse(Path::new("two_parts.g2o"), text).unwrap();
    let err = chordal_initialization(&problem, &problem.file_values()).unwrap_err();
    assert!(
        matches!(err, SolverError::Disconnected { count: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("x2"), "{err}");
    let fixed: BTreeSet<_> = problem.gauge_keys().into_iter().collect();
    let err = optimize(
        &problem.graph().unwrap(),
        &problem.file_values(),
        &fixed,
        &SolverOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(err, SolverError::FreeGauge { size: 2, .. }),
        "{err}"
    );
}
