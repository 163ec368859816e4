//! Numerical conditioning of covariances: which reference covariances Σ₀ an update can
//! keep positive definite, and the margin that makes every covariance an update returns
//! factor with any Cholesky implementation (LAPACK's, behind `numpy.linalg.cholesky`), not
//! only with the one that produced it.
//!
//! The covariance floor ([`crate::CovarianceFloor`]) is affine-invariant: it bounds the
//! eigenvalues of Σ in Σ₀'s metric. Positive definiteness in floating point is not: a
//! matrix whose smallest eigenvalue sits at rounding level relative to its largest may
//! factor in one implementation and fail in another. [`Gaussian::with_factorization_margin`]
//! runs after the floor and, only where needed, adds τ·Σ₀ (so the correction stays in the
//! floor's metric) with the smallest tenfold step of τ that meets Demmel's sufficient
//! condition for Cholesky to run to completion (Higham, *Accuracy and Stability of
//! Numerical Algorithms*, 2nd ed., Thm 10.7): 20·d^{3/2}·κ₂(H)·u ≤ 1, with H = D^{-1/2}ΣD^{-1/2}
//! the unit-diagonal form of Σ and u = ε/2 the unit roundoff. The bound used here is half
//! that, κ₂(H) ≤ 1/(20·d^{3/2}·ε), for the error of the eigenvalues it is checked with.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::error::Error;
use crate::gaussian::Gaussian;

/// The eigenvalues of the symmetric `m`, scaled by its largest entry against overflow
/// (`None` when the decomposition fails).
fn eigenvalues(m: &DMatrix<f64>) -> Option<(f64, f64)> {
    let scale = m.amax();
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    let eig = SymmetricEigen::try_new(m / scale, 1e-15, 10_000)?;
    Some((eig.eigenvalues.min() * scale, eig.eigenvalues.max() * scale))
}

/// λ_max/λ_min, ∞ unless λ_min > 0.
fn ratio((min, max): (f64, f64)) -> f64 {
    if min > 0.0 {
        max / min
    } else {
        f64::INFINITY
    }
}

/// D^{-1/2}·M·D^{-1/2} with D = diag(M) (`None` for a non-positive diagonal).
fn unit_diagonal(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let s: Vec<f64> = m.diagonal().iter().map(|v| 1.0 / v.sqrt()).collect();
    if s.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return None;
    }
    Some(DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| {
        m[(i, j)] * s[i] * s[j]
    }))
}

/// ‖(diag(s)·L)⁻¹‖²_F for the lower-triangular `l`, by forward substitution on the unit
/// columns over a row-major copy (d³/6 multiply-adds, contiguous dot products).
fn inverse_frobenius_squared(l: &DMatrix<f64>, s: &[f64]) -> f64 {
    let d = l.nrows();
    let lh: Vec<f64> = (0..d)
        .flat_map(|i| (0..d).map(move |k| (i, k)))
        .map(|(i, k)| l[(i, k)] * s[i])
        .collect();
    let mut x = vec![0.0; d];
    let mut total = 0.0;
    for j in 0..d {
        x[j] = 1.0 / lh[j * d + j];
        total += x[j] * x[j];
        for i in j + 1..d {
            let row = &lh[i * d + j..i * d + i];
            let dot: f64 = row.iter().zip(&x[j..i]).map(|(a, b)| a * b).sum();
            x[i] = -dot / lh[i * d + i];
            total += x[i] * x[i];
        }
    }
    total
}

impl Gaussian {
    /// The condition number λ_max/λ_min of Σ (∞ when the eigen-decomposition fails or
    /// λ_min is not positive at rounding level).
    ///
    /// ```
    /// use empowered::Gaussian;
    /// let g = Gaussian::diagonal(vec![0.0; 2], vec![1e-3, 10.0]).unwrap();
    /// assert!((g.condition_number() - 1e4).abs() < 1e-6);
    /// ```
    pub fn condition_number(&self) -> f64 {
        eigenvalues(self.cov()).map_or(f64::INFINITY, ratio)
    }

    /// The largest condition number a reference covariance Σ₀ (an algorithm's initial
    /// distribution, the `distribution` of an offline update) may have in dimension `d`:
    /// 1/(10⁴·d·ε) with ε the float64 machine epsilon (4.5·10¹¹ for d = 1, 9·10⁹ for
    /// d = 50).
    ///
    /// The updates whiten by Σ₀'s Cholesky factor and map the fit back with it, which
    /// perturbs the returned Σ by about d·ε·cond(Σ₀) relative to its whitened
    /// eigenvalues; the bound keeps that below 10⁻⁴ of them, so the floor and the
    /// factorisation margin act on the fit, not on rounding.
    pub fn max_reference_condition(d: usize) -> f64 {
        1.0 / (1e4 * d.max(1) as f64 * f64::EPSILON)
    }

    /// Refuses a reference covariance whose condition number exceeds
    /// [`Gaussian::max_reference_condition`]; `what` names it in the error.
    ///
    /// ```
    /// use empowered::Gaussian;
    /// let g = Gaussian::diagonal(vec![0.0; 2], vec![1e-140, 1e140]).unwrap();
    /// let e = g.check_reference_condition("the initial distribution").unwrap_err();
    /// assert!(e.to_string().contains("condition number"));
    /// ```
    pub fn check_reference_condition(&self, what: &str) -> Result<(), Error> {
        let cond = self.condition_number();
        let max = Gaussian::max_reference_condition(self.dim());
        if cond > max {
            return Err(Error::InvalidInput(format!(
                "{what} has a covariance with condition number {cond:.1e} (largest over \
                 smallest eigenvalue), above the {max:.1e} that an update can keep positive \
                 definite in {} dimensions; rescale θ so that its variances are of similar size",
                self.dim()
            )));
        }
        Ok(())
    }

    /// The largest κ₂ of Σ's unit-diagonal form for which every Cholesky implementation
    /// factors Σ: 1/(20·d^{3/2}·ε), half Demmel's bound (see the module notes).
    pub fn max_factorization_condition(d: usize) -> f64 {
        1.0 / (20.0 * (d.max(1) as f64).powf(1.5) * f64::EPSILON)
    }

    /// κ₂ of the unit-diagonal form D^{-1/2}ΣD^{-1/2} (∞ when it is not positive
    /// definite at rounding level).
    pub fn scaled_condition_number(&self) -> f64 {
        unit_diagonal(self.cov())
            .and_then(|h| eigenvalues(&h))
            .map_or(f64::INFINITY, ratio)
    }

    /// Whether Σ meets the factorisation bound [`Gaussian::max_factorization_condition`].
    ///
    /// A cheap sufficient test comes first (κ₂(H) ≤ d·‖L_H⁻¹‖²_F from the Cholesky factor
    /// L_H = D^{-1/2}L already held, as λ_max(H) ≤ tr H = d), so a well-conditioned Σ costs
    /// one triangular solve; only a doubtful one is decomposed.
    ///
    /// ```
    /// use empowered::Gaussian;
    /// assert!(Gaussian::isotropic(vec![0.0; 3], 1e-30).unwrap().factors_safely());
    /// let tight = Gaussian::from_rows(vec![0.0; 2], &[vec![1.0, 1.0 - 1e-15], vec![1.0 - 1e-15, 1.0]]).unwrap();
    /// assert!(!tight.factors_safely());
    /// ```
    pub fn factors_safely(&self) -> bool {
        let d = self.dim();
        let max = Gaussian::max_factorization_condition(d);
        let cov = self.cov();
        let s: Vec<f64> = cov.diagonal().iter().map(|v| 1.0 / v.sqrt()).collect();
        if s.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return false;
        }
        let bound = d as f64 * inverse_frobenius_squared(self.cholesky_factor(), &s);
        if bound.is_finite() && bound <= max {
            return true;
        }
        self.scaled_condition_number() <= max
    }

    /// This distribution, or one with Σ + τ·Σ_ref when Σ misses the factorisation bound;
    /// returns τ (0 when nothing was added). τ starts at the value that would bring Σ's
    /// plain condition number to the bound and grows tenfold until the bound holds (at
    /// most 12 times); the mean is kept.
    ///
    /// ```
    /// use empowered::Gaussian;
    /// let reference = Gaussian::isotropic(vec![0.0; 2], 1.0).unwrap();
    /// let tight = Gaussian::from_rows(vec![0.0; 2], &[vec![1.0, 1.0 - 1e-15], vec![1.0 - 1e-15, 1.0]]).unwrap();
    /// let (safe, tau) = tight.with_factorization_margin(&reference).unwrap();
    /// assert!(tau > 0.0 && tau < 1e-9 && safe.factors_safely());
    /// ```
    pub fn with_factorization_margin(self, reference: &Gaussian) -> Result<(Gaussian, f64), Error> {
        if self.factors_safely() {
            return Ok((self, 0.0));
        }
        let d = self.dim();
        if reference.dim() != d {
            return Err(Error::InvalidInput(format!(
                "the reference has dimension {}, the covariance {d}",
                reference.dim()
            )));
        }
        let max = Gaussian::max_factorization_condition(d);
        let (_, top) = eigenvalues(self.cov()).unwrap_or((0.0, self.cov().amax()));
        let (ref_min, _) = eigenvalues(reference.cov())
            .filter(|(lo, _)| *lo > 0.0)
            .ok_or_else(|| Error::NotPositiveDefinite("the reference covariance".into()))?;
        let mut tau = (top / (max * ref_min)).max(f64::MIN_POSITIVE);
        for _ in 0..12 {
            let cov = self.cov() + reference.cov() * tau;
            if let Ok(g) = Gaussian::new(self.mean().clone(), cov) {
                if g.factors_safely() {
                    return Ok((g, tau));
                }
            }
            tau *= 10.0;
        }
        Err(Error::Numerical(format!(
            "the fitted covariance stays too ill-conditioned to factor reliably (κ₂ of its \
             unit-diagonal form {:.1e}, bound {max:.1e}); rescale θ",
            self.scaled_condition_number()
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CovarianceFloor, RepsConfig};

    /// LAPACK's unblocked Cholesky (dpotf2: left-looking, one dot product per pivot), the
    /// order NumPy's `cholesky` reduces to for small matrices; false when a pivot fails.
    fn lapack_order_cholesky(a: &DMatrix<f64>) -> bool {
        let d = a.nrows();
        let mut l = DMatrix::<f64>::zeros(d, d);
        for j in 0..d {
            let mut ajj = a[(j, j)];
            for k in 0..j {
                ajj -= l[(j, k)] * l[(j, k)];
            }
            if !(ajj.is_finite() && ajj > 0.0) {
                return false;
            }
            l[(j, j)] = ajj.sqrt();
            for i in j + 1..d {
                let mut v = a[(i, j)];
                for k in 0..j {
                    v -= l[(i, k)] * l[(j, k)];
                }
                l[(i, j)] = v / l[(j, j)];
            }
        }
        true
    }

    /// The issue's case: 3 samples in 50 dimensions, the floor κ = 1e-14 of Σ₀ at rounding
    /// level. Over 40 seeds the fit misses the bound and the margin repairs every one.
    #[test]
    fn rank_deficient_fits_get_a_margin_that_every_cholesky_accepts() {
        let d = 50;
        let reference = Gaussian::isotropic(vec![0.0; d], 1.0).unwrap();
        let (mut raised, mut before_failed) = (0, 0);
        for seed in 0..40 {
            let thetas = crate::sample_population(&reference, 3, seed, 0);
            let w = [0.2, 0.3, 0.5];
            let floor = CovarianceFloor::default();
            let (fit, _) =
                Gaussian::weighted_fit_with_reference(&thetas, &w, &floor, &reference, &reference)
                    .unwrap();
            before_failed += usize::from(!fit.factors_safely());
            let (safe, tau) = fit.clone().with_factorization_margin(&reference).unwrap();
            raised += usize::from(tau > 0.0);
            assert!(safe.factors_safely(), "seed {seed}");
            assert!(lapack_order_cholesky(safe.cov()), "seed {seed}");
            // The margin is a rounding-level correction, not a new floor.
            assert!(tau < 1e-9, "seed {seed}: τ = {tau:e}");
            assert!((safe.cov() - fit.cov()).amax() <= 1.01 * tau, "seed {seed}");
        }
        assert_eq!(raised, before_failed);
        assert!(raised > 0, "the case should need the margin");
    }

    #[test]
    fn a_well_conditioned_covariance_is_returned_unchanged() {
        let g = Gaussian::from_rows(vec![1.0, 2.0], &[vec![2.0, 1e-3], vec![1e-3, 1e-6]]).unwrap();
        let reference = Gaussian::isotropic(vec![0.0; 2], 1.0).unwrap();
        let (same, tau) = g.clone().with_factorization_margin(&reference).unwrap();
        assert_eq!(tau, 0.0);
        assert_eq!(same.cov(), g.cov());
        assert_eq!(same.mean(), g.mean());
    }

    #[test]
    fn reps_refuses_an_absurdly_conditioned_initial_covariance() {
        let g = Gaussian::diagonal(vec![0.0; 2], vec![1e-140, 1e140]).unwrap();
        let e = crate::Reps::new(g, RepsConfig::default()).unwrap_err();
        assert!(e.to_string().contains("condition number 1.0e280"), "{e}");
        let fine = Gaussian::diagonal(vec![0.0; 2], vec![1e-4, 1e4]).unwrap();
        assert!(crate::Reps::new(fine, RepsConfig::default()).is_ok());
    }

    #[test]
    fn the_inverse_norm_is_that_of_the_explicit_inverse() {
        let g = Gaussian::from_rows(
            vec![0.0; 3],
            &[
                vec![4.0, 1.0, 0.5],
                vec![1.0, 3.0, 0.2],
                vec![0.5, 0.2, 2.0],
            ],
        )
        .unwrap();
        let s = [0.5, 2.0, 1.5];
        let lh = DMatrix::from_fn(3, 3, |i, j| g.cholesky_factor()[(i, j)] * s[i]);
        let explicit = lh.try_inverse().unwrap().norm_squared();
        let fast = inverse_frobenius_squared(g.cholesky_factor(), &s);
        assert!(
            (fast - explicit).abs() <= 1e-12 * explicit,
            "{fast} vs {explicit}"
        );
    }

    #[test]
    fn the_bounds_scale_with_the_dimension() {
        assert!((Gaussian::max_reference_condition(50) - 9.0e9).abs() < 1e8);
        let m = Gaussian::max_factorization_condition(50);
        assert!(m > 6e11 && m < 7e11, "{m:e}");
    }
}
