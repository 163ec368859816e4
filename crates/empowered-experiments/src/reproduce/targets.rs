//! The diversity-target rows of the reproductions: Empowered Skills told how spread the
//! outcomes should be (`target_outcome_std`) instead of a β, with β found in every update
//! as the multiplier of H(O) ≥ h* (`docs/diversity-target.md`). This module builds such
//! settings, their table beside the β rows, their claim (each target met within
//! [`TARGET_TOLERANCE`] nats in at least [`TARGET_TRIAL_SHARE`] of the trials) and the
//! figure of β and the entropy aimed at over the iterations.

use std::path::{Path, PathBuf};

use empowered::empowered::target::{entropy_of_std, HALF_LN_2PI_E};
use empowered::QuadratureConfig;
use empowered_plot::{learning_curves, palette, CurvePanel, CurveSeries, LearningCurves, Rgb};

use crate::config::SettingSpec;
use crate::experiment::{ExperimentResults, Stat};
use crate::reproduce::claim::Claim;
use crate::reproduce::figures::plot_error;
use crate::reproduce::table::fmt;
use crate::runner::IterationRecord;
use crate::spec::{AlgorithmSpec, EmpoweredSpec};
use crate::ExperimentError;

/// How close (nats) a trial's final outcome entropy must come to its target.
pub const TARGET_TOLERANCE: f64 = 0.5;

/// The share of trials that must end within [`TARGET_TOLERANCE`] (4 of 5).
pub const TARGET_TRIAL_SHARE: f64 = 0.8;

/// The updates at the end of a trial over which the β it needed is summarised.
pub const LAST_UPDATES: usize = 10;

/// An Empowered Skills setting with the target spread `std` (outcome units) in every
/// outcome dimension; β starts at 0, so the first search starts at one reward standard
/// deviation.
pub fn target_setting(std: f64, dim: usize, quadrature: Option<QuadratureConfig>) -> SettingSpec {
    SettingSpec::new(AlgorithmSpec::Empowered(EmpoweredSpec {
        target_outcome_std: Some(vec![std; dim]),
        quadrature,
        ..EmpoweredSpec::new(0.0)
    }))
}

/// The spread σ (outcome units, per dimension) of a `dim`-dimensional isotropic Gaussian
/// with entropy `h`: the inverse of [`entropy_of_std`].
pub fn spread_of_entropy(h: f64, dim: usize) -> f64 {
    (h / dim as f64 - HALF_LN_2PI_E).exp()
}

/// The target entropy h* of a setting (`None` without a target).
pub fn target_of(spec: &AlgorithmSpec) -> Option<f64> {
    match spec {
        AlgorithmSpec::Empowered(e) => match (&e.target_outcome_std, e.target_outcome_entropy) {
            (Some(s), _) => entropy_of_std(s).ok(),
            (None, h) => h,
        },
        AlgorithmSpec::MixtureEmpowered(e) => {
            match (&e.target_outcome_std, e.target_outcome_entropy) {
                (Some(s), _) => entropy_of_std(s).ok(),
                (None, h) => h,
            }
        }
        AlgorithmSpec::ContextualEmpowered(e) => {
            match (&e.target_outcome_std, e.target_outcome_entropy) {
                (Some(s), _) => entropy_of_std(s).ok(),
                (None, h) => h,
            }
        }
        _ => None,
    }
}

/// The β a trial needed: the median β of the last [`LAST_UPDATES`] targeted updates among `records`.
pub(crate) fn records_beta(records: &[IterationRecord]) -> f64 {
    let mut b: Vec<f64> = records
        .iter()
        .filter_map(|r| r.target.as_ref().map(|x| x.beta))
        .collect();
    let tail = b.split_off(b.len().saturating_sub(LAST_UPDATES));
    median(tail)
}

pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[(v.len() - 1) / 2]
}

/// A batch's outcome entropy in the target's measure (the robust fit over the rollouts
/// that did not fail); for logs written before that was recorded, the robust fit over all
/// of them, and before that the plain fit.
fn target_measure(r: &IterationRecord) -> f64 {
    r.outcome_entropy_succeeded
        .or(r.outcome_entropy_robust)
        .unwrap_or(r.outcome_entropy)
}

/// One target setting's numbers: per trial the final outcome entropy and the β needed,
/// and the share of all its updates that met the target.
pub(crate) struct TargetRow {
    pub(crate) index: usize,
    pub(crate) target: f64,
    pub(crate) final_h: Vec<f64>,
    pub(crate) beta: Vec<f64>,
    pub(crate) reached: f64,
}

impl TargetRow {
    /// The row of setting `index` with target `target` from its trials, each given as its
    /// records and its final outcome entropy in the claim's measure (`None`: no number).
    pub(crate) fn of<'a>(
        index: usize,
        target: f64,
        trials: impl IntoIterator<Item = (&'a [IterationRecord], Option<f64>)>,
    ) -> TargetRow {
        let (mut final_h, mut beta, mut met, mut updates) = (Vec::new(), Vec::new(), 0, 0);
        for (records, h) in trials {
            final_h.extend(h);
            beta.push(records_beta(records));
            for t in records.iter().filter_map(|r| r.target.as_ref()) {
                updates += 1;
                met += usize::from(t.reached);
            }
        }
        TargetRow {
            index,
            target,
            final_h,
            beta,
            reached: met as f64 / updates.max(1) as f64,
        }
    }

    /// The claim that the row ends within [`TARGET_TOLERANCE`] nats of its target in at
    /// least [`TARGET_TRIAL_SHARE`] of its `n` trials: `id`, the setting's `label`, what the
    /// final entropy is measured on (`on`, appended to the statement) and its `name`.
    pub(crate) fn claim(
        &self,
        id: String,
        label: &str,
        (on, name): (&str, &str),
        n: usize,
    ) -> Claim {
        let needed = (TARGET_TRIAL_SHARE * n as f64).ceil() as usize;
        let mean = Stat::of(&self.final_h).mean;
        let beta = median(self.beta.clone());
        Claim::new(
            id,
            format!(
                "{label} ends within {TARGET_TOLERANCE} nats of its target {:.2}{on} in ≥ {needed} of {n} trials",
                self.target
            ),
        )
        .ours(format!(
            "{} of {n} ({name} {mean:.2}, β {})",
            self.within(),
            sig(beta)
        ))
        .number("within", self.within() as f64)
        .number("target", self.target)
        .number("final_entropy", mean)
        .number("beta", beta)
        .holds(self.within() >= needed)
    }

    pub(crate) fn within(&self) -> usize {
        self.final_h
            .iter()
            .filter(|h| (*h - self.target).abs() <= TARGET_TOLERANCE)
            .count()
    }
}

/// The settings with a diversity target: (index, h*).
pub(crate) fn targeted(settings: &[SettingSpec]) -> impl Iterator<Item = (usize, f64)> + '_ {
    settings
        .iter()
        .enumerate()
        .filter_map(|(i, s)| target_of(&s.algorithm).map(|h| (i, h)))
}

fn rows<Tr>(results: &ExperimentResults<Tr>) -> Vec<TargetRow> {
    targeted(&results.config.settings)
        .map(|(index, target)| {
            let trials = results.trials[index]
                .iter()
                .map(|t| (t.records.as_slice(), t.records.last().map(target_measure)));
            TargetRow::of(index, target, trials)
        })
        .collect()
}

/// `x` with three significant digits (scientific outside 0.01–10⁴).
pub(crate) fn sig(x: f64) -> String {
    if !x.is_finite() {
        return "–".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let e = x.abs().log10().floor();
    if (-2.0..4.0).contains(&e) {
        format!("{x:.*}", (2.0 - e).max(0.0) as usize)
    } else {
        format!("{x:.2e}")
    }
}

/// The table of the target rows beside the β rows: the spread each achieved (the
/// isotropic spread with the final outcome entropy, in `unit` = outcome units × `scale`),
/// the β the target needed, and the reward.
pub fn target_table<Tr>(
    results: &ExperimentResults<Tr>,
    dim: usize,
    (scale, unit): (f64, &str),
) -> String {
    let rows = rows(results);
    if rows.is_empty() {
        return String::new();
    }
    let n = results.config.trials;
    let mut out = format!(
        "\n## Diversity targets beside the β rows\n\nA target setting states a spread σ* per outcome dimension (converted to h* = {dim}·ln(σ*·√(2πe)) nats) and finds β in every update as the multiplier of H(O) ≥ h* (`docs/diversity-target.md`). Outcome entropy: of the final policy's outcomes in the target's measure, the robust Gaussian fit (`empowered::metrics::robust_gaussian_fit_entropy`: points beyond the χ² 97.5 % quantile dropped) of the rollouts that did not fail (a failed rollout's outcome is a stand-in, which the algorithm's target leaves out too), and in brackets the same robust fit over all rollouts and the plain Gaussian fit of the tables above, mean ± std over trials. Achieved spread: the σ of an isotropic Gaussian with the target measure's entropy, mean over trials. β needed: per trial the median β of its last {LAST_UPDATES} updates, median and range over trials. Met: trials whose final outcome entropy in the target's measure lies within {TARGET_TOLERANCE} nats of h*. At target: the share of all updates whose reweighted batch met h* (the rest were out of reach within the KL step).\n\n| setting | h* [nats] | outcome entropy: target measure (robust fit of all; plain fit) | achieved spread [{unit}] | β needed | met | at target | average reward |\n|---|---|---|---|---|---|---|---|\n"
    );
    for (i, s) in results.config.settings.iter().enumerate() {
        let (AlgorithmSpec::Empowered(_) | AlgorithmSpec::MixtureEmpowered(_), Some(beta)) =
            (&s.algorithm, s.algorithm.beta())
        else {
            continue;
        };
        let sum = &results.summaries[i];
        let robust = Stat::of(
            &results.trials[i]
                .iter()
                .filter_map(|t| t.records.last().map(target_measure))
                .collect::<Vec<_>>(),
        );
        let all = Stat::of(
            &results.trials[i]
                .iter()
                .filter_map(|t| t.records.last())
                .map(|r| r.outcome_entropy_robust.unwrap_or(r.outcome_entropy))
                .collect::<Vec<_>>(),
        );
        let entropy = format!(
            "{} ({}; {})",
            fmt(&robust, 2),
            fmt(&all, 2),
            fmt(&sum.outcome_entropy, 2)
        );
        let spread = spread_of_entropy(robust.mean, dim) * scale;
        match rows.iter().find(|r| r.index == i) {
            None => out.push_str(&format!(
                "| {} | – | {} | {} | {} (fixed) | – | – | {} |\n",
                sum.label,
                entropy,
                sig(spread),
                beta,
                fmt(&sum.mean_reward, 2)
            )),
            Some(r) => {
                let finite: Vec<f64> = r.beta.iter().copied().filter(|b| b.is_finite()).collect();
                let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                out.push_str(&format!(
                    "| {} | {:.2} | {} | {} | {} ({}–{}) | {}/{n} | {:.0} % | {} |\n",
                    sum.label,
                    r.target,
                    entropy,
                    sig(spread),
                    sig(median(finite.clone())),
                    sig(lo),
                    sig(hi),
                    r.within(),
                    100.0 * r.reached,
                    fmt(&sum.mean_reward, 2)
                ));
            }
        }
    }
    out
}

/// Per target setting: it ends within [`TARGET_TOLERANCE`] nats of its target in at least
/// [`TARGET_TRIAL_SHARE`] of the trials.
pub fn target_claims<Tr>(results: &ExperimentResults<Tr>, prefix: &str) -> Vec<Claim> {
    let n = results.config.trials;
    rows(results)
        .iter()
        .map(|r| {
            r.claim(
                format!(
                    "{prefix}.target.{}",
                    results.config.settings[r.index].slug()
                ),
                &results.summaries[r.index].label,
                ("", "final outcome entropy"),
                n,
            )
        })
        .collect()
}

/// The figure of the target settings over the iterations: the β each update used, the
/// median over trials (symmetric log, so that β = 0, an inactive target, shows; a mean
/// would follow single trials' spikes of 10⁴–10⁵), and per setting the entropy aimed at
/// (grey) beside the batch's outcome entropy in the target's measure (the robust fit of the
/// rollouts that did not fail), mean ± std over trials. `None` without target settings.
pub fn target_figure<Tr>(
    results: &ExperimentResults<Tr>,
    title: &str,
    stem: &Path,
) -> Result<Option<PathBuf>, ExperimentError> {
    let rows = rows(results);
    if rows.is_empty() {
        return Ok(None);
    }
    let mut beta = Vec::new();
    let mut entropy = Vec::new();
    for (k, r) in rows.iter().enumerate() {
        let trials = &results.trials[r.index];
        let label = &results.summaries[r.index].label;
        let updates = trials
            .iter()
            .map(|t| t.records.iter().filter(|x| x.target.is_some()).count())
            .min()
            .unwrap_or(0);
        let col = |f: &dyn Fn(&IterationRecord) -> f64| -> (Vec<f64>, Vec<f64>) {
            (0..updates)
                .map(|i| {
                    let v: Vec<f64> = trials.iter().map(|t| f(&t.records[i])).collect();
                    let s = Stat::of(&v);
                    (s.mean, s.std)
                })
                .unzip()
        };
        let of = |g: fn(&empowered::TargetReport) -> f64| {
            move |x: &IterationRecord| x.target.as_ref().map_or(f64::NAN, g)
        };
        let colour = palette(k);
        let medians = (0..updates)
            .map(|i| {
                median(
                    trials
                        .iter()
                        .filter_map(|t| t.records[i].target.as_ref().map(|x| x.beta))
                        .collect(),
                )
            })
            .collect();
        beta.push(CurveSeries::new(label.clone(), medians).with_color(colour));
        let (m, s) = col(&target_measure);
        entropy.push(
            CurveSeries::new(format!("{label}: batch"), m)
                .with_std(s)
                .with_color(colour),
        );
        let (m, _) = col(&of(|t| t.target_entropy));
        entropy.push(CurveSeries::new(format!("{label}: h*"), m).with_color(Rgb::GREY));
    }
    // Linear below a tenth of the smallest β a target needed, logarithmic above.
    let smallest = rows
        .iter()
        .map(|r| median(r.beta.clone()))
        .filter(|b| b.is_finite() && *b > 0.0)
        .fold(f64::INFINITY, f64::min);
    let linthresh = if smallest.is_finite() {
        10f64.powf((smallest / 10.0).log10().floor())
    } else {
        1.0
    };
    let fig = LearningCurves::new(vec![
        CurvePanel::new(
            "β used by each update (median over trials)",
            "β (reward units, symmetric log)",
            beta,
        )
        .symlog(linthresh),
        CurvePanel::new(
            "Outcome entropy: batch and target h* (grey)",
            "entropy [nats]",
            entropy,
        ),
    ])
    .with_title(title);
    Ok(Some(learning_curves(&fig, stem).map_err(plot_error)?.png))
}
