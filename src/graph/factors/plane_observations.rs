//! What the cameras see of the planes: the ground plane fitted in the front camera,
//! the row direction (corn line) seen by the front camera, and the corn-plane
//! distance from the side camera given by the paper's SfM estimator.
//!
//! Each takes the keyframe pose X and a plane; the camera's `body_from_camera` is
//! fixed (calibrated) and held by the factor.

use nalgebra::{DMatrix, DVector, Matrix1x3, Vector3};

use super::frames::{direction_to_body, direction_to_world, point_to_world};
use crate::graph::factor::variable;
use crate::graph::{Factor, FactorError, Key, Plane3, TypedKey, Unit3, Value, SE3};

/// The ground plane (n_c, d_c) fitted in a camera: with world_from_camera = (R_c, t_c),
/// n_c = R_cᵀn and d_c = d + n·t_c. Residual (3): Bᵀ(n̂_c)·n_c (≈ the normal's angle
/// error in rad, in the measured normal's tangent basis, as GTSAM's
/// `Unit3::errorVector`) and d_c − d̂_c (m).
#[derive(Clone, Debug)]
pub struct GroundPlaneFactor {
    keys: [Key; 2],
    pub body_from_camera: SE3,
    pub normal: Unit3,
    pub d: f64,
}

impl GroundPlaneFactor {
    pub fn new(
        pose: TypedKey<SE3>,
        plane: TypedKey<Plane3>,
        body_from_camera: SE3,
        normal: Unit3,
        d: f64,
    ) -> Self {
        GroundPlaneFactor {
            keys: [pose.key(), plane.key()],
            body_from_camera,
            normal,
            d,
        }
    }

    /// The plane as this camera sees it at pose `x`: (n_c, d_c).
    pub fn predict(&self, x: &SE3, plane: &Plane3) -> (Vector3<f64>, f64) {
        let n_b = x.rotation.matrix().transpose() * plane.normal().vector();
        let d_b = plane.distance(&x.translation);
        let rb = self.body_from_camera.rotation.matrix();
        (
            rb.transpose() * n_b,
            d_b + n_b.dot(&self.body_from_camera.translation),
        )
    }
}

impl Factor for GroundPlaneFactor {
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
        let x: &SE3 = variable(values, &self.keys, 0)?;
        let plane: &Plane3 = variable(values, &self.keys, 1)?;
        let (n_c, d_c) = self.predict(x, plane);
        let bm = self.normal.basis();
        let e = bm.transpose() * n_c;
        residual[0] = e.x;
        residual[1] = e.y;
        residual[2] = d_c - self.d;
        if let Some(j) = jacobian {
            // Plane in the body frame: n_b = Rᵀn, d_b = n·(t − a) + d_a.
            let n = plane.normal().vector();
            let (n_b, d_n_b_d_theta) = direction_to_body(x, n);
            let rt = x.rotation.matrix().transpose();
            let bp = plane.normal().basis();
            let rb_t = self.body_from_camera.rotation.matrix().transpose();
            let t_b = self.body_from_camera.translation;
            // n_c = R_bᵀ n_b; d_c = d_b + t_b·n_b.
            let d_nc_d_theta = rb_t * d_n_b_d_theta;
            let d_nc_d_normal = rb_t * rt * bp;
            let d_dc_d_theta = t_b.transpose() * d_n_b_d_theta;
            let d_dc_d_rho = n_b.transpose();
            let d_dc_d_normal =
                (x.translation - plane.anchor()).transpose() * bp + t_b.transpose() * rt * bp;
            j.fixed_view_mut::<2, 3>(0, 0)
                .copy_from(&(bm.transpose() * d_nc_d_theta));
            j.fixed_view_mut::<2, 3>(0, 3).fill(0.0);
            j.fixed_view_mut::<2, 2>(0, 6)
                .copy_from(&(bm.transpose() * d_nc_d_normal));
            j[(0, 8)] = 0.0;
            j[(1, 8)] = 0.0;
            j.fixed_view_mut::<1, 3>(2, 0).copy_from(&d_dc_d_theta);
            j.fixed_view_mut::<1, 3>(2, 3).copy_from(&d_dc_d_rho);
            j.fixed_view_mut::<1, 2>(2, 6).copy_from(&d_dc_d_normal);
            j[(2, 8)] = 1.0;
        }
        Ok(())
    }
}

/// The row direction v seen in a camera lies in the corn plane: r = n_p·(R_c v)
/// (1, ≈ rad). With n_p = n_g × v_l this is the paper's equation 1 as a constraint.
#[derive(Clone, Debug)]
pub struct CornLineFactor {
    keys: [Key; 2],
    pub body_from_camera: SE3,
    /// Row direction in the camera frame (unit).
    pub direction: Vector3<f64>,
}

impl CornLineFactor {
    pub fn new(
        pose: TypedKey<SE3>,
        plane: TypedKey<Plane3>,
        body_from_camera: SE3,
        direction: Unit3,
    ) -> Self {
        CornLineFactor {
            keys: [pose.key(), plane.key()],
            body_from_camera,
            direction: *direction.vector(),
        }
    }
}

impl Factor for CornLineFactor {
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
        let plane: &Plane3 = variable(values, &self.keys, 1)?;
        let w = self.body_from_camera.rotation.act(&self.direction);
        let (v, d_v_d_theta) = direction_to_world(x, &w);
        let n = plane.normal().vector();
        residual[0] = n.dot(&v);
        if let Some(j) = jacobian {
            j.fixed_view_mut::<1, 3>(0, 0)
                .copy_from(&(n.transpose() * d_v_d_theta));
            j.fixed_view_mut::<1, 3>(0, 3).fill(0.0);
            j.fixed_view_mut::<1, 2>(0, 6)
                .copy_from(&(v.transpose() * plane.normal().basis()));
            j[(0, 8)] = 0.0;
        }
        Ok(())
    }
}

/// The corn plane's signed distance from a side camera's centre, as the paper's SfM
/// estimator gives it (its d_p): r = n·t_c + d − d̂_p (1, m).
#[derive(Clone, Debug)]
pub struct PlaneDistanceFactor {
    keys: [Key; 2],
    pub body_from_camera: SE3,
    pub distance: f64,
}

impl PlaneDistanceFactor {
    pub fn new(
        pose: TypedKey<SE3>,
        plane: TypedKey<Plane3>,
        body_from_camera: SE3,
        distance: f64,
    ) -> Self {
        PlaneDistanceFactor {
            keys: [pose.key(), plane.key()],
            body_from_camera,
            distance,
        }
    }
}

impl Factor for PlaneDistanceFactor {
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
        let plane: &Plane3 = variable(values, &self.keys, 1)?;
        let (t_c, d_tc_d_theta) = point_to_world(x, &self.body_from_camera.translation);
        residual[0] = plane.distance(&t_c) - self.distance;
        if let Some(j) = jacobian {
            let n = plane.normal().vector();
            let d_r_d_rho: Matrix1x3<f64> = n.transpose() * x.rotation.matrix();
            j.fixed_view_mut::<1, 3>(0, 0)
                .copy_from(&(n.transpose() * d_tc_d_theta));
            j.fixed_view_mut::<1, 3>(0, 3).copy_from(&d_r_d_rho);
            j.fixed_view_mut::<1, 2>(0, 6)
                .copy_from(&((t_c - plane.anchor()).transpose() * plane.normal().basis()));
            j[(0, 8)] = 1.0;
        }
        Ok(())
    }
}
