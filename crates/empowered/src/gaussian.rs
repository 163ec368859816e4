//! Multivariate Gaussian search distributions.
//!
//! The covariance is held together with its Cholesky factor `L` (Σ = L Lᵀ), so sampling,
//! log-densities, entropies and KL divergences cost one triangular solve each and never
//! form Σ⁻¹ explicitly.

use nalgebra::{Cholesky, DMatrix, DVector};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_len, Error};

const LN_2PI: f64 = 1.837_877_066_409_345_3;

/// A multivariate normal distribution N(m, Σ) with full covariance.
///
/// ```
/// use empowered::Gaussian;
/// let g = Gaussian::isotropic(vec![0.0, 0.0], 1.0).unwrap();
/// // ½·ln det(2πe·I) in 2-D
/// assert!((g.entropy() - (1.0 + (2.0 * std::f64::consts::PI).ln())).abs() < 1e-12);
/// assert_eq!(g.kl(&g), 0.0);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GaussianRepr", into = "GaussianRepr")]
pub struct Gaussian {
    mean: DVector<f64>,
    cov: DMatrix<f64>,
    chol: DMatrix<f64>,
}

/// The serialised form: `{"mean": [..], "cov": [[..], ..]}` (row-major).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianRepr {
    /// Mean vector.
    pub mean: Vec<f64>,
    /// Covariance rows.
    pub cov: Vec<Vec<f64>>,
}

impl TryFrom<GaussianRepr> for Gaussian {
    type Error = Error;
    fn try_from(r: GaussianRepr) -> Result<Self, Error> {
        Gaussian::from_rows(r.mean, &r.cov)
    }
}

impl From<Gaussian> for GaussianRepr {
    fn from(g: Gaussian) -> Self {
        GaussianRepr {
            mean: g.mean.as_slice().to_vec(),
            cov: g.cov_rows(),
        }
    }
}

/// A mean of dimension d ≥ 1 and a finite d×d `what` (the covariance or its factor).
fn check_mean_and_matrix(mean: &DVector<f64>, m: &DMatrix<f64>, what: &str) -> Result<(), Error> {
    let d = mean.len();
    if d == 0 {
        return Err(Error::InvalidInput("a Gaussian needs dimension ≥ 1".into()));
    }
    if m.nrows() != d || m.ncols() != d {
        return Err(Error::InvalidInput(format!(
            "{what} is {}×{}, but the mean has dimension {d}",
            m.nrows(),
            m.ncols()
        )));
    }
    check_finite("mean", mean.as_slice())?;
    check_finite(what, m.as_slice())
}

impl Gaussian {
    /// Builds N(mean, cov). The covariance must be symmetric (to 1e-9 relative) and
    /// positive definite; it is symmetrised exactly.
    pub fn new(mean: DVector<f64>, cov: DMatrix<f64>) -> Result<Self, Error> {
        check_mean_and_matrix(&mean, &cov, "covariance")?;
        let scale = cov.amax().max(f64::MIN_POSITIVE);
        let asym = (&cov - cov.transpose()).amax();
        if asym > 1e-9 * scale {
            return Err(Error::NotPositiveDefinite(format!(
                "it is not symmetric (max |Σ − Σᵀ| = {asym:e})"
            )));
        }
        let cov = (&cov + cov.transpose()) * 0.5;
        let chol = Cholesky::new(cov.clone())
            .ok_or_else(|| Error::NotPositiveDefinite("Cholesky factorisation failed".into()))?
            .l();
        if chol.diagonal().iter().any(|&v| !(v.is_finite() && v > 0.0)) {
            return Err(Error::NotPositiveDefinite("a pivot is not positive".into()));
        }
        Ok(Gaussian { mean, cov, chol })
    }

    /// Builds N(mean, L·Lᵀ) from a lower-triangular factor L with a positive, finite
    /// diagonal, keeping L as the factor (no refactorisation). Unlike [`Gaussian::new`] it
    /// accepts a covariance whose condition number is near 1/ε_mach, where a Cholesky
    /// factorisation of L·Lᵀ can fail in floating point although the matrix is positive
    /// definite.
    ///
    /// ```
    /// use nalgebra::{DMatrix, DVector};
    /// use empowered::Gaussian;
    /// let l = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 1.0, 1e-9]);
    /// let g = Gaussian::from_cholesky(DVector::zeros(2), l).unwrap();
    /// assert!(Gaussian::new(DVector::zeros(2), g.cov().clone()).is_err());
    /// assert!(g.log_det().is_finite());
    /// ```
    pub fn from_cholesky(mean: DVector<f64>, l: DMatrix<f64>) -> Result<Self, Error> {
        check_mean_and_matrix(&mean, &l, "factor")?;
        if l.diagonal().iter().any(|&v| v <= 0.0) {
            return Err(Error::NotPositiveDefinite(
                "a diagonal entry of the factor is not positive".into(),
            ));
        }
        let chol = l.lower_triangle();
        let cov = &chol * chol.transpose();
        let cov = (&cov + cov.transpose()) * 0.5;
        Ok(Gaussian { mean, cov, chol })
    }

    /// Builds N(mean, cov) from plain vectors; `cov` is given by rows.
    pub fn from_rows(mean: Vec<f64>, cov: &[Vec<f64>]) -> Result<Self, Error> {
        let d = mean.len();
        check_len("covariance rows", d, cov.len())?;
        for (i, row) in cov.iter().enumerate() {
            check_len(&format!("covariance row {i}"), d, row.len())?;
        }
        let m = DMatrix::from_fn(d, d, |i, j| cov[i][j]);
        Gaussian::new(DVector::from_vec(mean), m)
    }

    /// N(mean, σ²·I).
    pub fn isotropic(mean: Vec<f64>, variance: f64) -> Result<Self, Error> {
        let d = mean.len();
        Gaussian::diagonal(mean, vec![variance; d])
    }

    /// N(mean, diag(variances)).
    pub fn diagonal(mean: Vec<f64>, variances: Vec<f64>) -> Result<Self, Error> {
        check_len("variances", mean.len(), variances.len())?;
        if let Some(i) = variances.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(Error::NotPositiveDefinite(format!(
                "variance {i} is {}, every variance must be positive and finite",
                crate::error::short(variances[i])
            )));
        }
        Gaussian::new(
            DVector::from_vec(mean),
            DMatrix::from_diagonal(&DVector::from_vec(variances)),
        )
    }

    /// Dimension d.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The mean m.
    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }

    /// The covariance Σ.
    pub fn cov(&self) -> &DMatrix<f64> {
        &self.cov
    }

    /// The lower Cholesky factor L with Σ = L·Lᵀ.
    pub fn cholesky_factor(&self) -> &DMatrix<f64> {
        &self.chol
    }

    /// The lower Cholesky factor L as rows of plain vectors (zeros above the diagonal).
    pub fn cholesky_rows(&self) -> Vec<Vec<f64>> {
        (0..self.dim())
            .map(|i| self.chol.row(i).iter().copied().collect())
            .collect()
    }

    /// Σ as rows of plain vectors.
    pub fn cov_rows(&self) -> Vec<Vec<f64>> {
        (0..self.dim())
            .map(|i| self.cov.row(i).iter().copied().collect())
            .collect()
    }

    /// ln det Σ = 2·Σ ln L_ii.
    pub fn log_det(&self) -> f64 {
        2.0 * self.chol.diagonal().iter().map(|v| v.ln()).sum::<f64>()
    }

    /// Draws one sample m + L·z with z ~ N(0, I).
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        let z: DVector<f64> = DVector::from_fn(self.dim(), |_, _| StandardNormal.sample(rng));
        (&self.mean + &self.chol * z).as_slice().to_vec()
    }

    /// Solves L·y = x − m, the whitened deviation.
    fn whiten(&self, x: &[f64]) -> DVector<f64> {
        let dx = DVector::from_column_slice(x) - &self.mean;
        self.chol
            .solve_lower_triangular(&dx)
            .unwrap_or_else(|| DVector::from_element(self.dim(), f64::INFINITY))
    }

    /// Log-density ln N(x; m, Σ). `x` must have length d.
    pub fn log_density(&self, x: &[f64]) -> Result<f64, Error> {
        check_len("x", self.dim(), x.len())?;
        check_finite("x", x)?;
        let y = self.whiten(x);
        Ok(-0.5 * (self.dim() as f64 * LN_2PI + self.log_det() + y.norm_squared()))
    }

    /// Differential entropy ½·ln det(2πe·Σ), in nats.
    pub fn entropy(&self) -> f64 {
        0.5 * (self.dim() as f64 * (1.0 + LN_2PI) + self.log_det())
    }

    /// KL(self ‖ other) = ½[tr(Σ₂⁻¹Σ₁) + (m₂−m₁)ᵀΣ₂⁻¹(m₂−m₁) − d + ln det Σ₂ − ln det Σ₁].
    ///
    /// Returns `f64::INFINITY` when the dimensions differ.
    pub fn kl(&self, other: &Gaussian) -> f64 {
        if self.dim() != other.dim() {
            return f64::INFINITY;
        }
        // tr(Σ₂⁻¹Σ₁) = ‖L₂⁻¹L₁‖²_F
        let a = match lower_solve_lower(&other.chol, &self.chol) {
            Some(a) => a,
            None => return f64::INFINITY,
        };
        let y = other.whiten(self.mean.as_slice());
        let kl = 0.5
            * (a.norm_squared() + y.norm_squared() - self.dim() as f64 + other.log_det()
                - self.log_det());
        kl.max(0.0)
    }

    /// Weighted maximum-likelihood fit (thesis 3.5) with the unbiased normaliser
    /// Z = ((Σw)² − Σw²)/Σw, and a covariance floor relative to `fallback`'s covariance.
    ///
    /// The same as [`Gaussian::weighted_fit_with_reference`] with `fallback` as the
    /// reference. Inside an iterative algorithm prefer a fixed reference (the initial
    /// policy): a floor relative to the previous covariance compounds over updates.
    pub fn weighted_fit(
        thetas: &[Vec<f64>],
        weights: &[f64],
        floor: &CovarianceFloor,
        fallback: &Gaussian,
    ) -> Result<(Gaussian, FitReport), Error> {
        Self::weighted_fit_with_reference(thetas, weights, floor, fallback, fallback)
    }

    /// Weighted maximum-likelihood fit (thesis 3.5) with the unbiased normaliser
    /// Z = ((Σw)² − Σw²)/Σw, and a covariance floor measured in the metric of
    /// `reference`'s covariance Σ_ref.
    ///
    /// `weights` need not be normalised but must be non-negative with a positive sum.
    /// The fitted covariance is symmetrised and floored as described in
    /// [`CovarianceFloor`]; if it is still not positive definite, the `fallback`
    /// covariance is returned and the report says so.
    ///
    /// ```
    /// use empowered::{CovarianceFloor, Gaussian};
    /// // Three samples in 3-D span only a plane: one direction is unseen.
    /// let thetas = vec![vec![1.0, 0.0, 0.0], vec![0.0, 1.0, 0.0], vec![-1.0, -1.0, 0.0]];
    /// let initial = Gaussian::isotropic(vec![0.0; 3], 1.0).unwrap();
    /// let floor = CovarianceFloor { relative_to_reference: 1e-6, ..Default::default() };
    /// let (g, rep) = Gaussian::weighted_fit_with_reference(
    ///     &thetas, &[1.0; 3], &floor, &initial, &initial).unwrap();
    /// assert_eq!(rep.floored_directions, 1);
    /// assert!((g.cov()[(2, 2)] - 1e-6).abs() < 1e-12); // κ times the reference variance
    /// ```
    pub fn weighted_fit_with_reference(
        thetas: &[Vec<f64>],
        weights: &[f64],
        floor: &CovarianceFloor,
        fallback: &Gaussian,
        reference: &Gaussian,
    ) -> Result<(Gaussian, FitReport), Error> {
        let d = fallback.dim();
        check_len("reference dimension", d, reference.dim())?;
        check_len("weights", thetas.len(), weights.len())?;
        if thetas.is_empty() {
            return Err(Error::TooFewSamples { needed: 2, got: 0 });
        }
        check_finite("weights", weights)?;
        if weights.iter().any(|&w| w < 0.0) {
            return Err(Error::InvalidInput("weights must be non-negative".into()));
        }
        let total: f64 = weights.iter().sum();
        if !(total.is_finite() && total > 0.0) {
            return Err(Error::InvalidInput(
                "weights must have a positive sum".into(),
            ));
        }
        let w: Vec<f64> = weights.iter().map(|v| v / total).collect();
        let mut mean = DVector::zeros(d);
        for (t, &wi) in thetas.iter().zip(&w) {
            check_len("theta", d, t.len())?;
            for (m, x) in mean.iter_mut().zip(t) {
                *m += wi * x;
            }
        }
        let sum_w2: f64 = w.iter().map(|v| v * v).sum();
        // With normalised weights, Z = 1 − Σw̃². One sample with all the weight leaves no
        // spread to estimate: keep the old covariance shape then.
        let z = 1.0 - sum_w2;
        let mut report = FitReport {
            effective_sample_size: 1.0 / sum_w2,
            floor_applied: false,
            floored_directions: 0,
            floor_retries: 0,
            fallback_used: false,
        };
        let mut cov = DMatrix::zeros(d, d);
        if z > 1e-12 {
            // Σ (√w·Δ)(√w·Δ)ᵀ as one rank-N product: X = [√w_i (θ_i − m)] (d×N).
            let sqrt_w: Vec<f64> = w.iter().map(|v| v.sqrt()).collect();
            let x = DMatrix::from_fn(d, thetas.len(), |r, c| sqrt_w[c] * (thetas[c][r] - mean[r]));
            cov = (&x * x.transpose()) / z;
        } else {
            report.fallback_used = true;
            cov.copy_from(fallback.cov());
        }
        let g = Gaussian::floored(mean, cov, floor, fallback, reference, &mut report)?;
        Ok((g, report))
    }

    /// N(mean, cov) with `cov` (a fitted, possibly rank-deficient covariance) floored as
    /// [`CovarianceFloor`] describes, in the metric of `reference`; `report` records what
    /// the floor did. The path shared by every weighted fit, plain and contextual.
    pub(crate) fn floored(
        mean: DVector<f64>,
        cov: DMatrix<f64>,
        floor: &CovarianceFloor,
        fallback: &Gaussian,
        reference: &Gaussian,
        report: &mut FitReport,
    ) -> Result<Gaussian, Error> {
        let d = fallback.dim();
        let mut cov = cov;
        if cov.nrows() != d || cov.ncols() != d {
            return Err(Error::InvalidInput(format!(
                "the fitted covariance is {}×{}, not {d}×{d}",
                cov.nrows(),
                cov.ncols()
            )));
        }
        // In place, the same values as (Σ + Σᵀ)/2.
        for j in 0..d {
            for i in j..d {
                let v = (cov[(i, j)] + cov[(j, i)]) * 0.5;
                cov[(i, j)] = v;
                cov[(j, i)] = v;
            }
        }
        let jitter = floor.floor_for(&cov, fallback.cov());
        let kappa = floor.relative_to_reference;
        let mut metric = None;
        for attempt in 0..8 {
            // Each failed attempt (a factorisation that fails at rounding level) raises
            // both floors tenfold; the first attempt uses them as configured.
            let scale = 10f64.powi(attempt);
            let mut c;
            let mut raised = 0;
            // A Cholesky factor of `c` where one is already known.
            let mut factor = None;
            if kappa > 0.0 {
                let fast = if attempt == 0 {
                    floor_cannot_bind(&cov, reference, kappa)
                } else {
                    None
                };
                if let Some(l) = fast {
                    c = cov.clone();
                    factor = Some(l);
                } else {
                    let m = match &mut metric {
                        Some(m) => m,
                        None => match ReferenceMetric::new(&cov, reference) {
                            Some(m) => metric.insert(m),
                            None => continue,
                        },
                    };
                    match m.floor(&cov, reference, kappa * scale) {
                        Some((floored, n)) => {
                            c = floored;
                            raised = n;
                        }
                        None => continue,
                    }
                }
            } else {
                c = cov.clone();
            }
            let eps = jitter * scale;
            // The scalar floor only where it matters: diagonal entries below it.
            let mut changed = false;
            if eps > 0.0 {
                for i in 0..d {
                    if attempt > 0 || c[(i, i)] < eps {
                        c[(i, i)] += eps;
                        changed = true;
                    }
                }
            }
            if changed {
                factor = None;
            }
            let g = match factor {
                // `c` is the symmetrised, finite fit and `l` its Cholesky factor with
                // positive pivots: what `Gaussian::new` would build from it, bit for bit.
                Some(l) => Ok(Gaussian {
                    mean: mean.clone(),
                    cov: c,
                    chol: l,
                }),
                None => Gaussian::new(mean.clone(), c),
            };
            if let Ok(g) = g {
                // A rank-deficient fit can factorise with pivots at rounding level; demand
                // that every conditional variance (pivot²) clears the scalar floor.
                let min_pivot = g
                    .chol
                    .diagonal()
                    .iter()
                    .cloned()
                    .fold(f64::INFINITY, f64::min);
                if min_pivot.is_nan() || min_pivot <= 0.0 || min_pivot * min_pivot < jitter {
                    if kappa == 0.0 && jitter == 0.0 {
                        break; // nothing to raise: every further attempt is the same
                    }
                    continue;
                }
                report.floored_directions = raised;
                report.floor_applied = raised > 0 || changed || attempt > 0;
                report.floor_retries = attempt as usize;
                return Ok(g);
            }
        }
        report.fallback_used = true;
        Gaussian::new(mean, fallback.cov().clone())
    }

    /// The same distribution with a new mean.
    pub fn with_mean(&self, mean: DVector<f64>) -> Result<Gaussian, Error> {
        check_len("mean", self.dim(), mean.len())?;
        check_finite("mean", mean.as_slice())?;
        Ok(Gaussian {
            mean,
            cov: self.cov.clone(),
            chol: self.chol.clone(),
        })
    }
}

/// How the weighted fit keeps Σ positive definite.
///
/// **The main floor** works in the metric of a reference covariance Σ_ref (inside the
/// algorithms: the initial policy's Σ₀). The fitted Σ is whitened,
/// C = L_ref⁻¹ Σ L_ref⁻ᵀ with Σ_ref = L_ref L_refᵀ, every eigenvalue of C below
/// κ = `relative_to_reference` is raised to κ, and Σ is mapped back. Because Σ_ref
/// transforms with θ, the floor is affine-invariant, and because Σ_ref is fixed it does
/// not compound over updates (a floor relative to the previous Σ shrinks an unseen
/// direction by its factor at every update). Unseen directions (a fit with fewer
/// effective samples than dimensions) then keep κ times their initial variance in
/// every setting alike, so the floor cancels from entropy *differences* between
/// settings, and the number of raised directions is reported ([`FitReport`]). If Σ
/// still fails to factorise, κ is raised tenfold, up to seven times. Where a bound on
/// C's smallest eigenvalue from Σ's own Cholesky factor shows that the floor cannot
/// bind, the eigen-decomposition is skipped, with the same result bit for bit.
///
/// With 50 samples, an effective sample size of 10–25 and 30 parameters the fit is
/// numerically rank-deficient in nearly every update, so *any* floor sets the variance
/// of the unseen directions and with it the absolute policy entropy (the sweep below
/// moves every row by 50–60 nats per factor 100 in κ); what the floor must not decide
/// is the comparison between settings. The default κ = 1e-14 is the smallest κ of
/// {1e-6, 1e-8, …, 1e-16} at which no fit of the reaching reproduction fell back to the
/// previous covariance (at 1e-16 the factorisation failed at rounding level): the floor
/// as small as the arithmetic allows. The sweep and its numbers are in `ARCHITECTURE.md`.
///
/// **The legacy scalar floor** `max(relative_to_trace · tr(Σ)/d, relative_to_previous ·
/// min diag(Σ_old), absolute)` (all 0 by default) is then added to diagonal entries
/// below it; if the Cholesky factorisation fails or leaves a conditional variance
/// (squared pivot) below it, it is added to the whole diagonal, ten times larger at each
/// of up to eight attempts; after that the previous covariance is kept. A floor
/// relative to the trace is *not* affine-invariant and inflates every direction of a
/// setting that keeps a few directions wide; it is kept only for comparisons.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CovarianceFloor {
    /// κ: the smallest eigenvalue of Σ in the reference metric (relative variance).
    pub relative_to_reference: f64,
    /// Legacy: relative to the mean variance of the fitted Σ.
    pub relative_to_trace: f64,
    /// Legacy: relative to the smallest variance of the previous Σ.
    pub relative_to_previous: f64,
    /// Legacy: an absolute floor on diagonal entries.
    pub absolute: f64,
}

impl Default for CovarianceFloor {
    fn default() -> Self {
        CovarianceFloor {
            relative_to_reference: 1e-14,
            relative_to_trace: 0.0,
            relative_to_previous: 0.0,
            absolute: 0.0,
        }
    }
}

impl CovarianceFloor {
    /// Checks that every level is finite and non-negative, and κ below 1.
    pub fn validate(&self) -> Result<(), Error> {
        for (what, v) in [
            (
                "covariance_floor.relative_to_reference",
                self.relative_to_reference,
            ),
            ("covariance_floor.relative_to_trace", self.relative_to_trace),
            (
                "covariance_floor.relative_to_previous",
                self.relative_to_previous,
            ),
            ("covariance_floor.absolute", self.absolute),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::param(what, v, "must be finite and ≥ 0"));
            }
        }
        if self.relative_to_reference >= 1.0 {
            return Err(Error::param(
                "covariance_floor.relative_to_reference",
                self.relative_to_reference,
                "must be below 1: it is a fraction of the initial variance (default 1e-14)",
            ));
        }
        Ok(())
    }

    fn floor_for(&self, cov: &DMatrix<f64>, old: &DMatrix<f64>) -> f64 {
        let d = cov.nrows() as f64;
        let tr = cov.trace() / d;
        let old_min = old.diagonal().iter().cloned().fold(f64::INFINITY, f64::min);
        let f = (self.relative_to_trace * tr)
            .max(self.relative_to_previous * old_min)
            .max(self.absolute);
        if f.is_finite() {
            f
        } else {
            0.0
        }
    }
}

/// The fitted Σ in the metric of the reference, C = L_ref⁻¹ Σ L_ref⁻ᵀ, and (computed only
/// when the floor binds) its eigen-decomposition, kept for the floor's retries.
struct ReferenceMetric {
    c: DMatrix<f64>,
    trace: f64,
    eigen: Option<nalgebra::SymmetricEigen<f64, nalgebra::Dyn>>,
}

impl ReferenceMetric {
    /// `None` if the whitened matrix is not finite, which leaves the fit to the scalar
    /// floor.
    fn new(cov: &DMatrix<f64>, reference: &Gaussian) -> Option<Self> {
        let l = reference.cholesky_factor();
        // C = L⁻¹ Σ L⁻ᵀ, by two triangular solves.
        let a = l.solve_lower_triangular(cov)?;
        let c = l.solve_lower_triangular(&a.transpose())?;
        let c = (&c + c.transpose()) * 0.5;
        if c.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let trace = c.trace();
        Some(ReferenceMetric {
            c,
            trace,
            eigen: None,
        })
    }

    /// Raises the eigenvalues of C below `kappa` to `kappa`; returns the floored Σ and
    /// how many eigenvalues were raised (`None` if C has no eigen-decomposition).
    ///
    /// Before any eigen-decomposition, a Cholesky factorisation of C − (κ + m)·I tests
    /// whether the floor binds at all. The margin m = 8·d·ε·tr(C) exceeds the
    /// eigen-solver's rounding (≤ a small multiple of ε·‖C‖), so where the test passes
    /// every computed eigenvalue would have cleared κ and Σ is returned unchanged, as
    /// the eigen path would return it.
    fn floor(
        &mut self,
        cov: &DMatrix<f64>,
        reference: &Gaussian,
        kappa: f64,
    ) -> Option<(DMatrix<f64>, usize)> {
        let d = self.c.nrows();
        if self.eigen.is_none() {
            let margin = 8.0 * d as f64 * f64::EPSILON * self.trace;
            let mut shifted = self.c.clone();
            for i in 0..d {
                shifted[(i, i)] -= kappa + margin;
            }
            if let Some(ch) = Cholesky::new(shifted) {
                if ch.l_dirty().diagonal().iter().all(|&v| v > 0.0) {
                    return Some((cov.clone(), 0));
                }
            }
            self.eigen = Some(nalgebra::SymmetricEigen::try_new(
                self.c.clone(),
                1e-15,
                10_000,
            )?);
        }
        let eig = self.eigen.as_ref()?;
        let raised = eig.eigenvalues.iter().filter(|&&v| v < kappa).count();
        if raised == 0 {
            return Some((cov.clone(), 0));
        }
        let lam = eig.eigenvalues.map(|v| v.max(kappa));
        let v = &eig.eigenvectors;
        let c2 = v * DMatrix::from_diagonal(&lam) * v.transpose();
        let l = reference.cholesky_factor();
        let s = l * c2 * l.transpose();
        Some(((&s + s.transpose()) * 0.5, raised))
    }
}

/// The Cholesky factor of Σ when the floor in the metric of `reference` cannot bind at
/// `kappa`, found without an eigen-decomposition; `None` when it may bind (or Σ does not
/// factorise), which leaves the decision to [`ReferenceMetric`].
///
/// With Σ = L_Σ L_Σᵀ and Σ_ref = L Lᵀ, the whitened C = L⁻¹ΣL⁻ᵀ has
/// tr(C⁻¹) = ‖L_Σ⁻¹L‖²_F ≥ 1/λ_min(C) and tr(C) = ‖L⁻¹L_Σ‖²_F, two triangular solves
/// on triangular matrices. The floor cannot bind when 1/tr(C⁻¹) > κ + 8·d·ε·tr(C): the
/// margin exceeds the eigen-solver's rounding (a small multiple of ε·‖C‖), so every
/// eigenvalue the eigen path computes clears κ, and it returns Σ unchanged, as this
/// path does. The factor is the one `Gaussian::new` computes from the same Σ, so it is
/// reused. The bound is loose by at most d (tr(C⁻¹) ≤ d/λ_min), so near the floor the
/// eigen path decides.
fn floor_cannot_bind(cov: &DMatrix<f64>, reference: &Gaussian, kappa: f64) -> Option<DMatrix<f64>> {
    if cov.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let l_sigma = Cholesky::new(cov.clone())?.l();
    if l_sigma
        .diagonal()
        .iter()
        .any(|&v| !(v.is_finite() && v > 0.0))
    {
        return None;
    }
    let l_ref = reference.cholesky_factor();
    let inv_trace = lower_solve_lower(&l_sigma, l_ref)?.norm_squared();
    let trace = lower_solve_lower(l_ref, &l_sigma)?.norm_squared();
    let margin = 8.0 * cov.nrows() as f64 * f64::EPSILON * trace;
    let lambda_min_bound = 1.0 / inv_trace;
    if inv_trace.is_finite() && trace.is_finite() && lambda_min_bound > kappa + margin {
        Some(l_sigma)
    } else {
        None
    }
}

/// A⁻¹B for lower-triangular A (non-zero diagonal) and lower-triangular B (zeros above
/// the diagonal), bit for bit what `A.solve_lower_triangular(B)` returns for them: each
/// column gets the same column-oriented substitution, which leaves column j's leading
/// zeros exactly zero, so it starts at row j (d³/6 multiply-adds instead of d³/2). The
/// columns advance together, row by row, so that their divisions, which each column
/// needs one after another, overlap.
fn lower_solve_lower(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let d = a.nrows();
    if a.diagonal().iter().any(|&v| v == 0.0) {
        return None;
    }
    let mut x = b.clone();
    let av = a.as_slice();
    let xs = x.as_mut_slice();
    for i in 0..d {
        let diag = av[i * d + i];
        let below = &av[i * d + i + 1..(i + 1) * d];
        for col in xs.chunks_exact_mut(d).take(i + 1) {
            let coeff = col[i] / diag;
            col[i] = coeff;
            for (y, &aik) in col[i + 1..].iter_mut().zip(below) {
                *y += -coeff * aik;
            }
        }
    }
    Some(x)
}

/// What the weighted fit did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// 1/Σw̃², the effective number of samples.
    pub effective_sample_size: f64,
    /// Whether the covariance floor had to act.
    pub floor_applied: bool,
    /// How many eigen-directions the reference-metric floor raised to κ.
    #[serde(default)]
    pub floored_directions: usize,
    /// How many times both floors had to be raised tenfold before Σ factorised.
    #[serde(default)]
    pub floor_retries: usize,
    /// Whether the previous covariance was kept because the fit was degenerate.
    pub fallback_used: bool,
}

#[cfg(test)]
mod tests;
