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

pub mod episode;
pub mod physics;
pub mod player;
pub mod robot;

/// The vector type of the physics and kinematics API (nalgebra 0.35, re-exported so that
/// callers use the matching version).
pub use nalgebra::Vector3;
pub mod task;

pub use task::{OutcomeKind, TableTennisConfig, TableTennisTask, TableTennisTrace};
