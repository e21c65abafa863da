//! Absolute trajectory error between two TUM trajectory files, as
//! `evo_ape tum REF EST --align` computes it (evo 1.x): stamps associated within
//! 10 ms (each stamp of the shorter file to the nearest of the longer, the first
//! on ties), the estimate aligned to the reference by Umeyama without scale, then
//! the RMSE of the position differences.

use std::path::Path;

use nalgebra::Vector3;

use super::alignment::umeyama;
use crate::graph::io::TextFileError;

/// evo's default `--t_max_diff`.
pub const MAX_STAMP_DIFF_S: f64 = 0.01;

#[derive(Debug, thiserror::Error)]
pub enum TumError {
    #[error(transparent)]
    File(#[from] TextFileError),
    #[error("{0}")]
    Association(String),
}

/// Stamped positions (the orientation is read and checked, not needed for the ATE).
#[derive(Clone, Debug, PartialEq)]
pub struct TumTrajectory {
    pub stamps: Vec<f64>,
    pub positions: Vec<Vector3<f64>>,
}

impl TumTrajectory {
    pub fn read(path: &Path) -> Result<Self, TumError> {
        let text = TextFileError::read(path)?;
        Self::parse(path, &text)
    }

    /// Lines `t tx ty tz qx qy qz qw`; `#` comments and blank lines skipped.
    pub fn parse(path: &Path, text: &str) -> Result<Self, TumError> {
        let mut t = TumTrajectory {
            stamps: Vec::new(),
            positions: Vec::new(),
        };
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let error =
                |message: String| TumError::from(TextFileError::parse(path, i + 1, message));
            let v: Vec<f64> = line
                .split_whitespace()
                .map(|f| {
                    f.parse::<f64>()
                        .map_err(|_| error(format!("'{f}' is not a number")))
                })
                .collect::<Result<_, _>>()?;
            if v.len() != 8 {
                return Err(error(format!(
                    "expected 8 numbers (t tx ty tz qx qy qz qw), found {}",
                    v.len()
                )));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(error("a number is not finite".into()));
            }
            let qn = (v[4] * v[4] + v[5] * v[5] + v[6] * v[6] + v[7] * v[7]).sqrt();
            if (qn - 1.0).abs() > 1e-3 {
                return Err(error(format!("the quaternion has norm {qn:.6}, not 1")));
            }
            t.stamps.push(v[0]);
            t.positions.push(Vector3::new(v[1], v[2], v[3]));
        }
        if t.stamps.is_empty() {
            return Err(TextFileError::parse(path, text.lines().count().max(1), "no poses").into());
        }
        Ok(t)
    }
}

/// Index pairs (into `short`, into `long`) of stamps within `max_diff`.
fn match_stamps(short: &[f64], long: &[f64], max_diff: f64) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for (i, s) in short.iter().enumerate() {
        let mut best: Option<(usize, f64)> = None;
        for (j, l) in long.iter().enumerate() {
            let d = (l - s).abs();
            if best.is_none_or(|(_, b)| d < b) {
                best = Some((j, d));
            }
        }
        if let Some((j, _)) = best.filter(|(_, d)| *d <= max_diff) {
            pairs.push((i, j));
        }
    }
    pairs
}

/// The ATE (m) of `est` against `reference` after SE(3) alignment, and the
/// number of associated poses.
pub fn ate(reference: &TumTrajectory, est: &TumTrajectory) -> Result<(f64, usize), TumError> {
    // evo matches the shorter trajectory's stamps into the longer one.
    let est_shorter = est.stamps.len() <= reference.stamps.len();
    let pairs: Vec<(usize, usize)> = if est_shorter {
        match_stamps(&est.stamps, &reference.stamps, MAX_STAMP_DIFF_S)
    } else {
        match_stamps(&reference.stamps, &est.stamps, MAX_STAMP_DIFF_S)
            .into_iter()
            .map(|(r, e)| (e, r))
            .collect()
    };
    if pairs.len() < 3 {
        return Err(TumError::Association(format!(
            "only {} poses share a time stamp within {} s; the trajectories do not overlap",
            pairs.len(),
            MAX_STAMP_DIFF_S
        )));
    }
    let e: Vec<Vector3<f64>> = pairs.iter().map(|&(i, _)| est.positions[i]).collect();
    let r: Vec<Vector3<f64>> = pairs.iter().map(|&(_, j)| reference.positions[j]).collect();
    let (rot, t) = umeyama(&e, &r)
        .ok_or_else(|| TumError::Association("the alignment is degenerate".into()))?;
    let sq: f64 = e
        .iter()
        .zip(&r)
        .map(|(p, q)| (rot * p + t - q).norm_squared())
        .sum();
    Ok(((sq / pairs.len() as f64).sqrt(), pairs.len()))
}
