//! The corn-row commands as a user runs them: simulate → optimize → eval → ablate,
//! their `--json` keys, and the errors a user sees for bad input.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{err, ok, rowslam, s};

fn scratch(name: &str) -> std::path::PathBuf {
    common::scratch("cli", name)
}

#[test]
fn simulate_optimize_eval_and_ablate_from_the_command_line() {
    let dir = scratch("flow");
    let run = dir.join("run");
    let json: serde_json::Value = serde_json::from_str(&ok(&[
        "simulate",
        "--preset",
        "windy",
        "--seed",
        "3",
        "--length-m",
        "6",
        "--set",
        "detector.miss_rate=0.2",
        "-o",
        s(&run),
        "--json",
    ]))
    .unwrap();
    assert!(json["build"]["stalks"].as_u64().unwrap() > 10, "{json}");
    for f in ["scenario.toml", "truth.json", "graph.json"] {
        assert!(run.join(f).exists(), "{f}");
    }
    // The resolved scenario holds the override and reads back as a scenario file.
    let toml = std::fs::read_to_string(run.join("scenario.toml")).unwrap();
    assert!(toml.contains("miss_rate = 0.2") && toml.contains("preset = \"windy\""));
    ok(&[
        "simulate",
        "--scenario",
        s(&run.join("scenario.toml")),
        "--seed",
        "3",
        "-o",
        s(&dir.join("again")),
    ]);
    assert_eq!(
        std::fs::read(run.join("graph.json")).unwrap(),
        std::fs::read(dir.join("again/graph.json")).unwrap()
    );

    let graph = run.join("graph.json");
    for config in ["paper", "joint"] {
        let out: serde_json::Value =
            serde_json::from_str(&ok(&["optimize", s(&graph), "--config", config, "--json"]))
                .unwrap();
        assert_eq!(out["config"], config);
    }
    // --trace: the graph's name, a header, then one line per tried step of the
    // joint solve, as the result file records them.
    let traced_path = dir.join("traced.result.json");
    let traced = rowslam(&["optimize", s(&graph), "--trace", "-o", s(&traced_path)]);
    assert!(traced.status.success());
    let stderr = String::from_utf8_lossy(&traced.stderr);
    let traced: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&traced_path).unwrap()).unwrap();
    let trials = traced["solve"]["trials"].as_array().unwrap();
    assert!(!trials.is_empty());
    assert_eq!(stderr.lines().count(), 2 + trials.len(), "{stderr}");
    assert!(stderr.starts_with(s(&graph)), "{stderr}");

    let lines = ok(&[
        "eval",
        s(&run.join("paper.result.json")),
        s(&run.join("joint.result.json")),
        "--json",
    ]);
    let rows: Vec<serde_json::Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 2);
    for key in [
        "config",
        "eps1_cm",
        "eps2_px",
        "abs_mean_cm",
        "abs_rmse_cm",
        "recall",
        "precision",
        "duplicates",
        "count_error",
        "ate_m",
        "solve_seconds",
    ] {
        assert!(rows.iter().all(|r| r.get(key).is_some()), "missing {key}");
    }
    assert!(rows[1]["abs_rmse_cm"].as_f64().unwrap() < rows[0]["abs_rmse_cm"].as_f64().unwrap());

    // Ablation: Markdown on stdout, CSV beside, JSON rows with the eval keys.
    let csv = dir.join("ablation.csv");
    let md = ok(&["ablate", s(&graph), "--csv", s(&csv)]);
    assert!(
        md.contains("| paper |") && md.contains("| joint − gnss |"),
        "{md}"
    );
    let csv = std::fs::read_to_string(&csv).unwrap();
    assert!(
        csv.starts_with("configuration,eps1_cm") && csv.lines().count() >= 12,
        "{csv}"
    );
    let rows: serde_json::Value =
        serde_json::from_str(&ok(&["ablate", s(&graph), "--json"])).unwrap();
    let rows = rows.as_array().unwrap();
    assert!(rows.iter().any(|r| r["name"] == "joint − odometry"
        && r["error"].as_str().unwrap().contains("unconstrained")));
    assert!(rows
        .iter()
        .any(|r| r["name"] == "joint − sfm_distance" && r["eps1_cm"].is_number()));

    // A kind switched off and a kernel replaced, then evaluated with an explicit truth.
    let out = dir.join("ablated.json");
    ok(&[
        "optimize",
        s(&graph),
        "--disable",
        "sfm_distance",
        "--kernel",
        "stalk_detection=huber:1.345",
        "-o",
        s(&out),
    ]);
    let m: serde_json::Value = serde_json::from_str(&ok(&[
        "eval",
        s(&out),
        "--truth",
        s(&run.join("truth.json")),
        "--json",
    ]))
    .unwrap();
    assert!(m["eps1_cm"].is_number());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_a_message_naming_the_file() {
    let dir = scratch("errors");
    let run = dir.join("run");
    ok(&[
        "simulate",
        "--preset",
        "consistent",
        "--seed",
        "1",
        "--length-m",
        "2",
        "-o",
        s(&run),
    ]);
    let graph = run.join("graph.json");
    let e = err(&[
        "simulate",
        "--preset",
        "consistent",
        "--seed",
        "1",
        "--length-m",
        "2",
        "-o",
        s(&run),
    ]);
    assert!(e.contains("exists") && e.contains("--force"), "{e}");
    assert!(err(&["simulate", "--preset", "swamp", "-o", s(&dir.join("x"))]).contains("swamp"));
    assert!(err(&[
        "simulate",
        "--set",
        "detector.mis_rate=0.1",
        "-o",
        s(&dir.join("x"))
    ])
    .contains("detector.mis_rate"));
    assert!(err(&["simulate", "--offset", "500,0", "-o", s(&dir.join("x"))]).contains("X,Y,Z"));
    assert!(err(&["optimize", s(&graph), "--disable", "teleport"])
        .contains("unknown factor kind 'teleport'"));
    assert!(err(&[
        "optimize",
        s(&graph),
        "--kernel",
        "stalk_detection=bisquare"
    ])
    .contains("unknown robust kernel"));

    // A graph file from a newer rowslam, and a truncated one.
    let mut newer: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&graph).unwrap()).unwrap();
    newer["version"] = 99.into();
    let newer_path = dir.join("newer.json");
    std::fs::write(&newer_path, newer.to_string()).unwrap();
    let e = err(&["optimize", s(&newer_path)]);
    assert!(e.contains("newer.json") && e.contains("version 99"), "{e}");
    let text = std::fs::read_to_string(&graph).unwrap();
    let cut = dir.join("cut.json");
    std::fs::write(&cut, &text[..text.len() / 2]).unwrap();
    let e = err(&["optimize", s(&cut)]);
    assert!(
        e.contains("cut.json") && e.contains("not a rowslam graph file"),
        "{e}"
    );
    assert!(!e.contains("panicked"));
    // Result and truth files from a newer rowslam say so, even with fields unknown here.
    let newer_result = dir.join("newer.result.json");
    std::fs::write(
        &newer_result,
        r#"{"format":"rowslam-result","version":5,"future":1}"#,
    )
    .unwrap();
    assert!(err(&["eval", s(&newer_result)]).contains("rowslam-result version 5 is newer"));
    let newer_truth = dir.join("newer-truth.json");
    std::fs::write(
        &newer_truth,
        r#"{"format":"rowslam-truth","version":5,"future":1}"#,
    )
    .unwrap();
    ok(&["optimize", s(&graph), "-o", s(&dir.join("t.json"))]);
    assert!(
        err(&["eval", s(&dir.join("t.json")), "--truth", s(&newer_truth)])
            .contains("rowslam-truth version 5 is newer")
    );
    // A result without its truth.
    ok(&["optimize", s(&graph), "-o", s(&dir.join("r.json"))]);
    let e = err(&[
        "eval",
        s(&dir.join("r.json")),
        "--truth",
        s(&dir.join("nope.json")),
    ]);
    assert!(e.contains("nope.json") && e.contains("cannot read"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Ten runs in one `optimize` call, one of them corrupted: it is named in the
/// summary and the error, the nine others are solved, evaluated and written.
#[test]
fn batch_optimize_reports_a_corrupt_graph_and_finishes_the_others() {
    let dir = scratch("batch");
    let mut graphs = Vec::new();
    for seed in 1..=10 {
        let run = dir.join(format!("run{seed:02}"));
        ok(&[
            "simulate",
            "--preset",
            "conventional",
            "--seed",
            &seed.to_string(),
            "--length-m",
            "5",
            "-o",
            s(&run),
        ]);
        graphs.push(run.join("graph.json"));
    }
    // Cut run 04's graph in the middle of a record.
    let text = std::fs::read_to_string(&graphs[3]).unwrap();
    std::fs::write(&graphs[3], &text[..text.len() / 2]).unwrap();
    let out_dir = dir.join("results");
    let mut args: Vec<&str> = vec!["optimize", "-j", "2", "-o", s(&out_dir), "--json"];
    args.extend(graphs.iter().map(|g| s(g)));
    let out = rowslam(&args);
    assert!(!out.status.success(), "a failed run must fail the batch");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("run04/graph.json") && stderr.contains("1 of 10 runs failed"),
        "{stderr}"
    );
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 10);
    for (i, line) in lines.iter().enumerate() {
        let name = format!("run{:02}", i + 1);
        assert_eq!(line["run"], name.as_str());
        let result = out_dir.join(format!("{name}.out"));
        if i == 3 {
            assert!(
                line["error"].as_str().unwrap().contains("run04/graph.json"),
                "{line}"
            );
            assert!(!result.exists());
        } else {
            assert!(line["error"].is_null(), "{line}");
            assert!(line["metrics"]["eps1_cm"].as_f64().unwrap() < 3.0, "{line}");
            assert!(line["iterations"].as_u64().unwrap() > 0);
            // The result file is a full result that `eval` reads.
            let table = ok(&["eval", s(&result)]);
            assert!(table.contains("| joint |"), "{table}");
        }
    }
}

/// The field-scale defaults (odometry scale variable `k0`, pose-graph start, 3 m
/// stalk step cap) are on by default and each can be switched off; bad values
/// are refused with the flag's name.
#[test]
fn field_scale_defaults_are_on_and_can_be_switched_off() {
    let dir = scratch("defaults");
    let graph_of = |run: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(run.join("graph.json")).unwrap()).unwrap()
    };
    let has_k0 = |g: &serde_json::Value| {
        g["variables"]
            .as_array()
            .unwrap()
            .iter()
            .any(|v| v["key"] == "k0")
    };
    let pose = |g: &serde_json::Value, key: &str| {
        g["variables"]
            .as_array()
            .unwrap()
            .iter()
            .find(|v| v["key"] == key)
            .unwrap()
            .clone()
    };
    let (on, off) = (dir.join("on"), dir.join("off"));
    let base = [
        "simulate",
        "--preset",
        "conventional",
        "--seed",
        "2",
        "--length-m",
        "6",
    ];
    ok(&[&base[..], &["-o", s(&on)]].concat());
    ok(&[
        &base[..],
        &[
            "--odometry-scale",
            "0",
            "--pose-graph-start",
            "false",
            "-o",
            s(&off),
        ],
    ]
    .concat());
    let (g_on, g_off) = (graph_of(&on), graph_of(&off));
    assert!(has_k0(&g_on) && !has_k0(&g_off));
    // The same measurements, but the pose-graph start moves the initial poses.
    assert_eq!(
        g_on["factors"].as_array().unwrap().len(),
        g_off["factors"].as_array().unwrap().len() + 1
    );
    assert_ne!(pose(&g_on, "x40"), pose(&g_off, "x40"));
    // `--pose-graph-start` alone still means true.
    let flag = dir.join("flag");
    ok(&[&base[..], &["--pose-graph-start", "-o", s(&flag)]].concat());
    assert_eq!(pose(&graph_of(&flag), "x40"), pose(&g_on, "x40"));
    // Cut boxes: moved to their uncut edge by default, their centres with
    // `--cut-boxes centre`; the records are otherwise the same.
    let moved = |g: &serde_json::Value| {
        g["factors"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|f| f["measurement"].get("centre_u").is_some())
            .count()
    };
    let centre = dir.join("centre");
    ok(&[&base[..], &["--cut-boxes", "centre", "-o", s(&centre)]].concat());
    let g_centre = graph_of(&centre);
    assert!(moved(&g_on) > 0 && moved(&g_centre) == 0);
    assert_eq!(
        g_on["factors"].as_array().unwrap().len(),
        g_centre["factors"].as_array().unwrap().len()
    );
    assert!(err(&[
        &base[..],
        &["--cut-boxes", "middle", "-o", s(&dir.join("bad"))]
    ]
    .concat())
    .contains("--cut-boxes"));
    // The cap can be lifted; both solves converge on this short row.
    for cap in ["3", "inf"] {
        let out: serde_json::Value = serde_json::from_str(&ok(&[
            "optimize",
            s(&on.join("graph.json")),
            "--max-stalk-step",
            cap,
            "--json",
            "-o",
            s(&dir.join(format!("cap-{cap}.json"))),
        ]))
        .unwrap();
        assert!(
            out["termination"]
                .as_str()
                .unwrap()
                .starts_with("converged"),
            "{out}"
        );
    }
    assert!(err(&[
        &base[..],
        &["--odometry-scale=-0.1", "-o", s(&dir.join("bad"))]
    ]
    .concat())
    .contains("--odometry-scale"));
    assert!(
        err(&["optimize", s(&on.join("graph.json")), "--max-stalk-step=-1"])
            .contains("--max-stalk-step")
    );
}
