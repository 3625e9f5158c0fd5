//! The diagonal Gaussian policy's formulas: log-probability, entropy, KL,
//! and their derivatives.

/// ½ ln(2π)
pub const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_8;

/// ln N(a; μ, σ) summed over the action's dimensions.
pub fn log_prob(a: &[f32], mu: &[f32], sigma: &[f32]) -> f64 {
    a.iter()
        .zip(mu)
        .zip(sigma)
        .map(|((&a, &m), &s)| {
            let (a, m, s) = (a as f64, m as f64, s as f64);
            -(a - m).powi(2) / (2.0 * s * s) - s.ln() - HALF_LOG_2PI
        })
        .sum()
}

/// Entropy of the diagonal Gaussian: Σ (ln σ + ½ ln(2πe)).
pub fn entropy(sigma: &[f32]) -> f64 {
    sigma
        .iter()
        .map(|&s| (s as f64).ln() + HALF_LOG_2PI + 0.5)
        .sum()
}

/// KL(old ‖ new) of two diagonal Gaussians, summed over dimensions.
pub fn kl(mu_old: &[f32], sigma_old: &[f32], mu_new: &[f32], sigma_new: &[f32]) -> f64 {
    (0..mu_old.len())
        .map(|j| {
            let (mo, so, mn, sn) = (
                mu_old[j] as f64,
                sigma_old[j] as f64,
                mu_new[j] as f64,
                sigma_new[j] as f64,
            );
            (sn / so).ln() + (so * so + (mo - mn).powi(2)) / (2.0 * sn * sn) - 0.5
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_probability_entropy_and_kl_match_hand_computed_values() {
        // One dimension: N(1; 0, 2) = −1/8 − ln 2 − ½ ln 2π.
        let lp = log_prob(&[1.0], &[0.0], &[2.0]);
        assert!((lp - (-0.125 - 2f64.ln() - HALF_LOG_2PI)).abs() < 1e-12);
        // Entropy of σ = 1: ½ ln(2πe) ≈ 1.4189385.
        assert!((entropy(&[1.0]) - 1.418_938_533_204_672_7).abs() < 1e-12);
        // KL(N(0,1) ‖ N(1,2)) = ln 2 + (1 + 1)/8 − ½.
        let k = kl(&[0.0], &[1.0], &[1.0], &[2.0]);
        assert!((k - (2f64.ln() + 0.25 - 0.5)).abs() < 1e-12);
        assert_eq!(kl(&[0.3, 0.1], &[0.5, 2.0], &[0.3, 0.1], &[0.5, 2.0]), 0.0);
    }
}
