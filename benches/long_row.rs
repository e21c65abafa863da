//! Field scale: the joint solve of a 30 m and a 300 m conventional row and the
//! ratio of their times. The time is what `optimize --json` reports as
//! `solve_seconds` (the LM solve from the initializer's values; simulation,
//! file I/O and covariances excluded), taken per sample with `iter_custom`.
//!
//! ```sh
//! cargo bench --bench long_row                          # seed 1
//! ROWSLAM_BENCH_SEEDS=1,2,3 cargo bench --bench long_row
//! ROWSLAM_BENCH_VARIANTS=default,no-aitken,schur cargo bench --bench long_row
//! ```
//!
//! A variant changes one joint default: `no-aitken` (no Aitken shortening),
//! `no-inner` (no inner iterations), `schur` (the Schur linear solver).
//!
//! After criterion's own lines it prints one table: per seed and row the median
//! solve time, the iterations and linear solves, ε1 and ATE against the run's
//! truth, and t(300 m) / t(30 m). The rows' solves alternate within each sample
//! round so that both see the same machine load.

#![allow(clippy::expect_used, clippy::panic)]

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use rowslam::eval::evaluate;
use rowslam::frontend::builder::BuilderOptions;
use rowslam::graph::io::{GraphFile, GraphSelection};
use rowslam::mapping::{joint_solver_options, run, Config, MapResult};
use rowslam::run_folder::RunFolder;
use rowslam::sim::{Scenario, Truth};
use rowslam::solvers::{LinearSolverKind, SolverOptions};

const LENGTHS: [f64; 2] = [30.0, 300.0];

struct Row {
    seed: u64,
    length: f64,
    graph: GraphFile,
    truth: Truth,
    keyframes: usize,
    stalks: usize,
}

fn simulate(seed: u64, length: f64) -> Row {
    let mut scenario = Scenario::preset("conventional").expect("preset");
    scenario
        .set(&format!("run.length_m={length:?}"))
        .expect("length");
    let folder =
        RunFolder::simulate(&scenario, seed, &BuilderOptions::default()).expect("simulate");
    let (_, bytes) = folder
        .files
        .iter()
        .find(|(name, _)| *name == "graph.json")
        .expect("graph.json");
    let text = std::str::from_utf8(bytes).expect("utf-8");
    Row {
        seed,
        length,
        graph: GraphFile::parse(text, "graph.json").expect("graph"),
        truth: folder.run.truth.clone(),
        keyframes: folder.report.keyframes,
        stalks: folder.report.stalks,
    }
}

/// The joint solver settings of a named variant.
fn variant_options(name: &str) -> SolverOptions {
    let default = joint_solver_options();
    match name {
        "default" => default,
        "no-aitken" => SolverOptions {
            aitken_reversals: false,
            ..default
        },
        "no-inner" => SolverOptions {
            inner_iterations: false,
            ..default
        },
        "schur" => SolverOptions {
            linear_solver: LinearSolverKind::Schur,
            ..default
        },
        other => panic!("ROWSLAM_BENCH_VARIANTS: unknown variant '{other}' (default, no-aitken, no-inner, schur)"),
    }
}

fn solve(row: &Row, options: &SolverOptions) -> MapResult {
    run(
        &row.graph,
        "graph.json",
        Config::Joint,
        &GraphSelection::default(),
        options,
        false,
    )
    .expect("joint solve")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn seeds() -> Vec<u64> {
    std::env::var("ROWSLAM_BENCH_SEEDS")
        .unwrap_or_else(|_| "1".into())
        .split(',')
        .map(|s| {
            s.trim()
                .parse()
                .expect("ROWSLAM_BENCH_SEEDS: comma-separated integers")
        })
        .collect()
}

fn variants() -> Vec<(String, SolverOptions)> {
    std::env::var("ROWSLAM_BENCH_VARIANTS")
        .unwrap_or_else(|_| "default".into())
        .split(',')
        .map(|name| (name.trim().to_string(), variant_options(name.trim())))
        .collect()
}

fn long_row(c: &mut Criterion) {
    let mut group = c.benchmark_group("joint_solve");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(5));
    let mut table = Vec::new();
    let variants = variants();
    for seed in seeds() {
        let rows: Vec<Row> = LENGTHS.iter().map(|&l| simulate(seed, l)).collect();
        // Criterion's estimate for each row and variant on its own.
        for (name, options) in &variants {
            for row in &rows {
                group.bench_function(format!("seed{}/{}m/{name}", row.seed, row.length), |b| {
                    b.iter_custom(|iters| {
                        (0..iters)
                            .map(|_| Duration::from_secs_f64(solve(row, options).solve_seconds))
                            .sum()
                    })
                });
            }
        }
        // The table and the ratio from alternating solves: 5 rounds of every
        // (variant, row) in turn.
        let cases: Vec<(&(String, SolverOptions), &Row)> = variants
            .iter()
            .flat_map(|v| rows.iter().map(move |r| (v, r)))
            .collect();
        let mut times = vec![Vec::new(); cases.len()];
        let mut last = Vec::new();
        for _ in 0..5 {
            last.clear();
            for (i, ((_, options), row)) in cases.iter().enumerate() {
                let map = solve(row, options);
                times[i].push(map.solve_seconds);
                last.push(map);
            }
        }
        for (((variant, _), row), (map, t)) in cases.iter().zip(last.iter().zip(&times)) {
            let metrics = evaluate(map, &row.graph, &row.truth).expect("evaluate");
            let solve = map.solve.as_ref().expect("joint has a solve");
            table.push(format!(
                "| {} | {} m | {variant} | {} | {} | {} | {} | {} | {:.3} | {:.2} | {:.3} |",
                row.seed,
                row.length,
                row.keyframes,
                row.stalks,
                solve.iterations,
                solve.linear_solves,
                solve.termination,
                median(t.clone()),
                metrics.eps1_cm,
                metrics.ate_m
            ));
        }
        for (v, (variant, _)) in variants.iter().enumerate() {
            let t = |length: usize| median(times[v * rows.len() + length].clone());
            table.push(format!(
                "| {seed} | ratio | {variant} | | | | | | {:.1} | | |",
                t(1) / t(0)
            ));
        }
    }
    group.finish();
    println!("\nconventional, joint, median of 5 alternating solves");
    println!("| seed | row | variant | keyframes | stalks | iterations | linear solves | termination | median s | ε1 cm | ATE m |");
    println!("|---:|---|---|---:|---:|---:|---:|---|---:|---:|---:|");
    for line in table {
        println!("{line}");
    }
}

criterion_group!(benches, long_row);
criterion_main!(benches);
