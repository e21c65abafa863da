//! Shortening a solved LM step before it is tried, and the vector helpers the
//! step's trial record uses.
//!
//! Two rules cut a step δ to αδ, α ≤ 1: no point landmark may move farther than
//! `max_point_step` ([`point_step_limit`]), and a step that undoes the last
//! accepted one is cut to Aitken's Δ² point ([`aitken_length`]).

use super::normal_equations::NormalEquations;

/// ‖x‖₂.
pub(crate) fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// ‖x‖ in the damping metric, √(Σ dₖ·xₖ²).
pub(crate) fn scaled_norm(x: &[f64], scaling: &[f64]) -> f64 {
    x.iter()
        .zip(scaling)
        .map(|(v, s)| s * v * v)
        .sum::<f64>()
        .sqrt()
}

/// cos ∠(a, b), 0 when either is empty or zero (no previous step yet).
pub(crate) fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let scale = norm(a) * norm(b);
    if a.len() != b.len() || scale == 0.0 {
        return 0.0;
    }
    a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() / scale
}

/// The variable whose block of `delta` is longest, and that length.
pub(crate) fn longest_block(ne: &NormalEquations, delta: &[f64]) -> (String, f64) {
    let (offsets, dims) = (ne.pattern.offsets(), ne.pattern.dims());
    let (length, block) = (0..dims.len())
        .map(|b| (norm(&delta[offsets[b]..offsets[b] + dims[b]]), b))
        .fold((0.0, 0), |best, x| if x.0 > best.0 { x } else { best });
    let key = ne
        .variable_of_block
        .get(block)
        .map(|&i| ne.keys[i].to_string())
        .unwrap_or_default();
    (key, length)
}

/// The fraction of `delta` that moves no point (a landmark block) farther than
/// `limit`; 1 without a limit.
pub(crate) fn point_step_limit(
    limit: Option<f64>,
    ne: &NormalEquations,
    landmark: &[bool],
    delta: &[f64],
) -> f64 {
    let Some(limit) = limit else { return 1.0 };
    let (offsets, dims) = (ne.pattern.offsets(), ne.pattern.dims());
    let longest = landmark
        .iter()
        .enumerate()
        .filter(|(_, is_point)| **is_point)
        .map(|(b, _)| norm(&delta[offsets[b]..offsets[b] + dims[b]]))
        .fold(0.0f64, f64::max);
    if longest > limit {
        limit / longest
    } else {
        1.0
    }
}

/// A step is taken to undo the previous one when their cosine is below this.
const REVERSAL: f64 = -0.9;

/// The fraction of `delta` at which the minimum along it lies when it undoes
/// `previous`, the last accepted step, which was the fraction `taken` of its
/// own solved step; 1 otherwise.
///
/// Steps that reverse each other come from an iteration that overshoots the
/// minimum along that line by the same factor κ every time (the model curves
/// less than the cost: a long row's sideways bend, docs/results/field-scale.md).
/// With e the error along the line, the solved step is −κ·e; after the fraction
/// t of it is taken the next is −κ·(1 − t·κ)·e, undoing q = (t·κ − 1)/t of the
/// step taken. So κ = q + 1/t, and the minimum lies 1/κ = t/(1 + t·q) of the
/// way along the new step: Aitken's Δ² extrapolation of the sequence to its
/// limit (Aitken 1926; Householder, "Principles of Numerical Analysis", 1953,
/// §3.4), 1/(1 + q) when the last step was taken whole.
pub(crate) fn aitken_length(delta: &[f64], previous: &[f64], taken: f64) -> f64 {
    if cosine(delta, previous) >= REVERSAL {
        return 1.0;
    }
    let back: f64 = -delta.iter().zip(previous).map(|(d, p)| d * p).sum::<f64>();
    let q = back / previous.iter().map(|p| p * p).sum::<f64>();
    (taken / (1.0 + taken * q)).min(1.0)
}
