//! `rowslam g2o solve`: optimize a g2o pose graph.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::{Subcommand, ValueEnum};
use serde_json::json;

use super::solver_args::{DampingArg, LinearArg, SolverArgs};
use crate::graph::io::g2o::G2oProblem;
use crate::solvers::initialization::chordal_initialization;
use crate::solvers::optimize;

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
        #[arg(long, value_enum, default_value = "file")]
        init: InitArg,
        #[command(flatten)]
        solver: SolverArgs,
        /// Linear solver (pose graphs have no landmarks: Schur equals Cholesky).
        #[arg(long, value_enum, default_value = "cholesky")]
        linear: LinearArg,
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
            init,
            solver,
            linear,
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
            let options = solver.options(linear, DampingArg::Levenberg);
            let threads = solver.threads;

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
            if solver.trace {
                eprint!("{}", crate::solvers::trial_table(&report.trials));
            }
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
