//! `rowslam realism RUN...`: the objective realism checks of rendered runs
//! (ground normal from the front RGB-D, truth boxes against the stalks).

use std::path::PathBuf;

use clap::Args;

use crate::sim::realism;

#[derive(Args)]
pub struct RealismArgs {
    /// Rendered run folders (`simulate --render -o RUN`).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// One JSON line per run.
    #[arg(long)]
    json: bool,
}

pub fn realism_command(args: RealismArgs) -> anyhow::Result<()> {
    if !args.json {
        println!("| run | front frames | ground fits | normal error median (°) | p95 (°) | at the centroid: median (°) | p95 (°) | truth boxes | inside the stalk silhouette | axis offset median (px) | depth error median (mm) |");
        println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    }
    for run in &args.runs {
        let r = realism::check(run)?;
        if args.json {
            println!("{}", serde_json::json!({ "run": run, "realism": r }));
        } else {
            println!(
                "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {:.1} % | {:.2} | {:.1} |",
                run.display(),
                r.front_frames,
                r.ground_fits,
                r.ground_normal_median_deg,
                r.ground_normal_p95_deg,
                r.centroid_normal_median_deg,
                r.centroid_normal_p95_deg,
                r.truth_boxes,
                100.0 * r.boxes_in_silhouette,
                r.box_axis_offset_median_px,
                1e3 * r.box_depth_error_median_m
            );
        }
    }
    Ok(())
}
