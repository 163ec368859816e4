//! The conditional fit: weighted linear regression of θ on the context features with
//! its regularisers and the covariance floor (docs/contextual.md §3).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::{feature_matrix, LinearGaussianPolicy};
use crate::algorithm::UpdateReport;
use crate::error::{check_len, Error};
use crate::gaussian::{CovarianceFloor, FitReport, Gaussian};

/// How the conditional fit is regularised. Both terms transform with θ (see
/// `docs/contextual.md` §3), so neither breaks the fit's affine equivariance.
///
/// ```
/// use empowered::contextual::FitRegularizer;
/// let r: FitRegularizer = serde_json::from_str(r#"{"ridge": 0.5}"#).unwrap();
/// assert_eq!(r.covariance_floor.relative_to_reference, 1e-14); // the plain fit's κ
/// r.validate().unwrap();
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FitRegularizer {
    /// Ridge on the gain A, toward the previous policy's gain, in pseudo-samples per
    /// context feature (in standardised feature units: the penalty is
    /// `ridge / N_eff · ‖B − B_old‖²` against a data term of weight 1, with N_eff the
    /// weights' effective sample size). The intercept is not penalised. Default 1: one
    /// pseudo-sample at the previous gain, so a batch with few effective samples per
    /// feature moves the gain part of the way instead of fitting its noise.
    pub ridge: f64,
    /// The covariance floor, the same rule and default as the plain weighted fit's
    /// ([`CovarianceFloor`]: κ = 1e-14 of Σ₀ in Σ₀'s metric, tenfold retries), with Σ₀
    /// the initial covariance as the reference.
    pub covariance_floor: CovarianceFloor,
}

impl Default for FitRegularizer {
    fn default() -> Self {
        FitRegularizer {
            ridge: 1.0,
            covariance_floor: CovarianceFloor::default(),
        }
    }
}

impl FitRegularizer {
    /// Checks the ridge (finite, ≥ 0) and the floor.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(Error::param(
                "regularizer.ridge",
                self.ridge,
                "must be a finite number ≥ 0",
            ));
        }
        self.covariance_floor.validate()
    }
}

/// What the conditional fit did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConditionalFit {
    /// Effective sample size 1/Σw̃².
    pub effective_sample_size: f64,
    /// The residual covariance's normaliser Z = 1 − Σ_i w̃_i H_ii (H the weighted hat
    /// matrix of the regression; 1 − Σw̃² without context features, thesis eq. 3.5).
    pub normaliser: f64,
    /// How many eigen-directions (relative to Σ₀) the floor raised.
    pub floored_directions: usize,
    /// How many tenfold raises of the floor the factorisation needed.
    pub floor_retries: usize,
    /// Policy features dropped because they were constant under the weights.
    pub dropped_features: usize,
    /// Whether the previous covariance was kept (the weights left no residual spread to
    /// estimate, or the floored covariance did not factorise).
    pub fallback_used: bool,
}

/// Σ₀ as a zero-mean Gaussian from its Cholesky factor (the floor's reference).
pub(crate) fn reference_from_chol(l0: &DMatrix<f64>) -> Result<Gaussian, Error> {
    let d = l0.nrows();
    let cov = l0 * l0.transpose();
    Gaussian::new(DVector::zeros(d), (&cov + cov.transpose()) * 0.5)
}

/// Weighted linear regression of θ on (1, φ(c)) and the residual covariance, regularised
/// as documented on [`FitRegularizer`]. `reference` is N(0, Σ₀), the floor's metric.
pub(crate) fn fit_conditional(
    old: &LinearGaussianPolicy,
    reference: &Gaussian,
    contexts: &[Vec<f64>],
    thetas: &[Vec<f64>],
    weights: &[f64],
    reg: &FitRegularizer,
) -> Result<(LinearGaussianPolicy, ConditionalFit), Error> {
    let n = thetas.len();
    let d = old.dim();
    check_len("reference dimension", d, reference.dim())?;
    let x = feature_matrix(old.features.as_ref(), contexts);
    let p = x.ncols();
    let total: f64 = weights.iter().sum();
    if !(total.is_finite() && total > 0.0) {
        return Err(Error::InvalidInput(
            "weights must have a positive sum".into(),
        ));
    }
    let w: Vec<f64> = weights.iter().map(|v| v / total).collect();
    let sum_w2: f64 = w.iter().map(|v| v * v).sum();
    let n_eff = 1.0 / sum_w2;
    let theta = DMatrix::from_fn(n, d, |i, j| thetas[i][j]);
    // Weighted-centred, weighted-scaled features: the intercept then decouples and the
    // ridge is in units of each feature's spread.
    let mut kept = Vec::new();
    let mut means = Vec::new();
    let mut scales = Vec::new();
    for j in 0..p {
        let m: f64 = (0..n).map(|i| w[i] * x[(i, j)]).sum();
        let var: f64 = (0..n).map(|i| w[i] * (x[(i, j)] - m).powi(2)).sum();
        let s = var.sqrt();
        if s > 1e-12 * (1.0 + m.abs()) {
            kept.push(j);
            means.push(m);
            scales.push(s);
        }
    }
    let q = kept.len();
    let z = DMatrix::from_fn(n, q, |i, a| (x[(i, kept[a])] - means[a]) / scales[a]);
    let theta_mean = DVector::from_fn(d, |j, _| (0..n).map(|i| w[i] * theta[(i, j)]).sum());
    let mut gain = DMatrix::zeros(d, p);
    // Σ_i w̃_i H_ii of the weighted hat matrix: w̃_i² for the intercept, plus the
    // features' leverage w̃_i² z_iᵀ (ZᵀW̃Z + λI)⁻¹ z_i.
    let mut leverage = sum_w2;
    if q > 0 {
        let mut wz = z.clone();
        for i in 0..n {
            for a in 0..q {
                wz[(i, a)] *= w[i];
            }
        }
        let lambda = reg.ridge / n_eff;
        let mut gram = wz.transpose() * &z;
        for a in 0..q {
            gram[(a, a)] += lambda;
        }
        // The previous gain in standardised units: the ridge's target.
        let b_old = DMatrix::from_fn(q, d, |a, r| old.gain[(r, kept[a])] * scales[a]);
        let rhs = wz.transpose() * &theta + &b_old * lambda; // q×d
        let singular = || {
            Error::InvalidInput(
                "the weighted regression of θ on the context features is singular; add a ridge"
                    .into(),
            )
        };
        let chol = gram.clone().cholesky();
        let b = chol
            .as_ref()
            .map(|c| c.solve(&rhs))
            .or_else(|| gram.clone().lu().solve(&rhs))
            .ok_or_else(singular)?;
        let ginv_zt = chol
            .as_ref()
            .map(|c| c.solve(&z.transpose()))
            .or_else(|| gram.clone().lu().solve(&z.transpose()))
            .ok_or_else(singular)?; // q×n
        for i in 0..n {
            let h: f64 = (0..q).map(|a| z[(i, a)] * ginv_zt[(a, i)]).sum();
            leverage += w[i] * w[i] * h;
        }
        for (a, &j) in kept.iter().enumerate() {
            for r in 0..d {
                gain[(r, j)] = b[(a, r)] / scales[a];
            }
        }
    }
    let mut offset = theta_mean.clone();
    for (a, &j) in kept.iter().enumerate() {
        for r in 0..d {
            offset[r] -= gain[(r, j)] * means[a];
        }
    }
    let norm = 1.0 - leverage;
    let mut report = FitReport {
        effective_sample_size: n_eff,
        floor_applied: false,
        floored_directions: 0,
        floor_retries: 0,
        fallback_used: false,
    };
    let cov = if norm > 1e-12 {
        let resid = DMatrix::from_fn(d, n, |r, i| {
            let mut m = offset[r];
            for j in 0..p {
                m += gain[(r, j)] * x[(i, j)];
            }
            w[i].sqrt() * (theta[(i, r)] - m)
        });
        (&resid * resid.transpose()) / norm
    } else {
        report.fallback_used = true;
        old.cov().clone()
    };
    let noise = Gaussian::floored(
        DVector::zeros(d),
        cov,
        &reg.covariance_floor,
        &old.noise,
        reference,
        &mut report,
    )?
    .with_factorization_margin(reference)?
    .0;
    let fit = ConditionalFit {
        effective_sample_size: n_eff,
        normaliser: norm,
        floored_directions: report.floored_directions,
        floor_retries: report.floor_retries,
        dropped_features: p - q,
        fallback_used: report.fallback_used,
    };
    Ok((
        LinearGaussianPolicy {
            offset,
            gain,
            noise,
            context_dim: old.context_dim,
            features: old.features.clone(),
        },
        fit,
    ))
}

/// Fills the report fields of a conditional fit.
pub(crate) fn report_fit(
    report: &mut UpdateReport,
    old: &LinearGaussianPolicy,
    new: &LinearGaussianPolicy,
    contexts: &[Vec<f64>],
    fit: &ConditionalFit,
) {
    report.effective_sample_size = Some(fit.effective_sample_size);
    report.covariance_floor_applied = fit.floored_directions > 0 || fit.floor_retries > 0;
    report.covariance_floor_directions = fit.floored_directions;
    if fit.floor_retries > 0 {
        report.notes.push(format!(
            "the covariance floor was raised tenfold {} time(s) before Σ factorised",
            fit.floor_retries
        ));
    }
    if fit.floored_directions > 0 {
        report.notes.push(format!(
            "the covariance floor (relative to Σ₀) raised {} of {} directions",
            fit.floored_directions,
            new.dim()
        ));
    }
    if fit.dropped_features > 0 {
        report.notes.push(format!(
            "{} policy feature(s) were constant under the weights and got gain 0",
            fit.dropped_features
        ));
    }
    if fit.fallback_used {
        report
            .notes
            .push("one sample held all the weight; the previous covariance was kept".into());
    }
    report.entropy_after = new.entropy();
    report.gaussian_kl = new.mean_kl(old, contexts);
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    use crate::contextual::ContextFeatures;
    use crate::rng::stream;

    fn policy(d: usize, c: usize) -> LinearGaussianPolicy {
        LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0; d], 1.0).unwrap(), c).unwrap()
    }

    #[test]
    fn regression_recovers_a_linear_map() {
        let old = policy(2, 2);
        let contexts: Vec<Vec<f64>> = (0..30)
            .map(|i| vec![(i % 7) as f64 - 3.0, (i % 5) as f64 * 0.5])
            .collect();
        let thetas: Vec<Vec<f64>> = contexts
            .iter()
            .map(|c| vec![1.0 + 2.0 * c[0] - c[1], -0.5 + 0.3 * c[1]])
            .collect();
        let w: Vec<f64> = (0..30).map(|i| 1.0 + (i % 3) as f64).collect();
        let reference = old.noise.clone();
        let (new, fit) = fit_conditional(
            &old,
            &reference,
            &contexts,
            &thetas,
            &w,
            &FitRegularizer {
                ridge: 0.0,
                covariance_floor: CovarianceFloor {
                    relative_to_reference: 1e-12,
                    ..CovarianceFloor::default()
                },
            },
        )
        .unwrap();
        let m = new.mean(&[0.7, 0.2]).unwrap();
        assert!((m[0] - (1.0 + 1.4 - 0.2)).abs() < 1e-10, "{m:?}");
        assert!((m[1] - (-0.5 + 0.06)).abs() < 1e-10, "{m:?}");
        // Exact fit: no residual, so the floor holds every direction.
        assert_eq!(fit.floored_directions, 2);
    }

    #[test]
    fn regression_is_affine_equivariant_in_theta() {
        let old = policy(3, 2);
        let contexts: Vec<Vec<f64>> = (0..25)
            .map(|i| vec![((i * 7) % 11) as f64 / 3.0, ((i * 5) % 9) as f64 - 4.0])
            .collect();
        let thetas: Vec<Vec<f64>> = (0..25)
            .map(|i| {
                let c = &contexts[i];
                vec![
                    c[0] + ((i * 13) % 17) as f64 / 10.0,
                    0.5 * c[1] - ((i * 3) % 7) as f64 / 5.0,
                    ((i * 11) % 19) as f64 / 7.0,
                ]
            })
            .collect();
        let w: Vec<f64> = (0..25).map(|i| ((i * 17) % 23) as f64 + 0.5).collect();
        let m = DMatrix::from_row_slice(3, 3, &[2.0, 0.3, 0.0, -1.0, 0.5, 0.2, 0.1, 0.0, 3.0]);
        let b = DVector::from_vec(vec![5.0, -2.0, 0.7]);
        let reg = FitRegularizer {
            ridge: 0.1,
            covariance_floor: CovarianceFloor {
                relative_to_reference: 0.5,
                ..CovarianceFloor::default()
            },
        };
        let sigma0 = DMatrix::from_row_slice(3, 3, &[1.0, 0.2, 0.0, 0.2, 2.0, 0.1, 0.0, 0.1, 0.5]);
        let ref_a = Gaussian::new(DVector::zeros(3), sigma0.clone()).unwrap();
        let (a, fa) = fit_conditional(&old, &ref_a, &contexts, &thetas, &w, &reg).unwrap();
        let thetas2: Vec<Vec<f64>> = thetas
            .iter()
            .map(|t| {
                (&m * DVector::from_column_slice(t) + &b)
                    .as_slice()
                    .to_vec()
            })
            .collect();
        let sigma0b = &m * &sigma0 * m.transpose();
        let ref_b = Gaussian::new(DVector::zeros(3), sigma0b).unwrap();
        let old2 =
            LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0; 3], 1.0).unwrap(), 2)
                .unwrap();
        let (bfit, fb) = fit_conditional(&old2, &ref_b, &contexts, &thetas2, &w, &reg).unwrap();
        assert!(
            fa.floored_directions > 0,
            "the floor should act in this test"
        );
        assert_eq!(fa.floored_directions, fb.floored_directions);
        for c in &contexts[..5] {
            let ma = DVector::from_vec(a.mean(c).unwrap());
            let mb = DVector::from_vec(bfit.mean(c).unwrap());
            assert!((&m * ma + &b - mb).amax() < 1e-9);
        }
        let ca = &m * a.cov() * m.transpose();
        assert!((ca - bfit.cov()).amax() < 1e-9 * bfit.cov().amax());
    }

    /// `n` contexts in [−1, 1]² and θ_i = A c_i + ε_i with ε ~ N(0, cov), seeded.
    fn conditional_data(cov: &DMatrix<f64>, n: usize, seed: u64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let d = cov.nrows();
        let noise = Gaussian::new(DVector::zeros(d), cov.clone()).unwrap();
        let mut r = stream(seed, &[]);
        let mut contexts = Vec::new();
        let mut thetas = Vec::new();
        for _ in 0..n {
            use rand::RngExt;
            let c = vec![2.0 * r.random::<f64>() - 1.0, 2.0 * r.random::<f64>() - 1.0];
            let e = noise.sample(&mut r);
            thetas.push(
                (0..d)
                    .map(|k| e[k] + 0.3 * c[0] * (k % 3) as f64 - 0.2 * c[1])
                    .collect(),
            );
            contexts.push(c);
        }
        (contexts, thetas)
    }

    #[test]
    fn covariance_floor_does_not_decide_entropy_differences() {
        // The contextual twin of gaussian.rs's test: 30 parameters, 20 samples, so the
        // residuals (mean zero under the weights) span at most 19 directions and 11 are
        // unseen. A policy that keeps three directions wide against a narrow one; the
        // floor's κ must not change their entropy difference.
        let d = 30;
        let mut r = stream(11, &[]);
        let m: DMatrix<f64> = DMatrix::from_fn(d, d, |_, _| {
            rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut r)
        });
        let sigma0 = &m * m.transpose() + DMatrix::identity(d, d) * 0.5;
        let reference = Gaussian::new(DVector::zeros(d), sigma0.clone()).unwrap();
        let narrow = &sigma0 * 1e-2;
        let mut wide3 = narrow.clone();
        let l = reference.cholesky_factor().clone();
        for k in 0..3 {
            let v = l.column(k).into_owned();
            wide3 += &v * v.transpose() * 0.5;
        }
        let old = LinearGaussianPolicy::constant(reference.clone(), 2).unwrap();
        let w: Vec<f64> = (0..20).map(|i| 1.0 + (i % 3) as f64).collect();
        let diff = |kappa: f64| {
            let reg = FitRegularizer {
                covariance_floor: CovarianceFloor {
                    relative_to_reference: kappa,
                    ..CovarianceFloor::default()
                },
                ..FitRegularizer::default()
            };
            let (ca, ta) = conditional_data(&wide3, 20, 1);
            let (cb, tb) = conditional_data(&narrow, 20, 2);
            let (a, fa) = fit_conditional(&old, &reference, &ca, &ta, &w, &reg).unwrap();
            let (b, fb) = fit_conditional(&old, &reference, &cb, &tb, &w, &reg).unwrap();
            assert_eq!((fa.floored_directions, fb.floored_directions), (11, 11));
            assert_eq!((fa.floor_retries, fb.floor_retries), (0, 0));
            assert!(!fa.fallback_used && !fb.fallback_used);
            a.entropy() - b.entropy()
        };
        let (d1, d2) = (diff(1e-6), diff(1e-8));
        // Each fit's entropy moves by 11·ln(100)/2 ≈ 25 nats between the two κ.
        assert!((d1 - d2).abs() < 1e-6, "{d1} vs {d2}");
        assert!(
            d1 > 1.0,
            "the wide fit should have the larger entropy: {d1}"
        );
    }

    #[test]
    fn leverage_normaliser_makes_the_residual_variance_unbiased() {
        // θ = 1 + 2c₁ − c₂ + 0.5c₃ + ε, ε ~ N(0, 1), 10 samples per batch, 3 features:
        // the residuals keep 10 − 4 of 10 degrees of freedom. The normaliser 1 − Σw̃²
        // alone would give 6/9 of the variance on average.
        let old = LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0], 1.0).unwrap(), 3)
            .unwrap();
        let reference = old.noise.clone();
        let reg = FitRegularizer {
            ridge: 0.0,
            ..FitRegularizer::default()
        };
        let batches = 2000;
        let mut total = 0.0;
        for b in 0..batches {
            let mut r = stream(5, &[b as u64]);
            let contexts: Vec<Vec<f64>> = (0..10)
                .map(|_| {
                    (0..3)
                        .map(|_| {
                            rand_distr::Distribution::<f64>::sample(
                                &rand_distr::StandardNormal,
                                &mut r,
                            )
                        })
                        .collect()
                })
                .collect();
            let thetas: Vec<Vec<f64>> = contexts
                .iter()
                .map(|c| {
                    let e: f64 =
                        rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut r);
                    vec![1.0 + 2.0 * c[0] - c[1] + 0.5 * c[2] + e]
                })
                .collect();
            let (fit, rep) =
                fit_conditional(&old, &reference, &contexts, &thetas, &[1.0; 10], &reg).unwrap();
            assert!((rep.normaliser - 0.6).abs() < 1e-9, "{}", rep.normaliser);
            total += fit.cov()[(0, 0)];
        }
        let mean = total / batches as f64;
        // Standard error of the mean: √(2/6)/√2000 ≈ 0.013.
        assert!((mean - 1.0).abs() < 0.05, "mean fitted variance {mean}");
    }

    #[test]
    fn ridge_pulls_the_gain_toward_the_previous_one() {
        let gain = DMatrix::from_row_slice(1, 2, &[0.5, -0.25]);
        let old = LinearGaussianPolicy::new(
            DVector::from_vec(vec![0.0]),
            gain.clone(),
            DMatrix::identity(1, 1),
            2,
            Arc::new(ContextFeatures::Linear),
        )
        .unwrap();
        let contexts: Vec<Vec<f64>> = (0..12)
            .map(|i| vec![(i % 4) as f64 - 1.5, (i % 3) as f64 - 1.0])
            .collect();
        let thetas: Vec<Vec<f64>> = contexts
            .iter()
            .enumerate()
            .map(|(i, c)| vec![3.0 * c[0] + c[1] + 0.1 * (i % 5) as f64])
            .collect();
        let fit = |ridge: f64| {
            let reg = FitRegularizer {
                ridge,
                ..FitRegularizer::default()
            };
            let (p, _) =
                fit_conditional(&old, &old.noise, &contexts, &thetas, &[1.0; 12], &reg).unwrap();
            p.gain().clone()
        };
        let free = fit(0.0);
        assert!((free[(0, 0)] - 3.0).abs() < 0.1 && (free[(0, 1)] - 1.0).abs() < 0.2);
        let held = fit(1e12);
        assert!((&held - &gain).amax() < 1e-6, "{held}");
        let default = fit(1.0);
        // One pseudo-sample against 12: most of the way to the data's gain.
        assert!(default[(0, 0)] > 0.5 && default[(0, 0)] < free[(0, 0)]);
    }
}
