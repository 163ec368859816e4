//! # empowered
//!
//! Diversity-seeking policy search after *Empowered Skills* (A. Gabriel, TU Darmstadt,
//! 2017): Gaussian search distributions, episodic REPS, Empowered Skills with continuous
//! and finite outcomes, MORE and CMA-ES, each behind the same ask/tell interface
//! ([`SearchAlgorithm`]). This crate knows no task and does no I/O.

pub mod algorithm;
pub mod cmaes;
pub mod error;
pub mod gaussian;
pub mod more;
pub mod rng;

pub use algorithm::{sample_population, Batch, SearchAlgorithm, SolverStatus, UpdateReport};
pub use cmaes::{CmaEs, CmaEsConfig};
pub use error::Error;
pub use gaussian::{CovarianceFloor, FitReport, Gaussian, GaussianRepr};
pub use more::{DualSolution, More, MoreConfig, MoreDual, QuadraticModel, SurrogateFit};
pub use nalgebra;
