//! The experiment runner: builds each setting's algorithm, runs trials in parallel,
//! rolls out every batch in parallel, records metrics and hands them to observers.
//!
//! Determinism: trial `t` of setting `s` uses the seed `derive_seed(seed, [s, t])`;
//! sample `i` of iteration `k` is drawn and rolled out on streams derived from that seed
//! and `(k, i)`. Results are collected in index order and reduced sequentially, so they
//! are bit-identical for any number of threads.

use std::collections::BTreeMap;
use std::time::Instant;

use empowered::metrics::{gaussian_fit_entropy, knn_entropy};
use empowered::rng::{derive_seed, domain};
use empowered::{
    Batch, BoxRegion, CmaEs, CmaEsConfig, EmpoweredSkills, Error as AlgError, Gaussian, More,
    MoreConfig, OutcomeSpace, Reps, RepsConfig, SearchAlgorithm, UpdateReport,
};
use empowered_tasks::Task;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{AlgorithmKind, ExperimentConfig, SettingSpec};
use crate::ExperimentError;

/// Metrics of one iteration: the batch drawn from the current policy and the update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// Iteration index; the record with `iteration == iterations` evaluates the final
    /// policy and has no update.
    pub iteration: usize,
    /// Entropy ½·ln det(2πe·Σ) of the policy that drew the batch.
    pub policy_entropy: f64,
    /// Entropy of a Gaussian fitted to the batch's outcomes.
    pub outcome_entropy: f64,
    /// Kozachenko–Leonenko (k = 3) entropy estimate of the batch's outcomes.
    pub outcome_entropy_knn: f64,
    /// Mean reward of the batch.
    pub mean_reward: f64,
    /// Best reward of the batch.
    pub max_reward: f64,
    /// Achieved KL of the update (see `UpdateReport::kl`).
    pub kl: Option<f64>,
    /// η of the update, in reward units.
    pub eta: Option<f64>,
    /// Feature-matching residual of the update.
    pub feature_residual: Option<f64>,
    /// Solver status of the update.
    pub solver_status: Option<String>,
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

/// Maps CMA-ES from whitened coordinates z to θ = m₀ + D·z, with D the task's initial
/// standard deviations, so that σ₀ is relative to the initial policy like the other
/// algorithms' initial covariance.
struct Scaled {
    inner: CmaEs,
    m0: Vec<f64>,
    d: Vec<f64>,
    dist: Gaussian,
}

impl Scaled {
    fn map_dist(inner: &CmaEs, m0: &[f64], d: &[f64]) -> Result<Gaussian, AlgError> {
        let g = inner.distribution();
        let n = m0.len();
        let mean = empowered::nalgebra::DVector::from_fn(n, |i, _| m0[i] + d[i] * g.mean()[i]);
        let cov = empowered::nalgebra::DMatrix::from_fn(n, n, |i, j| d[i] * d[j] * g.cov()[(i, j)]);
        Gaussian::new(mean, cov)
    }
}

impl SearchAlgorithm for Scaled {
    fn name(&self) -> &'static str {
        "cmaes"
    }
    fn dim(&self) -> usize {
        self.m0.len()
    }
    fn population_size(&self) -> usize {
        self.inner.population_size()
    }
    fn iteration(&self) -> usize {
        self.inner.iteration()
    }
    fn distribution(&self) -> &Gaussian {
        &self.dist
    }
    fn ask(&mut self) -> Vec<Vec<f64>> {
        self.inner
            .ask()
            .into_iter()
            .map(|z| {
                z.iter()
                    .enumerate()
                    .map(|(i, v)| self.m0[i] + self.d[i] * v)
                    .collect()
            })
            .collect()
    }
    fn tell(&mut self, batch: &Batch<'_>) -> Result<UpdateReport, AlgError> {
        let zs: Vec<Vec<f64>> = batch
            .thetas
            .iter()
            .map(|t| {
                t.iter()
                    .enumerate()
                    .map(|(i, v)| (v - self.m0[i]) / self.d[i])
                    .collect()
            })
            .collect();
        let mut report = self.inner.tell(&Batch::new(&zs, batch.rewards))?;
        let new = Scaled::map_dist(&self.inner, &self.m0, &self.d)?;
        report.entropy_before = self.dist.entropy();
        report.entropy_after = new.entropy();
        report.gaussian_kl = new.kl(&self.dist);
        self.dist = new;
        Ok(report)
    }
}

/// Builds the algorithm of a setting for a task.
pub fn build_algorithm<T: Task>(
    setting: &SettingSpec,
    experiment: &ExperimentConfig,
    task: &T,
    seed: u64,
) -> Result<Box<dyn SearchAlgorithm>, ExperimentError> {
    let mean = task.initial_mean();
    let std = task.initial_std();
    let initial = Gaussian::diagonal(mean.clone(), std.iter().map(|s| s * s).collect())?;
    let epsilon = setting.epsilon.unwrap_or(experiment.epsilon);
    Ok(match setting.algorithm {
        AlgorithmKind::Reps => Box::new(Reps::new(
            initial,
            RepsConfig {
                epsilon,
                population_size: experiment.samples,
                seed,
                covariance_floor: setting.covariance_floor.unwrap_or_default(),
                ..RepsConfig::default()
            },
        )?),
        AlgorithmKind::Empowered => {
            let region = task.outcome_region();
            let space = OutcomeSpace::Continuous(BoxRegion::new(region.lower, region.upper)?);
            Box::new(EmpoweredSkills::new(
                initial,
                space,
                setting.empowered_config(experiment, seed),
            )?)
        }
        AlgorithmKind::More => {
            let mut cfg = MoreConfig {
                epsilon,
                population_size: Some(experiment.samples),
                seed,
                ..MoreConfig::default()
            };
            if let Some(g) = setting.gamma {
                cfg.gamma = g;
            }
            if let Some(h) = setting.h0 {
                cfg.h0 = h;
            }
            if setting.pool_size.is_some() {
                cfg.pool_size = setting.pool_size;
            }
            Box::new(More::new(initial, cfg)?)
        }
        AlgorithmKind::Cmaes => {
            let cfg = CmaEsConfig {
                sigma0: setting.sigma0.unwrap_or(1.0),
                population_size: Some(experiment.samples),
                seed,
                ..CmaEsConfig::default()
            };
            let inner = CmaEs::new(vec![0.0; mean.len()], cfg)?;
            let dist = Scaled::map_dist(&inner, &mean, &std)?;
            Box::new(Scaled {
                inner,
                m0: mean,
                d: std,
                dist,
            })
        }
    })
}

struct Evaluated {
    rewards: Vec<f64>,
    outcomes: Vec<Vec<f64>>,
    failures: BTreeMap<String, usize>,
}

fn evaluate<T: Task>(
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
        failures: BTreeMap::new(),
    };
    for r in rollouts {
        let r = r?;
        if let Some(f) = r.failure {
            *ev.failures.entry(f).or_insert(0) += 1;
        }
        ev.rewards.push(r.reward);
        ev.outcomes.push(r.outcome);
    }
    Ok(ev)
}

fn batch_metrics(policy: &Gaussian, ev: &Evaluated, iteration: usize) -> IterationRecord {
    let n = ev.rewards.len() as f64;
    IterationRecord {
        iteration,
        policy_entropy: policy.entropy(),
        outcome_entropy: gaussian_fit_entropy(&ev.outcomes),
        outcome_entropy_knn: knn_entropy(&ev.outcomes, 3),
        mean_reward: ev.rewards.iter().sum::<f64>() / n,
        max_reward: ev.rewards.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        kl: None,
        eta: None,
        feature_residual: None,
        solver_status: None,
        solver_iterations: 0,
        clamped_outcomes: 0,
        covariance_floor_applied: false,
        covariance_floor_directions: 0,
        quadrature_refined: false,
        failures: ev.failures.clone(),
    }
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
        let mut rec = batch_metrics(alg.distribution(), &ev, it);
        let report = alg
            .tell(&Batch::with_outcomes(&thetas, &ev.rewards, &ev.outcomes))
            .map_err(|e| ExperimentError::Update {
                setting: label.clone(),
                trial,
                iteration: it,
                cause: e,
            })?;
        rec.kl = Some(report.kl);
        rec.eta = report.eta;
        rec.feature_residual = report.feature_residual;
        rec.solver_status = Some(format!("{:?}", report.solver_status));
        rec.clamped_outcomes = report.clamped_outcomes;
        rec.solver_iterations = report.solver_iterations;
        rec.covariance_floor_applied = report.covariance_floor_applied;
        rec.covariance_floor_directions = report.covariance_floor_directions;
        rec.quadrature_refined = report.quadrature_refined;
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
        failures: BTreeMap::new(),
    };
    for x in traced {
        let (theta, r, trace) = x?;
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
