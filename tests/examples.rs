//! Each program in `examples/` runs and gives the number it should: built by
//! `cargo test` like the tests, run here from the build folder.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;
use std::process::Command;

/// target/<profile>/examples/<name>, beside this test's own target/<profile>/deps.
fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile = exe.parent().and_then(|deps| deps.parent()).unwrap();
    profile.join("examples").join(name)
}

fn run(name: &str, args: &[&str]) -> String {
    let path = example(name);
    let out = Command::new(&path)
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap_or_else(|e| panic!("{}: {e} (cargo test builds the examples)", path.display()));
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{name} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// The number after `marker` in `text`.
fn number_after(text: &str, marker: &str) -> f64 {
    let rest = &text[text
        .find(marker)
        .unwrap_or_else(|| panic!("'{marker}' in {text}"))
        + marker.len()..];
    let token: String = rest
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | '-' | '+'))
        .collect();
    token
        .parse()
        .unwrap_or_else(|_| panic!("a number after '{marker}' in {text}"))
}

#[test]
fn solve_g2o_reaches_gtsams_cost_on_intel() {
    let out = run("solve_g2o", &["datasets/posegraph/intel.g2o"]);
    let cost = number_after(&out, "->");
    // GTSAM 4.3's LM from the file's guess (datasets/posegraph/reference_costs.json).
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("datasets/posegraph/reference_costs.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let gtsam = reference["intel.g2o"]["gtsam_lm"].as_f64().unwrap();
    assert!(
        (cost - gtsam).abs() <= 1e-6 * gtsam,
        "{cost} against GTSAM's {gtsam}"
    );
}

#[test]
fn custom_factor_checks_its_jacobian_and_places_the_point() {
    let out = run("custom_factor", &[]);
    assert!(
        number_after(&out, "max |analytic − numerical| =") < 1e-6,
        "{out}"
    );
    assert!(number_after(&out, "),") < 1e-6, "{out}");
}

#[test]
fn corn_row_maps_the_row_and_the_joint_solve_beats_the_paper() {
    let out = run("corn_row", &[]);
    let eps1 = |config: &str| {
        let line = out
            .lines()
            .find(|l| l.trim_start().starts_with(config))
            .unwrap();
        number_after(line, "eps1")
    };
    let (paper, joint) = (eps1("paper:"), eps1("joint:"));
    assert!(
        joint < 1.0 && joint < 0.7 * paper,
        "paper {paper} cm, joint {joint} cm:\n{out}"
    );
}
