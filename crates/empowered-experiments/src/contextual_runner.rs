//! Running a contextual experiment (`docs/contextual.md`): the same driver, store,
//! `--resume` and progress as a plain experiment ([`crate::experiment`]), with a
//! contextual trial: every iteration draws the batch's contexts, asks one θ per context
//! and tells the batch; after training the policy is evaluated on held-out contexts.
//!
//! **Streams.** Training contexts of iteration t of trial k come from
//! `(seed, TRAIN_CONTEXTS, k, t, i)` (with `rollouts_per_context` = m, context i of
//! samples / m, each rolled out m times), the task's own noise of their rollouts from
//! `(seed, TRAIN_ROLLOUTS, k, t, i)`, the algorithm's sampling from
//! `(seed, ALGORITHM, k)`: trial k of every setting sees the same contexts. The
//! [`TEST_CONTEXTS`] held-out contexts come from `(seed, TEST_CONTEXTS, j)`, their
//! [`SAMPLES_PER_TEST_CONTEXT`] θ from `(seed, EVALUATION, k, j, s)` and the rollouts'
//! noise from `(seed, EVALUATION_ROLLOUTS, k, j, s)`. Results do not depend on threads.

use std::collections::BTreeMap;
use std::path::Path;

use empowered::contextual::{ContextualBatch, LinearGaussianPolicy};
use empowered::metrics::gaussian_fit_entropy;
use empowered::rng::{derive_seed, stream};
use empowered::{BoxRegion, Gaussian, SolverStatus};
use empowered_tasks::contextual::{ContextRegion, ContextualTask};
use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::config::ExperimentConfig;
use crate::experiment::{drive, RunOptions};
use crate::runner::{IterationRecord, Observer};
use crate::spec::{Algorithm, AlgorithmSpec, Start};
use crate::store::StoredTrial;
use crate::ExperimentError;

/// Stream tags of the contextual experiment (apart from the algorithms' own).
pub mod tags {
    /// Training contexts.
    pub const TRAIN_CONTEXTS: u64 = 101;
    /// Held-out test contexts.
    pub const TEST_CONTEXTS: u64 = 102;
    /// θ samples of the evaluation.
    pub const EVALUATION: u64 = 103;
    /// The algorithms' sampling seeds.
    pub const ALGORITHM: u64 = 104;
    /// The task's own noise (the ball gun's scatter) in training rollouts.
    pub const TRAIN_ROLLOUTS: u64 = 105;
    /// The task's own noise in the evaluation's rollouts.
    pub const EVALUATION_ROLLOUTS: u64 = 106;
}

/// Held-out test contexts per task.
pub const TEST_CONTEXTS: usize = 10;
/// θ samples per test context.
pub const SAMPLES_PER_TEST_CONTEXT: usize = 20;
/// A test context enters the outcome entropy with at least this many successful rollouts.
pub const MIN_SUCCESSES: usize = 5;

/// A policy's performance on the held-out contexts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Mean reward over the test contexts and their samples.
    #[serde(with = "crate::nan_as_null")]
    pub mean_reward: f64,
    /// Mean over test contexts of the per-context outcome entropy (the entropy of a
    /// Gaussian fitted to the context's successful rollouts' outcomes), over the contexts
    /// with at least [`MIN_SUCCESSES`] of them.
    #[serde(with = "crate::nan_as_null")]
    pub outcome_entropy: f64,
    /// RMS distance of the test contexts' mean outcomes from their grand mean.
    #[serde(with = "crate::nan_as_null")]
    pub between_context_spread: f64,
    /// RMS distance of the successful outcomes from their test context's mean.
    #[serde(with = "crate::nan_as_null")]
    pub within_context_spread: f64,
    /// Test contexts the entropy averages over.
    pub entropy_contexts: usize,
    /// Share of test rollouts without failure.
    pub returned: f64,
    /// The policy's entropy.
    #[serde(with = "crate::nan_as_null")]
    pub policy_entropy: f64,
    /// The successful rollouts' outcomes per test context, for the figures (a failed
    /// rollout's outcome is a stand-in, such as a missed ball clamped onto the region).
    pub outcomes: Vec<Vec<Vec<f64>>>,
}

/// One finished contextual trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContextualTrial {
    /// Setting label.
    pub setting: String,
    /// Trial index.
    pub trial: usize,
    /// The algorithm's sampling seed.
    pub seed: u64,
    /// One record per update (the batch's training metrics and the update's report).
    pub records: Vec<IterationRecord>,
    /// The final policy on the held-out contexts.
    pub evaluation: Evaluation,
    /// Wall time of the trial.
    pub seconds: f64,
}

impl StoredTrial for ContextualTrial {
    fn trial(&self) -> usize {
        self.trial
    }
    fn records(&self) -> &[IterationRecord] {
        &self.records
    }
}

/// Mean, sample standard deviation and standard error over trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
    /// Standard error std/√n.
    pub se: f64,
}

impl Summary {
    /// Over the finite values of `xs`.
    pub fn of(xs: &[f64]) -> Summary {
        let v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
        let n = v.len() as f64;
        if v.is_empty() {
            return Summary {
                mean: f64::NAN,
                std: f64::NAN,
                se: f64::NAN,
            };
        }
        let mean = v.iter().sum::<f64>() / n;
        let std = if v.len() > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        Summary {
            mean,
            std,
            se: std / n.sqrt(),
        }
    }
}

/// Per setting: the held-out statistics over trials and the updates' diagnostics.
#[derive(Debug, Clone, Serialize)]
pub struct ContextualSummary {
    /// Label.
    pub label: String,
    /// β of contextual Empowered Skills, `None` for contextual REPS.
    pub beta: Option<f64>,
    /// Mean reward on the test rollouts.
    pub mean_reward: Summary,
    /// Per-context outcome entropy.
    pub outcome_entropy: Summary,
    /// RMS distance between the test contexts' mean outcomes (see [`Evaluation`]).
    pub between_context_spread: Summary,
    /// RMS distance of outcomes from their context's mean.
    pub within_context_spread: Summary,
    /// Share returned.
    pub returned: Summary,
    /// Policy entropy.
    pub policy_entropy: Summary,
    /// Test contexts the entropy averages over, mean over trials.
    pub entropy_contexts: f64,
    /// Share of contextual REPS's reward improvement over the initial policy, on the
    /// means over trials (1 for REPS; NaN without a REPS setting).
    pub kept_improvement: f64,
    /// Largest KL of any update over all trials (must be ≤ ε).
    pub max_kl: f64,
    /// Share of all updates in which the covariance floor acted.
    pub floor_share: f64,
    /// Mean number of eigen-directions the floor raised per update.
    pub floor_directions: f64,
    /// How the dual solves ended, over all trials' updates.
    pub statuses: BTreeMap<SolverStatus, usize>,
    /// Mean effective sample size of the weights over all updates.
    pub mean_ess: f64,
    /// Largest E_c KL(new ‖ old) of a fitted policy over all trials.
    pub max_policy_kl: f64,
}

impl ContextualSummary {
    /// The share of updates whose dual converged; NaN without updates.
    pub fn converged_fraction(&self) -> f64 {
        crate::experiment::converged_fraction(&self.statuses)
    }
}

/// A contextual experiment's results.
#[derive(Debug, Clone, Serialize)]
pub struct ContextualResults {
    /// The configuration.
    #[serde(skip)]
    pub config: ExperimentConfig,
    /// The task's name.
    pub task: String,
    /// The held-out test contexts.
    pub test_contexts: Vec<Vec<f64>>,
    /// The initial policy on the held-out contexts (the same in every trial).
    pub initial: Evaluation,
    /// One summary per setting.
    pub summaries: Vec<ContextualSummary>,
    /// `trials[s][t]`.
    #[serde(skip)]
    pub trials: Vec<Vec<ContextualTrial>>,
    /// Trials loaded from an earlier run.
    pub resumed: usize,
    /// Wall time of this run (the resumed trials' time not included).
    pub seconds: f64,
}

/// The training contexts of one iteration: `samples / per_context` contexts drawn by
/// [`draw_contexts`], each repeated `per_context` times in place (with 1, the drawn
/// contexts themselves).
pub fn training_contexts(
    region: &ContextRegion,
    (samples, per_context): (usize, usize),
    seed: u64,
    path: &[u64],
) -> Vec<Vec<f64>> {
    let per_context = per_context.max(1);
    draw_contexts(region, samples / per_context, seed, path)
        .into_iter()
        .flat_map(|c| std::iter::repeat_n(c, per_context))
        .collect()
}

/// Draws `n` contexts uniformly from the box, context i from `(seed, path…, i)`.
pub fn draw_contexts(region: &ContextRegion, n: usize, seed: u64, path: &[u64]) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| {
            let mut full = path.to_vec();
            full.push(i as u64);
            let mut rng = stream(seed, &full);
            let u: Vec<f64> = (0..region.lower.len()).map(|_| rng.random()).collect();
            region.at(&u)
        })
        .collect()
}

/// The task's initial policy: θ ~ N(initial mean, diag(initial std²)) in every context.
pub fn initial_policy<T: ContextualTask>(
    task: &T,
) -> Result<LinearGaussianPolicy, ExperimentError> {
    let var: Vec<f64> = task.initial_std().iter().map(|s| s * s).collect();
    let g = Gaussian::diagonal(task.initial_mean(), var)?;
    Ok(LinearGaussianPolicy::constant(
        g,
        task.context_region().lower.len(),
    )?)
}

/// Evaluates `policy` on the held-out `contexts` with trial `trial`'s streams.
pub fn evaluate<T: ContextualTask>(
    task: &T,
    policy: &LinearGaussianPolicy,
    contexts: &[Vec<f64>],
    seed: u64,
    trial: usize,
) -> Result<Evaluation, ExperimentError> {
    let (mut total, mut ok, mut count) = (0.0, 0usize, 0usize);
    let mut entropy = 0.0;
    let mut used = 0usize;
    let mut outcomes = Vec::with_capacity(contexts.len());
    let mut successes = Vec::with_capacity(contexts.len());
    for (j, c) in contexts.iter().enumerate() {
        let cond = policy.conditional(c)?;
        let mut good = Vec::with_capacity(SAMPLES_PER_TEST_CONTEXT);
        for s in 0..SAMPLES_PER_TEST_CONTEXT {
            let path = [tags::EVALUATION, trial as u64, j as u64, s as u64];
            let theta = cond.sample(&mut stream(seed, &path));
            let noise = [tags::EVALUATION_ROLLOUTS, trial as u64, j as u64, s as u64];
            let r = task.rollout(&theta, c, derive_seed(seed, &noise))?;
            total += r.reward;
            ok += usize::from(r.failure.is_none());
            count += 1;
            if r.failure.is_none() {
                good.push(r.outcome);
            }
        }
        // A failed rollout's outcome is a stand-in (a missed ball is clamped onto the
        // region's edge), and identical stand-ins would make the fitted covariance
        // singular: the entropy is that of the successful rollouts' outcomes.
        outcomes.push(good.clone());
        if good.len() >= MIN_SUCCESSES {
            entropy += gaussian_fit_entropy(&good);
            used += 1;
            successes.push(good);
        }
    }
    let (between, within) = spreads(&successes);
    Ok(Evaluation {
        mean_reward: total / count as f64,
        outcome_entropy: if used > 0 {
            entropy / used as f64
        } else {
            f64::NAN
        },
        between_context_spread: between,
        within_context_spread: within,
        entropy_contexts: used,
        returned: ok as f64 / count as f64,
        policy_entropy: policy.entropy(),
        outcomes,
    })
}

/// The RMS distance of the contexts' mean outcomes from their grand mean, and the RMS
/// distance of each outcome from its context's mean.
fn spreads(outcomes: &[Vec<Vec<f64>>]) -> (f64, f64) {
    let mean_of = |os: &[&Vec<f64>]| -> Vec<f64> {
        let d = os.first().map_or(0, |o| o.len());
        (0..d)
            .map(|k| os.iter().map(|o| o[k]).sum::<f64>() / os.len().max(1) as f64)
            .collect()
    };
    let dist2 = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>();
    let means: Vec<Vec<f64>> = outcomes
        .iter()
        .map(|os| mean_of(&os.iter().collect::<Vec<_>>()))
        .collect();
    let grand = mean_of(&means.iter().collect::<Vec<_>>());
    let between = means.iter().map(|m| dist2(m, &grand)).sum::<f64>() / means.len().max(1) as f64;
    let (mut within, mut count) = (0.0, 0usize);
    for (os, m) in outcomes.iter().zip(&means) {
        for o in os {
            within += dist2(o, m);
            count += 1;
        }
    }
    (between.sqrt(), (within / count.max(1) as f64).sqrt())
}

/// Runs trial `trial` of setting `setting_index`.
pub fn run_contextual_trial<T: ContextualTask>(
    task: &T,
    config: &ExperimentConfig,
    setting_index: usize,
    trial: usize,
    test_contexts: &[Vec<f64>],
    observer: &dyn Observer,
) -> Result<ContextualTrial, ExperimentError> {
    let start = std::time::Instant::now();
    let setting = &config.settings[setting_index];
    let label = setting.label();
    let seed = config.seed;
    let region = task.outcome_region();
    let alg_seed = derive_seed(seed, &[tags::ALGORITHM, trial as u64]);
    let start_state = Start::Contextual {
        policy: initial_policy(task)?,
        region: BoxRegion::new(region.lower, region.upper)?,
    };
    let Algorithm::Contextual(mut alg) =
        setting
            .algorithm
            .build(&config.defaults(), alg_seed, start_state)?
    else {
        return Err(ExperimentError::Config(format!(
            "{label}: a plain algorithm on a contextual task"
        )));
    };
    let mut records = Vec::with_capacity(config.iterations);
    let per_context = setting.algorithm.rollouts_per_context();
    for t in 0..config.iterations {
        let contexts = training_contexts(
            task.context_region(),
            (config.samples, per_context),
            seed,
            &[tags::TRAIN_CONTEXTS, trial as u64, t as u64],
        );
        let thetas = alg.ask(&contexts)?;
        let mut rewards = Vec::with_capacity(config.samples);
        let mut outcomes = Vec::with_capacity(config.samples);
        let mut failures = BTreeMap::new();
        let mut failed = Vec::with_capacity(config.samples);
        for (i, (theta, c)) in thetas.iter().zip(&contexts).enumerate() {
            let noise = [tags::TRAIN_ROLLOUTS, trial as u64, t as u64, i as u64];
            let r = task.rollout(theta, c, derive_seed(seed, &noise))?;
            failed.push(r.failure.is_some());
            if let Some(f) = r.failure {
                *failures.entry(f).or_insert(0) += 1;
            }
            rewards.push(r.reward);
            outcomes.push(r.outcome);
        }
        let batch = ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &outcomes)
            .with_failures(&failed);
        let report = alg.tell(&batch).map_err(|cause| ExperimentError::Update {
            setting: label.clone(),
            trial,
            iteration: t,
            cause,
        })?;
        let mut rec = IterationRecord::of_batch(
            t,
            report.entropy_before,
            &rewards,
            &outcomes,
            &failed,
            failures,
        )
        .with_update(&report);
        rec.effective_sample_size = Some(report.effective_sample_size.unwrap_or(f64::NAN));
        rec.policy_kl = Some(report.gaussian_kl);
        observer.on_iteration(&label, trial, &rec);
        records.push(rec);
    }
    let evaluation = evaluate(task, alg.policy(), test_contexts, seed, trial)?;
    Ok(ContextualTrial {
        setting: label,
        trial,
        seed: alg_seed,
        records,
        evaluation,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Runs (or resumes) a contextual experiment on `task`, storing each trial in `out` as
/// it finishes (the same folder layout as [`crate::run_experiment`]).
pub fn run_contextual_experiment<T: ContextualTask>(
    config: &ExperimentConfig,
    task: &T,
    out: &Path,
    options: &RunOptions,
) -> Result<ContextualResults, ExperimentError> {
    config.validate()?;
    if !crate::config::is_contextual_task(&config.task.name) {
        return Err(ExperimentError::Config(format!(
            "task.name = {:?} is not a contextual task",
            config.task.name
        )));
    }
    // The algorithms are built once before the folder is made, so that a setting the
    // task cannot take is refused without leaving anything behind.
    let region = task.outcome_region();
    for (i, s) in config.settings.iter().enumerate() {
        let start = Start::Contextual {
            policy: initial_policy(task)?,
            region: BoxRegion::new(region.lower.clone(), region.upper.clone())?,
        };
        s.algorithm
            .build(&config.defaults(), config.seed, start)
            .map_err(|e| ExperimentError::Config(format!("settings[{i}] ({}): {e}", s.label())))?;
    }
    let started = std::time::Instant::now();
    let test_contexts = draw_contexts(
        task.context_region(),
        TEST_CONTEXTS,
        config.seed,
        &[tags::TEST_CONTEXTS],
    );
    let initial = evaluate(task, &initial_policy(task)?, &test_contexts, config.seed, 0)?;
    let (trials, resumed, store) = drive(config, out, options, |s, t, observer| {
        run_contextual_trial(task, config, s, t, &test_contexts, observer)
    })?;
    let summaries = summarize(config, &trials, initial.mean_reward);
    let results = ContextualResults {
        config: config.clone(),
        task: task.name().to_string(),
        test_contexts,
        initial,
        summaries,
        trials,
        resumed,
        seconds: started.elapsed().as_secs_f64(),
    };
    let json =
        serde_json::to_vec_pretty(&results).map_err(|e| ExperimentError::Io(e.to_string()))?;
    store.write("summary.json", &json)?;
    Ok(results)
}

fn summarize(
    config: &ExperimentConfig,
    trials: &[Vec<ContextualTrial>],
    initial_reward: f64,
) -> Vec<ContextualSummary> {
    let stat = |v: &[ContextualTrial], f: fn(&Evaluation) -> f64| {
        Summary::of(&v.iter().map(|o| f(&o.evaluation)).collect::<Vec<_>>())
    };
    let reps_reward = config
        .settings
        .iter()
        .position(|s| matches!(s.algorithm, AlgorithmSpec::ContextualReps(_)))
        .map(|i| stat(&trials[i], |e| e.mean_reward).mean);
    let updates = |v: &[ContextualTrial]| (v.len() * config.iterations).max(1) as f64;
    config
        .settings
        .iter()
        .zip(trials)
        .map(|(s, v)| {
            let mean_reward = stat(v, |e| e.mean_reward);
            let records = || v.iter().flat_map(|o| &o.records);
            // Per trial first, as the tables have always reported them.
            let per_trial_max = |f: fn(&IterationRecord) -> f64| {
                v.iter()
                    .map(|o| o.records.iter().map(f).fold(0.0, f64::max))
                    .fold(0.0, f64::max)
            };
            let mean_ess = v
                .iter()
                .map(|o| {
                    o.records
                        .iter()
                        .map(|r| r.effective_sample_size.unwrap_or(f64::NAN))
                        .sum::<f64>()
                        / config.iterations.max(1) as f64
                })
                .sum::<f64>()
                / v.len().max(1) as f64;
            let mut statuses = BTreeMap::new();
            for r in records() {
                if let Some(st) = r.solver_status {
                    *statuses.entry(st).or_insert(0) += 1;
                }
            }
            ContextualSummary {
                label: s.label(),
                beta: s.algorithm.beta(),
                mean_reward,
                outcome_entropy: stat(v, |e| e.outcome_entropy),
                between_context_spread: stat(v, |e| e.between_context_spread),
                within_context_spread: stat(v, |e| e.within_context_spread),
                returned: stat(v, |e| e.returned),
                policy_entropy: stat(v, |e| e.policy_entropy),
                entropy_contexts: v
                    .iter()
                    .map(|o| o.evaluation.entropy_contexts as f64)
                    .sum::<f64>()
                    / v.len().max(1) as f64,
                kept_improvement: reps_reward.map_or(f64::NAN, |r| {
                    (mean_reward.mean - initial_reward) / (r - initial_reward)
                }),
                max_kl: per_trial_max(|r| r.kl.unwrap_or(0.0)),
                floor_share: records().filter(|r| r.covariance_floor_applied).count() as f64
                    / updates(v),
                floor_directions: records()
                    .map(|r| r.covariance_floor_directions)
                    .sum::<usize>() as f64
                    / updates(v),
                statuses,
                mean_ess,
                max_policy_kl: per_trial_max(|r| r.policy_kl.unwrap_or(0.0)),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_training_contexts_are_the_first_draws_each_repeated() {
        let region = ContextRegion::new(vec![0.0, -1.0], vec![1.0, 1.0]).unwrap();
        let path = [tags::TRAIN_CONTEXTS, 3, 7];
        let single = training_contexts(&region, (50, 1), 11, &path);
        assert_eq!(single, draw_contexts(&region, 50, 11, &path));
        let grouped = training_contexts(&region, (50, 5), 11, &path);
        assert_eq!(grouped.len(), 50);
        for (i, c) in grouped.iter().enumerate() {
            assert_eq!(c, &single[i / 5], "sample {i}");
        }
    }

    #[test]
    fn rollouts_per_context_must_divide_the_samples() {
        let config = |k: usize| {
            ExperimentConfig::from_toml(&format!(
                "name = \"x\"\ntrials = 1\niterations = 1\nsamples = 50\n[task]\nname = \"contextual-reaching\"\n[[settings]]\nalgorithm = \"contextual-empowered\"\nbeta = 1.0\nrollouts_per_context = {k}\n"
            ))
            .unwrap()
        };
        assert!(config(5).validate().is_ok());
        for k in [0, 7] {
            let e = config(k).validate().unwrap_err().to_string();
            assert!(
                e.contains("rollouts_per_context") && e.contains("divide"),
                "{e}"
            );
        }
    }
}
