//! The corn-row factors' analytic Jacobians against central differences on the
//! manifold, at seeded random points with non-zero residuals, near the origin and
//! 500 m out, raw and whitened with a robust kernel.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rowslam::frontend::camera::mount;
use rowslam::graph::factors::{
    CornLineFactor, GnssFactor, GravityFactor, GroundPlaneFactor, ParallelPlanesFactor,
    PerpendicularPlanesFactor, Pinhole, PlaneDistanceFactor, PointOnPlaneFactor,
    StalkDetectionFactor,
};
use rowslam::graph::key::{G, P, S, X};
use rowslam::graph::testing::{
    analytic_jacobian, assert_whitened_jacobian_matches, numerical_jacobian,
};
use rowslam::graph::{
    Factor, FactorGraph, FactorKind, NoiseModel, Plane3, RobustKernel, Unit3, Value, SE3, SO3,
};

fn small(rng: &mut ChaCha8Rng, scale: f64) -> Vector3<f64> {
    Vector3::new(
        rng.random_range(-scale..scale),
        rng.random_range(-scale..scale),
        rng.random_range(-scale..scale),
    )
}

/// A rover pose in a row `far` metres out, tilted and turned a little.
fn body_pose(rng: &mut ChaCha8Rng, far: f64) -> SE3 {
    SE3::new(
        SO3::exp(&small(rng, 0.2)),
        Vector3::new(far, 0.0, 0.1) + small(rng, 1.0),
    )
}

fn plane(rng: &mut ChaCha8Rng, normal: Vector3<f64>, through: Vector3<f64>) -> Plane3 {
    let n = Unit3::new(normal + small(rng, 0.15)).unwrap();
    Plane3::new(n, rng.random_range(-0.05..0.05), through + small(rng, 0.5))
}

fn side_camera() -> SE3 {
    mount(Vector3::new(0.05, -0.03, 0.2), -Vector3::y(), Vector3::z()).unwrap()
}

fn front_camera() -> SE3 {
    mount(
        Vector3::new(0.3, 0.0, 0.25),
        Vector3::new(1.0, 0.0, -0.3),
        Vector3::z(),
    )
    .unwrap()
}

fn check<F: Factor + Clone + 'static>(factor: &F, values: &[Value]) {
    let (r, j) = analytic_jacobian(factor, values);
    assert!(r.norm() > 1e-9, "residual ~0 at the test point");
    let num = numerical_jacobian(factor, values, 1e-6);
    let err = (&j - &num).amax() / (1.0 + num.amax());
    assert!(
        err < 1e-6,
        "{factor:?}: Jacobian error {err:e}\nanalytic {j}\nnumerical {num}"
    );
    // Whitened and robust-weighted: Cauchy with a scale below ‖r‖ so it bites.
    let mut graph = FactorGraph::new();
    let noise = NoiseModel::isotropic(factor.residual_dim(), 0.7).unwrap();
    graph.add(
        factor.clone(),
        noise,
        Some(RobustKernel::Cauchy(0.5)),
        FactorKind::StalkDetection,
    );
    assert_whitened_jacobian_matches(&graph.entries()[0], values, 1e-5);
}

#[test]
fn plane_observation_jacobians_match_numerical() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for case in 0..100 {
        let far = if case % 2 == 0 { 0.0 } else { 500.0 };
        let x = body_pose(&mut rng, far);
        let ground = plane(&mut rng, Vector3::z(), Vector3::new(far, 0.0, 0.0));
        let corn = plane(&mut rng, Vector3::y(), Vector3::new(far, -0.38, 0.0));
        let measured = Unit3::new(Vector3::new(0.0, -0.9, -0.4) + small(&mut rng, 0.1)).unwrap();
        let f = GroundPlaneFactor::new(X(case), G(0), front_camera(), measured, 0.2);
        check(&f, &[Value::SE3(x), Value::Plane3(ground)]);
        let v = Unit3::new(Vector3::new(0.1, 0.3, 1.0)).unwrap();
        let f = CornLineFactor::new(X(case), P(0), front_camera(), v);
        check(&f, &[Value::SE3(x), Value::Plane3(corn)]);
        let f = PlaneDistanceFactor::new(X(case), P(0), side_camera(), 0.33);
        check(&f, &[Value::SE3(x), Value::Plane3(corn)]);
    }
}

#[test]
fn ground_plane_prediction_is_the_plane_in_camera_coordinates() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let x = body_pose(&mut rng, 500.0);
    let ground = plane(&mut rng, Vector3::z(), Vector3::new(500.0, 0.0, 0.0));
    let f = GroundPlaneFactor::new(
        X(0),
        G(0),
        front_camera(),
        Unit3::new(Vector3::z()).unwrap(),
        0.0,
    );
    let (n_c, d_c) = f.predict(&x, &ground);
    let world_from_cam = x.compose(&front_camera());
    // Points of the plane, mapped into the camera, satisfy n_c·p + d_c = 0.
    let b = ground.normal().basis();
    for k in 0..5 {
        let on_plane = ground.anchor() - ground.normal().vector() * ground.anchor_distance()
            + b * Vector2::new(k as f64 * 0.7 - 1.0, 0.3 * k as f64);
        assert!(ground.distance(&on_plane).abs() < 1e-9);
        let p_cam = world_from_cam.inverse().transform_point(&on_plane);
        assert!((n_c.dot(&p_cam) + d_c).abs() < 1e-9);
    }
}

#[test]
fn stalk_detection_jacobian_matches_numerical_and_is_zero_on_the_axis() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let k = Pinhole {
        fx: 615.0,
        fy: 615.0,
        cx: 320.0,
        cy: 240.0,
    };
    for case in 0..100 {
        let far = if case % 2 == 0 { 0.0 } else { 500.0 };
        let x = body_pose(&mut rng, far);
        let ground = plane(&mut rng, Vector3::z(), Vector3::new(far, 0.0, 0.0));
        // A stalk in view of the side camera, ~0.35 m away.
        let cam = x.compose(&side_camera());
        let s = cam.transform_point(&Vector3::new(rng.random_range(-0.15..0.15), 0.1, 0.35));
        let pixel = Vector2::new(
            rng.random_range(100.0..540.0),
            rng.random_range(50.0..430.0),
        );
        let f = StalkDetectionFactor::new(X(case), S(case), G(0), side_camera(), k, pixel);
        check(
            &f,
            &[Value::SE3(x), Value::Point3(s), Value::Plane3(ground)],
        );

        // The projection of any point of the axis has residual 0; a pixel shifted
        // perpendicular to the image line by δ has |r| = δ.
        let up = ground.normal().vector();
        let on_axis = cam.inverse().transform_point(&(s + up * 0.12));
        let px = Vector2::new(
            k.fx * on_axis.x / on_axis.z + k.cx,
            k.fy * on_axis.y / on_axis.z + k.cy,
        );
        let r_at = |pixel: Vector2<f64>| {
            let f = StalkDetectionFactor::new(X(0), S(0), G(0), side_camera(), k, pixel);
            analytic_jacobian(
                &f,
                &[Value::SE3(x), Value::Point3(s), Value::Plane3(ground)],
            )
            .0[0]
        };
        assert!(r_at(px).abs() < 1e-8);
        let above = cam.inverse().transform_point(&(s + up * 0.3));
        let px2 = Vector2::new(
            k.fx * above.x / above.z + k.cx,
            k.fy * above.y / above.z + k.cy,
        );
        let along = (px2 - px).normalize();
        let perp = Vector2::new(-along.y, along.x);
        assert!((r_at(px + perp * 3.0).abs() - 3.0).abs() < 1e-8);
    }
}

#[test]
fn plane_relation_jacobians_match_numerical() {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    for case in 0..100 {
        let far = if case % 2 == 0 { 0.0 } else { 500.0 };
        let ground = plane(&mut rng, Vector3::z(), Vector3::new(far, 0.0, 0.0));
        let right = plane(&mut rng, Vector3::y(), Vector3::new(far, -0.38, 0.0));
        let left = plane(&mut rng, Vector3::y(), Vector3::new(far + 3.0, 0.38, 0.0));
        let s = Vector3::new(far, -0.38, 0.0) + small(&mut rng, 0.1);
        check(
            &PointOnPlaneFactor::new(S(0), P(0)),
            &[Value::Point3(s), Value::Plane3(right)],
        );
        check(
            &PerpendicularPlanesFactor::new(P(0), G(0)),
            &[Value::Plane3(right), Value::Plane3(ground)],
        );
        let c = Vector3::new(far + 1.5, 0.0, 0.0);
        let f = ParallelPlanesFactor::new(P(1), P(0), c, -0.76);
        check(&f, &[Value::Plane3(left), Value::Plane3(right)]);
    }
}

#[test]
fn parallel_planes_residual_is_zero_for_planes_at_the_spacing() {
    let n = Unit3::new(Vector3::new(0.05, 1.0, 0.01)).unwrap();
    let right = Plane3::through_point(n, Vector3::new(500.0, -0.38, 0.0));
    // The left plane is the right one moved 0.76 m along the normal.
    let left = Plane3::through_point(n, Vector3::new(500.0, -0.38, 0.0) + n.vector() * 0.76);
    let f = ParallelPlanesFactor::new(P(1), P(0), Vector3::new(501.0, 0.1, 0.2), -0.76);
    let (r, _) = analytic_jacobian(&f, &[Value::Plane3(left), Value::Plane3(right)]);
    assert!(r.norm() < 1e-9, "{r}");
}

#[test]
fn gnss_jacobian_matches_numerical() {
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    for case in 0..50 {
        let far = if case % 2 == 0 { 0.0 } else { 500.0 };
        let x = body_pose(&mut rng, far);
        let f = GnssFactor::new(
            X(0),
            Vector3::new(-0.1, 0.0, 0.5),
            Vector3::new(far, 0.2, 0.6),
        );
        check(&f, &[Value::SE3(x)]);
    }
}

#[test]
fn gravity_jacobians_match_numerical() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for case in 0..50 {
        let far = if case % 2 == 0 { 0.0 } else { 500.0 };
        let x = body_pose(&mut rng, far);
        let up = Unit3::new(Vector3::z() + small(&mut rng, 0.3)).unwrap();
        check(&GravityFactor::new(X(0), up), &[Value::SE3(x)]);
    }
}

/// The residual is zero for the true up (Rᵀẑ) whatever the yaw and position,
/// and for a pose tilted by a small angle about a horizontal axis a its length
/// is the tilt (to second order) and its direction is a's, turned by 90°.
#[test]
fn gravity_residual_is_the_tilt() {
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let residual = |f: &GravityFactor, x: &SE3| analytic_jacobian(f, &[Value::SE3(*x)]).0;
    for _ in 0..20 {
        let level = SE3::new(
            SO3::exp(&Vector3::new(0.0, 0.0, rng.random_range(-3.0..3.0))),
            small(&mut rng, 100.0),
        );
        let truth = SE3::new(SO3::exp(&small(&mut rng, 0.3)), level.translation)
            .compose(&SE3::new(level.rotation, Vector3::zeros()));
        let up = Unit3::new(truth.rotation.inverse().act(&Vector3::z())).unwrap();
        let f = GravityFactor::new(X(0), up);
        assert!(residual(&f, &truth).norm() < 1e-12);
        let yawed = SE3::new(
            SO3::exp(&Vector3::new(0.0, 0.0, 0.7)).compose(&truth.rotation),
            truth.translation + Vector3::new(3.0, -2.0, 1.0),
        );
        assert!(residual(&f, &yawed).norm() < 1e-12);
        let angle = 1e-3;
        let axis = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            0.0,
        )
        .normalize();
        let tilted = SE3::new(
            SO3::exp(&(axis * angle)).compose(&truth.rotation),
            truth.translation,
        );
        let r = residual(&f, &tilted);
        assert!((r.norm() - angle).abs() < 1e-9, "{} vs {angle}", r.norm());
        // R·u moves toward axis × ẑ: the residual in the world tangent basis.
        let basis = Unit3::new(Vector3::z()).unwrap().basis();
        let moved = basis * r;
        assert!((moved.normalize() - axis.cross(&Vector3::z())).norm() < 1e-6);
    }
}

#[test]
fn extrinsic_refinement_jacobians_match_numerical() {
    use rowslam::graph::factors::WithExtrinsic;
    use rowslam::graph::key::E;
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let k = Pinhole {
        fx: 615.0,
        fy: 615.0,
        cx: 320.0,
        cy: 240.0,
    };
    for case in 0..50 {
        let far = if case % 2 == 0 { 0.0 } else { 500.0 };
        let x = body_pose(&mut rng, far);
        let e = side_camera().compose(&SE3::new(
            SO3::exp(&small(&mut rng, 0.05)),
            small(&mut rng, 0.02),
        ));
        let ground = plane(&mut rng, Vector3::z(), Vector3::new(far, 0.0, 0.0));
        let corn = plane(&mut rng, Vector3::y(), Vector3::new(far, -0.38, 0.0));
        let s = x
            .compose(&e)
            .transform_point(&Vector3::new(0.05, 0.1, 0.35));
        let pixel = Vector2::new(
            rng.random_range(100.0..540.0),
            rng.random_range(50.0..430.0),
        );
        let det = StalkDetectionFactor::new(X(0), S(0), G(0), SE3::identity(), k, pixel);
        let f = WithExtrinsic::new(Box::new(det), E(1).key());
        let vals = [
            Value::SE3(x),
            Value::SE3(e),
            Value::Point3(s),
            Value::Plane3(ground),
        ];
        let (r, j) = analytic_jacobian(&f, &vals);
        let num = numerical_jacobian(&f, &vals, 1e-6);
        assert!(r.norm() > 1e-9);
        assert!((&j - &num).amax() / (1.0 + num.amax()) < 1e-6, "{j}\n{num}");
        // With E at its calibrated value it is the fixed-extrinsic factor.
        let fixed = StalkDetectionFactor::new(X(0), S(0), G(0), e, k, pixel);
        let (r_fixed, _) = analytic_jacobian(
            &fixed,
            &[Value::SE3(x), Value::Point3(s), Value::Plane3(ground)],
        );
        assert!((r_fixed - r).norm() < 1e-9);
        let dist = PlaneDistanceFactor::new(X(0), P(0), SE3::identity(), 0.3);
        let f = WithExtrinsic::new(Box::new(dist), E(1).key());
        let vals = [Value::SE3(x), Value::SE3(e), Value::Plane3(corn)];
        let (_, j) = analytic_jacobian(&f, &vals);
        let num = numerical_jacobian(&f, &vals, 1e-6);
        assert!((&j - &num).amax() / (1.0 + num.amax()) < 1e-6);
    }
}
