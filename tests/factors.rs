//! Every factor's analytic Jacobian against central differences, at seeded random
//! points with non-zero residuals, raw and whitened with each robust kernel.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::{DMatrix, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rowslam::graph::factors::{BetweenSE2, BetweenSE3, PriorSE2, PriorSE3};
use rowslam::graph::key::{x2, X};
use rowslam::graph::testing::{
    analytic_jacobian, assert_whitened_jacobian_matches, numerical_jacobian,
};
use rowslam::graph::{
    Factor, FactorGraph, FactorKind, NoiseModel, RobustKernel, Value, SE2, SE3, SO3,
};

fn random_se3(rng: &mut ChaCha8Rng, far: f64) -> SE3 {
    let w = Vector3::new(
        rng.random_range(-1.5..1.5),
        rng.random_range(-1.5..1.5),
        rng.random_range(-1.5..1.5),
    );
    let t = Vector3::new(
        far + rng.random_range(-10.0..10.0),
        rng.random_range(-10.0..10.0),
        rng.random_range(-2.0..2.0),
    );
    SE3::new(SO3::exp(&w), t)
}

fn random_se2(rng: &mut ChaCha8Rng) -> SE2 {
    SE2::new(
        rng.random_range(-10.0..10.0),
        rng.random_range(-10.0..10.0),
        rng.random_range(-3.0..3.0),
    )
}

/// Max |analytic − numerical| relative to the Jacobian's size, and ‖r‖.
fn jacobian_error(factor: &dyn Factor, values: &[Value]) -> (f64, f64) {
    let (r, j) = analytic_jacobian(factor, values);
    let num = numerical_jacobian(factor, values, 1e-6);
    ((&j - &num).amax() / (1.0 + num.amax()), r.norm())
}

#[test]
fn se3_between_and_prior_jacobians_match_numerical() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for case in 0..200 {
        let far = if case % 2 == 0 { 0.0 } else { 500.0 };
        let (a, b, z) = (
            random_se3(&mut rng, far),
            random_se3(&mut rng, far),
            random_se3(&mut rng, 0.0),
        );
        // Keep the residual rotation below π so the log is smooth there.
        let z = if z.between(&a.between(&b)).log().fixed_rows::<3>(0).norm() > 2.8 {
            a.between(&b)
        } else {
            z
        };
        let z = z.compose(&SE3::exp(&Vector6::new(0.1, -0.2, 0.05, 0.3, 0.1, -0.2)));
        let f = BetweenSE3::new(X(0), X(1), z);
        let (err, r) = jacobian_error(&f, &[Value::SE3(a), Value::SE3(b)]);
        assert!(r > 1e-3, "residual must be non-zero");
        assert!(err < 1e-5, "between case {case}: {err}");
        let p = PriorSE3::new(X(0), z);
        let (err, _) = jacobian_error(&p, &[Value::SE3(a)]);
        assert!(err < 1e-5, "prior case {case}: {err}");
    }
}

#[test]
fn se2_between_and_prior_jacobians_match_numerical() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for case in 0..200 {
        let (a, b, z) = (
            random_se2(&mut rng),
            random_se2(&mut rng),
            random_se2(&mut rng),
        );
        let resid = z.between(&a.between(&b)).theta().abs();
        if resid > 3.0 {
            continue; // too near the ±π wrap for central differences
        }
        let f = BetweenSE2::new(x2(0), x2(1), z);
        let (err, r) = jacobian_error(&f, &[Value::SE2(a), Value::SE2(b)]);
        assert!(r > 1e-3);
        assert!(err < 1e-5, "between case {case}: {err}");
        let (err, _) = jacobian_error(&PriorSE2::new(x2(0), z), &[Value::SE2(a)]);
        assert!(err < 1e-5, "prior case {case}: {err}");
    }
}

/// The whitened, robust-weighted Jacobian √w·R·J against √w·R·(numerical J), and
/// the reported cost against ρ(‖R·r‖), for every kernel and noise model.
#[test]
fn whitened_and_robust_linearization_is_consistent_with_the_cost() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let info = {
        let a = DMatrix::from_fn(6, 6, |_, _| rng.random_range(-1.0..1.0));
        &a * a.transpose() + DMatrix::identity(6, 6) * 0.5
    };
    let noises = [
        NoiseModel::isotropic(6, 0.1).unwrap(),
        NoiseModel::diagonal(&[0.1, 0.2, 0.3, 0.05, 0.5, 1.0]).unwrap(),
        NoiseModel::from_information(&info).unwrap(),
    ];
    let kernels = [
        None,
        Some(RobustKernel::Huber(1.345)),
        Some(RobustKernel::Cauchy(1.0)),
        Some(RobustKernel::GemanMcClure(2.0)),
        Some(RobustKernel::Tukey(40.0)),
    ];
    for noise in &noises {
        for kernel in kernels {
            let (a, b) = (random_se3(&mut rng, 0.0), random_se3(&mut rng, 0.0));
            let z = a
                .between(&b)
                .compose(&SE3::exp(&Vector6::new(0.05, 0.02, -0.03, 0.1, -0.1, 0.2)));
            let mut graph = FactorGraph::new();
            graph.add(
                BetweenSE3::new(X(0), X(1), z),
                noise.clone(),
                kernel,
                FactorKind::Odometry,
            );
            let entry = &graph.entries()[0];
            let vals = [Value::SE3(a), Value::SE3(b)];
            let refs: Vec<&Value> = vals.iter().collect();
            let mut r = nalgebra::DVector::zeros(6);
            let mut j = DMatrix::zeros(6, 12);
            entry.factor.evaluate(&refs, &mut r, Some(&mut j)).unwrap();
            let mut rw = r.clone();
            noise.whiten_in_place(&mut rw);
            let e = rw.norm();
            // Whitening agrees with the information matrix: ‖R r‖² = rᵀ Λ r.
            let quad = (r.transpose() * noise.information() * &r)[(0, 0)];
            assert!((e * e - quad).abs() < 1e-9 * quad.max(1.0));
            let mut values = rowslam::graph::Values::new();
            values.insert(X(0), a);
            values.insert(X(1), b);
            let lin = entry.linearize(&values).unwrap();
            let expected_cost = kernel.map_or(0.5 * e * e, |k| k.loss(e));
            assert!((lin.cost - expected_cost).abs() < 1e-12 * expected_cost.max(1.0));
            assert!(
                (graph.cost(&values).unwrap() - expected_cost).abs()
                    < 1e-12 * expected_cost.max(1.0)
            );
            let w = kernel.map_or(1.0, |k| k.weight(e));
            let mut jw = j.clone();
            noise.whiten_jacobian_in_place(&mut jw);
            jw *= w.sqrt();
            assert!((&lin.jacobian - &jw).amax() < 1e-12 * (1.0 + lin.jacobian.amax()));
            assert!((lin.residual - rw * w.sqrt()).amax() < 1e-12 * (1.0 + e));
            // The analytic Jacobian itself is numerically right here too.
            let (err, _) = jacobian_error(entry.factor.as_ref(), &vals);
            assert!(err < 1e-5);
            assert_whitened_jacobian_matches(entry, &vals, 1e-5);
        }
    }
}

#[test]
fn factors_reject_variables_of_the_wrong_type_by_name() {
    let f = BetweenSE3::new(X(3), X(4), SE3::identity());
    let vals = [Value::SE3(SE3::identity()), Value::SE2(SE2::identity())];
    let refs: Vec<&Value> = vals.iter().collect();
    let mut r = nalgebra::DVector::zeros(6);
    let err = f.evaluate(&refs, &mut r, None).unwrap_err().to_string();
    assert!(
        err.contains("x4") && err.contains("SE2") && err.contains("SE3"),
        "{err}"
    );
}

/// The odometry with a scale variable: its Jacobian (poses and scale) against
/// central differences, and at k = 0 it is the plain between factor.
#[test]
fn scaled_odometry_jacobian_matches_numerical() {
    use rowslam::graph::factors::{ScalarPriorFactor, ScaledBetweenSE3};
    use rowslam::graph::Key;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let k = Key::new('k', 0);
    for case in 0..100 {
        let far = if case % 2 == 0 { 0.0 } else { 500.0 };
        let a = random_se3(&mut rng, far);
        let z = SE3::exp(&Vector6::new(0.05, -0.02, 0.1, 0.3, 0.02, -0.01));
        let b = a.compose(&z).compose(&SE3::exp(&Vector6::new(
            0.01, 0.02, -0.01, 0.05, -0.03, 0.02,
        )));
        let scale: f64 = rng.random_range(-0.05..0.05);
        let f = ScaledBetweenSE3::new(X(0), X(1), k, z);
        let values = [Value::SE3(a), Value::SE3(b), Value::Scalar(scale)];
        let (err, r) = jacobian_error(&f, &values);
        assert!(err < 1e-6 && r > 1e-6, "case {case}: error {err}");
        let (plain, _) = analytic_jacobian(
            &BetweenSE3::new(X(0), X(1), z),
            &[Value::SE3(a), Value::SE3(b)],
        );
        let (scaled, _) =
            analytic_jacobian(&f, &[Value::SE3(a), Value::SE3(b), Value::Scalar(0.0)]);
        assert!((plain - scaled).amax() < 1e-12);
    }
    let prior = ScalarPriorFactor::new(k, 0.01);
    let (err, _) = jacobian_error(&prior, &[Value::Scalar(0.03)]);
    assert!(err < 1e-9);
}
