//! Robot table tennis (thesis 5.2): a 9-DoF Barrett-WAM-like arm on a floating base
//! returns a ball from a ball gun to the opponent's half.
//!
//! World frame: origin at the centre of the table surface, x across the table, y along
//! it towards the opponent, z up. The robot's half is y < 0, the net stands at y = 0.
//!
//! - [`physics`]: the ball (quadratic drag, table/net/floor/racket contacts, continuous
//!   contact detection).
//! - [`robot`]: forward kinematics, Jacobians and damped-least-squares inverse kinematics.
//! - [`player`]: the ball gun and the hand-coded player whose stroke is imitated.
//! - [`episode`]: one simulated episode of ball and kinematically tracked racket.
//! - [`reward`]: the landing reward's two shapes, offset and capped.
//! - [`task`]: the [`crate::Task`] over 18 DMP goal parameters, with its rewards,
//!   outcomes and failure reasons.
//!
//! ```
//! use empowered_tasks::table_tennis::{OutcomeKind, TableTennisConfig, TableTennisTask};
//! use empowered_tasks::Task;
//!
//! // Experiment 2 of the thesis: the outcome is the ball's speed at the landing.
//! let config = TableTennisConfig { outcome: OutcomeKind::ImpactSpeed, ..Default::default() };
//! let task = TableTennisTask::new(config)?;
//! let mut theta = task.initial_mean();
//! theta[9 + 5] += 0.3; // a faster elbow (J3) at the hit
//! let (rollout, trace) = task.rollout_with_trace(&theta, 7)?;
//! assert!(rollout.reward.is_finite() && trace.ball_path.len() > 10);
//! println!("reward {:.2}, speed {:?}, failure {:?}", rollout.reward, rollout.outcome, rollout.failure);
//! # Ok::<(), empowered_tasks::TaskError>(())
//! ```

pub mod episode;
pub mod opponent;
pub mod physics;
pub mod player;
pub mod reward;
pub mod robot;

/// The vector type of the physics and kinematics API (nalgebra 0.35, re-exported so that
/// callers use the matching version).
pub use nalgebra::Vector3;
pub mod task;

pub use reward::RewardShape;
pub use task::{LostReturn, OutcomeKind, TableTennisConfig, TableTennisTask, TableTennisTrace};
