//! Seeded random streams, one per simulator component, and the draws they make.
//!
//! Every component draws from its own ChaCha8 stream of the run's seed, so changing
//! one part of a scenario (say the detector) leaves the others' draws (the field, the
//! odometry noise) bit-identical. The draw helpers never panic: degenerate ranges
//! return their lower end and probabilities are clamped to [0, 1].

use nalgebra::{Vector2, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The random streams of a run; each component owns one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    Stalks = 1,
    Weeds = 2,
    Ground = 3,
    Rover = 4,
    Odometry = 5,
    Planes = 6,
    Detector = 7,
    Features = 8,
    Gnss = 9,
    Prior = 10,
    Imu = 12,
}

/// The generator of `stream` for `seed`.
pub fn stream(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}

/// N(0, 1).
pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// N(0, sd²) per axis.
pub fn normal3(rng: &mut ChaCha8Rng, sd: f64) -> Vector3<f64> {
    Vector3::new(normal(rng), normal(rng), normal(rng)) * sd
}

pub fn normal2(rng: &mut ChaCha8Rng, sd: f64) -> Vector2<f64> {
    Vector2::new(normal(rng), normal(rng)) * sd
}

/// N(0, diag(sigmas²)) on an SE(3) tangent.
pub fn tangent6(rng: &mut ChaCha8Rng, sigmas: &[f64; 6]) -> Vector6<f64> {
    Vector6::from_fn(|i, _| normal(rng) * sigmas[i])
}

/// U[lo, hi).
pub fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let u: f64 = rng.random();
    if hi > lo {
        lo + (hi - lo) * u
    } else {
        lo
    }
}

/// true with probability p.
pub fn chance(rng: &mut ChaCha8Rng, p: f64) -> bool {
    let u: f64 = rng.random();
    u < p
}

/// Exp(rate) (mean 1/rate); +∞ for a zero rate.
pub fn exponential(rng: &mut ChaCha8Rng, rate: f64) -> f64 {
    if !(rate > 0.0) {
        return f64::INFINITY;
    }
    let u: f64 = rng.random();
    -(1.0 - u).ln() / rate
}

/// ±1 with equal probability.
pub fn sign(rng: &mut ChaCha8Rng) -> f64 {
    if chance(rng, 0.5) {
        1.0
    } else {
        -1.0
    }
}

/// An index in 0..n (0 when n = 0).
pub fn index(rng: &mut ChaCha8Rng, n: usize) -> usize {
    if n == 0 {
        return 0;
    }
    rng.random_range(0..n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_repeat_and_differ() {
        let draw = |seed, s| {
            let mut rng = stream(seed, s);
            (0..4).map(|_| normal(&mut rng)).collect::<Vec<_>>()
        };
        assert_eq!(draw(5, Stream::Odometry), draw(5, Stream::Odometry));
        assert_ne!(draw(5, Stream::Odometry), draw(5, Stream::Detector));
        assert_ne!(draw(5, Stream::Odometry), draw(6, Stream::Odometry));
    }

    #[test]
    fn degenerate_draws_do_not_panic() {
        let mut rng = stream(1, Stream::Stalks);
        assert_eq!(uniform(&mut rng, 2.0, 2.0), 2.0);
        assert_eq!(index(&mut rng, 0), 0);
        assert!(!chance(&mut rng, -1.0) && chance(&mut rng, 2.0));
        assert!(exponential(&mut rng, 0.0).is_infinite());
    }
}
