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

/// A Gaussian noise model, stored by its square-root information.
#[derive(Clone, Debug, PartialEq)]
pub enum NoiseModel {
    /// The same σ on every component.
    Isotropic { dim: usize, inv_sigma: f64 },
    /// One σ per component.
    Diagonal { inv_sigmas: DVector<f64> },
    /// A full square-root information matrix R (RᵀR = Λ).
    SqrtInformation { r: DMatrix<f64> },
}

impl NoiseModel {
    pub fn isotropic(dim: usize, sigma: f64) -> Result<Self, NoiseError> {
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(NoiseError::BadSigma(sigma));
        }
        Ok(NoiseModel::Isotropic { dim, inv_sigma: 1.0 / sigma })
    }

    /// Unit noise: the residual is already whitened.
    pub fn unit(dim: usize) -> Self {
        NoiseModel::Isotropic { dim, inv_sigma: 1.0 }
    }

    pub fn diagonal(sigmas: &[f64]) -> Result<Self, NoiseError> {
        if let Some(&s) = sigmas.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
            return Err(NoiseError::BadSigma(s));
        }
        Ok(NoiseModel::Diagonal { inv_sigmas: DVector::from_iterator(sigmas.len(), sigmas.iter().map(|s| 1.0 / s)) })
    }

    /// From an information matrix Λ = Σ⁻¹, used as it is. Λ positive definite gives
    /// the Cholesky factor; a semi-definite Λ (a near-singular g2o edge) falls back to
    /// R = diag(√λ)·Qᵀ from its eigen-decomposition, which keeps RᵀR = Λ exactly.
    pub fn from_information(info: &DMatrix<f64>) -> Result<Self, NoiseError> {
        if info.nrows() != info.ncols() {
            return Err(NoiseError::NotSquare { rows: info.nrows(), cols: info.ncols() });
        }
        if info.iter().any(|v| !v.is_finite()) {
            return Err(NoiseError::NonFinite);
        }
        let sym = (info + info.transpose()) * 0.5;
        if let Some(chol) = sym.clone().cholesky() {
            return Ok(NoiseModel::SqrtInformation { r: chol.l().transpose() });
        }
        let eig = sym.symmetric_eigen();
        let scale = eig.eigenvalues.amax().max(1.0);
        let mut r = eig.eigenvectors.transpose();
        for (i, &l) in eig.eigenvalues.iter().enumerate() {
            if l < -1e-9 * scale {
                return Err(NoiseError::NotPositive(l));
            }
            let s = l.max(0.0).sqrt();
            r.row_mut(i).scale_mut(s);
        }
        Ok(NoiseModel::SqrtInformation { r })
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
            NoiseModel::Isotropic { inv_sigma, .. } => r.scale_mut(*inv_sigma),
            NoiseModel::Diagonal { inv_sigmas } => r.component_mul_assign(inv_sigmas),
            NoiseModel::SqrtInformation { r: m } => *r = m * &*r,
        }
    }

    /// J ← R·J.
    pub fn whiten_jacobian_in_place(&self, j: &mut DMatrix<f64>) {
        match self {
            NoiseModel::Isotropic { inv_sigma, .. } => j.scale_mut(*inv_sigma),
            NoiseModel::Diagonal { inv_sigmas } => {
                for (mut row, s) in j.row_iter_mut().zip(inv_sigmas.iter()) {
                    row.scale_mut(*s);
                }
            }
            NoiseModel::SqrtInformation { r: m } => *j = m * &*j,
        }
    }

    /// The information matrix RᵀR.
    pub fn information(&self) -> DMatrix<f64> {
        match self {
            NoiseModel::Isotropic { dim, inv_sigma } => DMatrix::identity(*dim, *dim) * (inv_sigma * inv_sigma),
            NoiseModel::Diagonal { inv_sigmas } => DMatrix::from_diagonal(&inv_sigmas.component_mul(inv_sigmas)),
            NoiseModel::SqrtInformation { r } => r.transpose() * r,
        }
    }
}
