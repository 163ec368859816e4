//! The one solver of the Empowered Skills duals, plain ([`super::EmpoweredDual`]) and
//! contextual ([`crate::contextual::dual::ContextualDual`]).
//!
//! Both duals are convex in x = (ln η, further multipliers) and both are minimised the
//! same way: a projected Newton method with Levenberg–Marquardt damping scaled by each
//! variable's own curvature (Marquardt), a trust-region update of the damping from the
//! ratio of actual to predicted decrease, and a two-metric projection onto box bounds (a
//! variable on its bound whose step points outwards is held, and the step recomputed
//! without it). Afterwards [`bound_kl`] checks the KL of the weights against ε and, if it
//! is violated, re-solves η by bisection with the other multipliers fixed.
//!
//! A dual enters through [`Objective`]: its value at trial points, its value, gradient
//! and Hessian at accepted points, and its convergence test.

use nalgebra::{DMatrix, DVector};

use super::{bisect_eta, kl_to_uniform, weights_for, SolverOptions};
use crate::algorithm::SolverStatus;

/// One evaluation of a dual at an accepted point.
pub(crate) trait Evaluation {
    /// g(x).
    fn value(&self) -> f64;
    /// ∇g(x).
    fn grad(&self) -> &DVector<f64>;
    /// ∇²g(x), taken out of the evaluation (the solver needs it once).
    fn take_hessian(&mut self) -> Option<DMatrix<f64>>;
    /// The normalised sample weights at x.
    fn weights(&self) -> &[f64];
    /// The largest constraint residual, for the iteration history.
    fn residual(&self) -> f64;
    /// ∂g/∂η = ε − KL, for the iteration history.
    fn d_eta(&self) -> f64;
}

/// A dual as the solver sees it.
pub(crate) trait Objective {
    /// What a trial evaluation computed that the full evaluation at the same point reuses.
    type Cache;
    /// A full evaluation.
    type Eval: Evaluation;
    /// The value alone at a trial point.
    fn trial(&self, x: &[f64]) -> (f64, Self::Cache);
    /// Value, gradient and Hessian at x, reusing a trial's cache at the same point.
    fn evaluate(&self, x: &[f64], cache: Option<&Self::Cache>) -> Self::Eval;
    /// Whether `eval` meets the tolerances of `opts`; `held[i]` marks a variable on its
    /// bound whose gradient points outwards (its residual does not count).
    fn converged(&self, eval: &Self::Eval, held: &[bool], opts: &SolverOptions) -> bool;
}

/// Where [`minimise`] ended.
pub(crate) struct Minimum<E, C> {
    /// The last accepted point.
    pub x: Vec<f64>,
    /// The trial's cache at `x` (`None` when no step was accepted), for an evaluation at
    /// the end that needs the same expensive part.
    pub cache: Option<C>,
    /// Newton iterations.
    pub iterations: usize,
    /// Whether the tolerances were met (or the stall rule ended the solve).
    pub converged: bool,
    /// The evaluation at the end of a solve the stall rule ended (`None` otherwise).
    pub stalled: Option<E>,
    /// Per iteration: (dual value, largest residual, |∂g/∂η|, damping trials).
    pub history: Vec<(f64, f64, f64, usize)>,
}

/// Minimises `objective` over the box [lower, upper] from `x0` (projected onto the box).
pub(crate) fn minimise<O: Objective>(
    objective: &O,
    x0: Vec<f64>,
    lower: &[f64],
    upper: &[f64],
    opts: &SolverOptions,
) -> Minimum<O::Eval, O::Cache> {
    let dim = x0.len();
    let project = |x: &mut [f64]| {
        for (i, v) in x.iter_mut().enumerate() {
            *v = v.clamp(lower[i], upper[i]);
        }
    };
    let on_lo = |x: &[f64], i: usize| x[i] <= lower[i] + 1e-12 * (1.0 + lower[i].abs());
    let on_hi = |x: &[f64], i: usize| x[i] >= upper[i] - 1e-12 * (1.0 + upper[i].abs());
    let mut x = x0;
    project(&mut x);
    let mut last_cache = None;
    let mut iterations = 0;
    let mut converged = false;
    let mut stalled_eval = None;
    let mut ev = objective.evaluate(&x, None);
    // Levenberg–Marquardt damping with a trust-region style update: RBF features are
    // nearly collinear, so the Hessian has flat directions in which a plain Newton
    // step would jump far out; the damping keeps steps where the model is trusted.
    let mut lambda: Option<f64> = None;
    let mut stalled = 0;
    let mut history = Vec::new();
    for _ in 0..opts.max_iterations {
        iterations += 1;
        // Variables at a bound whose gradient pushes outwards are held fixed.
        let mut active: Vec<bool> = (0..dim)
            .map(|i| {
                let g = ev.grad()[i];
                (on_lo(&x, i) && g > 0.0) || (on_hi(&x, i) && g < 0.0)
            })
            .collect();
        if objective.converged(&ev, &active, opts) {
            converged = true;
            break;
        }
        let h = ev
            .take_hessian()
            .unwrap_or_else(|| DMatrix::identity(dim, dim));
        let scale_all = (0..dim).map(|i| h[(i, i)]).fold(0.0, f64::max).max(1e-300);
        // Marquardt scaling: damp each variable by its own curvature, so that badly
        // scaled features are treated alike.
        let damping = |i: usize| h[(i, i)].max(0.0) + 1e-9 * scale_all;
        let mut lam = lambda.unwrap_or(1e-3).max(1e-12);
        let mut accepted = None;
        let mut trials = 0;
        for _ in 0..40 {
            trials += 1;
            // Two-metric projection: a variable sitting on its bound whose step points
            // outwards joins the active set, and the step is recomputed without it.
            let mut solved = None;
            for _ in 0..dim {
                let free: Vec<usize> = (0..dim).filter(|&i| !active[i]).collect();
                let n_free = free.len();
                let mut hd = DMatrix::zeros(n_free, n_free);
                let mut gf = DVector::zeros(n_free);
                for (a, &i) in free.iter().enumerate() {
                    gf[a] = ev.grad()[i];
                    for (b, &j) in free.iter().enumerate() {
                        hd[(a, b)] = h[(i, j)];
                    }
                    hd[(a, a)] += lam * damping(i);
                }
                let Some(ch) = hd.clone().cholesky() else {
                    break;
                };
                let step = ch.solve(&(-&gf));
                let mut grew = false;
                for (a, &i) in free.iter().enumerate() {
                    if (on_lo(&x, i) && step[a] < 0.0) || (on_hi(&x, i) && step[a] > 0.0) {
                        active[i] = true;
                        grew = true;
                    }
                }
                if !grew {
                    solved = Some((free, step, gf, hd));
                    break;
                }
            }
            let Some((free, step, gf, hd)) = solved else {
                lam *= 10.0;
                continue;
            };
            let mut xn = x.clone();
            for (a, &i) in free.iter().enumerate() {
                xn[i] += step[a];
            }
            project(&mut xn);
            let dx = DVector::from_iterator(free.len(), free.iter().map(|&i| xn[i] - x[i]));
            // The model's curvature is the undamped Hessian: undo the damping in place
            // (the plain dual's results are pinned to this arithmetic).
            let mut hf = hd;
            for (a, &i) in free.iter().enumerate() {
                hf[(a, a)] -= lam * damping(i);
            }
            let predicted = -(gf.dot(&dx) + 0.5 * dx.dot(&(&hf * &dx)));
            let (value, cache) = objective.trial(&xn);
            let actual = ev.value() - value;
            let rho = if predicted > 0.0 {
                actual / predicted
            } else {
                -1.0
            };
            if value.is_finite()
                && actual >= -1e-14 * ev.value().abs()
                && (rho > 0.1 || predicted <= 1e-15 * ev.value().abs().max(1e-300))
            {
                if rho > 0.75 {
                    lam /= 4.0;
                } else if rho < 0.25 {
                    lam *= 2.0;
                }
                accepted = Some((xn, cache));
                break;
            }
            lam *= 8.0;
        }
        lambda = Some(lam);
        history.push((ev.value(), ev.residual(), ev.d_eta().abs(), trials));
        let Some((xn, cache)) = accepted else {
            break;
        };
        let moved = xn
            .iter()
            .zip(&x)
            .any(|(a, b)| (a - b).abs() > 1e-15 * (1.0 + b.abs()));
        x = xn;
        last_cache = Some(cache);
        if !moved {
            break;
        }
        let previous = ev.value();
        let dw = |old: &[f64], new: &[f64]| {
            old.iter()
                .zip(new)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        let previous_weights = (opts.weight_tolerance > 0.0).then(|| ev.weights().to_vec());
        // The accepted trial evaluated the dual's expensive part at the new point: reuse it.
        ev = objective.evaluate(&x, last_cache.as_ref());
        // In the flat directions left at a bound, progress no longer changes what the
        // update uses: stop once the sample weights (mean 1/N) move by less than
        // `weight_tolerance`, or the dual value stalls, for two steps in a row.
        let weights_settled =
            previous_weights.is_some_and(|old| dw(&old, ev.weights()) <= opts.weight_tolerance);
        if weights_settled || previous - ev.value() <= 1e-13 * ev.value().abs().max(1e-3) {
            stalled += 1;
            if stalled >= 2 {
                converged = true;
                stalled_eval = Some(ev);
                break;
            }
        } else {
            stalled = 0;
        }
    }
    Minimum {
        x,
        cache: last_cache,
        iterations,
        converged,
        stalled: stalled_eval,
        history,
    }
}

/// The KL bound enforced on a solution: the final status, η and the weights.
pub(crate) struct Bounded {
    /// How the solve ended.
    pub status: SolverStatus,
    /// η on the safe side of the bound.
    pub eta: f64,
    /// softmax(c/η).
    pub weights: Vec<f64>,
    /// KL(w ‖ uniform) ≤ ε (up to 1e-9 relative).
    pub kl: f64,
    /// Bisection steps.
    pub steps: usize,
}

/// The status of a solve that ended at (`converged`, `bound_hit`), with the KL bound
/// enforced on the combined rewards `c` at `eta`: with the other multipliers fixed,
/// KL(softmax(c/η)) falls monotonically in η, so bisection finds the η on the bound.
/// After a converged solve this only polishes the last digits; otherwise it is a repair
/// (status [`SolverStatus::Fallback`]). `fixed` names the multipliers held fixed, for
/// the note.
pub(crate) fn bound_kl(
    c: &[f64],
    epsilon: f64,
    eta: f64,
    (converged, bound_hit): (bool, bool),
    opts: &SolverOptions,
    fixed: &str,
    notes: &mut Vec<String>,
) -> Bounded {
    let mut status = if bound_hit {
        SolverStatus::BoundHit
    } else if converged {
        SolverStatus::Converged
    } else {
        SolverStatus::MaxIterations
    };
    let mut eta = eta;
    let mut weights = weights_for(c, eta);
    let mut kl = kl_to_uniform(&weights);
    let mut steps = 0;
    if kl > epsilon * (1.0 + 1e-9) {
        let (e, s) = bisect_eta(c, epsilon, opts.eta_min, eta * 2.0);
        if converged || bound_hit {
            notes.push(format!(
                "η polished by bisection (KL was {kl:.8}, ε = {epsilon})"
            ));
        } else {
            notes.push(format!(
                "the solve stopped early with KL {kl:.6} > ε = {epsilon}; η re-solved by bisection with {fixed} fixed"
            ));
            status = SolverStatus::Fallback;
        }
        steps = s;
        eta = e;
        weights = weights_for(c, eta);
        kl = kl_to_uniform(&weights);
    }
    Bounded {
        status,
        eta,
        weights,
        kl,
        steps,
    }
}
