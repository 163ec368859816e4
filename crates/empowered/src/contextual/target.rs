//! The diversity target of contextual Empowered Skills: E_c\[H(O | c)\] ≥ h*, with β as the
//! constraint's multiplier (derivation in `docs/diversity-target.md`, §6).
//!
//! The batch holds one outcome per context, so the conditional entropy of the reweighted
//! batch is measured through a Gaussian model of O given c whose mean is linear in the
//! update's value features ψ(c) (quadratic in c by default): the weighted least-squares fit
//! of the outcomes on (1, ψ(c)) and the entropy of its weighted residual covariance. The
//! features are those in which the dual already models how the value depends on the
//! context; a mean that bends beyond them still adds its curvature to the measured spread
//! (with linear features, the arcs of contextual reaching counted as 5 cm of spread:
//! `docs/reproductions/contextual.md`). β is found by the same safeguarded root search as in
//! the plain algorithm ([`crate::empowered::target`]), each evaluation one fixed-β solve of
//! the contextual dual, so every candidate, and the chosen one, satisfies the KL bound.

use nalgebra::DMatrix;

use super::policy::FeatureMap;
use super::reps::standardized_value_features;
use crate::empowered::target::HALF_LN_2PI_E;

/// The entropy (nats) of the Gaussian conditional O | c fitted to `outcomes` and
/// `contexts` with the normalised `weights`, its mean linear in (1, φ(c)) for the feature
/// map `features` (contextual Empowered Skills measures its target with its value
/// features, [`ContextualEmpoweredConfig::value_features`](crate::contextual::ContextualEmpoweredConfig::value_features)).
///
/// The fit regresses o on x = (1, φ(c)) by weighted least squares; the residual covariance
/// Σ = Σ_i w_i e_i e_iᵀ is scaled by n_eff/(n_eff − p), with n_eff = 1/Σ w_i² and p the
/// rank of x on the weights' support, which makes it unbiased under uniform weights (and
/// reduces to the plain algorithm's 1/(1 − Σ w²) where the context is constant). The
/// result is ½·ln det(2πe·Σ), eigenvalues floored at 1e-300 so that collapsed weights give
/// a very negative finite number.
///
/// ```
/// use empowered::contextual::target::conditional_outcome_entropy;
/// use empowered::contextual::ContextFeatures;
/// // o = 2c² + noise of std 0.1: quadratic features explain the bend, and the entropy
/// // is the noise's; linear features count the bend as spread.
/// let contexts: Vec<Vec<f64>> = (0..400).map(|i| vec![(i as f64 * 0.618).fract()]).collect();
/// let outcomes: Vec<Vec<f64>> = contexts.iter().enumerate()
///     .map(|(i, c)| vec![2.0 * c[0] * c[0] + 0.1 * ((i as f64 * 0.7548).fract() - 0.5) * 12f64.sqrt()])
///     .collect();
/// let w = vec![1.0 / 400.0; 400];
/// let noise = 0.1f64.ln() + 1.4189385332046727;
/// let h = conditional_outcome_entropy(&outcomes, &contexts, &ContextFeatures::Quadratic, &w);
/// assert!((h - noise).abs() < 0.05);
/// let linear = conditional_outcome_entropy(&outcomes, &contexts, &ContextFeatures::Linear, &w);
/// assert!(linear > noise + 0.3);
/// ```
pub fn conditional_outcome_entropy(
    outcomes: &[Vec<f64>],
    contexts: &[Vec<f64>],
    features: &dyn FeatureMap,
    weights: &[f64],
) -> f64 {
    let (psi, _) = standardized_value_features(features, contexts);
    conditional_entropy_on(outcomes, &psi, weights)
}

/// [`conditional_outcome_entropy`] on the regressors `psi` (N × q, without the constant),
/// which the update computes once per batch.
pub(crate) fn conditional_entropy_on(
    outcomes: &[Vec<f64>],
    psi: &DMatrix<f64>,
    weights: &[f64],
) -> f64 {
    // Singular values of the √w-scaled design below this count as zero (the columns of
    // ψ are standardised, and the weights sum to one).
    const RANK_TOL: f64 = 1e-12;
    let n = outcomes.len();
    let d = outcomes.first().map_or(0, Vec::len);
    let p = 1 + psi.ncols();
    let sw: Vec<f64> = weights.iter().map(|w| w.max(0.0).sqrt()).collect();
    // √w-scaled rows: the weighted fit is the ordinary least squares of these.
    let xw = DMatrix::from_fn(n, p, |i, j| {
        sw[i] * if j == 0 { 1.0 } else { psi[(i, j - 1)] }
    });
    let ow = DMatrix::from_fn(n, d, |i, j| sw[i] * outcomes[i][j]);
    // The SVD's least squares keeps features that are collinear on the weights' support
    // (a rank-deficient x) from blowing up the coefficients.
    let svd = xw.clone().svd(true, true);
    let rank = svd
        .singular_values
        .iter()
        .filter(|s| **s > RANK_TOL)
        .count();
    let coef = svd
        .solve(&ow, RANK_TOL)
        .unwrap_or_else(|_| DMatrix::zeros(p, d));
    let resid = ow - xw * coef;
    let mut cov = resid.transpose() * resid;
    let sum_w2: f64 = weights.iter().map(|w| w * w).sum();
    let n_eff = if sum_w2 > 0.0 { 1.0 / sum_w2 } else { 0.0 };
    if n_eff > rank as f64 + 1e-9 {
        cov *= n_eff / (n_eff - rank as f64);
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
    use crate::contextual::ContextFeatures;
    use crate::metrics::weighted_gaussian_fit_entropy;

    #[test]
    fn a_constant_context_gives_the_plain_entropy() {
        // With one context value x = (1, φ(c)) is rank 1: the fit is the weighted mean.
        let outcomes: Vec<Vec<f64>> = (0..30)
            .map(|i| vec![(i as f64 * 0.618).fract(), (i as f64 * 0.382).fract()])
            .collect();
        let contexts = vec![vec![0.7]; 30];
        let w: Vec<f64> = (0..30).map(|i| 1.0 + (i % 3) as f64).collect();
        let total: f64 = w.iter().sum();
        let w: Vec<f64> = w.iter().map(|v| v / total).collect();
        let plain = weighted_gaussian_fit_entropy(&outcomes, &w);
        for features in [ContextFeatures::Linear, ContextFeatures::Quadratic] {
            // The constant features are dropped: the fit is the weighted mean, of rank 1.
            let h = conditional_outcome_entropy(&outcomes, &contexts, &features, &w);
            assert!((h - plain).abs() < 1e-9, "{features:?}: {h} {plain}");
        }
    }

    #[test]
    fn the_context_explains_the_mean_away() {
        // o = c exactly: no spread is left given the context but rounding (residuals of
        // 1e-16, an entropy near ½·ln(2πe·1e-32) = −35.4), while the outcomes' own
        // spread is 0.29 (0.18 nats).
        let contexts: Vec<Vec<f64>> = (0..20).map(|i| vec![i as f64 / 20.0]).collect();
        let outcomes = contexts.clone();
        let h = conditional_outcome_entropy(
            &outcomes,
            &contexts,
            &ContextFeatures::Linear,
            &[0.05; 20],
        );
        assert!(h < -30.0 && h.is_finite(), "{h}");
    }

    #[test]
    fn collinear_features_count_once_in_the_correction() {
        // Two contexts that are copies of each other: x = (1, c, c) has rank 2, and the
        // correction counts 2 parameters, as for the one context alone.
        let one: Vec<Vec<f64>> = (0..30).map(|i| vec![(i as f64 * 0.618).fract()]).collect();
        let two: Vec<Vec<f64>> = one.iter().map(|c| vec![c[0], c[0]]).collect();
        let outcomes: Vec<Vec<f64>> = (0..30)
            .map(|i| vec![one[i][0] + (i as f64 * 0.382).fract()])
            .collect();
        let w = vec![1.0 / 30.0; 30];
        let a = conditional_outcome_entropy(&outcomes, &one, &ContextFeatures::Linear, &w);
        let b = conditional_outcome_entropy(&outcomes, &two, &ContextFeatures::Linear, &w);
        assert!((a - b).abs() < 1e-9, "{a} {b}");
    }
}
