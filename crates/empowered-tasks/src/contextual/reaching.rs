//! Contextual reaching: the thesis's 5-link arm (§5.1) with the target drawn from a box.
//!
//! Context: the target (x, y); outcome: the middle joint p₂, as in the thesis.
//!
//! ```
//! use empowered_tasks::contextual::{ContextualReaching, ContextualReachingConfig, ContextualTask};
//! let task = ContextualReaching::new(ContextualReachingConfig::default()).unwrap();
//! let r = task.rollout(&task.initial_mean(), &[4.0, 1.0], 0).unwrap();
//! assert_eq!(r.outcome.len(), 2);
//! assert!(task.rollout(&task.initial_mean(), &[40.0, 1.0], 0).is_err()); // outside the box
//! ```

use serde::{Deserialize, Serialize};

use super::{check_context, ContextRegion, ContextualTask};
use crate::reaching::{ReachingConfig, ReachingTask, ReachingTrace};
use crate::task::{OutcomeRegion, Rollout, Task, TaskError};

/// Configuration: the reaching task and the box targets are drawn from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContextualReachingConfig {
    /// The arm, controller, reward and initial distribution (its `target` is unused).
    pub reaching: ReachingConfig,
    /// Lower corner of the target box (3.5, 0.5): *choice*, a 1 m square around the
    /// thesis's target (4, 1).
    pub target_lower: [f64; 2],
    /// Upper corner of the target box (4.5, 1.5).
    pub target_upper: [f64; 2],
}

impl Default for ContextualReachingConfig {
    fn default() -> Self {
        ContextualReachingConfig {
            reaching: ReachingConfig::default(),
            target_lower: [3.5, 0.5],
            target_upper: [4.5, 1.5],
        }
    }
}

/// The contextual reaching task.
#[derive(Debug, Clone)]
pub struct ContextualReaching {
    task: ReachingTask,
    region: ContextRegion,
}

impl ContextualReaching {
    /// Validates the configuration.
    pub fn new(config: ContextualReachingConfig) -> Result<Self, TaskError> {
        let region =
            ContextRegion::new(config.target_lower.to_vec(), config.target_upper.to_vec())?;
        Ok(ContextualReaching {
            task: ReachingTask::new(config.reaching)?,
            region,
        })
    }

    /// The underlying reaching task.
    pub fn task(&self) -> &ReachingTask {
        &self.task
    }
}

impl ContextualTask for ContextualReaching {
    type Trace = ReachingTrace;

    fn name(&self) -> &str {
        "contextual_reaching"
    }
    fn parameter_dim(&self) -> usize {
        self.task.parameter_dim()
    }
    fn context_region(&self) -> &ContextRegion {
        &self.region
    }
    fn outcome_dim(&self) -> usize {
        self.task.outcome_dim()
    }
    fn outcome_region(&self) -> OutcomeRegion {
        self.task.outcome_region()
    }
    fn initial_mean(&self) -> Vec<f64> {
        self.task.initial_mean()
    }
    fn initial_std(&self) -> Vec<f64> {
        self.task.initial_std()
    }
    /// Reaching is deterministic: `seed` is unused.
    fn rollout(&self, theta: &[f64], context: &[f64], seed: u64) -> Result<Rollout, TaskError> {
        self.rollout_with_trace(theta, context, seed)
            .map(|(r, _)| r)
    }
    fn rollout_with_trace(
        &self,
        theta: &[f64],
        context: &[f64],
        _seed: u64,
    ) -> Result<(Rollout, ReachingTrace), TaskError> {
        check_context(self.name(), &self.region, context)?;
        self.task
            .rollout_to_target(theta, [context[0], context[1]], true)
    }
}
