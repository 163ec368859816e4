//! The typed algorithm specification of a setting: one variant per algorithm, each with
//! its own options, mapped to the algorithm crate's configuration in one place
//! ([`AlgorithmSpec::config`]) and built in one place ([`AlgorithmSpec::build`]).
//!
//! The options are what a TOML file or a reproduction says; everything else comes from
//! the experiment ([`Defaults`]: the KL bound, the batch size, the budget) or the
//! algorithm crate's defaults. Values are checked by the algorithm crate's own
//! `validate`, once, on the resolved configuration.

use empowered::contextual::{
    ContextualEmpoweredConfig, ContextualEmpoweredSkills, ContextualReps, ContextualRepsConfig,
    ContextualSearchAlgorithm, JointFeatureConfig, LinearGaussianPolicy,
};
use empowered::mixture::{Adaptation, MixtureConfig, MixtureEmpoweredSkills};
use empowered::{
    Batch, BoxRegion, Budget, CmaEs, CmaEsConfig, CovarianceFloor, EmpoweredConfig,
    EmpoweredSkills, Error as AlgError, FeatureConfig, Gaussian, Matching, More, MoreConfig,
    OutcomeSpace, QuadratureConfig, Reps, RepsConfig, SearchAlgorithm, UpdateReport,
};
use serde::{Deserialize, Serialize};

use crate::ExperimentError;

/// The algorithm of a setting and its options; `algorithm = "…"` in TOML selects the
/// variant, and a key of another algorithm is refused.
///
/// ```
/// use empowered_experiments::spec::{AlgorithmSpec, Defaults};
/// let spec: AlgorithmSpec = toml::from_str("algorithm = \"empowered\"\nbeta = 100.0").unwrap();
/// let d = Defaults { epsilon: 0.5, samples: 50, budget: Default::default() };
/// spec.validate(&d).unwrap();
/// assert!(toml::from_str::<AlgorithmSpec>("algorithm = \"reps\"\nbeta = 1.0").is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "algorithm", rename_all = "kebab-case")]
pub enum AlgorithmSpec {
    /// Episodic REPS.
    Reps(RepsSpec),
    /// Empowered Skills.
    Empowered(EmpoweredSpec),
    /// MORE.
    More(MoreSpec),
    /// CMA-ES, in coordinates scaled by the task's initial standard deviations.
    Cmaes(CmaEsSpec),
    /// Contextual REPS (a contextual task).
    ContextualReps(ContextualRepsSpec),
    /// Contextual Empowered Skills (a contextual task).
    ContextualEmpowered(ContextualEmpoweredSpec),
    /// Mixture Empowered Skills (a plain task; run by `empowered reproduce mixture`).
    MixtureEmpowered(MixtureSpec),
}

/// Options of REPS.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RepsSpec {
    /// KL bound ε; defaults to the experiment's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    /// The weighted fit's covariance floor (default: κ = 1e-14 of the initial
    /// covariance; see `empowered::CovarianceFloor`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance_floor: Option<CovarianceFloor>,
}

/// Options of Empowered Skills.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmpoweredSpec {
    /// KL bound ε; defaults to the experiment's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    /// Outcome-entropy weight β (required). With a diversity target it is only the first
    /// update's starting guess for the β the target needs.
    pub beta: f64,
    /// A diversity target in nats (`EmpoweredConfig::target_outcome_entropy`): β becomes
    /// the multiplier of H(O) ≥ target. Excludes `target_outcome_std`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_outcome_entropy: Option<f64>,
    /// A diversity target as one spread per outcome dimension, in outcome units
    /// (`EmpoweredConfig::target_outcome_std`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_outcome_std: Option<Vec<f64>>,
    /// RBF features.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub features: Option<FeatureConfig>,
    /// Quadrature of the outcome integral.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quadrature: Option<QuadratureConfig>,
    /// Exact or ℓ2-relaxed feature matching.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matching: Option<Matching>,
    /// The bound on |ν| = |μ|/β of the dual (default 1e6, `EmpoweredConfig::nu_bound`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu_bound: Option<f64>,
    /// The weighted fit's covariance floor (default as for REPS).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance_floor: Option<CovarianceFloor>,
    /// Outcome groups with signed β (`empowered::outcome::OutcomeGroups`); set, they
    /// replace `beta` (`docs/mixture.md`, "The inverse term").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outcome_groups: Option<empowered::outcome::OutcomeGroups>,
}

impl EmpoweredSpec {
    /// Empowered Skills at `beta` with every other option at its default.
    pub fn new(beta: f64) -> Self {
        EmpoweredSpec {
            epsilon: None,
            beta,
            target_outcome_entropy: None,
            target_outcome_std: None,
            features: None,
            quadrature: None,
            matching: None,
            nu_bound: None,
            covariance_floor: None,
            outcome_groups: None,
        }
    }
}

/// Options of MORE.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoreSpec {
    /// KL bound ε; defaults to the experiment's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    /// Entropy-target decay γ ∈ (0, 1] (default 0.99).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    /// Entropy floor h₀ (default −75).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub h0: Option<f64>,
    /// Surrogate pool size (default automatic).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pool_size: Option<usize>,
}

/// Options of CMA-ES.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CmaEsSpec {
    /// Initial step size in units of the task's initial standard deviations (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma0: Option<f64>,
}

/// Options of contextual REPS.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContextualRepsSpec {
    /// KL bound ε; defaults to the experiment's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
}

/// Options of contextual Empowered Skills.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContextualEmpoweredSpec {
    /// KL bound ε; defaults to the experiment's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    /// Outcome-entropy weight β (required; with a target, the first update's starting guess).
    pub beta: f64,
    /// A diversity target on E_c[H(O | c)] in nats (see
    /// `ContextualEmpoweredConfig::target_outcome_entropy`). Excludes `target_outcome_std`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_outcome_entropy: Option<f64>,
    /// The same target as one spread per outcome dimension within a context, in outcome units.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_outcome_std: Option<Vec<f64>>,
    /// Quadrature of each context's outcome integral (default: a 32 × 32 grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quadrature: Option<QuadratureConfig>,
    /// The bound on |ν| of the dual.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu_bound: Option<f64>,
    /// The joint outcome–context features (default: 20 centres, the median rule).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub features: Option<JointFeatureConfig>,
    /// Training rollouts per drawn context (default 1): each iteration draws
    /// samples / k contexts and rolls each out k times (k must divide the samples). With
    /// k ≥ 2 a diversity target is measured within the repeated contexts, exactly whatever
    /// the shape of the outcome mean, instead of around a mean linear in the context
    /// (`empowered::contextual::target`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rollouts_per_context: Option<usize>,
}

/// Options of mixture Empowered Skills (`empowered::mixture`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MixtureSpec {
    /// KL bound ε; defaults to the experiment's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    /// Outcome-entropy weight β (required). With a diversity target it is only the first
    /// update's starting guess for the β the target needs.
    pub beta: f64,
    /// A diversity target in nats on the joint samples' outcomes
    /// (`EmpoweredConfig::target_outcome_entropy`). Excludes `target_outcome_std`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_outcome_entropy: Option<f64>,
    /// A diversity target as one spread per outcome dimension, in outcome units
    /// (`EmpoweredConfig::target_outcome_std`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_outcome_std: Option<Vec<f64>>,
    /// Components K₀ at the start (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub components: Option<usize>,
    /// The add/delete rules (default `empowered::mixture::Adaptation::default()`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptation: Option<Adaptation>,
    /// Outcome groups with signed β, as for Empowered Skills.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outcome_groups: Option<empowered::outcome::OutcomeGroups>,
    /// Quadrature of the outcome integral.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quadrature: Option<QuadratureConfig>,
}

/// What a setting takes from its experiment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Defaults {
    /// The experiment's KL bound, for settings without their own.
    pub epsilon: f64,
    /// Rollouts per iteration.
    pub samples: usize,
    /// Memory and work limits of an update.
    pub budget: Budget,
}

/// A setting's resolved configuration: the algorithm crate's own type, every default
/// filled in.
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub enum AlgorithmConfig {
    Reps(RepsConfig),
    Empowered(EmpoweredConfig),
    More(MoreConfig),
    Cmaes(CmaEsConfig),
    ContextualReps(ContextualRepsConfig),
    ContextualEmpowered(ContextualEmpoweredConfig),
    MixtureEmpowered(MixtureConfig),
}

impl AlgorithmConfig {
    /// The algorithm crate's range checks of the configuration.
    pub fn validate(&self) -> Result<(), AlgError> {
        match self {
            AlgorithmConfig::Reps(c) => c.validate(),
            AlgorithmConfig::Empowered(c) => c.validate(),
            AlgorithmConfig::More(c) => c.validate(),
            AlgorithmConfig::Cmaes(c) => c.validate(),
            AlgorithmConfig::ContextualReps(c) => c.validate(),
            AlgorithmConfig::ContextualEmpowered(c) => c.validate(),
            AlgorithmConfig::MixtureEmpowered(c) => c.validate(),
        }
    }
}

/// Where an algorithm starts: the task's initial search distribution (and outcome
/// region), or a contextual task's initial policy.
#[derive(Debug, Clone)]
pub enum Start {
    /// A plain task: θ ~ N(mean, diag(std²)).
    Episodic {
        /// The initial mean.
        mean: Vec<f64>,
        /// The initial standard deviations.
        std: Vec<f64>,
        /// The outcome region (Empowered Skills).
        region: BoxRegion,
    },
    /// A contextual task.
    Contextual {
        /// The initial policy.
        policy: LinearGaussianPolicy,
        /// The outcome region (contextual Empowered Skills).
        region: BoxRegion,
    },
}

/// A built algorithm.
pub enum Algorithm {
    /// For a plain task.
    Episodic(Box<dyn SearchAlgorithm>),
    /// For a contextual task.
    Contextual(Box<dyn ContextualSearchAlgorithm>),
    /// Mixture Empowered Skills, for a plain task.
    Mixture(Box<MixtureEmpoweredSkills>),
}

impl std::fmt::Debug for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Algorithm::Episodic(a) => write!(f, "Episodic({})", a.name()),
            Algorithm::Contextual(_) => write!(f, "Contextual"),
            Algorithm::Mixture(_) => write!(f, "Mixture"),
        }
    }
}

impl AlgorithmSpec {
    /// Whether the algorithm needs a contextual task.
    pub fn is_contextual(&self) -> bool {
        matches!(
            self,
            AlgorithmSpec::ContextualReps(_) | AlgorithmSpec::ContextualEmpowered(_)
        )
    }

    /// The TOML name of the algorithm (`"reps"`, `"contextual-empowered"`, …).
    pub fn name(&self) -> &'static str {
        match self {
            AlgorithmSpec::Reps(_) => "reps",
            AlgorithmSpec::Empowered(_) => "empowered",
            AlgorithmSpec::More(_) => "more",
            AlgorithmSpec::Cmaes(_) => "cmaes",
            AlgorithmSpec::ContextualReps(_) => "contextual-reps",
            AlgorithmSpec::ContextualEmpowered(_) => "contextual-empowered",
            AlgorithmSpec::MixtureEmpowered(_) => "mixture-empowered",
        }
    }

    /// The default display label: `REPS`, `β=…`, `MORE`, `CMA-ES`, `cREPS`, `cES β=…`.
    pub fn default_label(&self) -> String {
        match self {
            AlgorithmSpec::Reps(_) => "REPS".into(),
            AlgorithmSpec::Empowered(s) => {
                target_label(s.target_outcome_entropy, s.target_outcome_std.as_deref())
                    .unwrap_or_else(|| match &s.outcome_groups {
                        None => format!("β={}", s.beta),
                        Some(g) => format!("β={:?} on {:?}", g.betas, g.groups),
                    })
            }
            AlgorithmSpec::More(_) => "MORE".into(),
            AlgorithmSpec::Cmaes(_) => "CMA-ES".into(),
            AlgorithmSpec::ContextualReps(_) => "cREPS".into(),
            AlgorithmSpec::ContextualEmpowered(s) => format!(
                "cES {}{}",
                target_label(s.target_outcome_entropy, s.target_outcome_std.as_deref())
                    .unwrap_or_else(|| format!("β={}", s.beta)),
                match s.rollouts_per_context {
                    Some(k) if k > 1 => format!(" {k}/context"),
                    _ => String::new(),
                }
            ),
            AlgorithmSpec::MixtureEmpowered(s) => format!(
                "mES K₀={} {}",
                s.components.unwrap_or(1),
                target_label(s.target_outcome_entropy, s.target_outcome_std.as_deref())
                    .unwrap_or_else(|| format!("β={}", s.beta))
            ),
        }
    }

    /// Whether the setting states a diversity target (β then found per update).
    pub fn has_target(&self) -> bool {
        match self {
            AlgorithmSpec::Empowered(s) => {
                s.target_outcome_entropy.is_some() || s.target_outcome_std.is_some()
            }
            AlgorithmSpec::ContextualEmpowered(s) => {
                s.target_outcome_entropy.is_some() || s.target_outcome_std.is_some()
            }
            AlgorithmSpec::MixtureEmpowered(s) => {
                s.target_outcome_entropy.is_some() || s.target_outcome_std.is_some()
            }
            _ => false,
        }
    }

    /// Training rollouts per drawn context of a contextual setting (1 unless it says
    /// otherwise).
    pub fn rollouts_per_context(&self) -> usize {
        match self {
            AlgorithmSpec::ContextualEmpowered(s) => s.rollouts_per_context.unwrap_or(1),
            _ => 1,
        }
    }

    /// The outcome-entropy weight β of an Empowered Skills setting.
    pub fn beta(&self) -> Option<f64> {
        match self {
            AlgorithmSpec::Empowered(s) => Some(s.beta),
            AlgorithmSpec::ContextualEmpowered(s) => Some(s.beta),
            AlgorithmSpec::MixtureEmpowered(s) => Some(s.beta),
            _ => None,
        }
    }

    /// The one mapping from a setting to the algorithm crate's configuration.
    pub fn config(&self, d: &Defaults, seed: u64) -> AlgorithmConfig {
        let eps = |e: Option<f64>| e.unwrap_or(d.epsilon);
        match self {
            AlgorithmSpec::Reps(s) => AlgorithmConfig::Reps(RepsConfig {
                epsilon: eps(s.epsilon),
                population_size: d.samples,
                seed,
                covariance_floor: s.covariance_floor.unwrap_or_default(),
                ..RepsConfig::default()
            }),
            AlgorithmSpec::Empowered(s) => {
                let base = EmpoweredConfig::default();
                AlgorithmConfig::Empowered(EmpoweredConfig {
                    epsilon: eps(s.epsilon),
                    beta: s.beta,
                    target_outcome_entropy: s.target_outcome_entropy,
                    target_outcome_std: s.target_outcome_std.clone(),
                    population_size: d.samples,
                    seed,
                    features: s.features.clone().unwrap_or_default(),
                    quadrature: s.quadrature.unwrap_or_default(),
                    matching: s.matching.unwrap_or_default(),
                    covariance_floor: s.covariance_floor.unwrap_or_default(),
                    nu_bound: s.nu_bound.unwrap_or(base.nu_bound),
                    budget: d.budget,
                    outcome_groups: s.outcome_groups.clone(),
                    ..base
                })
            }
            AlgorithmSpec::More(s) => {
                let base = MoreConfig::default();
                AlgorithmConfig::More(MoreConfig {
                    epsilon: eps(s.epsilon),
                    gamma: s.gamma.unwrap_or(base.gamma),
                    h0: s.h0.unwrap_or(base.h0),
                    pool_size: s.pool_size.or(base.pool_size),
                    population_size: Some(d.samples),
                    seed,
                    ..base
                })
            }
            AlgorithmSpec::Cmaes(s) => AlgorithmConfig::Cmaes(CmaEsConfig {
                sigma0: s.sigma0.unwrap_or(1.0),
                population_size: Some(d.samples),
                seed,
                ..CmaEsConfig::default()
            }),
            AlgorithmSpec::ContextualReps(s) => {
                AlgorithmConfig::ContextualReps(ContextualRepsConfig {
                    epsilon: eps(s.epsilon),
                    seed,
                    ..ContextualRepsConfig::default()
                })
            }
            AlgorithmSpec::ContextualEmpowered(s) => {
                let base = ContextualEmpoweredConfig::default();
                AlgorithmConfig::ContextualEmpowered(ContextualEmpoweredConfig {
                    epsilon: eps(s.epsilon),
                    beta: s.beta,
                    target_outcome_entropy: s.target_outcome_entropy,
                    target_outcome_std: s.target_outcome_std.clone(),
                    seed,
                    quadrature: s.quadrature.unwrap_or(base.quadrature),
                    nu_bound: s.nu_bound.unwrap_or(base.nu_bound),
                    features: s.features.clone().unwrap_or(base.features),
                    ..base
                })
            }
            AlgorithmSpec::MixtureEmpowered(s) => {
                let base = MixtureConfig::default();
                AlgorithmConfig::MixtureEmpowered(MixtureConfig {
                    empowered: EmpoweredConfig {
                        epsilon: eps(s.epsilon),
                        beta: s.beta,
                        target_outcome_entropy: s.target_outcome_entropy,
                        target_outcome_std: s.target_outcome_std.clone(),
                        population_size: d.samples,
                        seed,
                        quadrature: s.quadrature.unwrap_or_default(),
                        budget: d.budget,
                        outcome_groups: s.outcome_groups.clone(),
                        ..base.empowered
                    },
                    components: s.components.unwrap_or(base.components),
                    adaptation: s.adaptation.unwrap_or(base.adaptation),
                    bound_fit: base.bound_fit,
                })
            }
        }
    }

    /// Checks the options that do not depend on the task (the algorithm crate's own
    /// `validate` on the resolved configuration).
    pub fn validate(&self, d: &Defaults) -> Result<(), AlgError> {
        self.config(d, 0).validate()
    }

    /// Builds the algorithm from `start` with the sampling seed `seed`.
    pub fn build(
        &self,
        d: &Defaults,
        seed: u64,
        start: Start,
    ) -> Result<Algorithm, ExperimentError> {
        let mismatch = |needs: &str| {
            Err(ExperimentError::Config(format!(
                "algorithm = \"{}\" needs {needs}",
                self.name()
            )))
        };
        Ok(match (self.config(d, seed), start) {
            (AlgorithmConfig::Reps(c), Start::Episodic { mean, std, .. }) => {
                Algorithm::Episodic(Box::new(Reps::new(initial(mean, &std)?, c)?))
            }
            (AlgorithmConfig::Empowered(c), Start::Episodic { mean, std, region }) => {
                Algorithm::Episodic(Box::new(EmpoweredSkills::new(
                    initial(mean, &std)?,
                    OutcomeSpace::Continuous(region),
                    c,
                )?))
            }
            (AlgorithmConfig::More(c), Start::Episodic { mean, std, .. }) => {
                Algorithm::Episodic(Box::new(More::new(initial(mean, &std)?, c)?))
            }
            (AlgorithmConfig::Cmaes(c), Start::Episodic { mean, std, .. }) => {
                let inner = CmaEs::new(vec![0.0; mean.len()], c)?;
                let dist = Scaled::map_dist(&inner, &mean, &std)?;
                Algorithm::Episodic(Box::new(Scaled {
                    inner,
                    m0: mean,
                    d: std,
                    dist,
                }))
            }
            (AlgorithmConfig::ContextualReps(c), Start::Contextual { policy, .. }) => {
                Algorithm::Contextual(Box::new(ContextualReps::new(policy, c)?))
            }
            (AlgorithmConfig::ContextualEmpowered(c), Start::Contextual { policy, region }) => {
                Algorithm::Contextual(Box::new(ContextualEmpoweredSkills::new(policy, region, c)?))
            }
            (AlgorithmConfig::MixtureEmpowered(c), Start::Episodic { mean, std, region }) => {
                Algorithm::Mixture(Box::new(MixtureEmpoweredSkills::new(
                    initial(mean, &std)?,
                    OutcomeSpace::Continuous(region),
                    c,
                )?))
            }
            (_, Start::Episodic { .. }) => return mismatch("a contextual task"),
            (_, Start::Contextual { .. }) => return mismatch("a plain (not contextual) task"),
        })
    }
}

/// The label of a diversity target: `σ*=0.05` (equal spreads), `σ*=[0.05, 0.1]`, or
/// `H*=-3` (nats); `None` without a target.
fn target_label(entropy: Option<f64>, std: Option<&[f64]>) -> Option<String> {
    match (entropy, std) {
        (_, Some(s)) if !s.is_empty() && s.iter().all(|v| *v == s[0]) => {
            Some(format!("σ*={}", s[0]))
        }
        (_, Some(s)) => Some(format!("σ*={s:?}")),
        (Some(h), None) => Some(format!("H*={h}")),
        (None, None) => None,
    }
}

fn initial(mean: Vec<f64>, std: &[f64]) -> Result<Gaussian, AlgError> {
    Gaussian::diagonal(mean, std.iter().map(|s| s * s).collect())
}

/// Maps CMA-ES from whitened coordinates z to θ = m₀ + D·z, with D the task's initial
/// standard deviations, so that σ₀ is relative to the initial policy like the other
/// algorithms' initial covariance.
struct Scaled {
    inner: CmaEs,
    m0: Vec<f64>,
    d: Vec<f64>,
    dist: Gaussian,
}

impl Scaled {
    fn map_dist(inner: &CmaEs, m0: &[f64], d: &[f64]) -> Result<Gaussian, AlgError> {
        let g = inner.distribution();
        let n = m0.len();
        let mean = empowered::nalgebra::DVector::from_fn(n, |i, _| m0[i] + d[i] * g.mean()[i]);
        let cov = empowered::nalgebra::DMatrix::from_fn(n, n, |i, j| d[i] * d[j] * g.cov()[(i, j)]);
        Gaussian::new(mean, cov)
    }
}

impl SearchAlgorithm for Scaled {
    fn name(&self) -> &'static str {
        "cmaes"
    }
    fn dim(&self) -> usize {
        self.m0.len()
    }
    fn population_size(&self) -> usize {
        self.inner.population_size()
    }
    fn iteration(&self) -> usize {
        self.inner.iteration()
    }
    fn distribution(&self) -> &Gaussian {
        &self.dist
    }
    fn ask(&mut self) -> Vec<Vec<f64>> {
        self.inner
            .ask()
            .into_iter()
            .map(|z| {
                z.iter()
                    .enumerate()
                    .map(|(i, v)| self.m0[i] + self.d[i] * v)
                    .collect()
            })
            .collect()
    }
    fn tell(&mut self, batch: &Batch<'_>) -> Result<UpdateReport, AlgError> {
        let zs: Vec<Vec<f64>> = batch
            .thetas
            .iter()
            .map(|t| {
                t.iter()
                    .enumerate()
                    .map(|(i, v)| (v - self.m0[i]) / self.d[i])
                    .collect()
            })
            .collect();
        let mut report = self.inner.tell(&Batch::new(&zs, batch.rewards))?;
        let new = Scaled::map_dist(&self.inner, &self.m0, &self.d)?;
        report.entropy_before = self.dist.entropy();
        report.entropy_after = new.entropy();
        report.gaussian_kl = new.kl(&self.dist);
        self.dist = new;
        Ok(report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d() -> Defaults {
        Defaults {
            epsilon: 0.5,
            samples: 10,
            budget: Budget::default(),
        }
    }

    #[test]
    fn each_variant_takes_only_its_own_keys() {
        for (toml, ok) in [
            ("algorithm = \"reps\"\nepsilon = 0.3", true),
            ("algorithm = \"reps\"\nbeta = 1.0", false),
            ("algorithm = \"more\"\nsigma0 = 1.0", false),
            ("algorithm = \"cmaes\"\nepsilon = 0.3", false),
            ("algorithm = \"cmaes\"\nsigma0 = 0.3", true),
            ("algorithm = \"empowered\"", false),
            ("algorithm = \"contextual-empowered\"\nbeta = 2.0", true),
            ("algorithm = \"contextual-reps\"\ngamma = 0.9", false),
            (
                "algorithm = \"empowered\"\nbeta = 0.0\ntarget_outcome_std = [0.05, 0.05]",
                true,
            ),
            (
                "algorithm = \"contextual-empowered\"\nbeta = 0.0\ntarget_outcome_entropy = -3.0",
                true,
            ),
            ("algorithm = \"reps\"\ntarget_outcome_std = [0.05]", false),
        ] {
            assert_eq!(toml::from_str::<AlgorithmSpec>(toml).is_ok(), ok, "{toml}");
        }
    }

    #[test]
    fn the_resolved_configuration_takes_the_experiment_defaults() {
        let spec = AlgorithmSpec::More(MoreSpec {
            gamma: Some(0.9),
            ..MoreSpec::default()
        });
        let AlgorithmConfig::More(c) = spec.config(&d(), 7) else {
            panic!("MORE")
        };
        assert_eq!(
            (c.epsilon, c.gamma, c.h0),
            (0.5, 0.9, MoreConfig::default().h0)
        );
        assert_eq!((c.population_size, c.seed), (Some(10), 7));
        let e = AlgorithmSpec::Empowered(EmpoweredSpec::new(-1.0))
            .validate(&d())
            .unwrap_err();
        assert!(e.to_string().contains("beta"), "{e}");
    }

    #[test]
    fn a_target_reaches_the_configuration_and_the_label() {
        let spec: AlgorithmSpec = toml::from_str(
            "algorithm = \"empowered\"\nbeta = 0.0\ntarget_outcome_std = [0.02, 0.02]",
        )
        .unwrap();
        assert!(spec.has_target());
        assert_eq!(spec.default_label(), "σ*=0.02");
        let AlgorithmConfig::Empowered(c) = spec.config(&d(), 0) else {
            panic!("Empowered Skills")
        };
        assert_eq!(c.target_outcome_std, Some(vec![0.02, 0.02]));
        let both: AlgorithmSpec = toml::from_str(
            "algorithm = \"empowered\"\nbeta = 0.0\ntarget_outcome_std = [0.02]\ntarget_outcome_entropy = -3.0",
        )
        .unwrap();
        let e = both.validate(&d()).unwrap_err();
        assert!(e.to_string().contains("give one of them"), "{e}");
        let ctx: AlgorithmSpec = toml::from_str(
            "algorithm = \"contextual-empowered\"\nbeta = 0.0\ntarget_outcome_entropy = -3.0",
        )
        .unwrap();
        assert_eq!(ctx.default_label(), "cES H*=-3");
        let AlgorithmConfig::ContextualEmpowered(c) = ctx.config(&d(), 0) else {
            panic!("contextual Empowered Skills")
        };
        assert_eq!(c.target_outcome_entropy, Some(-3.0));
        assert_eq!(c.features.context_width_scale, 1.0);
        let local: AlgorithmSpec = toml::from_str(
            "algorithm = \"contextual-empowered\"\nbeta = 2.5\n[features]\ncontext_width_scale = 0.5",
        )
        .unwrap();
        let AlgorithmConfig::ContextualEmpowered(c) = local.config(&d(), 0) else {
            panic!("contextual Empowered Skills")
        };
        assert_eq!(c.features.context_width_scale, 0.5);
        assert_eq!(c.features.count, 20);
        let bad: AlgorithmSpec = toml::from_str(
            "algorithm = \"contextual-empowered\"\nbeta = 2.5\n[features]\ncontext_width_scale = 0.0",
        )
        .unwrap();
        let e = bad.validate(&d()).unwrap_err();
        assert!(e.to_string().contains("context_width_scale"), "{e}");
        let mix: AlgorithmSpec = toml::from_str(
            "algorithm = \"mixture-empowered\"\nbeta = 0.5\ncomponents = 4\ntarget_outcome_std = [4.95, 4.95]",
        )
        .unwrap();
        assert!(mix.has_target());
        assert_eq!(mix.default_label(), "mES K₀=4 σ*=4.95");
        let AlgorithmConfig::MixtureEmpowered(c) = mix.config(&d(), 0) else {
            panic!("mixture Empowered Skills")
        };
        assert_eq!(c.empowered.target_outcome_std, Some(vec![4.95, 4.95]));
        assert_eq!(c.empowered.beta, 0.5);
        let plain: AlgorithmSpec =
            toml::from_str("algorithm = \"mixture-empowered\"\nbeta = 1.0\ncomponents = 4")
                .unwrap();
        assert!(!plain.has_target());
        assert_eq!(plain.default_label(), "mES K₀=4 β=1");
    }

    #[test]
    fn a_contextual_algorithm_needs_a_contextual_task() {
        let start = Start::Episodic {
            mean: vec![0.0; 2],
            std: vec![1.0; 2],
            region: BoxRegion::new(vec![0.0], vec![1.0]).unwrap(),
        };
        let e = AlgorithmSpec::ContextualReps(ContextualRepsSpec::default())
            .build(&d(), 0, start)
            .unwrap_err();
        assert!(e.to_string().contains("needs a contextual task"), "{e}");
    }
}
