//! Solve a g2o pose graph with the sparse LM and print its cost before and after.
//!
//! ```sh
//! cargo run --release --example solve_g2o -- datasets/posegraph/intel.g2o
//! ```

use std::collections::BTreeSet;

use rowslam::graph::io::g2o::G2oProblem;
use rowslam::solvers::{optimize, SolverOptions};

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "datasets/posegraph/intel.g2o".to_string());
    let problem = G2oProblem::read(&path)?;
    let graph = problem.graph()?;
    // The VERTEX lines' guess, or the odometry chain for an edge-only file.
    let initial = problem.initial_values()?;
    // The gauge: the FIXed vertices, else the first vertex, held constant.
    let fixed: BTreeSet<_> = problem.gauge_keys().into_iter().collect();
    let solution = optimize(&graph, &initial, &fixed, &SolverOptions::default())?;
    let report = &solution.report;
    println!(
        "{path}: {} vertices, {} edges; cost {:.10e} -> {:.10e} in {} iterations ({})",
        problem.vertices.len(),
        problem.edges.len(),
        report.initial_cost,
        report.final_cost,
        report.iterations,
        report.termination,
    );
    Ok(())
}
