//! Inner iterations: after each joint step, every landmark (a free Point3 that
//! shares no factor with another) is re-minimized alone, the rest held, by a few
//! damped Gauss-Newton steps on its own factors.
//!
//! This is Ceres' `use_inner_iterations` (Ceres Solver documentation, "Inner
//! Iterations"; Ruhe & Wedin, "Algorithms for separable nonlinear least squares
//! problems", SIAM Review 22(3), 1980): the joint step moves everything by the
//! linear model, which for a landmark behind a redescending kernel (IRLS weights
//! that change as it moves) is often far too short; the landmark's own 3-D
//! problem is then finished exactly, at the cost of one more pass over the
//! landmarks' factors. The decrease they bring is added to the joint model's
//! predicted decrease, so the gain ratio still compares like with like.
//!
//! A landmark whose step lowers its cost by more than the model promised (gain
//! ratio > 1: the model curves more than the cost, as it does for a landmark
//! whose boxes sit past a redescending kernel's knee) has its minimum beyond the
//! step, so the step is doubled while the cost keeps falling: the bracketing
//! phase of a line search (Nocedal & Wright, "Numerical Optimization", 2nd ed.,
//! §3.5). Without it such a landmark creeps by a fraction of a millimetre per
//! step, over many joint iterations (docs/results/field-scale.md).
//!
//! Ceres also stops running them once a pass lowers the cost by less than 1e-3
//! of it. Not here: on a field row the irreducible cost is 10⁵ and the passes
//! that matter, which end a long row's tail of slow stalk moves, lower it by
//! 1–10 (docs/results/field-scale.md).

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::normal_equations::{with_variables, State};
use crate::graph::{FactorGraph, Value, Whitened};

/// Gauss-Newton steps per landmark and pass.
const STEPS: usize = 4;

/// A landmark whose cost would fall by less than this fraction is left alone.
const CONVERGED: f64 = 1e-9;

/// A step that beat its model is doubled at most this many times (×256).
const MAX_DOUBLINGS: usize = 8;

/// One factor of a landmark: its index, its variables' state indices, and the
/// column of the landmark in its Jacobian.
struct LandmarkFactor {
    factor: usize,
    variables: Vec<usize>,
    column: usize,
}

struct Landmark {
    variable: usize,
    factors: Vec<LandmarkFactor>,
}

pub struct InnerIterations {
    landmarks: Vec<Landmark>,
    /// No landmark moves farther than this in one pass (the joint step's
    /// `max_point_step`): a landmark whose own problem is nearly degenerate
    /// (say, with no ground plane to hold its height) is not thrown away.
    max_step: f64,
    /// Linearization buffers, one per (residual, columns) shape.
    buffers: Vec<((usize, usize), Whitened)>,
}

/// What one pass did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassResult {
    /// Cost of the landmarks' factors before and after the pass.
    pub before: f64,
    pub after: f64,
}

impl InnerIterations {
    /// The landmarks of `graph` among the free variables (`is_free` by state
    /// index) of `state`, whose keys are `keys` (sorted, as the state).
    pub fn new(
        graph: &FactorGraph,
        keys: &[crate::graph::Key],
        state: &State,
        is_free: impl Fn(usize) -> bool,
        max_step: Option<f64>,
    ) -> Self {
        let index = |k: &crate::graph::Key| keys.binary_search(k).ok();
        let is_point = |i: usize| matches!(state[i], Value::Point3(_)) && is_free(i);
        let mut of_variable: Vec<Option<Vec<LandmarkFactor>>> =
            (0..state.len()).map(|_| Some(Vec::new())).collect();
        for (f, entry) in graph.entries().iter().enumerate() {
            let Some(variables) = entry
                .factor
                .keys()
                .iter()
                .map(index)
                .collect::<Option<Vec<_>>>()
            else {
                continue;
            };
            let points: Vec<usize> = variables.iter().copied().filter(|&i| is_point(i)).collect();
            if points.len() > 1 {
                // Not independent of each other: neither is minimized alone.
                for p in points {
                    of_variable[p] = None;
                }
                continue;
            }
            let Some(&p) = points.first() else { continue };
            let position = variables.iter().position(|&i| i == p).unwrap_or(0);
            let column = variables[..position].iter().map(|&i| state[i].dim()).sum();
            if let Some(list) = &mut of_variable[p] {
                list.push(LandmarkFactor {
                    factor: f,
                    variables,
                    column,
                });
            }
        }
        let landmarks = of_variable
            .into_iter()
            .enumerate()
            .filter_map(|(variable, factors)| {
                let factors = factors?;
                (is_point(variable) && !factors.is_empty())
                    .then_some(Landmark { variable, factors })
            })
            .collect();
        InnerIterations {
            landmarks,
            max_step: max_step.unwrap_or(f64::INFINITY),
            buffers: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.landmarks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.landmarks.is_empty()
    }

    /// Re-minimizes every landmark of `state` in place. A landmark whose factors
    /// cannot be evaluated finitely is left where it was.
    pub fn run(&mut self, graph: &FactorGraph, state: &mut State) -> PassResult {
        let mut result = PassResult::default();
        for l in 0..self.landmarks.len() {
            let (before, after) = self.minimize(graph, state, l);
            result.before += before;
            result.after += after;
        }
        result
    }

    /// The landmark's cost and, when asked, its 3×3 Gauss-Newton system.
    fn linearize(
        &mut self,
        graph: &FactorGraph,
        state: &State,
        l: usize,
        system: Option<(&mut Matrix3<f64>, &mut Vector3<f64>)>,
    ) -> Option<f64> {
        let entries = graph.entries();
        let buffers = &mut self.buffers;
        let mut cost = 0.0;
        let mut system = system;
        if let Some((h, g)) = system.as_mut() {
            **h = Matrix3::zeros();
            **g = Vector3::zeros();
        }
        for lf in &self.landmarks[l].factors {
            let entry = &entries[lf.factor];
            let shape = (
                entry.factor.residual_dim(),
                lf.variables.iter().map(|&i| state[i].dim()).sum::<usize>(),
            );
            let out = buffer(buffers, shape);
            with_variables(state, &lf.variables, |vals| match system.as_mut() {
                // The cost alone: no Jacobian.
                None => {
                    cost += entry.cost_into(vals, &mut out.residual).ok()?;
                    Some(())
                }
                Some((h, g)) => {
                    entry.linearize_into(vals, out).ok()?;
                    cost += out.cost;
                    let j = out.jacobian.columns(lf.column, 3);
                    **h += j.transpose() * j;
                    **g += j.transpose() * &out.residual;
                    Some(())
                }
            })?;
        }
        cost.is_finite().then_some(cost)
    }

    /// A few damped Gauss-Newton steps on landmark `l`: (cost before, after).
    fn minimize(&mut self, graph: &FactorGraph, state: &mut State, l: usize) -> (f64, f64) {
        let variable = self.landmarks[l].variable;
        let (mut h, mut g) = (Matrix3::zeros(), Vector3::zeros());
        let Some(start) = self.linearize(graph, state, l, Some((&mut h, &mut g))) else {
            return (0.0, 0.0);
        };
        let Value::Point3(origin) = state[variable] else {
            return (start, start);
        };
        let mut cost = start;
        let mut lambda = 1e-6 * h.trace().max(1e-12) / 3.0;
        for _ in 0..STEPS {
            let Value::Point3(p) = state[variable] else {
                break;
            };
            let Some(mut step) = (h + Matrix3::identity() * lambda)
                .cholesky()
                .map(|c| c.solve(&-g))
            else {
                break;
            };
            // Within max_step of where the pass found it (|p − origin| + |step| bounds the move).
            let room = self.max_step - (p - origin).norm();
            if step.norm() > room {
                if room <= 0.0 {
                    break;
                }
                step *= room / step.norm();
            }
            // Converged already: the model promises next to nothing.
            let predicted = -0.5 * g.dot(&step);
            if predicted <= CONVERGED * cost {
                break;
            }
            state[variable] = Value::Point3(p + step);
            match self.linearize(graph, state, l, None) {
                Some(mut c) if c < cost => {
                    if cost - c > predicted {
                        c = self.extend(graph, state, l, (p, step, c), origin);
                    }
                    let converged = cost - c <= CONVERGED * cost;
                    cost = c;
                    lambda = (lambda / 10.0).max(1e-12);
                    if converged
                        || self
                            .linearize(graph, state, l, Some((&mut h, &mut g)))
                            .is_none()
                    {
                        break;
                    }
                }
                _ => {
                    state[variable] = Value::Point3(p);
                    lambda *= 10.0;
                }
            }
        }
        (start, cost)
    }

    /// Landmark `l` stands at p + step with cost `c`: doubles the step while
    /// the cost falls and the landmark stays within `max_step` of `origin`,
    /// and leaves it at the best point tried. Returns that point's cost.
    fn extend(
        &mut self,
        graph: &FactorGraph,
        state: &mut State,
        l: usize,
        (p, step, mut c): (Vector3<f64>, Vector3<f64>, f64),
        origin: Vector3<f64>,
    ) -> f64 {
        let variable = self.landmarks[l].variable;
        let mut scale = 1.0;
        for _ in 0..MAX_DOUBLINGS {
            let longer = p + step * (2.0 * scale);
            if (longer - origin).norm() > self.max_step {
                break;
            }
            state[variable] = Value::Point3(longer);
            match self.linearize(graph, state, l, None) {
                Some(next) if next < c => {
                    c = next;
                    scale *= 2.0;
                }
                _ => break,
            }
        }
        state[variable] = Value::Point3(p + step * scale);
        c
    }
}

/// The linearization buffer for a (residual, columns) shape.
fn buffer(buffers: &mut Vec<((usize, usize), Whitened)>, shape: (usize, usize)) -> &mut Whitened {
    let slot = match buffers.iter().position(|(s, _)| *s == shape) {
        Some(i) => i,
        None => {
            buffers.push((
                shape,
                Whitened {
                    residual: DVector::zeros(shape.0),
                    jacobian: DMatrix::zeros(shape.0, shape.1),
                    cost: 0.0,
                },
            ));
            buffers.len() - 1
        }
    };
    &mut buffers[slot].1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::{Factor, FactorError, FactorKind, Key, NoiseModel, RobustKernel};

    /// r = p − target.
    #[derive(Debug)]
    struct PointAt {
        keys: [Key; 1],
        target: Vector3<f64>,
    }

    impl Factor for PointAt {
        fn keys(&self) -> &[Key] {
            &self.keys
        }
        fn residual_dim(&self) -> usize {
            3
        }
        fn evaluate(
            &self,
            values: &[&Value],
            residual: &mut DVector<f64>,
            jacobian: Option<&mut DMatrix<f64>>,
        ) -> Result<(), FactorError> {
            let Value::Point3(p) = values[0] else {
                return Err(FactorError::Missing(self.keys[0]));
            };
            residual.copy_from(&(p - self.target));
            if let Some(j) = jacobian {
                j.fill_with_identity();
            }
            Ok(())
        }
    }

    /// A point between two Cauchy-weighted targets at x = ±0.95 (unit scale),
    /// each near the kernel's knee: the cost is nearly flat about its minimum at
    /// x = 0 (curvature 0.05 of the reweighted model's), so plain reweighted
    /// Gauss-Newton steps from x = 0.6 shrink by 10 % each and four of them
    /// leave it at x ≈ 0.3. Doubling the steps that beat their model ends one
    /// pass within 1e-3 of the minimum.
    #[test]
    fn a_landmark_on_a_flat_kernel_is_finished_in_one_pass() {
        let key = Key::new('s', 0);
        let mut graph = FactorGraph::new();
        for x in [-0.95, 0.95] {
            graph.add(
                PointAt {
                    keys: [key],
                    target: Vector3::new(x, 0.0, 0.0),
                },
                NoiseModel::isotropic(3, 1.0).unwrap(),
                Some(RobustKernel::Cauchy(1.0)),
                FactorKind::StalkDetection,
            );
        }
        let mut state = vec![Value::Point3(Vector3::new(0.6, 0.0, 0.0))];
        let mut inner = InnerIterations::new(&graph, &[key], &state, |_| true, None);
        assert_eq!(inner.len(), 1);
        let pass = inner.run(&graph, &mut state);
        let Value::Point3(p) = state[0] else {
            panic!("not a point")
        };
        assert!(p.norm() < 1e-3, "ended at {p}");
        let minimum = 0.95f64.mul_add(0.95, 1.0).ln();
        assert!(pass.after - minimum < 1e-6, "{} vs {minimum}", pass.after);
        assert!(pass.before > pass.after);
    }
}
