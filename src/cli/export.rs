//! `rowslam export`: a result file out to rerun, CSV, GeoJSON and TUM.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;

use super::field::{graph_of, read_graph};
use crate::export::files::{stalks_csv, stalks_geojson, trajectory_tum};
use crate::geo::GeoOrigin;
use crate::graph::io::write_atomically;
use crate::mapping::MapResult;
use crate::sim::Truth;

#[derive(Args)]
pub struct ExportArgs {
    /// A result file written by `optimize`.
    result: PathBuf,
    /// The map for the rerun viewer (`rerun map.rrd` opens it).
    #[arg(long, value_name = "RRD")]
    rerun: Option<PathBuf>,
    /// Stalks in local ENU: ID, position, 1-σ, track length.
    #[arg(long, value_name = "CSV")]
    csv: Option<PathBuf>,
    /// Stalks and trajectory in WGS84 (RFC 7946), placed by the field origin.
    #[arg(long, value_name = "GEOJSON")]
    geojson: Option<PathBuf>,
    /// Keyframe trajectory in the TUM format (evo).
    #[arg(long, value_name = "TUM")]
    tum: Option<PathBuf>,
    /// The field origin LAT,LON,ALT (default: the graph's, else truth.json's).
    #[arg(long, value_name = "LAT,LON,ALT", allow_hyphen_values = true)]
    origin: Option<String>,
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    write_atomically(path, text.as_bytes())
        .with_context(|| format!("{}: cannot write", path.display()))
}

pub fn export_command(args: ExportArgs) -> anyhow::Result<()> {
    if args.rerun.is_none() && args.csv.is_none() && args.geojson.is_none() && args.tum.is_none() {
        bail!("nothing to export: give --rerun, --csv, --geojson and/or --tum");
    }
    let result = MapResult::read(&args.result)?;
    // The graph holds the keyframe stamps, the origin and the cameras.
    let graph = match graph_of(&args.result, &result) {
        Ok(path) => Some((read_graph(&path)?, path)),
        Err(_) => None,
    };
    let mut written = Vec::new();
    if let Some(path) = &args.csv {
        write(path, &stalks_csv(&result))?;
        written.push(path.clone());
    }
    if let Some(path) = &args.geojson {
        let origin = match &args.origin {
            Some(text) => GeoOrigin::parse(text).map_err(|e| anyhow::anyhow!("--origin {e}"))?,
            None => origin_of(graph.as_ref().map(|(g, p)| (g.origin, p.as_path()))).with_context(
                || {
                    format!(
                        "{}: no field origin for GeoJSON; pass --origin LAT,LON,ALT",
                        args.result.display()
                    )
                },
            )?,
        };
        write(path, &stalks_geojson(&result, &origin))?;
        written.push(path.clone());
    }
    if let Some(path) = &args.tum {
        let (file, graph_path) = graph.as_ref().with_context(|| {
            format!(
                "{}: its graph file is needed for the keyframe stamps",
                args.result.display()
            )
        })?;
        let text = trajectory_tum(&result, &file.keyframe_stamps)
            .with_context(|| format!("{}", graph_path.display()))?;
        write(path, &text)?;
        written.push(path.clone());
    }
    if let Some(path) = &args.rerun {
        write_rerun(&result, graph.as_ref().map(|(g, _)| g), path)?;
        written.push(path.clone());
    }
    for p in written {
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// The graph's origin, else that of truth.json beside it.
fn origin_of(graph: Option<(Option<GeoOrigin>, &Path)>) -> anyhow::Result<GeoOrigin> {
    let (origin, path) = graph.context("the graph file is not found")?;
    if let Some(o) = origin {
        return Ok(o);
    }
    let truth = path.parent().unwrap_or(Path::new(".")).join("truth.json");
    if truth.exists() {
        return Ok(Truth::read(&truth)?.origin);
    }
    bail!(
        "{} has no origin and there is no truth.json beside it",
        path.display()
    )
}

#[cfg(feature = "rerun")]
fn write_rerun(
    result: &MapResult,
    graph: Option<&crate::graph::io::GraphFile>,
    path: &Path,
) -> anyhow::Result<()> {
    crate::export::rerun_map::write_rrd(result, graph, path)
        .with_context(|| format!("{}: cannot write the rerun map", path.display()))
}

#[cfg(not(feature = "rerun"))]
fn write_rerun(
    _: &MapResult,
    _: Option<&crate::graph::io::GraphFile>,
    path: &Path,
) -> anyhow::Result<()> {
    bail!(
        "{}: this rowslam was built without the `rerun` feature",
        path.display()
    )
}
