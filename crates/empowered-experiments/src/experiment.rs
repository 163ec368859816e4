//! Running a whole experiment: every (setting, trial) job in parallel, each stored as
//! soon as it finishes, with a progress bar.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use empowered::SolverStatus;
use empowered_tasks::Task;
use indicatif::{ProgressBar, ProgressStyle};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::config::ExperimentConfig;
use crate::runner::{run_trial, IterationRecord, Observer, TrialResult};
use crate::spec::AlgorithmSpec;
use crate::store::{OpenMode, Store, StoredTrial};
use crate::ExperimentError;

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Continue a run in the same folder, skipping finished trials.
    pub resume: bool,
    /// Show progress on stderr: a bar on a terminal, one plain line per finished trial
    /// otherwise (CI, a pipe, nohup).
    pub progress: bool,
    /// Replace the results of an earlier run in the same folder (`--force`).
    pub force: bool,
}

/// Mean and standard deviation over trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population, as over the thesis's five trials).
    pub std: f64,
}

impl Stat {
    /// Mean and std of `xs` (non-finite values are skipped).
    pub fn of(xs: &[f64]) -> Stat {
        let v: Vec<f64> = xs.iter().cloned().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return Stat {
                mean: f64::NAN,
                std: f64::NAN,
            };
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        Stat {
            mean,
            std: var.sqrt(),
        }
    }
}

/// Per setting: the final-policy statistics and learning curves over trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SettingSummary {
    /// Label.
    pub label: String,
    /// Policy entropy of the final policy.
    pub policy_entropy: Stat,
    /// Gaussian-fit outcome entropy of the final policy's samples.
    pub outcome_entropy: Stat,
    /// k-NN outcome entropy of the final policy's samples.
    pub outcome_entropy_knn: Stat,
    /// Average reward of the final policy's samples.
    pub mean_reward: Stat,
    /// Learning curves: per iteration, (policy entropy, outcome entropy, mean reward).
    pub curves: Vec<[Stat; 3]>,
    /// Failed rollouts of the final policies, by reason, summed over trials.
    pub final_failures: BTreeMap<String, usize>,
    /// How the updates' dual solves ended, summed over iterations and trials
    /// (`"converged"`, `"bound_hit"`, `"fallback"`, ...).
    #[serde(default)]
    pub solver_statuses: BTreeMap<SolverStatus, usize>,
    /// Fraction of updates in which the covariance floor acted.
    #[serde(default)]
    pub floor_fraction: f64,
    /// Mean number of eigen-directions the floor raised per update.
    #[serde(default)]
    pub floor_directions: f64,
    /// Fraction of updates whose dual was solved again on a refined grid.
    #[serde(default)]
    pub refined_fraction: f64,
}

/// The share of updates in a status count whose dual converged (not at a bound, not
/// repaired, not stopped at the iteration limit); NaN without updates.
pub fn converged_fraction(statuses: &BTreeMap<SolverStatus, usize>) -> f64 {
    let total: usize = statuses.values().sum();
    let ok: usize = statuses
        .iter()
        .filter(|(k, _)| k.is_converged())
        .map(|(_, n)| n)
        .sum();
    ok as f64 / total as f64
}

impl SettingSummary {
    /// The fraction of updates whose dual solve converged (not at a bound, not repaired,
    /// not stopped at the iteration limit); NaN without updates.
    pub fn converged_fraction(&self) -> f64 {
        converged_fraction(&self.solver_statuses)
    }

    /// The solver statuses as `converged 96 %, bound_hit 4 %` (largest first).
    pub fn solver_status_line(&self) -> String {
        status_line(&self.solver_statuses, self.refined_fraction)
    }
}

/// Solver statuses as `converged 96 %, bound_hit 4 %` (largest first), with the share
/// of refined re-solves when there were any.
pub fn status_line(statuses: &BTreeMap<SolverStatus, usize>, refined_fraction: f64) -> String {
    let total: usize = statuses.values().sum();
    if total == 0 {
        return "–".into();
    }
    let mut v: Vec<(&SolverStatus, &usize)> = statuses.iter().collect();
    v.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    let line = v
        .iter()
        .map(|(k, n)| format!("{k} {:.0} %", 100.0 * **n as f64 / total as f64))
        .collect::<Vec<_>>()
        .join(", ");
    if refined_fraction > 0.0 {
        format!(
            "{line} ({:.1} % after re-solving on a grid refined around the outcomes)",
            100.0 * refined_fraction
        )
    } else {
        line
    }
}

/// All trials of an experiment.
#[derive(Debug, Clone)]
pub struct ExperimentResults<Tr> {
    /// The configuration.
    pub config: ExperimentConfig,
    /// `trials[s][t]`: trial `t` of setting `s`.
    pub trials: Vec<Vec<TrialResult<Tr>>>,
    /// Summaries, one per setting.
    pub summaries: Vec<SettingSummary>,
    /// Trials loaded from an earlier run (`--resume`).
    pub resumed: usize,
}

pub(crate) fn summarize<Tr>(label: &str, trials: &[TrialResult<Tr>]) -> SettingSummary {
    let last = |f: fn(&IterationRecord) -> f64| -> Stat {
        Stat::of(
            &trials
                .iter()
                .map(|t| f(t.records.last().expect("a trial has records")))
                .collect::<Vec<_>>(),
        )
    };
    let n_iter = trials.iter().map(|t| t.records.len()).min().unwrap_or(0);
    let curves = (0..n_iter)
        .map(|i| {
            let col = |f: fn(&IterationRecord) -> f64| {
                Stat::of(&trials.iter().map(|t| f(&t.records[i])).collect::<Vec<_>>())
            };
            [
                col(|r| r.policy_entropy),
                col(|r| r.outcome_entropy),
                col(|r| r.mean_reward),
            ]
        })
        .collect();
    let mut final_failures = std::collections::BTreeMap::new();
    for t in trials {
        for (k, v) in &t.records.last().expect("records").failures {
            *final_failures.entry(k.clone()).or_insert(0) += v;
        }
    }
    let mut solver_statuses = std::collections::BTreeMap::new();
    let (mut updates, mut floored, mut directions, mut refined) = (0usize, 0usize, 0usize, 0usize);
    for t in trials {
        for r in &t.records {
            if let Some(st) = r.solver_status {
                *solver_statuses.entry(st).or_insert(0) += 1;
                updates += 1;
                floored += usize::from(r.covariance_floor_applied);
                directions += r.covariance_floor_directions;
                refined += usize::from(r.quadrature_refined);
            }
        }
    }
    let per_update = |n: usize| {
        if updates == 0 {
            0.0
        } else {
            n as f64 / updates as f64
        }
    };
    SettingSummary {
        label: label.to_string(),
        policy_entropy: last(|r| r.policy_entropy),
        outcome_entropy: last(|r| r.outcome_entropy),
        outcome_entropy_knn: last(|r| r.outcome_entropy_knn),
        mean_reward: last(|r| r.mean_reward),
        curves,
        final_failures,
        solver_statuses,
        floor_fraction: per_update(floored),
        floor_directions: per_update(directions),
        refined_fraction: per_update(refined),
    }
}

struct Progress {
    bar: Option<ProgressBar>,
    iterations: usize,
    /// Without a terminal: print a line per finished trial, counting them here.
    lines: Option<(std::sync::atomic::AtomicUsize, usize, std::time::Instant)>,
}

impl Observer for Progress {
    fn on_iteration(&self, setting: &str, trial: usize, record: &IterationRecord) {
        if let Some(b) = &self.bar {
            if record.iteration < self.iterations {
                b.inc(1);
            }
            b.set_message(format!(
                "{setting} trial {trial}: it {} R̄ {:.4e}",
                record.iteration, record.mean_reward
            ));
        }
    }

    fn on_trial(&self, setting: &str, trial: usize) {
        if let Some((done, total, start)) = &self.lines {
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            eprintln!(
                "[{:.1} s] trial {k}/{total} finished: {setting} trial {trial}",
                start.elapsed().as_secs_f64()
            );
        }
    }
}

/// A scheduling hint: the kind of a setting's update, most expensive first. A diversity
/// target solves the dual several times per update (3), Empowered Skills, contextual and
/// mixture, one dual with an outcome quadrature (2), MORE fits a quadratic surrogate (1),
/// REPS, contextual REPS and CMA-ES need microseconds (0). Only the order in which the
/// trials start depends on it.
fn cost_rank(spec: &AlgorithmSpec) -> u8 {
    match spec {
        _ if spec.has_target() => 3,
        AlgorithmSpec::Empowered(_)
        | AlgorithmSpec::ContextualEmpowered(_)
        | AlgorithmSpec::MixtureEmpowered(_) => 2,
        AlgorithmSpec::More(_) => 1,
        AlgorithmSpec::Reps(_) | AlgorithmSpec::ContextualReps(_) | AlgorithmSpec::Cmaes(_) => 0,
    }
}

/// The one driver of every experiment: opens the results folder (fresh, `--resume` or
/// `--force`), loads the finished trials, runs the missing (setting, trial) jobs in
/// parallel with `run`, stores each as soon as it finishes and shows progress. Returns
/// `trials[s][t]`, how many were resumed, and the store.
pub(crate) fn drive<R, F>(
    config: &ExperimentConfig,
    out: &Path,
    options: &RunOptions,
    run: F,
) -> Result<(Vec<Vec<R>>, usize, Store), ExperimentError>
where
    R: StoredTrial + Send + Sync,
    F: Fn(usize, usize, &dyn Observer) -> Result<R, ExperimentError> + Sync,
{
    let mode = match (options.resume, options.force) {
        (true, true) => {
            return Err(ExperimentError::Config(
                "--resume and --force exclude each other: continue the run, or replace it".into(),
            ))
        }
        (true, false) => OpenMode::Resume,
        (false, true) => OpenMode::Force,
        (false, false) => OpenMode::Fresh,
    };
    let store = Store::open_with(out, config, mode)?;
    let jobs: Vec<(usize, usize)> = (0..config.settings.len())
        .flat_map(|s| (0..config.trials).map(move |t| (s, t)))
        .collect();
    let mut done: Vec<Option<R>> = jobs
        .iter()
        .map(|&(s, t)| {
            if options.resume {
                store.load(&config.settings[s].slug(), t)
            } else {
                Ok(None)
            }
        })
        .collect::<Result<_, _>>()?;
    let resumed = done.iter().filter(|d| d.is_some()).count();
    let remaining = jobs.len() - resumed;
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let bar = (options.progress && terminal && remaining > 0).then(|| {
        let b = ProgressBar::new((remaining * config.iterations) as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} iterations, eta {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b.set_prefix(config.name.clone());
        b
    });
    let progress = Progress {
        bar,
        iterations: config.iterations,
        lines: (options.progress && !terminal && remaining > 0).then(|| {
            (
                std::sync::atomic::AtomicUsize::new(0),
                remaining,
                std::time::Instant::now(),
            )
        }),
    };
    let first_error: Mutex<Option<ExperimentError>> = Mutex::new(None);
    // The missing jobs, the settings of the most expensive kind first (`cost_rank`), each
    // worker taking the next one as it becomes free: list scheduling in this order leaves
    // the cheap trials for the end, where they fill the time in which one worker would
    // otherwise wait for the other's last expensive trial. No result depends on the
    // order: every trial's random streams derive from (seed, setting, trial).
    let mut queue: Vec<usize> = (0..jobs.len()).filter(|&j| done[j].is_none()).collect();
    queue.sort_by_key(|&j| std::cmp::Reverse(cost_rank(&config.settings[jobs[j].0].algorithm)));
    let next = AtomicUsize::new(0);
    let finished: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(queue.len()));
    let workers = rayon::current_num_threads().clamp(1, queue.len().max(1));
    rayon::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|_| {
                while let Some(&j) = queue.get(next.fetch_add(1, Ordering::Relaxed)) {
                    if first_error.lock().map(|e| e.is_some()).unwrap_or(true) {
                        break;
                    }
                    let (s, t) = jobs[j];
                    let r = run(s, t, &progress)
                        .and_then(|r| store.save_trial(&config.settings[s].slug(), &r).map(|_| r));
                    match r {
                        Ok(r) => {
                            progress.on_trial(&config.settings[s].label(), t);
                            if let Ok(mut f) = finished.lock() {
                                f.push((j, r));
                            }
                        }
                        Err(e) => {
                            if let Ok(mut slot) = first_error.lock() {
                                slot.get_or_insert(e);
                            }
                            break;
                        }
                    }
                }
            });
        }
    });
    let fresh = finished
        .into_inner()
        .map_err(|_| ExperimentError::Io("a trial's worker panicked".into()))?;
    if let Some(b) = &progress.bar {
        b.finish_and_clear();
    }
    if let Some(e) = first_error.into_inner().ok().flatten() {
        return Err(e);
    }
    for (j, r) in fresh {
        done[j] = Some(r);
    }
    let mut trials: Vec<Vec<R>> = (0..config.settings.len()).map(|_| Vec::new()).collect();
    for (j, r) in done.into_iter().enumerate() {
        let r = r.ok_or_else(|| ExperimentError::Io("a trial produced no result".into()))?;
        trials[jobs[j].0].push(r);
    }
    Ok((trials, resumed, store))
}

/// Runs (or resumes) an experiment on `task`, storing each trial in `out` as it finishes.
pub fn run_experiment<T>(
    config: &ExperimentConfig,
    task: &T,
    out: &Path,
    options: &RunOptions,
) -> Result<ExperimentResults<T::Trace>, ExperimentError>
where
    T: Task,
    T::Trace: DeserializeOwned + Sync,
{
    config.validate()?;
    // Everything that depends on the task is checked before the results folder exists:
    // first the memory and work estimate, then the algorithms (which allocate).
    let region = task.outcome_region();
    let region = empowered::BoxRegion::new(region.lower, region.upper)?;
    config.check_budget(
        task.parameter_dim(),
        Some(&region),
        rayon::current_num_threads(),
    )?;
    for (i, setting) in config.settings.iter().enumerate() {
        crate::runner::build_algorithm(setting, config, task, config.seed).map_err(|e| {
            ExperimentError::Config(format!("settings[{i}] ({}): {e}", setting.label()))
        })?;
        let centers = match &setting.algorithm {
            crate::spec::AlgorithmSpec::Empowered(e) => {
                e.features.as_ref().and_then(|f| f.centers.as_ref())
            }
            _ => None,
        };
        if let Some(centers) = centers {
            let d = task.outcome_dim();
            if let Some(j) = centers.iter().position(|c| c.len() != d) {
                return Err(ExperimentError::Config(format!(
                    "settings[{i}].features.centers[{j}] has length {}, expected {d} (the task's outcome dimension)",
                    centers[j].len()
                )));
            }
        }
    }
    let (trials, resumed, store) = drive(config, out, options, |s, t, observer| {
        run_trial(task, config, s, t, observer)
    })?;
    let summaries: Vec<SettingSummary> = config
        .settings
        .iter()
        .zip(&trials)
        .map(|(s, t)| summarize(&s.label(), t))
        .collect();
    let json =
        serde_json::to_vec_pretty(&summaries).map_err(|e| ExperimentError::Io(e.to_string()))?;
    store.write("summary.json", &json)?;
    Ok(ExperimentResults {
        config: config.clone(),
        trials,
        summaries,
        resumed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A trial that only says which job it was.
    #[derive(Serialize, Deserialize)]
    struct Job {
        setting: usize,
        trial: usize,
        records: Vec<IterationRecord>,
    }

    impl StoredTrial for Job {
        fn trial(&self) -> usize {
            self.trial
        }
        fn records(&self) -> &[IterationRecord] {
            &self.records
        }
    }

    fn config() -> ExperimentConfig {
        ExperimentConfig::from_toml(
            "name = \"t\"\ntrials = 2\niterations = 1\nsamples = 10\n[task]\nname = \"reaching\"\n\
             [[settings]]\nalgorithm = \"reps\"\n\
             [[settings]]\nalgorithm = \"more\"\n\
             [[settings]]\nalgorithm = \"empowered\"\nbeta = 1.0\n\
             [[settings]]\nalgorithm = \"empowered\"\nbeta = 0.0\ntarget_outcome_std = [0.05, 0.05]\n",
        )
        .unwrap()
    }

    fn drive_on(threads: usize, out: &Path, options: &RunOptions) -> (Vec<Vec<Job>>, Vec<usize>) {
        let config = config();
        let started = Mutex::new(Vec::new());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (trials, _, _) = pool
            .install(|| {
                drive(&config, out, options, |s, t, _| {
                    started.lock().unwrap().push(s);
                    Ok(Job {
                        setting: s,
                        trial: t,
                        records: Vec::new(),
                    })
                })
            })
            .unwrap();
        (trials, started.into_inner().unwrap())
    }

    #[test]
    fn expensive_settings_start_first_and_results_keep_their_places() {
        let dir = tempfile::tempdir().unwrap();
        let options = RunOptions::default();
        // One worker takes the queue in its order: the target setting's trials, then the
        // fixed-β one's, MORE's and REPS's.
        let (trials, started) = drive_on(1, &dir.path().join("one"), &options);
        assert_eq!(started, [3, 3, 2, 2, 1, 1, 0, 0]);
        for threads in [1, 2, 3] {
            let (trials_n, started_n) =
                drive_on(threads, &dir.path().join(format!("{threads}")), &options);
            assert_eq!(started_n.len(), 8);
            for (s, row) in trials_n.iter().enumerate() {
                let ids: Vec<(usize, usize)> = row.iter().map(|j| (j.setting, j.trial)).collect();
                assert_eq!(ids, [(s, 0), (s, 1)], "{threads} threads");
            }
        }
        assert_eq!(trials.len(), 4);
    }

    #[test]
    fn an_error_stops_the_queue_and_is_returned() {
        let dir = tempfile::tempdir().unwrap();
        let config = config();
        let ran = AtomicUsize::new(0);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let e = pool
            .install(|| {
                drive(&config, dir.path(), &RunOptions::default(), |s, t, _| {
                    ran.fetch_add(1, Ordering::Relaxed);
                    if s == 2 {
                        return Err(ExperimentError::Config("setting 2 failed".into()));
                    }
                    Ok(Job {
                        setting: s,
                        trial: t,
                        records: Vec::new(),
                    })
                })
            })
            .err()
            .unwrap();
        assert!(e.to_string().contains("setting 2 failed"), "{e}");
        // The two target trials ran and were stored, then the first of setting 2 failed.
        assert_eq!(ran.load(Ordering::Relaxed), 3);
        assert!(dir.path().join("trials").exists());
    }
}
