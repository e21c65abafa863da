//! Build and solve a corn-row graph from a run's `Measurements`: here a short
//! simulated row, whose truth then scores the map.
//!
//! ```sh
//! cargo run --release --example corn_row
//! ```

use rowslam::frontend::builder::BuilderOptions;
use rowslam::graph::io::GraphSelection;
use rowslam::mapping::{build_graph, joint_solver_options, run, Config};
use rowslam::sim::{simulate, Scenario};

fn main() -> anyhow::Result<()> {
    // Measurements: what a real frontend would produce from a bag. The simulator
    // gives them (and the truth) for a 10 m conventional row.
    let mut scenario = Scenario::preset("conventional")?;
    scenario.set("run.length_m=10")?;
    let sim = simulate(&scenario, 1)?;
    let m = &sim.measurements;
    println!(
        "measurements: {} keyframes, {} detections, {} match sets, {} GNSS fixes",
        m.keyframe_stamps.len(),
        m.detections.len(),
        m.matches.len(),
        m.gnss.len()
    );

    // Factors and the paper's estimate as initial values.
    let options = BuilderOptions {
        row_spacing_m: Some(sim.truth.row_spacing_m),
        ..BuilderOptions::default()
    };
    let (graph, report) = build_graph(m, &options)?;
    println!(
        "graph: {} variables, {} factors, {} stalks",
        graph.variables.len(),
        graph.factors.len(),
        report.stalks
    );

    // The paper's estimator alone, then the joint solve, each scored against truth.
    for config in [Config::Paper, Config::Joint] {
        let map = run(
            &graph,
            "corn_row",
            config,
            &GraphSelection::default(),
            &joint_solver_options(),
            false,
        )?;
        let metrics = rowslam::eval::evaluate(&map, &graph, &sim.truth)?;
        println!(
            "{:>5}: {} stalks, eps1 {:.2} cm, recall {:.3}, precision {:.3}",
            config.name(),
            map.stalks.len(),
            metrics.eps1_cm,
            metrics.recall,
            metrics.precision
        );
    }
    Ok(())
}
