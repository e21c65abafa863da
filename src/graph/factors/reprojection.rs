//! The reprojection error of a point in a Snavely (BAL) camera: predicted pixel
//! minus observed, in pixels, as Ceres' `SnavelyReprojectionError`.

use nalgebra::{DMatrix, DVector, Matrix2x3, Matrix3, Vector2};

use crate::graph::factor::{variable, Factor, FactorError};
use crate::graph::lie::so3::hat;
use crate::graph::snavely::SnavelyCamera;
use crate::graph::{Key, Point3, Value};

#[derive(Clone, Debug)]
pub struct SnavelyReprojectionFactor {
    keys: [Key; 2],
    /// The observed pixel.
    pub measured: Vector2<f64>,
}

impl SnavelyReprojectionFactor {
    pub fn new(camera: Key, point: Key, measured: Vector2<f64>) -> Self {
        SnavelyReprojectionFactor {
            keys: [camera, point],
            measured,
        }
    }
}

impl Factor for SnavelyReprojectionFactor {
    fn keys(&self) -> &[Key] {
        &self.keys
    }

    fn residual_dim(&self) -> usize {
        2
    }

    fn evaluate(
        &self,
        values: &[&Value],
        residual: &mut DVector<f64>,
        jacobian: Option<&mut DMatrix<f64>>,
    ) -> Result<(), FactorError> {
        let cam: &SnavelyCamera = variable(values, &self.keys, 0)?;
        let x: &Point3 = variable(values, &self.keys, 1)?;
        let rot = cam.camera_from_world.rotation.matrix();
        let p = cam.camera_from_world.transform_point(x);
        if p.z.abs() < 1e-12 {
            return Err(FactorError::Degenerate(format!(
                "point {} lies on the image plane of camera {}",
                self.keys[1], self.keys[0]
            )));
        }
        let q = Vector2::new(-p.x / p.z, -p.y / p.z);
        let n2 = q.norm_squared();
        let r = 1.0 + n2 * (cam.k1 + cam.k2 * n2);
        let predicted = cam.focal * r * q;
        residual[0] = predicted.x - self.measured.x;
        residual[1] = predicted.y - self.measured.y;
        if let Some(j) = jacobian {
            // d pixel / d q = f·(r·I + q·(dr/dq)ᵀ), dr/dq = (2·k1 + 4·k2·|q|²)·q.
            let dr = (2.0 * cam.k1 + 4.0 * cam.k2 * n2) * q;
            let d_q = cam.focal * (nalgebra::Matrix2::identity() * r + q * dr.transpose());
            // d q / d P.
            let iz = 1.0 / p.z;
            let d_p = Matrix2x3::new(-iz, 0.0, p.x * iz * iz, 0.0, -iz, p.y * iz * iz);
            let d_pixel_d_p = d_q * d_p;
            // P = R·(X + ω×X) + t + δt to first order.
            let d_omega: Matrix3<f64> = -rot * hat(x);
            j.fixed_view_mut::<2, 3>(0, 0)
                .copy_from(&(d_pixel_d_p * d_omega));
            j.fixed_view_mut::<2, 3>(0, 3).copy_from(&d_pixel_d_p);
            j.fixed_view_mut::<2, 1>(0, 6).copy_from(&(r * q));
            j.fixed_view_mut::<2, 1>(0, 7)
                .copy_from(&(cam.focal * n2 * q));
            j.fixed_view_mut::<2, 1>(0, 8)
                .copy_from(&(cam.focal * n2 * n2 * q));
            j.fixed_view_mut::<2, 3>(0, 9)
                .copy_from(&(d_pixel_d_p * rot));
        }
        Ok(())
    }
}
