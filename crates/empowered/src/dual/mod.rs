//! The duals of episodic REPS and Empowered Skills, and their solvers.
//!
//! Everything here works on **standardised** rewards r' = (r − max r)/s (s = std r) with
//! β' = β/s, which leaves the weights unchanged and puts η on a fixed scale
//! (ALGORITHM-NOTES §3). The feature multipliers are parametrised as μ = β'·ν.
//!
//! With x = (t = ln η, ν) the Empowered Skills dual (thesis eq. 3.28) on samples is
//!
//! ```text
//! g(η, ν) = η ε + η ln( (1/N) Σ_i exp(a_i) ) + β' ln Σ_m exp(ln w_m − ν·G_m) [+ β' λ/2 ‖ν‖²]
//!   a_i = (r'_i + β' ν·φ_i) / η
//! ```
//!
//! where (G_m, ln w_m) is the quadrature rule over the outcome region (or the identity
//! and zeros for finite outcomes). It is jointly convex in (η, μ). It is minimised by the
//! projected Levenberg–Marquardt/Newton method of `solver` (shared with the contextual
//! dual) with an analytic gradient and Hessian and box bounds on ln η and ν; afterwards
//! the KL of the normalised weights is checked against ε and, if it is violated, η is
//! re-solved by bisection with ν fixed. The REPS dual, one-dimensional, has its own
//! safeguarded Newton solve with an Armijo line search.
//!
//! Layout: [`NodeFeatures`] (features at the quadrature nodes), [`EmpoweredDual`] (the
//! Empowered Skills dual), [`solve_reps`] (REPS) and `solver` (the generic solver core).

use crate::algorithm::SolverStatus;

mod empowered;
mod features;
mod reps;
pub(crate) mod solver;

pub use empowered::{DualEval, EmpoweredDual};
pub use features::NodeFeatures;
pub(crate) use features::{grid_lattice, top_mass_nodes};
pub(crate) use reps::{bisect_eta, weights_for};
pub use reps::{reps_dual, solve_reps};

/// About this many quadrature nodes estimate the outcome part of the dual's Hessian.
const HESSIAN_NODES: usize = 1024;

/// Numerically stable ln Σ exp(x_i); −∞ for an empty slice.
pub fn log_sum_exp(xs: &[f64]) -> f64 {
    let m = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + xs.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

/// softmax(x) written into `out`; returns ln Σ exp(x). The exponentials over the
/// quadrature nodes dominate an update: they run in [`crate::vexp`]'s vectorised kernel.
pub(crate) fn softmax_into(xs: &[f64], out: &mut [f64]) -> f64 {
    // Over the common length, as the kernel always did: no panic on a mismatch.
    let n = xs.len().min(out.len());
    out[..n].copy_from_slice(&xs[..n]);
    softmax_in_place(&mut out[..n])
}

/// [`softmax_into`] overwriting its input, which saves a node-sized buffer per evaluation.
pub(crate) fn softmax_in_place(xs: &mut [f64]) -> f64 {
    #[cfg(test)]
    if tests::REFERENCE_KERNELS.with(std::cell::Cell::get) {
        let logits = xs.to_vec();
        return softmax_into_reference(&logits, xs);
    }
    let m = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let s = crate::vexp::exp_shifted_sum(xs, m);
    crate::vexp::scale(xs, 1.0 / s);
    m + s.ln()
}

/// The scalar softmax the vectorised one replaced (libm `exp`, sequential sum), kept as
/// the reference the tests compare against.
#[cfg(test)]
fn softmax_into_reference(xs: &[f64], out: &mut [f64]) -> f64 {
    let m = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let mut s = 0.0;
    for (o, x) in out.iter_mut().zip(xs) {
        *o = (x - m).exp();
        s += *o;
    }
    let inv = 1.0 / s;
    for o in out.iter_mut() {
        *o *= inv;
    }
    m + s.ln()
}

/// nalgebra 0.35's `gemm` hands a product to `matrixmultiply` only when the rows and
/// columns of both the result and the left factor exceed this (its `SMALL_DIM`), and
/// otherwise runs one matrix–vector product per column, which sums in another order.
pub(crate) const NALGEBRA_SMALL_DIM: usize = 5;

/// A·Aᵀ of the k×S column-major matrix `a` (the outcome covariance of the dual's
/// Hessian from its centred, weighted nodes), written into `out` (k×k).
///
/// The product is symmetric: from k = 14 on, the rows split into the first 8 (one row
/// block of `matrixmultiply`'s kernel) and the rest, and only the upper blocks are
/// multiplied, the lower one mirrored, which saves about a quarter of the kernel's work.
/// Each entry is the dot product one k×S·S×k product computes, term for term in the same
/// order (the kernel's order over S does not depend on where the entry lies in its
/// result, and x·y = y·x), so the result is the same to the bit.
pub(crate) fn gram_into(a: &[f64], k: usize, s: usize, out: &mut nalgebra::DMatrix<f64>) {
    const SPLIT: usize = 8;
    let dm = nalgebra::DMatrixView::from_slice(a, k, s);
    let dt = nalgebra::DMatrixView::from_slice_with_strides(a, s, k, k, 1);
    if k <= SPLIT + NALGEBRA_SMALL_DIM || s <= NALGEBRA_SMALL_DIM {
        out.gemm(1.0, &dm, &dt, 0.0);
        return;
    }
    let r = k - SPLIT;
    let (top, rest) = (dm.rows(0, SPLIT), dm.rows(SPLIT, r));
    let (left, right) = (dt.columns(0, SPLIT), dt.columns(SPLIT, r));
    out.view_mut((0, 0), (SPLIT, SPLIT))
        .gemm(1.0, &top, &left, 0.0);
    out.view_mut((0, SPLIT), (SPLIT, r))
        .gemm(1.0, &top, &right, 0.0);
    out.view_mut((SPLIT, SPLIT), (r, r))
        .gemm(1.0, &rest, &right, 0.0);
    for i in SPLIT..k {
        for j in 0..SPLIT {
            out[(i, j)] = out[(j, i)];
        }
    }
}

/// KL(w ‖ uniform) = Σ w_i ln(N w_i) of normalised weights.
pub fn kl_to_uniform(w: &[f64]) -> f64 {
    let n = w.len() as f64;
    w.iter()
        .filter(|&&v| v > 0.0)
        .map(|&v| v * (n * v).ln())
        .sum::<f64>()
        .max(0.0)
}

/// Solver options shared by both duals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Newton iteration limit.
    pub max_iterations: usize,
    /// Bound on |ν_i| (μ = β'ν in standardised units).
    pub nu_bound: f64,
    /// ℓ2 relaxation λ of the feature matching (0 = exact matching).
    pub l2: f64,
    /// Lower bound on η in standardised units.
    pub eta_min: f64,
    /// Upper bound on η in standardised units.
    pub eta_max: f64,
    /// Tolerance on |∂g/∂η| = |ε − KL|, relative to max(ε, 1).
    pub tolerance: f64,
    /// Tolerance on the feature residual of the free multipliers (features lie in
    /// [0, 1]; the default 1e-5 is far below the sampling noise of a 50-sample batch).
    pub feature_tolerance: f64,
    /// Tolerance on |ε − KL| in the joint (η, ν) solve, relative to max(ε, 1). A KL
    /// above ε is always repaired afterwards by bisection on η.
    pub joint_kl_tolerance: f64,
    /// Opt-in early stop: the joint solve also ends, as converged, when no sample weight
    /// moves by more than this for two iterations. The default 0 disables it, so that the
    /// dual itself is solved to the tolerances above (about a third faster with 1e-6 on
    /// the reaching task, at weight differences up to a tenth of 1/N).
    pub weight_tolerance: f64,
    /// About this many quadrature nodes estimate the outcome part of the Hessian when more
    /// carry probability (default 1024; `usize::MAX` makes it exact). The estimate only
    /// shapes the Newton steps, never the value or gradient, so it changes how fast the
    /// solve converges, not where to.
    pub hessian_nodes: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            max_iterations: 100,
            nu_bound: 1e3,
            l2: 0.0,
            eta_min: 1e-8,
            eta_max: 1e8,
            tolerance: 1e-9,
            feature_tolerance: 1e-5,
            joint_kl_tolerance: 1e-6,
            weight_tolerance: 0.0,
            hessian_nodes: HESSIAN_NODES,
        }
    }
}

impl SolverOptions {
    /// The options of a re-solve on a grid refined around the outcomes
    /// ([`crate::outcome::Quadrature::refined_around`]): the outcome part of the Hessian on
    /// up to [`REFINED_HESSIAN_NODES`] nodes and [`REFINED_ITERATION_FACTOR`] times the
    /// iterations. Once p̂ spreads over many fine nodes, a 1024-node Hessian slows the
    /// Newton steps to a crawl; the re-solve starts cold (ν = 0: the coarse solution, at
    /// its bound, is a worse start) and has to travel to |ν| of 10⁴–10⁶.
    pub fn refined(&self) -> SolverOptions {
        SolverOptions {
            hessian_nodes: REFINED_HESSIAN_NODES,
            max_iterations: REFINED_ITERATION_FACTOR * self.max_iterations,
            ..*self
        }
    }
}

/// A re-solve on a refined grid estimates the outcome part of the Hessian on up to this
/// many nodes: exactly every node of a refined 2-D grid of the default size, a
/// sub-lattice of a refined 3-D grid.
pub const REFINED_HESSIAN_NODES: usize = 1 << 15;

/// A re-solve on a refined grid has this many times the coarse solve's iterations.
pub const REFINED_ITERATION_FACTOR: usize = 3;

/// The solution of a dual, in standardised units.
#[derive(Debug, Clone)]
pub struct DualSolution {
    /// η (standardised).
    pub eta: f64,
    /// ν, with μ = β'ν (standardised). Empty for REPS.
    pub nu: Vec<f64>,
    /// Normalised sample weights.
    pub weights: Vec<f64>,
    /// KL(w ‖ uniform).
    pub kl: f64,
    /// ‖Φᵀw − E_p̂\[φ\]‖_∞ (0 for REPS).
    pub feature_residual: f64,
    /// Newton iterations (plus bisection steps, if any).
    pub iterations: usize,
    /// How the solve ended.
    pub status: SolverStatus,
    /// What happened, for the report.
    pub notes: Vec<String>,
    /// The dual value at the solution.
    pub value: f64,
    /// Per Newton iteration: (dual value, max feature residual, |∂g/∂η|, LM trials).
    pub history: Vec<(f64, f64, f64, usize)>,
}

#[cfg(test)]
mod tests {
    use super::*;

    std::thread_local! {
        /// Makes this thread's softmax use the scalar reference kernel.
        pub(super) static REFERENCE_KERNELS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }

    /// The benchmark's batch: N = 50, d = 30, 2-D (64×64 grid) or 3-D (64³) outcomes.
    fn bench_update(dims: usize, reference: bool) -> crate::UpdateReport {
        use crate::outcome::{BoxRegion, OutcomeSpace};
        let q = crate::Gaussian::isotropic(vec![0.0; 30], 1.0).unwrap();
        let thetas = crate::sample_population(&q, 50, 3, 0);
        let rewards: Vec<f64> = thetas
            .iter()
            .map(|t| -1e4 * t.iter().map(|v| v * v).sum::<f64>())
            .collect();
        let outcomes: Vec<Vec<f64>> = thetas
            .iter()
            .map(|t| (0..dims).map(|j| (t[j] * 0.5).tanh()).collect())
            .collect();
        let space =
            OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; dims], vec![1.0; dims]).unwrap());
        let cfg = crate::EmpoweredConfig {
            beta: 1e4,
            ..Default::default()
        };
        REFERENCE_KERNELS.with(|r| r.set(reference));
        let up = crate::empowered_update(
            &q,
            &crate::Batch::with_outcomes(&thetas, &rewards, &outcomes),
            &cfg,
            &space,
            0,
        );
        REFERENCE_KERNELS.with(|r| r.set(false));
        up.unwrap().report
    }

    #[test]
    fn the_blocked_gram_product_is_the_full_one_to_the_bit() {
        for (k, s) in [
            (20, 1024),
            (20, 3150),
            (20, 7),
            (14, 300),
            (13, 300),
            (30, 999),
            (20, 3),
        ] {
            let a: Vec<f64> = (0..k * s)
                .map(|i| (0.731 * i as f64).sin() * (1.0 + (i % 7) as f64 * 1e-3))
                .collect();
            let mut blocked = nalgebra::DMatrix::zeros(k, k);
            gram_into(&a, k, s, &mut blocked);
            let dm = nalgebra::DMatrixView::from_slice(&a, k, s);
            let dt = nalgebra::DMatrixView::from_slice_with_strides(&a, s, k, k, 1);
            let mut full = nalgebra::DMatrix::zeros(k, k);
            full.gemm(1.0, &dm, &dt, 0.0);
            let bits =
                |m: &nalgebra::DMatrix<f64>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&blocked), bits(&full), "k = {k}, S = {s}");
        }
    }

    #[test]
    fn vectorised_kernels_leave_the_weights_within_1e9() {
        for dims in [2, 3] {
            let (fast, slow) = (bench_update(dims, false), bench_update(dims, true));
            assert_eq!(fast.solver_status, slow.solver_status, "{dims}-D");
            assert_eq!(fast.weights.len(), 50);
            let worst = fast
                .weights
                .iter()
                .zip(&slow.weights)
                .map(|(a, b)| (a - b).abs() / b.abs().max(1e-300))
                .fold(0.0, f64::max);
            assert!(
                worst <= 1e-9,
                "{dims}-D: weights differ by {worst:e} relative"
            );
        }
    }

    #[test]
    fn vectorised_softmax_matches_the_reference() {
        // Peaked and flat logits over a 64×64 grid's worth of nodes.
        for spread in [1e-3, 1.0, 50.0, 800.0] {
            let xs: Vec<f64> = (0..4099)
                .map(|i| spread * ((i as f64 * 0.7).sin() - 0.3 * (i as f64 * 0.013).cos()))
                .collect();
            let (mut a, mut b) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
            let (la, lb) = (
                softmax_into(&xs, &mut a),
                softmax_into_reference(&xs, &mut b),
            );
            assert!((la - lb).abs() <= 1e-14 * lb.abs().max(1.0), "{la} {lb}");
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-14 * y + 1e-300, "{x:e} {y:e}");
            }
        }
    }

    #[test]
    fn log_sum_exp_is_stable() {
        assert!((log_sum_exp(&[1000.0, 1000.0]) - (1000.0 + 2f64.ln())).abs() < 1e-12);
        assert_eq!(log_sum_exp(&[]), f64::NEG_INFINITY);
    }

    #[test]
    fn reps_solution_meets_the_bound() {
        let r: Vec<f64> = (0..50).map(|i| -((i * 7 % 13) as f64)).collect();
        let m = r.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let s = 3.0;
        let r: Vec<f64> = r.iter().map(|v| (v - m) / s).collect();
        let sol = solve_reps(&r, 0.5, &SolverOptions::default());
        assert!(sol.kl <= 0.5 * (1.0 + 1e-9), "{}", sol.kl);
        assert!((sol.kl - 0.5).abs() < 1e-6, "{}", sol.kl);
    }
}
