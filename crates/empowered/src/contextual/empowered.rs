//! Contextual Empowered Skills: contextual REPS plus β·E_c\[H(O | c)\], the expected
//! conditional outcome entropy, with feature matching over joint features of outcome and
//! context (docs/contextual.md §2).

use std::sync::Arc;

use nalgebra::DMatrix;
use rand::seq::index::sample as sample_indices;
use serde::{Deserialize, Serialize};

use super::dual::{ContextualDual, OutcomeTerm};
use super::reps::{
    check_sigma0, check_tolerance, report_solution, solver_options, standardized_value_features,
};
use super::{
    fit_conditional, reference_from_chol, report_fit, ContextFeatures, ContextualBatch,
    ContextualSearchAlgorithm, FeatureMap, FitRegularizer, LinearGaussianPolicy,
};
use crate::algorithm::UpdateReport;
use crate::dual::solve_reps;
use crate::error::{check_finite, check_len, Error};
use crate::outcome::{BoxRegion, Quadrature, QuadratureConfig, RbfFeatures};
use crate::reps::{check_epsilon, standardize};
use crate::rng::{domain, stream};

/// How the joint features φ_l(o, c) = φ^O_l(o)·κ_l(c) are chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointFeatureConfig {
    /// Number of centres k, drawn as (outcome, context) pairs of the batch (default 20).
    pub count: usize,
    /// Pinned features (then `count` is ignored); context widths are in context units.
    pub pinned: Option<JointFeatures>,
    /// Smallest outcome width, in quadrature cells (default 1).
    pub min_width_cells: f64,
    /// Smallest context width, in units of the batch's context standard deviation
    /// (default 0.05).
    pub min_context_width: f64,
}

impl Default for JointFeatureConfig {
    fn default() -> Self {
        JointFeatureConfig {
            count: 20,
            pinned: None,
            min_width_cells: 1.0,
            min_context_width: 0.05,
        }
    }
}

/// Joint outcome–context RBF features: φ_l(o, c) = φ^O_l(o) · κ_l(c) with
/// κ_l(c) = exp(−Σ_j ((c_j − z_lj)/s_j)² / (2 u_l²)).
///
/// ```
/// use empowered::contextual::JointFeatures;
/// use empowered::RbfFeatures;
/// let f = JointFeatures::new(
///     RbfFeatures::new(vec![vec![0.0]], vec![1.0]).unwrap(),
///     vec![vec![1.0, 2.0]], vec![0.5], vec![1.0, 1.0],
/// ).unwrap();
/// assert_eq!(f.context_factor(0, &[1.0, 2.0]), 1.0);
/// assert!(f.context_factor(0, &[2.0, 2.0]) < 0.2);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointFeatures {
    /// The outcome RBFs φ^O (the thesis's features).
    pub outcome: RbfFeatures,
    /// Context centres z_l.
    pub context_centers: Vec<Vec<f64>>,
    /// Context widths u_l (in units of `context_scale`).
    pub context_widths: Vec<f64>,
    /// Per-coordinate context scale s_j.
    pub context_scale: Vec<f64>,
}

impl JointFeatures {
    /// Checks shapes, finiteness and positivity.
    pub fn new(
        outcome: RbfFeatures,
        context_centers: Vec<Vec<f64>>,
        context_widths: Vec<f64>,
        context_scale: Vec<f64>,
    ) -> Result<Self, Error> {
        let f = JointFeatures {
            outcome,
            context_centers,
            context_widths,
            context_scale,
        };
        f.validate()?;
        Ok(f)
    }

    fn validate(&self) -> Result<(), Error> {
        let k = self.outcome.len();
        check_len("context_centers", k, self.context_centers.len())?;
        check_len("context_widths", k, self.context_widths.len())?;
        let d = self.context_scale.len();
        for (i, c) in self.context_centers.iter().enumerate() {
            check_len(&format!("context centre {i}"), d, c.len())?;
            check_finite(&format!("context centre {i}"), c)?;
        }
        for (name, v) in [
            ("context_widths", &self.context_widths),
            ("context_scale", &self.context_scale),
        ] {
            if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(Error::InvalidInput(format!(
                    "{name}[{i}] is {}; it must be positive and finite",
                    v[i]
                )));
            }
        }
        Ok(())
    }

    /// Number of features k.
    pub fn len(&self) -> usize {
        self.outcome.len()
    }

    /// Whether there are no features.
    pub fn is_empty(&self) -> bool {
        self.outcome.is_empty()
    }

    /// κ_l(c).
    pub fn context_factor(&self, l: usize, c: &[f64]) -> f64 {
        let z = &self.context_centers[l];
        let u = self.context_widths[l];
        let d2: f64 = c
            .iter()
            .zip(z)
            .zip(&self.context_scale)
            .map(|((a, b), s)| ((a - b) / s).powi(2))
            .sum();
        (-d2 / (2.0 * u * u)).exp()
    }

    /// κ (k×J) for the given contexts.
    pub fn context_matrix(&self, contexts: &[Vec<f64>]) -> DMatrix<f64> {
        DMatrix::from_fn(self.len(), contexts.len(), |l, j| {
            self.context_factor(l, &contexts[j])
        })
    }

    /// Φ (N×k) of outcome–context pairs.
    pub fn matrix(&self, outcomes: &[Vec<f64>], contexts: &[Vec<f64>]) -> DMatrix<f64> {
        let mut phi = self.outcome.matrix(outcomes);
        for (i, c) in contexts.iter().enumerate() {
            for l in 0..self.len() {
                phi[(i, l)] *= self.context_factor(l, c);
            }
        }
        phi
    }
}

/// Hyper-parameters of contextual Empowered Skills.
///
/// ```
/// use empowered::contextual::ContextualEmpoweredConfig;
/// let c: ContextualEmpoweredConfig = serde_json::from_str(r#"{"beta": 0.5}"#).unwrap();
/// assert_eq!(c.quadrature.grid_points_per_dim, 32);
/// c.validate().unwrap();
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContextualEmpoweredConfig {
    /// KL bound ε on the joint (> 0).
    pub epsilon: f64,
    /// Weight β (≥ 0) of the expected conditional outcome entropy, in reward units.
    pub beta: f64,
    /// Seed of the sampling and centre-drawing streams.
    pub seed: u64,
    /// Joint features.
    pub features: JointFeatureConfig,
    /// Quadrature of each context's outcome integral (default 32 points per dimension:
    /// there are N integrals, one per context of the batch).
    pub quadrature: QuadratureConfig,
    /// Bound on |ν| with μ = β'ν (default 1000).
    pub nu_bound: f64,
    /// Dual-solver iteration limit.
    pub max_iterations: usize,
    /// Solver tolerance on the feature and context-moment residuals.
    pub feature_tolerance: f64,
    /// Features ψ(c) of the baseline (default quadratic).
    pub value_features: ContextFeatures,
    /// The fit's regulariser.
    pub regularizer: FitRegularizer,
}

impl Default for ContextualEmpoweredConfig {
    fn default() -> Self {
        ContextualEmpoweredConfig {
            epsilon: 0.5,
            beta: 1.0,
            seed: 0,
            features: JointFeatureConfig::default(),
            quadrature: QuadratureConfig {
                grid_points_per_dim: 32,
                ..QuadratureConfig::default()
            },
            nu_bound: 1e3,
            max_iterations: 100,
            feature_tolerance: 1e-5,
            value_features: ContextFeatures::Quadratic,
            regularizer: FitRegularizer::default(),
        }
    }
}

impl ContextualEmpoweredConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), Error> {
        check_epsilon(self.epsilon)?;
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(Error::param(
                "beta",
                self.beta,
                "must be a finite number ≥ 0",
            ));
        }
        self.quadrature.validate()?;
        self.regularizer.validate()?;
        if self.features.count == 0 && self.features.pinned.is_none() {
            return Err(Error::param(
                "features.count",
                0.0,
                "at least one joint feature is needed",
            ));
        }
        if let Some(p) = &self.features.pinned {
            p.validate()?;
        }
        for (name, v) in [
            ("features.min_width_cells", self.features.min_width_cells),
            (
                "features.min_context_width",
                self.features.min_context_width,
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::param(name, v, "must be a finite number ≥ 0"));
            }
        }
        if !(self.nu_bound.is_finite() && self.nu_bound > 0.0) {
            return Err(Error::param("nu_bound", self.nu_bound, "must be > 0"));
        }
        if self.max_iterations == 0 {
            return Err(Error::param("max_iterations", 0.0, "must be at least 1"));
        }
        check_tolerance(self.feature_tolerance)?;
        Ok(())
    }
}

fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(|a, b| a.total_cmp(b));
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

/// The thesis's centre rule (§4.2.2) on (outcome, context) pairs: k pairs drawn without
/// replacement (duplicates merged), each width the median distance to the batch's points,
/// in outcome space and, in units of the context standard deviation, in context space.
fn draw_features(
    outcomes: &[Vec<f64>],
    contexts: &[Vec<f64>],
    config: &JointFeatureConfig,
    min_width: f64,
    seed: u64,
    iteration: usize,
) -> Result<JointFeatures, Error> {
    let n = outcomes.len();
    let d = contexts[0].len();
    let scale: Vec<f64> = (0..d)
        .map(|j| {
            let m = contexts.iter().map(|c| c[j]).sum::<f64>() / n as f64;
            let sd = (contexts.iter().map(|c| (c[j] - m).powi(2)).sum::<f64>() / n as f64).sqrt();
            if sd > 1e-12 * (1.0 + m.abs()) {
                sd
            } else {
                1.0
            }
        })
        .collect();
    let mut rng = stream(seed, &[domain::TELL, iteration as u64]);
    let picked = sample_indices(&mut rng, n, config.count.min(n));
    let mut chosen: Vec<usize> = Vec::new();
    for i in picked.iter() {
        let same = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + x.abs()))
        };
        if !chosen
            .iter()
            .any(|&e| same(&outcomes[e], &outcomes[i]) && same(&contexts[e], &contexts[i]))
        {
            chosen.push(i);
        }
    }
    let mut d2 = vec![0.0; n];
    let mut centers = Vec::new();
    let mut widths = Vec::new();
    let mut ccenters = Vec::new();
    let mut cwidths = Vec::new();
    for &i in &chosen {
        for (slot, o) in d2.iter_mut().zip(outcomes) {
            *slot = o
                .iter()
                .zip(&outcomes[i])
                .map(|(a, b)| (a - b).powi(2))
                .sum();
        }
        widths.push(median(&mut d2).sqrt().max(min_width).max(1e-300));
        for (slot, c) in d2.iter_mut().zip(contexts) {
            *slot = c
                .iter()
                .zip(&contexts[i])
                .zip(&scale)
                .map(|((a, b), s)| ((a - b) / s).powi(2))
                .sum();
        }
        cwidths.push(
            median(&mut d2)
                .sqrt()
                .max(config.min_context_width)
                .max(1e-300),
        );
        centers.push(outcomes[i].clone());
        ccenters.push(contexts[i].clone());
    }
    JointFeatures::new(RbfFeatures::new(centers, widths)?, ccenters, cwidths, scale)
}

/// About this many nodes per context estimate the outcome part of the dual's Hessian.
const HESSIAN_NODES: usize = 256;

/// The nodes of a coarser grid (every s-th value of each coordinate, the smallest common s
/// leaving at most [`HESSIAN_NODES`]) for a tensor grid, the first [`HESSIAN_NODES`] points
/// of the Sobol sequence (a low-discrepancy prefix) otherwise; `None` when all nodes fit.
fn hessian_subset(d: usize, quad: &QuadratureConfig, m: usize) -> Option<Vec<usize>> {
    if m <= HESSIAN_NODES {
        return None;
    }
    if d > 3 {
        return Some((0..HESSIAN_NODES).collect());
    }
    let n = quad.grid_points_per_dim;
    let s = (1..=n).find(|&s| n.div_ceil(s).pow(d as u32) <= HESSIAN_NODES)?;
    let mut nodes = vec![0usize];
    for _ in 0..d {
        nodes = nodes
            .iter()
            .flat_map(|&base| (0..n).step_by(s).map(move |t| base * n + t))
            .collect();
    }
    Some(nodes)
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
    let hessian_nodes = hessian_subset(region.dim(), &config.quadrature, nodes.nrows());
    let opts = solver_options(
        config.max_iterations,
        config.nu_bound,
        config.feature_tolerance,
    );
    let eta0 = solve_reps(&r, config.epsilon, &opts).eta;
    let dual = ContextualDual {
        r: &r,
        psi: &psi,
        outcome: Some(OutcomeTerm {
            phi: &phi,
            nodes: &nodes,
            log_w: &log_w,
            kappa: &kappa,
            hessian_nodes: hessian_nodes.as_deref(),
        }),
        beta: config.beta / s,
        epsilon: config.epsilon,
    };
    let sol = dual.solve(eta0, &opts);
    let mut report = UpdateReport::blank("contextual_empowered", iteration, policy.entropy());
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
    report.mu = sol.nu.iter().map(|v| v * config.beta).collect();
    report.feature_residual = Some(sol.feature_residual);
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
        let sigma0_chol = initial.noise.cholesky_factor().clone();
        Ok(ContextualEmpoweredSkills {
            value_features: Arc::new(config.value_features),
            config,
            region,
            policy: initial,
            sigma0_chol,
            iteration: 0,
            last_features: None,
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
        let up = contextual_empowered_update_with(
            &self.policy,
            &self.sigma0_chol,
            batch,
            &self.config,
            self.value_features.as_ref(),
            &self.region,
            self.iteration,
        )?;
        self.policy = up.policy;
        self.last_features = Some(up.features);
        self.iteration += 1;
        Ok(up.report)
    }
}
