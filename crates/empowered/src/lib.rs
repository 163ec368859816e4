//! # empowered
//!
//! Diversity-seeking policy search after *Empowered Skills* (A. Gabriel, TU Darmstadt,
//! 2017): Gaussian search distributions, episodic REPS, Empowered Skills with continuous
//! and finite outcomes, MORE and CMA-ES, each behind the same ask/tell interface
//! ([`SearchAlgorithm`]). This crate knows no task and does no I/O beyond reading and
//! writing a [`skills::SkillLibrary`].
//!
//! ## Quick start: ask/tell
//!
//! ```
//! use empowered::{Batch, EmpoweredConfig, EmpoweredSkills, Gaussian, SearchAlgorithm};
//! use empowered::outcome::{BoxRegion, OutcomeSpace};
//!
//! // The outcome is the parameter itself; the reward prefers θ near (0.5, 0.5).
//! let space = OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap());
//! let config = EmpoweredConfig { beta: 1.0, seed: 7, ..Default::default() };
//! let mut es = EmpoweredSkills::new(Gaussian::isotropic(vec![0.0; 2], 0.2).unwrap(), space, config).unwrap();
//! for _ in 0..10 {
//!     let thetas = es.ask();
//!     let rewards: Vec<f64> = thetas.iter().map(|t| -((t[0] - 0.5).powi(2) + (t[1] - 0.5).powi(2))).collect();
//!     let report = es.tell(&Batch::with_outcomes(&thetas, &rewards, &thetas)).unwrap();
//!     assert!(report.kl <= 0.5 * (1.0 + 1e-9));
//! }
//! ```

pub mod algorithm;
pub mod budget;
pub mod cmaes;
mod conditioning;
pub mod contextual;
pub mod dual;
pub mod empowered;
pub mod error;
pub mod gaussian;
pub mod metrics;
pub mod mixture;
pub mod more;
pub mod outcome;
pub mod reps;
pub mod rng;
pub mod selector;
pub mod skills;
mod vexp;

pub use algorithm::{
    sample_population, Batch, GaussianSearch, SearchAlgorithm, SolverStatus, TargetReport,
    UpdateReport,
};
pub use budget::Budget;
pub use cmaes::{CmaEs, CmaEsConfig};
pub use empowered::{
    empowered_update, empowered_update_with_reference, EmpoweredConfig, EmpoweredSkills,
    EmpoweredUpdate, FeatureConfig, Matching,
};
pub use error::Error;
pub use gaussian::{CovarianceFloor, FitReport, Gaussian, GaussianRepr};
pub use mixture::{GaussianMixture, MixtureConfig, MixtureEmpoweredSkills};
pub use more::{More, MoreConfig, MoreDual, QuadraticModel, SurrogateFit};
pub use nalgebra;
pub use outcome::{BoxRegion, OutcomeSpace, QuadratureConfig, RbfFeatures};
pub use reps::{reps_update, reps_update_with_reference, standardize, Reps, RepsConfig};
