//! The episodic REPS dual g(η) and its safeguarded Newton solve.

use super::{kl_to_uniform, softmax_into, DualSolution, SolverOptions};
use crate::algorithm::SolverStatus;

/// The episodic REPS dual g(η) = ηε + η ln((1/N) Σ exp(r'_i/η)).
///
/// Returns (g, ∂g/∂η, ∂²g/∂η²).
pub fn reps_dual(r: &[f64], epsilon: f64, eta: f64) -> (f64, f64, f64) {
    let n = r.len() as f64;
    let a: Vec<f64> = r.iter().map(|v| v / eta).collect();
    let mut w = vec![0.0; a.len()];
    let lse = softmax_into(&a, &mut w);
    let mean_a: f64 = w.iter().zip(&a).map(|(w, a)| w * a).sum();
    let var_a: f64 = w
        .iter()
        .zip(&a)
        .map(|(w, a)| w * (a - mean_a).powi(2))
        .sum();
    let g = eta * epsilon + eta * (lse - n.ln());
    let dg = epsilon + lse - n.ln() - mean_a;
    let d2g = var_a / eta;
    (g, dg, d2g)
}

pub(crate) fn weights_for(c: &[f64], eta: f64) -> Vec<f64> {
    let a: Vec<f64> = c.iter().map(|v| v / eta).collect();
    let mut w = vec![0.0; a.len()];
    softmax_into(&a, &mut w);
    w
}

/// Finds the smallest η in [lo, hi] (log-bisection) with KL(softmax(c/η)) ≤ ε.
///
/// KL(softmax(c/η) ‖ uniform) falls monotonically in η, so this is well defined.
pub(crate) fn bisect_eta(c: &[f64], epsilon: f64, mut lo: f64, mut hi: f64) -> (f64, usize) {
    let mut steps = 0;
    if kl_to_uniform(&weights_for(c, lo)) <= epsilon {
        return (lo, 0);
    }
    while kl_to_uniform(&weights_for(c, hi)) > epsilon && steps < 200 {
        hi *= 10.0;
        steps += 1;
    }
    for _ in 0..200 {
        if hi / lo < 1.0 + 1e-12 {
            break;
        }
        let mid = (lo * hi).sqrt();
        steps += 1;
        if kl_to_uniform(&weights_for(c, mid)) > epsilon {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (hi, steps)
}

/// Solves the REPS dual in t = ln η by safeguarded Newton, then checks KL ≤ ε and falls
/// back to bisection if the check fails.
pub fn solve_reps(r: &[f64], epsilon: f64, opts: &SolverOptions) -> DualSolution {
    let (lo_t, hi_t) = (opts.eta_min.ln(), opts.eta_max.ln());
    let max_kl = {
        let m = r.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let ties = r
            .iter()
            .filter(|&&v| v >= m - 1e-14 * (1.0 + m.abs()))
            .count();
        (r.len() as f64 / ties as f64).ln()
    };
    let mut notes = Vec::new();
    if max_kl <= epsilon {
        // ∂g/∂η = ε − KL > 0 everywhere: the bound cannot bind and η goes to its floor.
        let eta = opts.eta_min;
        let w = weights_for(r, eta);
        notes.push(format!(
            "the KL bound cannot bind (largest reachable KL {max_kl:.3} ≤ ε): η at its lower bound"
        ));
        let (value, _, _) = reps_dual(r, epsilon, eta);
        return DualSolution {
            eta,
            nu: Vec::new(),
            kl: kl_to_uniform(&w),
            weights: w,
            feature_residual: 0.0,
            iterations: 0,
            status: SolverStatus::BoundHit,
            notes,
            value,
            history: Vec::new(),
        };
    }
    let mut t: f64 = 0.0;
    let mut iterations = 0;
    let mut converged = false;
    for _ in 0..opts.max_iterations {
        iterations += 1;
        let eta = t.exp();
        let (g, dg, d2g) = reps_dual(r, epsilon, eta);
        let gt = eta * dg;
        let gtt = eta * eta * d2g + eta * dg;
        if dg.abs() <= opts.tolerance * epsilon.max(1.0) {
            converged = true;
            break;
        }
        let step = if gtt > 0.0 { -gt / gtt } else { -gt.signum() };
        let step = step.clamp(-2.0, 2.0);
        // Near the optimum the decrease a Newton step predicts, ½·g_t²/g_tt, falls below
        // the rounding of g itself, so Armijo's test compares noise and rejects it: take
        // such a step whole.
        let negligible = gtt > 0.0 && 0.5 * gt * gt / gtt <= 1e-13 * g.abs().max(1e-300);
        let mut s = 1.0;
        let mut moved = false;
        for _ in 0..50 {
            let tn = (t + s * step).clamp(lo_t, hi_t);
            let (gn, _, _) = reps_dual(r, epsilon, tn.exp());
            if gn <= g + 1e-4 * s * step * gt || negligible {
                t = tn;
                moved = true;
                break;
            }
            s *= 0.5;
        }
        if !moved {
            break;
        }
    }
    let mut eta = t.exp();
    let mut w = weights_for(r, eta);
    let mut kl = kl_to_uniform(&w);
    let mut status = if converged {
        SolverStatus::Converged
    } else {
        SolverStatus::MaxIterations
    };
    if kl > epsilon * (1.0 + 1e-9) || !converged {
        let (e, steps) = bisect_eta(r, epsilon, opts.eta_min, eta.max(opts.eta_min) * 2.0);
        if kl > epsilon * (1.0 + 1e-9) {
            // A converged Newton solve ends within its tolerance of KL = ε, on either side;
            // bisection then only polishes it onto the safe side. Otherwise it is a repair.
            if converged {
                notes.push(format!(
                    "η polished by bisection (KL was {kl:.10}, ε = {epsilon})"
                ));
            } else {
                notes.push(format!(
                    "Newton ended with KL {kl:.6} > ε; η re-solved by bisection"
                ));
                status = SolverStatus::Fallback;
            }
            eta = e;
        } else if e < eta {
            // Newton stopped early on the safe side: bisection tightens it.
            eta = e;
        }
        iterations += steps;
        w = weights_for(r, eta);
        kl = kl_to_uniform(&w);
    }
    let (value, _, _) = reps_dual(r, epsilon, eta);
    DualSolution {
        eta,
        nu: Vec::new(),
        weights: w,
        kl,
        feature_residual: 0.0,
        iterations,
        status,
        notes,
        value,
        history: Vec::new(),
    }
}
