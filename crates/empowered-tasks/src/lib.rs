//! Tasks for `empowered`: Dynamic Movement Primitives, the 5-link planar reaching arm,
//! the four-goal planar arm and 9-DoF robot table tennis. This crate knows no learning algorithm: a task maps a
//! parameter vector to a reward and an outcome through the [`Task`] trait.

pub mod contextual;
pub mod dmp;
pub mod four_goal_arm;
pub mod reaching;
pub mod table_tennis;
pub mod task;

pub use dmp::{Dmp, DmpConfig, DmpError};
pub use four_goal_arm::{FourGoalArm, FourGoalArmConfig, FourGoalArmTrace};
pub use reaching::{ReachingConfig, ReachingTask, ReachingTrace};
pub use task::{check_theta, OutcomeRegion, Rollout, Task, TaskError};
