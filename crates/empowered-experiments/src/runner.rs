//! The experiment runner: builds each setting's algorithm, runs trials in parallel,
//! rolls out every batch in parallel, records metrics and hands them to observers.
//!
//! Determinism: trial `t` of setting `s` uses the seed `derive_seed(seed, [s, t])`;
//! sample `i` of iteration `k` is drawn and rolled out on streams derived from that seed
//! and `(k, i)`. Results are collected in index order and reduced sequentially, so they
//! are bit-identical for any number of threads.

use std::collections::BTreeMap;
use std::time::Instant;

use empowered::metrics::{gaussian_fit_entropy, knn_entropy, robust_gaussian_fit_entropy};
use empowered::rng::{derive_seed, domain};
use empowered::{Batch, BoxRegion, Gaussian, SearchAlgorithm, SolverStatus};
use empowered_tasks::Task;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{ExperimentConfig, SettingSpec};
use crate::spec::{Algorithm, Start};
use crate::ExperimentError;

/// Metrics of one iteration: the batch drawn from the current policy and the update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// Iteration index; the record with `iteration == iterations` evaluates the final
    /// policy and has no update.
    pub iteration: usize,
    /// Entropy ½·ln det(2πe·Σ) of the policy that drew the batch (for a contextual
    /// policy: of its conditional, the same for every context).
    #[serde(with = "crate::nan_as_null")]
    pub policy_entropy: f64,
    /// Entropy of a Gaussian fitted to the batch's outcomes.
    #[serde(with = "crate::nan_as_null")]
    pub outcome_entropy: f64,
    /// Kozachenko–Leonenko (k = 3) entropy estimate of the batch's outcomes.
    #[serde(with = "crate::nan_as_null")]
    pub outcome_entropy_knn: f64,
    /// Entropy of the Gaussian fitted robustly to the batch's outcomes
    /// (`empowered::metrics::robust_gaussian_fit_entropy`, uniform weights): the measure
    /// of a diversity target. `None` in logs written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outcome_entropy_robust: Option<f64>,
    /// The same robust fit over the rollouts that did not fail (the others' outcomes are
    /// stand-ins): the measure of a diversity target since 2026-12-22, as the algorithm's
    /// target leaves failed rollouts out ([`empowered::Batch::failed`]). `f64::MIN` when
    /// fewer than two rollouts succeeded (no spread of outcomes that happened); `None` in
    /// logs written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outcome_entropy_succeeded: Option<f64>,
    /// Mean reward of the batch.
    #[serde(with = "crate::nan_as_null")]
    pub mean_reward: f64,
    /// Best reward of the batch.
    #[serde(with = "crate::nan_as_null")]
    pub max_reward: f64,
    /// Achieved KL of the update (see `UpdateReport::kl`).
    pub kl: Option<f64>,
    /// η of the update, in reward units.
    pub eta: Option<f64>,
    /// Feature-matching residual of the update.
    pub feature_residual: Option<f64>,
    /// How the update's dual solve ended (`None` for the final evaluation).
    pub solver_status: Option<SolverStatus>,
    /// Solver iterations of the update.
    #[serde(default)]
    pub solver_iterations: usize,
    /// Outcomes clamped into the region by the update.
    pub clamped_outcomes: usize,
    /// Whether the covariance floor acted in the update's fit.
    #[serde(default)]
    pub covariance_floor_applied: bool,
    /// How many eigen-directions of the fit the floor raised to κ·Σ₀.
    #[serde(default)]
    pub covariance_floor_directions: usize,
    /// Whether the dual was solved again on a grid refined around the outcomes.
    #[serde(default)]
    pub quadrature_refined: bool,
    /// Failed rollouts of the batch, by reason.
    pub failures: BTreeMap<String, usize>,
    /// Effective sample size of the update's weights (contextual updates only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub effective_sample_size: Option<f64>,
    /// KL(new ‖ old) of the fitted policy, E_c KL for a contextual policy (contextual
    /// updates only; the bound ε is on the weights).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_kl: Option<f64>,
    /// What the diversity target did: the β the update used and the entropy it aimed at
    /// (settings with `target_outcome_entropy` or `target_outcome_std` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<empowered::TargetReport>,
}

/// The robust fit's entropy of a batch with uniform weights (`None` for fewer than two
/// outcomes, where no fit exists).
fn robust_entropy(outcomes: &[Vec<f64>]) -> Option<f64> {
    (outcomes.len() >= 2).then(|| {
        let w = vec![1.0 / outcomes.len() as f64; outcomes.len()];
        robust_gaussian_fit_entropy(outcomes, &w)
    })
}

/// The robust fit's entropy of the outcomes of the rollouts that did not fail
/// (`failed[i]`), `f64::MIN` for fewer than two of them; `None` without outcomes.
fn succeeded_entropy(outcomes: &[Vec<f64>], failed: &[bool]) -> Option<f64> {
    if outcomes.len() < 2 {
        return None;
    }
    let kept: Vec<Vec<f64>> = outcomes
        .iter()
        .zip(failed.iter().chain(std::iter::repeat(&false)))
        .filter(|(_, &f)| !f)
        .map(|(o, _)| o.clone())
        .collect();
    Some(robust_entropy(&kept).unwrap_or(f64::MIN))
}

impl IterationRecord {
    /// A record of a batch's metrics, before its update; `failed` flags the rollouts that
    /// failed (empty: none), `failures` counts them by reason.
    pub fn of_batch(
        iteration: usize,
        policy_entropy: f64,
        rewards: &[f64],
        outcomes: &[Vec<f64>],
        failed: &[bool],
        failures: BTreeMap<String, usize>,
    ) -> IterationRecord {
        let n = rewards.len() as f64;
        IterationRecord {
            iteration,
            policy_entropy,
            outcome_entropy: gaussian_fit_entropy(outcomes),
            outcome_entropy_knn: knn_entropy(outcomes, 3),
            outcome_entropy_robust: robust_entropy(outcomes),
            outcome_entropy_succeeded: succeeded_entropy(outcomes, failed),
            mean_reward: rewards.iter().sum::<f64>() / n,
            max_reward: rewards.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            kl: None,
            eta: None,
            feature_residual: None,
            solver_status: None,
            solver_iterations: 0,
            clamped_outcomes: 0,
            covariance_floor_applied: false,
            covariance_floor_directions: 0,
            quadrature_refined: false,
            failures,
            effective_sample_size: None,
            policy_kl: None,
            target: None,
        }
    }

    /// Takes the update's report into the record.
    pub fn with_update(mut self, report: &empowered::UpdateReport) -> IterationRecord {
        self.kl = Some(report.kl);
        self.eta = report.eta;
        self.feature_residual = report.feature_residual;
        self.solver_status = Some(report.solver_status);
        self.clamped_outcomes = report.clamped_outcomes;
        self.solver_iterations = report.solver_iterations;
        self.covariance_floor_applied = report.covariance_floor_applied;
        self.covariance_floor_directions = report.covariance_floor_directions;
        self.quadrature_refined = report.quadrature_refined;
        self.target = report.target.clone();
        self
    }
}

/// One rollout of the final policy, with its trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FinalSample<Tr> {
    /// Parameters.
    pub theta: Vec<f64>,
    /// Reward.
    pub reward: f64,
    /// Outcome.
    pub outcome: Vec<f64>,
    /// Failure reason, if any.
    pub failure: Option<String>,
    /// The task's trace.
    pub trace: Tr,
}

/// Everything one trial produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialResult<Tr> {
    /// Setting label.
    pub setting: String,
    /// Trial index.
    pub trial: usize,
    /// The trial's seed.
    pub seed: u64,
    /// One record per iteration, plus the final evaluation.
    pub records: Vec<IterationRecord>,
    /// The final search distribution.
    pub final_distribution: Gaussian,
    /// Samples of the final policy with traces.
    pub final_samples: Vec<FinalSample<Tr>>,
    /// Wall time of the trial.
    pub seconds: f64,
}

/// Receives progress from the runner (progress bars, logs, checkpoints).
pub trait Observer: Sync {
    /// Called after every iteration of every trial.
    fn on_iteration(&self, _setting: &str, _trial: usize, _record: &IterationRecord) {}
    /// Called when a trial is finished (its result is already stored).
    fn on_trial(&self, _result_setting: &str, _trial: usize) {}
}

/// An observer that does nothing.
pub struct Silent;
impl Observer for Silent {}

/// Builds the algorithm of a setting for a task.
pub fn build_algorithm<T: Task>(
    setting: &SettingSpec,
    experiment: &ExperimentConfig,
    task: &T,
    seed: u64,
) -> Result<Box<dyn SearchAlgorithm>, ExperimentError> {
    let region = task.outcome_region();
    let start = Start::Episodic {
        mean: task.initial_mean(),
        std: task.initial_std(),
        region: BoxRegion::new(region.lower, region.upper)?,
    };
    match setting
        .algorithm
        .build(&experiment.defaults(), seed, start)?
    {
        Algorithm::Episodic(a) => Ok(a),
        Algorithm::Contextual(_) => Err(ExperimentError::Config(format!(
            "{}: a contextual algorithm on a plain task",
            setting.label()
        ))),
        Algorithm::Mixture(_) => Err(ExperimentError::Config(format!(
            "{}: mixture Empowered Skills runs in `empowered reproduce mixture` (its search \
             distribution is not one Gaussian)",
            setting.label()
        ))),
    }
}

/// Rewards, outcomes, which rollouts failed, and the failures' counts of a batch.
pub(crate) struct Evaluated {
    pub(crate) rewards: Vec<f64>,
    pub(crate) outcomes: Vec<Vec<f64>>,
    pub(crate) failed: Vec<bool>,
    pub(crate) failures: BTreeMap<String, usize>,
}

/// Rollouts of a batch, sample i on the stream `(seed, ROLLOUT, iteration, i)`.
pub(crate) fn evaluate<T: Task>(
    task: &T,
    thetas: &[Vec<f64>],
    seed: u64,
    iteration: usize,
) -> Result<Evaluated, ExperimentError> {
    let rollouts: Vec<_> = thetas
        .par_iter()
        .enumerate()
        .map(|(i, t)| {
            task.rollout(
                t,
                derive_seed(seed, &[domain::ROLLOUT, iteration as u64, i as u64]),
            )
        })
        .collect();
    let mut ev = Evaluated {
        rewards: Vec::with_capacity(thetas.len()),
        outcomes: Vec::with_capacity(thetas.len()),
        failed: Vec::with_capacity(thetas.len()),
        failures: BTreeMap::new(),
    };
    for r in rollouts {
        let r = r?;
        ev.failed.push(r.failure.is_some());
        if let Some(f) = r.failure {
            *ev.failures.entry(f).or_insert(0) += 1;
        }
        ev.rewards.push(r.reward);
        ev.outcomes.push(r.outcome);
    }
    Ok(ev)
}

fn batch_metrics(policy: &Gaussian, ev: &Evaluated, iteration: usize) -> IterationRecord {
    IterationRecord::of_batch(
        iteration,
        policy.entropy(),
        &ev.rewards,
        &ev.outcomes,
        &ev.failed,
        ev.failures.clone(),
    )
}

/// Runs one trial of one setting.
pub fn run_trial<T: Task>(
    task: &T,
    experiment: &ExperimentConfig,
    setting_index: usize,
    trial: usize,
    observer: &dyn Observer,
) -> Result<TrialResult<T::Trace>, ExperimentError> {
    let start = Instant::now();
    let setting = &experiment.settings[setting_index];
    let label = setting.label();
    let seed = derive_seed(experiment.seed, &[setting_index as u64, trial as u64]);
    let mut alg = build_algorithm(setting, experiment, task, seed)?;
    let mut records = Vec::with_capacity(experiment.iterations + 1);
    for it in 0..experiment.iterations {
        let thetas = alg.ask();
        let ev = evaluate(task, &thetas, seed, it)?;
        let rec = batch_metrics(alg.distribution(), &ev, it);
        let report = alg
            .tell(
                &Batch::with_outcomes(&thetas, &ev.rewards, &ev.outcomes).with_failures(&ev.failed),
            )
            .map_err(|e| ExperimentError::Update {
                setting: label.clone(),
                trial,
                iteration: it,
                cause: e,
            })?;
        let rec = rec.with_update(&report);
        observer.on_iteration(&label, trial, &rec);
        records.push(rec);
    }
    // The final policy: a fresh batch with traces, from its own streams.
    let final_dist = alg.distribution().clone();
    let final_seed = derive_seed(seed, &[u64::MAX]);
    let n_final = experiment.final_samples.max(2);
    let thetas =
        empowered::sample_population(&final_dist, n_final, final_seed, experiment.iterations);
    let traced: Vec<_> = thetas
        .par_iter()
        .enumerate()
        .map(|(i, t)| {
            task.rollout_with_trace(t, derive_seed(final_seed, &[domain::ROLLOUT, i as u64]))
                .map(|(r, tr)| (t.clone(), r, tr))
        })
        .collect();
    let mut final_samples = Vec::with_capacity(n_final);
    let mut ev = Evaluated {
        rewards: Vec::new(),
        outcomes: Vec::new(),
        failed: Vec::new(),
        failures: BTreeMap::new(),
    };
    for x in traced {
        let (theta, r, trace) = x?;
        ev.failed.push(r.failure.is_some());
        if let Some(f) = &r.failure {
            *ev.failures.entry(f.clone()).or_insert(0) += 1;
        }
        ev.rewards.push(r.reward);
        ev.outcomes.push(r.outcome.clone());
        final_samples.push(FinalSample {
            theta,
            reward: r.reward,
            outcome: r.outcome,
            failure: r.failure,
            trace,
        });
    }
    let rec = batch_metrics(&final_dist, &ev, experiment.iterations);
    observer.on_iteration(&label, trial, &rec);
    records.push(rec);
    Ok(TrialResult {
        setting: label,
        trial,
        seed,
        records,
        final_distribution: final_dist,
        final_samples,
        seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_measure_leaves_failed_rollouts_out() {
        // 40 outcomes on a 1 cm lattice and 10 stand-ins on the region's edge.
        let mut outcomes: Vec<Vec<f64>> = (0..40)
            .map(|i| vec![0.01 * (i % 8) as f64, 0.01 * (i / 8) as f64])
            .collect();
        outcomes.extend((0..10).map(|i| vec![0.1 * i as f64, -1.0]));
        let failed: Vec<bool> = (0..50).map(|i| i >= 40).collect();
        let rewards = vec![0.0; 50];
        let rec = IterationRecord::of_batch(0, 0.0, &rewards, &outcomes, &failed, BTreeMap::new());
        let landed = robust_entropy(&outcomes[..40]).unwrap();
        assert_eq!(rec.outcome_entropy_succeeded, Some(landed));
        assert!(rec.outcome_entropy_robust.unwrap() > landed + 1.0);
        // No flags: the same as the robust fit of all.
        let rec = IterationRecord::of_batch(0, 0.0, &rewards, &outcomes, &[], BTreeMap::new());
        assert_eq!(rec.outcome_entropy_succeeded, rec.outcome_entropy_robust);
        // One success: no spread, and a number that survives JSON.
        let one: Vec<bool> = (0..50).map(|i| i != 3).collect();
        let rec = IterationRecord::of_batch(0, 0.0, &rewards, &outcomes, &one, BTreeMap::new());
        assert_eq!(rec.outcome_entropy_succeeded, Some(f64::MIN));
        let back: IterationRecord =
            serde_json::from_str(&serde_json::to_string(&rec).unwrap()).unwrap();
        assert_eq!(back.outcome_entropy_succeeded, Some(f64::MIN));
    }
}
