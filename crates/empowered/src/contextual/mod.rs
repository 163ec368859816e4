//! Contextual policy search: a linear-Gaussian upper-level policy π(θ | c) learned by
//! contextual REPS ([`ContextualReps`]) or contextual Empowered Skills
//! ([`ContextualEmpoweredSkills`]), which adds the expected conditional outcome entropy
//! E_c\[H(O | c)\] to the objective. The derivation, the dual, its gradient and Hessian are
//! in `docs/contextual.md`.
//!
//! The ask/tell shape is the non-contextual one with contexts added:
//! [`ContextualSearchAlgorithm::ask`] returns one θ per given context, and
//! [`ContextualSearchAlgorithm::tell`] takes the evaluated batch with its contexts.
//!
//! ```
//! use empowered::contextual::{
//!     ContextualBatch, ContextualReps, ContextualRepsConfig, ContextualSearchAlgorithm,
//!     LinearGaussianPolicy,
//! };
//! use empowered::Gaussian;
//!
//! // θ should equal the context: the policy must learn the gain A = I.
//! let policy = LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0; 2], 1.0).unwrap(), 2).unwrap();
//! let mut reps = ContextualReps::new(policy, ContextualRepsConfig::default()).unwrap();
//! for t in 0..40 {
//!     let contexts: Vec<Vec<f64>> = (0..40)
//!         .map(|i| vec![((i * 7 + t) % 11) as f64 / 5.0 - 1.0, ((i * 3) % 13) as f64 / 6.0 - 1.0])
//!         .collect();
//!     let thetas = reps.ask(&contexts).unwrap();
//!     let rewards: Vec<f64> = thetas.iter().zip(&contexts)
//!         .map(|(t, c)| -((t[0] - c[0]).powi(2) + (t[1] - c[1]).powi(2)))
//!         .collect();
//!     let report = reps.tell(&ContextualBatch::new(&contexts, &thetas, &rewards)).unwrap();
//!     assert!(report.kl <= 0.5 * (1.0 + 1e-9));
//! }
//! let mean = reps.policy().mean(&[0.5, -0.5]).unwrap();
//! assert!((mean[0] - 0.5).abs() < 0.2 && (mean[1] + 0.5).abs() < 0.2);
//! ```

mod config;
pub mod dual;
pub mod empowered;
mod features;
mod fit;
mod policy;
pub mod reps;
mod state;
pub mod target;

use crate::algorithm::UpdateReport;
use crate::error::Error;

pub(crate) use self::fit::{fit_conditional, reference_from_chol, report_fit};
pub use self::fit::{ConditionalFit, FitRegularizer};
pub(crate) use self::policy::feature_matrix;
pub use self::policy::{ContextFeatures, ContextualBatch, FeatureMap, LinearGaussianPolicy};

pub use self::empowered::{
    contextual_empowered_update, contextual_empowered_update_with, ContextualEmpoweredConfig,
    ContextualEmpoweredSkills, ContextualEmpoweredUpdate,
};
pub use self::features::{JointFeatureConfig, JointFeatures};
pub use self::reps::{
    contextual_reps_update, contextual_reps_update_with, ContextualReps, ContextualRepsConfig,
};
pub use self::state::PolicyRepr;

/// A contextual search algorithm behind ask/tell.
pub trait ContextualSearchAlgorithm: Send {
    /// A short name: `"contextual_reps"` or `"contextual_empowered"`.
    fn name(&self) -> &'static str;
    /// The number of completed updates.
    fn iteration(&self) -> usize;
    /// The current policy.
    fn policy(&self) -> &LinearGaussianPolicy;
    /// One θ per context, θ_i ~ π(· | c_i) from the stream `(seed, ASK, iteration, i)`.
    fn ask(&mut self, contexts: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, Error>;
    /// Updates the policy from an evaluated batch with its contexts.
    fn tell(&mut self, batch: &ContextualBatch<'_>) -> Result<UpdateReport, Error>;
}
