//! Group and manifold laws, each written once as a macro and stated for every
//! type (`lie_group_laws!` for SO(3), SE(3), SE(2); `manifold_laws!` for every
//! variable type), then the special cases (θ → 0 and π, normals along the axes,
//! planes far out) and the Jacobians against numerical derivatives, with fixed
//! seeds.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::{DVector, SVector, Vector2, Vector3, Vector6};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rowslam::graph::{Plane3, SnavelyCamera, Unit3, Value, SE2, SE3, SO3};
use std::f64::consts::PI;

fn runner() -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases: 256,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    )
}

fn vec3(scale: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-scale..scale, -scale..scale, -scale..scale).prop_map(|(a, b, c)| Vector3::new(a, b, c))
}

fn rotation_vector() -> impl Strategy<Value = Vector3<f64>> {
    // Angles up to just below π.
    (vec3(1.0), 0.0..(PI - 1e-3)).prop_map(|(axis, angle)| {
        let n = axis.norm();
        if n < 1e-9 {
            Vector3::zeros()
        } else {
            axis * (angle / n)
        }
    })
}

fn se3() -> impl Strategy<Value = SE3> {
    (rotation_vector(), vec3(50.0)).prop_map(|(w, t)| SE3::new(SO3::exp(&w), t))
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= tol * (1.0 + x.abs().max(y.abs())))
}

#[test]
fn so3_exp_log_round_trip_including_near_zero_and_near_pi() {
    runner()
        .run(&rotation_vector(), |w| {
            let back = SO3::exp(&w).log();
            prop_assert!(close(w.as_slice(), back.as_slice(), 1e-9), "{w} -> {back}");
            Ok(())
        })
        .unwrap();
    for w in [
        Vector3::new(1e-12, 0.0, 0.0),
        Vector3::new(0.0, 3e-9, -1e-9),
        Vector3::new(1e-5, 2e-5, -3e-5),
    ] {
        assert!(close(w.as_slice(), SO3::exp(&w).log().as_slice(), 1e-12));
    }
    // θ → π from both sides of the axis: the angle stays π and the axis is recovered up to sign.
    for axis in [
        Vector3::x(),
        Vector3::y(),
        Vector3::z(),
        Vector3::new(1.0, 1.0, 1.0).normalize(),
    ] {
        for eps in [0.0, 1e-9, 1e-6] {
            let w = axis * (PI - eps);
            let back = SO3::exp(&w).log();
            assert!((back.norm() - (PI - eps)).abs() < 1e-7, "{back}");
            assert!(back.normalize().dot(&axis).abs() > 1.0 - 1e-9);
            let r = SO3::exp(&back);
            assert!((r.matrix() - SO3::exp(&w).matrix()).amax() < 1e-9);
        }
    }
}

#[test]
fn se3_exp_log_round_trip_and_adjoint_law() {
    let tangent = (rotation_vector(), vec3(20.0))
        .prop_map(|(w, r)| Vector6::new(w.x, w.y, w.z, r.x, r.y, r.z));
    runner()
        .run(&(tangent, se3()), |(xi, t)| {
            let back = SE3::exp(&xi).log();
            prop_assert!(
                close(xi.as_slice(), back.as_slice(), 1e-8),
                "{xi} -> {back}"
            );
            // T·Exp(ξ)·T⁻¹ = Exp(Ad_T ξ)
            let lhs = t.compose(&SE3::exp(&xi)).compose(&t.inverse());
            let rhs = SE3::exp(&(t.adjoint() * xi));
            prop_assert!((lhs.rotation.matrix() - rhs.rotation.matrix()).amax() < 1e-9);
            prop_assert!(
                (lhs.translation - rhs.translation).amax() < 1e-7 * (1.0 + t.translation.norm())
            );
            Ok(())
        })
        .unwrap();
    // The log is the full SE(3) logarithm, not (Log R, t).
    let xi = Vector6::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0);
    let t = SE3::exp(&xi);
    assert!((t.translation - Vector3::new(1.0f64.sin(), 1.0 - 1.0f64.cos(), 0.0)).amax() < 1e-12);
}

#[test]
fn se2_exp_log_round_trip_and_wrapping() {
    let tangent = (-20.0..20.0, -20.0..20.0, -(PI - 1e-6)..(PI - 1e-6))
        .prop_map(|(x, y, t)| Vector3::new(x, y, t));
    runner()
        .run(&tangent, |xi| {
            let back = SE2::exp(&xi).log();
            prop_assert!(
                close(xi.as_slice(), back.as_slice(), 1e-9),
                "{xi} -> {back}"
            );
            Ok(())
        })
        .unwrap();
    let a = SE2::new(1.0, 2.0, 3.0);
    let b = SE2::new(-1.0, 0.5, -3.0);
    let ab = a.compose(&b);
    assert!(ab.theta().abs() <= PI);
    assert!((ab.theta() - rowslam::graph::lie::se2::wrap_angle(6.0 - 6.0)).abs() < 1e-12);
    let id = a.between(&a);
    assert!(id.log().amax() < 1e-15);
}

/// Central-difference check of Log(Exp(ξ)·Exp(δ)) ≈ ξ + Jr⁻¹(ξ)·δ and
/// Exp(ξ + δ) ≈ Exp(ξ)·Exp(Jr(ξ)·δ).
#[test]
fn right_jacobians_match_numerical_derivatives() {
    let h = 1e-6;
    let tangent = (rotation_vector(), vec3(5.0))
        .prop_map(|(w, r)| Vector6::new(w.x, w.y, w.z, r.x, r.y, r.z));
    runner()
        .run(&tangent, |xi| {
            let x = SE3::exp(&xi);
            let jr_inv = SE3::right_jacobian_inverse(&xi);
            let jr = SE3::right_jacobian(&xi);
            for k in 0..6 {
                let mut d = Vector6::zeros();
                d[k] = h;
                let num_inv =
                    (x.compose(&SE3::exp(&d)).log() - x.compose(&SE3::exp(&-d)).log()) / (2.0 * h);
                prop_assert!(
                    (num_inv - jr_inv.column(k)).amax() < 1e-5 * (1.0 + jr_inv.amax()),
                    "Jr⁻¹ col {k}"
                );
                let num = (x.inverse().compose(&SE3::exp(&(xi + d))).log()
                    - x.inverse().compose(&SE3::exp(&(xi - d))).log())
                    / (2.0 * h);
                prop_assert!(
                    (num - jr.column(k)).amax() < 1e-5 * (1.0 + jr.amax()),
                    "Jr col {k}"
                );
            }
            prop_assert!((jr * jr_inv - nalgebra::Matrix6::identity()).amax() < 1e-8);
            Ok(())
        })
        .unwrap();
    let tangent2 = (-5.0..5.0, -5.0..5.0, -3.0..3.0).prop_map(|(x, y, t)| Vector3::new(x, y, t));
    runner()
        .run(&tangent2, |xi| {
            let x = SE2::exp(&xi);
            let jr_inv = SE2::right_jacobian_inverse(&xi);
            let jr = SE2::right_jacobian(&xi);
            for k in 0..3 {
                let mut d = Vector3::zeros();
                d[k] = h;
                let num_inv =
                    (x.compose(&SE2::exp(&d)).log() - x.compose(&SE2::exp(&-d)).log()) / (2.0 * h);
                prop_assert!((num_inv - jr_inv.column(k)).amax() < 1e-5 * (1.0 + jr_inv.amax()));
                let num = (x.inverse().compose(&SE2::exp(&(xi + d))).log()
                    - x.inverse().compose(&SE2::exp(&(xi - d))).log())
                    / (2.0 * h);
                prop_assert!((num - jr.column(k)).amax() < 1e-5 * (1.0 + jr.amax()));
            }
            Ok(())
        })
        .unwrap();
    // Near θ = 0 the series branches agree with the closed forms' limits.
    for w in [
        Vector3::new(1e-9, -2e-9, 5e-10),
        Vector3::new(0.009, 0.0, 0.0),
        Vector3::new(0.0, 0.011, 0.0),
    ] {
        let xi = Vector6::new(w.x, w.y, w.z, 0.3, -0.2, 0.1);
        let prod = SE3::right_jacobian(&xi) * SE3::right_jacobian_inverse(&xi);
        assert!((prod - nalgebra::Matrix6::identity()).amax() < 1e-12);
    }
}

#[test]
fn unit3_basis_is_orthonormal_for_normals_along_the_axes() {
    for v in [
        Vector3::x(),
        Vector3::y(),
        Vector3::z(),
        -Vector3::z(),
        Vector3::new(1.0, 1.0, 1.0),
    ] {
        let u = Unit3::new(v).unwrap();
        let b = u.basis();
        assert!((b.transpose() * b - nalgebra::Matrix2::identity()).amax() < 1e-15);
        assert!((b.transpose() * u.vector()).amax() < 1e-15);
        // Retraction Jacobian = basis.
        let h = 1e-7;
        for k in 0..2 {
            let mut d = Vector2::zeros();
            d[k] = h;
            let num = (u.retract(&d).vector() - u.retract(&-d).vector()) / (2.0 * h);
            assert!((num - b.column(k)).amax() < 1e-8);
        }
    }
    assert!(Unit3::new(Vector3::zeros()).is_none());
}

#[test]
fn plane_far_from_origin_keeps_precision_about_its_anchor() {
    // A vertical corn plane 500 m out: distances of nearby points are exact to µm,
    // and a small normal rotation moves nearby points by small amounts, not 500 m × angle.
    let anchor = Vector3::new(500.0, 0.38, 0.0);
    let n = Unit3::new(Vector3::new(0.0, 1.0, 0.0)).unwrap();
    let plane = Plane3::through_point(n, anchor);
    let stalk = Vector3::new(500.2, 0.40, 0.0);
    assert!((plane.distance(&stalk) - 0.02).abs() < 1e-12);
    let tilted = plane.retract(&Vector3::new(1e-3, 0.0, 0.0));
    assert!((tilted.distance(&stalk) - plane.distance(&stalk)).abs() < 1e-3);
    // d itself is about −0.38 even though the anchor is far along x.
    assert!((plane.d() + 0.38).abs() < 1e-12);
    let v = DVector::from_column_slice(&[1e-3, 0.0, 0.0]);
    assert_eq!(
        Value::Plane3(plane)
            .local(&Value::Plane3(tilted))
            .unwrap()
            .len(),
        v.len()
    );
}

/// A random tangent vector, components in ±scale.
fn tangent<const D: usize>(rng: &mut ChaCha8Rng, scale: f64) -> SVector<f64, D> {
    SVector::from_fn(|_, _| rng.random_range(-scale..scale))
}

/// The group laws every Lie group here keeps, at seeded random elements (some
/// 500 m out): identity, inverse, associativity, Exp(Log(a)) = a, and the
/// adjoint a·Exp(ξ)·a⁻¹ = Exp(Ad_a·ξ). Elements compare by ‖Log(a⁻¹·b)‖.
macro_rules! lie_group_laws {
    ($test:ident, $group:ty, $dim:literal, $far:expr) => {
        #[test]
        fn $test() {
            let mut rng = ChaCha8Rng::seed_from_u64(17);
            let apart = |a: &$group, b: &$group| a.inverse().compose(b).log().norm();
            let far: SVector<f64, $dim> = $far;
            for case in 0..300 {
                let out = if case % 2 == 0 { 0.0 } else { 1.0 };
                let element =
                    |rng: &mut ChaCha8Rng| <$group>::exp(&(tangent::<$dim>(rng, 1.5) + far * out));
                let (a, b, c) = (element(&mut rng), element(&mut rng), element(&mut rng));
                let id = <$group>::identity();
                let tol = 1e-9 * (1.0 + 500.0 * out);
                assert!(apart(&a.compose(&id), &a) < tol, "a·e = a");
                assert!(apart(&a.compose(&a.inverse()), &id) < tol, "a·a⁻¹ = e");
                let (left, right) = (a.compose(&b).compose(&c), a.compose(&b.compose(&c)));
                assert!(apart(&left, &right) < tol, "associativity");
                assert!(apart(&<$group>::exp(&a.log()), &a) < tol, "Exp(Log a) = a");
                let xi = tangent::<$dim>(&mut rng, 0.5);
                let conjugated = a.compose(&<$group>::exp(&xi)).compose(&a.inverse());
                let adjoint = <$group>::exp(&(a.adjoint() * xi));
                assert!(apart(&conjugated, &adjoint) < 1e2 * tol, "adjoint law");
            }
        }
    };
}

lie_group_laws!(so3_keeps_the_group_laws, SO3, 3, SVector::zeros());
lie_group_laws!(
    se3_keeps_the_group_laws,
    SE3,
    6,
    SVector::from([0.0, 0.0, 0.0, 500.0, -300.0, 20.0])
);
lie_group_laws!(
    se2_keeps_the_group_laws,
    SE2,
    3,
    SVector::from([500.0, -300.0, 0.0])
);

/// The manifold laws every variable type keeps as a [`Value`], at seeded random
/// points (some 500 m out) and steps: retract(x, 0) = x, local(x, x) = 0,
/// local(x, retract(x, δ)) = δ, and a tiny step stays tiny.
macro_rules! manifold_laws {
    ($test:ident, $make:expr) => {
        #[test]
        fn $test() {
            let mut rng = ChaCha8Rng::seed_from_u64(23);
            let make: fn(&mut ChaCha8Rng, f64) -> Value = $make;
            for case in 0..300 {
                let out = if case % 2 == 0 { 0.0 } else { 500.0 };
                let x = make(&mut rng, out);
                let d = x.dim();
                let zero = vec![0.0; d];
                assert!(
                    x.local(&x.retract(&zero)).unwrap().amax() < 1e-12,
                    "{}: retract(x, 0)",
                    x.type_name()
                );
                assert!(
                    x.local(&x).unwrap().amax() < 1e-12,
                    "{}: local(x, x)",
                    x.type_name()
                );
                for scale in [0.5, 1e-7] {
                    let delta: Vec<f64> = (0..d).map(|_| rng.random_range(-scale..scale)).collect();
                    let back = x.local(&x.retract(&delta)).unwrap();
                    assert!(
                        close(&delta, back.as_slice(), 1e-8),
                        "{}: {delta:?} -> {back}",
                        x.type_name()
                    );
                }
            }
        }
    };
}

fn random_point(rng: &mut ChaCha8Rng, out: f64) -> Vector3<f64> {
    Vector3::new(out, -0.6 * out, 0.04 * out) + tangent::<3>(rng, 5.0)
}

fn random_normal(rng: &mut ChaCha8Rng) -> Unit3 {
    Unit3::new(Vector3::new(0.3, -0.2, 0.9) + tangent::<3>(rng, 0.5)).unwrap()
}

manifold_laws!(se3_is_a_manifold, |rng, out| Value::SE3(SE3::new(
    SO3::exp(&tangent::<3>(rng, 1.8)),
    random_point(rng, out)
)));
manifold_laws!(se2_is_a_manifold, |rng, out| {
    let t = random_point(rng, out);
    Value::SE2(SE2::new(t.x, t.y, rng.random_range(-3.0..3.0)))
});
manifold_laws!(point3_is_a_manifold, |rng, out| Value::Point3(
    random_point(rng, out)
));
manifold_laws!(unit3_is_a_manifold, |rng, _| Value::Unit3(random_normal(
    rng
)));
manifold_laws!(plane3_is_a_manifold, |rng, out| {
    let n = random_normal(rng);
    Value::Plane3(Plane3::through_point(n, random_point(rng, out)))
});
manifold_laws!(scalar_is_a_manifold, |rng, out| Value::Scalar(
    out + rng.random_range(-1.0..1.0)
));
manifold_laws!(snavely_camera_is_a_manifold, |rng, out| {
    Value::SnavelyCamera(SnavelyCamera {
        camera_from_world: SE3::new(SO3::exp(&tangent::<3>(rng, 1.8)), random_point(rng, out)),
        focal: rng.random_range(300.0..900.0),
        k1: rng.random_range(-0.1..0.1),
        k2: rng.random_range(-0.01..0.01),
    })
});
