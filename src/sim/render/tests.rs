//! Checks of the renderer against independent truth: the analytic ground, the
//! projection of a stalk's cylinder, occlusion, determinism and colour.

use nalgebra::Vector3;

use super::*;
use crate::frontend::camera::mount;
use crate::graph::SO3;
use crate::sim::Scenario;

/// A named camera pose on the rover at x.
type Mount = (&'static str, fn(&Scene, f64) -> SE3);

fn scene(preset: &str, length_m: f64, seed: u64) -> Scene {
    let mut s = Scenario::preset(preset).unwrap();
    s.run.length_m = length_m;
    Scene::build(&s, seed).unwrap()
}

/// world_from_camera of a camera on a rover at x on the centre line.
fn camera(
    scene: &Scene,
    x: f64,
    position: Vector3<f64>,
    forward: Vector3<f64>,
    up: Vector3<f64>,
) -> SE3 {
    let body = SE3::new(SO3::identity(), scene.centre_point(x));
    body.compose(&mount(position, forward, up).unwrap())
}

fn front(scene: &Scene, x: f64) -> SE3 {
    let t = 18f64.to_radians();
    camera(
        scene,
        x,
        Vector3::new(0.2, 0.0, 0.3),
        Vector3::new(t.cos(), 0.0, -t.sin()),
        Vector3::new(t.sin(), 0.0, t.cos()),
    )
}

fn side(scene: &Scene, x: f64) -> SE3 {
    let t = 20f64.to_radians();
    let inset = 0.5 * scene.row_spacing_m - 0.35;
    camera(
        scene,
        x,
        Vector3::new(0.0, -inset, 0.2),
        Vector3::new(0.0, -t.cos(), -t.sin()),
        Vector3::new(0.0, -t.sin(), t.cos()),
    )
}

/// A ground-facing back camera: 0.3 m up, looking back and 60° down.
fn back(scene: &Scene, x: f64) -> SE3 {
    let t = 60f64.to_radians();
    camera(
        scene,
        x,
        Vector3::new(-0.25, 0.0, 0.3),
        Vector3::new(-t.cos(), 0.0, -t.sin()),
        Vector3::new(-t.sin(), 0.0, t.cos()),
    )
}

fn view(world_from_camera: SE3, time_s: f64) -> View {
    View {
        intrinsics: Intrinsics::d435_640x480(),
        world_from_camera,
        time_s,
        noise_seed: 11,
    }
}

/// The ray parameter where the ray meets the ground, by bisection (independent
/// of the renderer's Newton solver).
fn bisect_ground(ground: &Ground, c: &Vector3<f64>, d: &Vector3<f64>) -> Option<f64> {
    let f = |t: f64| {
        let p = c + d * t;
        p.z - ground.height(p.x, p.y)
    };
    let (mut lo, mut hi) = (0.0, 0.0);
    let mut t = 0.0;
    while t < 10.0 {
        if f(t) < 0.0 {
            hi = t;
            break;
        }
        lo = t;
        t += 0.002;
    }
    if hi == 0.0 {
        return None;
    }
    for _ in 0..80 {
        let m = 0.5 * (lo + hi);
        if f(m) > 0.0 {
            lo = m;
        } else {
            hi = m;
        }
    }
    Some(0.5 * (lo + hi))
}

fn bare(params: &mut RenderParams) {
    params.weeds.ground_per_m2 = 0.0;
    params.background_rows = 0;
}

#[test]
fn ground_depth_matches_the_analytic_height_field() {
    // An undulating field, and a plane one (consistent: a single tilted plane).
    for (preset, relief) in [
        ("conventional", 0.0),
        ("conventional", 0.003),
        ("consistent", 0.0),
    ] {
        let sc = scene(preset, 2.0, 5);
        let mut p = RenderParams::default();
        bare(&mut p);
        p.soil.relief_m = relief;
        // The rows start 6 m ahead of the front camera: draw no plants that far.
        p.max_distance_m = 2.0;
        let r = RenderScene::new(&sc, &p, 2).unwrap();
        // In the headland, 2.5 m before the first stalk: only ground in view.
        for pose in [back(&sc, -2.5), front(&sc, -6.0)] {
            let v = view(pose, 0.0);
            let z = r.true_depth_m(&v);
            let k = &v.intrinsics;
            let rot = *pose.rotation.matrix();
            let mut worst: f64 = 0.0;
            let mut checked = 0;
            for j in (3..480).step_by(37) {
                for i in (5..640).step_by(41) {
                    let d = rot
                        * Vector3::new(
                            (i as f64 + 0.5 - k.cx) / k.fx,
                            (j as f64 + 0.5 - k.cy) / k.fy,
                            1.0,
                        );
                    let want = bisect_ground(&sc.ground, &pose.translation, &d);
                    let got = z[j * 640 + i];
                    match want {
                        Some(t) if t < 8.0 => {
                            // Beyond the interpolation allowance, a tenth of the sensor noise.
                            worst = worst.max((f64::from(got) - t).abs() - soil::tolerance(t));
                            checked += 1;
                        }
                        Some(_) => {}
                        None => assert!(!(got < 9.9), "pixel {i},{j}: {got} but no ground"),
                    }
                }
            }
            assert!(checked > 50);
            // 1 mm without relief; the relief adds up to ±1.5 mm along the normal.
            let tol = if relief == 0.0 { 1e-3 } else { 4e-3 };
            assert!(
                worst < tol,
                "{preset}, relief {relief}: worst depth error {worst} m beyond the allowance"
            );
        }
    }
}

/// The box of the visible part of a tapered cylinder, from dense samples of its
/// surface above the ground, clipped to the image (pixel edges).
fn cylinder_box(
    sc: &Scene,
    stalk: &crate::sim::scene::Stalk,
    pose: &SE3,
    k: &Intrinsics,
) -> [f64; 4] {
    let stem = &stalk.stem;
    let (e1, e2) = plants::basis(&stem.axis);
    let cam = pose.inverse();
    let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for hi in 0..=400 {
        let h = -0.05 + (stem.height_m + 0.05) * hi as f64 / 400.0;
        let r = 0.5 * stem.diameter_m * (1.0 - 0.4 * h / stem.height_m);
        for ai in 0..720 {
            let a = std::f64::consts::TAU * ai as f64 / 720.0;
            let p = stem.ground_point + stem.axis * h + (e1 * a.cos() + e2 * a.sin()) * r;
            if p.z < sc.ground.height(p.x, p.y) {
                continue;
            }
            let q = cam.transform_point(&p);
            if let Some(px) = k.project(&q).filter(|px| k.contains(px)) {
                b[0] = b[0].min(px.x);
                b[1] = b[1].min(px.y);
                b[2] = b[2].max(px.x);
                b[3] = b[3].max(px.y);
            }
        }
    }
    [
        b[0].max(0.0),
        b[1].max(0.0),
        b[2].min(k.width as f64),
        b[3].min(k.height as f64),
    ]
}

#[test]
fn a_lone_stalk_fills_the_box_of_its_cylinder() {
    let mut sc = scene("conventional", 4.0, 8);
    let keep = sc
        .stalks
        .iter()
        .position(|s| s.row == -1 && s.stem.ground_point.x > 2.0)
        .unwrap();
    let stalk = sc.stalks[keep].clone();
    sc.stalks = vec![stalk.clone()];
    sc.weeds.clear();
    let mut p = RenderParams::default();
    bare(&mut p);
    p.growth_stage = 5;
    p.leaves.length_scale = 0.1;
    let r = RenderScene::new(&sc, &p, 1).unwrap();
    let pose = side(&sc, stalk.stem.ground_point.x + 0.05);
    let v = view(pose, 0.0);
    let frame = r.render(&v);
    let boxes = visible_boxes(&frame, 10);
    assert_eq!(boxes.len(), 1, "{boxes:?}");
    let got = &boxes[0];
    assert_eq!(got.stalk_id, stalk.id);
    let want = cylinder_box(&sc, &stalk, &pose, &v.intrinsics);
    let err = [
        got.x_min - want[0],
        got.y_min - want[1],
        got.x_max - want[2],
        got.y_max - want[3],
    ];
    assert!(
        err.iter().all(|e| e.abs() <= 2.0),
        "got {got:?}, want {want:?}"
    );
    assert!(
        got.x_max - got.x_min > 20.0,
        "a 1.5–3 cm stalk at 0.35 m is 25–50 px wide"
    );
}

#[test]
fn a_leaf_in_front_of_a_stalk_hides_it() {
    let mut sc = scene("conventional", 4.0, 8);
    sc.stalks
        .retain(|s| s.row == -1 && (1.5..2.5).contains(&s.stem.ground_point.x));
    sc.weeds.clear();
    let mut p = RenderParams::default();
    bare(&mut p);
    p.growth_stage = 5;
    p.leaves.length_scale = 0.1;
    let pose = side(&sc, 2.0);
    let v = view(pose, 0.0);
    let open = RenderScene::new(&sc, &p, 1).unwrap();
    let (ids_open, z_open) = (open.render(&v).stalk_id, open.true_depth_m(&v));
    p.growth_stage = 12;
    p.leaves.length_scale = 1.0;
    let leafy = RenderScene::new(&sc, &p, 1).unwrap();
    let (ids_leafy, z_leafy) = (leafy.render(&v).stalk_id, leafy.true_depth_m(&v));
    let hidden: Vec<usize> = (0..ids_open.len())
        .filter(|&i| ids_open[i] != 0 && ids_leafy[i] == 0)
        .collect();
    assert!(
        hidden.len() > 200,
        "only {} stalk pixels hidden by leaves",
        hidden.len()
    );
    // Where a stalk pixel disappeared, something nearer (a leaf) took it.
    let nearer = hidden
        .iter()
        .filter(|&&i| z_leafy[i] < z_open[i] - 1e-3)
        .count();
    assert!(
        nearer as f64 > 0.95 * hidden.len() as f64,
        "{nearer} of {}",
        hidden.len()
    );
}

#[test]
fn the_same_view_renders_byte_identically_even_in_parallel() {
    use rayon::prelude::*;
    let sc = scene("windy", 3.0, 2);
    let r = RenderScene::new(&sc, &RenderParams::for_preset("windy"), 4).unwrap();
    let views: Vec<View> = [0.0, 0.1, 0.2]
        .iter()
        .map(|t| view(side(&sc, 1.0 + t), *t))
        .collect();
    let serial: Vec<Frame> = views.iter().map(|v| r.render(v)).collect();
    let parallel: Vec<Frame> = views.par_iter().map(|v| r.render(v)).collect();
    assert!(serial == parallel);
    let again = RenderScene::new(&sc, &RenderParams::for_preset("windy"), 4).unwrap();
    assert!(again.render(&views[0]) == serial[0]);
    assert!(serial[0].depth_mm.iter().filter(|&&d| d > 0).count() > 100_000);
}

#[test]
fn leaves_move_only_in_the_wind_and_the_back_view_is_static_soil() {
    let still = scene("conventional", 3.0, 2);
    let r = RenderScene::new(&still, &RenderParams::default(), 1).unwrap();
    let pose = side(&still, 1.5);
    assert!(r.render(&view(pose, 0.0)).rgb == r.render(&view(pose, 0.4)).rgb);

    let windy = scene("windy", 3.0, 2);
    let r = RenderScene::new(&windy, &RenderParams::for_preset("windy"), 1).unwrap();
    let pose = side(&windy, 1.5);
    let (a, b) = (r.render(&view(pose, 0.0)), r.render(&view(pose, 0.4)));
    let changed = a.rgb.iter().zip(&b.rgb).filter(|(x, y)| x != y).count();
    assert!(changed > 10_000, "only {changed} bytes changed in the wind");
}

#[test]
fn soil_is_brown_plants_are_green() {
    let sc = scene("organic", 4.0, 3);
    let r = RenderScene::new(&sc, &RenderParams::for_preset("organic"), 1).unwrap();
    let frame = r.render(&view(side(&sc, 2.0), 0.0));
    let mean = |pick: &dyn Fn(usize) -> bool| {
        let mut s = [0f64; 3];
        let mut n = 0.0f64;
        for i in (0..frame.stalk_id.len()).filter(|&i| pick(i)) {
            for (c, v) in s.iter_mut().enumerate() {
                *v += f64::from(frame.rgb[3 * i + c]);
            }
            n += 1.0;
        }
        s.map(|v| v / n.max(1.0))
    };
    let stalks = mean(&|i| frame.stalk_id[i] != 0);
    assert!(
        stalks[1] > stalks[0] && stalks[1] > stalks[2],
        "stalks {stalks:?}"
    );
    // The back camera sees mostly bare ground: brownish (R > G > B).
    let back_frame = r.render(&view(back(&sc, 2.0), 0.0));
    let mut s = [0f64; 3];
    for px in back_frame.rgb.chunks(3) {
        for c in 0..3 {
            s[c] += f64::from(px[c]);
        }
    }
    assert!(s[0] > s[1] && s[1] > s[2], "back view {s:?}");
    let greenish = frame.rgb.chunks(3).filter(|p| p[1] > p[0]).count() as f64 / (640.0 * 480.0);
    assert!(
        (0.2..0.98).contains(&greenish),
        "green fraction of the side view {greenish}"
    );
}

/// Milliseconds per frame at V12, organic, for each camera (single thread):
/// `cargo test --release --lib sim::render::tests::speed -- --ignored --nocapture`.
#[test]
#[ignore]
fn speed() {
    let sc = scene("organic", 10.0, 1);
    let mut p = RenderParams::for_preset("organic");
    p.growth_stage = 12;
    let t0 = std::time::Instant::now();
    let r = RenderScene::new(&sc, &p, 1).unwrap();
    println!(
        "RenderScene::new: {:.0} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
    let cams: [Mount; 3] = [("front", front), ("side", side), ("back", back)];
    for (name, pose) in cams {
        let n = 20;
        let t0 = std::time::Instant::now();
        let mut bytes = 0;
        for f in 0..n {
            let x = 3.0 + 0.03 * f as f64;
            bytes += r.render(&view(pose(&sc, x), 0.1 * f as f64)).rgb.len();
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3 / n as f64;
        let v = view(pose(&sc, 3.0), 0.0);
        let t1 = std::time::Instant::now();
        let (_, tris, _) = r.rasterize_plants(&v);
        let raster = t1.elapsed().as_secs_f64() * 1e3;
        let t1 = std::time::Instant::now();
        let k = &v.intrinsics;
        let rot = *v.world_from_camera.rotation.matrix();
        let ray = |u: f64, w: f64| rot * Vector3::new((u - k.cx) / k.fx, (w - k.cy) / k.fy, 1.0);
        soil::ground_depth(
            &sc.ground,
            &v.world_from_camera.translation,
            &ray,
            640,
            480,
            60.0,
        );
        let ground = t1.elapsed().as_secs_f64() * 1e3;
        let t1 = std::time::Instant::now();
        let c = r.composite(&v);
        let composite = t1.elapsed().as_secs_f64() * 1e3;
        let t1 = std::time::Instant::now();
        let input = depth_noise::DepthInput {
            width: 640,
            height: 480,
            z: &c.z,
            thin: &c.thin,
            fx: k.fx,
        };
        depth_noise::depth_image(&input, &p.depth, 1);
        let depth = t1.elapsed().as_secs_f64() * 1e3;
        println!(
            "{name}: {ms:.1} ms/frame ({bytes} bytes); plants {raster:.1} ms ({} triangles), ground {ground:.1}, \
             composite (with both) {composite:.1}, depth noise {depth:.1}",
            tris.len()
        );
    }
}

/// Writes PPM/PGM images of each camera to /tmp/rowslam-render for a look.
#[test]
#[ignore]
fn write_images() {
    let dir = std::path::Path::new("/tmp/rowslam-render");
    std::fs::create_dir_all(dir).unwrap();
    for (preset, stage) in [("conventional", 8), ("organic", 12), ("windy", 6)] {
        let sc = scene(preset, 10.0, 1);
        let mut p = RenderParams::for_preset(preset);
        p.growth_stage = stage;
        let r = RenderScene::new(&sc, &p, 1).unwrap();
        let cams: [Mount; 3] = [("front", front), ("side", side), ("back", back)];
        for (name, pose) in cams {
            let f = r.render(&view(pose(&sc, 4.0), 0.0));
            let mut ppm = format!("P6 {} {} 255\n", f.width, f.height).into_bytes();
            ppm.extend_from_slice(&f.rgb);
            std::fs::write(dir.join(format!("{preset}_v{stage}_{name}.ppm")), ppm).unwrap();
            let mut pgm = format!("P5 {} {} 255\n", f.width, f.height).into_bytes();
            pgm.extend(f.depth_mm.iter().map(|&d| (d / 8).min(255) as u8));
            std::fs::write(dir.join(format!("{preset}_v{stage}_{name}_depth.pgm")), pgm).unwrap();
        }
    }
}
