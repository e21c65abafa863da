//! `rowslam g2o solve`: optimize a g2o pose graph.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::{Subcommand, ValueEnum};
use serde_json::json;

use crate::graph::io::g2o::G2oProblem;
use crate::solvers::initialization::chordal_initialization;
use crate::solvers::{optimize, Damping, LambdaSchedule, Method, SolverOptions};

#[derive(Clone, Copy, ValueEnum)]
pub enum MethodArg {
    Lm,
    Gn,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum DampingArg {
    /// λ·I (GTSAM's default).
    Levenberg,
    /// λ·diag(JᵀJ) (Ceres' default).
    Marquardt,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ScheduleArg {
    /// ÷10 on success, ×10 on failure (GTSAM's default).
    Fixed,
    /// Nielsen's gain-ratio rule.
    Nielsen,
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
pub enum InitArg {
    /// The file's VERTEX lines (edge-only files: the (i, i+1) edges chained).
    File,
    /// Chordal relaxation of rotations, then a translation solve.
    Chordal,
}

#[derive(Subcommand)]
pub enum G2oCommand {
    /// Optimize a pose graph; the gauge is fixed at the FIX'ed vertices, else the first.
    Solve {
        file: PathBuf,
        #[arg(long, value_enum, default_value = "lm")]
        method: MethodArg,
        #[arg(long, value_enum, default_value = "file")]
        init: InitArg,
        #[arg(long, default_value_t = 100)]
        max_iters: usize,
        /// LM damping matrix.
        #[arg(long, value_enum, default_value = "levenberg")]
        damping: DampingArg,
        /// LM λ update.
        #[arg(long, value_enum, default_value = "nielsen")]
        lambda_schedule: ScheduleArg,
        /// LM initial λ.
        #[arg(long, default_value_t = 1e-9)]
        initial_lambda: f64,
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Write the optimized graph here (g2o).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(command: G2oCommand) -> anyhow::Result<()> {
    match command {
        G2oCommand::Solve {
            file,
            method,
            init,
            max_iters,
            damping,
            lambda_schedule,
            initial_lambda,
            threads,
            output,
            json,
        } => {
            let problem = G2oProblem::read(&file)?;
            let indefinite = problem.indefinite_edges();
            if !indefinite.is_empty() {
                eprintln!(
                    "warning: {}: {} edges have an information matrix that is not positive definite (first on line {}); used as gtsam.readG2o uses them",
                    file.display(),
                    indefinite.len(),
                    indefinite[0]
                );
            }
            let graph = problem.graph()?;
            let file_values = problem.initial_values()?;
            let fixed: BTreeSet<_> = problem.gauge_keys().into_iter().collect();
            let options = SolverOptions {
                method: match method {
                    MethodArg::Lm => Method::LevenbergMarquardt,
                    MethodArg::Gn => Method::GaussNewton,
                },
                max_iterations: max_iters,
                damping: match damping {
                    DampingArg::Levenberg => Damping::Levenberg,
                    DampingArg::Marquardt => Damping::Marquardt,
                },
                lambda_schedule: match lambda_schedule {
                    ScheduleArg::Fixed => LambdaSchedule::Fixed(10.0),
                    ScheduleArg::Nielsen => LambdaSchedule::Nielsen,
                },
                initial_lambda,
                threads,
                ..Default::default()
            };

            let start = Instant::now();
            let initial = match init {
                InitArg::File => file_values.clone(),
                InitArg::Chordal => chordal_initialization(&problem, &file_values)
                    .with_context(|| format!("{}: chordal initialization", file.display()))?,
            };
            let init_seconds = start.elapsed().as_secs_f64();
            let solution = optimize(&graph, &initial, &fixed, &options)
                .with_context(|| format!("{}: solve", file.display()))?;
            let solve_seconds = start.elapsed().as_secs_f64();

            if let Some(out) = &output {
                problem.write(out, &solution.values)?;
            }
            let report = &solution.report;
            let dataset = file
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let init_name = match init {
                InitArg::File => "file",
                InitArg::Chordal => "chordal",
            };
            if json {
                let file_cost = graph.cost(&file_values)?;
                let record = json!({
                    "dataset": dataset,
                    "method": report.method,
                    "init": init_name,
                    "vertices": problem.vertex_ids().len(),
                    "edges": problem.edges.len(),
                    "file_cost": file_cost,
                    "initial_cost": report.initial_cost,
                    "final_cost": report.final_cost,
                    "iterations": report.iterations,
                    "linear_solves": report.linear_solves,
                    "termination": report.termination.to_string(),
                    "usable": report.is_usable(),
                    "threads": threads,
                    "init_seconds": init_seconds,
                    "solve_seconds": solve_seconds,
                    "report": report,
                });
                println!("{record}");
            } else {
                println!(
                    "{dataset}: {} vertices, {} edges, init {init_name}",
                    problem.vertex_ids().len(),
                    problem.edges.len()
                );
                println!("{report}");
                println!("solve_seconds {solve_seconds:.4} (initialization {init_seconds:.4})");
                if let Some(out) = &output {
                    println!("wrote {}", out.display());
                }
            }
            Ok(())
        }
    }
}
