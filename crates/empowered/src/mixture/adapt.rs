//! The rules that delete and add components (`docs/mixture.md`, "Components that come
//! and go"), each a step with its own KL bound.

use super::distribution::{argmax, normalised, GaussianMixture};
use serde::{Deserialize, Serialize};

use super::Adaptation;
use crate::error::Error;
use crate::gaussian::Gaussian;

/// A deleted component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Deletion {
    /// Its index in the fitted mixture.
    pub component: usize,
    /// Its weight.
    pub weight: f64,
    /// −ln(1 − w) ≥ KL of the deletion.
    pub kl_bound: f64,
}

/// An added component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Addition {
    /// The batch sample it is centred on.
    pub sample: usize,
    /// ln(N p_i) + ln q(θ_i) − ln π'(θ_i) at that sample, in nats.
    pub score: f64,
    /// The component whose covariance it took.
    pub parent: usize,
    /// Its weight δ.
    pub weight: f64,
    /// δ·min_k [KL(g ‖ N_k) − ln w_k] ≥ KL of the add step (≤ `add_kl`).
    pub kl_bound: f64,
}

/// The fitted mixture with every component below the deletion threshold removed (weight
/// exactly 0 when adaptation is off) and the rest renormalised. The largest component
/// always stays. Deleting components of total weight W moves the mixture by
/// KL ≤ −ln(1 − W).
pub(crate) fn delete(
    weights: Vec<f64>,
    components: Vec<Gaussian>,
    rule: &Adaptation,
    notes: &mut Vec<String>,
) -> Result<(GaussianMixture, Vec<Deletion>), Error> {
    let keep_always = argmax(&weights);
    let doomed: Vec<bool> = (0..weights.len())
        .map(|k| {
            k != keep_always
                && (weights[k] <= 0.0 || (rule.enabled && weights[k] < rule.delete_below))
        })
        .collect();
    let deleted: Vec<Deletion> = (0..weights.len())
        .filter(|&k| doomed[k])
        .map(|k| Deletion {
            component: k,
            weight: weights[k],
            kl_bound: -(-weights[k]).ln_1p(),
        })
        .collect();
    if !deleted.is_empty() {
        let w: f64 = deleted.iter().map(|d| d.weight).sum();
        notes.push(format!(
            "{} component(s) deleted (weights {}); KL of the deletion ≤ −ln(1 − {w:.3e}) = {:.3e}",
            deleted.len(),
            deleted
                .iter()
                .map(|d| format!("{:.3e}", d.weight))
                .collect::<Vec<_>>()
                .join(", "),
            -(-w).ln_1p()
        ));
    }
    let (w, c): (Vec<f64>, Vec<Gaussian>) = weights
        .into_iter()
        .zip(components)
        .enumerate()
        .filter(|(k, _)| !doomed[*k])
        .map(|(_, x)| x)
        .unzip();
    Ok((GaussianMixture::new(normalised(w), c)?, deleted))
}

/// The add rule: among the samples the update up-weights (N·p_i ≥ 1), the one that the
/// fitted mixture `fitted` explains worst relative to what the weights ask for,
/// score_i = ln(N p_i) + ln π_old(θ_i) − ln π'(θ_i); if its score exceeds the threshold,
/// a component N(θ_i, Σ_j) is added, Σ_j from its most responsible component, with the
/// largest weight δ ≤ `add_weight` whose KL bound δ·min_k [KL(g ‖ N_k) − ln w_k] stays
/// within `add_kl`. No component is added when δ would fall below `delete_below`.
pub(crate) fn add(
    old: &GaussianMixture,
    fitted: &GaussianMixture,
    thetas: &[Vec<f64>],
    p: &[f64],
    rule: &Adaptation,
) -> Result<(GaussianMixture, Option<Addition>), Error> {
    let n = p.len() as f64;
    let mut best: Option<(usize, f64)> = None;
    for (i, (t, &pi)) in thetas.iter().zip(p).enumerate() {
        if n * pi < 1.0 {
            continue;
        }
        let score = (n * pi).ln() + old.log_pdf(t)? - fitted.log_pdf(t)?;
        if score.is_finite() && best.is_none_or(|(_, s)| score > s) {
            best = Some((i, score));
        }
    }
    let Some((i, score)) = best else {
        return Ok((fitted.clone(), None));
    };
    if score <= rule.add_threshold {
        return Ok((fitted.clone(), None));
    }
    let parent = fitted.most_responsible(&thetas[i])?;
    let g =
        fitted.components()[parent].with_mean(nalgebra::DVector::from_column_slice(&thetas[i]))?;
    let per_weight = fitted.add_kl_bound(&g);
    let delta = if per_weight > 0.0 {
        rule.add_weight.min(rule.add_kl / per_weight)
    } else {
        rule.add_weight
    };
    if !(delta.is_finite() && delta >= rule.delete_below && delta > 0.0) {
        return Ok((fitted.clone(), None));
    }
    let mixture = fitted.with_component(g, delta)?;
    Ok((
        mixture,
        Some(Addition {
            sample: i,
            score,
            parent,
            weight: delta,
            kl_bound: delta * per_weight.max(0.0),
        }),
    ))
}
