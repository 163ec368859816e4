//! Contextual tasks: a task whose rollout depends on a context c drawn i.i.d. from a
//! region (a reaching target, an incoming ball) as well as on θ.
//!
//! - [`reaching::ContextualReaching`]: the 5-link arm of [`crate::reaching`] with the
//!   target drawn from a box (context: the target; outcome: the middle joint, as in the
//!   thesis's §5.1).
//! - [`table_tennis::ContextualTableTennis`]: the robot of [`crate::table_tennis`] against
//!   incoming balls drawn from a ball-gun range of launch positions and velocities
//!   (context: the ball's launch state; outcome: the landing point).
//!
//! Like [`Task`](crate::Task), a contextual task knows no learning algorithm.

pub mod reaching;
pub mod table_tennis;

use serde::{Deserialize, Serialize};

use crate::task::{OutcomeRegion, Rollout, TaskError};

pub use reaching::{ContextualReaching, ContextualReachingConfig};
pub use table_tennis::{ContextualTableTennis, ContextualTableTennisConfig};

/// An axis-aligned box of contexts; contexts are drawn uniformly from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContextRegion {
    /// Lower corner.
    pub lower: Vec<f64>,
    /// Upper corner.
    pub upper: Vec<f64>,
}

impl ContextRegion {
    /// A box with `lower ≤ upper` everywhere, finite.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self, TaskError> {
        if lower.len() != upper.len() || lower.is_empty() {
            return Err(TaskError::InvalidConfig(format!(
                "a context region needs corners of the same, non-zero length, got {} and {}",
                lower.len(),
                upper.len()
            )));
        }
        if !lower
            .iter()
            .zip(&upper)
            .all(|(a, b)| a.is_finite() && b.is_finite() && a <= b)
        {
            return Err(TaskError::InvalidConfig(format!(
                "context region corners must be finite with lower ≤ upper, got {lower:?} and {upper:?}"
            )));
        }
        Ok(ContextRegion { lower, upper })
    }

    /// The point at fractions `u ∈ [0, 1]^d` of the box.
    ///
    /// ```
    /// use empowered_tasks::contextual::ContextRegion;
    /// let r = ContextRegion::new(vec![0.0, 1.0], vec![2.0, 1.0]).unwrap();
    /// assert_eq!(r.at(&[0.25, 0.9]), vec![0.5, 1.0]);
    /// ```
    pub fn at(&self, u: &[f64]) -> Vec<f64> {
        self.lower
            .iter()
            .zip(&self.upper)
            .zip(u)
            .map(|((a, b), t)| a + t * (b - a))
            .collect()
    }

    /// Whether `c` lies in the box (and has its dimension).
    pub fn contains(&self, c: &[f64]) -> bool {
        c.len() == self.lower.len()
            && c.iter()
                .zip(self.lower.iter().zip(&self.upper))
                .all(|(v, (a, b))| v.is_finite() && a <= v && v <= b)
    }
}

/// A robot-learning task with a context: (θ, c) in; reward, outcome (and a trace) out.
pub trait ContextualTask: Send + Sync {
    /// What a traced rollout records.
    type Trace: Clone + Send + Serialize;
    /// A short machine name.
    fn name(&self) -> &str;
    /// Length of θ.
    fn parameter_dim(&self) -> usize;
    /// The region contexts are drawn from (its dimension is the context's).
    fn context_region(&self) -> &ContextRegion;
    /// Length of the outcome.
    fn outcome_dim(&self) -> usize;
    /// The bounded outcome region.
    fn outcome_region(&self) -> OutcomeRegion;
    /// Mean of the initial (context-independent) search distribution.
    fn initial_mean(&self) -> Vec<f64>;
    /// Standard deviations of the initial search distribution.
    fn initial_std(&self) -> Vec<f64>;
    /// One rollout of θ in context c; `seed` drives the task's own noise (for table
    /// tennis: the ball gun's scatter around the context's launch), so a rollout is a
    /// function of (θ, c, seed). Errors on bad input (wrong lengths, non-finite values, a
    /// context outside the region); a failed rollout is an `Ok` with `failure`.
    fn rollout(&self, theta: &[f64], context: &[f64], seed: u64) -> Result<Rollout, TaskError>;
    /// One rollout with its trace.
    fn rollout_with_trace(
        &self,
        theta: &[f64],
        context: &[f64],
        seed: u64,
    ) -> Result<(Rollout, Self::Trace), TaskError>;
}

/// Checks a context against a region: length, finiteness and membership.
pub(crate) fn check_context(
    task: &str,
    region: &ContextRegion,
    c: &[f64],
) -> Result<(), TaskError> {
    if !region.contains(c) {
        return Err(TaskError::InvalidConfig(format!(
            "the context {c:?} of `{task}` must be finite and lie in the box {:?} – {:?}",
            region.lower, region.upper
        )));
    }
    Ok(())
}
