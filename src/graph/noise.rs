//! Gaussian noise models: they whiten a residual r into R·r so that the cost of a
//! factor is ½‖R·r‖² with RᵀR = Σ⁻¹ (the information matrix).

use nalgebra::{DMatrix, DVector};

/// Why a noise model could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NoiseError {
    #[error("sigma must be finite and > 0, got {0}")]
    BadSigma(f64),
    #[error("information matrix must be square, got {rows}x{cols}")]
    NotSquare { rows: usize, cols: usize },
    #[error("information matrix is not symmetric positive semi-definite (eigenvalue {0})")]
    NotPositive(f64),
    #[error("information matrix has a non-finite entry")]
    NonFinite,
}

fn check_square_finite(info: &DMatrix<f64>) -> Result<(), NoiseError> {
    if info.nrows() != info.ncols() {
        return Err(NoiseError::NotSquare {
            rows: info.nrows(),
            cols: info.ncols(),
        });
    }
    if info.iter().any(|v| !v.is_finite()) {
        return Err(NoiseError::NonFinite);
    }
    Ok(())
}

/// v ← R·v in place for an upper-triangular R (row i needs only v[i..]).
#[inline]
fn upper_multiply_in_place(r: &DMatrix<f64>, v: &mut [f64]) {
    match r.nrows() {
        3 => upper_multiply_fixed::<3>(r.as_slice(), v),
        6 => upper_multiply_fixed::<6>(r.as_slice(), v),
        n => {
            let rs = r.as_slice();
            for i in 0..n {
                let mut s = 0.0;
                for j in i..n {
                    s += rs[j * n + i] * v[j];
                }
                v[i] = s;
            }
        }
    }
}

/// The same for a fixed size, so the loops unroll.
#[inline(always)]
fn upper_multiply_fixed<const N: usize>(rs: &[f64], v: &mut [f64]) {
    let Ok(v) = <&mut [f64; N]>::try_from(v) else {
        return;
    };
    let (rs, _) = rs.as_chunks::<N>();
    for i in 0..N {
        let mut s = 0.0;
        for j in i..N {
            s += rs[j][i] * v[j];
        }
        v[i] = s;
    }
}

/// A Gaussian noise model, stored by its square-root information.
///
/// ```
/// use nalgebra::DVector;
/// use rowslam::graph::NoiseModel;
///
/// let noise = NoiseModel::diagonal(&[0.02, 0.02, 0.01]).unwrap(); // σ in m, m, rad
/// let mut r = DVector::from_column_slice(&[0.02, 0.0, 0.01]);
/// noise.whiten_in_place(&mut r);
/// assert!((r.norm_squared() - 2.0).abs() < 1e-12); // two 1-σ errors
/// ```
#[derive(Clone, Debug, PartialEq)]
pub enum NoiseModel {
    /// The same σ on every component.
    Isotropic { dim: usize, inv_sigma: f64 },
    /// One σ per component.
    Diagonal { inv_sigmas: DVector<f64> },
    /// A full upper-triangular square-root information matrix R (RᵀR = Λ).
    SqrtInformation { r: DMatrix<f64> },
}

impl NoiseModel {
    pub fn isotropic(dim: usize, sigma: f64) -> Result<Self, NoiseError> {
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(NoiseError::BadSigma(sigma));
        }
        Ok(NoiseModel::Isotropic {
            dim,
            inv_sigma: 1.0 / sigma,
        })
    }

    /// Unit noise: the residual is already whitened.
    pub fn unit(dim: usize) -> Self {
        NoiseModel::Isotropic {
            dim,
            inv_sigma: 1.0,
        }
    }

    pub fn diagonal(sigmas: &[f64]) -> Result<Self, NoiseError> {
        if let Some(&s) = sigmas.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
            return Err(NoiseError::BadSigma(s));
        }
        Ok(NoiseModel::Diagonal {
            inv_sigmas: DVector::from_iterator(sigmas.len(), sigmas.iter().map(|s| 1.0 / s)),
        })
    }

    /// From a square-root information matrix R (whitened residual R·r). Any square
    /// R is accepted; it is stored as the upper-triangular factor of its QR
    /// decomposition, which has the same RᵀR.
    pub fn from_sqrt_information(r: &DMatrix<f64>) -> Result<Self, NoiseError> {
        check_square_finite(r)?;
        let upper = r.clone().qr().r();
        Ok(NoiseModel::SqrtInformation { r: upper })
    }

    /// From a positive-definite information matrix Λ = Σ⁻¹: R is its Cholesky factor.
    pub fn from_information(info: &DMatrix<f64>) -> Result<Self, NoiseError> {
        check_square_finite(info)?;
        let sym = (info + info.transpose()) * 0.5;
        match sym.cholesky() {
            Some(chol) => Ok(NoiseModel::SqrtInformation {
                r: chol.l().transpose(),
            }),
            None => Err(NoiseError::NotPositive(
                info.clone().symmetric_eigen().eigenvalues.min(),
            )),
        }
    }

    /// From an information matrix used exactly as GTSAM's
    /// `noiseModel::Gaussian::Information` uses it, so that costs compare with
    /// GTSAM's on files whose matrices are not positive definite (cubicle.g2o has
    /// one with eigenvalue −1.6e5): a diagonal Λ gives σᵢ = 1/√Λᵢᵢ; otherwise R is
    /// the upper factor of Eigen's unblocked LLT of the lower triangle, which stops
    /// at the first non-positive pivot and leaves the remaining columns as they were.
    /// Returns the model and whether Λ was positive definite.
    pub fn from_information_like_gtsam(info: &DMatrix<f64>) -> Result<(Self, bool), NoiseError> {
        check_square_finite(info)?;
        let n = info.nrows();
        let is_diagonal = (0..n).all(|i| (0..n).all(|j| i == j || info[(i, j)] == 0.0));
        if is_diagonal && info.diagonal().iter().all(|&p| p > 0.0) {
            let inv_sigmas = info.diagonal().map(f64::sqrt);
            return Ok((NoiseModel::Diagonal { inv_sigmas }, true));
        }
        // Eigen's LLT<MatrixXd>::compute for n < 32 (llt_inplace::unblocked).
        let mut m = info.clone();
        let mut definite = true;
        for k in 0..n {
            let mut x = m[(k, k)];
            for j in 0..k {
                x -= m[(k, j)] * m[(k, j)];
            }
            if x <= 0.0 {
                definite = false;
                break;
            }
            let x = x.sqrt();
            m[(k, k)] = x;
            for i in k + 1..n {
                let mut v = m[(i, k)];
                for j in 0..k {
                    v -= m[(i, j)] * m[(k, j)];
                }
                m[(i, k)] = v / x;
            }
        }
        // matrixU() = the upper triangle of the stored lower factor, transposed.
        let r = DMatrix::from_fn(n, n, |i, j| if j >= i { m[(j, i)] } else { 0.0 });
        Ok((NoiseModel::SqrtInformation { r }, definite))
    }

    pub fn dim(&self) -> usize {
        match self {
            NoiseModel::Isotropic { dim, .. } => *dim,
            NoiseModel::Diagonal { inv_sigmas } => inv_sigmas.len(),
            NoiseModel::SqrtInformation { r } => r.nrows(),
        }
    }

    /// r ← R·r.
    pub fn whiten_in_place(&self, r: &mut DVector<f64>) {
        match self {
            NoiseModel::Isotropic { inv_sigma, .. } if *inv_sigma == 1.0 => {}
            NoiseModel::Isotropic { inv_sigma, .. } => r.scale_mut(*inv_sigma),
            NoiseModel::Diagonal { inv_sigmas } => r.component_mul_assign(inv_sigmas),
            NoiseModel::SqrtInformation { r: m } => upper_multiply_in_place(m, r.as_mut_slice()),
        }
    }

    /// J ← R·J.
    pub fn whiten_jacobian_in_place(&self, j: &mut DMatrix<f64>) {
        match self {
            NoiseModel::Isotropic { inv_sigma, .. } if *inv_sigma == 1.0 => {}
            NoiseModel::Isotropic { inv_sigma, .. } => j.scale_mut(*inv_sigma),
            NoiseModel::Diagonal { inv_sigmas } => {
                for (mut row, s) in j.row_iter_mut().zip(inv_sigmas.iter()) {
                    row.scale_mut(*s);
                }
            }
            NoiseModel::SqrtInformation { r: m } => {
                let rows = j.nrows();
                for col in j.as_mut_slice().chunks_exact_mut(rows) {
                    upper_multiply_in_place(m, col);
                }
            }
        }
    }

    /// The information matrix RᵀR.
    pub fn information(&self) -> DMatrix<f64> {
        match self {
            NoiseModel::Isotropic { dim, inv_sigma } => {
                DMatrix::identity(*dim, *dim) * (inv_sigma * inv_sigma)
            }
            NoiseModel::Diagonal { inv_sigmas } => {
                DMatrix::from_diagonal(&inv_sigmas.component_mul(inv_sigmas))
            }
            NoiseModel::SqrtInformation { r } => r.transpose() * r,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_constructor_whitens_to_the_same_information() {
        let a = DMatrix::from_row_slice(3, 3, &[2.0, 0.3, -0.1, 0.5, 1.5, 0.2, -0.4, 0.1, 3.0]);
        let info = a.transpose() * &a;
        let models = [
            NoiseModel::from_sqrt_information(&a).unwrap(),
            NoiseModel::from_information(&info).unwrap(),
            NoiseModel::from_information_like_gtsam(&info).unwrap().0,
        ];
        let r = DVector::from_column_slice(&[0.3, -1.2, 0.7]);
        let expected = (r.transpose() * &info * &r)[(0, 0)];
        for m in &models {
            assert!((m.information() - &info).amax() < 1e-12);
            let mut w = r.clone();
            m.whiten_in_place(&mut w);
            assert!((w.norm_squared() - expected).abs() < 1e-12);
        }
        let d = NoiseModel::diagonal(&[0.5, 2.0]).unwrap();
        assert!(
            (d.information() - DMatrix::from_diagonal(&DVector::from_column_slice(&[4.0, 0.25])))
                .amax()
                < 1e-15
        );
        assert!(NoiseModel::isotropic(3, 0.0).is_err());
        assert!(NoiseModel::from_information(&DMatrix::from_diagonal(
            &DVector::from_column_slice(&[1.0, -1.0])
        ))
        .is_err());
        // GTSAM's reading of a diagonal information matrix: σ = 1/√Λ.
        let (g, definite) = NoiseModel::from_information_like_gtsam(&DMatrix::from_diagonal(
            &DVector::from_column_slice(&[4.0, 9.0]),
        ))
        .unwrap();
        assert!(definite);
        assert_eq!(
            g,
            NoiseModel::Diagonal {
                inv_sigmas: DVector::from_column_slice(&[2.0, 3.0])
            }
        );
    }
}
