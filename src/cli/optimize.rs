//! `rowslam optimize`: one graph or a season of them. Runs go in parallel (`-j`),
//! each on one thread; a run that fails is reported and the others go on.

use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use rayon::prelude::*;
use serde::Serialize;

use super::field::{config, read_graph, ConfigArg, SelectionArgs};
use super::solver_args::{DampingArg, LinearArg};
use crate::eval::{evaluate, Metrics};
use crate::mapping::{run, MapResult};
use crate::sim::Truth;
use crate::solvers::{trial_table, Damping, LinearSolverKind, SolverOptions};

#[derive(Args)]
pub struct OptimizeArgs {
    /// Graph files (`RUN/graph.json`); several are solved as a batch.
    #[arg(required = true)]
    graphs: Vec<PathBuf>,
    #[arg(long, value_enum, default_value = "joint")]
    config: ConfigArg,
    #[command(flatten)]
    selection: SelectionArgs,
    /// Most LM iterations (joint).
    #[arg(long, default_value_t = 100)]
    max_iters: usize,
    /// LM's linear solver: schur eliminates the stalks first.
    #[arg(long, value_enum, default_value = "cholesky")]
    linear: LinearArg,
    /// LM damping matrix: λ·I (levenberg) or λ·diag(JᵀJ) (marquardt, from λ₀ = 1e-4).
    #[arg(long, value_enum, default_value = "levenberg")]
    damping: DampingArg,
    /// Shorten any LM step that would move a stalk farther than this (m);
    /// `inf` for no limit.
    #[arg(long, value_name = "M", default_value_t = crate::mapping::DEFAULT_MAX_STALK_STEP_M)]
    max_stalk_step: f64,
    /// Stop when a step lowers the cost by less than this fraction.
    #[arg(long, default_value_t = 1e-6)]
    relative_tolerance: f64,
    /// How an LM step moves a stalk (joint): carried by the step of its host
    /// keyframe (the one halfway along its track) plus the rest in that frame, or
    /// plain s + δs. The same to first order, so the optimum is the same.
    #[arg(long, value_enum, default_value = "carried")]
    stalk_retraction: StalkRetractionArg,
    /// After each LM step, re-minimize every stalk alone with the rest held
    /// (Ceres' inner iterations); `false` takes the joint step alone.
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set, num_args = 0..=1, default_missing_value = "true")]
    inner_iterations: bool,
    /// Shorten an LM step that undoes the last one to where Aitken's Δ²
    /// extrapolation puts the minimum along it; `false` takes it whole.
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set, num_args = 0..=1, default_missing_value = "true")]
    aitken_reversals: bool,
    /// Also compute marginal covariances (joint): every stalk's 3×3 in the
    /// result, poses and planes in `covariances`.
    #[arg(long)]
    covariances: bool,
    /// Print every tried LM step of each run's joint solve to stderr: λ, cost
    /// change against the model's prediction, gain ratio, step length, its cosine
    /// with the previous step, and the variable that moved most.
    #[arg(long)]
    trace: bool,
    /// Runs solved at once (each on one thread).
    #[arg(short = 'j', long, default_value_t = 1)]
    jobs: usize,
    /// One graph: the result file (default `<config>.result.json` beside the
    /// graph). Several graphs, or an existing folder: the folder for
    /// `<run>.out` result files (default: beside each graph as above).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// One JSON object per run, one per line.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum StalkRetractionArg {
    /// Carried rigidly by the host keyframe's step, the rest in its frame.
    Carried,
    /// s + δs in world coordinates.
    Linear,
}

/// One run's outcome, as printed in the summary.
#[derive(Serialize)]
struct RunOutcome {
    run: String,
    graph: PathBuf,
    output: Option<PathBuf>,
    config: String,
    stalks: Option<usize>,
    final_cost: Option<f64>,
    iterations: Option<usize>,
    termination: Option<String>,
    solve_seconds: Option<f64>,
    /// When truth.json is beside the graph.
    metrics: Option<Metrics>,
    error: Option<String>,
}

/// The run's name: its folder for `RUN/graph.json`, else the file's stem.
fn run_name(graph: &Path) -> String {
    let stem = graph.file_stem().map(|s| s.to_string_lossy().into_owned());
    match (stem.as_deref(), graph.parent().and_then(|p| p.file_name())) {
        (Some("graph"), Some(dir)) => dir.to_string_lossy().into_owned(),
        (Some(s), _) => s.to_string(),
        (None, _) => graph.to_string_lossy().into_owned(),
    }
}

/// A progress line on stderr, redrawn in place on a terminal.
struct Progress {
    total: usize,
    done: AtomicUsize,
    failed: AtomicUsize,
    tty: bool,
    start: Instant,
    lock: Mutex<()>,
}

impl Progress {
    fn new(total: usize) -> Self {
        Progress {
            total,
            done: AtomicUsize::new(0),
            failed: AtomicUsize::new(0),
            tty: std::io::stderr().is_terminal(),
            start: Instant::now(),
            lock: Mutex::new(()),
        }
    }

    fn finished(&self, run: &str, ok: bool) {
        let done = self.done.fetch_add(1, Ordering::SeqCst) + 1;
        if !ok {
            self.failed.fetch_add(1, Ordering::SeqCst);
        }
        let failed = self.failed.load(Ordering::SeqCst);
        let _guard = self.lock.lock();
        let width = 30;
        let filled = width * done / self.total.max(1);
        let line = format!(
            "[{}{}] {done}/{} runs, {failed} failed, {:.1} s — {run} {}",
            "=".repeat(filled),
            " ".repeat(width - filled),
            self.total,
            self.start.elapsed().as_secs_f64(),
            if ok { "done" } else { "FAILED" }
        );
        let mut err = std::io::stderr();
        if self.tty {
            let _ = write!(err, "\r\x1b[2K{line}");
            if done == self.total {
                let _ = writeln!(err);
            }
        } else {
            let _ = writeln!(err, "{line}");
        }
    }
}

/// Where each graph's result goes.
fn outputs(args: &OptimizeArgs, names: &[String]) -> anyhow::Result<Vec<PathBuf>> {
    let config = config(args.config);
    let folder = match &args.output {
        Some(o) if args.graphs.len() > 1 || o.is_dir() => {
            std::fs::create_dir_all(o)
                .with_context(|| format!("{}: cannot create the output folder", o.display()))?;
            Some(o.clone())
        }
        Some(o) => return Ok(vec![o.clone()]),
        None => None,
    };
    // Two runs of one name would overwrite each other's result.
    let mut seen: BTreeMap<&str, &Path> = BTreeMap::new();
    for (name, graph) in names.iter().zip(&args.graphs) {
        if let Some(other) = seen.insert(name, graph) {
            if folder.is_some() {
                bail!(
                    "{} and {} are both run '{name}': their results would overwrite each other in {}",
                    other.display(),
                    graph.display(),
                    folder.as_deref().unwrap_or(Path::new(".")).display()
                );
            }
        }
    }
    Ok(names
        .iter()
        .zip(&args.graphs)
        .map(|(name, graph)| match &folder {
            Some(dir) => dir.join(format!("{name}.out")),
            None => graph
                .parent()
                .unwrap_or(Path::new("."))
                .join(format!("{}.result.json", config.name())),
        })
        .collect())
}

/// Solves one graph and writes its result; the error names the graph.
fn solve_one(
    args: &OptimizeArgs,
    graph: &Path,
    out: &Path,
) -> anyhow::Result<(MapResult, Option<Metrics>)> {
    let file = read_graph(graph)?;
    let selection = args.selection.selection()?;
    let config = config(args.config);
    let options = SolverOptions {
        max_iterations: args.max_iters,
        linear_solver: match args.linear {
            LinearArg::Cholesky => LinearSolverKind::Cholesky,
            LinearArg::Schur => LinearSolverKind::Schur,
        },
        max_point_step: (args.max_stalk_step != f64::INFINITY).then_some(args.max_stalk_step),
        relative_tolerance: args.relative_tolerance,
        carry_points: matches!(args.stalk_retraction, StalkRetractionArg::Carried),
        inner_iterations: args.inner_iterations,
        aitken_reversals: args.aitken_reversals,
        damping: match args.damping {
            DampingArg::Levenberg => Damping::Levenberg,
            DampingArg::Marquardt => Damping::Marquardt,
        },
        initial_lambda: match args.damping {
            DampingArg::Levenberg => SolverOptions::default().initial_lambda,
            DampingArg::Marquardt => 1e-4,
        },
        ..crate::mapping::joint_solver_options()
    };
    let result = run(
        &file,
        &graph.to_string_lossy(),
        config,
        &selection,
        &options,
        args.covariances,
    )
    .with_context(|| format!("{}: {} configuration", graph.display(), config.name()))?;
    if let (true, Some(solve)) = (args.trace, &result.solve) {
        // One call, so batch runs' tables do not interleave.
        eprint!("{}:\n{}", graph.display(), trial_table(&solve.trials));
    }
    result
        .write(out)
        .with_context(|| format!("{}: cannot write", out.display()))?;
    let truth_path = graph.parent().unwrap_or(Path::new(".")).join("truth.json");
    let metrics = if truth_path.exists() {
        let truth = Truth::read(&truth_path)?;
        Some(
            evaluate(&result, &file, &truth)
                .with_context(|| format!("{}: evaluation", graph.display()))?,
        )
    } else {
        None
    };
    Ok((result, metrics))
}

pub fn optimize_command(args: OptimizeArgs) -> anyhow::Result<()> {
    if args.jobs == 0 {
        bail!("-j must be at least 1");
    }
    if !(args.max_stalk_step > 0.0) {
        bail!(
            "--max-stalk-step must be a length > 0 in metres (inf for no limit), not {}",
            args.max_stalk_step
        );
    }
    let names: Vec<String> = args.graphs.iter().map(|g| run_name(g)).collect();
    let outs = outputs(&args, &names)?;
    let batch = args.graphs.len() > 1;
    let progress = Progress::new(args.graphs.len());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs)
        .build()
        .context("cannot start the worker threads")?;
    let outcomes: Vec<RunOutcome> = pool.install(|| {
        args.graphs
            .par_iter()
            .zip(&names)
            .zip(&outs)
            .map(|((graph, name), out)| {
                let outcome = match solve_one(&args, graph, out) {
                    Ok((result, metrics)) => RunOutcome {
                        run: name.clone(),
                        graph: graph.clone(),
                        output: Some(out.clone()),
                        config: config(args.config).name().into(),
                        stalks: Some(result.stalks.len()),
                        final_cost: result.solve.as_ref().map(|s| s.final_cost),
                        iterations: result.solve.as_ref().map(|s| s.iterations),
                        termination: result.solve.as_ref().map(|s| s.termination.clone()),
                        solve_seconds: Some(result.solve_seconds),
                        metrics,
                        error: None,
                    },
                    Err(e) => RunOutcome {
                        run: name.clone(),
                        graph: graph.clone(),
                        output: None,
                        config: config(args.config).name().into(),
                        stalks: None,
                        final_cost: None,
                        iterations: None,
                        termination: None,
                        solve_seconds: None,
                        metrics: None,
                        error: Some(format!("{e:#}")),
                    },
                };
                if batch {
                    progress.finished(name, outcome.error.is_none());
                }
                outcome
            })
            .collect()
    });
    if args.json {
        for o in &outcomes {
            println!("{}", serde_json::to_string(o)?);
        }
    } else if batch {
        print!("{}", summary_table(&outcomes));
    } else {
        for o in &outcomes {
            if o.error.is_some() {
                continue;
            }
            println!(
                "{}: {} stalks, {}, {:.3} s",
                o.output.as_deref().unwrap_or(Path::new("")).display(),
                o.stalks.unwrap_or(0),
                match (&o.termination, o.iterations, o.final_cost) {
                    (Some(t), Some(i), Some(c)) =>
                        format!("{t} after {i} iterations, cost {c:.6e}"),
                    _ => "paper estimate".into(),
                },
                o.solve_seconds.unwrap_or(0.0)
            );
        }
    }
    let failed: Vec<&RunOutcome> = outcomes.iter().filter(|o| o.error.is_some()).collect();
    match failed.as_slice() {
        [] => Ok(()),
        [one] if !batch => bail!("{}", one.error.clone().unwrap_or_default()),
        many => {
            for o in many {
                eprintln!("error: {}", o.error.as_deref().unwrap_or(""));
            }
            bail!("{} of {} runs failed", many.len(), outcomes.len())
        }
    }
}

/// The batch summary as a Markdown table.
fn summary_table(outcomes: &[RunOutcome]) -> String {
    let mut s = String::from(
        "| run | configuration | cost | iterations | time s | ε1 cm | abs RMSE cm | recall | precision | ATE m |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    let f = |v: Option<f64>, d: usize| {
        v.filter(|x| x.is_finite())
            .map_or("–".into(), |x| format!("{x:.d$}"))
    };
    for o in outcomes {
        if let Some(e) = &o.error {
            s += &format!(
                "| {} | {} | failed: {} |||||||\n",
                o.run,
                o.config,
                e.replace('|', "/").replace('\n', " ")
            );
            continue;
        }
        let m = o.metrics.as_ref();
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            o.run,
            o.config,
            o.final_cost.map_or("–".into(), |c| format!("{c:.6e}")),
            o.iterations.map_or("–".into(), |i| i.to_string()),
            f(o.solve_seconds, 3),
            f(m.map(|m| m.eps1_cm), 2),
            f(m.map(|m| m.abs_rmse_cm), 2),
            f(m.map(|m| m.recall), 3),
            f(m.map(|m| m.precision), 3),
            f(m.map(|m| m.ate_m), 3),
        );
    }
    s
}
