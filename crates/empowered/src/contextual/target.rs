//! The diversity target of contextual Empowered Skills: E_c\[H(O | c)\] ≥ h*, with β as the
//! constraint's multiplier (derivation in `docs/diversity-target.md`, §5).
//!
//! The batch holds one outcome per context, so the conditional entropy of the reweighted
//! batch is measured through a linear-Gaussian model of O given c: the weighted
//! least-squares fit of the outcomes on (1, c) and the entropy of its weighted residual
//! covariance. For a policy whose outcome mean is linear in the context over the
//! context range this is E_c\[H(O | c)\] of the Gaussian conditional; a mean that bends
//! adds its curvature to the residual and so to the measured spread. β is found by the
//! same safeguarded root search as in the plain algorithm
//! ([`crate::empowered::target`]), each evaluation one fixed-β solve of the contextual
//! dual, so every candidate, and the chosen one, satisfies the KL bound.

use nalgebra::DMatrix;

use crate::empowered::target::HALF_LN_2PI_E;

/// The entropy (nats) of the linear-Gaussian conditional O | c fitted to `outcomes` and
/// `contexts` with the normalised `weights`.
///
/// The fit regresses o on x = (1, c) by weighted least squares; the residual covariance
/// Σ = Σ_i w_i e_i e_iᵀ is scaled by n_eff/(n_eff − p), with n_eff = 1/Σ w_i² and p the
/// length of x, which makes it unbiased under uniform weights (and reduces to the plain
/// algorithm's 1/(1 − Σ w²) for p = 1). The result is ½·ln det(2πe·Σ), eigenvalues
/// floored at 1e-300 so that collapsed weights give a very negative finite number.
///
/// ```
/// use empowered::contextual::target::conditional_outcome_entropy;
/// // o = 2c + noise of std 0.1: the context explains the mean, the entropy is the noise's.
/// let contexts: Vec<Vec<f64>> = (0..400).map(|i| vec![(i as f64 * 0.618).fract()]).collect();
/// let outcomes: Vec<Vec<f64>> = contexts.iter().enumerate()
///     .map(|(i, c)| vec![2.0 * c[0] + 0.1 * ((i as f64 * 0.7548).fract() - 0.5) * 12f64.sqrt()])
///     .collect();
/// let h = conditional_outcome_entropy(&outcomes, &contexts, &vec![1.0 / 400.0; 400]);
/// assert!((h - (0.1f64.ln() + 1.4189385332046727)).abs() < 0.05);
/// ```
pub fn conditional_outcome_entropy(
    outcomes: &[Vec<f64>],
    contexts: &[Vec<f64>],
    weights: &[f64],
) -> f64 {
    let n = outcomes.len();
    let (d, dc) = (
        outcomes.first().map_or(0, Vec::len),
        contexts.first().map_or(0, Vec::len),
    );
    let p = 1 + dc;
    let x = DMatrix::from_fn(n, p, |i, j| if j == 0 { 1.0 } else { contexts[i][j - 1] });
    let o = DMatrix::from_fn(n, d, |i, j| outcomes[i][j]);
    let sw = DMatrix::from_fn(n, 1, |i, _| weights[i].max(0.0).sqrt());
    // √w-scaled rows: the weighted fit is the ordinary least squares of these.
    let xw = DMatrix::from_fn(n, p, |i, j| sw[i] * x[(i, j)]);
    let ow = DMatrix::from_fn(n, d, |i, j| sw[i] * o[(i, j)]);
    // The SVD's least squares keeps a context that is constant on the weights' support
    // (a rank-deficient x) from blowing up the coefficients.
    let coef = xw
        .clone()
        .svd(true, true)
        .solve(&ow, 1e-12)
        .unwrap_or_else(|_| DMatrix::zeros(p, d));
    let resid = ow - xw * coef;
    let mut cov = resid.transpose() * resid;
    let sum_w2: f64 = weights.iter().map(|w| w * w).sum();
    let n_eff = if sum_w2 > 0.0 { 1.0 / sum_w2 } else { 0.0 };
    if n_eff > p as f64 + 1e-9 {
        cov *= n_eff / (n_eff - p as f64);
    }
    let log_det: f64 = cov
        .symmetric_eigenvalues()
        .iter()
        .map(|v| v.max(1e-300).ln())
        .sum();
    d as f64 * HALF_LN_2PI_E + 0.5 * log_det
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::weighted_gaussian_fit_entropy;

    #[test]
    fn a_constant_context_gives_the_plain_entropy() {
        // With one context value x = (1, c) is rank 1: the fit is the weighted mean.
        let outcomes: Vec<Vec<f64>> = (0..30)
            .map(|i| vec![(i as f64 * 0.618).fract(), (i as f64 * 0.382).fract()])
            .collect();
        let contexts = vec![vec![0.7]; 30];
        let w: Vec<f64> = (0..30).map(|i| 1.0 + (i % 3) as f64).collect();
        let total: f64 = w.iter().sum();
        let w: Vec<f64> = w.iter().map(|v| v / total).collect();
        let plain = weighted_gaussian_fit_entropy(&outcomes, &w);
        let h = conditional_outcome_entropy(&outcomes, &contexts, &w);
        // The rank-deficient fit has one parameter, but the correction counts p = 2.
        let n_eff = 1.0 / w.iter().map(|v| v * v).sum::<f64>();
        let shift = (n_eff - 1.0) / (n_eff - 2.0);
        assert!((h - plain - shift.ln()).abs() < 1e-9, "{h} {plain}");
    }

    #[test]
    fn the_context_explains_the_mean_away() {
        // o = c exactly: no spread is left given the context but rounding (residuals of
        // 1e-16, an entropy near ½·ln(2πe·1e-32) = −35.4), while the outcomes' own
        // spread is 0.29 (0.18 nats).
        let contexts: Vec<Vec<f64>> = (0..20).map(|i| vec![i as f64 / 20.0]).collect();
        let outcomes = contexts.clone();
        let h = conditional_outcome_entropy(&outcomes, &contexts, &[0.05; 20]);
        assert!(h < -30.0 && h.is_finite(), "{h}");
    }
}
