//! The diversity target of contextual Empowered Skills: E_c\[H(O | c)\] ≥ h*, with β as the
//! constraint's multiplier (derivation in `docs/diversity-target.md`, §6).
//!
//! The conditional entropy of the reweighted batch is the entropy of a Gaussian residual
//! around a model of the outcome mean given the context, fitted by weighted least squares:
//!
//! - **when the batch repeats contexts** (several rollouts of one context), the mean of
//!   each distinct context: the residual is the spread within the contexts, exact
//!   whatever the shape of the outcome mean;
//! - **otherwise** (one rollout per context), a mean linear in (1, c). Where the outcome
//!   mean bends with the context, the bend adds to the measured spread: on contextual
//!   reaching and table tennis it counted as 5 cm of spread, and the policies ended 3–5
//!   nats narrower than asked (`docs/reproductions/contextual.md`). A mean quadratic in c
//!   halved that bias on reaching's 2-D contexts but needs 28 parameters for table
//!   tennis's 6-D ones, beyond the 20–30 effective samples of a 50-sample batch.
//!
//! β is found by the same safeguarded root search as in the plain algorithm
//! ([`crate::empowered::target`]), each evaluation one fixed-β solve of the contextual
//! dual, so every candidate, and the chosen one, satisfies the KL bound.

use std::collections::HashMap;

use nalgebra::DMatrix;

use super::reps::standardized_value_features;
use crate::empowered::target::HALF_LN_2PI_E;

/// The entropy (nats) of the Gaussian conditional O | c fitted to `outcomes` and
/// `contexts` with the normalised `weights`: around the mean of each distinct context
/// when the batch repeats contexts (bit-equal ones), around a mean linear in (1, c)
/// otherwise.
///
/// The fit regresses o on x, (1, c) or the indicators of the distinct contexts, by
/// weighted least squares; the residual covariance Σ = Σ_i w_i e_i e_iᵀ is divided by
/// 1 − tr(W·X(XᵀWX)⁻¹XᵀW), the share of the weights the fitted mean does not take, which
/// makes it unbiased for any fixed weights (with uniform weights 1 − p/N for a design of
/// rank p; with the indicators of the contexts 1 − Σ_g Σ_{i∈g} w_i²/W_g; where the context
/// is constant the plain algorithm's 1 − Σ w²). The result is ½·ln det(2πe·Σ),
/// eigenvalues floored at 1e-300 so that collapsed weights give a very negative finite
/// number.
///
/// ```
/// use empowered::contextual::target::conditional_outcome_entropy;
/// // o = 2c² + noise of std 0.1, five rollouts of each of 80 contexts: the spread within
/// // the contexts is the noise's, whatever the bend of the mean.
/// let contexts: Vec<Vec<f64>> = (0..400).map(|i| vec![((i / 5) as f64 * 0.618).fract()]).collect();
/// let outcomes: Vec<Vec<f64>> = contexts.iter().enumerate()
///     .map(|(i, c)| {
///         let u = ((i * i) as f64 * 0.7548 + i as f64 * 0.3).fract();
///         vec![2.0 * c[0] * c[0] + 0.1 * (u - 0.5) * 12f64.sqrt()]
///     })
///     .collect();
/// let w = vec![1.0 / 400.0; 400];
/// let noise = 0.1f64.ln() + 1.4189385332046727;
/// let h = conditional_outcome_entropy(&outcomes, &contexts, &w);
/// assert!((h - noise).abs() < 0.05);
/// // One rollout per context: the linear mean leaves the bend in the residual.
/// let single: Vec<Vec<f64>> = (0..400).map(|i| vec![contexts[i][0] + 1e-9 * i as f64]).collect();
/// assert!(conditional_outcome_entropy(&outcomes, &single, &w) > noise + 0.3);
/// ```
pub fn conditional_outcome_entropy(
    outcomes: &[Vec<f64>],
    contexts: &[Vec<f64>],
    weights: &[f64],
) -> f64 {
    conditional_entropy_on(outcomes, &mean_regressors(contexts), weights)
}

/// The regressors of the outcome mean, without the constant: the indicators of the
/// distinct contexts but the first when some context repeats, the contexts themselves
/// (standardised) otherwise.
pub(crate) fn mean_regressors(contexts: &[Vec<f64>]) -> DMatrix<f64> {
    let n = contexts.len();
    // Bit-equal contexts share a key; a map keeps large batches of distinct contexts linear.
    let mut distinct: HashMap<Vec<u64>, usize> = HashMap::new();
    let group: Vec<usize> = contexts
        .iter()
        .map(|c| {
            let next = distinct.len();
            *distinct
                .entry(c.iter().map(|v| v.to_bits()).collect())
                .or_insert(next)
        })
        .collect();
    if distinct.len() < n {
        DMatrix::from_fn(n, distinct.len() - 1, |i, j| f64::from(group[i] == j + 1))
    } else {
        standardized_value_features(&super::ContextFeatures::Linear, contexts).0
    }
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
    // The weighted trace of the hat matrix, tr(W·X(XᵀWX)⁻¹XᵀW) = Σ_i w_i P_ii with P the
    // projection onto the scaled design's columns: the share of the weights the fit of
    // the mean takes, so that E[Σ w e²] = (1 − it)·σ² for fixed weights.
    let leverage = svd.u.as_ref().map_or(0.0, |u| {
        svd.singular_values
            .iter()
            .enumerate()
            .filter(|(_, s)| **s > RANK_TOL)
            .map(|(k, _)| {
                (0..n)
                    .map(|i| weights[i].max(0.0) * u[(i, k)].powi(2))
                    .sum::<f64>()
            })
            .sum()
    });
    let coef = svd
        .solve(&ow, RANK_TOL)
        .unwrap_or_else(|_| DMatrix::zeros(p, d));
    let resid = ow - xw * coef;
    let mut cov = resid.transpose() * resid;
    if leverage < 1.0 - 1e-9 {
        cov /= 1.0 - leverage;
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
        // With one context value x = (1, φ(c)) is rank 1: the fit is the weighted mean.
        let outcomes: Vec<Vec<f64>> = (0..30)
            .map(|i| vec![(i as f64 * 0.618).fract(), (i as f64 * 0.382).fract()])
            .collect();
        let contexts = vec![vec![0.7]; 30];
        let w: Vec<f64> = (0..30).map(|i| 1.0 + (i % 3) as f64).collect();
        let total: f64 = w.iter().sum();
        let w: Vec<f64> = w.iter().map(|v| v / total).collect();
        let plain = weighted_gaussian_fit_entropy(&outcomes, &w);
        let h = conditional_outcome_entropy(&outcomes, &contexts, &w);
        assert!((h - plain).abs() < 1e-9, "{h} {plain}");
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

    #[test]
    fn repeated_contexts_give_the_pooled_spread_within_them() {
        // Three rollouts of each of 12 contexts whose mean jumps around: under uniform
        // weights the measure is the pooled within-context covariance with N − G degrees
        // of freedom, computed here directly.
        let (g, k) = (12, 3);
        let contexts: Vec<Vec<f64>> = (0..g * k)
            .map(|i| vec![((i / k) as f64 * 0.618).fract(), (i / k) as f64])
            .collect();
        let outcomes: Vec<Vec<f64>> = (0..g * k)
            .map(|i| {
                let c = &contexts[i];
                let jump = (7.0 * c[0]).sin() * 3.0 + c[1] * c[1];
                vec![
                    jump + (i as f64 * 0.7548).fract(),
                    -jump + (i as f64 * 0.382).fract(),
                ]
            })
            .collect();
        let n = (g * k) as f64;
        let mut cov = [[0.0; 2]; 2];
        for grp in 0..g {
            let rows = &outcomes[grp * k..(grp + 1) * k];
            let m: Vec<f64> = (0..2)
                .map(|j| rows.iter().map(|o| o[j]).sum::<f64>() / k as f64)
                .collect();
            for o in rows {
                for a in 0..2 {
                    for b in 0..2 {
                        cov[a][b] += (o[a] - m[a]) * (o[b] - m[b]) / (n - g as f64);
                    }
                }
            }
        }
        let det = cov[0][0] * cov[1][1] - cov[0][1] * cov[1][0];
        let expected = 2.0 * HALF_LN_2PI_E + 0.5 * det.ln();
        let h = conditional_outcome_entropy(&outcomes, &contexts, &vec![1.0 / n; g * k]);
        assert!((h - expected).abs() < 1e-9, "{h} {expected}");
    }

    #[test]
    fn the_weighted_correction_is_unbiased_for_fixed_weights() {
        // Eight contexts of five rollouts, weights ∝ 1 + (i mod 7)², noise N(0, 1) around
        // means far apart: the mean of exp(2(H − ½ln 2πe)) = σ² over 4,000 draws is 1. The
        // uniform-weights correction n_eff/(n_eff − 8) is 4–5 % too wide here.
        use rand_distr::{Distribution, StandardNormal};
        let (g, k) = (8, 5);
        let n = g * k;
        let w: Vec<f64> = (0..n).map(|i| 1.0 + ((i % 7) as f64).powi(2)).collect();
        let total: f64 = w.iter().sum();
        let w: Vec<f64> = w.iter().map(|v| v / total).collect();
        let contexts: Vec<Vec<f64>> = (0..n).map(|i| vec![(i / k) as f64]).collect();
        let psi = mean_regressors(&contexts);
        let mut rng = crate::rng::stream(3, &[1]);
        let draws = 4000;
        let mut mean = 0.0;
        for _ in 0..draws {
            let o: Vec<Vec<f64>> = (0..n)
                .map(|i| {
                    let e: f64 = StandardNormal.sample(&mut rng);
                    vec![3.0 * (i / k) as f64 + e]
                })
                .collect();
            let h = conditional_entropy_on(&o, &psi, &w);
            mean += (2.0 * (h - HALF_LN_2PI_E)).exp() / draws as f64;
        }
        assert!((mean - 1.0).abs() < 0.02, "mean corrected variance {mean}");
    }

    #[test]
    fn a_context_whose_rollouts_all_failed_leaves_the_count() {
        // Zero weight on every rollout of one context: its indicator column is zero on
        // the weights' support and does not count as a parameter.
        let contexts: Vec<Vec<f64>> = (0..20).map(|i| vec![(i / 4) as f64]).collect();
        let outcomes: Vec<Vec<f64>> = (0..20)
            .map(|i| vec![(i / 4) as f64 * 10.0 + (i as f64 * 0.618).fract()])
            .collect();
        let mut w = vec![1.0 / 16.0; 20];
        w[16..].iter_mut().for_each(|v| *v = 0.0);
        let h = conditional_outcome_entropy(&outcomes, &contexts, &w);
        let kept = conditional_outcome_entropy(&outcomes[..16], &contexts[..16], &w[..16]);
        assert!((h - kept).abs() < 1e-9, "{h} {kept}");
    }
}
