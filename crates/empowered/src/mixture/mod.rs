//! Mixture Empowered Skills: a K-component Gaussian mixture as the search distribution,
//! with the Empowered Skills objective E\[R\] + β·H(O) of the whole mixture's outcome
//! density and components that come and go.
//!
//! The update (derived in `docs/mixture.md`) bounds the mixture's KL by the KL of the
//! joint over (component, θ), KL(π' ‖ π) ≤ KL(w' ‖ w) + Σ_k w'_k KL(N'_k ‖ N_k), and
//! solves the Empowered Skills dual over the joint samples: ask draws every component's
//! share of the batch (stratified), the dual reweights all samples together (its
//! outcome term is the entropy of the mixture's outcome density), and every component
//! and the weights are fitted from the reweighted samples. The sample KL ≤ ε is
//! enforced by the dual (and its chain-rule split into weights and components is
//! checked after every update); the fitted joint KL, an upper bound on the mixture's
//! KL, is held ≤ ε by a bounded fit and reported with its parts ([`MixtureReport`]). Components below a weight are deleted and a
//! component is added where the mixture explains up-weighted samples badly
//! ([`Adaptation`]), each step with its own KL bound.
//!
//! A diversity target (`target_outcome_entropy` or `target_outcome_std` of the embedded
//! [`EmpoweredConfig`](crate::EmpoweredConfig)) works as for the plain algorithm: each
//! update finds β as the multiplier of H_w(O) ≥ h*, H_w the entropy of the Gaussian fitted
//! to the reweighted joint samples' outcomes (the mixture's outcome set as one cloud), by
//! the same search over fixed-β solves of the joint-sample dual, warm-started from the
//! last update's β; [`UpdateReport::target`](crate::UpdateReport::target) reports the β
//! and the entropy aimed at (`docs/diversity-target.md`, "The mixture").
//!
//! ```
//! use empowered::mixture::{MixtureConfig, MixtureEmpoweredSkills};
//! use empowered::outcome::{BoxRegion, OutcomeSpace};
//! use empowered::{Batch, EmpoweredConfig, Gaussian};
//! let space = OutcomeSpace::Continuous(BoxRegion::new(vec![-2.0; 2], vec![2.0; 2]).unwrap());
//! let config = MixtureConfig {
//!     components: 2,
//!     empowered: EmpoweredConfig { beta: 0.1, population_size: 40, ..Default::default() },
//!     ..Default::default()
//! };
//! let mut es = MixtureEmpoweredSkills::new(Gaussian::isotropic(vec![0.0; 2], 0.5).unwrap(), space, config).unwrap();
//! for _ in 0..5 {
//!     let thetas = es.ask();
//!     // Two equally good solutions, θ₀ = ±1.
//!     let rewards: Vec<f64> = thetas.iter().map(|t| -(t[0].abs() - 1.0).powi(2) - t[1] * t[1]).collect();
//!     let report = es.tell(&Batch::with_outcomes(&thetas, &rewards, &thetas)).unwrap();
//!     assert!(report.update.kl <= 0.5 * (1.0 + 1e-9));
//! }
//! assert!((es.distribution().weights().iter().sum::<f64>() - 1.0).abs() < 1e-12);
//! ```

use serde::{Deserialize, Serialize};

use crate::algorithm::Batch;
use crate::error::Error;
use crate::gaussian::Gaussian;
use crate::outcome::OutcomeSpace;
use crate::rng::{domain, stream};

mod adapt;
mod config;
mod distribution;
mod update;

pub use adapt::{Addition, Deletion};
pub use config::{Adaptation, MixtureConfig};
pub use distribution::{GaussianMixture, MixtureRepr};
pub use update::{mixture_update, MixtureReport, MixtureUpdate};

/// Domain tag of the initial component means' stream (apart from ask and tell).
const INIT: u64 = 11;

/// Mixture Empowered Skills behind ask/tell.
///
/// `ask` returns the batch and remembers which component drew each sample; `tell` with
/// that batch uses those labels, and labels θ it did not ask for by their most
/// responsible component.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MixtureEmpoweredSkills {
    config: MixtureConfig,
    space: OutcomeSpace,
    mixture: GaussianMixture,
    /// Σ₀ of the covariance floor: the initial distribution.
    reference: Gaussian,
    iteration: usize,
    last_add: Option<usize>,
    #[serde(default)]
    asked: Option<(Vec<Vec<f64>>, Vec<usize>)>,
    /// The last update's β under a diversity target, the next search's warm start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    last_beta: Option<f64>,
}

impl MixtureEmpoweredSkills {
    /// Starts from `initial`: one component, or with `config.components` = K₀ > 1, K₀
    /// components of `initial`'s covariance with means drawn from `initial` (stream
    /// `(seed, 11, k)`) and equal weights.
    pub fn new(
        initial: Gaussian,
        space: OutcomeSpace,
        config: MixtureConfig,
    ) -> Result<Self, Error> {
        config.validate()?;
        // The Empowered Skills checks of the outcome space and the budget.
        crate::EmpoweredSkills::new(initial.clone(), space.clone(), config.empowered.clone())?;
        let k0 = config.components;
        let mixture = if k0 == 1 {
            GaussianMixture::single(initial.clone())
        } else {
            let components = (0..k0)
                .map(|k| {
                    let m = initial.sample(&mut stream(config.empowered.seed, &[INIT, k as u64]));
                    initial.with_mean(nalgebra::DVector::from_vec(m))
                })
                .collect::<Result<Vec<_>, _>>()?;
            GaussianMixture::new(vec![1.0 / k0 as f64; k0], components)?
        };
        Ok(MixtureEmpoweredSkills {
            config,
            space,
            mixture,
            reference: initial,
            iteration: 0,
            last_add: None,
            asked: None,
            last_beta: None,
        })
    }

    /// Starts from a given mixture; `reference` is the covariance floor's Σ₀.
    pub fn from_mixture(
        mixture: GaussianMixture,
        reference: Gaussian,
        space: OutcomeSpace,
        config: MixtureConfig,
    ) -> Result<Self, Error> {
        config.validate()?;
        crate::error::check_len("reference dimension", mixture.dim(), reference.dim())?;
        crate::EmpoweredSkills::new(reference.clone(), space.clone(), config.empowered.clone())?;
        Ok(MixtureEmpoweredSkills {
            config,
            space,
            mixture,
            reference,
            iteration: 0,
            last_add: None,
            asked: None,
            last_beta: None,
        })
    }

    /// The hyper-parameters.
    pub fn config(&self) -> &MixtureConfig {
        &self.config
    }

    /// The outcome space.
    pub fn outcome_space(&self) -> &OutcomeSpace {
        &self.space
    }

    /// The current search distribution.
    pub fn distribution(&self) -> &GaussianMixture {
        &self.mixture
    }

    /// The parameter dimension.
    pub fn dim(&self) -> usize {
        self.mixture.dim()
    }

    /// Samples per iteration.
    pub fn population_size(&self) -> usize {
        self.config.empowered.population_size
    }

    /// The number of completed updates.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// The components that drew the last batch of `ask`, in its order.
    pub fn last_labels(&self) -> Option<&[usize]> {
        self.asked.as_ref().map(|(_, l)| l.as_slice())
    }

    /// Proposes the next batch: every component its share of it
    /// ([`GaussianMixture::sample_stratified`]).
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        let (thetas, labels) = self.mixture.sample_stratified(
            self.config.empowered.population_size,
            self.config.empowered.seed,
            self.iteration,
        );
        self.asked = Some((thetas.clone(), labels));
        thetas
    }

    /// Updates the mixture from an evaluated batch.
    pub fn tell(&mut self, batch: &Batch<'_>) -> Result<MixtureReport, Error> {
        let labels = match &self.asked {
            Some((t, l)) if t.as_slice() == batch.thetas => l.clone(),
            _ => {
                batch.validate(self.dim(), 2, None)?;
                update::label_by_responsibility(&self.mixture, batch.thetas)?
            }
        };
        let up = update::mixture_update_from(
            &self.mixture,
            &self.reference,
            batch,
            &labels,
            &self.config,
            &self.space,
            (
                self.iteration,
                self.last_add,
                self.last_beta.unwrap_or(self.config.empowered.beta),
            ),
        )?;
        if up.report.added.is_some() {
            self.last_add = Some(self.iteration);
        }
        // β = 0 (an inactive target) says nothing about the scale the next search needs.
        if let Some(t) = up.report.update.target.as_ref().filter(|t| t.beta > 0.0) {
            self.last_beta = Some(t.beta);
        }
        self.mixture = up.mixture;
        self.iteration += 1;
        self.asked = None;
        Ok(up.report)
    }
}

// Keeps the tag apart from the shared ones.
const _: () = assert!(INIT != domain::ASK && INIT != domain::TELL && INIT != domain::ROLLOUT);
