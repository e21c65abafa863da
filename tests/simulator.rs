//! The field simulator against its own truth: determinism, offset invariance, field
//! statistics, the consistent preset's noise, detections, GNSS and scenario files.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Vector2, Vector3};
use rowslam::frontend::observations::Detection;
use rowslam::graph::{Unit3, SE3};
use rowslam::sim::{simulate, Scenario, Scene, SimulatedRun};

fn preset(name: &str) -> Scenario {
    Scenario::preset(name).unwrap()
}

fn run(scenario: &Scenario, seed: u64) -> SimulatedRun {
    simulate(scenario, seed).unwrap()
}

fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// world_from_camera of a detection's side camera at its keyframe.
fn camera_pose(run: &SimulatedRun, d: &Detection) -> SE3 {
    let body = run.truth.trajectory[d.keyframe].to_se3().unwrap();
    let body_from_cam = run.measurements.sides[d.camera].body_from_camera().unwrap();
    body.compose(&body_from_cam)
}

#[test]
fn the_same_seed_gives_the_same_bits_and_another_seed_does_not() {
    for name in ["conventional", "windy"] {
        let scenario = preset(name);
        let a = serde_json::to_string(&run(&scenario, 11)).unwrap();
        let b = serde_json::to_string(&run(&scenario, 11)).unwrap();
        let c = serde_json::to_string(&run(&scenario, 12)).unwrap();
        assert!(a == b, "{name}: seed 11 twice differs");
        assert!(a != c, "{name}: seeds 11 and 12 agree");
    }
}

#[test]
fn changing_the_detector_leaves_the_field_and_odometry_alone() {
    let base = preset("conventional");
    let mut other = base.clone();
    other.set("detector.miss_rate=0.3").unwrap();
    let (a, b) = (run(&base, 3), run(&other, 3));
    assert_eq!(a.truth.stalks, b.truth.stalks);
    assert_eq!(a.truth.trajectory, b.truth.trajectory);
    assert_eq!(a.measurements.odometry, b.measurements.odometry);
    assert_ne!(
        a.measurements.detections.len(),
        b.measurements.detections.len()
    );
}

#[test]
fn an_offset_moves_the_world_and_nothing_the_sensors_see() {
    let origin = preset("organic");
    let mut far = origin.clone();
    far.set("run.offset=[500, 0, 0]").unwrap();
    let (a, b) = (run(&origin, 4), run(&far, 4));
    let offset = Vector3::new(500.0, 0.0, 0.0);
    assert_eq!(a.truth.stalks.len(), b.truth.stalks.len());
    for (s, t) in a.truth.stalks.iter().zip(&b.truth.stalks) {
        assert!(
            (t.ground_point - s.ground_point - offset).norm() < 1e-9,
            "stalk {}",
            s.id
        );
        assert_eq!(
            (s.id, s.diameter_m, s.lean_rad),
            (t.id, t.diameter_m, t.lean_rad)
        );
    }
    for (p, q) in a.truth.trajectory.iter().zip(&b.truth.trajectory) {
        let d = Vector3::from(q.translation) - Vector3::from(p.translation) - offset;
        assert!(d.norm() < 1e-9);
        assert_eq!(p.quaternion, q.quaternion);
    }
    let (ma, mb) = (&a.measurements, &b.measurements);
    assert_eq!(ma.front, mb.front);
    assert_eq!(ma.sides, mb.sides);
    assert_eq!(ma.keyframe_stamps, mb.keyframe_stamps);
    assert_eq!(ma.odometry, mb.odometry);
    assert_eq!(ma.ground_planes, mb.ground_planes);
    assert_eq!(ma.corn_lines, mb.corn_lines);
    assert_eq!(ma.detections, mb.detections);
    assert_eq!(ma.matches, mb.matches);
    assert_eq!(a.truth.detection_stalks, b.truth.detection_stalks);
    let prior = |m: &rowslam::frontend::Measurements| {
        Vector3::from(m.first_pose.world_from_body.translation)
    };
    assert!((prior(mb) - prior(ma) - offset).norm() < 1e-9);
    assert_eq!(ma.gnss.len(), mb.gnss.len());
    for (f, g) in ma.gnss.iter().zip(&mb.gnss) {
        assert!((g.position - f.position - offset).norm() < 1e-9);
    }
}

#[test]
fn a_long_conventional_row_has_the_scenarios_spacing_and_scatter() {
    let mut scenario = preset("conventional");
    scenario.set("run.length_m=200").unwrap();
    let seed = 21;
    let run = run(&scenario, seed);
    let scene = Scene::build(&scenario, seed).unwrap();
    let f = &scenario.field;
    // Gaps remove plantings, doubles add stalks: the mean gap shrinks by their rates.
    let expected_spacing =
        f.stalk_spacing_mean_m / ((1.0 - f.gap_probability) * (1.0 + f.double_probability));
    for row in [-1, 1] {
        let stalks: Vec<_> = run.truth.stalks.iter().filter(|s| s.row == row).collect();
        assert!(stalks.len() > 1000, "row {row}: {} stalks", stalks.len());
        let spacings: Vec<f64> = stalks
            .windows(2)
            .map(|w| (w[1].ground_point - w[0].ground_point).xy().norm())
            .collect();
        let (mean, _) = mean_sd(&spacings);
        assert!(
            (mean / expected_spacing - 1.0).abs() < 0.15,
            "row {row}: mean spacing {mean:.4} m, expected {expected_spacing:.4} m"
        );
        let offsets: Vec<f64> = stalks
            .iter()
            .map(|s| scene.lateral_offset(row, &s.ground_point))
            .collect();
        let (centre, sd) = mean_sd(&offsets);
        assert!(
            centre.abs() < 0.005,
            "row {row}: stalks {centre:.4} m off the row line"
        );
        assert!(
            (sd / f.lateral_scatter_m - 1.0).abs() < 0.15,
            "row {row}: lateral scatter {sd:.4} m, scenario {} m",
            f.lateral_scatter_m
        );
        let ids: BTreeSet<u64> = stalks.iter().map(|s| s.id).collect();
        assert_eq!(ids.len(), stalks.len(), "row {row}: stalk ids repeat");
    }
}

#[test]
fn consistent_odometry_residuals_are_white_with_the_reported_sigmas() {
    let mut scenario = preset("consistent");
    scenario.set("run.length_m=60").unwrap();
    let run = run(&scenario, 5);
    let poses: Vec<SE3> = run
        .truth
        .trajectory
        .iter()
        .map(|p| p.to_se3().unwrap())
        .collect();
    let mut whitened: Vec<Vec<f64>> = vec![Vec::new(); 6];
    for o in &run.measurements.odometry {
        let truth = poses[o.from].between(&poses[o.to]);
        let xi = truth.between(&o.relative.to_se3().unwrap()).log();
        for axis in 0..6 {
            whitened[axis].push(xi[axis] / o.sigmas[axis]);
        }
    }
    assert!(whitened[0].len() > 1000);
    for (axis, values) in whitened.iter().enumerate() {
        let (mean, sd) = mean_sd(values);
        assert!((sd - 1.0).abs() < 0.1, "axis {axis}: whitened sd {sd:.3}");
        assert!(mean.abs() < 0.15, "axis {axis}: whitened mean {mean:.3}");
    }
}

/// The gravity observations scatter about the true up with the reported σ on a
/// consistent run (no accelerometer bias), and no more than reported on a
/// conventional one, whose σ includes the bias that tilts them all alike.
#[test]
fn gravity_observations_scatter_about_the_true_up_as_reported() {
    for (name, low, high) in [("consistent", 0.85, 1.15), ("conventional", 0.3, 1.15)] {
        let mut scenario = preset(name);
        scenario.set("run.length_m=60").unwrap();
        let run = run(&scenario, 5);
        let gravity = &run.measurements.gravity;
        assert_eq!(gravity.len(), run.truth.trajectory.len(), "{name}");
        let mut whitened = Vec::new();
        for o in gravity {
            let truth = run.truth.trajectory[o.keyframe].to_se3().unwrap();
            let up = truth.rotation.inverse().act(&Vector3::z());
            let tilt = Unit3::new(up).unwrap().basis().transpose() * o.up;
            whitened.extend([tilt.x / o.sigma, tilt.y / o.sigma]);
        }
        let square = whitened.iter().map(|v| v * v).sum::<f64>() / whitened.len() as f64;
        assert!(
            (low..high).contains(&square),
            "{name}: mean whitened² {square:.3}"
        );
        if name == "consistent" {
            let (mean, _) = mean_sd(&whitened);
            assert!(mean.abs() < 0.1, "whitened mean {mean:.3}");
        }
    }
}

#[test]
fn conventional_odometry_drifts_beyond_its_white_noise() {
    let run = run(&preset("conventional"), 5);
    let poses: Vec<SE3> = run
        .truth
        .trajectory
        .iter()
        .map(|p| p.to_se3().unwrap())
        .collect();
    let (mut true_length, mut measured_length) = (0.0, 0.0);
    for o in &run.measurements.odometry {
        true_length += poses[o.from].between(&poses[o.to]).translation.norm();
        measured_length += o.relative.to_se3().unwrap().translation.norm();
    }
    let scale = measured_length / true_length - 1.0;
    assert!(
        scale.abs() > 0.005 && scale.abs() < 0.04,
        "scale error {scale:.4}"
    );
}

/// Pixel distance from a detection's box centre to the projection of its true
/// stalk's axis s + h·n_g, in the σ of the detection.
fn axis_residuals(run: &SimulatedRun, scene: &Scene) -> Vec<f64> {
    let stalks: BTreeMap<u64, _> = run.truth.stalks.iter().map(|s| (s.id, s)).collect();
    run.measurements
        .detections
        .iter()
        .filter_map(|d| {
            let stalk = stalks[&run.truth.detection_stalks[d.id]?];
            let cam_from_world = camera_pose(run, d).inverse();
            let k = &run.measurements.sides[d.camera].intrinsics;
            let s = stalk.ground_point;
            let n = scene.ground.normal(s.x, s.y);
            let a = k.project(&cam_from_world.transform_point(&s)).unwrap();
            let b = k
                .project(&cam_from_world.transform_point(&(s + n * 0.3)))
                .unwrap();
            let dir = (b - a).normalize();
            let off = d.centre() - a;
            Some((off.x * dir.y - off.y * dir.x).abs() / d.sigma_px)
        })
        .collect()
}

#[test]
fn consistent_box_centres_lie_on_the_projected_axis_within_their_sigma() {
    let scenario = preset("consistent");
    let seed = 8;
    let run = run(&scenario, seed);
    let scene = Scene::build(&scenario, seed).unwrap();
    let r = axis_residuals(&run, &scene);
    assert!(r.len() > 1000, "{} detections", r.len());
    assert_eq!(
        r.len(),
        run.measurements.detections.len(),
        "consistent has no false positives"
    );
    let beyond = r.iter().filter(|v| **v > 4.0).count();
    assert!(beyond * 500 <= r.len(), "{beyond} of {} beyond 4σ", r.len());
    let rms = (r.iter().map(|v| v * v).sum::<f64>() / r.len() as f64).sqrt();
    assert!((rms - 1.0).abs() < 0.1, "whitened RMS distance {rms:.3}");
}

#[test]
fn conventional_box_centres_stray_from_the_axis_more_than_consistent_ones() {
    let scenario = preset("conventional");
    let run = run(&scenario, 8);
    let scene = Scene::build(&scenario, 8).unwrap();
    let r = axis_residuals(&run, &scene);
    let rms = (r.iter().map(|v| v * v).sum::<f64>() / r.len() as f64).sqrt();
    assert!(
        rms > 1.2,
        "unmodelled lean and occlusion should show: RMS {rms:.2}σ"
    );
}

#[test]
fn every_box_is_inside_its_image_and_ids_run_in_order() {
    for name in Scenario::PRESETS {
        let run = run(&preset(name), 2);
        let m = &run.measurements;
        assert!(!m.detections.is_empty(), "{name}: no detections");
        assert_eq!(m.detections.len(), run.truth.detection_stalks.len());
        for (i, d) in m.detections.iter().enumerate() {
            let k = &m.sides[d.camera].intrinsics;
            let [u0, v0, u1, v1] = d.bbox;
            assert_eq!(d.id, i, "{name}");
            assert!(
                0.0 <= u0
                    && u0 < u1
                    && u1 <= k.width as f64
                    && 0.0 <= v0
                    && v0 < v1
                    && v1 <= k.height as f64,
                "{name}: detection {i} box {:?}",
                d.bbox
            );
            assert!(
                u1 - u0 >= run.scenario.detector.min_box_px,
                "{name}: box {i} too narrow"
            );
        }
        assert!(m
            .detections
            .windows(2)
            .all(|w| w[0].keyframe <= w[1].keyframe));
    }
}

#[test]
fn gnss_fixes_come_only_from_the_headlands() {
    let mut scenario = preset("conventional");
    scenario.set("run.offset=[10, -20, 3]").unwrap();
    let run = run(&scenario, 6);
    let length = scenario.run.length_m;
    let (mut before, mut after) = (0, 0);
    for fix in &run.measurements.gnss {
        let truth = Vector3::from(run.truth.trajectory[fix.keyframe].translation);
        let x = truth.x - 10.0;
        assert!(
            x < 0.0 || x > length,
            "fix at keyframe {} inside the row (x = {x:.2})",
            fix.keyframe
        );
        if x < 0.0 {
            before += 1;
        } else {
            after += 1;
        }
        assert!(
            (fix.position - truth).norm() < 6.0 * fix.sigma,
            "fix {} far off",
            fix.keyframe
        );
    }
    assert!(
        before >= 3 && after >= 3,
        "{before} fixes before the row, {after} after"
    );
}

#[test]
fn the_first_pose_prior_is_near_the_first_true_pose() {
    let run = run(&preset("consistent"), 6);
    let truth = run.truth.trajectory[0].to_se3().unwrap();
    let prior = &run.measurements.first_pose;
    let xi = truth
        .between(&prior.world_from_body.to_se3().unwrap())
        .log();
    for axis in 0..6 {
        assert!(
            xi[axis].abs() < 5.0 * prior.sigmas[axis],
            "axis {axis}: {}",
            xi[axis]
        );
    }
}

#[test]
fn consistent_planes_match_the_true_ground_and_row() {
    let scenario = preset("consistent");
    let run = run(&scenario, 9);
    let scene = Scene::build(&scenario, 9).unwrap();
    let n_world = scene.ground.normal(0.0, 0.0);
    let v_world = scene.row_direction(0.0);
    let body_from_front = run.measurements.front.body_from_camera().unwrap();
    let (mut normal_err, mut d_err, mut line_err) = (Vec::new(), Vec::new(), Vec::new());
    for (g, l) in run
        .measurements
        .ground_planes
        .iter()
        .zip(&run.measurements.corn_lines)
    {
        let cam = run.truth.trajectory[g.keyframe]
            .to_se3()
            .unwrap()
            .compose(&body_from_front);
        let n_cam = cam.rotation.inverse().act(&n_world);
        let on_plane = scene.ground.point(0.0, 0.0);
        let d_cam = -n_world.dot(&on_plane) + n_world.dot(&cam.translation);
        normal_err.push(n_cam.dot(&g.normal).clamp(-1.0, 1.0).acos() / g.sigma_normal);
        d_err.push((g.d - d_cam) / g.sigma_d);
        let v_cam = cam.rotation.inverse().act(&v_world);
        line_err.push(v_cam.dot(&l.direction).clamp(-1.0, 1.0).acos() / l.sigma);
    }
    // Angles of a 2-D N(0, σ²) tangent error are Rayleigh: mean σ·√(π/2).
    let rayleigh = (std::f64::consts::PI / 2.0).sqrt();
    let (normal_mean, _) = mean_sd(&normal_err);
    let (line_mean, _) = mean_sd(&line_err);
    assert!(
        (normal_mean / rayleigh - 1.0).abs() < 0.1,
        "ground normal error {normal_mean:.3}σ"
    );
    assert!(
        (line_mean / rayleigh - 1.0).abs() < 0.1,
        "corn line error {line_mean:.3}σ"
    );
    let (_, d_sd) = mean_sd(&d_err);
    assert!((d_sd - 1.0).abs() < 0.1, "ground d whitened sd {d_sd:.3}");
}

#[test]
fn consistent_matches_agree_with_the_true_camera_motion() {
    let run = run(&preset("consistent"), 10);
    let m = &run.measurements;
    let sigma = run.scenario.features.pixel_sigma_px;
    let mut distances = Vec::new();
    for fm in &m.matches {
        let k = &m.sides[fm.camera].intrinsics;
        let body_from_cam = m.sides[fm.camera].body_from_camera().unwrap();
        let cam = |i: usize| {
            run.truth.trajectory[i]
                .to_se3()
                .unwrap()
                .compose(&body_from_cam)
        };
        let b_from_a = cam(fm.frame_b).between(&cam(fm.frame_a));
        let (r, t) = (b_from_a.rotation.matrix(), b_from_a.translation);
        for p in &fm.pairs {
            // The epipolar line of a's ray in b: through the projections of two depths.
            let ray = k.ray(&Vector2::new(p[0], p[1]));
            let near = k.project(&(r * (ray * 0.2) + t));
            let far = k.project(&(r * (ray * 2.0) + t));
            let (Some(near), Some(far)) = (near, far) else {
                continue;
            };
            let dir = (far - near).normalize();
            let off = Vector2::new(p[2], p[3]) - near;
            distances.push((off.x * dir.y - off.y * dir.x).abs() / sigma);
        }
    }
    assert!(distances.len() > 5000, "{} matches", distances.len());
    let far_off = distances.iter().filter(|d| **d > 6.0).count();
    assert!(
        far_off * 200 <= distances.len(),
        "{far_off} of {} off their epipolar lines",
        distances.len()
    );
}

/// The label most of a track's detections carry (`None` counts as a label).
fn track_labels(run: &SimulatedRun) -> BTreeMap<u64, Vec<Option<u64>>> {
    let mut tracks: BTreeMap<u64, Vec<Option<u64>>> = BTreeMap::new();
    for d in &run.measurements.detections {
        tracks
            .entry(d.track)
            .or_default()
            .push(run.truth.detection_stalks[d.id]);
    }
    tracks
}

#[test]
fn organic_false_positives_come_in_the_configured_shares() {
    let mut scenario = preset("organic");
    scenario.set("run.length_m=60").unwrap();
    let run = run(&scenario, 12);
    let total = run.measurements.detections.len() as f64;
    let (mut weed_tracks, mut swapped) = (0.0, 0.0);
    for labels in track_labels(&run).values() {
        if labels.iter().all(|l| l.is_none()) {
            weed_tracks += labels.len() as f64;
            continue;
        }
        let mut counts: BTreeMap<Option<u64>, usize> = BTreeMap::new();
        for l in labels {
            *counts.entry(*l).or_default() += 1;
        }
        let majority = counts.values().max().copied().unwrap_or(0);
        swapped += (labels.len() - majority) as f64;
    }
    let d = &scenario.detector;
    let weed_share = weed_tracks / total;
    assert!(
        (weed_share - d.weed_track_rate).abs() < 0.05,
        "weed-track share {weed_share:.3}"
    );
    let swap_share = swapped / total;
    assert!(
        swap_share > 0.5 * d.mis_association_rate && swap_share < 1.2 * d.mis_association_rate,
        "mis-associated share {swap_share:.3}"
    );
}

#[test]
fn long_misses_split_tracks_unless_breaking_is_off() {
    let count_split = |run: &SimulatedRun| {
        let mut tracks_of: BTreeMap<u64, BTreeSet<u64>> = BTreeMap::new();
        for d in &run.measurements.detections {
            if let Some(id) = run.truth.detection_stalks[d.id] {
                tracks_of.entry(id).or_default().insert(d.track);
            }
        }
        tracks_of.values().filter(|t| t.len() > 1).count()
    };
    let mut scenario = preset("conventional");
    scenario.set("detector.mis_association_rate=0").unwrap();
    scenario.set("detector.miss_burst_frames=4").unwrap();
    assert!(count_split(&run(&scenario, 13)) > 0);
    scenario.set("detector.track_break_frames=0").unwrap();
    assert_eq!(count_split(&run(&scenario, 13)), 0);
}

#[test]
fn set_names_unknown_keys_and_bad_values() {
    let mut s = preset("conventional");
    let cases = [
        ("detector.mis_rate=0.2", "detector.mis_rate"),
        ("nosuch.key=1", "nosuch"),
        ("detector.miss_rate=\"high\"", "detector.miss_rate"),
        ("detector.miss_rate=high", "detector.miss_rate"),
        (
            "detector.track_break_frames=-1",
            "detector.track_break_frames",
        ),
        (
            "detector.track_break_frames=1.5",
            "detector.track_break_frames",
        ),
        ("run.offset=[1, 2]", "run.offset"),
        ("run=3", "run"),
        ("detector.miss_rate.x=3", "detector.miss_rate"),
        ("preset=organic", "preset"),
        ("detector.miss_rate", "dotted.key=value"),
    ];
    for (assignment, named) in cases {
        let err = s.set(assignment).unwrap_err().to_string();
        assert!(err.contains(named), "`{assignment}`: {err}");
    }
    assert_eq!(
        s,
        preset("conventional"),
        "a failed set changed the scenario"
    );
    s.set("detector.false_positive_rate=0.3").unwrap_err();
    s.set("field.row_spacing_m = 1").unwrap();
    assert_eq!(s.field.row_spacing_m, 1.0);
    s.set("cameras.side_intrinsics = { fx = 600, fy = 600 }")
        .unwrap();
    assert_eq!(
        (s.cameras.side_intrinsics.fx, s.cameras.side_intrinsics.cx),
        (600.0, 320.0)
    );
    s.set("features.frame_gaps=[1, 5]").unwrap();
    assert_eq!(s.features.frame_gaps, vec![1, 5]);
}

#[test]
fn validate_names_the_parameter_out_of_range() {
    for name in Scenario::PRESETS {
        preset(name).validate().unwrap();
    }
    let cases = [
        ("detector.miss_rate=1.5", "detector.miss_rate"),
        ("detector.weed_track_rate=-0.1", "detector.weed_track_rate"),
        ("field.lateral_scatter_m=-0.01", "field.lateral_scatter_m"),
        ("gnss.sigma_m=0", "gnss.sigma_m"),
        (
            "odometry.sigmas=[0.001, 0.001, 0, 0.001, 0.001, 0.001]",
            "odometry.sigmas[2]",
        ),
        ("cameras.side_cameras=3", "cameras.side_cameras"),
        ("cameras.side_distance_m=0.9", "cameras.side_distance_m"),
        ("field.diameter_max_m=0.01", "field.diameter_max_m"),
        ("run.speed_mps=0", "run.speed_mps"),
        ("features.frame_gaps=[0]", "features.frame_gaps"),
    ];
    for (assignment, named) in cases {
        let mut s = preset("conventional");
        s.set(assignment).unwrap();
        let err = s.validate().unwrap_err().to_string();
        assert!(err.contains(named), "`{assignment}`: {err}");
        let sim_err = simulate(&s, 1).unwrap_err().to_string();
        assert_eq!(sim_err, err, "simulate validates first");
    }
    // A crawl with few keyframes still draws every IMU sample: ~7e9 here,
    // refused at validation with the limit, before anything is allocated.
    let mut s = preset("conventional");
    s.set("run.speed_mps=1e-6").unwrap();
    s.set("run.keyframe_rate_hz=1e-6").unwrap();
    let err = s.validate().unwrap_err().to_string();
    assert!(
        err.contains("run.speed_mps") && err.contains("imu.rate_hz") && err.contains("1e8"),
        "{err}"
    );
}

#[test]
fn a_written_scenario_reads_back_equal() {
    for name in Scenario::PRESETS {
        let mut s = preset(name);
        s.set("run.offset=[500.25, -3, 0.1]").unwrap();
        s.set("detector.miss_rate=0.137").unwrap();
        s.set("features.frame_gaps=[2]").unwrap();
        let text = s.to_toml();
        assert!(text.contains(&format!("preset = \"{name}\"")));
        let back = Scenario::from_toml_str(&text, "scenario.toml").unwrap();
        assert_eq!(back, s, "{name}");
    }
}

#[test]
fn a_scenario_file_overrides_its_preset_and_names_its_mistakes() {
    let s = Scenario::from_toml_str(
        "preset = \"organic\"\n[detector]\nmiss_rate = 0.3\n[run]\nlength_m = 10\n",
        "field.toml",
    )
    .unwrap();
    let mut expected = preset("organic");
    expected.detector.miss_rate = 0.3;
    expected.run.length_m = 10.0;
    assert_eq!(s, expected);

    let cases = [
        ("[detector]\nmis_rate = 0.3\n", "detector.mis_rate"),
        ("[detectors]\nmiss_rate = 0.3\n", "detectors"),
        ("[run]\nlength_m = \"long\"\n", "run.length_m"),
        ("preset = \"swampy\"\n", "swampy"),
        ("[run\nlength_m = 3\n", "field.toml"),
    ];
    for (text, named) in cases {
        let err = Scenario::from_toml_str(text, "field.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(named) && err.contains("field.toml"),
            "{text:?}: {err}"
        );
    }
    let missing = Scenario::from_toml_file(std::path::Path::new("/nonexistent/field.toml"));
    assert!(missing
        .unwrap_err()
        .to_string()
        .contains("/nonexistent/field.toml"));
}

#[test]
fn presets_differ_where_they_say() {
    let conventional = run(&preset("conventional"), 14);
    let organic = run(&preset("organic"), 14);
    let none_share = |r: &SimulatedRun| {
        r.truth
            .detection_stalks
            .iter()
            .filter(|l| l.is_none())
            .count() as f64
            / r.truth.detection_stalks.len() as f64
    };
    assert!(none_share(&organic) > 2.0 * none_share(&conventional));
    let consistent = run(&preset("consistent"), 14);
    assert_eq!(consistent.measurements.sides.len(), 2);
    assert!(consistent
        .truth
        .detection_stalks
        .iter()
        .all(|l| l.is_some()));
    assert!(Scenario::preset("swampy")
        .unwrap_err()
        .to_string()
        .contains("conventional"));
}

#[test]
fn the_documented_scenario_file_is_the_conventional_preset() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("datasets/scenarios/conventional.toml");
    let documented = Scenario::from_toml_file(&path).unwrap();
    assert_eq!(documented, preset("conventional"));
    // Every key written out, not left to the preset: the raw table is the whole preset.
    let raw: toml::Table = std::fs::read_to_string(&path).unwrap().parse().unwrap();
    assert_eq!(raw, toml::Table::try_from(preset("conventional")).unwrap());
}
