//! The task interface: parameters in, reward + outcome (+ optional trace) out.
//!
//! A task knows nothing of the learning algorithm that proposes its parameters. Any
//! simulator (or a real robot behind a thin adapter) can implement [`Task`], and the
//! experiment runner in `empowered-experiments` drives it in parallel.

use serde::{Deserialize, Serialize};

/// An axis-aligned box in outcome space, declared by the task.
///
/// The Empowered Skills update integrates over this region, so it must contain the
/// outcomes the task can produce (outcomes outside are clamped by the algorithm and counted).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutcomeRegion {
    /// Lower corner, one entry per outcome dimension.
    pub lower: Vec<f64>,
    /// Upper corner, one entry per outcome dimension.
    pub upper: Vec<f64>,
}

/// What one rollout returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// The scalar return the learner maximises. Always finite.
    pub reward: f64,
    /// The outcome whose entropy Empowered Skills seeks. Always finite, `outcome_dim` long.
    pub outcome: Vec<f64>,
    /// Why the rollout went wrong, if it did (a miss, a non-finite simulation, ...).
    /// The reward then holds the task's documented failure reward.
    pub failure: Option<String>,
}

/// A robot-learning task: a black-box function from a parameter vector to a [`Rollout`].
///
/// Implementations must be deterministic given `(theta, seed)`: all randomness of a
/// rollout (sensor or ball-gun noise, say) comes from `seed`, which the runner derives
/// from the experiment seed, the iteration and the sample index.
pub trait Task: Send + Sync {
    /// What [`Task::rollout_with_trace`] records for figures (arm postures, ball paths, ...).
    type Trace: Clone + Send + Serialize;

    /// A short machine name, such as `"reaching"`.
    fn name(&self) -> &str;
    /// Length of the parameter vector θ.
    fn parameter_dim(&self) -> usize;
    /// Length of the outcome vector.
    fn outcome_dim(&self) -> usize;
    /// The bounded region of outcome space the task declares.
    fn outcome_region(&self) -> OutcomeRegion;
    /// Mean of the initial search distribution.
    fn initial_mean(&self) -> Vec<f64>;
    /// Per-parameter standard deviations of the (diagonal) initial search distribution.
    fn initial_std(&self) -> Vec<f64>;
    /// Runs one rollout. Errors are reserved for bad input (wrong length, non-finite θ);
    /// a physically failed rollout is an `Ok` with `failure` set.
    fn rollout(&self, theta: &[f64], seed: u64) -> Result<Rollout, TaskError>;
    /// Runs one rollout and records its trace.
    fn rollout_with_trace(
        &self,
        theta: &[f64],
        seed: u64,
    ) -> Result<(Rollout, Self::Trace), TaskError>;
}

/// Errors of the task crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TaskError {
    /// The parameter vector has the wrong length.
    #[error("parameter vector has length {got}, but the task `{task}` takes {expected}")]
    ParameterLength {
        /// Task name.
        task: String,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A parameter is NaN or infinite.
    #[error("parameter {index} is not finite ({value}); every entry of θ must be a finite number")]
    NonFiniteParameter {
        /// Index of the offending entry.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A configuration value is invalid.
    #[error("invalid task configuration: {0}")]
    InvalidConfig(String),
}

/// Checks length and finiteness of θ; every task calls this first.
pub fn check_theta(task: &str, expected: usize, theta: &[f64]) -> Result<(), TaskError> {
    if theta.len() != expected {
        return Err(TaskError::ParameterLength {
            task: task.to_string(),
            expected,
            got: theta.len(),
        });
    }
    if let Some((index, &value)) = theta.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(TaskError::NonFiniteParameter { index, value });
    }
    Ok(())
}
