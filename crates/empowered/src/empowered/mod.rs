//! Empowered Skills (thesis ch. 3–4): REPS plus the entropy of chosen outcomes.
//!
//! The update maximises J(π) + β·H_O(π) subject to KL(π ‖ q) ≤ ε. For continuous
//! outcomes the outcome density is the maximum-entropy density p̂(o) ∝ exp(−μ·φ(o)/β)
//! whose RBF feature expectations match those of the reweighted samples; for finite
//! outcomes the features are one-hot and the match is exact (thesis 3.2). The sample
//! weights are w_i ∝ exp((r_i + μ·φ(o_i))/η): μ·φ acts as an intrinsic reward for rare
//! outcomes. See [`crate::dual`] for the dual and its solver.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::algorithm::{Batch, GaussianSearch, SearchAlgorithm, SolverStatus, UpdateReport};
use crate::budget::CostModel;
use crate::dual::{solve_reps, DualSolution, EmpoweredDual, NodeFeatures, SolverOptions};
use crate::error::{check_finite, check_len, Error};
use crate::gaussian::Gaussian;
use crate::outcome::{median, OutcomeSpace, Quadrature, RbfFeatures};
use crate::reps::{refit, standardize};
use crate::rng::{domain, stream};

mod config;
pub mod target;

pub use config::{EmpoweredConfig, FeatureConfig, Matching};

/// The feature matrices of one update: Φ (N×k), the node features (M nodes), ln w (M),
/// and what was clamped.
struct FeatureSetup {
    phi: DMatrix<f64>,
    g: NodeFeatures,
    log_w: Vec<f64>,
    clamped: usize,
    features: Option<RbfFeatures>,
    /// The grid and the clamped outcomes, for a refined re-solve (continuous outcomes).
    quadrature: Option<(Quadrature, Vec<Vec<f64>>)>,
}

fn setup_features(
    outcomes: &[Vec<f64>],
    space: &OutcomeSpace,
    config: &EmpoweredConfig,
    iteration: usize,
) -> Result<FeatureSetup, Error> {
    match space {
        OutcomeSpace::Continuous(region) => {
            let mut clamped = 0;
            let inside: Vec<Vec<f64>> = outcomes
                .iter()
                .map(|o| {
                    let mut o = o.clone();
                    if region.clamp(&mut o) {
                        clamped += 1;
                    }
                    o
                })
                .collect();
            let quad = Quadrature::for_region(region, &config.quadrature, iteration as u32);
            let cell = quad.resolution.iter().cloned().fold(0.0, f64::max);
            let min_width = config.features.min_width_cells * cell;
            let features = match (&config.features.centers, &config.features.widths) {
                (Some(c), Some(w)) => RbfFeatures::new(c.clone(), w.clone())?,
                (Some(c), None) => {
                    for (i, ci) in c.iter().enumerate() {
                        check_len(&format!("features.centers[{i}]"), region.dim(), ci.len())?;
                    }
                    let widths = c
                        .iter()
                        .map(|ci| {
                            let mut d2: Vec<f64> = inside
                                .iter()
                                .map(|o| o.iter().zip(ci).map(|(a, b)| (a - b).powi(2)).sum())
                                .collect();
                            median(&mut d2)
                                .sqrt()
                                .max(min_width)
                                .max(crate::outcome::WIDTH_RANGE.0)
                        })
                        .collect();
                    RbfFeatures::new(c.clone(), widths)?
                }
                _ => RbfFeatures::from_outcomes(
                    &inside,
                    config.features.count,
                    min_width.max(crate::outcome::WIDTH_RANGE.0),
                    &mut stream(config.seed, &[domain::TELL, iteration as u64]),
                )?,
            };
            if features.dim() != region.dim() {
                return Err(Error::InvalidInput(format!(
                    "the RBF centres have dimension {}, the outcome region {}",
                    features.dim(),
                    region.dim()
                )));
            }
            let phi = features.matrix(&inside);
            let g = quad.node_features(&features);
            let log_w = vec![quad.log_weight; g.len()];
            Ok(FeatureSetup {
                phi,
                g,
                log_w,
                clamped,
                features: Some(features),
                quadrature: Some((quad, inside)),
            })
        }
        OutcomeSpace::Finite { categories } => {
            let c = *categories;
            if c < 2 {
                return Err(Error::param(
                    "categories",
                    c as f64,
                    "a finite outcome space needs at least 2 categories",
                ));
            }
            // Checked sizes: a wrapped product would under-allocate the matrices below.
            let too_large = || {
                Error::param(
                    "categories",
                    c as f64,
                    "the one-hot feature matrices' sizes overflow",
                )
            };
            outcomes.len().checked_mul(c).ok_or_else(too_large)?;
            c.checked_mul(c)
                .and_then(|cc| cc.checked_mul(8))
                .ok_or_else(too_large)?;
            let mut phi = DMatrix::zeros(outcomes.len(), c);
            for (i, o) in outcomes.iter().enumerate() {
                let v = o[0];
                if v.fract() != 0.0 || v < 0.0 || v >= c as f64 {
                    return Err(Error::InvalidInput(format!(
                        "outcome {i} is {}, but finite outcomes are category indices 0..{c}",
                        crate::error::short(v)
                    )));
                }
                phi[(i, v as usize)] = 1.0;
            }
            Ok(FeatureSetup {
                phi,
                g: NodeFeatures::Dense(DMatrix::identity(c, c)),
                log_w: vec![0.0; c],
                clamped: 0,
                features: None,
                quadrature: None,
            })
        }
    }
}

/// The dual solved again on the grid refined around the outcomes
/// ([`Quadrature::refined_around`]), when the coarse grid's solve did not converge;
/// `None` when there is no grid to refine.
///
/// On the reaching and table-tennis reproductions at the smallest β, half or more of the
/// coarse solves ended at the ν bound or at the iteration limit: the reweighted outcomes
/// spread over a fraction of a grid cell. Re-solved this way, nearly all of them converge
/// (the statuses are in the reproductions' table notes and `ARCHITECTURE.md`).
///
/// The refined solve estimates the outcome part of the Hessian on up to
/// [`crate::dual::REFINED_HESSIAN_NODES`] nodes (exactly, on a refined 2-D grid) rather than the
/// coarse solve's 1024: once p̂ spreads over many fine nodes a small subset slows the
/// Newton steps to a crawl. The refined solution replaces the coarse one if it converged,
/// or ended no worse; [`UpdateReport::quadrature_refined`] records that it did.
fn solve_refined(
    setup: &FeatureSetup,
    coarse: &DualSolution,
    r: &[f64],
    beta_s: f64,
    config: &EmpoweredConfig,
    opts: &SolverOptions,
) -> Option<DualSolution> {
    let (quad, inside) = setup.quadrature.as_ref()?;
    let features = setup.features.as_ref()?;
    if !(1..=3).contains(&features.dim()) {
        return None;
    }
    let refined = quad.refined_around(
        inside,
        &coarse.weights,
        config.quadrature.grid_points_per_dim,
    )?;
    let nodes = refined.node_features(features);
    let log_w = refined.node_log_weights();
    let dual = EmpoweredDual {
        r,
        phi: &setup.phi,
        nodes: &nodes,
        log_w: &log_w,
        beta: beta_s,
        epsilon: config.epsilon,
        l2: opts.l2,
    };
    let mut sol = dual.solve(coarse.eta, &opts.refined());
    // Statuses order from the best outcome to the worst.
    if sol.status > coarse.status {
        return None;
    }
    sol.notes
        .insert(0, refined_note(coarse.status, quad.len(), &refined));
    sol.iterations += coarse.iterations;
    Some(sol)
}

/// The report's note on a refined re-solve.
pub(crate) fn refined_note(
    coarse: SolverStatus,
    coarse_nodes: usize,
    refined: &Quadrature,
) -> String {
    format!(
        "the dual ended {coarse} on the {coarse_nodes}-node grid and was solved again on a grid refined around the outcomes ({} nodes, smallest cell {})",
        refined.len(),
        refined
            .resolution
            .iter()
            .map(|c| format!("{c:.2e}"))
            .collect::<Vec<_>>()
            .join(" × ")
    )
}

/// The fixed-β solve of one update: REPS's solution at β = 0, otherwise the Empowered
/// Skills dual from REPS's η (and its refined re-solve when it did not converge). Returns
/// the solution and whether it came from the refined grid.
fn solve_at_beta(
    setup: &FeatureSetup,
    reps: &DualSolution,
    r: &[f64],
    beta_s: f64,
    config: &EmpoweredConfig,
    opts: &SolverOptions,
) -> (DualSolution, bool) {
    if beta_s == 0.0 {
        // β = 0 removes the outcome term: the update is exactly REPS.
        let mut sol = reps.clone();
        sol.nu = vec![0.0; setup.phi.ncols()];
        return (sol, false);
    }
    let dual = EmpoweredDual {
        r,
        phi: &setup.phi,
        nodes: &setup.g,
        log_w: &setup.log_w,
        beta: beta_s,
        epsilon: config.epsilon,
        l2: opts.l2,
    };
    let mut sol = dual.solve(reps.eta, opts);
    let mut refined = false;
    if sol.status != SolverStatus::Converged && config.quadrature.refine {
        if let Some(fine) = solve_refined(setup, &sol, r, beta_s, config, opts) {
            sol = fine;
            refined = true;
        }
    }
    sol.iterations += reps.iterations;
    (sol, refined)
}

/// The result of [`empowered_update`]: the new distribution, the report, and the RBF
/// features that were used (continuous outcomes only).
#[derive(Debug, Clone)]
pub struct EmpoweredUpdate {
    /// The fitted search distribution.
    pub distribution: Gaussian,
    /// What the update did.
    pub report: UpdateReport,
    /// The RBF features of this update.
    pub features: Option<RbfFeatures>,
}

/// One Empowered Skills update of `dist` from a batch with outcomes (the offline entry point).
///
/// ```
/// use empowered::{empowered_update, Batch, EmpoweredConfig, Gaussian};
/// use empowered::outcome::{BoxRegion, OutcomeSpace};
/// let q = Gaussian::isotropic(vec![0.0, 0.0], 0.25).unwrap();
/// let thetas = empowered::sample_population(&q, 50, 1, 0);
/// let rewards: Vec<f64> = thetas.iter().map(|t| -(t[0] * t[0] + t[1] * t[1])).collect();
/// let space = OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap());
/// let cfg = EmpoweredConfig { beta: 1.0, ..Default::default() };
/// let up = empowered_update(&q, &Batch::with_outcomes(&thetas, &rewards, &thetas), &cfg, &space, 0).unwrap();
/// assert!(up.report.kl <= cfg.epsilon * (1.0 + 1e-9));
/// assert!(up.report.feature_residual.unwrap() < 1e-6);
/// ```
pub fn empowered_update(
    dist: &Gaussian,
    batch: &Batch<'_>,
    config: &EmpoweredConfig,
    space: &OutcomeSpace,
    iteration: usize,
) -> Result<EmpoweredUpdate, Error> {
    empowered_update_with_reference(dist, dist, batch, config, space, iteration)
}

/// The update with signed outcome groups (`docs/mixture.md`, "The inverse term"): the
/// groups with β < 0 add |β|·ln p̂(o_g) to the rewards (the tangent lower bound of −|β|·H
/// at the batch's outcome density), and the dual's entropy term is that of the group
/// with β > 0 (none: β = 0, REPS on the augmented rewards).
fn grouped_update(
    dist: &Gaussian,
    reference: &Gaussian,
    batch: &Batch<'_>,
    config: &EmpoweredConfig,
    space: &OutcomeSpace,
    iteration: usize,
    groups: &crate::outcome::OutcomeGroups,
) -> Result<EmpoweredUpdate, Error> {
    let OutcomeSpace::Continuous(region) = space else {
        return Err(Error::InvalidInput(
            "outcome_groups need a continuous outcome space".into(),
        ));
    };
    let sub_space = groups.spreading_space(space)?;
    let bonus = groups.concentration_bonus(batch.outcomes, region)?;
    let rewards: Vec<f64> = batch
        .rewards
        .iter()
        .zip(&bonus)
        .map(|(r, b)| r + b)
        .collect();
    let outcomes = groups.project(batch.outcomes);
    let inner = EmpoweredConfig {
        beta: groups.spreading().map_or(0.0, |(b, _)| b),
        outcome_groups: None,
        ..config.clone()
    };
    let sub = Batch::with_outcomes(batch.thetas, &rewards, &outcomes).with_failures(batch.failed);
    let mut up =
        empowered_update_with_reference(dist, reference, &sub, &inner, &sub_space, iteration)?;
    let spread = bonus.iter().fold(0.0_f64, |m, b| m.max(b.abs()));
    up.report.notes.push(format!(
        "outcome groups {:?} with β {:?}: entropy term on {:?}, concentration bonus up to {spread:.3} in reward units",
        groups.groups,
        groups.betas,
        groups.spreading().map(|(_, c)| c.to_vec()),
    ));
    Ok(up)
}

/// [`empowered_update`] with the covariance floor measured against `reference` (the
/// initial policy, in [`EmpoweredSkills`]) instead of `dist`; see
/// [`CovarianceFloor`](crate::gaussian::CovarianceFloor).
pub fn empowered_update_with_reference(
    dist: &Gaussian,
    reference: &Gaussian,
    batch: &Batch<'_>,
    config: &EmpoweredConfig,
    space: &OutcomeSpace,
    iteration: usize,
) -> Result<EmpoweredUpdate, Error> {
    update(
        dist,
        reference,
        batch,
        config,
        space,
        iteration,
        config.beta,
    )
}

/// The update, with a diversity target's search for β started from `beta_start` (reward
/// units; [`EmpoweredSkills`] and the mixture pass the last update's β).
pub(crate) fn update(
    dist: &Gaussian,
    reference: &Gaussian,
    batch: &Batch<'_>,
    config: &EmpoweredConfig,
    space: &OutcomeSpace,
    iteration: usize,
    beta_start: f64,
) -> Result<EmpoweredUpdate, Error> {
    config.validate()?;
    batch.validate(dist.dim(), 2, Some(space.outcome_dim()))?;
    for o in batch.outcomes {
        check_finite("outcome", o)?;
    }
    if let Some(groups) = &config.outcome_groups {
        return grouped_update(dist, reference, batch, config, space, iteration, groups);
    }
    let (n, d) = (batch.thetas.len(), dist.dim());
    config.budget.check(
        &config.update_cost(space, n, d)?,
        &config.describe(space, n, d),
    )?;
    let (r, s) = standardize(batch.rewards);
    let opts = SolverOptions {
        max_iterations: config.max_iterations,
        nu_bound: config.nu_bound,
        l2: match config.matching {
            Matching::Exact => 0.0,
            Matching::L2 { lambda } => lambda,
        },
        ..SolverOptions::default()
    };
    let reps = solve_reps(&r, config.epsilon, &opts);
    let setup = setup_features(batch.outcomes, space, config, iteration)?;
    let mut report = UpdateReport::blank("empowered", iteration, dist.entropy());
    report.epsilon = config.epsilon;
    report.matching = Some(config.matching.label());
    report.clamped_outcomes = setup.clamped;
    if setup.clamped > 0 {
        report.notes.push(format!(
            "{} outcome(s) lay outside the outcome region and were clamped onto it",
            setup.clamped
        ));
    }
    let target = config.target_entropy_on(space)?;
    let (sol, beta) = match target {
        None => {
            let (sol, refined) = solve_at_beta(&setup, &reps, &r, config.beta / s, config, &opts);
            report.quadrature_refined = refined;
            (sol, config.beta)
        }
        Some(h) => {
            let (sol, refined, t, note) = target::solve_for_target(
                &setup,
                batch.outcomes,
                batch.failed,
                &reps,
                (&r, s),
                h,
                beta_start,
                config,
                space,
                &opts,
            )?;
            report.quadrature_refined = refined;
            report.notes.extend(note);
            let beta = t.beta;
            report.target = Some(t);
            (sol, beta)
        }
    };
    // Residual in feature units. The joint solve reports it at its solution; with β = 0
    // (plain REPS weights, ν = 0, p̂ uniform) it tells how far REPS is from matching.
    let residual = if beta > 0.0 {
        sol.feature_residual
    } else {
        let w = nalgebra::DVector::from_column_slice(&sol.weights);
        let phi_w = setup.phi.transpose() * &w;
        let b: Vec<f64> = setup
            .g
            .dot_nu(&sol.nu)
            .iter()
            .zip(&setup.log_w)
            .map(|(g, l)| l - g)
            .collect();
        let lse = crate::dual::log_sum_exp(&b);
        let p: Vec<f64> = b.iter().map(|v| (v - lse).exp()).collect();
        let g_p = nalgebra::DVector::from_vec(setup.g.expected(&p));
        (phi_w - g_p).amax()
    };
    report.eta = Some(sol.eta * s);
    report.mu = sol.nu.iter().map(|v| v * beta).collect();
    report.kl = sol.kl;
    report.feature_residual = Some(residual);
    report.solver_iterations = sol.iterations;
    report.solver_status = sol.status;
    report.notes.extend(sol.notes);
    let new = refit(
        dist,
        reference,
        batch.thetas,
        &sol.weights,
        &config.covariance_floor,
        &mut report,
    )?;
    Ok(EmpoweredUpdate {
        distribution: new,
        report,
        features: setup.features,
    })
}

/// Empowered Skills behind ask/tell.
///
/// ```
/// use empowered::{Batch, EmpoweredConfig, EmpoweredSkills, Gaussian, SearchAlgorithm};
/// use empowered::outcome::{BoxRegion, OutcomeSpace};
/// let space = OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap());
/// let cfg = EmpoweredConfig { beta: 0.5, ..Default::default() };
/// let mut es = EmpoweredSkills::new(Gaussian::isotropic(vec![0.0; 2], 0.1).unwrap(), space, cfg).unwrap();
/// let thetas = es.ask();
/// let rewards: Vec<f64> = thetas.iter().map(|t| -t[0] * t[0]).collect();
/// let report = es.tell(&Batch::with_outcomes(&thetas, &rewards, &thetas)).unwrap();
/// assert_eq!(report.algorithm, "empowered");
/// ```
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EmpoweredSkills {
    config: EmpoweredConfig,
    space: OutcomeSpace,
    #[serde(flatten)]
    state: GaussianSearch,
    last_features: Option<RbfFeatures>,
    /// The last update's β under a diversity target, the next search's warm start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    last_beta: Option<f64>,
}

impl EmpoweredSkills {
    /// Starts from `initial` on an outcome space with validated hyper-parameters.
    pub fn new(
        initial: Gaussian,
        space: OutcomeSpace,
        config: EmpoweredConfig,
    ) -> Result<Self, Error> {
        config.validate()?;
        initial.check_reference_condition("the initial distribution")?;
        config.target_entropy_on(&space)?;
        if let OutcomeSpace::Finite { categories } = space {
            if categories < 2 {
                return Err(Error::param(
                    "categories",
                    categories as f64,
                    "a finite outcome space needs at least 2 categories",
                ));
            }
        }
        if let Some(g) = &config.outcome_groups {
            g.spreading_space(&space)?;
        }
        let (n, d) = (config.population_size, initial.dim());
        config.budget.check(
            &config.update_cost(&space, n, d)?,
            &config.describe(&space, n, d),
        )?;
        Ok(EmpoweredSkills {
            config,
            space,
            state: GaussianSearch::new(initial),
            last_features: None,
            last_beta: None,
        })
    }

    /// The hyper-parameters.
    pub fn config(&self) -> &EmpoweredConfig {
        &self.config
    }

    /// The outcome space.
    pub fn outcome_space(&self) -> &OutcomeSpace {
        &self.space
    }

    /// The RBF features of the last update.
    pub fn last_features(&self) -> Option<&RbfFeatures> {
        self.last_features.as_ref()
    }
}

impl SearchAlgorithm for EmpoweredSkills {
    fn name(&self) -> &'static str {
        "empowered"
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
        let up = update(
            self.state.distribution(),
            self.state.reference(),
            batch,
            &self.config,
            &self.space,
            self.state.iteration(),
            self.last_beta.unwrap_or(self.config.beta),
        )?;
        self.state.advance(Some(up.distribution));
        self.last_features = up.features;
        // β = 0 (an inactive target) says nothing about the scale the next search needs.
        if let Some(t) = up.report.target.as_ref().filter(|t| t.beta > 0.0) {
            self.last_beta = Some(t.beta);
        }
        Ok(up.report)
    }
}
