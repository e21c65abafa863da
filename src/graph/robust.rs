//! Robust kernels ρ(e) of the whitened error norm e = ‖R·r‖.
//!
//! The cost of a factor is ρ(e) (ρ(e) = e²/2 without a kernel). Linearization uses
//! iteratively reweighted least squares with weight w(e) = ρ'(e)/e: the whitened
//! residual and Jacobian are scaled by √w, so the cost the solver minimises and the
//! cost it reports are the same function (GTSAM's mEstimator definitions).

use std::fmt;

/// A robust loss on the whitened error norm, with its tuning constant.
///
/// ```
/// use rowslam::graph::RobustKernel;
///
/// let huber = RobustKernel::parse("huber:1.345").unwrap();
/// assert_eq!(huber.loss(1.0), 0.5); // quadratic inside k
/// assert!((huber.weight(10.0) - 0.1345).abs() < 1e-12); // down-weighted outside
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RobustKernel {
    /// Quadratic inside k, linear outside.
    Huber(f64),
    /// ρ = k²/2·ln(1 + e²/k²).
    Cauchy(f64),
    /// ρ = c²e²/(2(c² + e²)).
    GemanMcClure(f64),
    /// ρ = c²/6·(1 − (1 − e²/c²)³) inside c, constant outside.
    Tukey(f64),
}

impl RobustKernel {
    /// Parses `huber:1.345`, `cauchy:0.5`, `geman-mcclure:1`, `tukey:4.685`
    /// (a missing constant takes the usual 95 %-efficiency value).
    pub fn parse(text: &str) -> Result<Self, String> {
        let (name, c) = match text.split_once(':') {
            Some((n, c)) => (
                n,
                Some(
                    c.parse::<f64>()
                        .map_err(|_| format!("bad kernel constant in '{text}'"))?,
                ),
            ),
            None => (text, None),
        };
        let kernel = match name.to_ascii_lowercase().as_str() {
            "huber" => RobustKernel::Huber(c.unwrap_or(1.345)),
            "cauchy" => RobustKernel::Cauchy(c.unwrap_or(2.3849)),
            "geman-mcclure" | "gemanmcclure" | "gm" => RobustKernel::GemanMcClure(c.unwrap_or(1.0)),
            "tukey" => RobustKernel::Tukey(c.unwrap_or(4.6851)),
            _ => {
                return Err(format!(
                    "unknown robust kernel '{name}' (huber, cauchy, geman-mcclure, tukey)"
                ))
            }
        };
        let k = kernel.constant();
        if !(k.is_finite() && k > 0.0) {
            return Err(format!("kernel constant must be > 0 in '{text}'"));
        }
        Ok(kernel)
    }

    /// The text `parse` reads back: `huber:1.345`.
    pub fn spec(&self) -> String {
        let name = match self {
            RobustKernel::Huber(_) => "huber",
            RobustKernel::Cauchy(_) => "cauchy",
            RobustKernel::GemanMcClure(_) => "geman-mcclure",
            RobustKernel::Tukey(_) => "tukey",
        };
        format!("{name}:{}", self.constant())
    }

    pub fn constant(&self) -> f64 {
        match *self {
            RobustKernel::Huber(k)
            | RobustKernel::Cauchy(k)
            | RobustKernel::GemanMcClure(k)
            | RobustKernel::Tukey(k) => k,
        }
    }

    /// ρ(e).
    pub fn loss(&self, e: f64) -> f64 {
        let e = e.abs();
        match *self {
            RobustKernel::Huber(k) => {
                if e <= k {
                    0.5 * e * e
                } else {
                    k * e - 0.5 * k * k
                }
            }
            RobustKernel::Cauchy(k) => 0.5 * k * k * (1.0 + e * e / (k * k)).ln(),
            RobustKernel::GemanMcClure(c) => 0.5 * c * c * e * e / (c * c + e * e),
            RobustKernel::Tukey(c) => {
                if e <= c {
                    let u = 1.0 - e * e / (c * c);
                    c * c / 6.0 * (1.0 - u * u * u)
                } else {
                    c * c / 6.0
                }
            }
        }
    }

    /// w(e) = ρ'(e)/e.
    pub fn weight(&self, e: f64) -> f64 {
        let e = e.abs();
        match *self {
            RobustKernel::Huber(k) => {
                if e <= k {
                    1.0
                } else {
                    k / e
                }
            }
            RobustKernel::Cauchy(k) => k * k / (k * k + e * e),
            RobustKernel::GemanMcClure(c) => {
                let d = c * c + e * e;
                c * c * c * c / (d * d)
            }
            RobustKernel::Tukey(c) => {
                if e <= c {
                    let u = 1.0 - e * e / (c * c);
                    u * u
                } else {
                    0.0
                }
            }
        }
    }
}

impl fmt::Display for RobustKernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RobustKernel::Huber(k) => write!(f, "huber:{k}"),
            RobustKernel::Cauchy(k) => write!(f, "cauchy:{k}"),
            RobustKernel::GemanMcClure(k) => write!(f, "geman-mcclure:{k}"),
            RobustKernel::Tukey(k) => write!(f, "tukey:{k}"),
        }
    }
}

/// ρ(e) of an optional kernel (e²/2 without one).
pub fn loss(kernel: Option<&RobustKernel>, e: f64) -> f64 {
    kernel.map_or(0.5 * e * e, |k| k.loss(e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ρ'(e) must equal w(e)·e: check against a central difference of the loss.
    #[test]
    fn weight_is_loss_derivative_over_e() {
        for kernel in [
            RobustKernel::Huber(1.345),
            RobustKernel::Cauchy(0.7),
            RobustKernel::GemanMcClure(1.2),
            RobustKernel::Tukey(4.685),
        ] {
            for &e in &[0.1, 0.9, 1.3, 2.0, 3.5, 7.0] {
                let h = 1e-6;
                let d = (kernel.loss(e + h) - kernel.loss(e - h)) / (2.0 * h);
                assert!(
                    (d - kernel.weight(e) * e).abs() < 1e-6,
                    "{kernel} at {e}: {d} vs {}",
                    kernel.weight(e) * e
                );
            }
            // Near zero every kernel is the quadratic e²/2.
            assert!((kernel.loss(1e-4) - 0.5e-8).abs() < 1e-12);
        }
    }

    #[test]
    fn parse_reads_names_and_constants() {
        assert_eq!(
            RobustKernel::parse("huber:1.345"),
            Ok(RobustKernel::Huber(1.345))
        );
        assert_eq!(
            RobustKernel::parse("cauchy"),
            Ok(RobustKernel::Cauchy(2.3849))
        );
        assert!(RobustKernel::parse("bogus:1").is_err());
        assert!(RobustKernel::parse("huber:-1").is_err());
    }
}
