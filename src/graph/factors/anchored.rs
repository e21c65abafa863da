//! A factor on world points, fed points stored in a host pose's body frame.
//!
//! A point landmark seen along a long trajectory moves with its observers when
//! the trajectory bends, so in world coordinates the solve must move poses and
//! points together, a direction in which huge curvatures of the two cancel and
//! the Gauss-Newton model of the remainder is poor. Stored in the frame of a host
//! keyframe H the point rides along with H (relative bundle adjustment: Sibley et
//! al., "Adaptive relative bundle adjustment", RSS 2009; anchored landmarks as in
//! Civera et al., "Inverse depth parametrization for monocular SLAM", T-RO 2008).
//!
//! The inner factor is written for the world point p = H·q. Right-perturbing H
//! gives H·Exp(δ)·q ≈ H·(q + δθ × q + δρ), so dp/dδθ = −R[q]×, dp/dδρ = R, and
//! dp/dδq = R.

use std::cell::RefCell;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector, Matrix3, RowVector3};

use crate::graph::factor::variable;
use crate::graph::lie::so3::hat;
use crate::graph::{Factor, FactorError, Key, Point3, Value, SE3};

/// One anchored point of the inner factor.
#[derive(Clone, Copy, Debug)]
struct Anchor {
    /// The point's index among the inner factor's keys.
    point: usize,
    /// The host pose's index among this factor's keys.
    host: usize,
}

#[derive(Debug)]
pub struct AnchoredPoints {
    /// The inner factor's keys, then any host not already among them.
    keys: Vec<Key>,
    /// Where each key's columns start in the Jacobian.
    offsets: Vec<usize>,
    /// Columns of the inner factor's Jacobian.
    inner_cols: usize,
    anchors: Vec<Anchor>,
    inner: Arc<dyn Factor>,
}

impl AnchoredPoints {
    /// `hosts` pairs a point key of `inner` with the pose key it is stored under;
    /// `dims` gives the tangent dimension of every key of `inner`.
    pub fn new(inner: Arc<dyn Factor>, dims: &[usize], hosts: &[(Key, Key)]) -> Self {
        let mut keys = inner.keys().to_vec();
        let mut all_dims = dims.to_vec();
        let mut anchors = Vec::with_capacity(hosts.len());
        for &(point, host) in hosts {
            let Some(point) = keys.iter().position(|&k| k == point) else {
                continue;
            };
            let host = match keys.iter().position(|&k| k == host) {
                Some(i) => i,
                None => {
                    keys.push(host);
                    all_dims.push(6);
                    keys.len() - 1
                }
            };
            anchors.push(Anchor { point, host });
        }
        let offsets = all_dims
            .iter()
            .scan(0, |o, d| {
                let start = *o;
                *o += d;
                Some(start)
            })
            .collect();
        AnchoredPoints {
            keys,
            offsets,
            inner_cols: dims.iter().sum(),
            anchors,
            inner,
        }
    }
}

/// Most anchored points one factor evaluates without a heap allocation.
const STACK_POINTS: usize = 4;

thread_local! {
    /// The inner factor's Jacobian, reused across calls on this thread.
    static INNER_JACOBIAN: RefCell<DMatrix<f64>> = RefCell::new(DMatrix::zeros(0, 0));
}

impl Factor for AnchoredPoints {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        self.inner.residual_dim()
    }
    fn is_relative(&self) -> bool {
        self.inner.is_relative()
    }
    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError> {
        let n_inner = self.inner.keys().len();
        // The world points, in the order of `anchors`.
        let mut on_stack = [Value::Scalar(0.0); STACK_POINTS];
        let mut on_heap = Vec::new();
        let world: &mut [Value] = if self.anchors.len() <= STACK_POINTS {
            &mut on_stack[..self.anchors.len()]
        } else {
            on_heap.resize(self.anchors.len(), Value::Scalar(0.0));
            &mut on_heap
        };
        for (a, p) in self.anchors.iter().zip(world.iter_mut()) {
            let q: &Point3 = variable(values, &self.keys, a.point)?;
            let h: &SE3 = variable(values, &self.keys, a.host)?;
            *p = Value::Point3(h.rotation.matrix() * q + h.translation);
        }
        let mut inner_values: Vec<&Value> = Vec::with_capacity(n_inner);
        inner_values.extend_from_slice(&values[..n_inner]);
        for (a, p) in self.anchors.iter().zip(world.iter()) {
            inner_values[a.point] = p;
        }
        let Some(j) = jacobian else {
            return self.inner.evaluate(&inner_values, residual, None);
        };
        let (m, inner_cols) = (self.residual_dim(), self.inner_cols);
        INNER_JACOBIAN.with_borrow_mut(|inner_j| {
            if inner_j.shape() != (m, inner_cols) {
                *inner_j = DMatrix::zeros(m, inner_cols);
            }
            self.inner
                .evaluate(&inner_values, residual, Some(inner_j))?;
            j.columns_mut(inner_cols, j.ncols() - inner_cols).fill(0.0);
            j.columns_mut(0, inner_cols).copy_from(inner_j);
            for a in &self.anchors {
                let q: &Point3 = variable(values, &self.keys, a.point)?;
                let h: &SE3 = variable(values, &self.keys, a.host)?;
                let r: &Matrix3<f64> = h.rotation.matrix();
                let (p0, h0) = (self.offsets[a.point], self.offsets[a.host]);
                for row in 0..m {
                    let d_r_d_p = RowVector3::new(
                        inner_j[(row, p0)],
                        inner_j[(row, p0 + 1)],
                        inner_j[(row, p0 + 2)],
                    );
                    let d_local = d_r_d_p * r;
                    // d_r_d_p·(−R[q]×) = −(d_r_d_p·R)[q]×.
                    let d_theta = -d_local * hat(q);
                    for c in 0..3 {
                        j[(row, p0 + c)] = d_local[c];
                        j[(row, h0 + c)] += d_theta[c];
                        j[(row, h0 + 3 + c)] += d_local[c];
                    }
                }
            }
            Ok(())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::factors::{Pinhole, PointOnPlaneFactor, StalkDetectionFactor};
    use crate::graph::testing::assert_jacobians_match;
    use crate::graph::{Plane3, TypedKey, Unit3};
    use nalgebra::{Vector2, Vector3, Vector6};

    fn pose(xi: [f64; 6]) -> SE3 {
        SE3::exp(&Vector6::from_column_slice(&xi))
    }

    fn ground() -> Plane3 {
        Plane3::new(
            Unit3::new(Vector3::new(0.02, -0.03, 1.0)).unwrap(),
            0.05,
            Vector3::new(1.0, 0.3, 0.0),
        )
    }

    fn detection(x: Key, s: Key, g: Key) -> StalkDetectionFactor {
        StalkDetectionFactor::new(
            TypedKey::new(x.letter(), x.index()),
            TypedKey::new(s.letter(), s.index()),
            TypedKey::new(g.letter(), g.index()),
            pose([-1.5, 0.1, 0.05, 0.1, 0.2, 0.4]),
            Pinhole {
                fx: 610.0,
                fy: 605.0,
                cx: 320.0,
                cy: 240.0,
            },
            Vector2::new(300.0, 250.0),
        )
    }

    /// Against central differences, with the host another pose than the
    /// observer's and with the host the observer itself; and the residual is the
    /// world factor's at the world point.
    #[test]
    fn anchored_detection_jacobian_matches_numerical() {
        let (x, s, g, h) = (
            Key::new('x', 7),
            Key::new('s', 3),
            Key::new('g', 0),
            Key::new('x', 2),
        );
        let observer = pose([0.02, -0.01, 0.3, 2.0, 0.5, 0.1]);
        let host = pose([0.01, 0.03, 0.25, 1.6, 0.45, 0.12]);
        let local = Vector3::new(0.3, -0.45, -0.2);
        let dims = [6, 3, 3];
        let f = AnchoredPoints::new(Arc::new(detection(x, s, g)), &dims, &[(s, h)]);
        assert_eq!(f.keys(), &[x, s, g, h]);
        let values = [
            Value::SE3(observer),
            Value::Point3(local),
            Value::Plane3(ground()),
            Value::SE3(host),
        ];
        assert_jacobians_match(&f, &values, 1e-6);
        let world = [
            Value::SE3(observer),
            Value::Point3(host.rotation.matrix() * local + host.translation),
            Value::Plane3(ground()),
        ];
        let (mut r0, mut r1) = (DVector::zeros(1), DVector::zeros(1));
        detection(x, s, g)
            .evaluate(&world.iter().collect::<Vec<_>>(), &mut r0, None)
            .unwrap();
        f.evaluate(&values.iter().collect::<Vec<_>>(), &mut r1, None)
            .unwrap();
        assert!((r0[0] - r1[0]).abs() < 1e-12);

        let own = AnchoredPoints::new(Arc::new(detection(x, s, g)), &dims, &[(s, x)]);
        assert_eq!(own.keys(), &[x, s, g]);
        assert_jacobians_match(&own, &values[..3], 1e-6);
    }

    #[test]
    fn anchored_point_on_plane_jacobian_matches_numerical() {
        let (s, h) = (Key::new('s', 1), Key::new('x', 9));
        let f = AnchoredPoints::new(
            Arc::new(PointOnPlaneFactor::new(
                TypedKey::new('s', 1),
                TypedKey::new('p', 4),
            )),
            &[3, 3],
            &[(s, h)],
        );
        let plane = Plane3::new(
            Unit3::new(Vector3::new(0.05, 1.0, 0.02)).unwrap(),
            -0.38,
            Vector3::new(5.0, 0.4, 0.0),
        );
        let values = [
            Value::Point3(Vector3::new(0.1, 0.4, -0.3)),
            Value::Plane3(plane),
            Value::SE3(pose([0.03, -0.02, 0.4, 5.0, 0.1, 0.2])),
        ];
        assert_jacobians_match(&f, &values, 1e-6);
    }
}
