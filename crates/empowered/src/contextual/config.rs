//! The configuration of contextual Empowered Skills, its validation and its cost model.

use serde::{Deserialize, Serialize};

use super::features::JointFeatureConfig;
use super::reps::check_tolerance;
use super::{ContextFeatures, FitRegularizer};
use crate::budget::{grid_nodes, Budget, Cost};
use crate::dual::REFINED_ITERATION_FACTOR;
use crate::empowered::target::{check_target_for_space, resolve_target, TargetSearch};
use crate::error::Error;
use crate::outcome::OutcomeSpace;
use crate::outcome::{refined_axis_len, BoxRegion, QuadratureConfig};
use crate::reps::{check_beta, check_epsilon};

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
    /// Weight β (≥ 0) of the expected conditional outcome entropy, in reward units. With
    /// a diversity target it is only the first update's starting guess.
    pub beta: f64,
    /// A diversity target in nats on E_c\[H(O | c)\] of the reweighted batch (measured as
    /// [`conditional_outcome_entropy`](super::target::conditional_outcome_entropy)); β becomes the constraint's multiplier.
    /// Excludes `target_outcome_std`. Roll each context out several times in a batch (the
    /// measure then takes the pooled spread within the repeated contexts, less the batch's
    /// [`per_context_entropy_gap`](super::target::per_context_entropy_gap)): with one rollout per
    /// context it is taken around a mean linear in c, and where the outcome mean bends
    /// with the context it reads the bend as spread, so the policy ends narrower than asked
    /// (0.3 and 1.2 cm for 5 and 6 cm targets in `docs/reproductions/contextual.md`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_outcome_entropy: Option<f64>,
    /// The same target as one spread σ_j per outcome dimension within a context, in
    /// outcome units, converted to Σ_j ln(σ_j·√(2πe)).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_outcome_std: Option<Vec<f64>>,
    /// The per-update search for β under a target.
    #[serde(skip_serializing_if = "TargetSearch::is_default")]
    pub target_search: TargetSearch,
    /// Seed of the sampling and centre-drawing streams.
    pub seed: u64,
    /// Joint features.
    pub features: JointFeatureConfig,
    /// Quadrature of each context's outcome integral (default 32 points per dimension:
    /// there are N integrals, one per context of the batch).
    pub quadrature: QuadratureConfig,
    /// Bound on |ν| with μ = β'ν in standardised units (default 1e6, as
    /// [`crate::EmpoweredConfig::nu_bound`]).
    ///
    /// Exact matching of weights concentrated on a few samples asks for conditional
    /// outcome densities as narrow as those samples, |ν| of 10⁴–10⁶. With the earlier
    /// default 1000, 77 % of the updates of contextual Empowered Skills at β = 100 on
    /// reaching ended at the bound, and a refined grid cannot help a dual that is cut off.
    pub nu_bound: f64,
    /// Dual-solver iteration limit.
    pub max_iterations: usize,
    /// Solver tolerance on the feature and context-moment residuals.
    pub feature_tolerance: f64,
    /// Features ψ(c) of the baseline (default quadratic).
    pub value_features: ContextFeatures,
    /// The fit's regulariser.
    pub regularizer: FitRegularizer,
    /// Memory and work limits, checked before an update allocates
    /// ([`ContextualEmpoweredConfig::update_cost`]).
    pub budget: Budget,
}

impl Default for ContextualEmpoweredConfig {
    fn default() -> Self {
        ContextualEmpoweredConfig {
            epsilon: 0.5,
            beta: 1.0,
            target_outcome_entropy: None,
            target_outcome_std: None,
            target_search: TargetSearch::default(),
            seed: 0,
            features: JointFeatureConfig::default(),
            quadrature: QuadratureConfig {
                grid_points_per_dim: 32,
                ..QuadratureConfig::default()
            },
            nu_bound: 1e6,
            max_iterations: 100,
            feature_tolerance: 1e-5,
            value_features: ContextFeatures::Quadratic,
            regularizer: FitRegularizer::default(),
            budget: Budget::default(),
        }
    }
}

impl ContextualEmpoweredConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), Error> {
        check_epsilon(self.epsilon)?;
        check_beta(self.beta)?;
        self.target_entropy()?;
        self.target_search.validate()?;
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
        let scale = self.features.context_width_scale;
        if !(scale.is_finite() && scale > 0.0) {
            return Err(Error::param(
                "features.context_width_scale",
                scale,
                "must be a finite number > 0",
            ));
        }
        if !(self.nu_bound.is_finite() && self.nu_bound > 0.0) {
            return Err(Error::param("nu_bound", self.nu_bound, "must be > 0"));
        }
        if self.max_iterations == 0 {
            return Err(Error::param("max_iterations", 0.0, "must be at least 1"));
        }
        check_tolerance(self.feature_tolerance)?;
        self.budget.validate()
    }

    /// The estimated worst-case memory and work of one update with `n` samples (and as
    /// many contexts) of dimension `d`, `p` value features, on a region of dimension
    /// `region_dim`: Φ, the dense node features and their transpose, p̂ of every context
    /// on the nodes, the Hessian of the (1 + p + k) multipliers, every solver iteration
    /// (per-context Hessians on the node subset, for the first solve and its
    /// continuation on the same grid) and, if [`QuadratureConfig::refine`] is
    /// on, the worst case of the re-solve on a refined grid, which runs while the coarse
    /// grid's matrices are still held.
    ///
    /// ```
    /// use empowered::contextual::ContextualEmpoweredConfig;
    /// use empowered::Budget;
    /// let cfg = ContextualEmpoweredConfig::default();
    /// let cost = cfg.update_cost(2, 50, 30, 5).unwrap();
    /// assert!(cfg.budget.check(&cost, &cfg.describe(2, 50, 30)).is_ok());
    /// let huge = ContextualEmpoweredConfig { quadrature: empowered::QuadratureConfig { grid_points_per_dim: 4096, ..cfg.quadrature }, ..cfg.clone() };
    /// let e = huge.budget.check(&huge.update_cost(2, 50, 30, 5).unwrap(), &huge.describe(2, 50, 30));
    /// assert!(e.unwrap_err().to_string().contains("grid_points_per_dim = 4096"));
    /// ```
    pub fn update_cost(
        &self,
        region_dim: usize,
        n: usize,
        d: usize,
        p: usize,
    ) -> Result<Cost, Error> {
        let m = if region_dim <= 3 {
            grid_nodes(self.quadrature.grid_points_per_dim, region_dim)?
        } else {
            self.quadrature.sobol_points
        } as f64;
        let k = match &self.features.pinned {
            Some(f) => f.len(),
            None => self.features.count.min(n),
        } as f64;
        let (nf, df, pf) = (n as f64, d as f64, p as f64);
        let dim = 1.0 + pf + k;
        let sub = m.min(HESSIAN_NODES as f64);
        let memory = Cost::words(
            2.0 * nf * k
                + 2.0 * m * k
                + 2.0 * m * nf
                + 3.0 * k * nf
                + k * sub
                + 4.0 * dim * dim
                + nf * dim
                + nf * pf
                + nf * df
                + 4.0 * df * df,
        );
        // The first solve and, if it runs out of iterations, its continuation on the same
        // grid with [`REFINED_ITERATION_FACTOR`] times the limit.
        let iterations = ((1 + REFINED_ITERATION_FACTOR) * self.max_iterations) as f64 + 2.0;
        let fit = nf * (df + pf) * (df + pf) + 2.0 * df * df * df;
        let refined = if self.quadrature.refine && region_dim <= 3 {
            let axis = refined_axis_len(self.quadrature.grid_points_per_dim, region_dim) as f64;
            let m_r = axis.powi(region_dim as i32);
            let sub_r = m_r.min(REFINED_HESSIAN_NODES as f64);
            let iterations_r = (REFINED_ITERATION_FACTOR * self.max_iterations) as f64 + 1.0;
            Cost::words(2.0 * m_r * k + 2.0 * m_r * nf + m_r + k * sub_r)
                + Cost {
                    bytes: 0.0,
                    flops: iterations_r * contextual_iteration_flops(m_r, sub_r, k, nf, pf),
                }
        } else {
            Cost::default()
        };
        // Under a diversity target this is one fixed-β solve's cost: the search runs at
        // most `target_search.max_evaluations + 1` (≤ 201) of them one after the other on
        // the same matrices, and the budget bounds each.
        Ok(memory
            + refined
            + Cost {
                bytes: 0.0,
                flops: iterations * contextual_iteration_flops(m, sub, k, nf, pf) + fit,
            })
    }

    /// Names the parameters that set the size of an update, for [`Budget::check`].
    pub fn describe(&self, region_dim: usize, n: usize, d: usize) -> String {
        let k = match &self.features.pinned {
            Some(f) => format!("{} pinned features", f.len()),
            None => format!("features.count = {}", self.features.count),
        };
        let nodes = if region_dim <= 3 {
            format!(
                "grid_points_per_dim = {} in {region_dim} dimension(s)",
                self.quadrature.grid_points_per_dim
            )
        } else {
            format!("sobol_points = {}", self.quadrature.sobol_points)
        };
        format!("{nodes} with {k} (and {n} contexts and samples of dimension {d})")
    }
}

/// The work of one contextual solver iteration on `m` nodes (a Hessian subset of `sub`
/// per context), `k` features, `n` contexts and `p` value features: up to 3 evaluations
/// of the M×k·k×J logits and moments products and the exponentials over the nodes of
/// every context, the per-context Hessians, the sample part of the Hessian and the
/// Newton solve.
pub(super) fn contextual_iteration_flops(m: f64, sub: f64, k: f64, n: f64, p: f64) -> f64 {
    let dim = 1.0 + p + k;
    3.0 * (4.0 * m * k * n + 30.0 * m * n + m * k + 4.0 * n * (k + p))
        + 2.0 * sub * k * k * n
        + n * dim * dim
        + dim * dim * dim
}

/// About this many nodes per context estimate the outcome part of the dual's Hessian.
pub(super) const HESSIAN_NODES: usize = 256;

/// The same on a grid refined around the outcomes (a re-solve,
/// [`crate::QuadratureConfig::refine`]): p̂_j then spreads over many fine nodes, and the
/// coarse grid's 256 slowed the Newton steps.
pub(crate) const REFINED_HESSIAN_NODES: usize = 1024;

impl ContextualEmpoweredConfig {
    /// The diversity target in nats (`None` for a fixed β), range-checked.
    pub fn target_entropy(&self) -> Result<Option<f64>, Error> {
        resolve_target(
            self.target_outcome_entropy,
            self.target_outcome_std.as_deref(),
        )
    }

    /// The diversity target on `region`, refused when no conditional outcome density on
    /// the box can meet it (the bound of
    /// [`max_outcome_entropy`](crate::empowered::target::max_outcome_entropy) holds for
    /// every context's conditional, so for their mean).
    pub fn target_entropy_on(&self, region: &BoxRegion) -> Result<Option<f64>, Error> {
        let target = self.target_entropy()?;
        if let Some(h) = target {
            check_target_for_space(
                h,
                self.target_outcome_std.as_deref(),
                &OutcomeSpace::Continuous(region.clone()),
            )?;
        }
        Ok(target)
    }
}
