//! Rigid alignment of two point sets (Umeyama 1991, "Least-squares estimation of
//! transformation parameters between two point patterns", without scale), as
//! `evo_ape --align` applies it.

use nalgebra::{Matrix3, Vector3};

/// (R, t) minimising Σ‖R·aᵢ + t − bᵢ‖²; `None` for fewer than 3 points or
/// mismatched lengths.
pub fn umeyama(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    if a.len() != b.len() || a.len() < 3 {
        return None;
    }
    let n = a.len() as f64;
    let ma = a.iter().sum::<Vector3<f64>>() / n;
    let mb = b.iter().sum::<Vector3<f64>>() / n;
    let cov = a.iter().zip(b).fold(Matrix3::zeros(), |acc, (p, q)| {
        acc + (q - mb) * (p - ma).transpose()
    }) / n;
    let svd = cov.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut s = Matrix3::identity();
    if (u.determinant() * v_t.determinant()) < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let r = u * s * v_t;
    Some((r, mb - r * ma))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::graph::SO3;

    #[test]
    fn recovers_a_known_rigid_motion() {
        let r = *SO3::exp(&Vector3::new(0.3, -0.2, 1.1)).matrix();
        let t = Vector3::new(5.0, -2.0, 0.5);
        let a: Vec<Vector3<f64>> = (0..20)
            .map(|i| Vector3::new(i as f64 * 0.3, (i as f64).sin(), 0.1 * (i * i) as f64 % 1.3))
            .collect();
        let b: Vec<Vector3<f64>> = a.iter().map(|p| r * p + t).collect();
        let (re, te) = umeyama(&a, &b).unwrap();
        assert!((re - r).amax() < 1e-9 && (te - t).amax() < 1e-9);
    }
}
