//! `FactorGraph`: factors with their noise model, robust kernel and kind.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};

use super::robust::{self, RobustKernel};
use super::{Factor, FactorError, FactorKind, Key, NoiseModel, Value, Values};

/// A factor as it sits in a graph.
#[derive(Debug)]
pub struct FactorEntry {
    pub factor: Box<dyn Factor>,
    pub noise: NoiseModel,
    pub kernel: Option<RobustKernel>,
    pub kind: FactorKind,
}

/// Why a graph could not be evaluated.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum GraphError {
    #[error("factor {index} ({kind}): {source}")]
    Factor {
        index: usize,
        kind: FactorKind,
        source: FactorError,
    },
    #[error("factor {index} ({kind}) has a residual of size {residual} but a noise model of size {noise}")]
    NoiseDim {
        index: usize,
        kind: FactorKind,
        residual: usize,
        noise: usize,
    },
}

/// The whitened, robust-weighted linearization of one factor.
#[derive(Clone, Debug)]
pub struct Whitened {
    /// √w·R·r.
    pub residual: DVector<f64>,
    /// √w·R·J (blocks side by side, as [`Factor::evaluate`]).
    pub jacobian: DMatrix<f64>,
    /// ρ(‖R·r‖), this factor's share of the cost.
    pub cost: f64,
}

impl FactorEntry {
    fn values<'a>(&self, values: &'a Values) -> Result<Vec<&'a Value>, FactorError> {
        self.factor
            .keys()
            .iter()
            .map(|k| values.value(*k).ok_or(FactorError::Missing(*k)))
            .collect()
    }

    /// ‖R·r‖ at `values`: the residual in standard deviations, before the kernel.
    pub fn whitened_error(&self, values: &Values) -> Result<f64, FactorError> {
        let vals = self.values(values)?;
        let mut r = DVector::zeros(self.factor.residual_dim());
        self.factor.evaluate(&vals, &mut r, None)?;
        self.noise.whiten_in_place(&mut r);
        Ok(r.norm())
    }

    /// ρ(‖R·r‖) at `values`.
    pub fn cost(&self, values: &Values) -> Result<f64, FactorError> {
        Ok(robust::loss(
            self.kernel.as_ref(),
            self.whitened_error(values)?,
        ))
    }

    /// This factor's share of the cost, ρ(‖R·r‖), with `residual` as scratch.
    pub fn cost_into(
        &self,
        vals: &[&Value],
        residual: &mut DVector<f64>,
    ) -> Result<f64, FactorError> {
        self.factor.evaluate(vals, residual, None)?;
        self.noise.whiten_in_place(residual);
        Ok(robust::loss(self.kernel.as_ref(), residual.norm()))
    }

    /// Whitened and robust-weighted residual and Jacobian, into reusable buffers.
    pub fn linearize_into(&self, vals: &[&Value], out: &mut Whitened) -> Result<(), FactorError> {
        self.factor
            .evaluate(vals, &mut out.residual, Some(&mut out.jacobian))?;
        self.noise.whiten_in_place(&mut out.residual);
        self.noise.whiten_jacobian_in_place(&mut out.jacobian);
        let e = out.residual.norm();
        out.cost = robust::loss(self.kernel.as_ref(), e);
        if let Some(k) = &self.kernel {
            let s = k.weight(e).sqrt();
            out.residual.scale_mut(s);
            out.jacobian.scale_mut(s);
        }
        Ok(())
    }

    /// Allocates and fills a [`Whitened`] linearization.
    pub fn linearize(&self, values: &Values) -> Result<Whitened, FactorError> {
        let vals = self.values(values)?;
        let cols: usize = vals.iter().map(|v| v.dim()).sum();
        let m = self.factor.residual_dim();
        let mut out = Whitened {
            residual: DVector::zeros(m),
            jacobian: DMatrix::zeros(m, cols),
            cost: 0.0,
        };
        self.linearize_into(&vals, &mut out)?;
        Ok(out)
    }
}

/// A nonlinear factor graph.
#[derive(Debug, Default)]
pub struct FactorGraph {
    entries: Vec<FactorEntry>,
}

impl FactorGraph {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a factor; returns its index.
    pub fn add(
        &mut self,
        factor: impl Factor + 'static,
        noise: NoiseModel,
        kernel: Option<RobustKernel>,
        kind: FactorKind,
    ) -> usize {
        self.entries.push(FactorEntry {
            factor: Box::new(factor),
            noise,
            kernel,
            kind,
        });
        self.entries.len() - 1
    }

    /// As [`FactorGraph::add`], for a factor already boxed.
    pub fn add_boxed(
        &mut self,
        factor: Box<dyn Factor>,
        noise: NoiseModel,
        kernel: Option<RobustKernel>,
        kind: FactorKind,
    ) -> usize {
        self.entries.push(FactorEntry {
            factor,
            noise,
            kernel,
            kind,
        });
        self.entries.len() - 1
    }

    pub fn entries(&self) -> &[FactorEntry] {
        &self.entries
    }

    pub fn entries_mut(&mut self) -> &mut [FactorEntry] {
        &mut self.entries
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Keeps only the factors for which `keep` is true (ablation masks).
    pub fn retain(&mut self, mut keep: impl FnMut(&FactorEntry) -> bool) {
        self.entries.retain(|e| keep(e));
    }

    /// Every key some factor touches, sorted.
    pub fn keys(&self) -> Vec<Key> {
        let mut keys: Vec<Key> = self
            .entries
            .iter()
            .flat_map(|e| e.factor.keys().iter().copied())
            .collect();
        keys.sort_unstable();
        keys.dedup();
        keys
    }

    /// Checks that every noise model fits its factor's residual.
    pub fn validate(&self) -> Result<(), GraphError> {
        for (index, e) in self.entries.iter().enumerate() {
            if e.noise.dim() != e.factor.residual_dim() {
                return Err(GraphError::NoiseDim {
                    index,
                    kind: e.kind,
                    residual: e.factor.residual_dim(),
                    noise: e.noise.dim(),
                });
            }
        }
        Ok(())
    }

    /// The total cost Σ ρ(‖R·r‖) (½‖R·r‖² for factors without a kernel), summed in
    /// factor order: GTSAM's `NonlinearFactorGraph::error`.
    pub fn cost(&self, values: &Values) -> Result<f64, GraphError> {
        let mut total = 0.0;
        for (index, e) in self.entries.iter().enumerate() {
            total += e.cost(values).map_err(|source| GraphError::Factor {
                index,
                kind: e.kind,
                source,
            })?;
        }
        Ok(total)
    }

    /// Cost per factor kind.
    pub fn cost_by_kind(&self, values: &Values) -> Result<BTreeMap<FactorKind, f64>, GraphError> {
        let mut out = BTreeMap::new();
        for (index, e) in self.entries.iter().enumerate() {
            let c = e.cost(values).map_err(|source| GraphError::Factor {
                index,
                kind: e.kind,
                source,
            })?;
            *out.entry(e.kind).or_insert(0.0) += c;
        }
        Ok(out)
    }
}
