//! Tasks for `empowered`: Dynamic Movement Primitives, the 5-link planar reaching arm and
//! 9-DoF robot table tennis. This crate knows no learning algorithm: a task maps a
//! parameter vector to a reward and an outcome through the [`Task`] trait.

pub mod table_tennis;
pub mod task;

pub use task::{check_theta, OutcomeRegion, Rollout, Task, TaskError};
