//! The diversity-target rows of the contextual reproduction: contextual Empowered Skills
//! told a spread per outcome dimension within a context (`target_outcome_std`), with β
//! found in every update as the multiplier of E_c\[H(O | c)\] ≥ h*
//! (`docs/diversity-target.md`, §6). The rows roll each training context out
//! [`ROLLOUTS_PER_CONTEXT`] times, so that the update measures its target within the
//! repeated contexts (with one rollout per context, around a mean linear in c, the bend of
//! the outcome mean read as spread and the rows ended 3–5 nats narrower than asked); the
//! claim is checked on the held-out evaluation instead, the final policy's per-context
//! outcome entropy (a Gaussian fitted to each test context's successful rollouts, averaged
//! over the contexts), which is E_c\[H(O | c)\] itself.

use std::path::{Path, PathBuf};

use empowered_plot::{learning_curves, palette, CurvePanel, CurveSeries, LearningCurves, Rgb};

use crate::config::SettingSpec;
use crate::contextual_runner::ContextualResults;
use crate::experiment::Stat;
use crate::reproduce::claim::Claim;
use crate::reproduce::figures::plot_error;
use crate::reproduce::targets::{
    median, sig, spread_of_entropy, targeted, TargetRow, LAST_UPDATES, TARGET_TOLERANCE,
};
use crate::spec::{AlgorithmSpec, ContextualEmpoweredSpec};
use crate::ExperimentError;
use empowered::contextual::target::per_context_entropy_gap;

/// The per-context spread of contextual reaching's target row (m, per coordinate of the
/// middle joint): the larger of the plain reproduction's two, which the Quality-Diversity
/// comparison uses too. Fixed before any contextual targeted run by the rule of
/// `docs/diversity-target.md` §7 (strictly between cREPS's per-context spread, 1.5 mm, and
/// the largest the box allows).
pub const REACHING_TARGET_STD: f64 = 0.05;

/// The per-context spread of contextual table tennis's target row (m, per coordinate of the
/// landing point): the middle of the plain reproduction's 3 / 6 / 10 cm, by the same rule
/// (cREPS's per-context spread 0.7 cm).
pub const TABLE_TENNIS_TARGET_STD: f64 = 0.06;

/// Training rollouts per context of the target rows: 10 distinct contexts of 5 rollouts
/// each in a batch of 50, so that the target is measured within the contexts (exact
/// whatever the outcome mean does) with n_eff − 10 ≈ 15 residual degrees of freedom at
/// the batches' effective sample size of 23–28; 25 pairs would leave about none. Fixed
/// by that rule before the run, after the one-rollout measure had failed.
pub const ROLLOUTS_PER_CONTEXT: usize = 5;

/// A contextual Empowered Skills setting with the target spread `std` in each of `dim`
/// outcome dimensions; β starts at 0, so the first search starts at one reward standard
/// deviation.
pub fn target_setting(std: f64, dim: usize) -> SettingSpec {
    SettingSpec::new(AlgorithmSpec::ContextualEmpowered(
        ContextualEmpoweredSpec {
            epsilon: None,
            beta: 0.0,
            target_outcome_entropy: None,
            target_outcome_std: Some(vec![std; dim]),
            quadrature: None,
            nu_bound: None,
            features: None,
            rollouts_per_context: Some(ROLLOUTS_PER_CONTEXT),
        },
    ))
}

fn rows(r: &ContextualResults) -> Vec<TargetRow> {
    targeted(&r.config.settings)
        .map(|(index, target)| {
            let trials = r.trials[index]
                .iter()
                .map(|t| (t.records.as_slice(), Some(t.evaluation.outcome_entropy)));
            TargetRow::of(index, target, trials)
        })
        .collect()
}

/// Per target setting: its final per-context outcome entropy ends within
/// [`TARGET_TOLERANCE`] nats of the target in at least
/// [`TARGET_TRIAL_SHARE`](crate::reproduce::targets::TARGET_TRIAL_SHARE) of the trials.
pub fn claims(r: &ContextualResults) -> Vec<Claim> {
    rows(r)
        .iter()
        .map(|row| {
            row.claim(
                format!(
                    "contextual.{}.target.{}",
                    r.config.task.name,
                    r.config.settings[row.index].slug()
                ),
                &format!("{}: {}", r.task, r.summaries[row.index].label),
                (
                    " (per-context outcome entropy, held-out contexts)",
                    "final per-context outcome entropy",
                ),
                r.config.trials,
            )
        })
        .collect()
}

/// The task's target rows as a markdown table (empty without target settings): the
/// per-context spread each achieved (in `unit` = outcome units × `scale`), the β it needed,
/// and the reward.
pub fn table(r: &ContextualResults, dim: usize, (scale, unit): (f64, &str)) -> String {
    let rows = rows(r);
    if rows.is_empty() {
        return String::new();
    }
    let n = r.config.trials;
    let mut s = format!(
        "Diversity target: a spread σ* per outcome dimension within a context (h* = {dim}·ln(σ*·√(2πe)) nats), β found in every update as the multiplier of E_c[H(O | c)] ≥ h* on the training batch (`docs/diversity-target.md` §6). Per-context outcome entropy: of the final policy on the held-out contexts, mean ± std over trials; achieved spread: the σ of an isotropic Gaussian with that entropy; β needed: per trial the median β of its last {LAST_UPDATES} updates, median and range over trials; met: trials within {TARGET_TOLERANCE} nats of h*; at target: the share of all updates whose reweighted batch met h*; per-context gap: what the measure subtracted from the pooled within-context entropy (§6), mean ± std over the updates that measured one, and their share.\n\n| setting | h* [nats] | per-context outcome entropy | achieved spread [{unit}] | β needed | met | at target | per-context gap [nats] | mean reward |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    for row in &rows {
        let h = Stat::of(&row.final_h);
        let finite: Vec<f64> = row.beta.iter().copied().filter(|b| b.is_finite()).collect();
        let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let sum = &r.summaries[row.index];
        let reports: Vec<&empowered::TargetReport> = r.trials[row.index]
            .iter()
            .flat_map(|t| t.records.iter().filter_map(|x| x.target.as_ref()))
            .collect();
        let gaps: Vec<f64> = reports.iter().filter_map(|t| t.per_context_gap).collect();
        let gap = if gaps.is_empty() {
            "none measured".to_string()
        } else {
            let g = Stat::of(&gaps);
            format!(
                "{:.2} ± {:.2} ({:.0} %)",
                g.mean,
                g.std,
                100.0 * gaps.len() as f64 / reports.len() as f64
            )
        };
        s += &format!(
            "| {} | {:.2} | {:.2} ± {:.2} | {} | {} ({}–{}) | {}/{n} | {:.0} % | {gap} | {} ± {} |\n",
            sum.label,
            row.target,
            h.mean,
            h.std,
            sig(spread_of_entropy(h.mean, dim) * scale),
            sig(median(finite.clone())),
            sig(lo),
            sig(hi),
            row.within(),
            100.0 * row.reached,
            sig(sum.mean_reward.mean),
            sig(sum.mean_reward.std),
        );
    }
    s + "\n"
}

/// Where a target row's final per-context entropy parts from its target, per trial and
/// measured apart (empty without target settings). The update holds, on its reweighted
/// batch, h_reached = h_pooled,batch − g_batch; the claim reads the fitted policy on the
/// held-out contexts, h_final = h_pooled,held-out − g_held-out. So
/// h_final − h_reached = (h_pooled,held-out − h_pooled,batch) − (g_held-out − g_batch): the
/// widening the policy fit adds to the batch's pooled within-context spread, less the
/// error of the batch's gap. Batch figures are the means over the last [`LAST_UPDATES`]
/// updates (an update that measured no gap subtracted 0); g_held-out is [`per_context_entropy_gap`] on the final evaluation's successful
/// rollouts (20 per context, not floored), h_pooled,held-out = h_final + g_held-out.
pub fn overshoot_table(r: &ContextualResults) -> String {
    let rows = rows(r);
    if rows.is_empty() {
        return String::new();
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let mut s = format!(
        "Where the final entropy parts from the reached one, per trial: the last {LAST_UPDATES} updates' reached entropy and gap (means), the final policy's held-out per-context entropy and gap; fit widening = (held-out pooled) − (batch pooled) with pooled = entropy + gap; gap error = held-out gap − batch gap; final − reached = fit widening − gap error.\n\n| setting | trial | reached | batch gap | final | held-out gap | fit widening | gap error | final − reached |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    for row in &rows {
        let label = &r.summaries[row.index].label;
        for t in &r.trials[row.index] {
            let tail: Vec<&empowered::TargetReport> =
                t.records.iter().filter_map(|x| x.target.as_ref()).collect();
            let tail = &tail[tail.len().saturating_sub(LAST_UPDATES)..];
            // An update that could not measure its target read the floor, not a spread.
            let measured: Vec<f64> = tail
                .iter()
                .filter(|x| x.measured)
                .map(|x| x.achieved_entropy)
                .collect();
            let reached = if measured.is_empty() {
                f64::NAN
            } else {
                mean(&measured)
            };
            // An update that measured no gap subtracted none: it enters the mean as 0.
            let gaps: Vec<f64> = tail.iter().filter_map(|x| x.per_context_gap).collect();
            let batch_gap = mean(
                &tail
                    .iter()
                    .map(|x| x.per_context_gap.unwrap_or(0.0))
                    .collect::<Vec<_>>(),
            );
            let (outcomes, contexts): (Vec<Vec<f64>>, Vec<Vec<f64>>) = t
                .evaluation
                .outcomes
                .iter()
                .enumerate()
                .flat_map(|(j, o)| o.iter().map(move |x| (x.clone(), vec![j as f64])))
                .unzip();
            let final_h = t.evaluation.outcome_entropy;
            let cell = |v: f64| {
                if v.is_finite() {
                    format!("{v:.2}")
                } else {
                    "—".to_string()
                }
            };
            let held = per_context_entropy_gap(&outcomes, &contexts, &[]);
            let (held_gap, widening, error) = match held {
                Some(g) if final_h.is_finite() => {
                    (g, (final_h + g) - (reached + batch_gap), g - batch_gap)
                }
                _ => (f64::NAN, f64::NAN, f64::NAN),
            };
            s += &format!(
                "| {label} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                t.trial,
                cell(reached),
                if gaps.is_empty() {
                    "—".to_string()
                } else {
                    cell(batch_gap)
                },
                cell(final_h),
                cell(held_gap),
                cell(widening),
                cell(error),
                cell(final_h - reached),
            );
        }
    }
    s + "\n"
}

/// β and the entropy the update reached on its reweighted training batch (the target's
/// own measure, median over the trials that measured it) beside h* (grey), per target
/// setting of both tasks.
/// `None` without target settings.
pub fn figure(
    results: &[ContextualResults],
    stem: &Path,
) -> Result<Option<PathBuf>, ExperimentError> {
    let mut beta = Vec::new();
    let mut entropy = Vec::new();
    for r in results {
        for row in rows(r) {
            let trials = &r.trials[row.index];
            let label = format!("{}: {}", r.task, r.summaries[row.index].label);
            let updates = trials
                .iter()
                .map(|t| t.records.iter().filter(|x| x.target.is_some()).count())
                .min()
                .unwrap_or(0);
            let at = |i: usize, f: fn(&empowered::TargetReport) -> f64| -> Vec<f64> {
                trials
                    .iter()
                    .filter_map(|t| t.records[i].target.as_ref().map(f))
                    .collect()
            };
            let colour = palette(entropy.len() / 2);
            let medians = (0..updates).map(|i| median(at(i, |t| t.beta))).collect();
            beta.push(CurveSeries::new(label.clone(), medians).with_color(colour));
            // The median over trials: one trial whose batch collapsed (nearly every ball
            // missed, −40 to −250 nats) set the scale of a mean and hid the rest at h*.
            // Unmeasured updates read the floor (−690 nats in 2-D) and are left out.
            let m: Vec<f64> = (0..updates)
                .map(|i| {
                    let measured: Vec<f64> = trials
                        .iter()
                        .filter_map(|t| t.records[i].target.as_ref())
                        .filter(|t| t.measured)
                        .map(|t| t.achieved_entropy)
                        .collect();
                    median(measured)
                })
                .collect();
            entropy.push(CurveSeries::new(format!("{label}: reached"), m).with_color(colour));
            let h = vec![row.target; updates];
            entropy.push(CurveSeries::new(format!("{label}: h*"), h).with_color(Rgb::GREY));
        }
    }
    if beta.is_empty() {
        return Ok(None);
    }
    let fig = LearningCurves::new(vec![
        CurvePanel::new(
            "β used by each update (median over trials)",
            "β (reward units, symmetric log)",
            beta,
        )
        .symlog(1e-3),
        CurvePanel::new(
            "E_c[H(O | c)] of the reweighted batch (median over trials), and h* (grey)",
            "entropy [nats]",
            entropy,
        ),
    ])
    .with_title(
        "Contextual diversity targets: β and the per-context outcome entropy over the iterations",
    );
    Ok(Some(learning_curves(&fig, stem).map_err(plot_error)?.png))
}
