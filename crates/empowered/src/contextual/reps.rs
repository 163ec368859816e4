//! Contextual REPS (Deisenroth, Neumann and Peters 2013, §2.4.3.2): sample weights
//! w_i ∝ exp((r_i − V(c_i))/η) with the baseline V(c) = vᵀψ(c), the KL bound on the joint
//! p(c, θ), and a weighted linear regression of θ on the policy features.

use std::sync::Arc;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use super::dual::{ContextualDual, ContextualSolution};
use super::{
    feature_matrix, fit_conditional, reference_from_chol, report_fit, ContextFeatures,
    ContextualBatch, ContextualSearchAlgorithm, FeatureMap, FitRegularizer, LinearGaussianPolicy,
};
use crate::algorithm::UpdateReport;
use crate::dual::{solve_reps, SolverOptions};
use crate::error::Error;
use crate::reps::{check_epsilon, standardize};

/// Hyper-parameters of contextual REPS.
///
/// ```
/// use empowered::contextual::{ContextFeatures, ContextualRepsConfig};
/// let c: ContextualRepsConfig = serde_json::from_str(r#"{"epsilon": 0.3}"#).unwrap();
/// assert_eq!(c.value_features, ContextFeatures::Quadratic);
/// c.validate().unwrap();
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContextualRepsConfig {
    /// KL bound ε on the joint p(c, θ) per update (> 0).
    pub epsilon: f64,
    /// Seed of the sampling streams.
    pub seed: u64,
    /// Features ψ(c) of the baseline V(c) = vᵀψ(c) (default quadratic).
    pub value_features: ContextFeatures,
    /// The fit's regulariser.
    pub regularizer: FitRegularizer,
    /// Dual-solver iteration limit.
    pub max_iterations: usize,
    /// Solver tolerance on the context-moment residual (standardised features).
    pub feature_tolerance: f64,
}

impl Default for ContextualRepsConfig {
    fn default() -> Self {
        ContextualRepsConfig {
            epsilon: 0.5,
            seed: 0,
            value_features: ContextFeatures::Quadratic,
            regularizer: FitRegularizer::default(),
            max_iterations: 100,
            feature_tolerance: 1e-5,
        }
    }
}

impl ContextualRepsConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), Error> {
        check_epsilon(self.epsilon)?;
        self.regularizer.validate()?;
        if self.max_iterations == 0 {
            return Err(Error::param("max_iterations", 0.0, "must be at least 1"));
        }
        check_tolerance(self.feature_tolerance)?;
        Ok(())
    }
}

/// Centred and scaled value features of a batch, without the columns that are constant
/// on it (they carry no information; docs/contextual.md §2). Returns ψ̃ and the number
/// of dropped columns.
pub(crate) fn standardized_value_features(
    map: &dyn FeatureMap,
    contexts: &[Vec<f64>],
) -> (DMatrix<f64>, usize) {
    let x = feature_matrix(map, contexts);
    let n = x.nrows() as f64;
    let mut cols = Vec::new();
    for j in 0..x.ncols() {
        let c = x.column(j);
        let m = c.sum() / n;
        let sd = (c.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt();
        if sd > 1e-12 * (1.0 + m.abs()) {
            cols.push(c.map(|v| (v - m) / sd));
        }
    }
    let dropped = x.ncols() - cols.len();
    let psi = if cols.is_empty() {
        DMatrix::zeros(x.nrows(), 0)
    } else {
        DMatrix::from_columns(&cols)
    };
    (psi, dropped)
}

pub(crate) fn check_tolerance(t: f64) -> Result<(), Error> {
    if !(t.is_finite() && t > 0.0) {
        return Err(Error::param(
            "feature_tolerance",
            t,
            "must be a finite number > 0",
        ));
    }
    Ok(())
}

/// Floor on η of the contextual duals, in standardised units (rewards of unit standard
/// deviation).
///
/// When the KL bound is inactive (the baseline's moment matching alone spreads the weights
/// over more samples than ε demands) the dual's infimum lies at η → 0, and the solve walks
/// ln η down towards its floor while the Hessian in the baseline multipliers v grows as
/// 1/η. Stopping at η_min is sound with a stated cost: the weights then maximise
/// E_p[r] + β H − η_min KL(p) under the same matching constraints, and for the optimum p*
/// of the bounded problem (KL(p*) ≤ ε) that objective is at least that of p* minus η_min ε;
/// a KL above ε is repaired by bisection as ever. The floor 1e-4 bounds that gap by 1e-4 ε
/// reward standard deviations, three orders of magnitude under the batch mean's
/// Monte-Carlo error (1/√N ≈ 0.14 at N = 50); the plain duals keep
/// [`SolverOptions::default`]'s 1e-8 (docs/contextual.md, "The η floor").
pub(crate) const CONTEXTUAL_ETA_MIN: f64 = 1e-4;

/// The solver options of a contextual update: the defaults, with the feature tolerance
/// and the KL tolerance of the joint solve tied to it (so that tight solves are tight in
/// every variable), and η floored at [`CONTEXTUAL_ETA_MIN`].
pub(crate) fn solver_options(
    max_iterations: usize,
    nu_bound: f64,
    tolerance: f64,
) -> SolverOptions {
    let d = SolverOptions::default();
    SolverOptions {
        max_iterations,
        nu_bound,
        feature_tolerance: tolerance,
        joint_kl_tolerance: d.joint_kl_tolerance.min(tolerance),
        eta_min: CONTEXTUAL_ETA_MIN,
        ..d
    }
}

/// Fills the dual's part of a report (multipliers back in reward units).
pub(crate) fn report_solution(report: &mut UpdateReport, sol: &ContextualSolution, s: f64) {
    report.eta = Some(sol.eta * s);
    report.kl = sol.kl;
    report.solver_iterations = sol.iterations;
    report.solver_status = sol.status;
    report.notes.extend(sol.notes.iter().cloned());
    report.weights = sol.weights.clone();
    if sol.context_residual > 1e-3 {
        report.notes.push(format!(
            "the weighted context-feature means differ from the batch's by {:.2e} (standardised units)",
            sol.context_residual
        ));
    }
}

/// One contextual REPS update (the offline entry point). `sigma0_chol` is the Cholesky
/// factor of the initial covariance Σ₀, which the covariance floor is relative to.
///
/// ```
/// use empowered::contextual::{contextual_reps_update, ContextualBatch, ContextualRepsConfig, LinearGaussianPolicy};
/// use empowered::Gaussian;
/// let q = LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0], 1.0).unwrap(), 1).unwrap();
/// let contexts: Vec<Vec<f64>> = (0..30).map(|i| vec![(i % 6) as f64 / 3.0 - 1.0]).collect();
/// let thetas = q.sample_batch(&contexts, 3, 0).unwrap();
/// let rewards: Vec<f64> = thetas.iter().zip(&contexts).map(|(t, c)| -(t[0] - c[0]).powi(2)).collect();
/// let l0 = q.cov().clone().cholesky().unwrap().l();
/// let cfg = ContextualRepsConfig::default();
/// let (new, report) = contextual_reps_update(&q, &l0, &ContextualBatch::new(&contexts, &thetas, &rewards), &cfg, 0).unwrap();
/// assert!(report.kl <= cfg.epsilon * (1.0 + 1e-9));
/// assert!(new.gain()[(0, 0)] > 0.0);
/// ```
pub fn contextual_reps_update(
    policy: &LinearGaussianPolicy,
    sigma0_chol: &DMatrix<f64>,
    batch: &ContextualBatch<'_>,
    config: &ContextualRepsConfig,
    iteration: usize,
) -> Result<(LinearGaussianPolicy, UpdateReport), Error> {
    contextual_reps_update_with(
        policy,
        sigma0_chol,
        batch,
        config,
        &config.value_features,
        iteration,
    )
}

/// [`contextual_reps_update`] with a user-supplied map for the baseline's features ψ.
pub fn contextual_reps_update_with(
    policy: &LinearGaussianPolicy,
    sigma0_chol: &DMatrix<f64>,
    batch: &ContextualBatch<'_>,
    config: &ContextualRepsConfig,
    value_features: &dyn FeatureMap,
    iteration: usize,
) -> Result<(LinearGaussianPolicy, UpdateReport), Error> {
    config.validate()?;
    check_sigma0(sigma0_chol, policy.dim())?;
    batch.validate(policy.dim(), policy.context_dim(), None)?;
    let (r, s) = standardize(batch.rewards);
    let (psi, dropped) = standardized_value_features(value_features, batch.contexts);
    let opts = solver_options(config.max_iterations, 1e3, config.feature_tolerance);
    let eta0 = solve_reps(&r, config.epsilon, &opts).eta;
    let dual = ContextualDual {
        r: &r,
        psi: &psi,
        outcome: None,
        beta: 0.0,
        epsilon: config.epsilon,
    };
    let sol = dual.solve(eta0, &opts);
    let mut report = UpdateReport::blank("contextual_reps", iteration, policy.entropy());
    report.epsilon = config.epsilon;
    if dropped > 0 {
        report.notes.push(format!(
            "{dropped} value feature(s) were constant on the batch and dropped"
        ));
    }
    report_solution(&mut report, &sol, s);
    let reference = reference_from_chol(sigma0_chol)?;
    let (new, fit) = fit_conditional(
        policy,
        &reference,
        batch.contexts,
        batch.thetas,
        &sol.weights,
        &config.regularizer,
    )?;
    report_fit(&mut report, policy, &new, batch.contexts, &fit);
    Ok((new, report))
}

pub(crate) fn check_sigma0(l0: &DMatrix<f64>, dim: usize) -> Result<(), Error> {
    if l0.shape() != (dim, dim) {
        return Err(Error::InvalidInput(format!(
            "the Cholesky factor of Σ₀ is {:?}, expected {dim}×{dim}",
            l0.shape()
        )));
    }
    if !(0..dim).all(|i| l0[(i, i)].is_finite() && l0[(i, i)] > 0.0)
        || l0.iter().any(|v| !v.is_finite())
    {
        return Err(Error::NotPositiveDefinite(
            "the Cholesky factor of Σ₀ needs a finite, positive diagonal".into(),
        ));
    }
    Ok(())
}

/// Contextual REPS behind the contextual ask/tell (see the example in
/// [`crate::contextual`]).
#[derive(Debug, Clone)]
pub struct ContextualReps {
    config: ContextualRepsConfig,
    policy: LinearGaussianPolicy,
    sigma0_chol: DMatrix<f64>,
    value_features: Arc<dyn FeatureMap>,
    iteration: usize,
}

impl ContextualReps {
    /// Starts from `initial`, whose covariance becomes the Σ₀ of the covariance floor.
    pub fn new(initial: LinearGaussianPolicy, config: ContextualRepsConfig) -> Result<Self, Error> {
        config.validate()?;
        let sigma0_chol = initial.noise.cholesky_factor().clone();
        Ok(ContextualReps {
            policy: initial,
            sigma0_chol,
            value_features: Arc::new(config.value_features),
            config,
            iteration: 0,
        })
    }

    /// The hyper-parameters.
    pub fn config(&self) -> &ContextualRepsConfig {
        &self.config
    }

    /// Uses a user-supplied map for the baseline's features ψ instead of the config's.
    pub fn with_value_features(mut self, map: Arc<dyn FeatureMap>) -> Self {
        self.value_features = map;
        self
    }
}

impl ContextualSearchAlgorithm for ContextualReps {
    fn name(&self) -> &'static str {
        "contextual_reps"
    }
    fn iteration(&self) -> usize {
        self.iteration
    }
    fn policy(&self) -> &LinearGaussianPolicy {
        &self.policy
    }
    fn ask(&mut self, contexts: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, Error> {
        self.policy
            .sample_batch(contexts, self.config.seed, self.iteration)
    }
    fn tell(&mut self, batch: &ContextualBatch<'_>) -> Result<UpdateReport, Error> {
        let (new, report) = contextual_reps_update_with(
            &self.policy,
            &self.sigma0_chol,
            batch,
            &self.config,
            self.value_features.as_ref(),
            self.iteration,
        )?;
        self.policy = new;
        self.iteration += 1;
        Ok(report)
    }
}
