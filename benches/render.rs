//! Rendering speed: a rendered run's bag (`simulate --render`) of a short
//! organic row at growth stage V12, all three cameras at 640×480 and 10 Hz,
//! JPEG / PNG encoding and bag writing included. After criterion's line it
//! prints the time per frame (three cameras) and the real-time factor: the
//! rover drives the row at `run.speed_mps` (0.3 m/s), so a row of L m has
//! L / 0.3 s of frames.
//!
//! ```sh
//! cargo bench --bench render
//! ROWSLAM_BENCH_LENGTH_M=10 cargo bench --bench render    # the 10 m row
//! ```

#![allow(clippy::expect_used)]

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use rowslam::frontend::builder::BuilderOptions;
use rowslam::run_folder::RunFolder;
use rowslam::sim::recording::{record, RecordOptions};
use rowslam::sim::Scenario;

fn render(c: &mut Criterion) {
    let length: f64 = std::env::var("ROWSLAM_BENCH_LENGTH_M")
        .ok()
        .map(|s| {
            s.parse()
                .expect("ROWSLAM_BENCH_LENGTH_M: a length in metres")
        })
        .unwrap_or(2.0);
    let mut scenario = Scenario::preset("organic").expect("preset");
    for setting in [
        format!("run.length_m={length:?}"),
        "run.headland_m=0".to_string(),
        "render.growth_stage=12".to_string(),
    ] {
        scenario.set(&setting).expect("setting");
    }
    let folder = RunFolder::simulate(&scenario, 1, &BuilderOptions::default()).expect("simulate");
    let options = RecordOptions {
        fps: 10.0,
        ..Default::default()
    };
    let dir = std::env::temp_dir().join(format!("rowslam-bench-render-{}", std::process::id()));
    let mut seconds = Vec::new();
    let mut frames = 0;
    let mut group = c.benchmark_group("render");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(100))
        .measurement_time(Duration::from_secs(10));
    group.bench_function(format!("organic_V12_{length}m_10Hz"), |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let _ = std::fs::remove_dir_all(&dir);
                let start = Instant::now();
                let summary =
                    record(&folder.run, 1, &dir, &options, &mut |_, _| {}).expect("record");
                let elapsed = start.elapsed();
                frames = summary.frames;
                seconds.push(elapsed.as_secs_f64());
                total += elapsed;
            }
            total
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
    seconds.sort_by(f64::total_cmp);
    let median = seconds[seconds.len() / 2];
    let drive = length / folder.run.scenario.run.speed_mps;
    println!(
        "\n{frames} frames × 3 cameras: median {median:.2} s, {:.0} ms per frame; real-time factor {:.2} (drive {drive:.1} s)",
        1e3 * median / frames.max(1) as f64,
        drive / median
    );
}

criterion_group!(benches, render);
criterion_main!(benches);
