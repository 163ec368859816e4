//! Episodic REPS (Peters et al. 2010; thesis 2.x): reweight samples by exp(r/η) with η
//! chosen so that KL(π ‖ q) ≤ ε, then refit the Gaussian by weighted maximum likelihood.

use serde::{Deserialize, Serialize};

use crate::algorithm::{Batch, GaussianSearch, SearchAlgorithm, UpdateReport};
use crate::dual::{solve_reps, SolverOptions};
use crate::error::Error;
use crate::gaussian::{CovarianceFloor, Gaussian};

/// Hyper-parameters of episodic REPS.
///
/// ```
/// use empowered::RepsConfig;
/// let c: RepsConfig = serde_json::from_str(r#"{"epsilon": 0.3}"#).unwrap();
/// assert_eq!(c.population_size, 50);
/// c.validate().unwrap();
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RepsConfig {
    /// KL bound ε per update (> 0).
    pub epsilon: f64,
    /// Samples per iteration N (≥ 2).
    pub population_size: usize,
    /// Seed of the sampling streams.
    pub seed: u64,
    /// Dual-solver iteration limit.
    pub max_iterations: usize,
    /// How the fitted covariance is kept positive definite.
    pub covariance_floor: CovarianceFloor,
}

impl Default for RepsConfig {
    fn default() -> Self {
        RepsConfig {
            epsilon: 0.5,
            population_size: 50,
            seed: 0,
            max_iterations: 100,
            covariance_floor: CovarianceFloor::default(),
        }
    }
}

impl RepsConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), Error> {
        check_epsilon(self.epsilon)?;
        check_population(self.population_size)?;
        self.covariance_floor.validate()?;
        if self.max_iterations == 0 {
            return Err(Error::param("max_iterations", 0.0, "must be at least 1"));
        }
        Ok(())
    }
}

pub(crate) fn check_epsilon(epsilon: f64) -> Result<(), Error> {
    if !(epsilon.is_finite() && epsilon > 0.0) {
        return Err(Error::param(
            "epsilon",
            epsilon,
            "the KL bound must be a finite number > 0",
        ));
    }
    Ok(())
}

/// The outcome-entropy weight β of both Empowered Skills updates: finite and ≥ 0.
pub(crate) fn check_beta(beta: f64) -> Result<(), Error> {
    if !(beta.is_finite() && beta >= 0.0) {
        return Err(Error::param("beta", beta, "must be a finite number ≥ 0"));
    }
    Ok(())
}

pub(crate) fn check_population(n: usize) -> Result<(), Error> {
    if n < 2 {
        return Err(Error::param(
            "population_size",
            n as f64,
            "at least 2 samples per iteration are needed",
        ));
    }
    Ok(())
}

/// Rewards in standardised units r' = (r − max r)/s with s = std(r) (s = 1 when all
/// rewards are equal). Returns (r', s).
pub fn standardize(rewards: &[f64]) -> (Vec<f64>, f64) {
    let n = rewards.len() as f64;
    let max = rewards.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    // Deviations from the maximum, pre-scaled by the largest one, so that the variance
    // cannot overflow even for rewards near f64::MAX.
    let dev: Vec<f64> = rewards.iter().map(|r| r - max).collect();
    let span = dev.iter().fold(0.0f64, |a, d| a.max(d.abs()));
    let mut s = if span > 0.0 && span.is_finite() {
        let scaled: Vec<f64> = dev.iter().map(|d| d / span).collect();
        let mean = scaled.iter().sum::<f64>() / n;
        let var = scaled.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        var.sqrt() * span
    } else {
        0.0
    };
    if !(s.is_finite() && s > 1e-300) {
        s = 1.0;
    }
    (dev.iter().map(|d| d / s).collect(), s)
}

/// Fits the new distribution from weights and fills the shared report fields.
pub(crate) fn refit(
    dist: &Gaussian,
    reference: &Gaussian,
    thetas: &[Vec<f64>],
    weights: &[f64],
    floor: &CovarianceFloor,
    report: &mut UpdateReport,
) -> Result<Gaussian, Error> {
    // The weights come from the dual solver, not from the caller: a NaN here is an
    // internal numerical failure and is named as one.
    if let Some(i) = weights.iter().position(|w| !w.is_finite()) {
        return Err(Error::Numerical(format!(
            "the dual solver produced a non-finite sample weight (sample {i}); the rewards, \
             θ or outcomes are too extreme: rescale them"
        )));
    }
    let (new, fit) =
        Gaussian::weighted_fit_with_reference(thetas, weights, floor, dist, reference)?;
    let (new, tau) = new.with_factorization_margin(reference)?;
    report.covariance_floor_applied = fit.floor_applied || tau > 0.0;
    if tau > 0.0 {
        report.notes.push(format!(
            "τ·Σ_ref with τ = {tau:.1e} was added to the fitted covariance so that every \
             Cholesky implementation factors it"
        ));
    }
    report.covariance_floor_directions = fit.floored_directions;
    if fit.floor_applied {
        report.notes.push(format!(
            "the covariance floor acted on the fitted covariance ({} eigen-direction(s) raised to κ·Σ_ref)",
            fit.floored_directions
        ));
    }
    if fit.floor_retries > 0 {
        report.notes.push(format!(
            "the fitted covariance factorised only after raising the floor {}× tenfold",
            fit.floor_retries
        ));
    }
    if fit.fallback_used {
        report
            .notes
            .push("the weighted fit was degenerate; the previous covariance was kept".into());
    }
    report.effective_sample_size = Some(fit.effective_sample_size);
    report.entropy_after = new.entropy();
    report.gaussian_kl = new.kl(dist);
    report.weights = weights.to_vec();
    Ok(new)
}

/// One REPS update of `dist` from a batch (the offline entry point).
///
/// ```
/// use empowered::{reps_update, Batch, Gaussian, RepsConfig};
/// let q = Gaussian::isotropic(vec![0.0], 1.0).unwrap();
/// let thetas: Vec<Vec<f64>> = (0..20).map(|i| vec![i as f64 / 10.0 - 1.0]).collect();
/// let rewards: Vec<f64> = thetas.iter().map(|t| -(t[0] - 0.5).powi(2)).collect();
/// let (new, report) = reps_update(&q, &Batch::new(&thetas, &rewards), &RepsConfig::default(), 0).unwrap();
/// assert!(report.kl <= 0.5 * (1.0 + 1e-9));
/// assert!(new.mean()[0] > 0.0);
/// ```
pub fn reps_update(
    dist: &Gaussian,
    batch: &Batch<'_>,
    config: &RepsConfig,
    iteration: usize,
) -> Result<(Gaussian, UpdateReport), Error> {
    reps_update_with_reference(dist, dist, batch, config, iteration)
}

/// [`reps_update`] with the covariance floor measured against `reference` (the initial
/// policy, in [`Reps`]) instead of `dist`; see [`CovarianceFloor`].
pub fn reps_update_with_reference(
    dist: &Gaussian,
    reference: &Gaussian,
    batch: &Batch<'_>,
    config: &RepsConfig,
    iteration: usize,
) -> Result<(Gaussian, UpdateReport), Error> {
    config.validate()?;
    batch.validate(dist.dim(), 2, None)?;
    let (r, s) = standardize(batch.rewards);
    let opts = SolverOptions {
        max_iterations: config.max_iterations,
        ..SolverOptions::default()
    };
    let sol = solve_reps(&r, config.epsilon, &opts);
    let mut report = UpdateReport::blank("reps", iteration, dist.entropy());
    report.eta = Some(sol.eta * s);
    report.kl = sol.kl;
    report.epsilon = config.epsilon;
    report.solver_iterations = sol.iterations;
    report.solver_status = sol.status;
    report.notes = sol.notes;
    let new = refit(
        dist,
        reference,
        batch.thetas,
        &sol.weights,
        &config.covariance_floor,
        &mut report,
    )?;
    Ok((new, report))
}

/// Episodic REPS behind ask/tell.
///
/// ```
/// use empowered::{Batch, Gaussian, Reps, RepsConfig, SearchAlgorithm};
/// let mut reps = Reps::new(Gaussian::isotropic(vec![0.0, 0.0], 1.0).unwrap(), RepsConfig::default()).unwrap();
/// for _ in 0..30 {
///     let thetas = reps.ask();
///     let rewards: Vec<f64> = thetas.iter().map(|t| -((t[0] - 1.0).powi(2) + t[1].powi(2))).collect();
///     reps.tell(&Batch::new(&thetas, &rewards)).unwrap();
/// }
/// assert!((reps.distribution().mean()[0] - 1.0).abs() < 0.1);
/// ```
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Reps {
    config: RepsConfig,
    #[serde(flatten)]
    state: GaussianSearch,
}

impl Reps {
    /// Starts from `initial` with validated hyper-parameters.
    pub fn new(initial: Gaussian, config: RepsConfig) -> Result<Self, Error> {
        config.validate()?;
        initial.check_reference_condition("the initial distribution")?;
        Ok(Reps {
            config,
            state: GaussianSearch::new(initial),
        })
    }

    /// The hyper-parameters.
    pub fn config(&self) -> &RepsConfig {
        &self.config
    }
}

impl SearchAlgorithm for Reps {
    fn name(&self) -> &'static str {
        "reps"
    }
    fn dim(&self) -> usize {
        self.state.dim()
    }
    fn population_size(&self) -> usize {
        self.config.population_size
    }
    fn iteration(&self) -> usize {
        self.state.iteration()
    }
    fn distribution(&self) -> &Gaussian {
        self.state.distribution()
    }
    fn ask(&mut self) -> Vec<Vec<f64>> {
        self.state
            .ask(self.config.population_size, self.config.seed)
    }
    fn tell(&mut self, batch: &Batch<'_>) -> Result<UpdateReport, Error> {
        let (new, report) = reps_update_with_reference(
            self.state.distribution(),
            self.state.reference(),
            batch,
            &self.config,
            self.state.iteration(),
        )?;
        self.state.advance(Some(new));
        Ok(report)
    }
}
