//! `rowslam map` on a recorded field run: wall time against the bag's own
//! duration (≥ 1× real time is the target), each stage's time, and the peak
//! resident memory (≤ 500 MB), on a rendered 30 m conventional row at 30 Hz.
//!
//! ```sh
//! cargo bench --bench map_bag                      # renders the run once (minutes)
//! ROWSLAM_BENCH_BAG=RUN/bag cargo bench --bench map_bag
//! ROWSLAM_BENCH_ROUNDS=5 cargo bench --bench map_bag
//! ```
//!
//! The run is rendered into `$CARGO_TARGET_DIR/bench-runs/` (≈ 3 GB) the first
//! time and reused after. Each round runs the release binary as a user would
//! (`map BAG -o OUT --force --json`, one process per round); the table gives the
//! median and the range over the rounds.

#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn rowslam(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_rowslam"))
        .args(args)
        .output()
        .expect("rowslam runs");
    assert!(
        out.status.success(),
        "rowslam {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target"))
}

/// The bag to map: ROWSLAM_BENCH_BAG, else the 30 m row at 30 Hz (rendered once).
fn bag() -> PathBuf {
    if let Some(bag) = std::env::var_os("ROWSLAM_BENCH_BAG") {
        return PathBuf::from(bag);
    }
    let run = target_dir().join("bench-runs/conventional-1-30m-30hz");
    if !run.join("bag/metadata.yaml").exists() {
        eprintln!("rendering {} (once; a few minutes)", run.display());
        rowslam(&[
            "simulate",
            "--preset",
            "conventional",
            "--seed",
            "1",
            "--length-m",
            "30",
            "--render",
            "--fps",
            "30",
            "--force",
            "-o",
            run.to_str().unwrap(),
        ]);
    }
    run.join("bag")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let bag = bag();
    let rounds: usize = std::env::var("ROWSLAM_BENCH_ROUNDS")
        .ok()
        .map(|r| r.parse().expect("ROWSLAM_BENCH_ROUNDS: a count"))
        .unwrap_or(3);
    let out = target_dir().join("bench-runs/map-out");
    let mut summaries: Vec<serde_json::Value> = Vec::new();
    for _ in 0..rounds {
        let json = rowslam(&[
            "map",
            bag.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--force",
            "--json",
        ]);
        summaries.push(serde_json::from_str(&json).unwrap());
    }
    let get = |s: &serde_json::Value, k: &str| s[k].as_f64().unwrap_or(f64::NAN);
    let duration = get(&summaries[0], "bag_duration_s");
    let walls: Vec<f64> = summaries.iter().map(|s| get(s, "wall_s")).collect();
    let rss: Vec<f64> = summaries.iter().map(|s| get(s, "peak_rss_mb")).collect();
    let wall = median(walls.clone());
    println!("\n`rowslam map` on {} ({} rounds)", bag.display(), rounds);
    println!(
        "bag {:.1} s; wall median {:.2} s (range {:.2}–{:.2}); real-time factor {:.2}; peak memory median {:.0} MB (max {:.0})",
        duration,
        wall,
        walls.iter().copied().fold(f64::INFINITY, f64::min),
        walls.iter().copied().fold(0.0, f64::max),
        duration / wall,
        median(rss.clone()),
        rss.iter().copied().fold(0.0, f64::max),
    );
    println!("| stage | median s | counts (first round) |");
    println!("|---|---:|---|");
    let stages = summaries[0]["stages"].as_object().unwrap().clone();
    for (name, first) in &stages {
        let t = median(
            summaries
                .iter()
                .map(|s| get(&s["stages"][name], "seconds"))
                .collect(),
        );
        let counts: Vec<String> = first["counts"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        println!("| {name} | {t:.2} | {} |", counts.join(", "));
    }
    if let Some(m) = summaries[0].get("metrics").filter(|m| !m.is_null()) {
        println!(
            "joint ε1 {:.2} cm, recall {:.3}, precision {:.3}",
            get(m, "eps1_cm"),
            get(m, "recall"),
            get(m, "precision")
        );
    }
}
