//! Which estimates are stalks: the off-plane test after the joint solve.
//!
//! Weed stems grow between the rows, so an estimate more than
//! [`REJECT_SIGMAS`] σ from its corn plane is left out of the map, σ being the
//! stalks' scatter about the plane: the planter's, which [`scatter`] reads from
//! the run where it is wider than the records' σ, up to what a planter can do.

/// How many σ off its corn plane an estimate may sit and still be a stalk.
pub const REJECT_SIGMAS: f64 = 3.0;

/// Fewest stalks whose scatter about their planes is estimated.
pub const MIN_SCATTER_STALKS: usize = 20;

/// How far past the `stalk_on_plane` records' σ a run's scatter may be and
/// still be the planter's. On weedy rows the estimates spread wider than any
/// planter scatters stalks (the organic preset reads 5.7–6.2 cm over its
/// 2.5 cm), and that spread is weeds: a test that followed it kept them
/// (organic ε1 1.23 → 1.53 cm, precision 0.66 → 0.61).
pub const MAX_SCATTER_WIDENING: f64 = 1.25;

/// q₀.₂₅ of |z| for z ~ N(0, 1): Φ⁻¹(0.625).
const LOWER_QUARTILE_OF_HALF_NORMAL: f64 = 0.318_639;

/// The scatter (1-σ, m) of the stalks about their corn planes from the
/// solution's distances: the lower quartile of |d| over its value for a normal
/// scatter. A quantile this low holds where a third of the estimates are weed
/// stems spread over the inter-row. `None` below [`MIN_SCATTER_STALKS`].
pub fn scatter(distances: &[f64]) -> Option<f64> {
    if distances.len() < MIN_SCATTER_STALKS {
        return None;
    }
    let mut abs: Vec<f64> = distances.iter().map(|d| d.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let quartile = abs[abs.len() / 4];
    (quartile > 0.0).then_some(quartile / LOWER_QUARTILE_OF_HALF_NORMAL)
}

/// The planting scatter the test uses: the run's where it lies in (σ_record,
/// MAX_SCATTER_WIDENING·σ_record], else σ_record (a narrower run keeps the
/// records' allowance; a far wider one is read as weeds).
pub fn planting_sigma(scatter: Option<f64>, record: f64) -> f64 {
    match scatter {
        Some(s) if s > record && s <= MAX_SCATTER_WIDENING * record => s,
        _ => record,
    }
}

/// Whether an estimate `distance` (m) off its plane is a weed's.
pub fn is_off_plane(distance: f64, planting: f64) -> bool {
    distance.abs() > REJECT_SIGMAS * planting
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Normal scatter of 4 cm, then weeds spread over the inter-row as a quarter
    /// of all: the quartile reads the stalks' 4 cm, and with the weeds grows by
    /// a third where the RMS nearly triples.
    #[test]
    fn the_scatter_reads_the_stalks_past_the_weeds() {
        // A deterministic normal sample: Box–Muller on a 64-bit LCG's uniforms.
        let mut state: u64 = 1;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let mut distances = Vec::new();
        for _ in 0..2000 {
            let (u1, u2) = (uniform(), uniform());
            let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            distances.push(0.04 * z);
        }
        let stalks = scatter(&distances).unwrap();
        assert!((stalks / 0.04 - 1.0).abs() < 0.1, "{stalks}");
        distances.extend((0..667).map(|i| -0.38 + 0.76 * (i as f64 + 0.5) / 667.0));
        let with_weeds = scatter(&distances).unwrap();
        let rms = (distances.iter().map(|d| d * d).sum::<f64>() / distances.len() as f64).sqrt();
        assert!(
            with_weeds < 1.4 * 0.04 && rms > 2.5 * 0.04,
            "{with_weeds} {rms}"
        );
        assert_eq!(scatter(&distances[..MIN_SCATTER_STALKS - 1]), None);
        assert_eq!(planting_sigma(Some(0.01), 0.03), 0.03);
        assert_eq!(planting_sigma(Some(0.035), 0.03), 0.035);
        assert_eq!(planting_sigma(Some(0.06), 0.03), 0.03);
        assert_eq!(planting_sigma(None, 0.03), 0.03);
        assert!(is_off_plane(0.1, 0.03) && !is_off_plane(-0.08, 0.03));
    }
}
