//! `empowered update` for contextual batches: one contextual REPS or contextual Empowered
//! Skills update from a JSON document with `contexts` (format in
//! `docs/contextual.md`, "Offline updates"). [`is_contextual`] tells the CLI which
//! document it has.

use std::sync::Arc;

use empowered::contextual::{
    contextual_empowered_update, contextual_reps_update, ContextFeatures, ContextualBatch,
    ContextualEmpoweredConfig, ContextualRepsConfig, JointFeatureConfig, LinearGaussianPolicy,
};
use empowered::nalgebra::{DMatrix, DVector};
use empowered::{BoxRegion, QuadratureConfig, SolverStatus, UpdateReport};
use serde::{Deserialize, Serialize};

use crate::ExperimentError;

/// The linear-Gaussian policy π(θ | c) = N(a + A·φ(c), Σ) in JSON.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyIn {
    /// Offset a.
    pub offset: Vec<f64>,
    /// Gain A, one row per parameter, one column per policy feature.
    pub gain: Vec<Vec<f64>>,
    /// Covariance Σ, rows.
    pub cov: Vec<Vec<f64>>,
    /// Policy features φ: `"linear"` (default) or `"quadratic"`.
    #[serde(default)]
    pub features: ContextFeatures,
}

/// One evaluated sample.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContextualSampleIn {
    /// Parameters θ.
    pub theta: Vec<f64>,
    /// Reward r.
    pub reward: f64,
    /// Outcome o (needed by `"contextual_empowered"`).
    #[serde(default)]
    pub outcome: Option<Vec<f64>>,
}

/// The input document.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContextualUpdateInput {
    /// `"contextual_reps"` or `"contextual_empowered"`.
    pub algorithm: String,
    /// KL bound ε on the joint (default 0.5).
    #[serde(default = "default_epsilon")]
    pub epsilon: f64,
    /// Outcome-entropy weight β (contextual Empowered Skills; default 0).
    #[serde(default)]
    pub beta: Option<f64>,
    /// The policy that drew the samples.
    pub policy: PolicyIn,
    /// Σ₀ for the covariance floor (default: the policy's Σ).
    #[serde(default)]
    pub initial_cov: Option<Vec<Vec<f64>>>,
    /// One context per sample.
    pub contexts: Vec<Vec<f64>>,
    /// The evaluated samples.
    pub samples: Vec<ContextualSampleIn>,
    /// Baseline features ψ (default quadratic).
    #[serde(default = "default_value_features")]
    pub value_features: ContextFeatures,
    /// The bounded outcome region (contextual Empowered Skills).
    #[serde(default)]
    pub outcome_space: Option<crate::offline::BoxIn>,
    /// Number of joint features drawn from the batch (default 20).
    #[serde(default)]
    pub feature_count: Option<usize>,
    /// Grid resolution per outcome dimension (default 32).
    #[serde(default)]
    pub grid_points_per_dim: Option<usize>,
    /// Seed of the centre draw (default 0).
    #[serde(default)]
    pub seed: u64,
    /// Iteration index, part of the centre-draw stream (default 0).
    #[serde(default)]
    pub iteration: usize,
}

fn default_epsilon() -> f64 {
    0.5
}

fn default_value_features() -> ContextFeatures {
    ContextFeatures::Quadratic
}

/// The output document.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ContextualUpdateOutput {
    /// The updated policy.
    pub policy: PolicyIn,
    /// The lower Cholesky factor L of the updated policy covariance (Σ = L·Lᵀ), by rows.
    pub cholesky: Vec<Vec<f64>>,
    /// Normalised weights, one per sample.
    pub weights: Vec<f64>,
    /// η in reward units.
    pub eta: f64,
    /// μ in reward units (empty for contextual REPS).
    pub mu: Vec<f64>,
    /// KL of the weights to uniform (≤ ε).
    pub kl: f64,
    /// Feature-matching residual (0 for contextual REPS).
    pub feature_residual: f64,
    /// Whether the dual solve converged (a bound on ν counts as converged to the bounded
    /// optimum).
    pub converged: bool,
    /// The full update report.
    pub report: UpdateReport,
}

/// Whether a JSON document asks for a contextual update (`"algorithm"` starting with
/// `"contextual"`). Unreadable documents are not contextual; the plain parser reports them.
pub fn is_contextual(text: &str) -> bool {
    #[derive(Deserialize)]
    struct Probe {
        algorithm: Option<String>,
    }
    serde_json::from_str::<Probe>(text)
        .ok()
        .and_then(|p| p.algorithm)
        .is_some_and(|a| a.starts_with("contextual"))
}

fn bad(msg: impl Into<String>) -> ExperimentError {
    ExperimentError::UpdateInput(msg.into())
}

fn matrix(
    rows: &[Vec<f64>],
    what: &str,
    shape: (usize, usize),
) -> Result<DMatrix<f64>, ExperimentError> {
    if rows.len() != shape.0 || rows.iter().any(|r| r.len() != shape.1) {
        return Err(bad(format!(
            "{what} must be {}×{} (rows of equal length)",
            shape.0, shape.1
        )));
    }
    Ok(DMatrix::from_fn(shape.0, shape.1, |i, j| rows[i][j]))
}

/// Runs one contextual update described by a JSON document and returns the JSON answer.
///
/// ```
/// let input = r#"{"algorithm": "contextual_reps",
///   "policy": {"offset": [0.0], "gain": [[0.0]], "cov": [[1.0]]},
///   "contexts": [[0.0], [1.0], [0.5], [-1.0]],
///   "samples": [{"theta": [0.1], "reward": 1.0}, {"theta": [0.9], "reward": 0.9},
///               {"theta": [-0.3], "reward": 0.2}, {"theta": [-0.8], "reward": 0.7}]}"#;
/// let out = empowered_experiments::offline_contextual::update_json_contextual(input).unwrap();
/// assert!(out.contains("\"gain\""));
/// ```
pub fn update_json_contextual(text: &str) -> Result<String, ExperimentError> {
    let input: ContextualUpdateInput =
        serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
    let out = update_contextual(&input)?;
    serde_json::to_string_pretty(&out).map_err(|e| ExperimentError::Io(e.to_string()))
}

/// Runs one contextual update.
pub fn update_contextual(
    input: &ContextualUpdateInput,
) -> Result<ContextualUpdateOutput, ExperimentError> {
    let n = input.samples.len();
    if input.contexts.len() != n {
        return Err(bad(format!(
            "{} contexts for {n} samples: give one context per sample",
            input.contexts.len()
        )));
    }
    let dc = input.contexts.first().map_or(0, Vec::len);
    let d = input.policy.offset.len();
    let features: Arc<dyn empowered::contextual::FeatureMap> = Arc::new(input.policy.features);
    let p = empowered::contextual::FeatureMap::dim(features.as_ref(), dc);
    // Shapes are checked before any matrix is sized by them.
    let cov = matrix(&input.policy.cov, "policy.cov", (d, d))?;
    let gain = matrix(&input.policy.gain, "policy.gain", (d, p))?;
    let policy = LinearGaussianPolicy::new(
        DVector::from_vec(input.policy.offset.clone()),
        gain,
        cov.clone(),
        dc,
        features,
    )?;
    let sigma0 = match &input.initial_cov {
        Some(rows) => matrix(rows, "initial_cov", (d, d))?,
        None => cov,
    };
    let reference = empowered::Gaussian::new(DVector::zeros(d), sigma0).map_err(|e| {
        bad(format!(
            "initial_cov must be symmetric positive definite ({e})"
        ))
    })?;
    reference
        .check_reference_condition(
            "the reference covariance (`initial_cov`, or `policy.cov` without it)",
        )
        .map_err(|e| bad(e.to_string()))?;
    let l0 = reference.cholesky_factor().clone();
    let thetas: Vec<Vec<f64>> = input.samples.iter().map(|s| s.theta.clone()).collect();
    let rewards: Vec<f64> = input.samples.iter().map(|s| s.reward).collect();
    let (new, report) = match input.algorithm.as_str() {
        "contextual_reps" => {
            for (key, given) in [
                ("beta", input.beta.is_some()),
                ("outcome_space", input.outcome_space.is_some()),
                ("feature_count", input.feature_count.is_some()),
                ("grid_points_per_dim", input.grid_points_per_dim.is_some()),
            ] {
                if given {
                    return Err(bad(format!(
                        "`{key}` is only used by algorithm \"contextual_empowered\""
                    )));
                }
            }
            let cfg = ContextualRepsConfig {
                epsilon: input.epsilon,
                seed: input.seed,
                value_features: input.value_features,
                ..ContextualRepsConfig::default()
            };
            let batch = ContextualBatch::new(&input.contexts, &thetas, &rewards);
            contextual_reps_update(&policy, &l0, &batch, &cfg, input.iteration)?
        }
        "contextual_empowered" => {
            let region = input
                .outcome_space
                .as_ref()
                .ok_or_else(|| bad("\"contextual_empowered\" needs `outcome_space`"))?;
            let region = BoxRegion::new(region.lower.clone(), region.upper.clone())?;
            let outcomes: Vec<Vec<f64>> = input
                .samples
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    s.outcome
                        .clone()
                        .ok_or_else(|| bad(format!("sample {i} has no outcome")))
                })
                .collect::<Result<_, _>>()?;
            let defaults = ContextualEmpoweredConfig::default();
            let cfg = ContextualEmpoweredConfig {
                epsilon: input.epsilon,
                beta: input.beta.unwrap_or(0.0),
                seed: input.seed,
                value_features: input.value_features,
                features: JointFeatureConfig {
                    count: input.feature_count.unwrap_or(defaults.features.count),
                    ..JointFeatureConfig::default()
                },
                quadrature: QuadratureConfig {
                    grid_points_per_dim: input
                        .grid_points_per_dim
                        .unwrap_or(defaults.quadrature.grid_points_per_dim),
                    ..defaults.quadrature
                },
                ..defaults
            };
            let batch =
                ContextualBatch::with_outcomes(&input.contexts, &thetas, &rewards, &outcomes);
            let up =
                contextual_empowered_update(&policy, &l0, &batch, &cfg, &region, input.iteration)?;
            (up.policy, up.report)
        }
        other => {
            return Err(bad(format!(
                "unknown algorithm {other:?}: use \"contextual_reps\" or \"contextual_empowered\""
            )))
        }
    };
    let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| m.row(i).iter().copied().collect())
            .collect()
    };
    let cholesky = rows(&new.conditional(&vec![0.0; dc])?.cholesky_factor().clone());
    Ok(ContextualUpdateOutput {
        cholesky,
        policy: PolicyIn {
            offset: new.offset().as_slice().to_vec(),
            gain: rows(new.gain()),
            cov: rows(new.cov()),
            features: input.policy.features,
        },
        weights: report.weights.clone(),
        eta: report
            .eta
            .ok_or_else(|| ExperimentError::Io("the update reported no η".into()))?,
        mu: report.mu.clone(),
        kl: report.kl,
        feature_residual: report.feature_residual.unwrap_or(0.0),
        converged: matches!(
            report.solver_status,
            SolverStatus::Converged | SolverStatus::BoundHit
        ),
        report,
    })
}
