//! A diversity target for Empowered Skills: the user states how spread the outcomes should
//! be, and β becomes the Lagrange multiplier of the constraint H(O) ≥ h* (derivation in
//! `docs/diversity-target.md`).
//!
//! Each update maximises E_w\[R\] subject to KL(w ‖ uniform) ≤ ε and H_w(O) ≥ h*, where
//! H_w(O) is the entropy of the *reweighted* batch's outcomes: the entropy of the Gaussian
//! fitted to them with the weights w (continuous outcomes; the measure the experiment
//! tables report as the outcome entropy, and the one a per-dimension spread σ converts
//! to), or the Shannon entropy of the reweighted categories (finite outcomes). For a fixed
//! β the update is the existing Empowered Skills solve; β is found by a safeguarded root
//! search in ln β on H_w(β) − h*, each evaluation one fixed-β solve, so every candidate
//! satisfies the KL bound and the chosen one does too.

use serde::{Deserialize, Serialize};

use crate::algorithm::SolverStatus;
pub use crate::algorithm::TargetReport;
use crate::dual::{DualSolution, SolverOptions};
use crate::error::Error;
use crate::outcome::OutcomeSpace;

use super::{solve_at_beta, EmpoweredConfig, FeatureSetup};

/// ½·ln(2πe): the entropy of a unit-variance Gaussian, per dimension.
pub const HALF_LN_2PI_E: f64 = 1.418_938_533_204_672_7;

/// The entropy (nats) of a Gaussian with independent per-dimension standard deviations
/// `std`: Σ_j ln(σ_j·√(2πe)). This is how a target spread becomes a target entropy.
///
/// ```
/// use empowered::empowered::target::entropy_of_std;
/// // A 5 cm spread in each of two dimensions.
/// let h = entropy_of_std(&[0.05, 0.05]).unwrap();
/// assert!((h - 2.0 * (0.05f64.ln() + 1.4189385332046727)).abs() < 1e-12);
/// assert!(entropy_of_std(&[0.05, -1.0]).is_err());
/// ```
pub fn entropy_of_std(std: &[f64]) -> Result<f64, Error> {
    if std.is_empty() {
        return Err(Error::InvalidInput(
            "target_outcome_std is empty: give one spread per outcome dimension".into(),
        ));
    }
    for (j, &s) in std.iter().enumerate() {
        if !(s.is_finite() && s > 0.0) {
            return Err(Error::param(
                &format!("target_outcome_std[{j}]"),
                s,
                "every spread must be a finite number > 0 (outcome units)",
            ));
        }
    }
    Ok(std.iter().map(|s| s.ln() + HALF_LN_2PI_E).sum())
}

/// How the multiplier β is searched for in each update of a targeted run.
///
/// ```
/// use empowered::empowered::target::TargetSearch;
/// let s = TargetSearch::default();
/// assert_eq!(s.tolerance, 0.05);
/// s.validate().unwrap();
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetSearch {
    /// An update whose reweighted outcome entropy is within this many nats of the target
    /// ends the search (default 0.05).
    pub tolerance: f64,
    /// Fixed-β solves per update at most, the β = 0 (REPS) solve not counted (default 16).
    pub max_evaluations: usize,
    /// The largest β tried, in units of the batch's reward standard deviation (β' = β/std(r),
    /// default 1000: the rewards then weigh a thousandth of the outcome term). A target
    /// still out of reach there is "not reached" in that update.
    pub max_beta_standardised: f64,
    /// The smallest β > 0 tried, in the same units (default 1e-6); below it β is 0.
    pub min_beta_standardised: f64,
}

impl Default for TargetSearch {
    fn default() -> Self {
        TargetSearch {
            tolerance: 0.05,
            max_evaluations: 16,
            max_beta_standardised: 1e3,
            min_beta_standardised: 1e-6,
        }
    }
}

impl TargetSearch {
    /// Whether every field has its default (then the config leaves it out of its JSON).
    pub fn is_default(&self) -> bool {
        *self == TargetSearch::default()
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(Error::param(
                "target_search.tolerance",
                self.tolerance,
                "must be a finite number of nats > 0",
            ));
        }
        if self.max_evaluations == 0 || self.max_evaluations > 200 {
            return Err(Error::param(
                "target_search.max_evaluations",
                self.max_evaluations as f64,
                "must be in 1..=200",
            ));
        }
        let (lo, hi) = (self.min_beta_standardised, self.max_beta_standardised);
        if !(lo.is_finite() && lo > 0.0) {
            return Err(Error::param(
                "target_search.min_beta_standardised",
                lo,
                "must be a finite number > 0",
            ));
        }
        if !(hi.is_finite() && hi > lo) {
            return Err(Error::param(
                "target_search.max_beta_standardised",
                hi,
                "must be finite and above min_beta_standardised",
            ));
        }
        Ok(())
    }
}

/// Resolves the two target keywords to one entropy target (nats), `None` without one.
///
/// Checks that at most one is given and that the value is finite; the outcome-space
/// checks are [`check_target_for_space`]'s.
pub fn resolve_target(entropy: Option<f64>, std: Option<&[f64]>) -> Result<Option<f64>, Error> {
    match (entropy, std) {
        (Some(_), Some(_)) => Err(Error::InvalidInput(
            "target_outcome_entropy and target_outcome_std are two ways of saying the same \
             target: give one of them"
                .into(),
        )),
        (Some(h), None) => {
            if !h.is_finite() {
                return Err(Error::param(
                    "target_outcome_entropy",
                    h,
                    "must be a finite number of nats",
                ));
            }
            Ok(Some(h))
        }
        (None, Some(s)) => entropy_of_std(s).map(Some),
        (None, None) => Ok(None),
    }
}

/// The largest value the target's entropy measure can take on `space`.
///
/// Continuous outcomes: the measure is the entropy of the fitted Gaussian, which is
/// largest when each coordinate's variance is largest, (w_j/2)² for a side w_j (half the
/// weight on each face): Σ_j ln(w_j/2·√(2πe)). The uniform density, the widest *density*
/// on the box, reaches Σ_j ln(w_j/√12·√(2πe)), 0.55 nats per dimension less; a target
/// between the two asks for outcomes piled against the faces. Finite outcomes: ln(categories).
pub fn max_outcome_entropy(space: &OutcomeSpace) -> f64 {
    match space {
        OutcomeSpace::Continuous(b) => b
            .lower()
            .iter()
            .zip(b.upper())
            .map(|(l, u)| (0.5 * (u - l)).ln() + HALF_LN_2PI_E)
            .sum(),
        OutcomeSpace::Finite { categories } => (*categories as f64).ln(),
    }
}

/// Refuses a target that no outcome distribution on `space` can meet (above
/// [`max_outcome_entropy`]) and a spread whose length is not the outcome dimension.
pub fn check_target_for_space(
    target: f64,
    std: Option<&[f64]>,
    space: &OutcomeSpace,
) -> Result<(), Error> {
    if let Some(s) = std {
        match space {
            OutcomeSpace::Finite { .. } => {
                return Err(Error::InvalidInput(
                    "target_outcome_std needs continuous outcomes; for finite outcomes give \
                     target_outcome_entropy (nats, at most ln(categories))"
                        .into(),
                ))
            }
            OutcomeSpace::Continuous(b) => {
                crate::error::check_len("target_outcome_std", b.dim(), s.len())?
            }
        }
    }
    let max = max_outcome_entropy(space);
    if target > max {
        let what = match space {
            OutcomeSpace::Continuous(_) => {
                "outcomes split between the faces of the outcome box (a spread of half its side)"
            }
            OutcomeSpace::Finite { .. } => "uniform categories",
        };
        return Err(Error::InvalidInput(format!(
            "the diversity target {} nats is infeasible: no outcome distribution has more \
             entropy than {what}, {} nats; lower the target or widen the outcome region",
            crate::error::short(target),
            crate::error::short(max)
        )));
    }
    Ok(())
}

/// The entropy H_w(O) of the reweighted outcomes (weights sum to 1), the measure of a
/// diversity target.
///
/// Continuous outcomes: the entropy of the Gaussian fitted robustly to the weighted
/// outcomes ([`robust_gaussian_fit_entropy`](crate::metrics::robust_gaussian_fit_entropy):
/// the weighted fit with the policy's normalisation 1 − Σ w_i², points beyond the χ²
/// 97.5 % quantile of its Mahalanobis distance dropped, refitted, and scaled by the
/// Gaussian consistency factor). On Gaussian outcomes it estimates what the plain fit
/// does; a failed rollout far from the rest cannot meet a target by itself
/// (`docs/diversity-target.md`, §1). Finite outcomes: −Σ_c p_c ln p_c with p_c the weight
/// on category c.
///
/// ```
/// use empowered::empowered::target::weighted_outcome_entropy;
/// use empowered::metrics::robust_gaussian_fit_entropy;
/// use empowered::outcome::{BoxRegion, OutcomeSpace};
/// let pts: Vec<Vec<f64>> = (0..40).map(|i| vec![(i as f64 * 0.618).fract(), (i as f64 * 0.382).fract()]).collect();
/// let w = vec![1.0 / 40.0; 40];
/// let space = OutcomeSpace::Continuous(BoxRegion::new(vec![0.0; 2], vec![1.0; 2]).unwrap());
/// let h = weighted_outcome_entropy(&pts, &w, &space);
/// assert_eq!(h, robust_gaussian_fit_entropy(&pts, &w));
/// ```
pub fn weighted_outcome_entropy(
    outcomes: &[Vec<f64>],
    weights: &[f64],
    space: &OutcomeSpace,
) -> f64 {
    match space {
        OutcomeSpace::Finite { categories } => {
            let mut p = vec![0.0; *categories];
            for (o, w) in outcomes.iter().zip(weights) {
                // Categories were checked by the feature setup before any solve.
                if let Some(slot) = p.get_mut(o[0] as usize) {
                    *slot += w;
                }
            }
            -p.iter()
                .filter(|&&v| v > 0.0)
                .map(|v| v * v.ln())
                .sum::<f64>()
        }
        OutcomeSpace::Continuous(_) => {
            crate::metrics::robust_gaussian_fit_entropy(outcomes, weights)
        }
    }
}

/// The weights a diversity target measures with: those of the failed rollouts set to 0
/// and the rest renormalised to sum to 1 (`failed` empty: the weights as they are). All
/// mass on failed rollouts gives all zeros, whose entropy is −∞: no spread of outcomes
/// that did not happen meets a target.
///
/// ```
/// use empowered::empowered::target::target_weights;
/// let w = target_weights(&[0.5, 0.25, 0.25], &[false, true, false]);
/// assert_eq!(w.as_ref(), &[2.0 / 3.0, 0.0, 1.0 / 3.0]);
/// assert_eq!(target_weights(&[0.5, 0.5], &[]).as_ref(), &[0.5, 0.5]);
/// assert_eq!(target_weights(&[0.5, 0.5], &[true, true]).as_ref(), &[0.0, 0.0]);
/// ```
pub fn target_weights<'w>(weights: &'w [f64], failed: &[bool]) -> std::borrow::Cow<'w, [f64]> {
    if failed.is_empty() || !failed.iter().any(|&f| f) {
        return std::borrow::Cow::Borrowed(weights);
    }
    let mut w: Vec<f64> = weights
        .iter()
        .zip(failed)
        .map(|(&w, &f)| if f { 0.0 } else { w.max(0.0) })
        .collect();
    let total: f64 = w.iter().sum();
    if total > 0.0 {
        w.iter_mut().for_each(|v| *v /= total);
    }
    std::borrow::Cow::Owned(w)
}

/// The lowest reading the targets' measures give: the entropy of a d-dimensional Gaussian
/// whose covariance eigenvalues all sit at the 1e-300 floor (about −690 nats in 2-D). An
/// update that cannot measure its target reports its readings floored here, so that a
/// stored report never holds −∞.
pub(crate) fn floored_reading(h: f64, d: usize) -> f64 {
    h.max(d as f64 * (HALF_LN_2PI_E + 0.5 * 1e-300f64.ln()))
}

/// Why a batch cannot measure a diversity target, if it cannot. `dof` is what the rollouts
/// that did not fail leave for the spread: their count less the rank of the fitted mean's
/// design on them (1 for the plain algorithm's mean; continuous outcomes), or their count
/// (finite outcomes); `needed` the least that measures one: the outcomes' dimension (a
/// d-dimensional covariance with fewer residual degrees of freedom is singular whatever the
/// weights, and its entropy reads as a collapse to the floor), or one rollout (finite).
///
/// Without a measure no β can be chosen by it: the floored reading says nothing about the
/// spread, yet read as a target out of reach it widened the policy (and with every rollout
/// failed the reading was −∞; `docs/diversity-target.md` §1). The update then takes the
/// β = 0 step: the reward alone, within the KL bound.
pub(crate) fn unmeasurable(dof: usize, needed: usize, failed: usize, n: usize) -> Option<String> {
    (dof < needed).then(|| {
        format!(
            "the diversity target could not be measured: the {} of {n} rollouts that did not \
             fail leave {dof} degree(s) of freedom for the spread where it needs {needed}; the \
             update took the β = 0 step",
            n - failed
        )
    })
}

/// The report of an update that could not measure its target `h`: β = 0, and both
/// entropies the measure's `reading` at the β = 0 weights, floored ([`floored_reading`]).
pub(crate) fn unmeasured_report(h: f64, reading: f64, dim: usize) -> TargetReport {
    let reading = floored_reading(reading, dim);
    TargetReport {
        beta: 0.0,
        target_entropy: h,
        achieved_entropy: reading,
        reps_entropy: reading,
        reached: false,
        evaluations: 0,
        per_context_gap: None,
        measured: false,
    }
}

/// The note of an update whose target was measured but not reached, `None` otherwise.
pub(crate) fn not_reached_note(t: &TargetReport) -> Option<String> {
    (t.measured && !t.reached).then(|| {
        format!(
            "the diversity target {:.3} nats was not reached within the KL bound: the widest \
             solved step reaches {:.3} nats (β = {}); later updates go on widening",
            t.target_entropy,
            t.achieved_entropy,
            crate::error::short(t.beta)
        )
    })
}

/// One fixed-β solve of the search: β' (standardised), the entropy of its weights and
/// whatever the caller needs to keep (the solution).
pub(crate) struct Evaluation<S> {
    pub beta_s: f64,
    pub entropy: f64,
    /// Whether the solve converged ([`SolverStatus::Converged`](crate::SolverStatus)).
    pub converged: bool,
    pub solution: S,
}

/// A point of the bracket: x = ln β', f = H − h*, and its evaluation.
type Bracketed<S> = (f64, f64, Evaluation<S>);

/// The evaluations with the largest H among the converged and among the others.
struct Widest<S> {
    solved: Option<Evaluation<S>>,
    unsolved: Option<Evaluation<S>>,
}

impl<S> Default for Widest<S> {
    fn default() -> Self {
        Widest {
            solved: None,
            unsolved: None,
        }
    }
}

impl<S> Widest<S> {
    fn offer(&mut self, e: Evaluation<S>) {
        let slot = if e.converged {
            &mut self.solved
        } else {
            &mut self.unsolved
        };
        // Ties keep the earlier, smaller β'.
        if slot.as_ref().is_none_or(|b| e.entropy > b.entropy) {
            *slot = Some(e);
        }
    }

    /// The widest solved step, or the widest unsolved one when none converged.
    fn take(self) -> Evaluation<S> {
        self.solved
            .or(self.unsolved)
            .expect("offered at least once")
    }
}

/// The safeguarded root search for β' ≥ 0 with H(β') = h*, on the fixed-β solve `eval`.
///
/// `reps` is the β = 0 evaluation. The search works in x = ln β': from the warm start it
/// steps by a factor 4 until the target is bracketed (or the β' range ends), then narrows
/// the bracket by the Illinois variant of false position, which keeps a bisection-like
/// guarantee on a monotone H. It returns the chosen evaluation, the number of fixed-β
/// solves, and whether the target was reached:
///
/// - H(0) ≥ h* − tol: β = 0 (the constraint is inactive; complementary slackness);
/// - an evaluation within tol of h*: that one;
/// - a bracket that narrowed to 1e-3 in ln β' or used up the evaluations: its upper end,
///   the smallest β' seen that meets the target;
/// - h* above every evaluation up to the largest β': among the converged evaluations,
///   β = 0's included, the one with the largest H (the widest *solved* step the KL bound
///   allows), "not reached"; the widest unconverged one only when none converged. An
///   unconverged solve's weights do not solve its dual, so its H says nothing sure about
///   what the KL step can reach, and the widest steps are the hardest solves.
pub(crate) fn search<S>(
    target: f64,
    warm_beta_s: f64,
    search: &TargetSearch,
    reps: Evaluation<S>,
    mut eval: impl FnMut(f64) -> Result<Evaluation<S>, Error>,
) -> Result<(Evaluation<S>, usize, bool), Error> {
    let tol = search.tolerance;
    if reps.entropy >= target - tol {
        return Ok((reps, 0, true));
    }
    let (lo_x, hi_x) = (
        search.min_beta_standardised.ln(),
        search.max_beta_standardised.ln(),
    );
    let step = 4f64.ln();
    let start = if warm_beta_s.is_finite() && warm_beta_s > 0.0 {
        warm_beta_s.ln().clamp(lo_x, hi_x)
    } else {
        0.0f64.clamp(lo_x, hi_x)
    };
    let mut evaluations = 0;
    let mut run = |x: f64, evaluations: &mut usize| -> Result<Evaluation<S>, Error> {
        *evaluations += 1;
        // The ends exactly, so that a capped update reports the stated cap.
        eval(if x >= hi_x {
            search.max_beta_standardised
        } else if x <= lo_x {
            search.min_beta_standardised
        } else {
            x.exp()
        })
    };
    let first = run(start, &mut evaluations)?;
    if (first.entropy - target).abs() <= tol {
        return Ok((first, evaluations, true));
    }
    // The bracket: (x, f) below the target and above it.
    let (mut below, mut above): (Option<(f64, f64)>, Option<Bracketed<S>>);
    let f0 = first.entropy - target;
    if f0 < 0.0 {
        // The widest solved and the widest unsolved step below the target so far.
        let mut widest = Widest::default();
        widest.offer(reps);
        below = Some((start, f0));
        widest.offer(first);
        above = None;
        let mut x = start;
        while above.is_none() {
            if x >= hi_x || evaluations >= search.max_evaluations {
                // Out of reach within this KL step.
                return Ok((widest.take(), evaluations, false));
            }
            x = (x + step).min(hi_x);
            let e = run(x, &mut evaluations)?;
            let f = e.entropy - target;
            if f.abs() <= tol {
                return Ok((e, evaluations, true));
            }
            if f >= 0.0 {
                above = Some((x, f, e));
            } else {
                if f > below.map_or(f64::NEG_INFINITY, |b| b.1) {
                    below = Some((x, f));
                }
                widest.offer(e);
            }
        }
    } else {
        above = Some((start, f0, first));
        below = None;
        let mut x = start;
        while below.is_none() {
            if x <= lo_x || evaluations >= search.max_evaluations {
                // Met with a β' as small as the search goes (or as far as it had time).
                let (_, _, best) = above.take().expect("set above");
                return Ok((best, evaluations, true));
            }
            x = (x - step).max(lo_x);
            let e = run(x, &mut evaluations)?;
            let f = e.entropy - target;
            if f.abs() <= tol {
                return Ok((e, evaluations, true));
            }
            if f < 0.0 {
                below = Some((x, f));
            } else {
                above = Some((x, f, e));
            }
        }
    }
    let (mut xl, mut fl) = below.expect("bracketed");
    let (mut xh, mut fh, mut best) = above.expect("bracketed");
    // Illinois: halve the retained end's f when the same end is kept twice in a row.
    let mut kept: i8 = 0;
    while xh - xl > 1e-3 && evaluations < search.max_evaluations {
        let x = if fh != fl {
            (xl - fl * (xh - xl) / (fh - fl)).clamp(xl + 0.01 * (xh - xl), xh - 0.01 * (xh - xl))
        } else {
            0.5 * (xl + xh)
        };
        let e = run(x, &mut evaluations)?;
        let f = e.entropy - target;
        if f.abs() <= tol {
            return Ok((e, evaluations, true));
        }
        if f < 0.0 {
            xl = x;
            fl = f;
            if kept == -1 {
                fh *= 0.5;
            }
            kept = -1;
        } else {
            xh = x;
            fh = f;
            best = e;
            if kept == 1 {
                fl *= 0.5;
            }
            kept = 1;
        }
    }
    Ok((best, evaluations, true))
}

/// The update's solve under the target `h` (nats): the chosen fixed-β solution, whether
/// it came from a refined grid, the report and its note (the target not reached, or not
/// measurable: [`unmeasurable`]). `rs` is the standardised rewards and their scale s
/// (β = β'·s); `beta_start` the warm start in reward units; `failed` the batch's failed
/// rollouts, which the target's measure leaves out.
#[allow(clippy::too_many_arguments)]
pub(super) fn solve_for_target(
    setup: &FeatureSetup,
    batch_outcomes: &[Vec<f64>],
    failed: &[bool],
    reps: &DualSolution,
    rs: (&[f64], f64),
    h: f64,
    beta_start: f64,
    config: &EmpoweredConfig,
    space: &OutcomeSpace,
    opts: &SolverOptions,
) -> Result<(DualSolution, bool, TargetReport, Option<String>), Error> {
    let (r, s) = rs;
    // The outcomes the dual saw: clamped onto the region (continuous), as given (finite).
    let outcomes = match &setup.quadrature {
        Some((_, inside)) => inside.as_slice(),
        None => batch_outcomes,
    };
    let entropy = |w: &[f64]| weighted_outcome_entropy(outcomes, &target_weights(w, failed), space);
    let reps_eval = {
        let (sol, refined) = solve_at_beta(setup, reps, r, 0.0, config, opts);
        Evaluation {
            beta_s: 0.0,
            entropy: entropy(&sol.weights),
            converged: sol.status == SolverStatus::Converged,
            solution: (sol, refined),
        }
    };
    let reps_entropy = reps_eval.entropy;
    let n = batch_outcomes.len();
    let n_failed = failed.iter().filter(|&&f| f).count();
    let (dof, needed) = match space {
        OutcomeSpace::Finite { .. } => (n - n_failed, 1),
        OutcomeSpace::Continuous(region) => ((n - n_failed).saturating_sub(1), region.dim()),
    };
    if let Some(note) = unmeasurable(dof, needed, n_failed, n) {
        let (sol, refined) = reps_eval.solution;
        let t = unmeasured_report(h, reps_entropy, needed);
        return Ok((sol, refined, t, Some(note)));
    }
    // Iterations of the fixed-β solves beyond REPS's, which every solve starts from.
    let mut extra_iterations = 0;
    let (chosen, evaluations, reached) = search(
        h,
        beta_start / s,
        &config.target_search,
        reps_eval,
        |beta_s| {
            let (sol, refined) = solve_at_beta(setup, reps, r, beta_s, config, opts);
            extra_iterations += sol.iterations - reps.iterations;
            let e = entropy(&sol.weights);
            if !e.is_finite() {
                return Err(Error::Numerical(format!(
                    "the reweighted outcome entropy at β = {} is not finite",
                    crate::error::short(beta_s * s)
                )));
            }
            Ok(Evaluation {
                beta_s,
                entropy: e,
                converged: sol.status == SolverStatus::Converged,
                solution: (sol, refined),
            })
        },
    )?;
    let Evaluation {
        beta_s,
        entropy: achieved,
        solution: (mut sol, refined),
        ..
    } = chosen;
    sol.iterations = reps.iterations + extra_iterations;
    let t = TargetReport {
        beta: beta_s * s,
        target_entropy: h,
        achieved_entropy: achieved,
        reps_entropy,
        reached,
        evaluations,
        per_context_gap: None,
        measured: true,
    };
    let note = not_reached_note(&t);
    Ok((sol, refined, t, note))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy(h: impl Fn(f64) -> f64) -> impl FnMut(f64) -> Result<Evaluation<()>, Error> {
        move |b| {
            Ok(Evaluation {
                beta_s: b,
                entropy: h(b),
                converged: true,
                solution: (),
            })
        }
    }

    fn at_zero(h: f64) -> Evaluation<()> {
        Evaluation {
            beta_s: 0.0,
            entropy: h,
            converged: true,
            solution: (),
        }
    }

    #[test]
    fn finds_the_root_of_a_monotone_entropy() {
        // H(β') = ln β' − 3: the root is β' = e^{3 + h*}.
        let s = TargetSearch::default();
        for target in [-8.0, -3.0, 0.0, 2.5] {
            let (e, n, ok) =
                search(target, 1.0, &s, at_zero(-20.0), toy(|b| b.ln() - 3.0)).unwrap();
            assert!(ok);
            assert!(
                (e.entropy - target).abs() <= s.tolerance,
                "{target}: {}",
                e.entropy
            );
            assert!(n <= s.max_evaluations);
        }
    }

    #[test]
    fn inactive_target_gives_beta_zero() {
        let s = TargetSearch::default();
        let (e, n, ok) = search(-5.0, 1.0, &s, at_zero(-4.0), toy(|b| b)).unwrap();
        assert!(ok && n == 0 && e.beta_s == 0.0);
    }

    #[test]
    fn out_of_reach_takes_the_widest_step() {
        // H saturates at 1 below a target of 2: not reached, at the largest β'.
        let s = TargetSearch::default();
        let (e, _, ok) =
            search(2.0, 1.0, &s, at_zero(-5.0), toy(|b| 1.0 - 1.0 / (1.0 + b))).unwrap();
        assert!(!ok);
        assert_eq!(e.beta_s, s.max_beta_standardised);
    }

    #[test]
    fn out_of_reach_takes_the_widest_solved_step() {
        // H rises with β' to 1 below a target of 2, but the solves above β' = 1 do not
        // converge: the widest converged one is taken, not the widest.
        let s = TargetSearch::default();
        let solves = |limit: f64| {
            move |b: f64| -> Result<Evaluation<()>, Error> {
                Ok(Evaluation {
                    beta_s: b,
                    entropy: 1.0 - 1.0 / (1.0 + b),
                    converged: b <= limit,
                    solution: (),
                })
            }
        };
        let (e, _, ok) = search(2.0, 1e-3, &s, at_zero(-5.0), solves(1.0)).unwrap();
        assert!(!ok && e.beta_s <= 1.0, "{}", e.beta_s);
        let widest_converged = (0..20)
            .map(|k| 1e-3 * 4f64.powi(k))
            .filter(|b| *b <= 1.0)
            .fold(0.0, f64::max);
        assert!(
            (e.beta_s / widest_converged - 1.0).abs() < 1e-12,
            "{}",
            e.beta_s
        );
        // No β' > 0 converged: β = 0's solve, which did.
        let (e, _, ok) = search(2.0, 1e-3, &s, at_zero(-5.0), solves(0.0)).unwrap();
        assert!(!ok && e.beta_s == 0.0 && e.converged);
        // Nothing converged: the widest of all, as before.
        let unsolved_reps = Evaluation {
            converged: false,
            ..at_zero(-5.0)
        };
        let (e, _, ok) = search(2.0, 1e-3, &s, unsolved_reps, solves(-1.0)).unwrap();
        assert!(!ok && !e.converged);
        assert_eq!(e.beta_s, s.max_beta_standardised);
    }

    #[test]
    fn a_jump_ends_at_the_smallest_beta_that_meets_the_target() {
        // H jumps from −6 to 0 at β' = 2; the target −3 sits in the gap.
        let s = TargetSearch::default();
        let (e, _, ok) = search(
            -3.0,
            1.0,
            &s,
            at_zero(-7.0),
            toy(|b| if b < 2.0 { -6.0 } else { 0.0 }),
        )
        .unwrap();
        assert!(ok);
        assert_eq!(e.entropy, 0.0);
        assert!(e.beta_s >= 2.0 && e.beta_s < 2.0 * 1.01);
    }

    #[test]
    fn validation_names_the_keyword() {
        assert!(resolve_target(Some(1.0), Some(&[0.1])).is_err());
        assert!(resolve_target(Some(f64::NAN), None).is_err());
        assert!(format!("{}", entropy_of_std(&[0.1, 0.0]).unwrap_err())
            .contains("target_outcome_std[1]"));
        let t = TargetSearch {
            max_beta_standardised: 1e-9,
            ..TargetSearch::default()
        };
        assert!(t.validate().is_err());
    }
}
