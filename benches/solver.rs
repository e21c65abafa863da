//! The sparse LM on the shipped pose graphs (`datasets/posegraph`) and, where
//! the public benchmark data is present, on every pose graph and BAL problem
//! under `$ROWSLAM_DATA` (default `../shared/data`): the settings of
//! `g2o solve` and `bal solve` (Schur, Marquardt), initialization included for
//! the pose graphs, file reading excluded. The side-by-side comparisons with
//! GTSAM and Ceres are `scripts/bench_posegraph.py` and `scripts/bench_bal.py`.
//!
//! ```sh
//! cargo bench --bench solver
//! cargo bench --bench solver -- intel     # one problem
//! ```

#![allow(clippy::expect_used)]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use rowslam::graph::io::bal::BalProblem;
use rowslam::graph::io::g2o::G2oProblem;
use rowslam::solvers::{optimize, Damping, LinearSolverKind, SolverOptions};

fn files(dir: &Path, ending: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(ending))
        .collect();
    out.sort();
    out
}

fn data_dir() -> PathBuf {
    std::env::var_os("ROWSLAM_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data"))
}

fn pose_graphs(c: &mut Criterion) {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/posegraph");
    let mut paths = files(&shipped, ".g2o");
    let shipped_names: BTreeSet<_> = paths
        .iter()
        .filter_map(|p| p.file_name())
        .map(|n| n.to_owned())
        .collect();
    paths.extend(
        files(&data_dir().join("posegraph"), ".g2o")
            .into_iter()
            .filter(|p| p.file_name().is_some_and(|n| !shipped_names.contains(n))),
    );
    let mut group = c.benchmark_group("g2o_solve");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500));
    for path in paths {
        let problem = G2oProblem::read(&path).expect("g2o file");
        let graph = problem.graph().expect("graph");
        let fixed: BTreeSet<_> = problem.gauge_keys().into_iter().collect();
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        group.bench_function(name, |b| {
            b.iter(|| {
                let initial = problem.initial_values().expect("initial values");
                optimize(&graph, &initial, &fixed, &SolverOptions::default()).expect("solve")
            })
        });
    }
    group.finish();
}

fn bundle_adjustment(c: &mut Criterion) {
    let paths = files(&data_dir().join("bal"), ".txt");
    if paths.is_empty() {
        eprintln!(
            "bal_solve: no BAL problems under {} (set ROWSLAM_DATA)",
            data_dir().display()
        );
        return;
    }
    let options = SolverOptions {
        damping: Damping::Marquardt,
        initial_lambda: 1e-4,
        linear_solver: LinearSolverKind::Schur,
        ..Default::default()
    };
    let mut group = c.benchmark_group("bal_solve");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(10));
    for path in paths {
        let problem = BalProblem::read(&path).expect("BAL file");
        let graph = problem.graph();
        let initial = problem.values();
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        group.bench_function(name, |b| {
            b.iter(|| optimize(&graph, &initial, &BTreeSet::new(), &options).expect("solve"))
        });
    }
    group.finish();
}

criterion_group!(benches, pose_graphs, bundle_adjustment);
criterion_main!(benches);
