//! The paper's multi-view SfM estimate of the corn-plane distance d_p (ROW-SLAM,
//! "Corn Plane Estimation", equations 2–8).
//!
//! Given matched pixels (x₁, x₂) of two side frames, the intrinsics K, the relative
//! pose X₂ = R·X₁ + c of the cameras (from odometry) and the plane normal n_p in
//! camera 1, a feature on the plane n_pᵀX + d_p = 0 sits at depth
//! λ₁ = −d_p / (n_pᵀK⁻¹x₁) (eq. 3), and reprojects into frame 2 at
//! K(λ₁RK⁻¹x₁ + c) = d_p·l + s with l = −KRK⁻¹x₁ / (n_pᵀK⁻¹x₁) and s = Kc
//! (eqs. 4–7; the paper's l carries the opposite sign with its −d_p). Each match
//! alone fixes d_p (two linear equations in d_p), which makes one-point RANSAC
//! hypotheses; the inliers' reprojection error, linearized in d_p, is then
//! minimised by Gauss-Newton (eq. 8). Small baselines make the estimate unstable
//! ("the translation scale is above a threshold"): below `min_translation_m` the
//! pair is refused.

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::graph::Intrinsics;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SfmOptions {
    /// Pairs whose camera centres are closer than this are refused (m).
    pub min_translation_m: f64,
    /// A match is an inlier when its reprojection error is below this (px).
    pub inlier_px: f64,
    /// Fewer inliers than this and the pair gives no estimate.
    pub min_inliers: usize,
    /// Plausible distances from the camera (m); hypotheses outside are skipped.
    pub max_distance_m: f64,
}

impl Default for SfmOptions {
    fn default() -> Self {
        SfmOptions {
            min_translation_m: 0.03,
            inlier_px: 2.0,
            min_inliers: 5,
            max_distance_m: 3.0,
        }
    }
}

/// d_p with its 1-σ from the inliers' scatter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SfmEstimate {
    pub distance: f64,
    pub sigma: f64,
    pub inliers: usize,
    pub matches: usize,
    /// RMS reprojection error of the inliers (px).
    pub rms_px: f64,
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SfmError {
    #[error("the cameras moved {moved:.4} m between the frames, below the {threshold} m threshold: no parallax to triangulate")]
    SmallTranslation { moved: f64, threshold: f64 },
    #[error("{inliers} of {matches} matches agree on a plane distance, below the {needed} needed")]
    TooFewInliers {
        inliers: usize,
        matches: usize,
        needed: usize,
    },
    #[error("the plane normal or the relative pose is not finite")]
    NotFinite,
}

/// The geometry of one match: the reprojection d·l + s (homogeneous pixel in frame 2).
struct MatchModel {
    l: Vector3<f64>,
    s: Vector3<f64>,
    observed: Vector2<f64>,
}

impl MatchModel {
    fn reprojection(&self, d: f64) -> Option<Vector2<f64>> {
        let h = self.l * d + self.s;
        if !(h.z.abs() > 1e-12) {
            return None;
        }
        Some(Vector2::new(h.x / h.z, h.y / h.z))
    }

    fn error(&self, d: f64) -> f64 {
        self.reprojection(d)
            .map_or(f64::INFINITY, |p| (p - self.observed).norm())
    }

    /// d from this match alone: least squares of u₂(d·l₂ + s₂) = d·l₀ + s₀ and the v row.
    fn hypothesis(&self) -> Option<f64> {
        let (u, v) = (self.observed.x, self.observed.y);
        let a = Vector2::new(u * self.l.z - self.l.x, v * self.l.z - self.l.y);
        let b = Vector2::new(self.s.x - u * self.s.z, self.s.y - v * self.s.z);
        let aa = a.norm_squared();
        (aa > 1e-18).then(|| a.dot(&b) / aa)
    }

    /// Reprojection residual (predicted − observed) and its derivative in d.
    fn linearize(&self, d: f64) -> Option<(Vector2<f64>, Vector2<f64>)> {
        let h = self.l * d + self.s;
        if !(h.z.abs() > 1e-12) {
            return None;
        }
        let p = Vector2::new(h.x / h.z, h.y / h.z);
        let dp = Vector2::new(
            (self.l.x * h.z - h.x * self.l.z) / (h.z * h.z),
            (self.l.y * h.z - h.y * self.l.z) / (h.z * h.z),
        );
        Some((p - self.observed, dp))
    }
}

/// One frame pair's reprojection rows linearized in d_p at a start d₀ (the
/// median of the single-match hypotheses), for the convex estimator: each match
/// gives (e_u, ∂e_u/∂d) and (e_v, ∂e_v/∂d) in px and px/m. Arguments as
/// [`estimate_plane_distance`].
pub fn linearized_rows(
    pairs: &[[f64; 4]],
    k: &Intrinsics,
    r_21: &Matrix3<f64>,
    c_21: &Vector3<f64>,
    normal: &Vector3<f64>,
    options: &SfmOptions,
) -> Result<(f64, Vec<(f64, f64)>), SfmError> {
    let models = match_models(pairs, k, r_21, c_21, normal, options)?;
    let mut hypotheses: Vec<f64> = models
        .iter()
        .filter_map(|m| m.hypothesis())
        .filter(|d| d.abs() <= options.max_distance_m)
        .collect();
    if hypotheses.len() < options.min_inliers {
        return Err(SfmError::TooFewInliers {
            inliers: hypotheses.len(),
            matches: pairs.len(),
            needed: options.min_inliers,
        });
    }
    hypotheses.sort_by(f64::total_cmp);
    let d0 = hypotheses[hypotheses.len() / 2];
    let mut rows = Vec::with_capacity(2 * models.len());
    for m in &models {
        if let Some((e, j)) = m.linearize(d0) {
            rows.push((e.x, j.x));
            rows.push((e.y, j.y));
        }
    }
    Ok((d0, rows))
}

/// Checks the geometry and builds each finite match's model.
fn match_models(
    pairs: &[[f64; 4]],
    k: &Intrinsics,
    r_21: &Matrix3<f64>,
    c_21: &Vector3<f64>,
    normal: &Vector3<f64>,
    options: &SfmOptions,
) -> Result<Vec<MatchModel>, SfmError> {
    if !(r_21
        .iter()
        .chain(c_21.iter())
        .chain(normal.iter())
        .all(|v| v.is_finite()))
    {
        return Err(SfmError::NotFinite);
    }
    let moved = c_21.norm(); // ‖c‖ = distance between the centres
    if !(moved >= options.min_translation_m) {
        return Err(SfmError::SmallTranslation {
            moved,
            threshold: options.min_translation_m,
        });
    }
    let kk = k.matrix();
    let s = kk * c_21;
    Ok(pairs
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .filter_map(|p| {
            let ray = k.ray(&Vector2::new(p[0], p[1]));
            let denom = normal.dot(&ray);
            // A ray (nearly) parallel to the plane never meets it.
            (denom.abs() > 1e-6).then(|| MatchModel {
                l: -(kk * r_21 * ray) / denom,
                s,
                observed: Vector2::new(p[2], p[3]),
            })
        })
        .collect())
}

/// Estimates d_p from `pairs` ([u₁, v₁, u₂, v₂] px). `r_21`, `c_21`: camera 2 from
/// camera 1 (X₂ = R·X₁ + c); `normal`: n_p in camera 1.
pub fn estimate_plane_distance(
    pairs: &[[f64; 4]],
    k: &Intrinsics,
    r_21: &Matrix3<f64>,
    c_21: &Vector3<f64>,
    normal: &Vector3<f64>,
    options: &SfmOptions,
) -> Result<SfmEstimate, SfmError> {
    let models = match_models(pairs, k, r_21, c_21, normal, options)?;
    let too_few = |inliers| SfmError::TooFewInliers {
        inliers,
        matches: pairs.len(),
        needed: options.min_inliers,
    };
    // One-point RANSAC over every match as a hypothesis (deterministic, and cheap
    // at tens of matches per pair); ties go to the smaller total error.
    let mut best: Option<(usize, f64, f64)> = None;
    for m in &models {
        let Some(d) = m.hypothesis() else { continue };
        if !(d.abs() <= options.max_distance_m) {
            continue;
        }
        let (count, total) = models.iter().fold((0, 0.0), |(c, t), o| {
            let e = o.error(d);
            if e < options.inlier_px {
                (c + 1, t + e)
            } else {
                (c, t)
            }
        });
        let better = match best {
            None => true,
            Some((bc, bt, _)) => count > bc || (count == bc && total < bt),
        };
        if better {
            best = Some((count, total, d));
        }
    }
    let Some((count, _, mut d)) = best else {
        return Err(too_few(0));
    };
    if count < options.min_inliers {
        return Err(too_few(count));
    }
    // Gauss-Newton on the inliers of the best hypothesis (1-D normal equations).
    let inliers: Vec<&MatchModel> = models
        .iter()
        .filter(|m| m.error(d) < options.inlier_px)
        .collect();
    let mut jtj = 0.0;
    for _ in 0..10 {
        let (mut jte, mut h) = (0.0, 0.0);
        for m in &inliers {
            if let Some((e, j)) = m.linearize(d) {
                jte += j.dot(&e);
                h += j.norm_squared();
            }
        }
        jtj = h;
        if !(h > 0.0) {
            break;
        }
        let step = -jte / h;
        d += step;
        if step.abs() < 1e-12 * d.abs().max(1e-3) {
            break;
        }
    }
    let sse: f64 = inliers.iter().map(|m| m.error(d).powi(2)).sum();
    let n = inliers.len();
    let dof = (2 * n).saturating_sub(1).max(1) as f64;
    let sigma = if jtj > 0.0 {
        (sse / dof / jtj).sqrt()
    } else {
        f64::INFINITY
    };
    Ok(SfmEstimate {
        distance: d,
        sigma,
        inliers: n,
        matches: pairs.len(),
        rms_px: (sse / n.max(1) as f64).sqrt(),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::graph::SO3;

    /// Matches of points on the plane n·X + d = 0 (camera 1), seen after (R, c).
    fn synthetic(
        n: &Vector3<f64>,
        d: f64,
        r: &Matrix3<f64>,
        c: &Vector3<f64>,
        count: usize,
        noise: f64,
    ) -> Vec<[f64; 4]> {
        let k = Intrinsics::d435_640x480();
        (0..count)
            .filter_map(|i| {
                let u = 60.0 + (i * 97 % 520) as f64;
                let v = 40.0 + (i * 61 % 400) as f64;
                let ray = k.ray(&Vector2::new(u, v));
                let x1 = ray * (-d / n.dot(&ray));
                let p2 = k.project(&(r * x1 + c))?;
                let wiggle = noise * ((i as f64 * 1.7).sin());
                Some([u, v, p2.x + wiggle, p2.y - wiggle])
            })
            .collect()
    }

    fn setup() -> (Vector3<f64>, Matrix3<f64>, Vector3<f64>) {
        let n = Vector3::new(0.05, -0.1, -1.0).normalize();
        let r = *SO3::exp(&Vector3::new(0.01, -0.02, 0.005)).matrix();
        (n, r, Vector3::new(-0.06, 0.002, 0.001))
    }

    fn estimate(
        pairs: &[[f64; 4]],
        r: &Matrix3<f64>,
        c: &Vector3<f64>,
        n: &Vector3<f64>,
    ) -> Result<SfmEstimate, SfmError> {
        estimate_plane_distance(
            pairs,
            &Intrinsics::d435_640x480(),
            r,
            c,
            n,
            &SfmOptions::default(),
        )
    }

    #[test]
    fn recovers_the_distance_of_exact_matches() {
        let (n, r, c) = setup();
        let pairs = synthetic(&n, 0.37, &r, &c, 30, 0.0);
        let est = estimate(&pairs, &r, &c, &n).unwrap();
        assert!((est.distance - 0.37).abs() < 1e-10, "{est:?}");
        assert_eq!(est.inliers, 30);
    }

    #[test]
    fn ransac_ignores_a_third_of_wrong_matches() {
        let (n, r, c) = setup();
        let mut pairs = synthetic(&n, 0.37, &r, &c, 40, 0.5);
        for (i, p) in pairs.iter_mut().enumerate().filter(|(i, _)| i % 3 == 0) {
            p[2] += 25.0 + i as f64; // matched to the wrong stalk
        }
        let est = estimate(&pairs, &r, &c, &n).unwrap();
        assert!((est.distance - 0.37).abs() < 2e-3, "{est:?}");
        assert!(est.inliers <= 27 && est.inliers >= 24, "{est:?}");
        assert!(est.sigma > 0.0 && est.sigma < 5e-3);
    }

    #[test]
    fn zero_translation_and_no_consensus_are_named_errors() {
        let (n, r, _) = setup();
        let pairs = synthetic(&n, 0.37, &r, &Vector3::new(1e-4, 0.0, 0.0), 20, 0.0);
        let k = Intrinsics::d435_640x480();
        let e = estimate_plane_distance(
            &pairs,
            &k,
            &r,
            &Vector3::zeros(),
            &n,
            &SfmOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(e, SfmError::SmallTranslation { .. }), "{e}");
        let c = Vector3::new(-0.06, 0.0, 0.0);
        let junk: Vec<[f64; 4]> = (0..20)
            .map(|i| {
                [
                    100.0 + i as f64 * 20.0,
                    200.0,
                    50.0 + (i * i) as f64 * 7.0,
                    300.0 - i as f64 * 11.0,
                ]
            })
            .collect();
        let e = estimate_plane_distance(&junk, &k, &r, &c, &n, &SfmOptions::default()).unwrap_err();
        assert!(matches!(e, SfmError::TooFewInliers { .. }), "{e}");
        let e = estimate_plane_distance(&[], &k, &r, &c, &n, &SfmOptions::default()).unwrap_err();
        assert!(
            matches!(e, SfmError::TooFewInliers { inliers: 0, .. }),
            "{e}"
        );
    }
}
