//! Contextual Empowered Skills: contextual REPS plus β·E_c\[H(O | c)\], the expected
//! conditional outcome entropy, with feature matching over joint features of outcome and
//! context (docs/contextual.md §2).

use std::sync::Arc;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

pub use super::config::ContextualEmpoweredConfig;
use super::config::{HESSIAN_NODES, REFINED_HESSIAN_NODES};
use super::dual::{ContextualDual, ContextualSolution, OutcomeTerm};
use super::features::draw_features;
pub use super::features::{JointFeatureConfig, JointFeatures};
use super::reps::{check_sigma0, report_solution, solver_options, standardized_value_features};
use super::state::CoreState;
use super::{
    fit_conditional, reference_from_chol, report_fit, ContextualBatch, ContextualSearchAlgorithm,
    FeatureMap, LinearGaussianPolicy,
};
use crate::algorithm::{SolverStatus, UpdateReport};
use crate::dual::solve_reps;
use crate::dual::{grid_lattice, SolverOptions};
use crate::empowered::refined_note;
use crate::error::{check_len, Error};
use crate::outcome::{BoxRegion, Quadrature};
use crate::reps::standardize;

use super::target::{
    conditional_entropy_on, mean_regressors, per_context_entropy_gap, residual_dof,
};
use crate::algorithm::TargetReport;
use crate::empowered::target::{
    not_reached_note, search, target_weights, unmeasurable, unmeasured_report, Evaluation,
};

/// The nodes of a coarser grid (every s-th value of each coordinate, the smallest common s
/// leaving at most `max`) for a tensor grid of `shape`, the first `max` points of the
/// Sobol sequence (a low-discrepancy prefix) otherwise; `None` when all `m` nodes fit.
fn hessian_subset(shape: Option<&[usize]>, m: usize, max: usize) -> Option<Vec<usize>> {
    if m <= max {
        return None;
    }
    let Some(sizes) = shape else {
        return Some((0..max).collect());
    };
    Some(grid_lattice(sizes, max))
}

/// The contextual dual solved again on the grid refined around the outcomes
/// ([`Quadrature::refined_around`], as the plain Empowered Skills update does), when the
/// coarse grid's solve did not converge; `None` when there is no grid to refine or the
/// re-solve ended worse.
///
/// The reweighted outcomes of all contexts set the refined region: each context's p̂_j
/// lies within it, since the matching asks p̂_j to reproduce the weighted outcomes near
/// context j. The re-solve starts cold (v = 0, ν = 0) from the coarse η, with the
/// Hessian on up to [`REFINED_HESSIAN_NODES`] nodes per context and
/// [`SolverOptions::refined`]'s iteration limit.
fn solve_refined(
    coarse_dual: &ContextualDual<'_>,
    coarse: &ContextualSolution,
    quad: &Quadrature,
    outcomes: &[Vec<f64>],
    features: &JointFeatures,
    config: &ContextualEmpoweredConfig,
    opts: &SolverOptions,
) -> Option<ContextualSolution> {
    let term = coarse_dual.outcome?;
    let fine = quad.refined_around(
        outcomes,
        &coarse.weights,
        config.quadrature.grid_points_per_dim,
    )?;
    let nodes = fine.feature_matrix(&features.outcome);
    let log_w = fine.node_log_weights();
    let subset = hessian_subset(
        fine.grid_shape().as_deref(),
        nodes.nrows(),
        REFINED_HESSIAN_NODES,
    );
    let dual = ContextualDual {
        outcome: Some(OutcomeTerm {
            nodes: &nodes,
            log_w: &log_w,
            hessian_nodes: subset.as_deref(),
            ..term
        }),
        ..*coarse_dual
    };
    let mut sol = dual.solve(coarse.eta, &opts.refined());
    // Statuses order from the best outcome to the worst.
    if sol.status > coarse.status {
        return None;
    }
    sol.notes
        .insert(0, refined_note(coarse.status, quad.len(), &fine));
    sol.iterations += coarse.iterations;
    Some(sol)
}

/// The fixed-β solve of one update: the contextual Empowered Skills dual from REPS's η,
/// continued on the same grid when it ran out of iterations and re-solved on a refined
/// grid when it still did not converge; the target search's β' = 0 candidate is
/// contextual REPS's dual (`outcome` false). Returns the solution and whether it came
/// from the refined grid.
#[allow(clippy::too_many_arguments)]
fn solve_at_beta(
    term: OutcomeTerm<'_>,
    (beta_s, outcome): (f64, bool),
    (r, psi, eta0): (&[f64], &DMatrix<f64>, f64),
    quad: &Quadrature,
    outcomes: &[Vec<f64>],
    features: &JointFeatures,
    config: &ContextualEmpoweredConfig,
    opts: &SolverOptions,
) -> (ContextualSolution, bool) {
    let dual = ContextualDual {
        r,
        psi,
        outcome: outcome.then_some(term),
        beta: beta_s,
        epsilon: config.epsilon,
    };
    let mut sol = dual.solve(eta0, opts);
    if !outcome {
        return (sol, false);
    }
    // On table tennis most solves that run out of iterations are still descending (η
    // heading for its floor, the KL bound inactive, the baseline still moving): continue
    // them where they stopped, on the same grid, before trying a refined one.
    if matches!(
        sol.status,
        SolverStatus::MaxIterations | SolverStatus::Fallback
    ) {
        let mut x0 = vec![sol.eta.ln()];
        x0.extend(&sol.v);
        x0.extend(&sol.nu);
        let mut warm = dual.solve_from(x0, &opts.refined());
        if warm.status <= sol.status {
            warm.notes.insert(
                0,
                format!(
                    "continued on the same grid from the end of the first solve ({:?} after {} iterations)",
                    sol.status, sol.iterations
                ),
            );
            warm.iterations += sol.iterations;
            sol = warm;
        }
    }
    if !sol.status.is_converged() && config.quadrature.refine {
        if let Some(refined) = solve_refined(&dual, &sol, quad, outcomes, features, config, opts) {
            return (refined, true);
        }
    }
    (sol, false)
}

/// The result of [`contextual_empowered_update`].
#[derive(Debug, Clone)]
pub struct ContextualEmpoweredUpdate {
    /// The fitted policy.
    pub policy: LinearGaussianPolicy,
    /// What the update did.
    pub report: UpdateReport,
    /// The joint features of this update.
    pub features: JointFeatures,
}

/// One contextual Empowered Skills update (the offline entry point) on a continuous
/// outcome region. `sigma0_chol` is the Cholesky factor of the initial covariance Σ₀.
///
/// ```
/// use empowered::contextual::{contextual_empowered_update, ContextualBatch, ContextualEmpoweredConfig, LinearGaussianPolicy};
/// use empowered::{BoxRegion, Gaussian};
/// let q = LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0, 0.0], 0.1).unwrap(), 1).unwrap();
/// let contexts: Vec<Vec<f64>> = (0..40).map(|i| vec![(i % 8) as f64 / 4.0 - 1.0]).collect();
/// let thetas = q.sample_batch(&contexts, 5, 0).unwrap();
/// let rewards: Vec<f64> = thetas.iter().zip(&contexts).map(|(t, c)| -(t[0] - c[0]).powi(2)).collect();
/// let region = BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap();
/// let l0 = q.cov().clone().cholesky().unwrap().l();
/// let cfg = ContextualEmpoweredConfig { beta: 0.5, ..Default::default() };
/// let up = contextual_empowered_update(&q, &l0, &ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &thetas), &cfg, &region, 0).unwrap();
/// assert!(up.report.kl <= cfg.epsilon * (1.0 + 1e-9));
/// ```
pub fn contextual_empowered_update(
    policy: &LinearGaussianPolicy,
    sigma0_chol: &DMatrix<f64>,
    batch: &ContextualBatch<'_>,
    config: &ContextualEmpoweredConfig,
    region: &BoxRegion,
    iteration: usize,
) -> Result<ContextualEmpoweredUpdate, Error> {
    contextual_empowered_update_with(
        policy,
        sigma0_chol,
        batch,
        config,
        &config.value_features,
        region,
        iteration,
    )
}

/// [`contextual_empowered_update`] with a user-supplied map for the baseline's features ψ.
pub fn contextual_empowered_update_with(
    policy: &LinearGaussianPolicy,
    sigma0_chol: &DMatrix<f64>,
    batch: &ContextualBatch<'_>,
    config: &ContextualEmpoweredConfig,
    value_features: &dyn FeatureMap,
    region: &BoxRegion,
    iteration: usize,
) -> Result<ContextualEmpoweredUpdate, Error> {
    update(
        policy,
        sigma0_chol,
        batch,
        config,
        value_features,
        region,
        (iteration, config.beta),
    )
}

/// The update, with a diversity target's search for β started from `beta_start` (reward
/// units; [`ContextualEmpoweredSkills`] passes the last update's β).
fn update(
    policy: &LinearGaussianPolicy,
    sigma0_chol: &DMatrix<f64>,
    batch: &ContextualBatch<'_>,
    config: &ContextualEmpoweredConfig,
    value_features: &dyn FeatureMap,
    region: &BoxRegion,
    (iteration, beta_start): (usize, f64),
) -> Result<ContextualEmpoweredUpdate, Error> {
    config.validate()?;
    check_sigma0(sigma0_chol, policy.dim())?;
    batch.validate(policy.dim(), policy.context_dim(), Some(region.dim()))?;
    let mut clamped = 0;
    let outcomes: Vec<Vec<f64>> = batch
        .outcomes
        .iter()
        .map(|o| {
            let mut o = o.clone();
            if region.clamp(&mut o) {
                clamped += 1;
            }
            o
        })
        .collect();
    let (r, s) = standardize(batch.rewards);
    let (psi, dropped) = standardized_value_features(value_features, batch.contexts);
    let (n, d) = (batch.thetas.len(), policy.dim());
    config.budget.check(
        &config.update_cost(region.dim(), n, d, psi.ncols())?,
        &config.describe(region.dim(), n, d),
    )?;
    let quad = Quadrature::for_region(region, &config.quadrature, iteration as u32);
    let cell = quad.resolution.iter().cloned().fold(0.0, f64::max);
    let features = match &config.features.pinned {
        Some(p) => {
            check_len(
                "pinned outcome centres' dimension",
                region.dim(),
                p.outcome.dim(),
            )?;
            check_len(
                "pinned context centres' dimension",
                policy.context_dim(),
                p.context_scale.len(),
            )?;
            p.clone()
        }
        None => draw_features(
            &outcomes,
            batch.contexts,
            &config.features,
            config.features.min_width_cells * cell,
            config.seed,
            iteration,
        )?,
    };
    let phi = features.matrix(&outcomes, batch.contexts);
    let nodes = quad.feature_matrix(&features.outcome);
    let log_w = vec![quad.log_weight; nodes.nrows()];
    let kappa = features.context_matrix(batch.contexts);
    let hessian_nodes = hessian_subset(quad.grid_shape().as_deref(), nodes.nrows(), HESSIAN_NODES);
    let opts = solver_options(
        config.max_iterations,
        config.nu_bound,
        config.feature_tolerance,
    );
    let eta0 = solve_reps(&r, config.epsilon, &opts).eta;
    let target = config.target_entropy_on(region)?;
    let term = OutcomeTerm {
        phi: &phi,
        nodes: &nodes,
        log_w: &log_w,
        kappa: &kappa,
        hessian_nodes: hessian_nodes.as_deref(),
    };
    // Without a target the dual keeps its outcome term at every β, as it always has; the
    // search's β = 0 candidate is exactly contextual REPS.
    let solve = |beta_s: f64| {
        solve_at_beta(
            term,
            (beta_s, target.is_none() || beta_s > 0.0),
            (&r, &psi, eta0),
            &quad,
            &outcomes,
            &features,
            config,
            &opts,
        )
    };
    let mut report = UpdateReport::blank("contextual_empowered", iteration, policy.entropy());
    // Under a target: the model of the outcome mean it measures around, and why the batch
    // cannot measure it, if it cannot.
    let measure = target.map(|h| {
        let mean_model = mean_regressors(batch.contexts);
        let n_failed = batch.failed.iter().filter(|&&f| f).count();
        let dof = residual_dof(&mean_model, batch.failed);
        (h, unmeasurable(dof, region.dim(), n_failed, n), mean_model)
    });
    let (sol, refined, beta) = match measure {
        None => {
            let (sol, refined) = solve(config.beta / s);
            (sol, refined, config.beta)
        }
        Some((h, Some(note), mean_model)) => {
            let (sol, refined) = solve(0.0);
            let w = target_weights(&sol.weights, batch.failed);
            let reading = conditional_entropy_on(&outcomes, &mean_model, &w);
            report.notes.push(note);
            report.target = Some(unmeasured_report(h, reading, region.dim()));
            (sol, refined, 0.0)
        }
        Some((h, None, mean_model)) => {
            // Pooled, the spread within the contexts overstates their mean entropy when the
            // clouds turn from context to context; the batch's own gap corrects it. The
            // population gap is ≥ 0 (Jensen), so a negative estimate is noise, and it may not
            // make the measure more lenient than the pooled one.
            let gap = per_context_entropy_gap(&outcomes, batch.contexts, batch.failed)
                .map(|g| g.max(0.0));
            let entropy = |w: &[f64]| {
                conditional_entropy_on(&outcomes, &mean_model, &target_weights(w, batch.failed))
                    - gap.unwrap_or(0.0)
            };
            let reps = {
                let (sol, refined) = solve(0.0);
                Evaluation {
                    beta_s: 0.0,
                    entropy: entropy(&sol.weights),
                    converged: sol.status == SolverStatus::Converged,
                    solution: (sol, refined),
                }
            };
            let reps_entropy = reps.entropy;
            let (chosen, evaluations, reached) =
                search(h, beta_start / s, &config.target_search, reps, |beta_s| {
                    let (sol, refined) = solve(beta_s);
                    let e = entropy(&sol.weights);
                    if !e.is_finite() {
                        return Err(Error::Numerical(format!(
                            "the reweighted conditional outcome entropy at β = {} is not finite",
                            crate::error::short(beta_s * s)
                        )));
                    }
                    Ok(Evaluation {
                        beta_s,
                        entropy: e,
                        converged: sol.status == SolverStatus::Converged,
                        solution: (sol, refined),
                    })
                })?;
            let t = TargetReport {
                beta: chosen.beta_s * s,
                target_entropy: h,
                achieved_entropy: chosen.entropy,
                reps_entropy,
                reached,
                evaluations,
                per_context_gap: gap,
                measured: true,
            };
            report.notes.extend(not_reached_note(&t));
            let beta = t.beta;
            report.target = Some(t);
            let (sol, refined) = chosen.solution;
            (sol, refined, beta)
        }
    };
    report.quadrature_refined = refined;
    report.epsilon = config.epsilon;
    report.matching = Some("exact".into());
    report.clamped_outcomes = clamped;
    if clamped > 0 {
        report.notes.push(format!(
            "{clamped} outcome(s) lay outside the outcome region and were clamped onto it"
        ));
    }
    if dropped > 0 {
        report.notes.push(format!(
            "{dropped} value feature(s) were constant on the batch and dropped"
        ));
    }
    report_solution(&mut report, &sol, s);
    report.mu = sol.nu.iter().map(|v| v * beta).collect();
    // β = 0 under a target is contextual REPS's solve, which matches no features.
    report.feature_residual = (beta > 0.0 || target.is_none()).then_some(sol.feature_residual);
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
    Ok(ContextualEmpoweredUpdate {
        policy: new,
        report,
        features,
    })
}

/// Contextual Empowered Skills behind the contextual ask/tell.
///
/// ```
/// use empowered::contextual::{ContextualBatch, ContextualEmpoweredConfig, ContextualEmpoweredSkills, ContextualSearchAlgorithm, LinearGaussianPolicy};
/// use empowered::{BoxRegion, Gaussian};
/// let q = LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0, 0.0], 0.1).unwrap(), 1).unwrap();
/// let region = BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap();
/// let mut es = ContextualEmpoweredSkills::new(q, region, ContextualEmpoweredConfig::default()).unwrap();
/// let contexts: Vec<Vec<f64>> = (0..30).map(|i| vec![(i % 5) as f64]).collect();
/// let thetas = es.ask(&contexts).unwrap();
/// let rewards: Vec<f64> = thetas.iter().map(|t| -t[0] * t[0]).collect();
/// let report = es.tell(&ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &thetas)).unwrap();
/// assert_eq!(report.algorithm, "contextual_empowered");
/// ```
#[derive(Debug, Clone)]
pub struct ContextualEmpoweredSkills {
    config: ContextualEmpoweredConfig,
    region: BoxRegion,
    policy: LinearGaussianPolicy,
    sigma0_chol: DMatrix<f64>,
    value_features: Arc<dyn FeatureMap>,
    iteration: usize,
    last_features: Option<JointFeatures>,
    /// The last update's β under a diversity target, the next search's warm start.
    last_beta: Option<f64>,
}

impl ContextualEmpoweredSkills {
    /// Starts from `initial` (its covariance becomes Σ₀ of the covariance floor) on a
    /// continuous outcome region.
    pub fn new(
        initial: LinearGaussianPolicy,
        region: BoxRegion,
        config: ContextualEmpoweredConfig,
    ) -> Result<Self, Error> {
        config.validate()?;
        initial
            .noise
            .check_reference_condition("the initial policy")?;
        config.target_entropy_on(&region)?;
        let sigma0_chol = initial.noise.cholesky_factor().clone();
        Ok(ContextualEmpoweredSkills {
            value_features: Arc::new(config.value_features),
            config,
            region,
            policy: initial,
            sigma0_chol,
            iteration: 0,
            last_features: None,
            last_beta: None,
        })
    }

    /// Uses a user-supplied map for the baseline's features ψ instead of the config's.
    pub fn with_value_features(mut self, map: Arc<dyn FeatureMap>) -> Self {
        self.value_features = map;
        self
    }

    /// The hyper-parameters.
    pub fn config(&self) -> &ContextualEmpoweredConfig {
        &self.config
    }

    /// The joint features of the last update.
    pub fn last_features(&self) -> Option<&JointFeatures> {
        self.last_features.as_ref()
    }
}

/// The serialised form of [`ContextualEmpoweredSkills`] (see the `state` module's notes).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContextualEmpoweredState {
    config: ContextualEmpoweredConfig,
    region: BoxRegion,
    core: CoreState,
    /// The diversity target's last β, the next search's start (absent without a target).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    last_beta: Option<f64>,
}

/// Serialises the whole state but `last_features`; fails for a user-supplied feature map.
impl Serialize for ContextualEmpoweredSkills {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let core = CoreState::new(
            &self.policy,
            &self.sigma0_chol,
            self.value_features.as_ref(),
            self.iteration,
        )
        .map_err(serde::ser::Error::custom)?;
        ContextualEmpoweredState {
            config: self.config.clone(),
            region: self.region.clone(),
            core,
            last_beta: self.last_beta,
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for ContextualEmpoweredSkills {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let state = ContextualEmpoweredState::deserialize(d)?;
        let restore = || -> Result<Self, Error> {
            state.config.validate()?;
            let iteration = state.core.iteration;
            let (policy, sigma0_chol, value_features) = state.core.restore()?;
            Ok(ContextualEmpoweredSkills {
                config: state.config,
                region: state.region,
                policy,
                sigma0_chol,
                value_features,
                iteration,
                last_features: None,
                last_beta: state.last_beta,
            })
        };
        restore().map_err(serde::de::Error::custom)
    }
}

impl ContextualSearchAlgorithm for ContextualEmpoweredSkills {
    fn name(&self) -> &'static str {
        "contextual_empowered"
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
        let up = update(
            &self.policy,
            &self.sigma0_chol,
            batch,
            &self.config,
            self.value_features.as_ref(),
            &self.region,
            (self.iteration, self.last_beta.unwrap_or(self.config.beta)),
        )?;
        // β = 0 (an inactive target) says nothing about the scale the next search needs.
        if let Some(t) = up.report.target.as_ref().filter(|t| t.beta > 0.0) {
            self.last_beta = Some(t.beta);
        }
        self.policy = up.policy;
        self.last_features = Some(up.features);
        self.iteration += 1;
        Ok(up.report)
    }
}
