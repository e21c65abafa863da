//! `rowslam bal solve`: bundle adjustment of a BAL problem.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Subcommand;
use serde_json::json;

use super::solver_args::{DampingArg, LinearArg, SolverArgs};
use crate::graph::io::bal::BalProblem;
use crate::graph::io::write_atomically;
use crate::solvers::optimize;

#[derive(Subcommand)]
pub enum BalCommand {
    /// Bundle-adjust a BAL file (Snavely cameras, ½·Σ pixel error² as Ceres).
    Solve {
        file: PathBuf,
        /// Linear solver: Schur eliminates the points first.
        #[arg(long, value_enum, default_value = "schur")]
        linear: LinearArg,
        #[command(flatten)]
        solver: SolverArgs,
        /// Write the optimized problem here (BAL format).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(command: BalCommand) -> anyhow::Result<()> {
    let BalCommand::Solve {
        file,
        linear,
        solver,
        output,
        json,
    } = command;
    let problem = BalProblem::read(&file)?;
    let graph = problem.graph();
    let initial = problem.values();
    // Bundle adjustment mixes pixels, metres and distortion coefficients:
    // Marquardt's scale-invariant damping suits it (Ceres' default too).
    let options = solver.options(linear, DampingArg::Marquardt);
    // BAL has no gauge prior: like Ceres, the solve leaves the similarity free
    // and LM's damping keeps the step bounded.
    let start = Instant::now();
    let solution = optimize(&graph, &initial, &BTreeSet::new(), &options)
        .with_context(|| format!("{}: solve", file.display()))?;
    let solve_seconds = start.elapsed().as_secs_f64();
    if let Some(out) = &output {
        write_atomically(out, problem.to_bal_string(&solution.values).as_bytes())
            .with_context(|| format!("writing {}", out.display()))?;
    }
    let report = &solution.report;
    if solver.trace {
        eprint!("{}", crate::solvers::trial_table(&report.trials));
    }
    let dataset = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if json {
        let record = json!({
            "dataset": dataset,
            "cameras": problem.cameras.len(),
            "points": problem.points.len(),
            "observations": problem.observations.len(),
            "method": report.method,
            "linear_solver": report.linear_solver,
            "initial_cost": report.initial_cost,
            "final_cost": report.final_cost,
            "iterations": report.iterations,
            "linear_solves": report.linear_solves,
            "termination": report.termination.to_string(),
            "usable": report.is_usable(),
            "threads": report.threads,
            "solve_seconds": solve_seconds,
            "report": report,
        });
        println!("{record}");
    } else {
        println!(
            "{dataset}: {} cameras, {} points, {} observations",
            problem.cameras.len(),
            problem.points.len(),
            problem.observations.len()
        );
        println!("{report}");
        println!("solve_seconds {solve_seconds:.4}");
        if let Some(out) = &output {
            println!("wrote {}", out.display());
        }
    }
    Ok(())
}
