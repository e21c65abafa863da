//! The run folder of a simulated run (DESIGN.md "The run folder"):
//! `scenario.toml` (every parameter, resolved), `truth.json` and `graph.json`.

use std::path::Path;

use anyhow::{bail, Context};

use crate::frontend::builder::{BuildReport, BuilderOptions};
use crate::mapping::build_graph;
use crate::sim::{simulate, Scenario, SimulatedRun};

/// A simulated run, its graph, and the bytes of the files it is written as.
pub struct RunFolder {
    pub run: SimulatedRun,
    pub seed: u64,
    pub report: BuildReport,
    pub files: Vec<(&'static str, Vec<u8>)>,
}

impl RunFolder {
    /// Simulates `scenario` with `seed` and builds its graph with `options`, with
    /// the field's row spacing as the nominal one.
    pub fn simulate(
        scenario: &Scenario,
        seed: u64,
        options: &BuilderOptions,
    ) -> anyhow::Result<RunFolder> {
        scenario.validate()?;
        let run = simulate(scenario, seed)?;
        let options = BuilderOptions {
            row_spacing_m: Some(run.truth.row_spacing_m),
            ..options.clone()
        };
        let (mut graph, report) = build_graph(&run.measurements, &options)?;
        graph.origin = Some(run.truth.origin);
        let files = vec![
            ("scenario.toml", run.scenario.to_toml().into_bytes()),
            ("truth.json", serde_json::to_vec(&run.truth)?),
            ("graph.json", serde_json::to_vec(&graph)?),
        ];
        Ok(RunFolder {
            run,
            seed,
            report,
            files,
        })
    }

    /// Records the true pose of every rendered frame, and the true stalk of
    /// every box the rendered detections topic carries, in `truth.json`.
    pub fn set_frames(
        &mut self,
        frames: Vec<crate::sim::TrueFrame>,
        detections: Vec<crate::sim::TrueDetection>,
    ) -> anyhow::Result<()> {
        self.run.truth.frames = frames;
        self.run.truth.side_detections = detections;
        let bytes = serde_json::to_vec(&self.run.truth)?;
        for (name, data) in &mut self.files {
            if *name == "truth.json" {
                *data = bytes.clone();
            }
        }
        Ok(())
    }

    /// Writes the folder; an existing one is replaced only with `force`.
    pub fn write(&self, dir: &Path, force: bool) -> anyhow::Result<()> {
        write_folder(dir, &self.files, force, |_| Ok(()))
    }

    /// Writes the folder, letting `fill` add to it (the rendered bag) before it
    /// is moved into place: a run killed half-way leaves only a hidden staging
    /// folder, never a `dir` that looks complete.
    pub fn write_with(
        &self,
        dir: &Path,
        force: bool,
        fill: impl FnOnce(&Path) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        write_folder(dir, &self.files, force, fill)
    }
}

/// What a run folder may hold: its own files, a rendered bag, results written
/// beside the graph. `--force` replaces only folders holding nothing else.
fn is_run_entry(name: &str) -> bool {
    matches!(name, "scenario.toml" | "truth.json" | "graph.json" | "bag")
        || name.ends_with(".result.json")
}

/// Refuses to replace `dir` unless it is a run folder (and `force` is given).
fn check_replaceable(dir: &Path, force: bool) -> anyhow::Result<()> {
    if !dir.exists() {
        return Ok(());
    }
    if !force {
        bail!("{}: exists; pass --force to replace it", dir.display());
    }
    if !dir.is_dir() {
        bail!(
            "{}: exists and is not a folder; not replacing it",
            dir.display()
        );
    }
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("{}: cannot list", dir.display()))?;
    let mut foreign: Vec<String> = Vec::new();
    for entry in entries {
        let name = entry
            .with_context(|| format!("{}: cannot list", dir.display()))?
            .file_name()
            .to_string_lossy()
            .to_string();
        if !is_run_entry(&name) {
            foreign.push(name);
        }
    }
    if !foreign.is_empty() {
        foreign.sort();
        bail!(
            "{}: holds files that are not a run folder's ({}); not replacing it",
            dir.display(),
            foreign.join(", ")
        );
    }
    Ok(())
}

/// Writes the files of a run folder into a fresh sibling folder, then moves it in
/// place, so an existing run is never left half-overwritten; on failure the staging
/// folder is removed and a run moved aside is put back.
fn write_folder(
    dir: &Path,
    files: &[(&str, Vec<u8>)],
    force: bool,
    fill: impl FnOnce(&Path) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    check_replaceable(dir, force)?;
    let parent = dir
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent)
        .with_context(|| format!("{}: cannot create", parent.display()))?;
    let name = dir
        .file_name()
        .context("the run folder needs a name")?
        .to_string_lossy()
        .to_string();
    let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    let staged = (|| -> anyhow::Result<()> {
        std::fs::create_dir_all(&staging)
            .with_context(|| format!("{}: cannot create", staging.display()))?;
        for (file, bytes) in files {
            std::fs::write(staging.join(file), bytes)
                .with_context(|| format!("{}: cannot write {file}", staging.display()))?;
        }
        fill(&staging)
    })();
    if let Err(e) = staged {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    if !dir.exists() {
        return std::fs::rename(&staging, dir)
            .with_context(|| format!("{}: cannot move into place", dir.display()));
    }
    let old = parent.join(format!(".{name}.old-{}", std::process::id()));
    if let Err(e) = std::fs::rename(dir, &old) {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e).with_context(|| format!("{}: cannot move aside", dir.display()));
    }
    if let Err(e) = std::fs::rename(&staging, dir) {
        let restored = std::fs::rename(&old, dir).is_ok();
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e).with_context(|| {
            format!(
                "{}: cannot move the new run into place ({})",
                dir.display(),
                if restored {
                    "the old run is back"
                } else {
                    "the old run is in the .old folder beside it"
                }
            )
        });
    }
    std::fs::remove_dir_all(&old).with_context(|| {
        format!(
            "{}: replaced; the old run could not be removed",
            old.display()
        )
    })
}
