//! The MORE dual g(η, ω) in closed form, and its solve (module docs of [`super`]).

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

use super::surrogate::WhitenedModel;
use super::QuadraticModel;
use crate::algorithm::SolverStatus;
use crate::error::{check_finite, check_len, Error};
use crate::gaussian::Gaussian;

const LN_2PI: f64 = 1.837_877_066_409_345_3;

/// The MORE dual for one update, evaluated in closed form.
///
/// Built from the old distribution and a negative-definite quadratic (in θ-space and
/// reward units). [`value`](MoreDual::value) is g(η, ω) of the module docs,
/// [`gradient`](MoreDual::gradient) its analytic gradient and
/// [`solve`](MoreDual::solve) the minimiser.
///
/// ```
/// use empowered::{Gaussian, MoreDual, QuadraticModel};
/// use empowered::nalgebra::{DMatrix, DVector};
/// let old = Gaussian::isotropic(vec![0.0, 0.0], 1.0).unwrap();
/// let model = QuadraticModel {
///     quadratic: DMatrix::from_row_slice(2, 2, &[-1.0, 0.2, 0.2, -0.5]),
///     linear: DVector::from_vec(vec![1.0, 0.0]),
///     constant: 0.0,
/// };
/// let beta = old.entropy() - 0.1;
/// let dual = MoreDual::new(&old, &model, 0.05, beta).unwrap();
/// let sol = dual.solve();
/// let new = dual.distribution(sol.eta, sol.omega).unwrap();
/// assert!(new.kl(&old) <= 0.05 * (1.0 + 1e-6));
/// assert!(new.entropy() >= beta - 1e-9);
/// ```
#[derive(Debug, Clone)]
pub struct MoreDual {
    old: Gaussian,
    /// Eigenvalues λ_i (< 0) of the whitened curvature LᵀAL.
    lambda: DVector<f64>,
    /// The whitened linear term in the eigenbasis, Uᵀ·Lᵀ(a + 2Am).
    g: DVector<f64>,
    /// Eigenvectors U.
    u: DMatrix<f64>,
    /// R(m): the constant of the whitened model.
    c: f64,
    epsilon: f64,
    /// The entropy bound in whitened coordinates, β − ½ ln|Σ_old|.
    beta_x: f64,
    beta: f64,
}

/// The minimiser of the dual.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DualSolution {
    /// KL multiplier η > 0.
    pub eta: f64,
    /// Entropy multiplier ω ≥ 0.
    pub omega: f64,
    /// Bisection steps taken.
    pub iterations: usize,
    /// How the solve ended.
    pub status: SolverStatus,
}

impl MoreDual {
    /// The dual of the update from `old` under the surrogate `model`, with KL bound
    /// `epsilon` and entropy bound `beta` (nats). `model.quadratic` must be negative
    /// definite.
    pub fn new(
        old: &Gaussian,
        model: &QuadraticModel,
        epsilon: f64,
        beta: f64,
    ) -> Result<Self, Error> {
        let d = old.dim();
        if model.quadratic.shape() != (d, d) {
            return Err(Error::InvalidInput(format!(
                "the surrogate is {}×{}, the distribution has dimension {d}",
                model.quadratic.nrows(),
                model.quadratic.ncols()
            )));
        }
        check_len("surrogate linear term", d, model.linear.len())?;
        check_finite("surrogate quadratic", model.quadratic.as_slice())?;
        check_finite("surrogate linear term", model.linear.as_slice())?;
        if !(epsilon > 0.0 && epsilon.is_finite()) {
            return Err(Error::param(
                "epsilon",
                epsilon,
                "must be positive and finite",
            ));
        }
        if !beta.is_finite() {
            return Err(Error::param(
                "beta",
                beta,
                "the entropy bound must be finite",
            ));
        }
        let l = old.cholesky_factor();
        let m = old.mean();
        let ax = l.transpose() * &model.quadratic * l;
        let ax = (&ax + ax.transpose()) * 0.5;
        let lx = l.transpose() * (&model.linear + &model.quadratic * m * 2.0);
        let eig = SymmetricEigen::try_new(ax, 1e-14, 10_000).ok_or_else(|| {
            Error::InvalidInput("the eigen-decomposition of the curvature failed".into())
        })?;
        if eig.eigenvalues.iter().any(|&v| v.is_nan() || v >= 0.0) {
            return Err(Error::InvalidInput(
                "the surrogate's quadratic term must be negative definite".into(),
            ));
        }
        let g = eig.eigenvectors.transpose() * lx;
        let c = model.value(m.as_slice());
        Ok(MoreDual {
            old: old.clone(),
            lambda: eig.eigenvalues,
            g,
            u: eig.eigenvectors,
            c,
            epsilon,
            beta_x: beta - 0.5 * old.log_det(),
            beta,
        })
    }

    /// From a fit in whitened standardised units; multipliers are then standardised too.
    pub(super) fn from_whitened(
        old: &Gaussian,
        w: &WhitenedModel,
        epsilon: f64,
        beta: f64,
    ) -> Self {
        MoreDual {
            old: old.clone(),
            lambda: w.eigenvalues.clone(),
            g: w.linear.clone(),
            u: w.eigenvectors.clone(),
            c: 0.0,
            epsilon,
            beta_x: beta - 0.5 * old.log_det(),
            beta,
        }
    }

    fn d(&self) -> f64 {
        self.lambda.len() as f64
    }

    /// The diagonal of F in the eigenbasis, 1/(η − 2λ_i).
    fn f_diag(&self, eta: f64) -> impl Iterator<Item = f64> + '_ {
        self.lambda.iter().map(move |&l| 1.0 / (eta - 2.0 * l))
    }

    /// The entropy-optimal η + ω for a given η.
    fn scale_for(&self, eta: f64) -> f64 {
        let ln_det_f: f64 = self.f_diag(eta).map(f64::ln).sum();
        let d = self.d();
        let ln_s = (2.0 * self.beta_x - d * (1.0 + LN_2PI) - ln_det_f) / d;
        eta.max(ln_s.exp())
    }

    /// KL(π*‖π_old) and H(π*) − ½ln|Σ_old| for (η, ω), in whitened coordinates.
    fn kl_entropy(&self, eta: f64, omega: f64) -> (f64, f64) {
        let s = eta + omega;
        let d = self.d();
        let mut tr = 0.0;
        let mut maha = 0.0;
        let mut ln_det = 0.0;
        for (f, gi) in self.f_diag(eta).zip(self.g.iter()) {
            tr += s * f;
            maha += (f * gi).powi(2);
            ln_det += (s * f).ln();
        }
        let kl = 0.5 * (tr + maha - d - ln_det);
        let h = 0.5 * (d * (1.0 + LN_2PI) + ln_det);
        (kl.max(0.0), h)
    }

    /// The dual g(η, ω).
    pub fn value(&self, eta: f64, omega: f64) -> f64 {
        let s = eta + omega;
        let d = self.d();
        let mut quad = 0.0;
        let mut ln_det = 0.0;
        for (f, gi) in self.f_diag(eta).zip(self.g.iter()) {
            quad += f * gi * gi;
            ln_det += (LN_2PI + s.ln() + f.ln()) * s;
        }
        eta * self.epsilon - omega * self.beta_x + 0.5 * (quad - eta * d * LN_2PI + ln_det) + self.c
    }

    /// The analytic gradient [∂g/∂η, ∂g/∂ω] = [ε − KL(π*‖π_old), H(π*) − β].
    pub fn gradient(&self, eta: f64, omega: f64) -> [f64; 2] {
        let (kl, h) = self.kl_entropy(eta, omega);
        [self.epsilon - kl, h - self.beta_x]
    }

    /// The primal solution π* = N(F·f̃, (η+ω)·F) for (η, ω), in θ-space.
    pub fn distribution(&self, eta: f64, omega: f64) -> Result<Gaussian, Error> {
        let s = eta + omega;
        let f: Vec<f64> = self.f_diag(eta).collect();
        let mu_z = DVector::from_iterator(f.len(), f.iter().zip(self.g.iter()).map(|(f, g)| f * g));
        let l = self.old.cholesky_factor();
        let lu = l * &self.u;
        let mean = self.old.mean() + &lu * mu_z;
        let scaled = DMatrix::from_fn(lu.nrows(), lu.ncols(), |r, c| {
            lu[(r, c)] * (s * f[c]).sqrt()
        });
        let cov = &scaled * scaled.transpose();
        let cov = (&cov + cov.transpose()) * 0.5;
        Gaussian::new(mean, cov)
    }

    /// The entropy bound β.
    pub fn entropy_bound(&self) -> f64 {
        self.beta
    }

    /// Minimises the dual: ω in closed form, η by bisection in ln η on KL(η) = ε.
    ///
    /// The returned η is the end of the final bracket whose KL is within the bound, so
    /// KL(π*‖π_old) ≤ ε holds up to rounding. If even the smallest η tried (1e-12 times
    /// the curvature scale) keeps the KL within ε, that η is returned with
    /// [`SolverStatus::BoundHit`].
    pub fn solve(&self) -> DualSolution {
        let kl_at = |eta: f64| {
            let omega = self.scale_for(eta) - eta;
            (self.kl_entropy(eta, omega.max(0.0)).0, omega.max(0.0))
        };
        let scale = self
            .lambda
            .iter()
            .map(|v| v.abs())
            .fold(0.0, f64::max)
            .max(self.g.amax())
            .max(1e-300);
        let eta_min = 1e-12 * scale;
        let eta_max = 1e15 * scale;
        let mut iterations = 0;
        let mut hi = scale;
        let (mut kl_hi, _) = kl_at(hi);
        while (kl_hi.is_nan() || kl_hi > self.epsilon) && hi < eta_max {
            hi *= 10.0;
            kl_hi = kl_at(hi).0;
            iterations += 1;
        }
        if kl_hi.is_nan() || kl_hi > self.epsilon {
            return DualSolution {
                eta: hi,
                omega: kl_at(hi).1,
                iterations,
                status: SolverStatus::Rejected,
            };
        }
        let mut lo = hi;
        loop {
            let next = (lo / 10.0).max(eta_min);
            let kl = kl_at(next).0;
            iterations += 1;
            if kl > self.epsilon || !kl.is_finite() {
                lo = next;
                break;
            }
            hi = next;
            kl_hi = kl;
            if next <= eta_min {
                return DualSolution {
                    eta: hi,
                    omega: kl_at(hi).1,
                    iterations,
                    status: SolverStatus::BoundHit,
                };
            }
            lo = next;
        }
        let mut status = SolverStatus::MaxIterations;
        for _ in 0..200 {
            if self.epsilon - kl_hi <= 1e-8 * self.epsilon || hi / lo - 1.0 < 1e-13 {
                status = SolverStatus::Converged;
                break;
            }
            let mid = (lo * hi).sqrt();
            let kl = kl_at(mid).0;
            iterations += 1;
            if kl <= self.epsilon {
                hi = mid;
                kl_hi = kl;
            } else {
                lo = mid;
            }
        }
        DualSolution {
            eta: hi,
            omega: kl_at(hi).1,
            iterations,
            status,
        }
    }
}
