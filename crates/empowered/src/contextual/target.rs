//! The diversity target of contextual Empowered Skills: E_c\[H(O | c)\] ≥ h*, with β as the
//! constraint's multiplier (derivation in `docs/diversity-target.md`, §6).
//!
//! The conditional entropy of the reweighted batch is the entropy of a Gaussian residual
//! around a model of the outcome mean given the context, fitted by weighted least squares:
//!
//! - **when the batch repeats contexts** (several rollouts of one context), the mean of
//!   each distinct context: the residual is the spread within the contexts, exact
//!   whatever the shape of the outcome mean. Pooled over the contexts it reads clouds
//!   that turn from context to context as rounder, and so wider, than each is; the update
//!   subtracts the batch's [`per_context_entropy_gap`], measured under uniform weights;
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
use crate::metrics::log_det_bias;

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

/// The residual degrees of freedom the rollouts that did not fail leave around the outcome
/// mean: their count less the rank of the mean's design (1, ψ) on them, where ψ are the
/// [`mean_regressors`] of the whole batch. With repeated contexts that rank is the number
/// of distinct contexts among them, so a context with one such rollout adds nothing; below
/// the outcomes' dimension their residual covariance is singular whatever the weights.
pub(crate) fn residual_dof(psi: &DMatrix<f64>, failed: &[bool]) -> usize {
    let kept: Vec<usize> = (0..psi.nrows())
        .filter(|&i| !failed.get(i).copied().unwrap_or(false))
        .collect();
    if kept.is_empty() {
        return 0;
    }
    let x = DMatrix::from_fn(kept.len(), 1 + psi.ncols(), |r, j| {
        if j == 0 {
            1.0
        } else {
            psi[(kept[r], j - 1)]
        }
    });
    let sv = x.singular_values();
    let tol = sv.max() * 1e-9 * kept.len().max(psi.ncols() + 1) as f64;
    kept.len() - sv.iter().filter(|&&v| v > tol).count()
}

/// How far the pooled spread within the contexts overstates the mean of the per-context
/// entropies (nats): ½·ln det S̄ − (1/G)·Σ_g ½·ln det S_g, with S_g the unbiased covariance of
/// context g's successful rollouts, S̄ = Σ_g k_g S_g / Σ_g k_g their pooled covariance (k_g =
/// n_g − 1 degrees of freedom), and each ln det corrected by its Gaussian small-sample
/// bias [`log_det_bias`]. Uniform weights on the rollouts
/// that did not fail (`failed` empty: none did); contexts are grouped by bit-equal values,
/// and only those with at least d + 2 successful rollouts enter.
///
/// A context's own term is, besides, the jackknife of its corrected ½·ln det S_g over its
/// rollouts, n_g·h − (n_g − 1)·mean_i h_(−i): the Wishart correction is exact for Gaussian
/// clouds, and the jackknife, unbiased then too, removes most of the rest of the bias
/// where the clouds are not Gaussian. The reaching task's clouds are arcs: with five
/// rollouts per context the correction alone overstated the gap by 0.39 nats on average,
/// and the jackknife by −0.13 (`docs/diversity-target.md` §6).
///
/// By Jensen's inequality on ln det the population gap is ≥ 0, and it is zero exactly when
/// every context's outcome covariance is the same; it grows when the clouds turn or change
/// shape from context to context, as the reaching task's middle joint does. The
/// within-context measure of the update ([`conditional_outcome_entropy`] with repeated
/// contexts) is pooled, so contextual Empowered Skills subtracts this gap of the batch it
/// is told, which makes its measure an estimate of E_c\[H(O | c)\] itself.
///
/// `None` with fewer than two such contexts, or when a context's covariance is singular.
///
/// ```
/// use empowered::contextual::target::per_context_entropy_gap;
/// // Two contexts of 40 rollouts, one cloud stretched along x, the other along y: pooled,
/// // the clouds make a round one, ½·ln(((1 + 0.01)/2)²/0.01) ≈ 1.6 nats wider.
/// let mut outcomes = Vec::new();
/// let mut contexts = Vec::new();
/// for g in 0..2 {
///     for i in 0..40 {
///         let (u, v) = (((i * 7) % 40) as f64 / 40.0 - 0.49, ((i * 13) % 40) as f64 / 40.0 - 0.49);
///         let (a, b) = (u * 12f64.sqrt(), 0.1 * v * 12f64.sqrt());
///         outcomes.push(if g == 0 { vec![a, b] } else { vec![b, a] });
///         contexts.push(vec![g as f64]);
///     }
/// }
/// let gap = per_context_entropy_gap(&outcomes, &contexts, &[]).unwrap();
/// assert!((gap - 1.62).abs() < 0.1, "{gap}");
/// ```
pub fn per_context_entropy_gap(
    outcomes: &[Vec<f64>],
    contexts: &[Vec<f64>],
    failed: &[bool],
) -> Option<f64> {
    let d = outcomes.first().map_or(0, Vec::len);
    if d == 0
        || outcomes.len() != contexts.len()
        || !(failed.is_empty() || failed.len() == outcomes.len())
    {
        return None;
    }
    let mut groups: HashMap<Vec<u64>, Vec<usize>> = HashMap::new();
    let mut order = Vec::new();
    for (i, c) in contexts.iter().enumerate() {
        if failed.get(i).copied().unwrap_or(false) {
            continue;
        }
        let key: Vec<u64> = c.iter().map(|v| v.to_bits()).collect();
        let members = groups.entry(key.clone()).or_insert_with(|| {
            order.push(key);
            Vec::new()
        });
        members.push(i);
    }
    let half_log_det = |cov: &DMatrix<f64>| -> Option<f64> {
        let eig = cov.symmetric_eigenvalues();
        eig.iter()
            .all(|v| *v > 0.0 && v.is_finite())
            .then(|| 0.5 * eig.iter().map(|v| v.ln()).sum::<f64>())
    };
    let (mut pooled, mut dof, mut mean_h, mut used) = (DMatrix::zeros(d, d), 0, 0.0, 0);
    for key in &order {
        let members = &groups[key];
        if members.len() < d + 2 {
            continue;
        }
        let n = members.len();
        let k = n - 1;
        let mean: Vec<f64> = (0..d)
            .map(|j| members.iter().map(|&i| outcomes[i][j]).sum::<f64>() / n as f64)
            .collect();
        let deviations: Vec<DMatrix<f64>> = members
            .iter()
            .map(|&i| DMatrix::from_fn(d, 1, |j, _| outcomes[i][j] - mean[j]))
            .collect();
        let scatter = deviations
            .iter()
            .fold(DMatrix::zeros(d, d), |acc, e| acc + e * e.transpose());
        let corrected = |s: &DMatrix<f64>, k: usize| -> Option<f64> {
            Some(half_log_det(&(s / k as f64))? - 0.5 * log_det_bias(d, k))
        };
        // Leaving rollout i out removes n/(n − 1)·e_i e_iᵀ from the scatter about the mean.
        let mut left_out = 0.0;
        for e in &deviations {
            let s = &scatter - e * e.transpose() * (n as f64 / k as f64);
            left_out += corrected(&s, k - 1)?;
        }
        mean_h += n as f64 * corrected(&scatter, k)? - k as f64 * left_out / n as f64;
        pooled += scatter;
        dof += k;
        used += 1;
    }
    if used < 2 {
        return None;
    }
    let pooled_h = half_log_det(&(pooled / dof as f64))? - 0.5 * log_det_bias(d, dof);
    Some(pooled_h - mean_h / used as f64)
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
    fn residual_degrees_of_freedom_count_the_successes_beyond_each_mean() {
        // Three contexts of four rollouts: repeated, the mean takes one per context.
        let cs: Vec<Vec<f64>> = (0..12).map(|i| vec![(i / 4) as f64]).collect();
        let psi = mean_regressors(&cs);
        assert_eq!(residual_dof(&psi, &[]), 12 - 3);
        // Context 0 keeps two successes, context 1 one, context 2 none: 3 − 2 = 1.
        let failed: Vec<bool> = (0..12).map(|i| !matches!(i, 0 | 1 | 4)).collect();
        assert_eq!(residual_dof(&psi, &failed), 1);
        assert_eq!(residual_dof(&psi, &[true; 12]), 0);
        // Distinct 2-D contexts: a mean linear in (1, c) takes three.
        let distinct: Vec<Vec<f64>> = (0..12)
            .map(|i| vec![(i as f64 * 0.618).fract(), (i as f64 * 0.382).fract()])
            .collect();
        let psi = mean_regressors(&distinct);
        assert_eq!(residual_dof(&psi, &[]), 9);
        let failed: Vec<bool> = (0..12).map(|i| i >= 4).collect();
        assert_eq!(residual_dof(&psi, &failed), 1);
    }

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

    /// Mean and standard error of the gap over `draws` batches of `g` contexts × `n`
    /// rollouts, context j's cloud R(θ_j)·(u, r·v + bend·(u² − 1)) with u, v standard
    /// normal and θ_j = j·`turn`/g: Gaussian for `bend` = 0, an arc otherwise.
    fn gap_over_draws(
        (g, n): (usize, usize),
        turn: f64,
        (r, bend): (f64, f64),
        draws: usize,
    ) -> (f64, f64) {
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = crate::rng::stream(7, &[g as u64, n as u64]);
        let contexts: Vec<Vec<f64>> = (0..g * n).map(|i| vec![(i / n) as f64]).collect();
        let gaps: Vec<f64> = (0..draws)
            .map(|_| {
                let outcomes: Vec<Vec<f64>> = (0..g * n)
                    .map(|i| {
                        let th = (i / n) as f64 * turn / g as f64;
                        let (u, v): (f64, f64) = (
                            StandardNormal.sample(&mut rng),
                            StandardNormal.sample(&mut rng),
                        );
                        let v = r * v + bend * (u * u - 1.0);
                        vec![th.cos() * u - th.sin() * v, th.sin() * u + th.cos() * v]
                    })
                    .collect();
                per_context_entropy_gap(&outcomes, &contexts, &[]).unwrap()
            })
            .collect();
        let mean = gaps.iter().sum::<f64>() / draws as f64;
        let var = gaps.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (draws - 1) as f64;
        (mean, (var / draws as f64).sqrt())
    }

    #[test]
    fn the_gap_is_unbiased_for_clouds_that_turn_and_zero_for_equal_ones() {
        // Ten contexts of five rollouts, clouds of axes 1 and 0.2 turned through half a
        // circle: pooled they are round with variance (1 + 0.04)/2, so the gap is
        // ln 0.52 − ½ ln 0.04 = 0.9555 nats. Without the ln det corrections the estimate
        // would sit 0.43 nats too high (the ψ terms of 4 against 40 degrees of freedom).
        //
        // The pooled correction is the Wishart one, exact for equal clouds; for these it
        // leaves the delta method's second-order term, −¼·(tr A² + (tr A)² − d − d²)/K with
        // A = S̄⁻¹Σ_g (eigenvalues 1/0.52 and 0.04/0.52) and K = 40: −0.0107 nats.
        let truth = 0.52f64.ln() - 0.5 * 0.04f64.ln();
        let (a1, a2): (f64, f64) = (1.0 / 0.52, 0.04 / 0.52);
        let second_order = -0.25 * (a1 * a1 + a2 * a2 + (a1 + a2).powi(2) - 6.0) / 40.0;
        let (mean, se) = gap_over_draws((10, 5), std::f64::consts::PI, (0.2, 0.0), 4000);
        assert!(
            (mean - truth - second_order).abs() < 3.0 * se,
            "gap {mean} ± {se}, truth {truth}, second-order term {second_order}"
        );
        let (mean, se) = gap_over_draws((10, 5), 0.0, (0.2, 0.0), 4000);
        assert!(mean.abs() < 3.0 * se, "equal clouds: gap {mean} ± {se}");
    }

    #[test]
    fn the_gap_of_arcs_from_five_rollouts_a_context_holds_the_large_sample_one() {
        // Arcs like the reaching task's middle-joint clouds, turned through half a circle.
        // With five rollouts per context the Wishart correction alone, exact for Gaussian
        // clouds, overstates this gap by 0.44 nats (measured in a NumPy check of the old
        // estimator, 0.437 in this test); the jackknife of each context's term leaves 0.10.
        let shape = (0.3, 0.8);
        let (truth, truth_se) = gap_over_draws((10, 2000), std::f64::consts::PI, shape, 20);
        let (mean, se) = gap_over_draws((10, 5), std::f64::consts::PI, shape, 4000);
        assert!(truth_se < 0.01, "{truth} ± {truth_se}");
        assert!(
            (mean - truth).abs() < 0.15,
            "five per context: {mean} ± {se}, large-sample {truth} ± {truth_se}"
        );
    }

    #[test]
    fn the_gap_leaves_out_failed_rollouts_and_small_contexts() {
        let contexts: Vec<Vec<f64>> = (0..15).map(|i| vec![(i / 5) as f64]).collect();
        let outcomes: Vec<Vec<f64>> = (0..15)
            .map(|i| {
                vec![
                    (i as f64 * 0.618).fract(),
                    (i as f64 * 0.7548).fract() * (1 + i / 5) as f64,
                ]
            })
            .collect();
        // Context 2 keeps three successful rollouts, fewer than d + 2 = 4: it leaves.
        let mut failed = vec![false; 15];
        failed[10] = true;
        failed[11] = true;
        let gap = per_context_entropy_gap(&outcomes, &contexts, &failed).unwrap();
        let two = per_context_entropy_gap(&outcomes[..10], &contexts[..10], &[]).unwrap();
        assert!((gap - two).abs() < 1e-12, "{gap} {two}");
        // One context left: no gap. Distinct contexts: none either.
        assert!(per_context_entropy_gap(&outcomes[..5], &contexts[..5], &[]).is_none());
        let apart: Vec<Vec<f64>> = (0..15).map(|i| vec![i as f64]).collect();
        assert!(per_context_entropy_gap(&outcomes, &apart, &[]).is_none());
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
