//! The quadratic surrogate of MORE: a ridge regression on whitened parameters and
//! standardised rewards, its curvature projected to be negative definite.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_len, Error};
use crate::gaussian::Gaussian;

/// Eigenvalues of the whitened, standardised curvature are clamped to at most −this.
///
/// In those units a meaningful curvature is of order one, so the clamp leaves genuine
/// curvature alone and turns flat or convex directions into "almost flat", where the KL
/// bound alone decides the step.
const MIN_CURVATURE: f64 = 1e-8;

/// The number of coefficients of a full quadratic in `d` variables: 1 + d + d(d+1)/2.
pub fn surrogate_parameter_count(d: usize) -> usize {
    1 + d + d * (d + 1) / 2
}

/// A quadratic R(θ) = θᵀAθ + aᵀθ + a₀ with symmetric A.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuadraticModel {
    /// The symmetric matrix A.
    pub quadratic: DMatrix<f64>,
    /// The linear coefficients a.
    pub linear: DVector<f64>,
    /// The constant a₀.
    pub constant: f64,
}

impl QuadraticModel {
    /// R(θ). Panics if `theta` does not have length d.
    pub fn value(&self, theta: &[f64]) -> f64 {
        let t = DVector::from_column_slice(theta);
        (t.transpose() * &self.quadratic * &t)[(0, 0)] + self.linear.dot(&t) + self.constant
    }

    /// Fits a quadratic to `(thetas, rewards)` by ridge regression, whitening with
    /// `whitening` (x = L⁻¹(θ − m)) and standardising the rewards, and maps the result
    /// back to θ-space and reward units.
    ///
    /// Features are 1, x_i and x_i·x_j for i ≤ j, each monomial once; the symmetric
    /// matrix takes half of each cross coefficient on either side of the diagonal.
    ///
    /// ```
    /// use empowered::{Gaussian, QuadraticModel};
    /// use empowered::rng::stream;
    /// let g = Gaussian::isotropic(vec![0.0, 0.0], 1.0).unwrap();
    /// let thetas: Vec<Vec<f64>> = (0..20).map(|i| g.sample(&mut stream(3, &[i]))).collect();
    /// let f = |t: &[f64]| -t[0] * t[0] - t[0] * t[1] - 2.0 * t[1] * t[1] + t[0] + 3.0;
    /// let rewards: Vec<f64> = thetas.iter().map(|t| f(t)).collect();
    /// let fit = QuadraticModel::fit(&thetas, &rewards, &g, 1e-12).unwrap();
    /// assert!((fit.model.quadratic[(0, 1)] + 0.5).abs() < 1e-6);
    /// assert!((fit.model.value(&[0.3, -0.2]) - f(&[0.3, -0.2])).abs() < 1e-6);
    /// ```
    pub fn fit(
        thetas: &[Vec<f64>],
        rewards: &[f64],
        whitening: &Gaussian,
        ridge: f64,
    ) -> Result<SurrogateFit, Error> {
        if !(ridge > 0.0 && ridge.is_finite()) {
            return Err(Error::param(
                "ridge",
                ridge,
                "the ridge penalty must be positive and finite",
            ));
        }
        let d = whitening.dim();
        check_len("rewards", thetas.len(), rewards.len())?;
        if thetas.len() < 2 {
            return Err(Error::TooFewSamples {
                needed: 2,
                got: thetas.len(),
            });
        }
        check_finite("rewards", rewards)?;
        for (i, t) in thetas.iter().enumerate() {
            check_len(&format!("theta {i}"), d, t.len())?;
            check_finite(&format!("theta {i}"), t)?;
        }
        let w = fit_whitened(thetas, rewards, whitening, ridge)?;
        Ok(w.into_fit(whitening))
    }
}

/// The result of a surrogate fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurrogateFit {
    /// The fitted quadratic in θ-space and reward units, before the projection.
    pub model: QuadraticModel,
    /// The same after projecting A to be negative definite (the model the update uses).
    pub projected: QuadraticModel,
    /// How many eigenvalues of the whitened curvature the projection clamped.
    pub clamped_eigenvalues: usize,
    /// The ridge penalty that finally solved the normal equations (≥ the configured one).
    pub ridge_used: f64,
    /// Warnings about the fit (small pool, raised ridge, clamped curvature).
    pub notes: Vec<String>,
    pub(super) whitened: WhitenedModel,
}

/// The projected surrogate in whitened, standardised coordinates, in the eigenbasis of
/// its curvature: R_std(x) = Σ λ_i z_i² + Σ g_i z_i + c with z = Uᵀx.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct WhitenedModel {
    pub(super) eigenvalues: DVector<f64>,
    pub(super) eigenvectors: DMatrix<f64>,
    pub(super) linear: DVector<f64>,
    pub(super) reward_scale: f64,
}

pub(super) struct RawFit {
    /// Curvature of the standardised reward in whitened coordinates (unprojected).
    quadratic: DMatrix<f64>,
    linear: DVector<f64>,
    constant: f64,
    reward_mean: f64,
    reward_scale: f64,
    ridge_used: f64,
    notes: Vec<String>,
}

impl RawFit {
    pub(super) fn into_fit(self, whitening: &Gaussian) -> SurrogateFit {
        let d = whitening.dim();
        let mut notes = self.notes;
        let (eigenvalues, eigenvectors, clamped) =
            match SymmetricEigen::try_new(self.quadratic.clone(), 1e-14, 10_000) {
                Some(e) => {
                    let mut lam = e.eigenvalues;
                    let mut clamped = 0;
                    for v in lam.iter_mut() {
                        if v.is_nan() || *v > -MIN_CURVATURE {
                            *v = -MIN_CURVATURE;
                            clamped += 1;
                        }
                    }
                    (lam, e.eigenvectors, clamped)
                }
                None => {
                    notes.push(
                    "the eigen-decomposition of the surrogate curvature failed; using a flat model"
                        .into(),
                );
                    (
                        DVector::from_element(d, -MIN_CURVATURE),
                        DMatrix::identity(d, d),
                        d,
                    )
                }
            };
        if clamped > 0 {
            notes.push(format!(
                "{clamped} of {d} surrogate curvatures were not negative and were clamped to -{MIN_CURVATURE:e} (whitened, standardised units)"
            ));
        }
        let projected_x =
            &eigenvectors * DMatrix::from_diagonal(&eigenvalues) * eigenvectors.transpose();
        let model = to_theta_space(
            &self.quadratic,
            &self.linear,
            self.constant,
            self.reward_mean,
            self.reward_scale,
            whitening,
        );
        let projected = to_theta_space(
            &projected_x,
            &self.linear,
            self.constant,
            self.reward_mean,
            self.reward_scale,
            whitening,
        );
        let linear = eigenvectors.transpose() * &self.linear;
        SurrogateFit {
            model,
            projected,
            clamped_eigenvalues: clamped,
            ridge_used: self.ridge_used,
            notes,
            whitened: WhitenedModel {
                eigenvalues,
                eigenvectors,
                linear,
                reward_scale: self.reward_scale,
            },
        }
    }
}

/// Maps μ_r + σ_r·(xᵀA_x x + a_xᵀx + c) with x = L⁻¹(θ − m) to θ-space.
fn to_theta_space(
    ax: &DMatrix<f64>,
    lx: &DVector<f64>,
    c: f64,
    r_mean: f64,
    r_scale: f64,
    w: &Gaussian,
) -> QuadraticModel {
    let d = w.dim();
    let l = w.cholesky_factor();
    let linv = l
        .solve_lower_triangular(&DMatrix::identity(d, d))
        .unwrap_or_else(|| DMatrix::from_element(d, d, f64::NAN));
    let u = &linv * w.mean();
    let mut quadratic = linv.transpose() * ax * &linv * r_scale;
    quadratic = (&quadratic + quadratic.transpose()) * 0.5;
    let linear = linv.transpose() * (lx - ax * &u * 2.0) * r_scale;
    let constant = r_mean + r_scale * (c + (u.transpose() * ax * &u)[(0, 0)] - lx.dot(&u));
    QuadraticModel {
        quadratic,
        linear,
        constant,
    }
}

const BLOCK: usize = 64;

/// The lower block triangle of X·Xᵀ for X (p×N), with `xt` = Xᵀ; the strictly upper part
/// of the diagonal blocks is filled too, the rest is zero.
fn gram_lower(x: &DMatrix<f64>, xt: &DMatrix<f64>) -> DMatrix<f64> {
    let p = x.nrows();
    let n = x.ncols();
    let mut g = DMatrix::zeros(p, p);
    let mut j0 = 0;
    while j0 < p {
        let jb = BLOCK.min(p - j0);
        g.view_mut((j0, j0), (p - j0, jb)).gemm(
            1.0,
            &x.view((j0, 0), (p - j0, n)),
            &xt.view((0, j0), (n, jb)),
            0.0,
        );
        j0 += jb;
    }
    g
}

/// Blocked right-looking Cholesky of the lower triangle of `a`, in place (only the lower
/// triangle of the result is meaningful). Returns false if a pivot is not positive.
///
/// nalgebra's Cholesky is unblocked; at the ~500 unknowns of a 30-D surrogate the blocked
/// form with matrix-multiply trailing updates is several times faster.
fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let p = a.nrows();
    let mut k0 = 0;
    while k0 < p {
        let b = BLOCK.min(p - k0);
        for j in k0..k0 + b {
            let mut dj = a[(j, j)];
            for k in k0..j {
                dj -= a[(j, k)] * a[(j, k)];
            }
            if !(dj > 0.0 && dj.is_finite()) {
                return false;
            }
            let lj = dj.sqrt();
            a[(j, j)] = lj;
            for i in j + 1..k0 + b {
                let mut s = a[(i, j)];
                for k in k0..j {
                    s -= a[(i, k)] * a[(j, k)];
                }
                a[(i, j)] = s / lj;
            }
        }
        let m = p - k0 - b;
        if m > 0 {
            let l11 = a.view((k0, k0), (b, b)).lower_triangle();
            let mut l21t = a.view((k0 + b, k0), (m, b)).transpose();
            if !l11.solve_lower_triangular_mut(&mut l21t) {
                return false;
            }
            let l21 = l21t.transpose();
            a.view_mut((k0 + b, k0), (m, b)).copy_from(&l21);
            let mut j0 = 0;
            while j0 < m {
                let jb = BLOCK.min(m - j0);
                a.view_mut((k0 + b + j0, k0 + b + j0), (m - j0, jb)).gemm(
                    -1.0,
                    &l21.rows(j0, m - j0),
                    &l21t.columns(j0, jb),
                    1.0,
                );
                j0 += jb;
            }
        }
        k0 += b;
    }
    true
}

/// Ridge regression of standardised rewards on the quadratic monomials of whitened θ.
pub(super) fn fit_whitened(
    thetas: &[Vec<f64>],
    rewards: &[f64],
    whitening: &Gaussian,
    ridge: f64,
) -> Result<RawFit, Error> {
    let d = whitening.dim();
    let n = thetas.len();
    let p = surrogate_parameter_count(d);
    let mut notes = Vec::new();
    if n < p {
        notes.push(format!(
            "the pool holds {n} samples but the quadratic surrogate has {p} coefficients; the fit is under-determined and rests on the ridge penalty (enlarge pool_size to at least {p})"
        ));
    }
    let centred = DMatrix::from_fn(d, n, |r, c| thetas[c][r] - whitening.mean()[r]);
    let xs = whitening
        .cholesky_factor()
        .solve_lower_triangular(&centred)
        .ok_or_else(|| Error::NotPositiveDefinite("whitening failed".into()))?;
    // Features of sample k in column k, so each sample's monomials are contiguous.
    let mut feat = DMatrix::zeros(p, n);
    for k in 0..n {
        let x = xs.column(k);
        let mut col = feat.column_mut(k);
        col[0] = 1.0;
        for i in 0..d {
            col[1 + i] = x[i];
        }
        let mut idx = 1 + d;
        for i in 0..d {
            for j in i..d {
                col[idx] = x[i] * x[j];
                idx += 1;
            }
        }
    }
    let nf = n as f64;
    let r_mean = rewards.iter().sum::<f64>() / nf;
    let var = rewards.iter().map(|r| (r - r_mean).powi(2)).sum::<f64>() / nf;
    let r_scale = if var > 0.0 && var.sqrt().is_finite() {
        var.sqrt()
    } else {
        1.0
    };
    let y = DVector::from_iterator(n, rewards.iter().map(|r| (r - r_mean) / r_scale));
    let feat_t = feat.transpose();
    let mut gram = gram_lower(&feat, &feat_t);
    gram /= nf;
    let rhs = (&feat * &y) / nf;
    let mut lambda = ridge;
    let mut solution = None;
    for attempt in 0..12 {
        let mut a = gram.clone();
        for i in 1..p {
            a[(i, i)] += lambda;
        }
        if cholesky_in_place(&mut a) {
            let mut beta = rhs.clone();
            if a.solve_lower_triangular_mut(&mut beta)
                && a.tr_solve_lower_triangular_mut(&mut beta)
                && beta.iter().all(|v| v.is_finite())
            {
                solution = Some(beta);
                break;
            }
        }
        if attempt < 11 {
            lambda *= 10.0;
        }
    }
    let beta = solution.ok_or_else(|| {
        Error::InvalidInput(format!(
            "the surrogate's normal equations could not be solved even with ridge {lambda:e}; the samples are degenerate"
        ))
    })?;
    if lambda > ridge {
        notes.push(format!(
            "the normal equations were ill-conditioned; the ridge was raised from {ridge:e} to {lambda:e}"
        ));
    }
    let mut quadratic = DMatrix::zeros(d, d);
    let mut idx = 1 + d;
    for i in 0..d {
        for j in i..d {
            if i == j {
                quadratic[(i, i)] = beta[idx];
            } else {
                quadratic[(i, j)] = 0.5 * beta[idx];
                quadratic[(j, i)] = 0.5 * beta[idx];
            }
            idx += 1;
        }
    }
    Ok(RawFit {
        quadratic,
        linear: DVector::from_iterator(d, beta.rows(1, d).iter().copied()),
        constant: beta[0],
        reward_mean: r_mean,
        reward_scale: r_scale,
        ridge_used: lambda,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn blocked_cholesky_matches_nalgebra() {
        let mut r = stream(5, &[]);
        let p = 150;
        let b: DMatrix<f64> = DMatrix::from_fn(p, p + 3, |_, _| StandardNormal.sample(&mut r));
        let bt = b.transpose();
        let g = gram_lower(&b, &bt);
        let full = &b * &bt;
        for j in 0..p {
            for i in j..p {
                assert!((g[(i, j)] - full[(i, j)]).abs() < 1e-9 * full[(i, i)].abs());
            }
        }
        let mut a = g.clone();
        assert!(cholesky_in_place(&mut a));
        let want = nalgebra::Cholesky::new(full).unwrap().l();
        let got = a.lower_triangle();
        assert!((got - want).amax() < 1e-9);
    }

    #[test]
    fn cholesky_rejects_indefinite() {
        let mut a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 2.0, 1.0]);
        assert!(!cholesky_in_place(&mut a));
    }
}
