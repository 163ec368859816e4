//! The hyper-parameters of mixture Empowered Skills and of its add/delete rules.

use serde::{Deserialize, Serialize};

use crate::empowered::EmpoweredConfig;
use crate::error::Error;

/// Hyper-parameters of [`MixtureEmpoweredSkills`](super::MixtureEmpoweredSkills).
///
/// The Empowered Skills part (ε, β, N, the seed, features, quadrature, the solver, and a
/// diversity target `target_outcome_entropy` / `target_outcome_std` on the joint samples'
/// outcomes) is an [`EmpoweredConfig`]: the dual over the joint samples is the Empowered
/// Skills dual, and a target's β is found on it as for the plain algorithm.
///
/// ```
/// use empowered::mixture::MixtureConfig;
/// let c: MixtureConfig = serde_json::from_str(
///     r#"{"components": 2, "empowered": {"beta": 0.5}, "adaptation": {"max_components": 4}}"#,
/// ).unwrap();
/// assert_eq!((c.components, c.empowered.beta, c.adaptation.max_components), (2, 0.5, 4));
/// c.validate().unwrap();
/// let t: MixtureConfig = serde_json::from_str(
///     r#"{"components": 4, "empowered": {"target_outcome_std": [0.5, 0.5]}}"#,
/// ).unwrap();
/// assert_eq!(t.empowered.target_outcome_std, Some(vec![0.5, 0.5]));
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MixtureConfig {
    /// The Empowered Skills configuration of the dual over the joint samples.
    pub empowered: EmpoweredConfig,
    /// The number of components K₀ the search starts with (default 1).
    pub components: usize,
    /// The rules that add and delete components.
    pub adaptation: Adaptation,
    /// Whether the fitted joint KL(w' ‖ w) + Σ_k w'_k KL(N'_k ‖ N_k) is held ≤ ε by
    /// moving every fitted parameter back toward the old one (default true); off, the
    /// fit is the plain weighted ML fit (K = 1: exactly Empowered Skills' fit).
    pub bound_fit: bool,
}

impl Default for MixtureConfig {
    fn default() -> Self {
        MixtureConfig {
            empowered: EmpoweredConfig::default(),
            components: 1,
            adaptation: Adaptation::default(),
            bound_fit: true,
        }
    }
}

/// When components are added and deleted (`docs/mixture.md`, "Components that come
/// and go"). The defaults were fixed before the four-goal arm was run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Adaptation {
    /// Whether components are added and deleted at all (default true). Off, a
    /// component is only removed when the update gives it weight exactly 0.
    pub enabled: bool,
    /// The most components the mixture may have (default 6).
    pub max_components: usize,
    /// A component whose fitted weight falls below this is deleted (default 0.02). Its
    /// deletion moves the mixture by KL ≤ −ln(1 − w) < 0.0203 nats.
    pub delete_below: f64,
    /// A component is added where the new mixture explains an up-weighted sample worse
    /// than the weights ask for by more than this many nats (default 2, a factor 7.4;
    /// see [`Adaptation`]'s rule in `docs/mixture.md`).
    pub add_threshold: f64,
    /// The KL bound of an add step: the added weight δ satisfies
    /// δ·min_k [KL(g ‖ N_k) − ln w_k] ≤ `add_kl` (default 0.5, the default ε).
    pub add_kl: f64,
    /// The largest weight an added component gets (default 0.2).
    pub add_weight: f64,
    /// At least this many updates between two adds (default 5), so that a new
    /// component is fitted a few times before the rule looks again.
    pub add_interval: usize,
}

impl Default for Adaptation {
    fn default() -> Self {
        Adaptation {
            enabled: true,
            max_components: 6,
            delete_below: 0.02,
            add_threshold: 2.0,
            add_kl: 0.5,
            add_weight: 0.2,
            add_interval: 5,
        }
    }
}

impl Adaptation {
    /// No adding or deleting: K stays fixed (but for weights that reach exactly 0).
    pub fn off() -> Self {
        Adaptation {
            enabled: false,
            ..Adaptation::default()
        }
    }
}

impl MixtureConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), Error> {
        self.empowered.validate()?;
        let a = &self.adaptation;
        if self.components == 0 {
            return Err(Error::param("components", 0.0, "at least one component"));
        }
        if a.max_components < self.components {
            return Err(Error::param(
                "adaptation.max_components",
                a.max_components as f64,
                "must be at least `components`",
            ));
        }
        if a.max_components > self.empowered.population_size {
            return Err(Error::param(
                "adaptation.max_components",
                a.max_components as f64,
                "must not exceed population_size (every component needs samples)",
            ));
        }
        if !(a.delete_below.is_finite() && (0.0..0.5).contains(&a.delete_below)) {
            return Err(Error::param(
                "adaptation.delete_below",
                a.delete_below,
                "must lie in [0, 0.5)",
            ));
        }
        if !a.add_threshold.is_finite() {
            return Err(Error::param(
                "adaptation.add_threshold",
                a.add_threshold,
                "must be finite (nats)",
            ));
        }
        if !(a.add_kl.is_finite() && a.add_kl > 0.0) {
            return Err(Error::param("adaptation.add_kl", a.add_kl, "must be > 0"));
        }
        if !(a.add_weight > a.delete_below && a.add_weight < 1.0) {
            return Err(Error::param(
                "adaptation.add_weight",
                a.add_weight,
                "must lie in (delete_below, 1)",
            ));
        }
        Ok(())
    }
}
