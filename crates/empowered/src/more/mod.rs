//! MORE: Model-Based Relative Entropy Stochastic Search (Abdolmaleki et al., NIPS 2015).
//!
//! Each update fits a quadratic surrogate R(θ) ≈ θᵀAθ + aᵀθ + a₀ to a pool of recent
//! samples, projects A to be negative definite and moves the Gaussian to the maximiser
//! of the expected surrogate value under π subject to
//!
//! * KL(π_new ‖ π_old) ≤ ε, and
//! * H(π_new) ≥ β with β = γ·(H(π_old) − h0) + h0 (`gamma` = γ ∈ (0, 1], `h0` the floor).
//!
//! With γ = 1 the entropy may not fall at all; with γ < 1 the bound approaches h0
//! geometrically. If H(π_old) < h0 the bound asks for more entropy than π_old has; when
//! the KL bound does not allow that, the update is rejected.
//!
//! # The surrogate
//!
//! R has no factor ½ on the quadratic term, hence the −2A below. It is fitted to the
//! pool (the most recent `pool_size` samples, oldest dropped first) by ridge regression
//! on whitened parameters x = L⁻¹(θ − m), with L the Cholesky factor of the current
//! covariance, and standardised rewards. The features are 1, x_i and x_i·x_j for i ≤ j,
//! each monomial once, so the symmetric curvature takes A_ij = A_ji = c_ij/2 from the
//! cross coefficient c_ij. The curvature is projected onto the negative-definite matrices
//! by clamping its eigenvalues to at most −1e-8 (in whitened, standardised units), and
//! mapped back to θ-space and reward units. Multipliers in the report are in reward
//! units.
//!
//! # The dual
//!
//! With Q, b the old covariance and mean, F = (ηQ⁻¹ − 2A)⁻¹ and f̃ = ηQ⁻¹b + a, the dual
//! that is minimised over η > 0, ω ≥ 0 is
//!
//! g(η, ω) = ηε − ωβ + ½[f̃ᵀFf̃ − η·bᵀQ⁻¹b − η·ln|2πQ| + (η+ω)·ln|2π(η+ω)F|] + a₀,
//!
//! the paper's dual plus the constant a₀ (kept so that [`MoreDual::value`] is exact).
//! Its gradient is ∂g/∂η = ε − KL(π*‖π_old), ∂g/∂ω = H(π*) − β, where π* = N(Ff̃,
//! (η+ω)F) is the primal solution for (η, ω). The entropy of π* is explicit in ω, so
//! for fixed η the optimal ω is closed-form, ω*(η) = max(0, s(η) − η) with
//! ln s(η) = (2β − d·ln 2πe − ln|F|)/d. What is left, h(η) = g(η, ω*(η)), is convex
//! with h'(η) = ε − KL(η), so η solves KL(η) = ε; KL is non-increasing in η and a
//! bisection in ln η finds it, always returning the end of the bracket that satisfies
//! the bound. Everything is computed in the eigenbasis of the whitened curvature, where
//! F is diagonal, so one dual evaluation costs O(d).
//!
//! ```
//! use empowered::{Batch, Gaussian, More, MoreConfig, SearchAlgorithm};
//! let config = MoreConfig { population_size: Some(20), ..MoreConfig::default() };
//! let mut more = More::new(Gaussian::isotropic(vec![1.0; 3], 1.0).unwrap(), config).unwrap();
//! for _ in 0..10 {
//!     let thetas = more.ask();
//!     let rewards: Vec<f64> = thetas.iter().map(|t| -t.iter().map(|x| x * x).sum::<f64>()).collect();
//!     let report = more.tell(&Batch::new(&thetas, &rewards)).unwrap();
//!     assert!(report.kl <= 0.05 * (1.0 + 1e-3));
//! }
//! assert!(more.distribution().mean().norm() < 1.0);
//! ```

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::algorithm::{Batch, GaussianSearch, SearchAlgorithm, SolverStatus, UpdateReport};
use crate::error::Error;
use crate::gaussian::Gaussian;

mod dual;
mod surrogate;

pub use dual::{DualSolution, MoreDual};
use surrogate::fit_whitened;
pub use surrogate::{surrogate_parameter_count, QuadraticModel, SurrogateFit};

/// Hyper-parameters of [`More`].
///
/// Defaults: `epsilon` 0.05, `gamma` 0.99, `h0` −75 (the values common in public MORE
/// code), `ridge` 1e-6, `population_size` and `pool_size` chosen from the dimension
/// (see [`MoreConfig::population_for`] and [`MoreConfig::pool_for`]), `seed` 0.
///
/// ```
/// use empowered::MoreConfig;
/// let c: MoreConfig = serde_json::from_str(r#"{"epsilon": 0.1, "gamma": 0.95}"#).unwrap();
/// assert!(c.validate().is_ok());
/// let bad = MoreConfig { gamma: 1.5, ..MoreConfig::default() };
/// assert!(bad.validate().is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MoreConfig {
    /// KL bound ε > 0 on KL(π_new ‖ π_old).
    pub epsilon: f64,
    /// Entropy rate γ ∈ (0, 1]: the entropy bound is γ·(H(π_old) − h0) + h0.
    pub gamma: f64,
    /// Entropy floor h0, in nats (finite).
    pub h0: f64,
    /// How many of the most recent samples the surrogate is fitted to (`None`: automatic).
    pub pool_size: Option<usize>,
    /// Ridge penalty λ > 0 on all surrogate coefficients but the intercept, in the
    /// scale-free units of the fit (mean squared error of standardised rewards on
    /// whitened parameters).
    pub ridge: f64,
    /// Samples per iteration (`None`: automatic).
    pub population_size: Option<usize>,
    /// Seed of the sample streams.
    pub seed: u64,
}

impl Default for MoreConfig {
    fn default() -> Self {
        MoreConfig {
            epsilon: 0.05,
            gamma: 0.99,
            h0: -75.0,
            pool_size: None,
            ridge: 1e-6,
            population_size: None,
            seed: 0,
        }
    }
}

impl MoreConfig {
    /// Checks every hyper-parameter.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.epsilon > 0.0 && self.epsilon.is_finite()) {
            return Err(Error::param(
                "epsilon",
                self.epsilon,
                "the KL bound must be positive and finite (typical: 0.05)",
            ));
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(Error::param(
                "gamma",
                self.gamma,
                "the entropy rate must lie in (0, 1] (typical: 0.99)",
            ));
        }
        if !self.h0.is_finite() {
            return Err(Error::param(
                "h0",
                self.h0,
                "the entropy floor must be finite",
            ));
        }
        if !(self.ridge > 0.0 && self.ridge.is_finite()) {
            return Err(Error::param(
                "ridge",
                self.ridge,
                "the ridge penalty must be positive and finite (typical: 1e-6)",
            ));
        }
        if let Some(n) = self.population_size {
            if n < 2 {
                return Err(Error::param(
                    "population_size",
                    n as f64,
                    "need at least 2 samples per iteration",
                ));
            }
        }
        if let Some(n) = self.pool_size {
            if n < 2 {
                return Err(Error::param(
                    "pool_size",
                    n as f64,
                    "the pool must hold at least 2 samples",
                ));
            }
        }
        Ok(())
    }

    /// The population size for dimension `d`: the configured one, or by default
    /// max(16, ⌈p/10⌉) with p = [`surrogate_parameter_count`]`(d)` (16 in 10-D, 50 in
    /// 30-D), so that the default pool spans about a dozen iterations and the first
    /// under-determined fits do not last long.
    pub fn population_for(&self, d: usize) -> usize {
        self.population_size
            .unwrap_or_else(|| 16usize.max(surrogate_parameter_count(d).div_ceil(10)))
    }

    /// The pool size for dimension `d`: the configured one, or by default
    /// max(population, ⌈1.2·p⌉) with p = [`surrogate_parameter_count`]`(d)`, so that the
    /// regression is over-determined.
    pub fn pool_for(&self, d: usize) -> usize {
        self.pool_size.unwrap_or_else(|| {
            let p = surrogate_parameter_count(d) as f64;
            self.population_for(d).max((1.2 * p).ceil() as usize)
        })
    }
}

/// MORE behind the ask/tell interface.
///
/// `ask` draws the population from the current Gaussian; `tell` appends the batch to
/// the pool (dropping the oldest samples beyond the pool size), fits the surrogate,
/// solves the dual and applies F = (ηΣ⁻¹ − 2A)⁻¹, m' = F(ηΣ⁻¹m + a), Σ' = (η+ω)F. If the
/// dual fails or the new distribution fails the KL or entropy check, the old
/// distribution is kept and the report says [`SolverStatus::Rejected`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct More {
    config: MoreConfig,
    /// MORE bounds the entropy, not the covariance: no floor and no reference.
    #[serde(flatten)]
    state: GaussianSearch,
    population: usize,
    pool_capacity: usize,
    pool: VecDeque<(Vec<f64>, f64)>,
    last_fit: Option<SurrogateFit>,
}

impl More {
    /// MORE starting from `initial`, after validating `config`.
    pub fn new(initial: Gaussian, config: MoreConfig) -> Result<Self, Error> {
        config.validate()?;
        let d = initial.dim();
        let population = config.population_for(d);
        let pool_capacity = config.pool_for(d);
        Ok(More {
            config,
            state: GaussianSearch::without_reference(initial),
            population,
            pool_capacity,
            pool: VecDeque::with_capacity(pool_capacity),
            last_fit: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MoreConfig {
        &self.config
    }

    /// The pool size in use.
    pub fn pool_capacity(&self) -> usize {
        self.pool_capacity
    }

    /// How many samples the pool holds now.
    pub fn pool_len(&self) -> usize {
        self.pool.len()
    }

    /// The surrogate of the last update, if any.
    pub fn surrogate(&self) -> Option<&SurrogateFit> {
        self.last_fit.as_ref()
    }

    /// The entropy bound the next update will impose: γ·(H(π) − h0) + h0.
    pub fn entropy_target(&self) -> f64 {
        self.config.gamma * (self.state.distribution().entropy() - self.config.h0) + self.config.h0
    }
}

impl SearchAlgorithm for More {
    fn name(&self) -> &'static str {
        "more"
    }

    fn dim(&self) -> usize {
        self.state.dim()
    }

    fn population_size(&self) -> usize {
        self.population
    }

    fn iteration(&self) -> usize {
        self.state.iteration()
    }

    fn distribution(&self) -> &Gaussian {
        self.state.distribution()
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        self.state.ask(self.population, self.config.seed)
    }

    fn tell(&mut self, batch: &Batch<'_>) -> Result<UpdateReport, Error> {
        let d = self.dim();
        batch.validate(d, 1, None)?;
        let old = self.state.distribution().clone();
        let h_old = old.entropy();
        let mut report = UpdateReport::blank("more", self.state.iteration(), h_old);
        report.epsilon = self.config.epsilon;
        for (t, &r) in batch.thetas.iter().zip(batch.rewards) {
            if self.pool.len() == self.pool_capacity {
                self.pool.pop_front();
            }
            self.pool.push_back((t.clone(), r));
        }
        // The iteration counts even if the update is rejected below.
        self.state.advance(None);
        if self.pool.len() < 2 {
            report.solver_status = SolverStatus::Rejected;
            report
                .notes
                .push("the pool holds fewer than 2 samples; the distribution is unchanged".into());
            return Ok(report);
        }
        let (thetas, rewards): (Vec<Vec<f64>>, Vec<f64>) = self.pool.iter().cloned().unzip();
        // The batch itself was valid, so a failed fit is a rejected update, not an error.
        let fit = match fit_whitened(&thetas, &rewards, &old, self.config.ridge) {
            Ok(raw) => raw.into_fit(&old),
            Err(e) => {
                report.solver_status = SolverStatus::Rejected;
                report
                    .notes
                    .push(format!("{e}; the old distribution is kept"));
                return Ok(report);
            }
        };
        report.notes.extend(fit.notes.iter().cloned());
        let beta = self.entropy_target();
        let dual = MoreDual::from_whitened(&old, &fit.whitened, self.config.epsilon, beta);
        let sol = dual.solve();
        let scale = fit.whitened.reward_scale;
        report.eta = Some(sol.eta * scale);
        report.omega = Some(sol.omega * scale);
        report.solver_iterations = sol.iterations;
        report.solver_status = sol.status;
        self.last_fit = Some(fit);
        let reject = |report: &mut UpdateReport, why: String| {
            report.solver_status = SolverStatus::Rejected;
            report
                .notes
                .push(format!("{why}; the old distribution is kept"));
        };
        if sol.status == SolverStatus::Rejected {
            reject(
                &mut report,
                "the dual found no η that keeps the KL within the bound".into(),
            );
            return Ok(report);
        }
        let new = match dual.distribution(sol.eta, sol.omega) {
            Ok(g) => g,
            Err(e) => {
                reject(
                    &mut report,
                    format!("the updated covariance is unusable ({e})"),
                );
                return Ok(report);
            }
        };
        let kl = new.kl(&old);
        let h_new = new.entropy();
        let h_tol = 1e-8 * beta.abs().max(1.0);
        if kl.is_nan() || kl > self.config.epsilon * (1.0 + 1e-3) {
            reject(
                &mut report,
                format!(
                    "the update's KL {kl:e} exceeds the bound {:e}",
                    self.config.epsilon
                ),
            );
            return Ok(report);
        }
        if h_new.is_nan() || h_new < beta - h_tol {
            reject(
                &mut report,
                format!("the update's entropy {h_new} is below the bound {beta}"),
            );
            return Ok(report);
        }
        report.kl = kl;
        report.gaussian_kl = kl;
        report.entropy_after = h_new;
        self.state.set_distribution(new);
        Ok(report)
    }
}
