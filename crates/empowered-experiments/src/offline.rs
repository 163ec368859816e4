//! `empowered update`: one update from a JSON batch, for rollouts that happen elsewhere
//! (a real robot, another simulator). The format is documented in `docs/update-format.md`.

use empowered::budget::Cost;
use empowered::{
    empowered_update, reps_update, Batch, BoxRegion, Budget, EmpoweredConfig, FeatureConfig,
    Gaussian, GaussianRepr, Matching, OutcomeSpace, QuadratureConfig, RepsConfig, SolverStatus,
    UpdateReport,
};
use serde::{Deserialize, Serialize};

use crate::ExperimentError;

/// One evaluated sample.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleIn {
    /// Parameters θ.
    pub theta: Vec<f64>,
    /// Reward r.
    pub reward: f64,
    /// Outcome o (needed by `"empowered"`; a one-element category index with `categories`).
    #[serde(default)]
    pub outcome: Option<Vec<f64>>,
}

/// Pinned RBF features φ_i(o) = exp(−‖o − c_i‖²/(2·w_i²)).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeaturesIn {
    /// Centres c_i.
    pub centers: Vec<Vec<f64>>,
    /// Widths w_i; without them the median rule is used.
    #[serde(default)]
    pub widths: Option<Vec<f64>>,
}

/// The input document.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UpdateInput {
    /// `"reps"` or `"empowered"`.
    pub algorithm: String,
    /// KL bound ε (default 0.5).
    #[serde(default = "default_epsilon")]
    pub epsilon: f64,
    /// Outcome-entropy weight β (Empowered Skills only; default 0).
    #[serde(default)]
    pub beta: Option<f64>,
    /// The search distribution that drew the samples.
    pub distribution: GaussianRepr,
    /// The evaluated samples.
    pub samples: Vec<SampleIn>,
    /// The bounded outcome region (continuous outcomes).
    #[serde(default)]
    pub outcome_space: Option<BoxIn>,
    /// Finite outcomes: the number of categories (instead of `outcome_space`).
    #[serde(default)]
    pub categories: Option<usize>,
    /// Pinned features.
    #[serde(default)]
    pub features: Option<FeaturesIn>,
    /// Number of RBF centres drawn from the outcomes (default 20).
    #[serde(default)]
    pub feature_count: Option<usize>,
    /// Grid resolution per dimension (default 64).
    #[serde(default)]
    pub grid_points_per_dim: Option<usize>,
    /// Feature matching (default exact).
    #[serde(default)]
    pub matching: Option<Matching>,
    /// Seed of the centre draw (default 0).
    #[serde(default)]
    pub seed: u64,
    /// Iteration index, part of the centre-draw stream (default 0).
    #[serde(default)]
    pub iteration: usize,
}

/// The outcome box.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxIn {
    /// Lower corner.
    pub lower: Vec<f64>,
    /// Upper corner.
    pub upper: Vec<f64>,
}

fn default_epsilon() -> f64 {
    0.5
}

/// The output document.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct UpdateOutput {
    /// The updated distribution.
    pub distribution: GaussianRepr,
    /// The lower Cholesky factor L of the updated covariance (Σ = L·Lᵀ), by rows.
    pub cholesky: Vec<Vec<f64>>,
    /// Normalised weights (sum 1), one per sample.
    pub weights: Vec<f64>,
    /// η in reward units.
    pub eta: f64,
    /// μ in reward units (empty for REPS).
    pub mu: Vec<f64>,
    /// KL of the weights to uniform (≤ ε).
    pub kl: f64,
    /// Feature-matching residual (0 for REPS).
    pub feature_residual: f64,
    /// Whether the dual solve converged (false for iteration limits and fallbacks;
    /// a bound on ν counts as converged to the bounded optimum).
    pub converged: bool,
    /// The full update report.
    pub report: UpdateReport,
}

/// Runs one update described by a JSON document and returns the JSON answer, within the
/// default [`Budget`].
///
/// ```
/// let input = r#"{"algorithm": "reps", "epsilon": 0.5,
///   "distribution": {"mean": [0.0], "cov": [[1.0]]},
///   "samples": [{"theta": [0.1], "reward": 1.0}, {"theta": [-0.3], "reward": 0.2}, {"theta": [0.5], "reward": 0.7}]}"#;
/// let out = empowered_experiments::offline::update_json(input).unwrap();
/// assert!(out.contains("\"weights\""));
/// assert!(empowered_experiments::offline::update_json("{}").is_err());
/// ```
pub fn update_json(text: &str) -> Result<String, ExperimentError> {
    update_json_with(text, &Budget::default())
}

/// [`update_json`] within a given memory and work budget.
///
/// ```
/// use empowered::Budget;
/// let input = r#"{"algorithm": "empowered", "beta": 1.0, "categories": 100000,
///   "distribution": {"mean": [0.0], "cov": [[1.0]]},
///   "samples": [{"theta": [0.1], "reward": 1.0, "outcome": [0]},
///               {"theta": [-0.3], "reward": 0.2, "outcome": [1]}]}"#;
/// let e = empowered_experiments::offline::update_json_with(input, &Budget::default()).unwrap_err();
/// assert!(e.to_string().contains("categories = 100000"));
/// ```
pub fn update_json_with(text: &str, budget: &Budget) -> Result<String, ExperimentError> {
    let input: UpdateInput = serde_json::from_str(text).map_err(|e| {
        let msg = e.to_string();
        // JSON has no NaN or infinity: serde_json reports an overflowing literal such as
        // 1e400 as "number out of range", and a bare `NaN` as "expected value".
        let hint = if msg.starts_with("number out of range") {
            " (every number must be finite: NaN and ±infinity are not allowed)"
        } else {
            ""
        };
        ExperimentError::UpdateInput(format!("{msg}{hint}"))
    })?;
    let out = update_with(&input, budget)?;
    serde_json::to_string_pretty(&out).map_err(|e| ExperimentError::Io(e.to_string()))
}

/// Refuses keys that the chosen algorithm and outcome space would silently ignore.
fn check_keys(input: &UpdateInput) -> Result<(), ExperimentError> {
    let given = |key: &str, present: bool| present.then(|| key.to_string());
    let (ignored, why) = match input.algorithm.as_str() {
        "reps" => (
            [
                given("beta", input.beta.is_some()),
                given("outcome_space", input.outcome_space.is_some()),
                given("categories", input.categories.is_some()),
                given("features", input.features.is_some()),
                given("feature_count", input.feature_count.is_some()),
                given("grid_points_per_dim", input.grid_points_per_dim.is_some()),
                given("matching", input.matching.is_some()),
            ]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>(),
            "is only used by algorithm \"empowered\"",
        ),
        "empowered" if input.categories.is_some() => (
            [
                given("features", input.features.is_some()),
                given("feature_count", input.feature_count.is_some()),
                given("grid_points_per_dim", input.grid_points_per_dim.is_some()),
            ]
            .into_iter()
            .flatten()
            .collect(),
            "is only used with a continuous `outcome_space` (finite outcomes use one-hot features)",
        ),
        "empowered" if input.features.is_some() => (
            given("feature_count", input.feature_count.is_some())
                .into_iter()
                .collect(),
            "is ignored when `features` pins the centres",
        ),
        _ => (Vec::new(), ""),
    };
    match ignored.first() {
        Some(key) => Err(ExperimentError::UpdateInput(format!(
            "key `{key}` {why}; remove it"
        ))),
        None => Ok(()),
    }
}

/// The answer promises numbers: serde_json would print a NaN or an infinity as `null`.
fn check_finite_output(
    g: &Gaussian,
    rep: &UpdateReport,
    rewards: &[f64],
) -> Result<(), ExperimentError> {
    let repr = GaussianRepr::from(g.clone());
    let fields: [(&str, Vec<f64>); 11] = [
        ("distribution.mean", repr.mean),
        ("distribution.cov", repr.cov.concat()),
        ("weights", rep.weights.clone()),
        ("eta", rep.eta.into_iter().collect()),
        ("mu", rep.mu.clone()),
        ("kl", vec![rep.kl]),
        ("report.gaussian_kl", vec![rep.gaussian_kl]),
        (
            "feature_residual",
            rep.feature_residual.into_iter().collect(),
        ),
        ("report.entropy_before", vec![rep.entropy_before]),
        ("report.entropy_after", vec![rep.entropy_after]),
        (
            "report.effective_sample_size",
            rep.effective_sample_size.into_iter().collect(),
        ),
    ];
    let r_max = rewards.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    for (name, xs) in fields {
        if let Some(x) = xs.iter().find(|x| !x.is_finite()) {
            let cause = if name == "report.gaussian_kl" {
                "the updated distribution is too far from `distribution` for its KL to be \
                 a number: the samples lie extremely far from the mean in units of the \
                 covariance (were they drawn from `distribution`?)"
                    .to_string()
            } else if name.starts_with("report.entropy") {
                "the covariance's determinant is out of floating-point range: rescale θ".to_string()
            } else if r_max > 1e150 {
                format!(
                    "the rewards are too large to standardise (|r| up to {}): rescale them",
                    empowered::error::short(r_max)
                )
            } else {
                "the numbers of the input are too extreme for the update: rescale θ, the \
                 rewards or the outcome box"
                    .to_string()
            };
            return Err(ExperimentError::UpdateInput(format!(
                "the update produced a non-finite `{name}` ({x}); {cause}"
            )));
        }
    }
    Ok(())
}

/// Runs one update on a parsed input, within the default [`Budget`].
pub fn update(input: &UpdateInput) -> Result<UpdateOutput, ExperimentError> {
    update_with(input, &Budget::default())
}

/// Runs one update on a parsed input within `budget`.
pub fn update_with(input: &UpdateInput, budget: &Budget) -> Result<UpdateOutput, ExperimentError> {
    budget.validate()?;
    check_keys(input)?;
    let dist = Gaussian::try_from(input.distribution.clone()).map_err(|e| match e {
        empowered::Error::NotPositiveDefinite(why) => ExperimentError::UpdateInput(format!(
            "`distribution.cov` is not symmetric positive definite ({why}); pass a \
             symmetric matrix with positive eigenvalues"
        )),
        other => other.into(),
    })?;
    dist.check_reference_condition("`distribution`")
        .map_err(|e| ExperimentError::UpdateInput(e.to_string()))?;
    let (n, d) = (input.samples.len(), dist.dim());
    // The weighted fit's cost bounds a REPS update; Empowered Skills adds its own below.
    let fit = Cost::words(n as f64 * d as f64 + 4.0 * (d as f64).powi(2))
        + Cost {
            bytes: 0.0,
            flops: n as f64 * (d as f64).powi(2) + 2.0 * (d as f64).powi(3),
        };
    budget.check(
        &fit,
        &format!("the weighted fit of {n} samples of dimension {d}"),
    )?;
    let thetas: Vec<Vec<f64>> = input.samples.iter().map(|s| s.theta.clone()).collect();
    let rewards: Vec<f64> = input.samples.iter().map(|s| s.reward).collect();
    let report = match input.algorithm.as_str() {
        "reps" => {
            let cfg = RepsConfig {
                epsilon: input.epsilon,
                population_size: input.samples.len().max(2),
                seed: input.seed,
                ..RepsConfig::default()
            };
            let (g, rep) =
                reps_update(&dist, &Batch::new(&thetas, &rewards), &cfg, input.iteration)?;
            (g, rep)
        }
        "empowered" => {
            let space = match (&input.outcome_space, input.categories) {
                (Some(b), None) => {
                    OutcomeSpace::Continuous(BoxRegion::new(b.lower.clone(), b.upper.clone())?)
                }
                (None, Some(c)) => OutcomeSpace::Finite { categories: c },
                (Some(_), Some(_)) => return Err(ExperimentError::UpdateInput(
                    "give either `outcome_space` (continuous) or `categories` (finite), not both"
                        .into(),
                )),
                (None, None) => return Err(ExperimentError::UpdateInput(
                    "algorithm \"empowered\" needs `outcome_space` {lower, upper} or `categories`"
                        .into(),
                )),
            };
            let outcomes: Vec<Vec<f64>> = input
                .samples
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    s.outcome.clone().ok_or_else(|| {
                        ExperimentError::UpdateInput(format!("samples[{i}] has no `outcome`"))
                    })
                })
                .collect::<Result<_, _>>()?;
            let mut features = FeatureConfig::default();
            if let Some(k) = input.feature_count {
                features.count = k;
            }
            if let Some(f) = &input.features {
                features.centers = Some(f.centers.clone());
                features.widths = f.widths.clone();
            }
            let mut quadrature = QuadratureConfig::default();
            if let Some(n) = input.grid_points_per_dim {
                quadrature.grid_points_per_dim = n;
            }
            let cfg = EmpoweredConfig {
                epsilon: input.epsilon,
                beta: input.beta.unwrap_or(0.0),
                population_size: input.samples.len().max(2),
                seed: input.seed,
                features,
                quadrature,
                matching: input.matching.unwrap_or_default(),
                budget: *budget,
                ..EmpoweredConfig::default()
            };
            let up = empowered_update(
                &dist,
                &Batch::with_outcomes(&thetas, &rewards, &outcomes),
                &cfg,
                &space,
                input.iteration,
            )?;
            (up.distribution, up.report)
        }
        other => {
            return Err(ExperimentError::UpdateInput(format!(
                "algorithm = {other:?}: the offline update knows \"reps\" and \"empowered\""
            )))
        }
    };
    let (g, rep) = report;
    check_finite_output(&g, &rep, &rewards)?;
    Ok(UpdateOutput {
        cholesky: g.cholesky_rows(),
        distribution: GaussianRepr::from(g),
        weights: rep.weights.clone(),
        eta: rep.eta.unwrap_or(0.0),
        mu: rep.mu.clone(),
        kl: rep.kl,
        feature_residual: rep.feature_residual.unwrap_or(0.0),
        converged: matches!(
            rep.solver_status,
            SolverStatus::Converged | SolverStatus::BoundHit
        ),
        report: rep,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reps_input() -> UpdateInput {
        serde_json::from_str(
            r#"{"algorithm": "reps", "distribution": {"mean": [0.0], "cov": [[1.0]]},
                "samples": [{"theta": [0.1], "reward": 1.0}, {"theta": [-0.3], "reward": 0.2},
                            {"theta": [0.5], "reward": 0.7}]}"#,
        )
        .unwrap()
    }

    #[test]
    fn non_finite_rewards_are_refused_through_the_rust_api() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut input = reps_input();
            input.samples[1].reward = bad;
            let e = update(&input).unwrap_err().to_string();
            assert!(e.contains("finite"), "{e}");
        }
    }

    #[test]
    fn empowered_only_keys_are_refused_with_reps() {
        let mut input = reps_input();
        input.beta = Some(1.0);
        let e = update(&input).unwrap_err().to_string();
        assert!(e.contains("`beta`") && e.contains("empowered"), "{e}");
        let mut input = reps_input();
        input.grid_points_per_dim = Some(8);
        let e = update(&input).unwrap_err().to_string();
        assert!(e.contains("`grid_points_per_dim`"), "{e}");
        assert!(update(&reps_input()).is_ok());
    }

    #[test]
    fn feature_count_is_refused_next_to_pinned_features() {
        let mut input = reps_input();
        input.algorithm = "empowered".into();
        input.outcome_space = Some(BoxIn {
            lower: vec![-1.0],
            upper: vec![1.0],
        });
        for (s, o) in input.samples.iter_mut().zip([-0.5, 0.0, 0.5]) {
            s.outcome = Some(vec![o]);
        }
        input.features = Some(FeaturesIn {
            centers: vec![vec![-0.5], vec![0.5]],
            widths: None,
        });
        assert!(update(&input).is_ok());
        input.feature_count = Some(4);
        let e = update(&input).unwrap_err().to_string();
        assert!(e.contains("`feature_count`") && e.contains("pins"), "{e}");
    }

    #[test]
    fn overflowing_numbers_get_a_hint() {
        let text = r#"{"algorithm": "reps", "distribution": {"mean": [0.0], "cov": [[1.0]]},
            "samples": [{"theta": [0.1], "reward": 1e400}, {"theta": [0.2], "reward": 0.0}]}"#;
        let e = update_json(text).unwrap_err().to_string();
        assert!(
            e.contains("number out of range") && e.contains("finite"),
            "{e}"
        );
    }
}
