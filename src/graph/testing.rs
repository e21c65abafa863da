//! Test helpers: numerical Jacobians by central differences on the manifold
//! (GTSAM's `numericalDerivative`, `EXPECT_CORRECT_FACTOR_JACOBIANS`).

use nalgebra::{DMatrix, DVector};

use super::{Factor, FactorEntry, Value};

/// d residual / d δ by central differences of x_k ⊕ ±h·e_i.
pub fn numerical_jacobian(factor: &dyn Factor, values: &[Value], h: f64) -> DMatrix<f64> {
    let m = factor.residual_dim();
    let cols: usize = values.iter().map(|v| v.dim()).sum();
    let mut j = DMatrix::zeros(m, cols);
    let mut col = 0;
    for k in 0..values.len() {
        for i in 0..values[k].dim() {
            let eval = |sign: f64| {
                let mut delta = vec![0.0; values[k].dim()];
                delta[i] = sign * h;
                let mut perturbed = values.to_vec();
                perturbed[k] = values[k].retract(&delta);
                let refs: Vec<&Value> = perturbed.iter().collect();
                let mut r = DVector::zeros(m);
                factor
                    .evaluate(&refs, &mut r, None)
                    .expect("factor evaluates");
                r
            };
            let d = (eval(1.0) - eval(-1.0)) / (2.0 * h);
            j.set_column(col, &d);
            col += 1;
        }
    }
    j
}

/// The analytic Jacobian of `factor` at `values`.
pub fn analytic_jacobian(factor: &dyn Factor, values: &[Value]) -> (DVector<f64>, DMatrix<f64>) {
    let m = factor.residual_dim();
    let cols: usize = values.iter().map(|v| v.dim()).sum();
    let refs: Vec<&Value> = values.iter().collect();
    let mut r = DVector::zeros(m);
    let mut j = DMatrix::zeros(m, cols);
    factor
        .evaluate(&refs, &mut r, Some(&mut j))
        .expect("factor evaluates");
    (r, j)
}

/// Asserts analytic and numerical Jacobians agree to `tol` (max abs difference,
/// relative to the Jacobian's scale), and that the residual is not zero, so the
/// check is not made at a point where errors could hide.
pub fn assert_jacobians_match(factor: &dyn Factor, values: &[Value], tol: f64) {
    let (r, analytic) = analytic_jacobian(factor, values);
    assert!(
        r.norm() > 1e-6,
        "residual is ~0 at the test point; pick another"
    );
    let numerical = numerical_jacobian(factor, values, 1e-6);
    let scale = numerical.amax().max(1.0);
    let err = (&analytic - &numerical).amax();
    assert!(
        err <= tol * scale,
        "Jacobian mismatch {err:e}\nanalytic {analytic}\nnumerical {numerical}"
    );
}

/// The whitened and robust-weighted Jacobian of an entry against numerical
/// differences of √w·R·r, holding the robust weight at the linearization point (IRLS).
pub fn assert_whitened_jacobian_matches(entry: &FactorEntry, values: &[Value], tol: f64) {
    let refs: Vec<&Value> = values.iter().collect();
    let m = entry.factor.residual_dim();
    let cols: usize = values.iter().map(|v| v.dim()).sum();
    let mut lin = super::Whitened {
        residual: DVector::zeros(m),
        jacobian: DMatrix::zeros(m, cols),
        cost: 0.0,
    };
    entry.linearize_into(&refs, &mut lin).expect("linearizes");
    let raw = numerical_jacobian(entry.factor.as_ref(), values, 1e-6);
    let mut expected = raw.clone();
    entry.noise.whiten_jacobian_in_place(&mut expected);
    let (mut r, _) = analytic_jacobian(entry.factor.as_ref(), values);
    entry.noise.whiten_in_place(&mut r);
    let w = entry.kernel.map_or(1.0, |k| k.weight(r.norm()));
    expected.scale_mut(w.sqrt());
    let err = (&lin.jacobian - &expected).amax();
    assert!(
        err <= tol * expected.amax().max(1.0),
        "whitened Jacobian mismatch {err:e}"
    );
    assert!(
        (lin.cost - super::robust::loss(entry.kernel.as_ref(), r.norm())).abs()
            <= 1e-12 * lin.cost.max(1.0)
    );
}
