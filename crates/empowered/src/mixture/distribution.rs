//! The K-component Gaussian mixture π(θ) = Σ_k w_k N(θ; m_k, Σ_k) and its joint
//! distribution over (component, θ).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::dual::log_sum_exp;
use crate::error::{check_finite, check_len, Error};
use crate::gaussian::Gaussian;
use crate::rng::{domain, stream};

/// A Gaussian mixture π(θ) = Σ_k w_k N(θ; m_k, Σ_k) with normalised weights.
///
/// ```
/// use empowered::mixture::GaussianMixture;
/// use empowered::Gaussian;
/// let a = Gaussian::isotropic(vec![-1.0], 0.1).unwrap();
/// let b = Gaussian::isotropic(vec![1.0], 0.1).unwrap();
/// let mix = GaussianMixture::new(vec![0.25, 0.75], vec![a, b]).unwrap();
/// let (thetas, labels) = mix.sample_stratified(8, 3, 0);
/// assert_eq!(labels, vec![0, 0, 1, 1, 1, 1, 1, 1]);
/// assert!(mix.log_pdf(&thetas[0]).unwrap().is_finite());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MixtureRepr", into = "MixtureRepr")]
pub struct GaussianMixture {
    weights: Vec<f64>,
    components: Vec<Gaussian>,
}

/// The serde form of a [`GaussianMixture`], validated on load.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MixtureRepr {
    /// The component weights.
    pub weights: Vec<f64>,
    /// The components.
    pub components: Vec<Gaussian>,
}

impl TryFrom<MixtureRepr> for GaussianMixture {
    type Error = Error;
    fn try_from(r: MixtureRepr) -> Result<Self, Error> {
        GaussianMixture::new(r.weights, r.components)
    }
}

impl From<GaussianMixture> for MixtureRepr {
    fn from(m: GaussianMixture) -> Self {
        MixtureRepr {
            weights: m.weights,
            components: m.components,
        }
    }
}

/// Weights may be off their sum of one by this much (relative) and are renormalised.
const WEIGHT_SUM_TOLERANCE: f64 = 1e-9;

impl GaussianMixture {
    /// A mixture from weights (non-negative, summing to one within 1e-9, renormalised)
    /// and components of one dimension.
    pub fn new(weights: Vec<f64>, components: Vec<Gaussian>) -> Result<Self, Error> {
        if components.is_empty() {
            return Err(Error::InvalidInput(
                "a mixture needs at least one component".into(),
            ));
        }
        check_len("weights", components.len(), weights.len())?;
        check_finite("weights", &weights)?;
        let d = components[0].dim();
        for (k, c) in components.iter().enumerate() {
            check_len(&format!("component {k}"), d, c.dim())?;
        }
        if let Some(k) = weights.iter().position(|&w| w <= 0.0) {
            return Err(Error::InvalidInput(format!(
                "mixture weight {k} is {}; every weight must be > 0 (delete the component instead)",
                weights[k]
            )));
        }
        let total: f64 = weights.iter().sum();
        if (total - 1.0).abs() > WEIGHT_SUM_TOLERANCE {
            return Err(Error::InvalidInput(format!(
                "the mixture weights sum to {total}, not 1"
            )));
        }
        Ok(GaussianMixture {
            weights: weights.iter().map(|w| w / total).collect(),
            components,
        })
    }

    /// One component with weight 1.
    pub fn single(component: Gaussian) -> Self {
        GaussianMixture {
            weights: vec![1.0],
            components: vec![component],
        }
    }

    /// The number of components K.
    pub fn len(&self) -> usize {
        self.components.len()
    }

    /// Always false: a mixture has at least one component.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The parameter dimension.
    pub fn dim(&self) -> usize {
        self.components[0].dim()
    }

    /// The weights w_k (sum 1).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The components N(m_k, Σ_k).
    pub fn components(&self) -> &[Gaussian] {
        &self.components
    }

    /// ln w_k + ln N(θ; m_k, Σ_k) for every k.
    pub fn log_joint(&self, theta: &[f64]) -> Result<Vec<f64>, Error> {
        self.weights
            .iter()
            .zip(&self.components)
            .map(|(w, c)| Ok(w.ln() + c.log_density(theta)?))
            .collect()
    }

    /// ln π(θ).
    pub fn log_pdf(&self, theta: &[f64]) -> Result<f64, Error> {
        Ok(log_sum_exp(&self.log_joint(theta)?))
    }

    /// The responsibilities p(k | θ) = w_k N_k(θ)/π(θ).
    pub fn responsibilities(&self, theta: &[f64]) -> Result<Vec<f64>, Error> {
        let lj = self.log_joint(theta)?;
        let lse = log_sum_exp(&lj);
        Ok(lj.iter().map(|v| (v - lse).exp()).collect())
    }

    /// The component with the largest responsibility for θ.
    pub fn most_responsible(&self, theta: &[f64]) -> Result<usize, Error> {
        let lj = self.log_joint(theta)?;
        Ok(argmax(&lj))
    }

    /// How many of `n` samples each component draws: the largest-remainder rounding of
    /// n·w_k, so that the counts sum to n and differ from n·w_k by less than one.
    pub fn allocation(&self, n: usize) -> Vec<usize> {
        let exact: Vec<f64> = self.weights.iter().map(|w| w * n as f64).collect();
        let mut counts: Vec<usize> = exact.iter().map(|x| x.floor() as usize).collect();
        let mut left = n.saturating_sub(counts.iter().sum());
        let mut order: Vec<usize> = (0..exact.len()).collect();
        // Largest remainder first; ties to the lower index, so the rounding is deterministic.
        order.sort_by(|&a, &b| {
            let (ra, rb) = (exact[a] - exact[a].floor(), exact[b] - exact[b].floor());
            rb.total_cmp(&ra).then(a.cmp(&b))
        });
        for &k in order.iter().cycle() {
            if left == 0 {
                break;
            }
            counts[k] += 1;
            left -= 1;
        }
        counts
    }

    /// `n` samples of the joint over (component, θ), stratified over the components:
    /// component k draws [`GaussianMixture::allocation`]`[k]` of them, in blocks in
    /// component order, and sample i comes from the stream `(seed, ASK, iteration, i)`.
    /// Returns the samples and their component labels.
    pub fn sample_stratified(
        &self,
        n: usize,
        seed: u64,
        iteration: usize,
    ) -> (Vec<Vec<f64>>, Vec<usize>) {
        let labels: Vec<usize> = self
            .allocation(n)
            .iter()
            .enumerate()
            .flat_map(|(k, &c)| std::iter::repeat_n(k, c))
            .collect();
        let thetas = labels
            .iter()
            .enumerate()
            .map(|(i, &k)| {
                self.components[k].sample(&mut stream(
                    seed,
                    &[domain::ASK, iteration as u64, i as u64],
                ))
            })
            .collect();
        (thetas, labels)
    }

    /// H(w) + Σ_k w_k H(N_k): the entropy of the joint over (component, θ), an upper
    /// bound on the mixture's entropy (they are equal when the components do not
    /// overlap).
    pub fn joint_entropy(&self) -> f64 {
        self.weights
            .iter()
            .zip(&self.components)
            .map(|(w, c)| w * (c.entropy() - w.ln()))
            .sum()
    }

    /// The mixture's mean and covariance (its moment-matched Gaussian).
    pub fn moment_matched(&self) -> Result<Gaussian, Error> {
        let d = self.dim();
        let mut mean = DVector::zeros(d);
        for (w, c) in self.weights.iter().zip(&self.components) {
            mean += c.mean() * *w;
        }
        let mut cov = DMatrix::zeros(d, d);
        for (w, c) in self.weights.iter().zip(&self.components) {
            let dm = c.mean() - &mean;
            cov += (c.cov() + &dm * dm.transpose()) * *w;
        }
        Gaussian::new(mean, (&cov + cov.transpose()) * 0.5)
    }

    /// The mixture with component `k` removed and the other weights renormalised.
    ///
    /// KL(π_new ‖ π) ≤ −ln(1 − w_k), since π ≥ (1 − w_k)·π_new everywhere.
    pub fn without(&self, k: usize) -> Result<GaussianMixture, Error> {
        if self.len() < 2 || k >= self.len() {
            return Err(Error::InvalidInput(format!(
                "cannot delete component {k} of a {}-component mixture",
                self.len()
            )));
        }
        let rest = 1.0 - self.weights[k];
        let weights = (0..self.len())
            .filter(|&j| j != k)
            .map(|j| self.weights[j] / rest)
            .collect::<Vec<_>>();
        let components = (0..self.len())
            .filter(|&j| j != k)
            .map(|j| self.components[j].clone())
            .collect();
        GaussianMixture::new(normalised(weights), components)
    }

    /// The mixture (1 − δ)·π + δ·g: a component `g` added with weight δ ∈ (0, 1).
    ///
    /// KL(π_new ‖ π) ≤ δ·KL(g ‖ π) ≤ δ·min_k [KL(g ‖ N_k) − ln w_k] by the convexity of
    /// the KL in its first argument and π ≥ w_k N_k ([`GaussianMixture::add_kl_bound`]).
    pub fn with_component(&self, g: Gaussian, delta: f64) -> Result<GaussianMixture, Error> {
        if !(delta > 0.0 && delta < 1.0) {
            return Err(Error::param(
                "delta",
                delta,
                "the weight of an added component must lie in (0, 1)",
            ));
        }
        let mut weights: Vec<f64> = self.weights.iter().map(|w| w * (1.0 - delta)).collect();
        weights.push(delta);
        let mut components = self.components.clone();
        components.push(g);
        GaussianMixture::new(normalised(weights), components)
    }

    /// min_k [KL(g ‖ N_k) − ln w_k] ≥ KL(g ‖ π): the per-unit-weight bound on the KL of
    /// adding `g` ([`GaussianMixture::with_component`]).
    pub fn add_kl_bound(&self, g: &Gaussian) -> f64 {
        self.weights
            .iter()
            .zip(&self.components)
            .map(|(w, c)| g.kl(c) - w.ln())
            .fold(f64::INFINITY, f64::min)
    }
}

/// The index of the largest entry (the first of ties).
pub(crate) fn argmax(xs: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in xs.iter().enumerate() {
        if *v > xs[best] {
            best = i;
        }
    }
    best
}

/// Weights divided by their sum (which must be positive).
pub(crate) fn normalised(w: Vec<f64>) -> Vec<f64> {
    let s: f64 = w.iter().sum();
    w.into_iter().map(|v| v / s).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two() -> GaussianMixture {
        GaussianMixture::new(
            vec![0.3, 0.7],
            vec![
                Gaussian::isotropic(vec![-2.0, 0.0], 0.5).unwrap(),
                Gaussian::isotropic(vec![2.0, 1.0], 0.2).unwrap(),
            ],
        )
        .unwrap()
    }

    #[test]
    fn the_allocation_sums_to_n_and_rounds_each_share() {
        let m = GaussianMixture::new(
            vec![0.5, 0.3, 0.2],
            vec![Gaussian::isotropic(vec![0.0], 1.0).unwrap(); 3],
        )
        .unwrap();
        for n in [1, 2, 7, 10, 50, 201] {
            let c = m.allocation(n);
            assert_eq!(c.iter().sum::<usize>(), n);
            for (k, &ck) in c.iter().enumerate() {
                assert!(
                    (ck as f64 - m.weights()[k] * n as f64).abs() < 1.0,
                    "{n} {c:?}"
                );
            }
        }
    }

    #[test]
    fn responsibilities_sum_to_one_and_the_density_integrates() {
        let m = two();
        let r = m.responsibilities(&[0.1, 0.2]).unwrap();
        assert!((r.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // A midpoint rule over [−6, 6] × [−5, 5]: at least 5.6 std from every mean, so
        // the mass outside is below 1e-7.
        let h = 0.05;
        let mut total = 0.0;
        for i in 0..240 {
            for j in 0..200 {
                let x = [-6.0 + (i as f64 + 0.5) * h, -5.0 + (j as f64 + 0.5) * h];
                total += m.log_pdf(&x).unwrap().exp() * h * h;
            }
        }
        assert!((total - 1.0).abs() < 1e-6, "{total}");
    }

    #[test]
    fn the_moments_match_those_of_the_samples() {
        let m = two();
        let (thetas, _) = m.sample_stratified(20_000, 5, 0);
        let mm = m.moment_matched().unwrap();
        let mean0 = thetas.iter().map(|t| t[0]).sum::<f64>() / thetas.len() as f64;
        assert!(
            (mean0 - mm.mean()[0]).abs() < 0.02,
            "{mean0} {}",
            mm.mean()[0]
        );
    }

    #[test]
    fn bad_weights_are_refused() {
        let c = vec![Gaussian::isotropic(vec![0.0], 1.0).unwrap(); 2];
        assert!(GaussianMixture::new(vec![0.5, 0.6], c.clone()).is_err());
        assert!(GaussianMixture::new(vec![1.0, 0.0], c.clone()).is_err());
        assert!(GaussianMixture::new(vec![f64::NAN, 0.5], c.clone()).is_err());
        assert!(GaussianMixture::new(vec![1.0], c).is_err());
        let json = r#"{"weights":[0.5,0.6],"components":[]}"#;
        assert!(serde_json::from_str::<GaussianMixture>(json).is_err());
    }
}
