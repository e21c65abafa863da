//! The run folder of a simulated run (DESIGN.md "The run folder"):
//! `scenario.toml` (every parameter, resolved), `truth.json` and `graph.json`.

use std::path::Path;

use anyhow::{bail, Context};

use crate::frontend::builder::{build_graph, BuildReport, BuilderOptions};
use crate::sim::{simulate, Scenario, SimulatedRun};

/// A simulated run, its graph, and the bytes of the files it is written as.
pub struct RunFolder {
    pub run: SimulatedRun,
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
        let (graph, report) = build_graph(&run.measurements, &options)?;
        let files = vec![
            ("scenario.toml", run.scenario.to_toml().into_bytes()),
            ("truth.json", serde_json::to_vec(&run.truth)?),
            ("graph.json", serde_json::to_vec(&graph)?),
        ];
        Ok(RunFolder { run, report, files })
    }

    /// Writes the folder; an existing one is replaced only with `force`.
    pub fn write(&self, dir: &Path, force: bool) -> anyhow::Result<()> {
        write_folder(dir, &self.files, force)
    }
}

/// Writes the files of a run folder into a fresh sibling folder, then moves it in
/// place, so an existing run is never left half-overwritten.
fn write_folder(dir: &Path, files: &[(&str, Vec<u8>)], force: bool) -> anyhow::Result<()> {
    if dir.exists() && !force {
        bail!("{}: exists; pass --force to replace it", dir.display());
    }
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
    std::fs::create_dir_all(&staging)
        .with_context(|| format!("{}: cannot create", staging.display()))?;
    for (file, bytes) in files {
        std::fs::write(staging.join(file), bytes)
            .with_context(|| format!("{}: cannot write {file}", staging.display()))?;
    }
    if dir.exists() {
        let old = parent.join(format!(".{name}.old-{}", std::process::id()));
        std::fs::rename(dir, &old)
            .with_context(|| format!("{}: cannot move aside", dir.display()))?;
        std::fs::rename(&staging, dir)
            .with_context(|| format!("{}: cannot move into place", dir.display()))?;
        std::fs::remove_dir_all(&old)
            .with_context(|| format!("{}: cannot remove", old.display()))?;
    } else {
        std::fs::rename(&staging, dir)
            .with_context(|| format!("{}: cannot move into place", dir.display()))?;
    }
    Ok(())
}
