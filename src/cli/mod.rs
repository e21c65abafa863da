//! The command line: thin wrappers that read files, call the library and print
//! tables or one JSON object per command (`--json`).

mod bag;
mod bal;
mod detect;
mod export;
mod field;
mod g2o;
mod map;
mod optimize;
mod realism;
mod solver_args;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "rowslam",
    version,
    about = "Semantic SLAM for corn stalks: factor graphs and a sparse LM backend"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Pose graphs in g2o format.
    G2o {
        #[command(subcommand)]
        command: g2o::G2oCommand,
    },
    /// Write a result's map to rerun, CSV, GeoJSON and/or TUM.
    Export(export::ExportArgs),
    /// ROS 2 bags (MCAP, rosbag2 folders).
    Bag {
        #[command(subcommand)]
        command: bag::BagCommand,
    },
    /// Bundle adjustment of BAL problems.
    Bal {
        #[command(subcommand)]
        command: bal::BalCommand,
    },
    /// Simulate a field run: writes RUN/{scenario.toml, truth.json, graph.json},
    /// and with --render RUN/bag/ (a ROS 2 bag of the rendered cameras).
    Simulate(field::SimulateArgs),
    /// Realism checks of rendered runs: ground normal and truth boxes.
    Realism(realism::RealismArgs),
    /// A recorded field run (ROS 2 bag) to its graph and map:
    /// OUT/{graph.json, <config>.result.json} (and truth.json for a rendered run).
    Map(map::MapArgs),
    /// The stalk detector on a run's side frames: COCO results.
    Detect(detect::DetectArgs),
    /// COCO AP, AP50, AP75 and AR100 of detections against truth boxes.
    EvalDetections(detect::EvalDetectionsArgs),
    /// Run a configuration (paper or joint) on one graph file or a batch of them.
    Optimize(optimize::OptimizeArgs),
    /// Accuracy of a result against the run's truth.
    Eval(field::EvalArgs),
    /// Paper, joint, and joint without each factor kind, as one table.
    Ablate(field::AblateArgs),
}

/// Runs the command line and maps errors to a message and exit code 1.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::G2o { command } => g2o::run(command),
        Command::Bal { command } => bal::run(command),
        Command::Bag { command } => bag::run(command),
        Command::Export(args) => export::export_command(args),
        Command::Simulate(args) => field::simulate_command(args),
        Command::Realism(args) => realism::realism_command(args),
        Command::Map(args) => map::map_command(args),
        Command::Detect(args) => detect::detect_command(args),
        Command::EvalDetections(args) => detect::eval_detections_command(args),
        Command::Optimize(args) => optimize::optimize_command(args),
        Command::Eval(args) => field::eval_command(args),
        Command::Ablate(args) => field::ablate_command(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Every leaf command (`simulate`, `g2o solve`, ...) with its long flags, read
/// from the parser itself: what `docs/cli.md` documents, section by section.
pub fn command_flags() -> Vec<(String, Vec<String>)> {
    fn walk(command: &clap::Command, path: &str, out: &mut Vec<(String, Vec<String>)>) {
        let subcommands: Vec<&clap::Command> = command
            .get_subcommands()
            .filter(|c| c.get_name() != "help")
            .collect();
        if subcommands.is_empty() {
            let flags = command
                .get_arguments()
                .filter_map(|a| a.get_long())
                .filter(|long| !matches!(*long, "help" | "version"))
                .map(str::to_string)
                .collect();
            out.push((path.to_string(), flags));
        }
        for sub in subcommands {
            let path = match path {
                "" => sub.get_name().to_string(),
                _ => format!("{path} {}", sub.get_name()),
            };
            walk(sub, &path, out);
        }
    }
    let mut out = Vec::new();
    walk(&<Cli as clap::CommandFactory>::command(), "", &mut out);
    out
}
