//! Contextual table tennis: the thesis's robot (§5.2) against incoming balls drawn from a
//! ball-gun range of launch positions and velocities.
//!
//! Context: the ball's launch state (x, y, z, v_x, v_y, v_z); outcome: the landing point.
//! The ball gun's noise (`table_tennis.ball_gun.position_noise` and `velocity_noise`, off
//! by default) scatters the actual launch around the context's, drawn from the rollout's
//! seed: the context is the launch the robot is told, the noise what it cannot know.
//! The stroke is the one the player plans for the nominal ball (see
//! [`crate::table_tennis::task`]); θ = (goals, goal velocities) of its DMPs, so a
//! contextual policy moves the hitting state with the ball.
//!
//! ```
//! use empowered_tasks::contextual::{ContextualTableTennis, ContextualTableTennisConfig, ContextualTask};
//! let task = ContextualTableTennis::new(ContextualTableTennisConfig::default()).unwrap();
//! let nominal = task.nominal_context();
//! let r = task.rollout(&task.initial_mean(), &nominal, 0).unwrap();
//! assert!(r.failure.is_none() && r.reward > 19.0);
//! ```

use rand::rngs::ChaCha8Rng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::{check_context, ContextRegion, ContextualTask};
use crate::table_tennis::physics::Ball;
use crate::table_tennis::{TableTennisConfig, TableTennisTask, TableTennisTrace, Vector3};
use crate::task::{OutcomeRegion, Rollout, Task, TaskError};

/// Configuration: the table-tennis task and the ball-gun range around its nominal launch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContextualTableTennisConfig {
    /// Robot, physics, player and reward; the ball gun's noise levels scatter the launch
    /// around the context's (its `variant` sets the nominal launch the range is centred on).
    pub table_tennis: TableTennisConfig,
    /// Half-widths of the launch-position range around the nominal launch, in m
    /// (*choice*: ±5 cm across, ±3 cm along and in height).
    pub position_range: [f64; 3],
    /// Half-widths of the launch-velocity range, in m/s (*choice*: ±0.1 m/s each).
    pub velocity_range: [f64; 3],
}

impl Default for ContextualTableTennisConfig {
    fn default() -> Self {
        ContextualTableTennisConfig {
            table_tennis: TableTennisConfig::default(),
            position_range: [0.05, 0.03, 0.03],
            velocity_range: [0.1, 0.1, 0.1],
        }
    }
}

/// The contextual table-tennis task.
#[derive(Debug, Clone)]
pub struct ContextualTableTennis {
    task: TableTennisTask,
    region: ContextRegion,
}

impl ContextualTableTennis {
    /// Builds the task (the player plans for the nominal ball) and the context box.
    pub fn new(config: ContextualTableTennisConfig) -> Result<Self, TaskError> {
        let ranges: Vec<f64> = config
            .position_range
            .iter()
            .chain(&config.velocity_range)
            .copied()
            .collect();
        if ranges.iter().any(|r| !(r.is_finite() && *r >= 0.0)) {
            return Err(TaskError::InvalidConfig(format!(
                "ball-gun ranges must be finite and ≥ 0, got {ranges:?}"
            )));
        }
        let nominal = config.table_tennis.ball_gun.nominal();
        let centre: Vec<f64> = nominal
            .position
            .iter()
            .chain(nominal.velocity.iter())
            .copied()
            .collect();
        let region = ContextRegion::new(
            centre.iter().zip(&ranges).map(|(c, r)| c - r).collect(),
            centre.iter().zip(&ranges).map(|(c, r)| c + r).collect(),
        )?;
        Ok(ContextualTableTennis {
            task: TableTennisTask::new(config.table_tennis)?,
            region,
        })
    }

    /// The underlying table-tennis task.
    pub fn task(&self) -> &TableTennisTask {
        &self.task
    }

    /// The nominal launch as a context.
    pub fn nominal_context(&self) -> Vec<f64> {
        self.region.at(&[0.5; 6])
    }
}

impl ContextualTask for ContextualTableTennis {
    type Trace = TableTennisTrace;

    fn name(&self) -> &str {
        "contextual_table_tennis"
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
    fn rollout(&self, theta: &[f64], context: &[f64], seed: u64) -> Result<Rollout, TaskError> {
        self.rollout_with_trace_flag(theta, context, seed, false)
            .map(|(r, _)| r)
    }
    fn rollout_with_trace(
        &self,
        theta: &[f64],
        context: &[f64],
        seed: u64,
    ) -> Result<(Rollout, TableTennisTrace), TaskError> {
        self.rollout_with_trace_flag(theta, context, seed, true)
    }
}

impl ContextualTableTennis {
    fn rollout_with_trace_flag(
        &self,
        theta: &[f64],
        context: &[f64],
        seed: u64,
        record: bool,
    ) -> Result<(Rollout, TableTennisTrace), TaskError> {
        check_context(self.name(), &self.region, context)?;
        let mut ball = Ball::new(
            Vector3::new(context[0], context[1], context[2]),
            Vector3::new(context[3], context[4], context[5]),
        );
        // The same draws, in the same order, as `BallGun::launch` around its nominal ball.
        let gun = &self.task.config().ball_gun;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = |std: f64| Normal::new(0.0, std).ok().filter(|_| std > 0.0);
        if let Some(n) = normal(gun.position_noise) {
            ball.position += Vector3::from_fn(|_, _| n.sample(&mut rng));
        }
        if let Some(n) = normal(gun.velocity_noise) {
            ball.velocity += Vector3::from_fn(|_, _| n.sample(&mut rng));
        }
        self.task.rollout_with_ball(theta, ball, record)
    }
}
