//! Geometric relations among stalks and planes: a point on a plane, two planes
//! perpendicular, and two planes that are parallel at a given offset (the two corn
//! planes of a row pair, or neighbouring segments of one plane).

use nalgebra::{DMatrix, DVector, Vector3};

use crate::graph::factor::variable;
use crate::graph::{Factor, FactorError, Key, Plane3, Point3, TypedKey, Value};

/// Signed point-plane distance r = n·s + d (1, m): a stalk on its corn plane
/// (σ ≈ the lateral scatter) or on the ground.
#[derive(Clone, Debug)]
pub struct PointOnPlaneFactor {
    keys: [Key; 2],
}

impl PointOnPlaneFactor {
    pub fn new(point: TypedKey<Point3>, plane: TypedKey<Plane3>) -> Self {
        PointOnPlaneFactor {
            keys: [point.key(), plane.key()],
        }
    }
}

impl Factor for PointOnPlaneFactor {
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
        let s: &Point3 = variable(values, &self.keys, 0)?;
        let plane: &Plane3 = variable(values, &self.keys, 1)?;
        residual[0] = plane.distance(s);
        if let Some(j) = jacobian {
            j.fixed_view_mut::<1, 3>(0, 0)
                .copy_from(&plane.normal().vector().transpose());
            j.fixed_view_mut::<1, 2>(0, 3)
                .copy_from(&((s - plane.anchor()).transpose() * plane.normal().basis()));
            j[(0, 5)] = 1.0;
        }
        Ok(())
    }
}

/// Corn plane ⟂ ground: r = n_p·n_g (1, ≈ rad from perpendicular).
#[derive(Clone, Debug)]
pub struct PerpendicularPlanesFactor {
    keys: [Key; 2],
}

impl PerpendicularPlanesFactor {
    pub fn new(a: TypedKey<Plane3>, b: TypedKey<Plane3>) -> Self {
        PerpendicularPlanesFactor {
            keys: [a.key(), b.key()],
        }
    }
}

impl Factor for PerpendicularPlanesFactor {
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
        let a: &Plane3 = variable(values, &self.keys, 0)?;
        let b: &Plane3 = variable(values, &self.keys, 1)?;
        let (na, nb) = (a.normal().vector(), b.normal().vector());
        residual[0] = na.dot(nb);
        if let Some(j) = jacobian {
            j.fixed_view_mut::<1, 2>(0, 0)
                .copy_from(&(nb.transpose() * a.normal().basis()));
            j[(0, 2)] = 0.0;
            j.fixed_view_mut::<1, 2>(0, 3)
                .copy_from(&(na.transpose() * b.normal().basis()));
            j[(0, 5)] = 0.0;
        }
        Ok(())
    }
}

/// Two planes with one normal and a fixed offset between them, measured at a
/// reference point c: r = [n_a − n_b (3, ≈ rad); (n_a·c + d_a) − (n_b·c + d_b) − offset
/// (1, m)]. Offset = ± the row spacing for the two corn planes of a row pair
/// (`plane_parallel`), 0 for neighbouring segments of one plane (`plane_smoothness`,
/// c at the segment boundary, so the planes meet there).
#[derive(Clone, Debug)]
pub struct ParallelPlanesFactor {
    keys: [Key; 2],
    pub reference: Vector3<f64>,
    pub offset: f64,
}

impl ParallelPlanesFactor {
    pub fn new(
        a: TypedKey<Plane3>,
        b: TypedKey<Plane3>,
        reference: Vector3<f64>,
        offset: f64,
    ) -> Self {
        ParallelPlanesFactor {
            keys: [a.key(), b.key()],
            reference,
            offset,
        }
    }
}

impl Factor for ParallelPlanesFactor {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        4
    }
    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError> {
        let a: &Plane3 = variable(values, &self.keys, 0)?;
        let b: &Plane3 = variable(values, &self.keys, 1)?;
        let c = &self.reference;
        let dn = a.normal().vector() - b.normal().vector();
        residual.fixed_rows_mut::<3>(0).copy_from(&dn);
        residual[3] = a.distance(c) - b.distance(c) - self.offset;
        if let Some(j) = jacobian {
            j.fill(0.0);
            let (ba, bb) = (a.normal().basis(), b.normal().basis());
            j.fixed_view_mut::<3, 2>(0, 0).copy_from(&ba);
            j.fixed_view_mut::<3, 2>(0, 3).copy_from(&(-bb));
            j.fixed_view_mut::<1, 2>(3, 0)
                .copy_from(&((c - a.anchor()).transpose() * ba));
            j[(3, 2)] = 1.0;
            j.fixed_view_mut::<1, 2>(3, 3)
                .copy_from(&(-((c - b.anchor()).transpose() * bb)));
            j[(3, 5)] = -1.0;
        }
        Ok(())
    }
}
