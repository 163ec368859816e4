//! The joint outcome–context features of contextual Empowered Skills and the thesis's
//! centre rule on (outcome, context) pairs.

use nalgebra::DMatrix;
use rand::seq::index::sample as sample_indices;
use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_len, Error};
use crate::outcome::{median, RbfFeatures};
use crate::rng::{domain, stream};

/// How the joint features φ_l(o, c) = φ^O_l(o)·κ_l(c) are chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointFeatureConfig {
    /// Number of centres k, drawn as (outcome, context) pairs of the batch (default 20).
    pub count: usize,
    /// Pinned features (then `count` is ignored); context widths are in context units.
    pub pinned: Option<JointFeatures>,
    /// Smallest outcome width, in quadrature cells (default 1).
    pub min_width_cells: f64,
    /// Smallest context width, in units of the batch's context standard deviation
    /// (default 0.05).
    pub min_context_width: f64,
    /// Multiplier of the median-rule context widths (default 1, the thesis's rule carried
    /// over to contexts). In a 6-D context space the median distance is about 3.4 standard
    /// deviations, so κ stays 0.4–0.8 across a batch and (*) ties mostly the marginal
    /// outcome density; a smaller multiplier makes the features local in context.
    pub context_width_scale: f64,
}

impl Default for JointFeatureConfig {
    fn default() -> Self {
        JointFeatureConfig {
            count: 20,
            pinned: None,
            min_width_cells: 1.0,
            min_context_width: 0.05,
            context_width_scale: 1.0,
        }
    }
}

/// Joint outcome–context RBF features: φ_l(o, c) = φ^O_l(o) · κ_l(c) with
/// κ_l(c) = exp(−Σ_j ((c_j − z_lj)/s_j)² / (2 u_l²)).
///
/// ```
/// use empowered::contextual::JointFeatures;
/// use empowered::RbfFeatures;
/// let f = JointFeatures::new(
///     RbfFeatures::new(vec![vec![0.0]], vec![1.0]).unwrap(),
///     vec![vec![1.0, 2.0]], vec![0.5], vec![1.0, 1.0],
/// ).unwrap();
/// assert_eq!(f.context_factor(0, &[1.0, 2.0]), 1.0);
/// assert!(f.context_factor(0, &[2.0, 2.0]) < 0.2);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointFeatures {
    /// The outcome RBFs φ^O (the thesis's features).
    pub outcome: RbfFeatures,
    /// Context centres z_l.
    pub context_centers: Vec<Vec<f64>>,
    /// Context widths u_l (in units of `context_scale`).
    pub context_widths: Vec<f64>,
    /// Per-coordinate context scale s_j.
    pub context_scale: Vec<f64>,
}

impl JointFeatures {
    /// Checks shapes, finiteness and positivity.
    pub fn new(
        outcome: RbfFeatures,
        context_centers: Vec<Vec<f64>>,
        context_widths: Vec<f64>,
        context_scale: Vec<f64>,
    ) -> Result<Self, Error> {
        let f = JointFeatures {
            outcome,
            context_centers,
            context_widths,
            context_scale,
        };
        f.validate()?;
        Ok(f)
    }

    pub(crate) fn validate(&self) -> Result<(), Error> {
        let k = self.outcome.len();
        check_len("context_centers", k, self.context_centers.len())?;
        check_len("context_widths", k, self.context_widths.len())?;
        let d = self.context_scale.len();
        for (i, c) in self.context_centers.iter().enumerate() {
            check_len(&format!("context centre {i}"), d, c.len())?;
            check_finite(&format!("context centre {i}"), c)?;
        }
        for (name, v) in [
            ("context_widths", &self.context_widths),
            ("context_scale", &self.context_scale),
        ] {
            if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(Error::InvalidInput(format!(
                    "{name}[{i}] is {}; it must be positive and finite",
                    v[i]
                )));
            }
        }
        Ok(())
    }

    /// Number of features k.
    pub fn len(&self) -> usize {
        self.outcome.len()
    }

    /// Whether there are no features.
    pub fn is_empty(&self) -> bool {
        self.outcome.is_empty()
    }

    /// κ_l(c).
    pub fn context_factor(&self, l: usize, c: &[f64]) -> f64 {
        let z = &self.context_centers[l];
        let u = self.context_widths[l];
        let d2: f64 = c
            .iter()
            .zip(z)
            .zip(&self.context_scale)
            .map(|((a, b), s)| ((a - b) / s).powi(2))
            .sum();
        (-d2 / (2.0 * u * u)).exp()
    }

    /// κ (k×J) for the given contexts.
    pub fn context_matrix(&self, contexts: &[Vec<f64>]) -> DMatrix<f64> {
        DMatrix::from_fn(self.len(), contexts.len(), |l, j| {
            self.context_factor(l, &contexts[j])
        })
    }

    /// Φ (N×k) of outcome–context pairs.
    pub fn matrix(&self, outcomes: &[Vec<f64>], contexts: &[Vec<f64>]) -> DMatrix<f64> {
        let mut phi = self.outcome.matrix(outcomes);
        for (i, c) in contexts.iter().enumerate() {
            for l in 0..self.len() {
                phi[(i, l)] *= self.context_factor(l, c);
            }
        }
        phi
    }
}

/// The thesis's centre rule (§4.2.2) on (outcome, context) pairs: k pairs drawn without
/// replacement (duplicates merged), each width the median distance to the batch's points,
/// in outcome space and, in units of the context standard deviation, in context space.
pub(crate) fn draw_features(
    outcomes: &[Vec<f64>],
    contexts: &[Vec<f64>],
    config: &JointFeatureConfig,
    min_width: f64,
    seed: u64,
    iteration: usize,
) -> Result<JointFeatures, Error> {
    let n = outcomes.len();
    let d = contexts[0].len();
    let scale: Vec<f64> = (0..d)
        .map(|j| {
            let m = contexts.iter().map(|c| c[j]).sum::<f64>() / n as f64;
            let sd = (contexts.iter().map(|c| (c[j] - m).powi(2)).sum::<f64>() / n as f64).sqrt();
            if sd > 1e-12 * (1.0 + m.abs()) {
                sd
            } else {
                1.0
            }
        })
        .collect();
    let mut rng = stream(seed, &[domain::TELL, iteration as u64]);
    let picked = sample_indices(&mut rng, n, config.count.min(n));
    let mut chosen: Vec<usize> = Vec::new();
    for i in picked.iter() {
        let same = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + x.abs()))
        };
        if !chosen
            .iter()
            .any(|&e| same(&outcomes[e], &outcomes[i]) && same(&contexts[e], &contexts[i]))
        {
            chosen.push(i);
        }
    }
    let mut d2 = vec![0.0; n];
    let mut centers = Vec::new();
    let mut widths = Vec::new();
    let mut ccenters = Vec::new();
    let mut cwidths = Vec::new();
    for &i in &chosen {
        for (slot, o) in d2.iter_mut().zip(outcomes) {
            *slot = o
                .iter()
                .zip(&outcomes[i])
                .map(|(a, b)| (a - b).powi(2))
                .sum();
        }
        widths.push(median(&mut d2).sqrt().max(min_width).max(1e-300));
        for (slot, c) in d2.iter_mut().zip(contexts) {
            *slot = c
                .iter()
                .zip(&contexts[i])
                .zip(&scale)
                .map(|((a, b), s)| ((a - b) / s).powi(2))
                .sum();
        }
        cwidths.push(
            (median(&mut d2).sqrt() * config.context_width_scale)
                .max(config.min_context_width)
                .max(1e-300),
        );
        centers.push(outcomes[i].clone());
        ccenters.push(contexts[i].clone());
    }
    JointFeatures::new(RbfFeatures::new(centers, widths)?, ccenters, cwidths, scale)
}
