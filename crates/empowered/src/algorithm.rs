//! The ask/tell interface shared by every algorithm.
//!
//! An algorithm never owns the objective. It proposes parameter vectors with
//! [`SearchAlgorithm::ask`], somebody evaluates them (a simulator, a cluster, a real
//! robot) and hands the results back with [`SearchAlgorithm::tell`], which returns an
//! [`UpdateReport`].

use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_len, Error};
use crate::gaussian::Gaussian;
use crate::rng::{domain, stream};

/// One batch of evaluated samples, as handed to [`SearchAlgorithm::tell`].
#[derive(Debug, Clone, Copy)]
pub struct Batch<'a> {
    /// The parameter vectors θ_i (usually those returned by `ask`).
    pub thetas: &'a [Vec<f64>],
    /// The rewards r_i, one per θ_i.
    pub rewards: &'a [f64],
    /// The outcomes o_i, one per θ_i. Algorithms that ignore outcomes accept an empty
    /// slice. Finite outcomes are given as one-element vectors holding the category index.
    pub outcomes: &'a [Vec<f64>],
    /// Which rollouts failed (empty: none did). A failed rollout's outcome is a stand-in
    /// (a missed ball's "landing point" on the region's edge): it still enters the dual
    /// as the thesis has it, but a diversity target's measure leaves it out, so that
    /// failures cannot meet a spread target (`docs/diversity-target.md`, §1).
    pub failed: &'a [bool],
}

impl<'a> Batch<'a> {
    /// A batch without outcomes (for REPS, MORE and CMA-ES).
    pub fn new(thetas: &'a [Vec<f64>], rewards: &'a [f64]) -> Self {
        Batch {
            thetas,
            rewards,
            outcomes: &[],
            failed: &[],
        }
    }

    /// A batch with outcomes.
    pub fn with_outcomes(
        thetas: &'a [Vec<f64>],
        rewards: &'a [f64],
        outcomes: &'a [Vec<f64>],
    ) -> Self {
        Batch {
            thetas,
            rewards,
            outcomes,
            failed: &[],
        }
    }

    /// The same batch with the rollouts that failed marked (one flag per sample; see
    /// [`Batch::failed`]).
    ///
    /// ```
    /// use empowered::Batch;
    /// let thetas = vec![vec![0.0], vec![1.0]];
    /// let (rewards, outcomes) = (vec![1.0, -1.0], vec![vec![0.2], vec![0.0]]);
    /// let failed = [false, true];
    /// let batch = Batch::with_outcomes(&thetas, &rewards, &outcomes).with_failures(&failed);
    /// assert!(batch.validate(1, 2, Some(1)).is_ok());
    /// let wrong = [true];
    /// assert!(Batch::with_outcomes(&thetas, &rewards, &outcomes)
    ///     .with_failures(&wrong)
    ///     .validate(1, 2, Some(1))
    ///     .is_err());
    /// ```
    pub fn with_failures(mut self, failed: &'a [bool]) -> Self {
        self.failed = failed;
        self
    }

    /// Validates lengths and finiteness against a parameter dimension.
    ///
    /// `outcome_dim` is `Some(d)` when the algorithm needs outcomes of dimension `d`.
    pub fn validate(
        &self,
        dim: usize,
        min_samples: usize,
        outcome_dim: Option<usize>,
    ) -> Result<(), Error> {
        let n = self.thetas.len();
        if n < min_samples {
            return Err(Error::TooFewSamples {
                needed: min_samples,
                got: n,
            });
        }
        check_len("rewards", n, self.rewards.len())?;
        check_finite("rewards", self.rewards)?;
        if !self.failed.is_empty() {
            check_len("failed", n, self.failed.len())?;
        }
        // The names are formatted only for an error: this runs at every update.
        for (i, t) in self.thetas.iter().enumerate() {
            if t.len() != dim || t.iter().any(|v| !v.is_finite()) {
                check_len(&format!("theta {i}"), dim, t.len())?;
                check_finite(&format!("theta {i}"), t)?;
            }
        }
        if let Some(d) = outcome_dim {
            check_len("outcomes", n, self.outcomes.len())?;
            for (i, o) in self.outcomes.iter().enumerate() {
                if o.len() != d || o.iter().any(|v| !v.is_finite()) {
                    check_len(&format!("outcome {i}"), d, o.len())?;
                    check_finite(&format!("outcome {i}"), o)?;
                }
            }
        }
        Ok(())
    }
}

/// How a dual solve ended.
///
/// One spelling everywhere: serde, [`SolverStatus::as_str`], `Display` and `FromStr` all
/// use the snake_case name (`"converged"`, `"bound_hit"`, ...), so the JSONL logs, the
/// `update` command's JSON and the Python package agree. The order (`Ord`) runs from the
/// best end of a dual solve to the worst: a re-solve replaces a solution it does not
/// end worse than.
///
/// ```
/// use empowered::SolverStatus;
/// assert!(SolverStatus::Converged < SolverStatus::MaxIterations);
/// assert!(SolverStatus::MaxIterations < SolverStatus::BoundHit);
/// assert!(SolverStatus::BoundHit < SolverStatus::Fallback);
/// assert_eq!(SolverStatus::BoundHit.as_str(), "bound_hit");
/// assert_eq!("bound_hit".parse::<SolverStatus>(), Ok(SolverStatus::BoundHit));
/// assert_eq!(SolverStatus::Converged.to_string(), "converged");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum SolverStatus {
    /// Converged to tolerance.
    Converged,
    /// Stopped at the iteration limit; the post-solve checks still hold.
    MaxIterations,
    /// A bound on a multiplier was active at the solution.
    BoundHit,
    /// The primary solver failed and a documented fallback produced the result.
    Fallback,
    /// The update was rejected and the old distribution kept.
    Rejected,
    /// No dual to solve (CMA-ES).
    NotApplicable,
}

impl SolverStatus {
    /// Every status, in declaration order.
    pub const ALL: [SolverStatus; 6] = [
        SolverStatus::Converged,
        SolverStatus::MaxIterations,
        SolverStatus::BoundHit,
        SolverStatus::Fallback,
        SolverStatus::Rejected,
        SolverStatus::NotApplicable,
    ];

    /// The snake_case name, as serde writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            SolverStatus::Converged => "converged",
            SolverStatus::MaxIterations => "max_iterations",
            SolverStatus::BoundHit => "bound_hit",
            SolverStatus::Fallback => "fallback",
            SolverStatus::Rejected => "rejected",
            SolverStatus::NotApplicable => "not_applicable",
        }
    }

    /// Whether the dual converged to tolerance: not at a bound, not repaired, not at the
    /// iteration limit.
    pub fn is_converged(self) -> bool {
        self == SolverStatus::Converged
    }
}

impl std::fmt::Display for SolverStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for SolverStatus {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SolverStatus::ALL
            .into_iter()
            .find(|x| x.as_str() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = SolverStatus::ALL.iter().map(|x| x.as_str()).collect();
                format!(
                    "unknown solver status {s:?}; expected one of {}",
                    names.join(", ")
                )
            })
    }
}

/// Everything an update did, for logs and for users who want to check the mathematics.
///
/// Multipliers are in the caller's reward units (not the standardised units used inside).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UpdateReport {
    /// Algorithm name, such as `"reps"` or `"empowered"`.
    pub algorithm: String,
    /// Zero-based index of the update.
    pub iteration: usize,
    /// The KL multiplier η, when the algorithm has one.
    pub eta: Option<f64>,
    /// The feature multipliers μ (empty without outcomes).
    pub mu: Vec<f64>,
    /// MORE's entropy multiplier ω.
    pub omega: Option<f64>,
    /// The achieved KL: for sample-reweighting algorithms, KL(w̃ ‖ uniform) of the
    /// normalised weights, the sample estimate that the bound ε constrains; for MORE,
    /// KL(π_new ‖ π_old) of the Gaussians.
    pub kl: f64,
    /// KL(π_new ‖ π_old) between the fitted Gaussians.
    pub gaussian_kl: f64,
    /// The KL bound ε (NaN-free: 0 when the algorithm has none).
    pub epsilon: f64,
    /// ‖Σ w̃_i φ(o_i) − E_p̂\[φ\]‖_∞, the feature-matching residual (Empowered Skills).
    pub feature_residual: Option<f64>,
    /// The matching mode that ran: `"exact"` or `"l2(λ)"`.
    pub matching: Option<String>,
    /// How many outcomes lay outside the region and were clamped onto it.
    pub clamped_outcomes: usize,
    /// Solver iterations.
    pub solver_iterations: usize,
    /// Solver status.
    pub solver_status: SolverStatus,
    /// Entropy of the search distribution before the update, in nats.
    pub entropy_before: f64,
    /// Entropy after the update, in nats.
    pub entropy_after: f64,
    /// Whether the covariance floor acted in the fit.
    pub covariance_floor_applied: bool,
    /// How many eigen-directions of the fit the floor raised to κ·Σ_ref
    /// (see [`CovarianceFloor`](crate::CovarianceFloor)).
    #[serde(default)]
    pub covariance_floor_directions: usize,
    /// Whether the dual was solved on a grid refined around the outcomes, after it did not
    /// converge on the configured grid (Empowered Skills; see
    /// [`QuadratureConfig::refine`](crate::QuadratureConfig::refine)).
    #[serde(default)]
    pub quadrature_refined: bool,
    /// Effective sample size 1/Σw̃² of the weights.
    pub effective_sample_size: Option<f64>,
    /// The normalised sample weights (sum 1), when the algorithm reweights samples.
    pub weights: Vec<f64>,
    /// Human-readable notes on fallbacks, bounds and warnings.
    pub notes: Vec<String>,
    /// Termination criteria that hold after this update (CMA-ES: `tolfun`, `tolx`,
    /// `conditioncov`, `stagnation`); empty while the search should go on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub termination: Vec<String>,
    /// What a diversity target did: the β used, the entropy aimed at and the one
    /// achieved (Empowered Skills with `target_outcome_entropy` or `target_outcome_std`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<TargetReport>,
}

/// What the diversity target did in one update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetReport {
    /// The β the update used, in reward units (0: the constraint was inactive).
    pub beta: f64,
    /// The entropy aimed at, h* (nats).
    pub target_entropy: f64,
    /// The reweighted outcomes' entropy H_w(O) at the chosen β (nats).
    pub achieved_entropy: f64,
    /// The reweighted outcomes' entropy at β = 0 (the REPS weights).
    pub reps_entropy: f64,
    /// Whether the update met the target (H_w ≥ h* − tolerance).
    pub reached: bool,
    /// Fixed-β solves the search took, the β = 0 solve not counted.
    pub evaluations: usize,
    /// Contextual targets over repeated contexts: the batch's per-context gap (nats) that
    /// the measure subtracted from the pooled within-context entropy
    /// ([`per_context_entropy_gap`](crate::contextual::target::per_context_entropy_gap),
    /// floored at 0); `None` where no gap was measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub per_context_gap: Option<f64>,
    /// Whether the batch could measure the target at all: `false` where the rollouts that
    /// did not fail leave fewer residual degrees of freedom around their fitted mean than
    /// the outcomes have dimensions, so that their covariance is singular whatever the
    /// weights (`docs/diversity-target.md` §1). Such an update takes the β = 0 step, and its
    /// two entropies are the measure's floored readings, not measurements.
    #[serde(default = "measured_by_default", skip_serializing_if = "is_measured")]
    pub measured: bool,
}

fn measured_by_default() -> bool {
    true
}

fn is_measured(measured: &bool) -> bool {
    *measured
}

impl UpdateReport {
    /// A report with neutral defaults, to be filled in by an algorithm.
    pub fn blank(algorithm: &str, iteration: usize, entropy_before: f64) -> Self {
        UpdateReport {
            algorithm: algorithm.to_string(),
            iteration,
            eta: None,
            mu: Vec::new(),
            omega: None,
            kl: 0.0,
            gaussian_kl: 0.0,
            epsilon: 0.0,
            feature_residual: None,
            matching: None,
            clamped_outcomes: 0,
            solver_iterations: 0,
            solver_status: SolverStatus::NotApplicable,
            entropy_before,
            entropy_after: entropy_before,
            covariance_floor_applied: false,
            covariance_floor_directions: 0,
            quadrature_refined: false,
            effective_sample_size: None,
            weights: Vec::new(),
            notes: Vec::new(),
            termination: Vec::new(),
            target: None,
        }
    }
}

/// A search-distribution algorithm behind ask/tell.
///
/// Implementations are deterministic: `ask` at iteration `t` draws sample `i` from the
/// stream `(seed, ASK, t, i)`, so the same seed gives bit-identical batches on any number
/// of threads, and `tell` is a sequential reduction.
pub trait SearchAlgorithm: Send {
    /// A short name: `"reps"`, `"empowered"`, `"more"`, `"cmaes"`.
    fn name(&self) -> &'static str;
    /// Parameter dimension.
    fn dim(&self) -> usize;
    /// How many samples `ask` returns.
    fn population_size(&self) -> usize;
    /// The number of completed updates.
    fn iteration(&self) -> usize;
    /// The current search distribution (for CMA-ES, N(m, σ²C)).
    fn distribution(&self) -> &Gaussian;
    /// Proposes the next batch of parameter vectors.
    fn ask(&mut self) -> Vec<Vec<f64>>;
    /// Updates the search distribution from an evaluated batch.
    fn tell(&mut self, batch: &Batch<'_>) -> Result<UpdateReport, Error>;
}

/// Draws `n` samples of `dist` for iteration `iteration`, sample `i` from its own stream.
///
/// ```
/// use empowered::{sample_population, Gaussian};
/// let g = Gaussian::isotropic(vec![0.0; 3], 1.0).unwrap();
/// let a = sample_population(&g, 5, 42, 0);
/// assert_eq!(a, sample_population(&g, 5, 42, 0));
/// assert_eq!(a[2], sample_population(&g, 3, 42, 0)[2]); // index, not batch size, decides
/// ```
pub fn sample_population(dist: &Gaussian, n: usize, seed: u64, iteration: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| {
            dist.sample(&mut stream(
                seed,
                &[domain::ASK, iteration as u64, i as u64],
            ))
        })
        .collect()
}

/// The ask/tell state of an algorithm that searches with one Gaussian (REPS, Empowered
/// Skills, MORE): the current distribution, the initial one (the reference Σ₀ of the
/// [`crate::CovarianceFloor`], for the algorithms that floor their fit) and the iteration
/// counter. [`GaussianSearch::ask`] draws a population through [`sample_population`].
///
/// The algorithms hold it flattened into their serde state, so the JSON keys are
/// `dist`, `reference` (absent without a floor) and `iteration`.
///
/// ```
/// use empowered::{Gaussian, GaussianSearch};
/// let mut s = GaussianSearch::new(Gaussian::isotropic(vec![0.0; 2], 1.0).unwrap());
/// let thetas = s.ask(5, 7);
/// assert_eq!(thetas, empowered::sample_population(s.distribution(), 5, 7, 0));
/// s.advance(Some(Gaussian::isotropic(vec![1.0; 2], 0.5).unwrap()));
/// assert_eq!((s.iteration(), s.distribution().mean()[0]), (1, 1.0));
/// assert_eq!(s.reference().mean()[0], 0.0);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaussianSearch {
    dist: Gaussian,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    reference: Option<Gaussian>,
    iteration: usize,
}

impl GaussianSearch {
    /// Starts at iteration 0 from `initial`, which is also kept as the reference.
    pub fn new(initial: Gaussian) -> Self {
        GaussianSearch {
            reference: Some(initial.clone()),
            dist: initial,
            iteration: 0,
        }
    }

    /// Starts from `initial` without keeping a reference (an algorithm without a
    /// covariance floor).
    pub fn without_reference(initial: Gaussian) -> Self {
        GaussianSearch {
            dist: initial,
            reference: None,
            iteration: 0,
        }
    }

    /// The current search distribution.
    pub fn distribution(&self) -> &Gaussian {
        &self.dist
    }

    /// The reference of the covariance floor: the initial distribution (the current one
    /// when none was kept).
    pub fn reference(&self) -> &Gaussian {
        self.reference.as_ref().unwrap_or(&self.dist)
    }

    /// The number of finished updates.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// The parameter dimension.
    pub fn dim(&self) -> usize {
        self.dist.dim()
    }

    /// `n` samples of this iteration, from the streams of `seed` ([`sample_population`]).
    pub fn ask(&self, n: usize, seed: u64) -> Vec<Vec<f64>> {
        sample_population(&self.dist, n, seed, self.iteration)
    }

    /// Ends an iteration: the distribution becomes `new` (unchanged with `None`, a
    /// rejected update) and the counter moves on.
    pub fn advance(&mut self, new: Option<Gaussian>) {
        if let Some(d) = new {
            self.dist = d;
        }
        self.iteration += 1;
    }

    /// Replaces the distribution within an iteration already counted.
    pub(crate) fn set_distribution(&mut self, new: Gaussian) {
        self.dist = new;
    }
}

#[cfg(test)]
mod tests {
    use super::SolverStatus;

    #[test]
    fn status_names_agree_with_serde() {
        for s in SolverStatus::ALL {
            let json = serde_json::to_string(&s).unwrap();
            assert_eq!(json, format!("\"{}\"", s.as_str()));
            assert_eq!(s.as_str().parse::<SolverStatus>(), Ok(s));
            assert_eq!(serde_json::from_str::<SolverStatus>(&json).unwrap(), s);
        }
        assert!("Converged".parse::<SolverStatus>().is_err());
    }
}
