//! The graph file: round trip, versions, and bad records named by file and index.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::Vector3;
use rowslam::graph::io::{GraphFile, GraphFileError, GraphSelection, Measurement, PoseRecord};
use rowslam::graph::key::{G, P, S, X};
use rowslam::graph::{Camera, FactorKind, Intrinsics, Plane3, RobustKernel, Unit3, Value, SE3};

fn small_file() -> GraphFile {
    let camera = Camera {
        name: "side".into(),
        intrinsics: Intrinsics::d435_640x480(),
        body_from_camera: PoseRecord::from(
            &rowslam::frontend::camera::mount(Vector3::zeros(), -Vector3::y(), Vector3::z())
                .unwrap(),
        ),
    };
    let mut f = GraphFile::new(vec![camera], Some(0.76));
    let x0 = SE3::identity();
    f.insert(X(0).key(), &Value::SE3(x0));
    f.insert(X(1).key(), &Value::SE3(x0));
    let up = Unit3::new(Vector3::z()).unwrap();
    f.insert(
        G(0).key(),
        &Value::Plane3(Plane3::through_point(up, Vector3::new(500.0, 0.0, 0.0))),
    );
    f.insert(
        P(0).key(),
        &Value::Plane3(Plane3::through_point(
            Unit3::new(Vector3::y()).unwrap(),
            Vector3::new(500.0, -0.38, 0.0),
        )),
    );
    f.insert(S(0).key(), &Value::Point3(Vector3::new(0.0, -0.38, 0.0)));
    f.add(
        FactorKind::PosePrior,
        &[X(0).key()],
        Measurement::PosePrior { pose: (&x0).into() },
        vec![0.01; 6],
        None,
    );
    f.add(
        FactorKind::Odometry,
        &[X(0).key(), X(1).key()],
        Measurement::Between {
            relative: (&x0).into(),
        },
        vec![0.01; 6],
        None,
    );
    let det = Measurement::StalkDetection {
        camera: 0,
        frame: 1,
        detection: 0,
        track: 7,
        bbox: [300.0, 100.0, 330.0, 400.0],
        centre_u: None,
    };
    f.add(
        FactorKind::StalkDetection,
        &[X(1).key(), S(0).key(), G(0).key()],
        det,
        vec![3.0],
        Some(RobustKernel::Huber(1.345)),
    );
    f.add(
        FactorKind::StalkOnPlane,
        &[S(0).key(), P(0).key()],
        Measurement::PointOnPlane,
        vec![0.03],
        None,
    );
    f.add(
        FactorKind::Gravity,
        &[X(1).key()],
        Measurement::Gravity {
            up: [0.01, -0.02, 1.0],
        },
        vec![0.005; 2],
        None,
    );
    f
}

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("rowslam-graph-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn a_graph_file_reads_back_equal_and_builds_every_factor() {
    let f = small_file();
    let path = temp("round.json");
    f.write(&path).unwrap();
    let back = GraphFile::read(&path).unwrap();
    assert_eq!(back, f);
    let graph = back.to_graph(&GraphSelection::default()).unwrap();
    assert_eq!(graph.len(), 5);
    let values = back.values().unwrap();
    assert!(graph.cost(&values).unwrap().is_finite());
    // Planes keep their anchors 500 m out.
    let Some(Value::Plane3(g)) = values.value(G(0).key()) else {
        panic!()
    };
    assert_eq!(g.anchor().x, 500.0);
    // Ablation drops a kind; a kernel override replaces the file's.
    let mut sel = GraphSelection::default();
    sel.disabled.insert(FactorKind::StalkOnPlane);
    sel.kernels.push((FactorKind::StalkDetection, None));
    let graph = back.to_graph(&sel).unwrap();
    assert_eq!(graph.len(), 4);
    assert!(graph.entries().iter().all(|e| e.kernel.is_none()));
}

/// A detection whose builder placed the axis of a cut box (`centre_u`) reads
/// back with it, leaves it out of the file when unset, and its factor measures
/// (centre_u, v of the box centre): the same residual as an uncut box centred there.
#[test]
fn a_placed_axis_is_what_the_detection_factor_measures() {
    let with_axis = |bbox: [f64; 4], centre_u: Option<f64>| {
        let mut f = small_file();
        for r in &mut f.factors {
            if let Measurement::StalkDetection {
                bbox: b,
                centre_u: c,
                ..
            } = &mut r.measurement
            {
                (*b, *c) = (bbox, centre_u);
            }
        }
        f
    };
    let cut = with_axis([0.0, 100.0, 12.0, 400.0], Some(-3.0));
    let path = temp("cut.json");
    cut.write(&path).unwrap();
    assert_eq!(GraphFile::read(&path).unwrap(), cut);
    assert!(std::fs::read_to_string(&path)
        .unwrap()
        .contains("\"centre_u\":-3.0"));
    small_file().write(&path).unwrap();
    assert!(!std::fs::read_to_string(&path).unwrap().contains("centre_u"));

    let cost = |f: &GraphFile| {
        let graph = f.to_graph(&GraphSelection::default()).unwrap();
        graph.cost(&f.values().unwrap()).unwrap()
    };
    let same_point = with_axis([-18.0, 100.0, 12.0, 400.0], None);
    assert_eq!(cost(&cut), cost(&same_point));
    assert_ne!(
        cost(&cut),
        cost(&with_axis([0.0, 100.0, 12.0, 400.0], None))
    );
}

fn parse_err(text: &str) -> GraphFileError {
    GraphFile::parse(text, "run/graph.json").unwrap_err()
}

#[test]
fn bad_graph_files_are_named_errors() {
    let good = serde_json::to_value(small_file()).unwrap();
    let mut newer = good.clone();
    newer["version"] = 7.into();
    newer["a_field_from_the_future"] = 1.into();
    let e = parse_err(&newer.to_string());
    assert!(
        matches!(e, GraphFileError::NewerVersion { found: 7, .. }),
        "{e}"
    );
    assert!(
        e.to_string().contains("run/graph.json") && e.to_string().contains("newer"),
        "{e}"
    );

    let mut other = good.clone();
    other["format"] = "g2o".into();
    assert!(matches!(
        parse_err(&other.to_string()),
        GraphFileError::Format { .. }
    ));
    assert!(matches!(
        parse_err("{ not json"),
        GraphFileError::Parse { .. }
    ));

    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|v| v["factors"][2]["keys"] = serde_json::json!(["x1", "s0"])),
            "factor 2 (stalk_detection): keys",
        ),
        (
            Box::new(|v| v["factors"][1]["kind"] = "teleport".into()),
            "factor 1: unknown kind 'teleport'",
        ),
        (
            Box::new(|v| v["factors"][2]["sigmas"] = serde_json::json!([3.0, 1.0])),
            "factor 2 (stalk_detection): 2 sigmas",
        ),
        (
            Box::new(|v| v["factors"][2]["measurement"]["camera"] = 4.into()),
            "camera 4 does not exist",
        ),
        (
            Box::new(|v| v["factors"][3]["keys"] = serde_json::json!(["s9", "p0"])),
            "factor 3 (stalk_on_plane) uses s9, which has no initial value",
        ),
        (
            Box::new(|v| v["factors"][2]["kernel"] = "bisquare".into()),
            "unknown robust kernel",
        ),
        (
            Box::new(|v| {
                v["variables"][0]["pose"]["quaternion"] = serde_json::json!([0.0, 0.0, 0.0, 0.0])
            }),
            "variable x0",
        ),
        (
            // Finite components whose norm overflows are not a rotation either.
            Box::new(|v| {
                v["variables"][0]["pose"]["quaternion"] =
                    serde_json::json!([1e200, 1e200, 1e200, 1e200])
            }),
            "variable x0",
        ),
        (
            Box::new(|v| v["factors"][0]["sigmas"][0] = (-1.0).into()),
            "factor 0 (pose_prior)",
        ),
        (
            Box::new(|v| v["factors"][4]["measurement"]["up"] = serde_json::json!([0.0, 0.0, 0.0])),
            "factor 4 (gravity): up is zero or not finite",
        ),
        (
            Box::new(|v| v["factors"][4]["sigmas"] = serde_json::json!([0.005])),
            "factor 4 (gravity): 1 sigmas",
        ),
    ];
    for (edit, expected) in cases {
        let mut v = good.clone();
        edit(&mut v);
        let e = parse_err(&v.to_string()).to_string();
        assert!(
            e.contains(expected) && e.contains("run/graph.json"),
            "expected '{expected}' in: {e}"
        );
    }
}
