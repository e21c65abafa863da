//! `rowslam map` on a recorded field run: wall time against the bag's own
//! duration (≥ 1× real time is the target), each stage's time, and the peak
//! resident memory (≤ 500 MB), on a rendered 30 m conventional row at 30 Hz,
//! for each way of getting the side camera's boxes:
//! - `detector`: the shipped detector on every side frame and SORT (the default);
//! - `detector/2`, `detector/3`: the detector on every 2nd / 3rd frame;
//! - `topic`: the bag's `/side/detections` (no vision).
//!
//! ```sh
//! cargo bench --bench map_bag                      # renders the run once (minutes)
//! ROWSLAM_BENCH_BAG=RUN/bag cargo bench --bench map_bag
//! ROWSLAM_BENCH_ROUNDS=5 ROWSLAM_BENCH_VARIANTS=detector,topic cargo bench --bench map_bag
//! ```
//!
//! The run is rendered into `$CARGO_TARGET_DIR/bench-runs/` (≈ 3 GB) the first
//! time and reused after. Each round runs the release binary as a user would
//! (`map BAG -o OUT --force --json`, one process per variant), the variants in
//! turn within each round, so a noisy stretch of the shared machine hits them
//! alike; the tables give the median and the range over the rounds.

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

/// The `map` flags of each variant.
fn variant_flags(name: &str) -> Vec<&'static str> {
    match name {
        "detector" => vec!["--detector"],
        "detector/2" => vec!["--detector", "--detection-stride", "2"],
        "detector/3" => vec!["--detector", "--detection-stride", "3"],
        "topic" => vec!["--detections-topic", "/side/detections"],
        other => panic!("ROWSLAM_BENCH_VARIANTS: unknown variant {other}"),
    }
}

fn main() {
    let bag = bag();
    let rounds: usize = std::env::var("ROWSLAM_BENCH_ROUNDS")
        .ok()
        .map(|r| r.parse().expect("ROWSLAM_BENCH_ROUNDS: a count"))
        .unwrap_or(3);
    let variants: Vec<String> = std::env::var("ROWSLAM_BENCH_VARIANTS")
        .unwrap_or_else(|_| "detector,detector/2,topic".into())
        .split(',')
        .map(str::to_string)
        .collect();
    let out = target_dir().join("bench-runs/map-out");
    let mut summaries: Vec<Vec<serde_json::Value>> = vec![Vec::new(); variants.len()];
    for _ in 0..rounds {
        for (v, name) in variants.iter().enumerate() {
            let mut args = vec!["map", bag.to_str().unwrap(), "-o", out.to_str().unwrap()];
            args.extend(["--force", "--json"]);
            args.extend(variant_flags(name));
            summaries[v].push(serde_json::from_str(&rowslam(&args)).unwrap());
        }
    }
    let get = |s: &serde_json::Value, k: &str| s[k].as_f64().unwrap_or(f64::NAN);
    let duration = get(&summaries[0][0], "bag_duration_s");
    println!(
        "\n`rowslam map` on {} ({} rounds, bag {:.1} s)",
        bag.display(),
        rounds,
        duration
    );
    println!("| variant | wall median s (range) | real-time factor | peak memory MB | joint ε1 cm | recall | precision |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for (name, runs) in variants.iter().zip(&summaries) {
        let walls: Vec<f64> = runs.iter().map(|s| get(s, "wall_s")).collect();
        let rss: Vec<f64> = runs.iter().map(|s| get(s, "peak_rss_mb")).collect();
        let wall = median(walls.clone());
        let m = &runs[0]["metrics"];
        println!(
            "| {name} | {wall:.1} ({:.1}–{:.1}) | {:.2} | {:.0} | {:.2} | {:.3} | {:.3} |",
            walls.iter().copied().fold(f64::INFINITY, f64::min),
            walls.iter().copied().fold(0.0, f64::max),
            duration / wall,
            median(rss),
            get(m, "eps1_cm"),
            get(m, "recall"),
            get(m, "precision"),
        );
    }
    for (name, runs) in variants.iter().zip(&summaries) {
        println!("\n{name}:\n| stage | median s | counts (first round) |");
        println!("|---|---:|---|");
        let stages = runs[0]["stages"].as_object().unwrap().clone();
        for (stage, first) in &stages {
            let t = median(
                runs.iter()
                    .map(|s| get(&s["stages"][stage], "seconds"))
                    .collect(),
            );
            let counts: Vec<String> = first["counts"]
                .as_object()
                .unwrap()
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect();
            println!("| {stage} | {t:.2} | {} |", counts.join(", "));
        }
    }
}
