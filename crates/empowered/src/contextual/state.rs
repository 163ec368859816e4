//! The serialisable state of the contextual algorithms, for checkpoints and pickling.
//!
//! A policy's feature map is a trait object, so only the built-in maps
//! ([`ContextFeatures`]) serialise; an algorithm given a user-supplied map by
//! `with_value_features` or `LinearGaussianPolicy::with_features` refuses to serialise
//! with a clear error instead of writing a state that would restore different features.
//! Everything an update reads is kept (the config, the policy, the Cholesky factor of Σ₀,
//! the iteration), so a restored algorithm asks and tells exactly as the original would;
//! [`ContextualEmpoweredSkills::last_features`](super::ContextualEmpoweredSkills::last_features),
//! a diagnostic of the last update, is not kept.

use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::{ContextFeatures, FeatureMap, LinearGaussianPolicy};
use crate::error::{check_finite, Error};

/// A [`LinearGaussianPolicy`] with built-in features, as plain data (matrices by rows).
///
/// ```
/// use empowered::contextual::{LinearGaussianPolicy, PolicyRepr};
/// use empowered::Gaussian;
/// let p = LinearGaussianPolicy::constant(Gaussian::isotropic(vec![1.0, 2.0], 0.5).unwrap(), 3).unwrap();
/// let r = PolicyRepr::try_from(&p).unwrap();
/// let q = LinearGaussianPolicy::try_from(r).unwrap();
/// assert_eq!(q.mean(&[0.1, 0.2, 0.3]).unwrap(), p.mean(&[0.1, 0.2, 0.3]).unwrap());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyRepr {
    /// The offset a.
    pub offset: Vec<f64>,
    /// The gain A, by rows (parameters × context features).
    pub gain: Vec<Vec<f64>>,
    /// The covariance Σ, by rows.
    pub cov: Vec<Vec<f64>>,
    /// The context dimension.
    pub context_dim: usize,
    /// The policy features φ.
    pub features: ContextFeatures,
}

/// The built-in map behind `map`, or an error naming `what` for a user-supplied one.
fn builtin(map: &dyn FeatureMap, what: &str) -> Result<ContextFeatures, Error> {
    map.builtin().ok_or_else(|| {
        Error::InvalidInput(format!(
            "{what} is a user-supplied feature map, which has no serialised form; only the \
             built-in ContextFeatures serialise"
        ))
    })
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn matrix(what: &str, rows: &[Vec<f64>], ncols: usize) -> Result<DMatrix<f64>, Error> {
    if let Some(i) = rows.iter().position(|r| r.len() != ncols) {
        return Err(Error::InvalidInput(format!(
            "{what} row {i} has {} entries, expected {ncols}",
            rows[i].len()
        )));
    }
    let m = DMatrix::from_fn(rows.len(), ncols, |i, j| rows[i][j]);
    check_finite(what, m.as_slice())?;
    Ok(m)
}

impl TryFrom<&LinearGaussianPolicy> for PolicyRepr {
    type Error = Error;
    fn try_from(p: &LinearGaussianPolicy) -> Result<Self, Error> {
        Ok(PolicyRepr {
            offset: p.offset.as_slice().to_vec(),
            gain: rows(&p.gain),
            cov: rows(p.noise.cov()),
            context_dim: p.context_dim,
            features: builtin(p.features.as_ref(), "the policy's feature map")?,
        })
    }
}

impl TryFrom<PolicyRepr> for LinearGaussianPolicy {
    type Error = Error;
    fn try_from(r: PolicyRepr) -> Result<Self, Error> {
        let d = r.offset.len();
        let p = r.features.dim(r.context_dim);
        let gain = matrix("gain", &r.gain, p)?;
        let cov = matrix("covariance", &r.cov, d)?;
        LinearGaussianPolicy::new(
            DVector::from_vec(r.offset),
            gain,
            cov,
            r.context_dim,
            Arc::new(r.features),
        )
    }
}

/// What both contextual algorithms keep besides their config and outcome region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CoreState {
    pub(crate) policy: PolicyRepr,
    /// The Cholesky factor of Σ₀, the covariance floor's reference, by rows.
    pub(crate) sigma0_chol: Vec<Vec<f64>>,
    pub(crate) value_features: ContextFeatures,
    pub(crate) iteration: usize,
}

impl CoreState {
    pub(crate) fn new(
        policy: &LinearGaussianPolicy,
        sigma0_chol: &DMatrix<f64>,
        value_features: &dyn FeatureMap,
        iteration: usize,
    ) -> Result<Self, Error> {
        Ok(CoreState {
            policy: PolicyRepr::try_from(policy)?,
            sigma0_chol: rows(sigma0_chol),
            value_features: builtin(value_features, "the baseline's feature map")?,
            iteration,
        })
    }

    /// The policy, Σ₀'s factor (checked) and the value features.
    #[allow(clippy::type_complexity)]
    pub(crate) fn restore(
        self,
    ) -> Result<(LinearGaussianPolicy, DMatrix<f64>, Arc<dyn FeatureMap>), Error> {
        let policy = LinearGaussianPolicy::try_from(self.policy)?;
        let d = policy.dim();
        if self.sigma0_chol.len() != d {
            return Err(Error::InvalidInput(format!(
                "sigma0_chol has {} rows, expected {d}",
                self.sigma0_chol.len()
            )));
        }
        let l0 = matrix("sigma0_chol", &self.sigma0_chol, d)?;
        if (0..d).any(|i| l0[(i, i)] <= 0.0) {
            return Err(Error::NotPositiveDefinite(
                "sigma0_chol needs a positive diagonal".into(),
            ));
        }
        if (0..d).any(|i| (i + 1..d).any(|j| l0[(i, j)] != 0.0)) {
            return Err(Error::InvalidInput(
                "sigma0_chol must be lower triangular".into(),
            ));
        }
        Ok((policy, l0, Arc::new(self.value_features)))
    }
}

#[cfg(test)]
mod tests {
    use super::super::{
        ContextualBatch, ContextualEmpoweredConfig, ContextualEmpoweredSkills, ContextualReps,
        ContextualRepsConfig, ContextualSearchAlgorithm,
    };
    use super::*;
    use crate::{BoxRegion, Gaussian};

    fn contexts(t: usize) -> Vec<Vec<f64>> {
        (0..24)
            .map(|i| vec![((i * 7 + t) % 11) as f64 / 5.0 - 1.0])
            .collect()
    }

    fn step<A: ContextualSearchAlgorithm>(alg: &mut A, t: usize) -> crate::UpdateReport {
        let c = contexts(t);
        let thetas = alg.ask(&c).unwrap();
        let rewards: Vec<f64> = thetas
            .iter()
            .zip(&c)
            .map(|(th, c)| -(th[0] - c[0]).powi(2) - th[1] * th[1])
            .collect();
        alg.tell(&ContextualBatch::with_outcomes(
            &c, &thetas, &rewards, &thetas,
        ))
        .unwrap()
    }

    fn policy() -> LinearGaussianPolicy {
        LinearGaussianPolicy::with_features(
            Gaussian::isotropic(vec![0.0, 0.0], 0.2).unwrap(),
            1,
            Arc::new(ContextFeatures::Quadratic),
        )
        .unwrap()
    }

    #[test]
    fn a_restored_contextual_reps_continues_bit_for_bit() {
        let mut a = ContextualReps::new(policy(), ContextualRepsConfig::default()).unwrap();
        step(&mut a, 0);
        let mut b: ContextualReps =
            serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
        for t in 1..3 {
            assert_eq!(step(&mut a, t), step(&mut b, t));
        }
        assert_eq!(a.policy().cov(), b.policy().cov());
    }

    #[test]
    fn a_restored_contextual_empowered_skills_continues_bit_for_bit() {
        let region = BoxRegion::new(vec![-2.0; 2], vec![2.0; 2]).unwrap();
        let config = ContextualEmpoweredConfig {
            beta: 0.5,
            ..Default::default()
        };
        let mut a = ContextualEmpoweredSkills::new(policy(), region, config).unwrap();
        step(&mut a, 0);
        let mut b: ContextualEmpoweredSkills =
            serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
        for t in 1..3 {
            assert_eq!(step(&mut a, t), step(&mut b, t));
        }
        assert_eq!(a.policy().gain(), b.policy().gain());
    }

    #[derive(Debug)]
    struct Custom;
    impl FeatureMap for Custom {
        fn dim(&self, d: usize) -> usize {
            d
        }
        fn features_into(&self, c: &[f64], out: &mut [f64]) {
            out.copy_from_slice(c);
        }
    }

    #[test]
    fn a_user_supplied_feature_map_refuses_to_serialise() {
        let a = ContextualReps::new(policy(), ContextualRepsConfig::default())
            .unwrap()
            .with_value_features(Arc::new(Custom));
        let e = serde_json::to_string(&a).unwrap_err().to_string();
        assert!(e.contains("user-supplied feature map"), "{e}");
    }

    #[test]
    fn a_corrupt_state_is_refused() {
        let a = ContextualReps::new(policy(), ContextualRepsConfig::default()).unwrap();
        let mut v: serde_json::Value = serde_json::to_value(&a).unwrap();
        v["core"]["sigma0_chol"][0][1] = serde_json::json!(0.5);
        let e = serde_json::from_value::<ContextualReps>(v.clone())
            .unwrap_err()
            .to_string();
        assert!(e.contains("lower triangular"), "{e}");
        v["core"]["policy"]["gain"] = serde_json::json!([[1.0]]);
        assert!(serde_json::from_value::<ContextualReps>(v).is_err());
    }
}
