//! Write a factor of your own and check its Jacobian against numerical
//! differences, as every factor in rowslam is checked.
//!
//! The factor: the range from a pose's origin to a landmark point,
//! r = ‖p − t‖ − z (m). With u the unit vector from the pose to the point and
//! right perturbation x ⊕ δ = x·Exp(δ), δ = (ω, ρ), the translation moves by
//! R·ρ: ∂r/∂ω = 0, ∂r/∂ρ = −uᵀR, and ∂r/∂p = uᵀ.
//!
//! ```sh
//! cargo run --release --example custom_factor
//! ```

use nalgebra::{DMatrix, DVector, Vector3};
use rowslam::graph::factor::variable;
use rowslam::graph::key::{S, X};
use rowslam::graph::testing::{analytic_jacobian, numerical_jacobian};
use rowslam::graph::{
    Factor, FactorError, FactorGraph, FactorKind, Key, NoiseModel, TypedKey, Value, Values, SE3,
    SO3,
};
use rowslam::solvers::{optimize, SolverOptions};

/// A range measurement from pose x to point s (m).
#[derive(Debug)]
struct RangeFactor {
    keys: [Key; 2],
    range: f64,
}

impl RangeFactor {
    fn new(x: TypedKey<SE3>, s: TypedKey<Vector3<f64>>, range: f64) -> Self {
        RangeFactor {
            keys: [x.key(), s.key()],
            range,
        }
    }
}

impl Factor for RangeFactor {
    fn keys(&self) -> &[Key] {
        &self.keys
    }

    fn residual_dim(&self) -> usize {
        1
    }

    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError> {
        let x: &SE3 = variable(values, &self.keys, 0)?;
        let p: &Vector3<f64> = variable(values, &self.keys, 1)?;
        let offset = p - x.translation;
        let distance = offset.norm();
        if distance < 1e-9 {
            return Err(FactorError::Degenerate(
                "the point is at the pose: no range direction".into(),
            ));
        }
        residual[0] = distance - self.range;
        if let Some(j) = jacobian {
            let u = offset / distance;
            // Columns: the pose's (ω, ρ), then the point's 3.
            let d_rho = -(u.transpose() * x.rotation.matrix());
            j.fixed_view_mut::<1, 3>(0, 0).fill(0.0);
            j.fixed_view_mut::<1, 3>(0, 3).copy_from(&d_rho);
            j.fixed_view_mut::<1, 3>(0, 6).copy_from(&u.transpose());
        }
        Ok(())
    }
}

fn main() -> anyhow::Result<()> {
    let x = SE3::new(
        SO3::exp(&Vector3::new(0.1, -0.2, 0.3)),
        Vector3::new(1.0, 2.0, 0.5),
    );
    let p = Vector3::new(4.0, -1.0, 2.0);
    let factor = RangeFactor::new(X(0), S(0), 4.0);
    let values = [Value::SE3(x), Value::Point3(p)];

    // The analytic Jacobian against central differences.
    let (residual, analytic) = analytic_jacobian(&factor, &values);
    let numerical = numerical_jacobian(&factor, &values, 1e-6);
    let error = (&analytic - &numerical).amax();
    println!(
        "residual {:.6} m, max |analytic − numerical| = {error:.2e}",
        residual[0]
    );
    anyhow::ensure!(
        error < 1e-6,
        "the Jacobian does not match:\n{analytic}\n{numerical}"
    );

    // Into a graph: three ranges from known poses place the point.
    let mut graph = FactorGraph::new();
    let mut initial = Values::new();
    let truth = Vector3::new(2.0, 1.0, 0.0);
    let noise = NoiseModel::isotropic(1, 0.01)?;
    let poses = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(4.0, 0.0, 0.0),
        Vector3::new(0.0, 4.0, 0.0),
        Vector3::new(0.0, 0.0, 3.0),
    ];
    for (i, t) in poses.iter().enumerate() {
        let pose = SE3::new(SO3::identity(), *t);
        initial.insert(X(i as u64), pose);
        let range = (truth - t).norm();
        // The kind labels a factor for ablations and cost tables; the closed
        // list has no range kind, so this one files under loop closures.
        graph.add(
            RangeFactor::new(X(i as u64), S(0), range),
            noise.clone(),
            None,
            FactorKind::LoopClosure,
        );
    }
    initial.insert(S(0), Vector3::new(1.0, 0.5, 0.5));
    // The poses are known: hold them.
    let fixed = (0..poses.len() as u64).map(|i| X(i).key()).collect();
    let solution = optimize(&graph, &initial, &fixed, &SolverOptions::default())?;
    let found = solution
        .values
        .get(S(0))
        .ok_or_else(|| anyhow::anyhow!("s0 has no value"))?;
    println!(
        "point placed at ({:.4}, {:.4}, {:.4}), {:.1e} m from the truth, cost {:.2e}",
        found.x,
        found.y,
        found.z,
        (found - truth).norm(),
        solution.report.final_cost
    );
    anyhow::ensure!(
        (found - truth).norm() < 1e-6,
        "the point is not where the ranges put it"
    );
    Ok(())
}
