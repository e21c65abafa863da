//! A side-camera box against the projected stalk axis.
//!
//! Stalk j is modelled as the line s_j + h·n_g (its ground point along the ground
//! normal). In camera coordinates the line has a point p₀ and direction d; its
//! image is the line l = K⁻ᵀ(p₀ × d) (Hartley & Zisserman, §8.1.2: the plane through
//! the centre and the 3-D line back-projects the image line). The residual is the
//! signed pixel distance of the box centre x from it: r = lᵀx̃ / ‖(l₁, l₂)‖ (1, px).
//! It is blind to where along the stalk the box sits, so partly occluded boxes,
//! which cover only the visible part, still measure the stalk rightly.

use nalgebra::{DMatrix, DVector, Matrix3, RowVector3, Vector2, Vector3};

use super::frames::{direction_to_body, point_to_body};
use crate::graph::factor::variable;
use crate::graph::lie::so3::hat;
use crate::graph::{Factor, FactorError, Key, Plane3, Point3, TypedKey, Value, SE3};

/// Pinhole intrinsics as the factor needs them (pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinhole {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// Box centre of a stalk detection in keyframe X, on stalk S, with the axis along
/// the ground plane G's normal.
#[derive(Clone, Debug)]
pub struct StalkDetectionFactor {
    keys: [Key; 3],
    pub body_from_camera: SE3,
    pub camera: Pinhole,
    pub pixel: Vector2<f64>,
}

impl StalkDetectionFactor {
    pub fn new(
        pose: TypedKey<SE3>,
        stalk: TypedKey<Point3>,
        ground: TypedKey<Plane3>,
        body_from_camera: SE3,
        camera: Pinhole,
        pixel: Vector2<f64>,
    ) -> Self {
        StalkDetectionFactor {
            keys: [pose.key(), stalk.key(), ground.key()],
            body_from_camera,
            camera,
            pixel,
        }
    }
}

impl Factor for StalkDetectionFactor {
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
        let s: &Point3 = variable(values, &self.keys, 1)?;
        let ground: &Plane3 = variable(values, &self.keys, 2)?;
        let rb_t = self.body_from_camera.rotation.matrix().transpose();
        // The axis in the camera frame.
        let (q, d_q_d_theta) = point_to_body(x, s);
        let p0 = rb_t * (q - self.body_from_camera.translation);
        let (n_b, d_nb_d_theta) = direction_to_body(x, ground.normal().vector());
        let d = rb_t * n_b;
        let m = p0.cross(&d);
        let Pinhole { fx, fy, cx, cy } = self.camera;
        let a = Vector3::new((self.pixel.x - cx) / fx, (self.pixel.y - cy) / fy, 1.0);
        let (l1, l2) = (m.x / fx, m.y / fy);
        let norm = (l1 * l1 + l2 * l2).sqrt();
        if !(norm > 1e-12) {
            return Err(FactorError::Degenerate(format!(
                "stalk {} projects to a point in the camera of {}: the axis passes through the camera centre",
                self.keys[1], self.keys[0]
            )));
        }
        let num = m.dot(&a);
        residual[0] = num / norm;
        if let Some(j) = jacobian {
            let d_r_d_m: RowVector3<f64> = a.transpose() / norm
                - RowVector3::new(l1 / fx, l2 / fy, 0.0) * (num / norm.powi(3));
            // m = p₀ × d: dm/dp₀ = −[d]×, dm/dd = [p₀]×.
            let d_m_d_p0: Matrix3<f64> = -hat(&d);
            let d_m_d_d: Matrix3<f64> = hat(&p0);
            let d_r_d_p0 = d_r_d_m * d_m_d_p0 * rb_t; // per unit change of q
            let d_r_d_d = d_r_d_m * d_m_d_d * rb_t; // per unit change of n_b
            let rt = x.rotation.matrix().transpose();
            let d_theta = d_r_d_p0 * d_q_d_theta + d_r_d_d * d_nb_d_theta;
            let d_rho = -d_r_d_p0;
            let d_s = d_r_d_p0 * rt;
            let d_normal = d_r_d_d * rt * ground.normal().basis();
            j.fixed_view_mut::<1, 3>(0, 0).copy_from(&d_theta);
            j.fixed_view_mut::<1, 3>(0, 3).copy_from(&d_rho);
            j.fixed_view_mut::<1, 3>(0, 6).copy_from(&d_s);
            j.fixed_view_mut::<1, 2>(0, 9).copy_from(&d_normal);
            j[(0, 11)] = 0.0;
        }
        Ok(())
    }
}
