//! The four-goal arm experiment: the Gaussian settings through the experiment runner's
//! trial, mixture Empowered Skills through its own trial loop, all (setting, trial) jobs
//! through the one job loop (`experiment::drive`: the store, `--resume`, progress).

use std::collections::BTreeMap;
use std::path::Path;

use empowered::mixture::{GaussianMixture, MixtureEmpoweredSkills};
use empowered::rng::{derive_seed, domain};
use empowered::Batch;
use empowered_tasks::{FourGoalArm, FourGoalArmTrace, Task};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::ExperimentConfig;
use crate::experiment::{drive, summarize, RunOptions, SettingSummary};
use crate::reproduce::driver::Experiment;
use crate::runner::{run_trial, FinalSample, IterationRecord, Observer, TrialResult};
use crate::spec::{Algorithm, AlgorithmSpec, Start};
use crate::store::StoredTrial;
use crate::ExperimentError;

/// One mixture update as the trial keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MixtureIteration {
    /// Components before the update.
    pub components_before: usize,
    /// Components after it.
    pub components_after: usize,
    /// The enforced sample KL (≤ ε).
    pub sample_kl: f64,
    /// KL(w' ‖ w) of the fitted weights.
    pub weight_kl: f64,
    /// KL(N'_k ‖ N_k) of every fitted component.
    pub component_kl: Vec<f64>,
    /// The joint KL KL(w' ‖ w) + Σ w'_k KL_k.
    pub joint_kl: f64,
    /// Components deleted.
    pub deleted: usize,
    /// Whether one was added.
    pub added: bool,
}

/// What a mixture trial adds to its [`TrialResult`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MixtureTrace {
    /// Per update.
    pub updates: Vec<MixtureIteration>,
    /// The final mixture.
    pub final_mixture: GaussianMixture,
    /// The component that drew each final sample.
    pub final_labels: Vec<usize>,
}

/// One trial on the four-goal arm. For mixture Empowered Skills, the trial's
/// `final_distribution` is the mixture's moment-matched Gaussian and its policy entropy
/// the joint entropy H(w) + Σ w_k H_k (an upper bound on the mixture's entropy).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmTrial {
    /// The trial as every other experiment keeps it.
    pub trial: TrialResult<FourGoalArmTrace>,
    /// The mixture's own records (mixture settings only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mixture: Option<MixtureTrace>,
}

impl StoredTrial for ArmTrial {
    fn trial(&self) -> usize {
        self.trial.trial
    }
    fn records(&self) -> &[IterationRecord] {
        &self.trial.records
    }
}

/// All trials of a four-goal arm experiment.
#[derive(Debug, Clone)]
pub struct ArmResults {
    /// The configuration.
    pub config: ExperimentConfig,
    /// `trials[s][t]`.
    pub trials: Vec<Vec<ArmTrial>>,
    /// One summary per setting.
    pub summaries: Vec<SettingSummary>,
    /// Trials loaded from an earlier run.
    pub resumed: usize,
}

impl ArmResults {
    /// The trials without the mixtures' own records, as every other experiment keeps
    /// them (for the shared tables and claims, e.g. the diversity targets').
    pub fn plain(&self) -> crate::experiment::ExperimentResults<FourGoalArmTrace> {
        crate::experiment::ExperimentResults {
            config: self.config.clone(),
            trials: self
                .trials
                .iter()
                .map(|ts| ts.iter().map(|t| t.trial.clone()).collect())
                .collect(),
            summaries: self.summaries.clone(),
            resumed: self.resumed,
        }
    }
}

impl Experiment for ArmResults {
    fn check(config: &ExperimentConfig) -> Result<(), ExperimentError> {
        if config.task.name != "four-goal-arm" {
            return Err(ExperimentError::Config(format!(
                "{}: task.name = {:?}, but this experiment runs four-goal-arm",
                config.name, config.task.name
            )));
        }
        FourGoalArm::new(config.task.options_as()?)?;
        Ok(())
    }
    fn run(c: &ExperimentConfig, out: &Path, o: &RunOptions) -> Result<Self, ExperimentError> {
        run_arm_experiment(c, &FourGoalArm::new(c.task.options_as()?)?, out, o)
    }
    fn resumed(&self) -> usize {
        self.resumed
    }
    fn summary(&self) -> Result<serde_json::Value, ExperimentError> {
        serde_json::to_value(&self.summaries).map_err(|e| ExperimentError::Io(e.to_string()))
    }
}

/// Runs (or resumes) an experiment on the four-goal arm, mixture settings included.
pub fn run_arm_experiment(
    config: &ExperimentConfig,
    task: &FourGoalArm,
    out: &Path,
    options: &RunOptions,
) -> Result<ArmResults, ExperimentError> {
    config.validate()?;
    let region = task.outcome_region();
    let region = empowered::BoxRegion::new(region.lower, region.upper)?;
    config.check_budget(
        task.parameter_dim(),
        Some(&region),
        rayon::current_num_threads(),
    )?;
    let (trials, resumed, store) = drive(config, out, options, |s, t, observer| {
        match &config.settings[s].algorithm {
            AlgorithmSpec::MixtureEmpowered(_) => run_mixture_trial(task, config, s, t, observer),
            _ => run_trial(task, config, s, t, observer).map(|trial| ArmTrial {
                trial,
                mixture: None,
            }),
        }
    })?;
    let summaries: Vec<SettingSummary> = config
        .settings
        .iter()
        .zip(&trials)
        .map(|(s, t)| {
            let plain: Vec<TrialResult<FourGoalArmTrace>> =
                t.iter().map(|a| a.trial.clone()).collect();
            summarize(&s.label(), &plain)
        })
        .collect();
    let json =
        serde_json::to_vec_pretty(&summaries).map_err(|e| ExperimentError::Io(e.to_string()))?;
    store.write("summary.json", &json)?;
    Ok(ArmResults {
        config: config.clone(),
        trials,
        summaries,
        resumed,
    })
}

/// One trial of mixture Empowered Skills, seeded as the runner seeds its trials.
fn run_mixture_trial(
    task: &FourGoalArm,
    config: &ExperimentConfig,
    setting_index: usize,
    trial: usize,
    observer: &dyn Observer,
) -> Result<ArmTrial, ExperimentError> {
    let start = std::time::Instant::now();
    let setting = &config.settings[setting_index];
    let label = setting.label();
    let seed = derive_seed(config.seed, &[setting_index as u64, trial as u64]);
    let region = task.outcome_region();
    let state = Start::Episodic {
        mean: task.initial_mean(),
        std: task.initial_std(),
        region: empowered::BoxRegion::new(region.lower, region.upper)?,
    };
    let Algorithm::Mixture(mut alg) = setting.algorithm.build(&config.defaults(), seed, state)?
    else {
        return Err(ExperimentError::Config(format!(
            "{label}: not a mixture algorithm"
        )));
    };
    let mut records = Vec::with_capacity(config.iterations + 1);
    let mut updates = Vec::with_capacity(config.iterations);
    for it in 0..config.iterations {
        let thetas = alg.ask();
        let crate::runner::Evaluated {
            rewards,
            outcomes,
            failed,
            failures,
        } = crate::runner::evaluate(task, &thetas, seed, it)?;
        let rec = IterationRecord::of_batch(
            it,
            alg.distribution().joint_entropy(),
            &rewards,
            &outcomes,
            &failed,
            failures,
        );
        let report = alg
            .tell(&Batch::with_outcomes(&thetas, &rewards, &outcomes).with_failures(&failed))
            .map_err(|e| ExperimentError::Update {
                setting: label.clone(),
                trial,
                iteration: it,
                cause: e,
            })?;
        let rec = rec.with_update(&report.update);
        observer.on_iteration(&label, trial, &rec);
        records.push(rec);
        updates.push(MixtureIteration {
            components_before: report.components_before,
            components_after: report.components_after,
            sample_kl: report.update.kl,
            weight_kl: report.weight_kl,
            component_kl: report.component_kl,
            joint_kl: report.joint_kl,
            deleted: report.deleted.len(),
            added: report.added.is_some(),
        });
    }
    let (final_samples, final_labels, record) = final_evaluation(task, &alg, config, seed)?;
    observer.on_iteration(&label, trial, &record);
    records.push(record);
    Ok(ArmTrial {
        trial: TrialResult {
            setting: label,
            trial,
            seed,
            records,
            final_distribution: alg.distribution().moment_matched()?,
            final_samples,
            seconds: start.elapsed().as_secs_f64(),
        },
        mixture: Some(MixtureTrace {
            updates,
            final_mixture: alg.distribution().clone(),
            final_labels,
        }),
    })
}

type FinalEvaluation = (
    Vec<FinalSample<FourGoalArmTrace>>,
    Vec<usize>,
    IterationRecord,
);

/// The final mixture's batch with traces, from its own streams (as the runner's).
fn final_evaluation(
    task: &FourGoalArm,
    alg: &MixtureEmpoweredSkills,
    config: &ExperimentConfig,
    seed: u64,
) -> Result<FinalEvaluation, ExperimentError> {
    let final_seed = derive_seed(seed, &[u64::MAX]);
    let n = config.final_samples.max(2);
    let (thetas, labels) = alg
        .distribution()
        .sample_stratified(n, final_seed, config.iterations);
    let traced: Vec<_> = thetas
        .par_iter()
        .enumerate()
        .map(|(i, t)| {
            task.rollout_with_trace(t, derive_seed(final_seed, &[domain::ROLLOUT, i as u64]))
                .map(|(r, tr)| (t.clone(), r, tr))
        })
        .collect();
    let mut samples = Vec::with_capacity(n);
    let (mut rewards, mut outcomes, mut failed) = (Vec::new(), Vec::new(), Vec::new());
    let mut failures = BTreeMap::new();
    for x in traced {
        let (theta, r, trace) = x?;
        rewards.push(r.reward);
        outcomes.push(r.outcome.clone());
        failed.push(r.failure.is_some());
        if let Some(f) = &r.failure {
            *failures.entry(f.clone()).or_insert(0) += 1;
        }
        samples.push(FinalSample {
            theta,
            reward: r.reward,
            outcome: r.outcome,
            failure: r.failure,
            trace,
        });
    }
    let record = IterationRecord::of_batch(
        config.iterations,
        alg.distribution().joint_entropy(),
        &rewards,
        &outcomes,
        &failed,
        failures,
    );
    Ok((samples, labels, record))
}
