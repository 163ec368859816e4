//! The context features, the contextual batch and the linear-Gaussian policy.

use std::fmt::Debug;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_len, Error};
use crate::gaussian::Gaussian;
use crate::rng::{domain, stream};

/// A map from a context c to features (without the constant 1, which every user adds).
///
/// Implement it to supply your own features; [`ContextFeatures`] are the built-in ones.
pub trait FeatureMap: Send + Sync + Debug {
    /// The number of features for contexts of dimension `context_dim`.
    fn dim(&self, context_dim: usize) -> usize;
    /// The features of `context`, written into `out` (length `dim(context.len())`).
    fn features_into(&self, context: &[f64], out: &mut [f64]);
    /// The built-in map this is, if any: what a serialised policy records (a
    /// user-supplied map keeps the default `None`, and its policy does not serialise).
    fn builtin(&self) -> Option<ContextFeatures> {
        None
    }
}

/// The built-in context features.
///
/// ```
/// use empowered::contextual::{ContextFeatures, FeatureMap};
/// let mut out = vec![0.0; 5];
/// ContextFeatures::Quadratic.features_into(&[2.0, 3.0], &mut out);
/// assert_eq!(out, vec![2.0, 3.0, 4.0, 6.0, 9.0]);
/// assert_eq!(ContextFeatures::Linear.dim(2), 2);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ContextFeatures {
    /// The context's entries c_1..c_d.
    #[default]
    Linear,
    /// The entries and all products c_j c_l with j ≤ l.
    Quadratic,
}

impl FeatureMap for ContextFeatures {
    fn dim(&self, d: usize) -> usize {
        match self {
            ContextFeatures::Linear => d,
            ContextFeatures::Quadratic => d + d * (d + 1) / 2,
        }
    }
    fn features_into(&self, c: &[f64], out: &mut [f64]) {
        let d = c.len();
        out[..d].copy_from_slice(c);
        if let ContextFeatures::Quadratic = self {
            let mut k = d;
            for j in 0..d {
                for l in j..d {
                    out[k] = c[j] * c[l];
                    k += 1;
                }
            }
        }
    }
    fn builtin(&self) -> Option<ContextFeatures> {
        Some(*self)
    }
}

/// The features of every context as an N×p matrix.
pub(crate) fn feature_matrix(map: &dyn FeatureMap, contexts: &[Vec<f64>]) -> DMatrix<f64> {
    let d = contexts.first().map_or(0, Vec::len);
    let p = map.dim(d);
    let mut out = DMatrix::zeros(contexts.len(), p);
    let mut row = vec![0.0; p];
    for (i, c) in contexts.iter().enumerate() {
        map.features_into(c, &mut row);
        for (j, v) in row.iter().enumerate() {
            out[(i, j)] = *v;
        }
    }
    out
}

/// One batch of evaluated samples with their contexts, as handed to
/// [`ContextualSearchAlgorithm::tell`](crate::contextual::ContextualSearchAlgorithm::tell).
#[derive(Debug, Clone, Copy)]
pub struct ContextualBatch<'a> {
    /// The contexts c_i.
    pub contexts: &'a [Vec<f64>],
    /// The parameter vectors θ_i, one per context.
    pub thetas: &'a [Vec<f64>],
    /// The rewards r_i.
    pub rewards: &'a [f64],
    /// The outcomes o_i (empty for contextual REPS).
    pub outcomes: &'a [Vec<f64>],
    /// Which rollouts failed (empty: none did); as [`Batch::failed`](crate::Batch::failed),
    /// the diversity target's measure leaves their outcomes out.
    pub failed: &'a [bool],
}

impl<'a> ContextualBatch<'a> {
    /// A batch without outcomes (contextual REPS).
    pub fn new(contexts: &'a [Vec<f64>], thetas: &'a [Vec<f64>], rewards: &'a [f64]) -> Self {
        ContextualBatch {
            contexts,
            thetas,
            rewards,
            outcomes: &[],
            failed: &[],
        }
    }

    /// A batch with outcomes (contextual Empowered Skills).
    pub fn with_outcomes(
        contexts: &'a [Vec<f64>],
        thetas: &'a [Vec<f64>],
        rewards: &'a [f64],
        outcomes: &'a [Vec<f64>],
    ) -> Self {
        ContextualBatch {
            contexts,
            thetas,
            rewards,
            outcomes,
            failed: &[],
        }
    }

    /// The same batch with the rollouts that failed marked (one flag per sample).
    pub fn with_failures(mut self, failed: &'a [bool]) -> Self {
        self.failed = failed;
        self
    }

    /// Validates lengths and finiteness against the parameter and context dimensions.
    pub fn validate(
        &self,
        dim: usize,
        context_dim: usize,
        outcome_dim: Option<usize>,
    ) -> Result<(), Error> {
        crate::algorithm::Batch {
            thetas: self.thetas,
            rewards: self.rewards,
            outcomes: self.outcomes,
            failed: self.failed,
        }
        .validate(dim, 2, outcome_dim)?;
        check_contexts(self.contexts, context_dim)?;
        check_len("contexts", self.thetas.len(), self.contexts.len())
    }
}

fn check_contexts(contexts: &[Vec<f64>], context_dim: usize) -> Result<(), Error> {
    for (i, c) in contexts.iter().enumerate() {
        check_len(&format!("context {i}"), context_dim, c.len())?;
        check_finite(&format!("context {i}"), c)?;
    }
    Ok(())
}

/// The linear-Gaussian policy π(θ | c) = N(a + A·φ(c), Σ).
///
/// ```
/// use empowered::contextual::LinearGaussianPolicy;
/// use empowered::Gaussian;
/// let p = LinearGaussianPolicy::constant(Gaussian::isotropic(vec![1.0, 2.0], 0.5).unwrap(), 3).unwrap();
/// assert_eq!(p.mean(&[0.3, 0.1, -2.0]).unwrap(), vec![1.0, 2.0]);
/// assert!(p.mean(&[0.3]).is_err());
/// ```
#[derive(Debug, Clone)]
pub struct LinearGaussianPolicy {
    pub(super) offset: DVector<f64>,
    pub(super) gain: DMatrix<f64>,
    pub(super) noise: Gaussian,
    pub(super) context_dim: usize,
    pub(super) features: Arc<dyn FeatureMap>,
}

impl LinearGaussianPolicy {
    /// The context-independent start: mean and covariance of `initial`, A = 0, linear
    /// features of contexts of dimension `context_dim`.
    pub fn constant(initial: Gaussian, context_dim: usize) -> Result<Self, Error> {
        Self::with_features(initial, context_dim, Arc::new(ContextFeatures::Linear))
    }

    /// The context-independent start with the given policy features.
    pub fn with_features(
        initial: Gaussian,
        context_dim: usize,
        features: Arc<dyn FeatureMap>,
    ) -> Result<Self, Error> {
        if context_dim == 0 {
            return Err(Error::param(
                "context_dim",
                0.0,
                "a contextual policy needs contexts of dimension ≥ 1",
            ));
        }
        let p = features.dim(context_dim);
        let offset = initial.mean().clone();
        let noise = initial.with_mean(DVector::zeros(initial.dim()))?;
        Ok(LinearGaussianPolicy {
            gain: DMatrix::zeros(offset.len(), p),
            offset,
            noise,
            context_dim,
            features,
        })
    }

    /// A policy from its parts: offset a (d), gain A (d × features), covariance Σ (d × d,
    /// symmetric positive definite), for contexts of dimension `context_dim`.
    ///
    /// ```
    /// use empowered::contextual::{ContextFeatures, LinearGaussianPolicy};
    /// use empowered::nalgebra::{DMatrix, DVector};
    /// use std::sync::Arc;
    /// let p = LinearGaussianPolicy::new(
    ///     DVector::from_vec(vec![1.0]), DMatrix::from_row_slice(1, 2, &[2.0, 0.0]),
    ///     DMatrix::identity(1, 1), 2, Arc::new(ContextFeatures::Linear),
    /// ).unwrap();
    /// assert_eq!(p.mean(&[0.5, 3.0]).unwrap(), vec![2.0]);
    /// ```
    pub fn new(
        offset: DVector<f64>,
        gain: DMatrix<f64>,
        cov: DMatrix<f64>,
        context_dim: usize,
        features: Arc<dyn FeatureMap>,
    ) -> Result<Self, Error> {
        let d = offset.len();
        let start = Gaussian::new(offset.clone(), cov)?;
        let mut p = Self::with_features(start, context_dim, features)?;
        if gain.shape() != (d, p.gain.ncols()) {
            return Err(Error::InvalidInput(format!(
                "the gain is {:?}, expected {d}×{} (parameters × context features)",
                gain.shape(),
                p.gain.ncols()
            )));
        }
        check_finite("gain", gain.as_slice())?;
        p.gain = gain;
        Ok(p)
    }

    /// Parameter dimension.
    pub fn dim(&self) -> usize {
        self.offset.len()
    }

    /// Context dimension.
    pub fn context_dim(&self) -> usize {
        self.context_dim
    }

    /// The offset a.
    pub fn offset(&self) -> &DVector<f64> {
        &self.offset
    }

    /// The gain A (dim × features).
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.gain
    }

    /// The covariance Σ.
    pub fn cov(&self) -> &DMatrix<f64> {
        self.noise.cov()
    }

    /// The policy features.
    pub fn features(&self) -> &Arc<dyn FeatureMap> {
        &self.features
    }

    /// Entropy of π(· | c) (the same for every c), in nats.
    pub fn entropy(&self) -> f64 {
        self.noise.entropy()
    }

    fn mean_unchecked(&self, c: &[f64]) -> DVector<f64> {
        let mut f = vec![0.0; self.gain.ncols()];
        self.features.features_into(c, &mut f);
        &self.offset + &self.gain * DVector::from_vec(f)
    }

    /// The mean a + A·φ(c).
    pub fn mean(&self, context: &[f64]) -> Result<Vec<f64>, Error> {
        check_contexts(std::slice::from_ref(&context.to_vec()), self.context_dim)?;
        Ok(self.mean_unchecked(context).as_slice().to_vec())
    }

    /// π(· | c) as a Gaussian.
    pub fn conditional(&self, context: &[f64]) -> Result<Gaussian, Error> {
        check_contexts(std::slice::from_ref(&context.to_vec()), self.context_dim)?;
        self.noise.with_mean(self.mean_unchecked(context))
    }

    /// Draws θ_i ~ π(· | c_i) for every context, sample i from the stream
    /// `(seed, ASK, iteration, i)`.
    pub fn sample_batch(
        &self,
        contexts: &[Vec<f64>],
        seed: u64,
        iteration: usize,
    ) -> Result<Vec<Vec<f64>>, Error> {
        check_contexts(contexts, self.context_dim)?;
        Ok(contexts
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let z = self.noise.sample(&mut stream(
                    seed,
                    &[domain::ASK, iteration as u64, i as u64],
                ));
                let m = self.mean_unchecked(c);
                m.iter().zip(&z).map(|(a, b)| a + b).collect()
            })
            .collect())
    }

    /// E_c KL(self(· | c) ‖ other(· | c)) over the given contexts.
    pub fn mean_kl(&self, other: &LinearGaussianPolicy, contexts: &[Vec<f64>]) -> f64 {
        if contexts.is_empty() {
            return 0.0;
        }
        let mut total = 0.0;
        for c in contexts {
            let (Ok(a), Ok(b)) = (self.conditional(c), other.conditional(c)) else {
                return f64::INFINITY;
            };
            total += a.kl(&b);
        }
        total / contexts.len() as f64
    }
}
