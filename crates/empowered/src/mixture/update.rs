//! One mixture Empowered Skills update: the Empowered Skills dual over the joint samples
//! (component, θ), then the weighted fit of every component and of the weights, then
//! the add/delete rules (`docs/mixture.md`).

use serde::{Deserialize, Serialize};

use super::adapt::{Addition, Deletion};
use super::distribution::GaussianMixture;
use super::MixtureConfig;
use crate::algorithm::{Batch, UpdateReport};
use crate::error::Error;
use crate::gaussian::Gaussian;
use crate::outcome::OutcomeSpace;

/// What a mixture update did, beside the dual's [`UpdateReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MixtureReport {
    /// The dual over the joint samples: η, μ, the enforced sample KL
    /// ([`UpdateReport::kl`] ≤ ε), the solver status, the normalised sample weights.
    /// `entropy_before`/`entropy_after` are the joint entropies
    /// ([`GaussianMixture::joint_entropy`]), `gaussian_kl` is [`Self::joint_kl`].
    pub update: UpdateReport,
    /// The sample KL split by the chain rule: KL(P ‖ n/N) of the components' sample
    /// masses, the part that moves the weights.
    pub sample_weight_kl: f64,
    /// Per component, the KL of its reweighted samples from uniform;
    /// `sample_weight_kl + Σ_k P_k · sample_component_kl[k]` equals `update.kl` (checked
    /// to 1e-9 after every update).
    pub sample_component_kl: Vec<f64>,
    /// The samples each component drew.
    pub component_samples: Vec<usize>,
    /// KL(w' ‖ w) of the fitted weights (before any add or delete).
    pub weight_kl: f64,
    /// KL(N'_k ‖ N_k) of every fitted component (before any add or delete).
    pub component_kl: Vec<f64>,
    /// The joint KL KL(w' ‖ w) + Σ_k w'_k KL(N'_k ‖ N_k), an upper bound on the
    /// mixture's KL(π' ‖ π) (before any add or delete).
    pub joint_kl: f64,
    /// The step t ∈ [0, 1] of the bounded fit (1: the ML fit itself).
    pub fit_step: f64,
    /// The ML fit's joint KL before the bound moved it back.
    pub ml_joint_kl: f64,
    /// Components deleted after the fit (indices into the fitted mixture).
    pub deleted: Vec<Deletion>,
    /// A component added after the deletions.
    pub added: Option<Addition>,
    /// The components before the update.
    pub components_before: usize,
    /// The components after it.
    pub components_after: usize,
    /// The weights after it.
    pub weights_after: Vec<f64>,
}

/// The result of [`mixture_update`].
#[derive(Debug, Clone)]
pub struct MixtureUpdate {
    /// The new mixture.
    pub mixture: GaussianMixture,
    /// What the update did.
    pub report: MixtureReport,
}

/// Relative tolerance of the chain-rule check of the sample KL.
const SPLIT_TOLERANCE: f64 = 1e-9;

/// One mixture Empowered Skills update of `mix` from a batch whose sample i was drawn
/// from component `labels[i]` (the offline entry point).
///
/// `reference` is the covariance floor's reference Σ₀ (the initial distribution);
/// `last_add` the iteration of the last add, for the add interval. With a diversity
/// target (`config.empowered.target_outcome_entropy` or `target_outcome_std`) the dual's
/// β is found as the multiplier of H_w(O) ≥ h* on the joint samples, the search starting
/// from `config.empowered.beta`, and [`UpdateReport::target`] reports it.
///
/// ```
/// use empowered::mixture::{mixture_update, GaussianMixture, MixtureConfig};
/// use empowered::outcome::{BoxRegion, OutcomeSpace};
/// use empowered::{Batch, Gaussian};
/// let g = Gaussian::isotropic(vec![0.0, 0.0], 0.25).unwrap();
/// let mix = GaussianMixture::single(g.clone());
/// let (thetas, labels) = mix.sample_stratified(50, 1, 0);
/// let rewards: Vec<f64> = thetas.iter().map(|t| -(t[0] * t[0] + t[1] * t[1])).collect();
/// let space = OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap());
/// let up = mixture_update(&mix, &g, &Batch::with_outcomes(&thetas, &rewards, &thetas),
///     &labels, &MixtureConfig::default(), &space, 0, None).unwrap();
/// assert!(up.report.update.kl <= 0.5 * (1.0 + 1e-9));
/// ```
#[allow(clippy::too_many_arguments)]
pub fn mixture_update(
    mix: &GaussianMixture,
    reference: &Gaussian,
    batch: &Batch<'_>,
    labels: &[usize],
    config: &MixtureConfig,
    space: &OutcomeSpace,
    iteration: usize,
    last_add: Option<usize>,
) -> Result<MixtureUpdate, Error> {
    let beta_start = config.empowered.beta;
    let step = (iteration, last_add, beta_start);
    mixture_update_from(mix, reference, batch, labels, config, space, step)
}

/// [`mixture_update`] with the target's search for β started from `beta_start` (reward
/// units): `step` is (iteration, last add, β start).
/// [`MixtureEmpoweredSkills`](super::MixtureEmpoweredSkills) passes the last update's β,
/// as [`EmpoweredSkills`](crate::EmpoweredSkills) does.
pub(crate) fn mixture_update_from(
    mix: &GaussianMixture,
    reference: &Gaussian,
    batch: &Batch<'_>,
    labels: &[usize],
    config: &MixtureConfig,
    space: &OutcomeSpace,
    (iteration, last_add, beta_start): (usize, Option<usize>, f64),
) -> Result<MixtureUpdate, Error> {
    config.validate()?;
    let n = batch.thetas.len();
    crate::error::check_len("labels", n, labels.len())?;
    let k_old = mix.len();
    if let Some(i) = labels.iter().position(|&k| k >= k_old) {
        return Err(Error::InvalidInput(format!(
            "label {i} is {}, but the mixture has {k_old} components",
            labels[i]
        )));
    }
    // The dual over the joint samples is the Empowered Skills dual: (component, θ) does
    // not enter it, only the rewards and outcomes do. Its single-Gaussian fit is not used.
    // A diversity target's search for β runs on this dual as on the plain one: every
    // candidate β is a fixed-β solve of it, so the chosen weights keep the sample KL ≤ ε.
    let es = crate::empowered::update(
        &mix.components()[0],
        reference,
        batch,
        &config.empowered,
        space,
        iteration,
        beta_start,
    )?;
    let mut update = es.report;
    let p = update.weights.clone();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); k_old];
    for (i, &k) in labels.iter().enumerate() {
        members[k].push(i);
    }
    let counts: Vec<usize> = members.iter().map(Vec::len).collect();
    let mass: Vec<f64> = members
        .iter()
        .map(|m| m.iter().map(|&i| p[i]).sum())
        .collect();
    // The chain rule of the sample KL: KL(p ‖ u) = KL(P ‖ n/N) + Σ_k P_k KL(p|k ‖ u_k).
    let q: Vec<f64> = counts.iter().map(|&c| c as f64 / n as f64).collect();
    let sample_weight_kl: f64 = (0..k_old)
        .filter(|&k| mass[k] > 0.0)
        .map(|k| mass[k] * (mass[k] / q[k]).ln())
        .sum();
    let sample_component_kl: Vec<f64> = (0..k_old)
        .map(|k| {
            if mass[k] <= 0.0 {
                return 0.0;
            }
            members[k]
                .iter()
                .filter(|&&i| p[i] > 0.0)
                .map(|&i| {
                    let c = p[i] / mass[k];
                    c * (c * counts[k] as f64).ln()
                })
                .sum()
        })
        .collect();
    let split = sample_weight_kl
        + (0..k_old)
            .map(|k| mass[k] * sample_component_kl[k])
            .sum::<f64>();
    if (split - update.kl).abs() > SPLIT_TOLERANCE * update.kl.max(1.0) {
        return Err(Error::Numerical(format!(
            "the chain-rule split of the sample KL ({split}) differs from the dual's KL ({})",
            update.kl
        )));
    }
    // The fit: each component from its own reweighted samples, the weights from the
    // components' sample masses relative to their sampling shares.
    let (mut floored, mut directions) = (false, 0);
    let mut fitted = Vec::with_capacity(k_old);
    let mut raw_weights = Vec::with_capacity(k_old);
    for k in 0..k_old {
        let old = &mix.components()[k];
        if counts[k] == 0 {
            // No samples, no information: the component and its weight stay.
            fitted.push(old.clone());
            raw_weights.push(mix.weights()[k]);
            continue;
        }
        raw_weights.push(mix.weights()[k] * mass[k] / q[k]);
        if mass[k] <= 0.0 {
            fitted.push(old.clone());
            continue;
        }
        let thetas: Vec<Vec<f64>> = members[k]
            .iter()
            .map(|&i| batch.thetas[i].clone())
            .collect();
        let w: Vec<f64> = members[k].iter().map(|&i| p[i]).collect();
        let (g, fit) = Gaussian::weighted_fit_with_reference(
            &thetas,
            &w,
            &config.empowered.covariance_floor,
            old,
            reference,
        )?;
        floored |= fit.floor_applied;
        directions += fit.floored_directions;
        fitted.push(g);
    }
    let total: f64 = raw_weights.iter().sum();
    if !(total.is_finite() && total > 0.0) {
        return Err(Error::Numerical(
            "the fitted mixture weights do not have a positive sum".into(),
        ));
    }
    let ml_w: Vec<f64> = raw_weights.iter().map(|w| w / total).collect();
    let ml_kl = joint_kl_of(mix, &ml_w, &fitted);
    // The ML fit can move a component that drew few samples far (its KL is not the
    // sample KL); the bound moves all parameters back along one step t ∈ [0, 1].
    let (fit_step, new_w, fitted) = if config.bound_fit && ml_kl.2 > config.empowered.epsilon {
        bounded_fit(mix, &ml_w, &fitted, config.empowered.epsilon)?
    } else {
        (1.0, ml_w, fitted)
    };
    let (weight_kl, component_kl, joint_kl) = joint_kl_of(mix, &new_w, &fitted);
    if config.bound_fit && joint_kl > config.empowered.epsilon * (1.0 + SPLIT_TOLERANCE) {
        return Err(Error::Numerical(format!(
            "the fitted joint KL {joint_kl} exceeds ε = {}",
            config.empowered.epsilon
        )));
    }
    if fit_step < 1.0 {
        update.notes.push(format!(
            "the ML fit's joint KL {:.3} exceeded ε: every parameter moved {fit_step:.3} of the way",
            ml_kl.2
        ));
    }
    update.covariance_floor_applied = floored;
    update.covariance_floor_directions = directions;
    update.entropy_before = mix.joint_entropy();
    update.gaussian_kl = joint_kl;
    update.algorithm = "mixture-empowered".into();
    update.effective_sample_size = Some(1.0 / p.iter().map(|v| v * v).sum::<f64>());
    // Components with weight exactly 0 cannot be sampled again: they always go.
    let (mut mixture, deleted) =
        super::adapt::delete(new_w, fitted, &config.adaptation, &mut update.notes)?;
    let added = if config.adaptation.enabled
        && mixture.len() < config.adaptation.max_components
        && last_add.is_none_or(|t| iteration >= t + config.adaptation.add_interval)
    {
        let (m, a) = super::adapt::add(mix, &mixture, batch.thetas, &p, &config.adaptation)?;
        mixture = m;
        a
    } else {
        None
    };
    if let Some(a) = &added {
        update.notes.push(format!(
            "a component was added at sample {} (score {:.2} nats) with weight {:.3}; KL of the add ≤ {:.3}",
            a.sample, a.score, a.weight, a.kl_bound
        ));
    }
    update.entropy_after = mixture.joint_entropy();
    let report = MixtureReport {
        update,
        sample_weight_kl,
        sample_component_kl,
        component_samples: counts,
        weight_kl,
        component_kl,
        joint_kl,
        fit_step,
        ml_joint_kl: ml_kl.2,
        deleted,
        added,
        components_before: k_old,
        components_after: mixture.len(),
        weights_after: mixture.weights().to_vec(),
    };
    Ok(MixtureUpdate { mixture, report })
}

/// KL(w' ‖ w), every KL(N'_k ‖ N_k), and their joint KL(w' ‖ w) + Σ_k w'_k KL_k.
fn joint_kl_of(mix: &GaussianMixture, w: &[f64], comps: &[Gaussian]) -> (f64, Vec<f64>, f64) {
    let component_kl: Vec<f64> = comps
        .iter()
        .zip(mix.components())
        .map(|(a, b)| a.kl(b))
        .collect();
    let weight_kl = w
        .iter()
        .zip(mix.weights())
        .filter(|(a, _)| **a > 0.0)
        .map(|(a, b)| a * (a / b).ln())
        .sum::<f64>()
        .max(0.0);
    let joint = weight_kl + w.iter().zip(&component_kl).map(|(a, k)| a * k).sum::<f64>();
    (weight_kl, component_kl, joint)
}

/// The parameters a fraction t of the way from the old mixture to the fitted one:
/// w_t = (1 − t)w + t w', m_t = m + t(m' − m), Σ_t = (1 − t)Σ + tΣ' (positive definite
/// as a convex combination).
fn interpolate(
    mix: &GaussianMixture,
    w: &[f64],
    comps: &[Gaussian],
    t: f64,
) -> Result<(Vec<f64>, Vec<Gaussian>), Error> {
    let wt = mix
        .weights()
        .iter()
        .zip(w)
        .map(|(a, b)| (1.0 - t) * a + t * b)
        .collect();
    let ct = mix
        .components()
        .iter()
        .zip(comps)
        .map(|(a, b)| {
            let mean = a.mean() + (b.mean() - a.mean()) * t;
            let cov = a.cov() * (1.0 - t) + b.cov() * t;
            Gaussian::new(mean.clone(), (&cov + cov.transpose()) * 0.5).or_else(|_| {
                // A component floored at κ·Σ₀ in some directions and grown in others can
                // have a condition number near 1/ε_mach, where the Cholesky factorisation
                // of the interpolated covariance fails in floating point (the mixture on
                // the arm, seed 2017, at update 851). The interpolated factors are
                // positive definite by construction; that path is taken only then.
                let l = a.cholesky_factor() * (1.0 - t) + b.cholesky_factor() * t;
                Gaussian::from_cholesky(mean, l)
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((wt, ct))
}

/// The largest step t (bisection, 60 halvings, the feasible end kept) whose joint KL
/// stays ≤ ε; t = 0 is the old mixture, of joint KL 0.
fn bounded_fit(
    mix: &GaussianMixture,
    w: &[f64],
    comps: &[Gaussian],
    epsilon: f64,
) -> Result<(f64, Vec<f64>, Vec<Gaussian>), Error> {
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let (wt, ct) = interpolate(mix, w, comps, mid)?;
        if joint_kl_of(mix, &wt, &ct).2 <= epsilon {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let (wt, ct) = interpolate(mix, w, comps, lo)?;
    Ok((lo, wt, ct))
}

/// Labels for θ not drawn by `ask`: each θ's most responsible component.
pub(crate) fn label_by_responsibility(
    mix: &GaussianMixture,
    thetas: &[Vec<f64>],
) -> Result<Vec<usize>, Error> {
    thetas.iter().map(|t| mix.most_responsible(t)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    fn factor(a: f64, b: f64) -> Gaussian {
        let l = DMatrix::from_row_slice(2, 2, &[a, 0.0, a, b]);
        Gaussian::from_cholesky(DVector::zeros(2), l).unwrap()
    }

    #[test]
    fn a_numerically_singular_interpolation_takes_the_factor_path() {
        // Σ = L·Lᵀ with L = [[a, 0], [a, b]], b/a ≈ 1e-9: Σ rounds to a singular matrix, so
        // the interpolated covariance has no Cholesky factor in floating point.
        let (old, new) = (factor(1.0, 1e-9), factor(1.2, 1e-9));
        let cov = old.cov() * 0.5 + new.cov() * 0.5;
        assert!(Gaussian::new(DVector::zeros(2), cov).is_err());
        let mix = GaussianMixture::single(old.clone());
        let (w, comps) = interpolate(&mix, &[1.0], std::slice::from_ref(&new), 0.5).unwrap();
        assert_eq!(w, vec![1.0]);
        let l = comps[0].cholesky_factor();
        let expected = (old.cholesky_factor() + new.cholesky_factor()) * 0.5;
        assert!((l - &expected).amax() < 1e-15, "{l}");
        assert!(comps[0].log_det().is_finite());
    }

    #[test]
    fn a_well_conditioned_interpolation_interpolates_the_covariances() {
        let old = Gaussian::from_rows(vec![0.0, 1.0], &[vec![2.0, 0.5], vec![0.5, 1.0]]).unwrap();
        let new = Gaussian::from_rows(vec![1.0, 0.0], &[vec![1.0, -0.2], vec![-0.2, 3.0]]).unwrap();
        let mix = GaussianMixture::single(old.clone());
        let (_, comps) = interpolate(&mix, &[1.0], std::slice::from_ref(&new), 0.25).unwrap();
        let cov = old.cov() * 0.75 + new.cov() * 0.25;
        assert_eq!(comps[0].cov(), &((&cov + cov.transpose()) * 0.5));
    }
}
