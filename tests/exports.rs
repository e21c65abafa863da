//! `rowslam export` on a real result, opened by the tools people use: the rerun
//! SDK (Python, the crate's version), a GeoJSON library and pymap3d, evo. The
//! Python side is scripts/check_exports.py; it runs with ROWSLAM_TOOLS_PYTHON
//! (scripts/test.sh sets it) or the repository's .venv.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use rowslam::eval::tum::{ate, TumTrajectory};
use rowslam::geo::GeoOrigin;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn rowslam(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_rowslam"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rowslam {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rowslam-export-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn tools_python() -> Option<PathBuf> {
    std::env::var_os("ROWSLAM_TOOLS_PYTHON")
        .map(PathBuf::from)
        .or_else(|| Some(Path::new(ROOT).join(".venv/bin/python")).filter(|p| p.exists()))
}

/// A simulated run, optimized with covariances, exported four ways.
fn exported_run(name: &str) -> (PathBuf, PathBuf) {
    let dir = scratch(name);
    let run = dir.join("run");
    rowslam(&[
        "simulate",
        "--preset",
        "conventional",
        "--seed",
        "4",
        "--length-m",
        "8",
        "-o",
        s(&run),
    ]);
    let result = run.join("joint.result.json");
    rowslam(&[
        "optimize",
        s(&run.join("graph.json")),
        "--covariances",
        "-o",
        s(&result),
    ]);
    rowslam(&[
        "export",
        s(&result),
        "--rerun",
        s(&dir.join("map.rrd")),
        "--csv",
        s(&dir.join("stalks.csv")),
        "--geojson",
        s(&dir.join("stalks.geojson")),
        "--tum",
        s(&dir.join("trajectory.tum")),
    ]);
    (dir, result)
}

#[test]
fn exports_open_in_rerun_geojson_and_evo() {
    let (dir, result) = exported_run("tools");
    let Some(python) = tools_python() else {
        eprintln!("no Python with rerun-sdk/evo/geojson (run scripts/setup_python.sh): tool checks skipped");
        return;
    };
    let tum = Path::new(ROOT).join("datasets/tum");
    let out = Command::new(python)
        .arg(Path::new(ROOT).join("scripts/check_exports.py"))
        .args(["--rowslam", env!("CARGO_BIN_EXE_rowslam")])
        .args(["--result", s(&result), "--run", s(&dir.join("run"))])
        .args([
            "--rrd",
            s(&dir.join("map.rrd")),
            "--geojson",
            s(&dir.join("stalks.geojson")),
        ])
        .args([
            "--csv",
            s(&dir.join("stalks.csv")),
            "--tum",
            s(&dir.join("trajectory.tum")),
        ])
        .arg("--pair")
        .args([
            tum.join("freiburg1_xyz-groundtruth.txt"),
            tum.join("freiburg1_xyz-rgbdslam.txt"),
        ])
        .arg("--pair")
        .args([
            tum.join("freiburg1_xyz-groundtruth.txt"),
            tum.join("freiburg1_xyz-rgbdslam_drift.txt"),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(summary["ate"].as_array().unwrap().len(), 3, "{summary}");
    assert!(summary["stalks"].as_u64().unwrap() > 20, "{summary}");
}

/// Without Python: the files say what the result says, and the TUM file gives
/// back the trajectory (ATE 0 against itself).
#[test]
fn exports_carry_the_result() {
    let (dir, result) = exported_run("content");
    let map: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
    let stalks = map["stalks"].as_array().unwrap();
    let csv = std::fs::read_to_string(dir.join("stalks.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), stalks.len());
    for (row, stalk) in rows.iter().zip(stalks) {
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells[0], stalk["key"].as_str().unwrap());
        let east: f64 = cells[1].parse().unwrap();
        assert!((east - stalk["ground_point"][0].as_f64().unwrap()).abs() < 1e-6);
        // With covariances every stalk has its 1-σ.
        let sigma: f64 = cells[4].parse().unwrap();
        assert!(sigma > 0.0 && sigma < 0.5, "{row}");
    }
    let geo: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("stalks.geojson")).unwrap())
            .unwrap();
    let origin: GeoOrigin = serde_json::from_value(geo["properties"]["origin"].clone()).unwrap();
    for f in geo["features"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["geometry"]["type"] == "Point")
    {
        let c = f["geometry"]["coordinates"].as_array().unwrap();
        let enu = origin.to_enu(
            c[1].as_f64().unwrap(),
            c[0].as_f64().unwrap(),
            c[2].as_f64().unwrap(),
        );
        let p = &f["properties"];
        assert!((enu.x - p["east_m"].as_f64().unwrap()).abs() < 1e-6);
        assert!((enu.y - p["north_m"].as_f64().unwrap()).abs() < 1e-6);
    }
    let tum = TumTrajectory::read(&dir.join("trajectory.tum")).unwrap();
    assert_eq!(tum.stamps.len(), map["poses"].as_array().unwrap().len());
    assert!(tum.stamps.windows(2).all(|w| w[1] > w[0]));
    let (self_ate, n) = ate(&tum, &tum).unwrap();
    assert!(self_ate < 1e-9 && n == tum.stamps.len(), "{self_ate} {n}");
    // `eval --tum` on the shipped TUM pair: the estimate is within centimetres.
    let tum_dir = Path::new(ROOT).join("datasets/tum");
    let out = rowslam(&[
        "eval",
        "--tum",
        s(&tum_dir.join("freiburg1_xyz-rgbdslam.txt")),
        "--ref",
        s(&tum_dir.join("freiburg1_xyz-groundtruth.txt")),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(
        v["ate_m"].as_f64().unwrap() > 0.001 && v["ate_m"].as_f64().unwrap() < 0.1,
        "{v}"
    );
}

#[test]
fn bad_tum_files_and_missing_origins_are_named_errors() {
    let dir = scratch("errors");
    let bad = dir.join("bad.tum");
    std::fs::write(&bad, "1.0 0 0 0 0 0 0 1\n2.0 1 2 3 0 0\n").unwrap();
    let err = TumTrajectory::read(&bad).unwrap_err().to_string();
    assert!(
        err.contains("bad.tum:2:") && err.contains("expected 8 numbers"),
        "{err}"
    );
    std::fs::write(&bad, "1.0 0 0 0 0 0 0 2\n").unwrap();
    let err = TumTrajectory::read(&bad).unwrap_err().to_string();
    assert!(err.contains("norm"), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_rowslam"))
        .args(["eval", "--tum", s(&bad)])
        .output()
        .unwrap();
    assert!(!out.status.success(), "--tum without --ref must fail");
    let out = Command::new(env!("CARGO_BIN_EXE_rowslam"))
        .args([
            "export",
            s(&dir.join("missing.result.json")),
            "--csv",
            s(&dir.join("x.csv")),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("missing.result.json"),
        "{stderr}"
    );
    assert!(!dir.join("x.csv").exists());
}

/// `ablate --plot` and `eval --plot` write PNG files (checked by their header and
/// size); a folder that does not exist is a named error and leaves nothing.
#[test]
fn plots_are_png_files() {
    let (dir, result) = exported_run("plots");
    let graph = dir.join("run/graph.json");
    let bars = dir.join("ablation.png");
    let along = dir.join("along.png");
    rowslam(&["ablate", s(&graph), "--plot", s(&bars)]);
    rowslam(&["eval", s(&result), "--plot", s(&along)]);
    for png in [&bars, &along] {
        let bytes = std::fs::read(png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", png.display());
        // IHDR: width and height, big-endian, after the 8-byte signature and 8 bytes of chunk header.
        let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        assert!(
            width >= 1000 && bytes.len() > 20_000,
            "{}: {width} px, {} bytes",
            png.display(),
            bytes.len()
        );
    }
    let out = Command::new(env!("CARGO_BIN_EXE_rowslam"))
        .args([
            "eval",
            s(&result),
            "--plot",
            s(&dir.join("no/such/folder/x.png")),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("no/such/folder"),
        "{stderr}"
    );
}
