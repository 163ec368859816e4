//! The hyper-parameters of Empowered Skills and the cost model of its update.

use serde::{Deserialize, Serialize};

use crate::budget::{grid_nodes, Budget, Cost, CostModel};
use crate::dual::{REFINED_HESSIAN_NODES, REFINED_ITERATION_FACTOR};
use crate::error::Error;
use crate::gaussian::CovarianceFloor;
use crate::outcome::{
    refined_axis_len, OutcomeGroups, OutcomeSpace, QuadratureConfig, RbfFeatures,
};
use crate::reps::{check_beta, check_epsilon, check_population};

use super::target::{check_target_for_space, resolve_target, TargetSearch};

/// How the RBF features are chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureConfig {
    /// Number of centres k drawn from the iteration's outcomes (default 20, thesis 4.2.2).
    pub count: usize,
    /// Pinned centres (then `count` is ignored).
    pub centers: Option<Vec<Vec<f64>>>,
    /// Pinned widths w_i, one per pinned centre; without them the median rule is used.
    pub widths: Option<Vec<f64>>,
    /// Smallest width, as a multiple of the quadrature's cell size (default 1), so that
    /// the grid resolves every feature even when outcomes collapse.
    pub min_width_cells: f64,
}

impl Default for FeatureConfig {
    fn default() -> Self {
        FeatureConfig {
            count: 20,
            centers: None,
            widths: None,
            min_width_cells: 1.0,
        }
    }
}

/// Feature matching: exact (the thesis algorithm) or an opt-in ℓ2 relaxation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Matching {
    /// Exact matching Σ w̃_i φ(o_i) = E_p̂\[φ\] (thesis).
    #[default]
    Exact,
    /// Adds β'·λ/2·‖ν‖² to the dual: soft constraints with penalty 1/λ.
    L2 {
        /// The relaxation strength λ > 0.
        lambda: f64,
    },
}

impl Matching {
    pub(crate) fn label(&self) -> String {
        match self {
            Matching::Exact => "exact".into(),
            Matching::L2 { lambda } => format!("l2({lambda})"),
        }
    }
}

/// Hyper-parameters of Empowered Skills.
///
/// ```
/// use empowered::EmpoweredConfig;
/// let c: EmpoweredConfig = serde_json::from_str(r#"{"beta": 2.0, "epsilon": 0.5}"#).unwrap();
/// assert_eq!(c.features.count, 20);
/// assert_eq!(c.quadrature.grid_points_per_dim, 64);
/// c.validate().unwrap();
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EmpoweredConfig {
    /// KL bound ε (> 0).
    pub epsilon: f64,
    /// Outcome-entropy weight β (≥ 0), in reward units. β = 0 is exactly REPS. With a
    /// diversity target (`target_outcome_entropy` or `target_outcome_std`) β is found in
    /// every update, and this value is only the first update's starting guess.
    pub beta: f64,
    /// A diversity target in nats: every update maximises the reward subject to the
    /// reweighted outcomes' entropy (of a Gaussian fitted robustly to them, see
    /// [`weighted_outcome_entropy`](crate::empowered::target::weighted_outcome_entropy))
    /// being at least this, with β as the constraint's multiplier (see
    /// [`crate::empowered::target`]). Excludes `target_outcome_std`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_outcome_entropy: Option<f64>,
    /// A diversity target as one spread σ_j per outcome dimension, in outcome units,
    /// converted to the entropy Σ_j ln(σ_j·√(2πe)) of a Gaussian with those spreads.
    /// Continuous outcomes only; excludes `target_outcome_entropy`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_outcome_std: Option<Vec<f64>>,
    /// The per-update search for β under a target.
    #[serde(default, skip_serializing_if = "TargetSearch::is_default")]
    pub target_search: TargetSearch,
    /// Samples per iteration N (≥ 2).
    pub population_size: usize,
    /// Seed of the sampling and centre-drawing streams.
    pub seed: u64,
    /// RBF features.
    pub features: FeatureConfig,
    /// Quadrature of the outcome integral.
    pub quadrature: QuadratureConfig,
    /// Exact or relaxed matching.
    pub matching: Matching,
    /// Bound on |ν| with μ = β'ν in standardised units (default 1e6).
    ///
    /// Exact matching of a batch whose weights concentrate on a few samples (small β, or
    /// late in a run) asks p̂ to be as concentrated as those samples, which takes |ν| of
    /// 10⁴–10⁶. The earlier default 1000 cut such duals off: on the reaching task at
    /// β = 100, 62 % of updates ended at the bound and the outcome entropy was capped
    /// (−11.4 nats over 2 trials, against −5.7 with 1e5 and −3.2 with 1e6, where 67 % of
    /// the updates converge and 5 % still end at the bound).
    pub nu_bound: f64,
    /// Dual-solver iteration limit.
    pub max_iterations: usize,
    /// Covariance floor of the fit.
    pub covariance_floor: CovarianceFloor,
    /// Memory and work limits, checked before an update allocates.
    pub budget: Budget,
    /// Outcome groups with signed β (the inverse diversity term,
    /// [`OutcomeGroups`]); when set, they replace `beta`: the group with β > 0 is the
    /// entropy term, the groups with β < 0 enter as their tangent lower bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outcome_groups: Option<OutcomeGroups>,
}

impl Default for EmpoweredConfig {
    fn default() -> Self {
        EmpoweredConfig {
            epsilon: 0.5,
            beta: 1.0,
            target_outcome_entropy: None,
            target_outcome_std: None,
            target_search: TargetSearch::default(),
            population_size: 50,
            seed: 0,
            features: FeatureConfig::default(),
            quadrature: QuadratureConfig::default(),
            matching: Matching::Exact,
            nu_bound: 1e6,
            max_iterations: 100,
            covariance_floor: CovarianceFloor::default(),
            budget: Budget::default(),
            outcome_groups: None,
        }
    }
}

impl EmpoweredConfig {
    /// The outcome space the dual integrates over: with outcome groups, that of the group
    /// with β > 0.
    pub fn dual_space(&self, space: &OutcomeSpace) -> Result<OutcomeSpace, Error> {
        match &self.outcome_groups {
            None => Ok(space.clone()),
            Some(g) => g.spreading_space(space),
        }
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), Error> {
        check_epsilon(self.epsilon)?;
        check_beta(self.beta)?;
        self.target_entropy()?;
        self.target_search.validate()?;
        check_population(self.population_size)?;
        self.quadrature.validate()?;
        self.covariance_floor.validate()?;
        if self.features.count == 0 && self.features.centers.is_none() {
            return Err(Error::param(
                "features.count",
                0.0,
                "at least one RBF feature is needed",
            ));
        }
        if let Some(c) = &self.features.centers {
            if c.is_empty() {
                return Err(Error::InvalidInput("features.centers is empty".into()));
            }
            if let Some(w) = &self.features.widths {
                RbfFeatures::new(c.clone(), w.clone())?;
            }
        } else if self.features.widths.is_some() {
            return Err(Error::InvalidInput(
                "features.widths needs features.centers: pin both, or neither".into(),
            ));
        }
        if !(self.features.min_width_cells.is_finite() && self.features.min_width_cells >= 0.0) {
            return Err(Error::param(
                "features.min_width_cells",
                self.features.min_width_cells,
                "must be ≥ 0",
            ));
        }
        if let Matching::L2 { lambda } = self.matching {
            if !(lambda.is_finite() && lambda > 0.0) {
                return Err(Error::param(
                    "matching.l2.lambda",
                    lambda,
                    "must be a finite number > 0",
                ));
            }
        }
        if !(self.nu_bound.is_finite() && self.nu_bound > 0.0) {
            return Err(Error::param("nu_bound", self.nu_bound, "must be > 0"));
        }
        if self.max_iterations == 0 {
            return Err(Error::param("max_iterations", 0.0, "must be at least 1"));
        }
        if let Some(g) = &self.outcome_groups {
            // Against the outcome dimension when the space is known (update and new).
            let largest = g.groups.iter().flatten().max().map_or(0, |c| c + 1);
            g.validate(largest)?;
        }
        self.budget.validate()
    }
}

impl EmpoweredConfig {
    /// The diversity target in nats (`None` for a fixed β), checked for range but not
    /// against an outcome space (that is [`EmpoweredConfig::target_entropy_on`]).
    pub fn target_entropy(&self) -> Result<Option<f64>, Error> {
        resolve_target(
            self.target_outcome_entropy,
            self.target_outcome_std.as_deref(),
        )
    }

    /// The diversity target in nats on `space`, refused when no outcome distribution on
    /// it can meet it (see [`check_target_for_space`]).
    pub fn target_entropy_on(&self, space: &OutcomeSpace) -> Result<Option<f64>, Error> {
        let target = self.target_entropy()?;
        if let Some(h) = target {
            check_target_for_space(h, self.target_outcome_std.as_deref(), space)?;
        }
        Ok(target)
    }
}

impl CostModel for EmpoweredConfig {
    /// The feature matrices Φ (N×k) and the node features, the vectors over the M nodes,
    /// the (k+1)² Hessian and its Cholesky factor, all solver iterations, the weighted fit
    /// (N·d², d³) and, if [`QuadratureConfig::refine`] is on, the refined re-solve's worst
    /// case.
    /// Under a diversity target this is the cost of one fixed-β solve: the search runs
    /// at most `target_search.max_evaluations + 1` of them (at most 201, checked), one
    /// after the other on the same matrices, so the memory is the same and the budget
    /// bounds each solve's work.
    fn update_cost(&self, space: &OutcomeSpace, n: usize, d: usize) -> Result<Cost, Error> {
        plain_update_cost(&self.dual_space(space)?, self, n, d)
    }

    fn describe(&self, space: &OutcomeSpace, n: usize, d: usize) -> String {
        match self.dual_space(space) {
            Ok(s) => plain_describe(&s, self, n, d),
            Err(_) => plain_describe(space, self, n, d),
        }
    }
}

/// The number of quadrature nodes of a continuous space, refused if it overflows.
fn node_count(space: &OutcomeSpace, quadrature: &QuadratureConfig) -> Result<usize, Error> {
    match space {
        OutcomeSpace::Finite { categories } => Ok(*categories),
        OutcomeSpace::Continuous(b) if b.dim() <= 3 => {
            grid_nodes(quadrature.grid_points_per_dim, b.dim())
        }
        OutcomeSpace::Continuous(_) => Ok(quadrature.sobol_points),
    }
}

fn plain_update_cost(
    space: &OutcomeSpace,
    config: &EmpoweredConfig,
    n: usize,
    d: usize,
) -> Result<Cost, Error> {
    let m = node_count(space, &config.quadrature)? as f64;
    let (k, node_words) = match space {
        OutcomeSpace::Finite { categories } => {
            let c = *categories as f64;
            // One-hot features on the identity: k = c and a dense c×c Gᵀ.
            (c, c * c)
        }
        OutcomeSpace::Continuous(b) => {
            let k = match &config.features.centers {
                Some(c) => c.len(),
                None => config.features.count.min(n),
            } as f64;
            let dim = b.dim() as f64;
            let words = if (2..=3).contains(&b.dim()) {
                // Per-coordinate factors only.
                dim * config.quadrature.grid_points_per_dim as f64 * k
            } else if b.dim() == 1 {
                m * k
            } else {
                // Sobol points and the dense Gᵀ.
                m * dim + m * k
            };
            (k, words)
        }
    };
    let nf = n as f64;
    let df = d as f64;
    let sub = m.min(1024.0);
    // b, p, the significant-node list and a few more vectors over the nodes.
    let memory = Cost::words(
        nf * k
            + node_words
            + 6.0 * m
            + 4.0 * (k + 1.0).powi(2)
            + nf * (k + 1.0)
            + sub * k
            + nf * df
            + 4.0 * df * df,
    );
    // Per iteration: up to 3 evaluations of G·ν and E_p̂[φ] (2·M·k each), the exponentials
    // over the nodes, the Hessian on the node subset and the Newton solve.
    let per_iteration =
        3.0 * (4.0 * m * k + 30.0 * m + 4.0 * nf * k) + 2.0 * sub * k * k + (k + 1.0).powi(3);
    let iterations = config.max_iterations as f64 + 1.0;
    let fit = nf * df * df + 2.0 * df * df * df;
    let refined = match space {
        OutcomeSpace::Continuous(b) if config.quadrature.refine && b.dim() <= 3 => {
            refined_cost(b.dim(), config, k, nf)
        }
        _ => Cost::default(),
    };
    Ok(memory
        + refined
        + Cost {
            bytes: 0.0,
            flops: iterations * per_iteration + fit,
        })
}

/// The worst case of the re-solve on a refined grid ([`crate::QuadratureConfig::refine`]),
/// which runs while the coarse grid's setup is still held: at most n + the axis cap + 2
/// cells per axis (about 4× the coarse nodes), the Hessian on up to 2^15 nodes, and 3×
/// the iterations.
fn refined_cost(dim: usize, config: &EmpoweredConfig, k: f64, nf: f64) -> Cost {
    let n = config.quadrature.grid_points_per_dim;
    let axis = refined_axis_len(n, dim) as f64;
    let m = axis.powi(dim as i32);
    let sub = m.min(REFINED_HESSIAN_NODES as f64);
    let node_words = if dim == 1 {
        m * k
    } else {
        dim as f64 * axis * k
    };
    let per_iteration =
        3.0 * (4.0 * m * k + 30.0 * m + 4.0 * nf * k) + 2.0 * sub * k * k + (k + 1.0).powi(3);
    let iterations = (REFINED_ITERATION_FACTOR * config.max_iterations) as f64 + 1.0;
    Cost::words(node_words + 7.0 * m + sub * k)
        + Cost {
            bytes: 0.0,
            flops: iterations * per_iteration,
        }
}

fn plain_describe(space: &OutcomeSpace, config: &EmpoweredConfig, n: usize, d: usize) -> String {
    match space {
        OutcomeSpace::Finite { categories } => {
            format!("categories = {categories} (with {n} samples of dimension {d})")
        }
        OutcomeSpace::Continuous(b) => {
            let k = match &config.features.centers {
                Some(c) => format!("{} pinned features", c.len()),
                None => format!("feature_count = {}", config.features.count),
            };
            let nodes = if b.dim() <= 3 {
                format!(
                    "grid_points_per_dim = {} in {} dimension(s)",
                    config.quadrature.grid_points_per_dim,
                    b.dim()
                )
            } else {
                format!("sobol_points = {}", config.quadrature.sobol_points)
            };
            format!("{nodes} with {k} (and {n} samples of dimension {d})")
        }
    }
}
