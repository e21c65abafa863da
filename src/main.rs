//! The `rowslam` command line; see `rowslam --help`.

fn main() -> std::process::ExitCode {
    rowslam::cli::main()
}
