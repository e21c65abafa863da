//! The command line: thin wrappers that read files, call the library and print
//! tables or one JSON object per command (`--json`).

mod g2o;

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
}

/// Runs the command line and maps errors to a message and exit code 1.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::G2o { command } => g2o::run(command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
