//! Contextual REPS against contextual Empowered Skills (docs/contextual.md) on the two
//! contextual tasks: reaching with a target drawn from a box, and table tennis against
//! incoming balls drawn from a ball-gun range.
//!
//! **Protocol.** Per task, 5 trials of contextual REPS and of contextual Empowered Skills at
//! three β; every iteration draws 50 training contexts uniformly from the task's box (the
//! stream `(seed, TRAIN_CONTEXTS, trial, iteration, i)`), asks one θ per context and tells
//! the batch. After training, each policy is evaluated on 10 **held-out test contexts**
//! drawn once from a separate stream `(seed, TEST_CONTEXTS, j)`, with 20 θ sampled per test
//! context (`(seed, EVALUATION, trial, j, s)`, the same for every setting). Reported:
//!
//! - *mean reward*: over the test contexts and their samples;
//! - *per-context outcome entropy*: the entropy of a Gaussian fitted to the outcomes of
//!   each test context's successful rollouts (a failed rollout's outcome is a stand-in:
//!   a missed ball sits on the region's edge), averaged over the test contexts with at
//!   least [`MIN_SUCCESSES`] of them (nats; the table gives how many);
//! - *returned*: the share of test rollouts without failure (for table tennis: balls
//!   returned onto the opponent's half);
//! - the initial policy's mean reward on the same test rollouts, and each setting's
//!   *share of REPS's reward improvement* (R − R₀)/(R_REPS − R₀), on the means over trials.
//!
//! The claim of issue 12 checked here: at its middle β, contextual Empowered Skills has a
//! per-context outcome entropy above contextual REPS's by more than 2 standard errors of
//! the difference of the means over the trials (√(se₁² + se₂²)), and keeps at least 90 %
//! of REPS's reward improvement.
//!
//! **Settings.** ε = 0.5, value features quadratic, policy features linear in the context,
//! 20 joint features, a 32×32 outcome grid per context; the conditional fit's default
//! regulariser (ridge of one pseudo-sample per feature toward the previous gain, the plain
//! fit's covariance floor κ = 1e-14 of Σ₀; `docs/contextual.md` §3). β: the values of the
//! non-contextual reproductions, [`super::reaching::BETAS`] and
//! [`super::table_tennis::BETAS`], not tuned here. Table tennis: the gun noise and the
//! reward of `reproduce table-tennis` ([`table_tennis_config`]); the noise of rollout i of
//! iteration t comes from `(seed, TRAIN_ROLLOUTS, trial, t, i)`, that of the evaluation
//! from `(seed, EVALUATION_ROLLOUTS, trial, j, s)`. Iterations: 75 (reaching) and 100
//! (table tennis), as the thesis's experiments.
//!
//! ## Results (seed 2017, 5 trials; 2026-12-15)
//!
//! 236–266 s of CPU in four runs whose tables agree to the last digit, 15 MB peak; wall
//! time 6:10, 9:39, 10:22 and 10:42 on this 2-core machine while two other engineers were
//! building (the process got 0.37–0.72 of a core), so an estimated 2–2½ min on two
//! free cores (CPU time / 2; not measured: the machine was never free).
//! Per-context outcome entropy (nats, mean ± standard error over trials) and share of
//! contextual REPS's reward improvement over the initial policy:
//!
//! | task | cREPS | cES β₁ | cES β₂ | cES β₃ |
//! |---|---|---|---|---|
//! | reaching (β = 100, 1000, 10000) | −10.18 ± 0.57 | −9.14 ± 0.43, 100.1 % | −6.21 ± 1.07, 100.1 % | −1.14 ± 0.25, 99.6 % |
//! | table tennis (β = 1, 2.5, 4) | −7.14 ± 0.08 | −5.71 ± 0.64, 4.0 % | −5.52 ± 0.54, −26.7 % | −4.58 ± 0.89, −35.1 % |
//!
//! **Reaching: the claim passes.** At β = 1000 the per-context entropy lies 3.96 nats above
//! contextual REPS's (3.3 standard errors) at 100.1 % of its reward improvement; the
//! entropy rises with β, and the middle joint spreads along an arc for each held-out target
//! (RMS spread within a target 5 mm for cREPS, 15 mm, 83 mm and 39 cm for the three β).
//!
//! **Table tennis: the entropy part passes (+1.62 nats, 3.0 standard errors), the reward
//! part fails**: contextual REPS raises the reward from 2.76 to 7.00 (83 % of the held-out
//! balls returned), contextual Empowered Skills keeps 4 %, −27 % and −35 % of that gain
//! (76 %, 70 %, 68 % returned). The evidence points at the joint features, not at the
//! regulariser: their context factors κ_l(c), with the thesis's median rule applied in the
//! 6-D standardised ball-state space, have widths of 2.7–4.2 standard deviations and take
//! values 0.42–0.81 over a batch (10th–90th percentile; `contextual_solver_stats`), so
//! p̂(o | c) is nearly the same density for every ball of a batch and the feature matching
//! constrains mostly the *marginal* landing density. The entropy term is then raised as
//! much by landing different balls in different places (the gain A does that at no cost
//! in the dual) as by spreading each ball's landings, and under the steep reward
//! min(1/(d + 0.05), 20) landing a ball 0.5 m from the target forfeits nearly all of its
//! reward. The landing figure shows it: contextual REPS lands four held-out balls together
//! near the target, β = 2.5 lands them up to a metre apart along the table's edges. Over all
//! trials (successful returns of the held-out balls): the RMS distance of the balls' mean
//! landing points from their grand mean grows from 0.10 m (cREPS) to 0.25, 0.39 and 0.39 m,
//! far more than the spread of each ball's own landings, which grows from 1.2 cm to 5.5,
//! 5.1 and 11 cm (trial-to-trial std 8, 4 and 15 cm). On reaching the 2-D contexts
//! give factors 0.21–0.94, and there the spread of the middle joint *between* targets even
//! falls with β (0.40, 0.37, 0.34, 0.32 m RMS) while the spread within a target grows: the
//! conditional entropy is what grows. The dual's statuses on table
//! tennis: converged in 99 / 88 / 76 % of the updates (fallback, i.e. the η repair after
//! an early stop, 1 / 5 / 11 %; the rest at the iteration limit); cREPS 100 %.
//!
//! **The covariance floor** (κ = 1e-14 of Σ₀) acted in 81 % of the updates on reaching
//! (9.2 of 30 directions raised on average) and 74–75 % on table tennis (4.3–4.4 of 18),
//! in every setting alike (the per-setting averages differ by ≤ 0.1 direction), in one trial
//! per task (`contextual_solver_stats`, β = 1000 and 2.5) from update 14 (24) on, rising to
//! 10 of 30 directions by update 26 and 13–16 at the end (table tennis: 6–9 of 18): with an effective sample size of 24–26 for 30 (18) parameters the weighted
//! fit shrinks the barely sampled directions by orders of magnitude per update until they
//! reach κ, the same regime as the non-contextual fit (ARCHITECTURE.md). It fixes the
//! absolute policy entropy (−242 to −245 nats on reaching, −269 to −275 on table tennis,
//! for all settings), not the comparison. The KL bound on the weights holds in every update
//! (max 0.5000); the fitted policy's E_c KL to the previous one reaches 16 (reaching) and
//! 8–58 (table tennis) in single updates, the usual gap between the sample-based bound and
//! the weighted maximum-likelihood fit, made larger here by the collapsing directions.

use std::collections::BTreeMap;
use std::path::PathBuf;

use empowered::contextual::{
    ContextualBatch, ContextualEmpoweredConfig, ContextualEmpoweredSkills, ContextualReps,
    ContextualRepsConfig, ContextualSearchAlgorithm, LinearGaussianPolicy,
};
use empowered::metrics::gaussian_fit_entropy;
use empowered::rng::{derive_seed, stream};
use empowered::{BoxRegion, Gaussian};
use empowered_plot::{
    learning_curves, scatter_panels, CurvePanel, CurveSeries, LearningCurves, Marker, PointSet,
    ScatterPanel, ScatterPanels, Shape,
};
use empowered_tasks::contextual::{
    ContextRegion, ContextualReaching, ContextualReachingConfig, ContextualTableTennis,
    ContextualTableTennisConfig, ContextualTask,
};
use empowered_tasks::table_tennis::LostReturn;
use rand::RngExt;
use rayon::prelude::*;
use serde::Serialize;

use super::{ReproduceOptions, ReproduceReport};
use crate::store::write_atomic;
use crate::ExperimentError;

/// Stream tags of the experiment (apart from the algorithms' own).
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

/// The contextual table-tennis task of the experiment: the ball gun's velocity noise and
/// the reward of `reproduce table-tennis` ([`super::table_tennis::GUN_VELOCITY_NOISE`]
/// on top of each context's launch, reward `min(1/(d + 0.05), 20)`, a ball lost off the
/// table earns the miss reward), the default ball-gun range.
pub fn table_tennis_config() -> ContextualTableTennisConfig {
    let mut c = ContextualTableTennisConfig::default();
    c.table_tennis.ball_gun.velocity_noise = super::table_tennis::GUN_VELOCITY_NOISE;
    c.table_tennis.reward_offset = super::table_tennis::REWARD_OFFSET;
    c.table_tennis.lost_return = LostReturn::Miss;
    c
}

/// Held-out test contexts per task.
pub const TEST_CONTEXTS: usize = 10;
/// θ samples per test context.
pub const SAMPLES_PER_TEST_CONTEXT: usize = 20;
/// A test context enters the outcome entropy with at least this many successful rollouts.
pub const MIN_SUCCESSES: usize = 5;
/// Training samples (contexts) per iteration.
pub const SAMPLES: usize = 50;
/// The KL bound of every setting.
pub const EPSILON: f64 = 0.5;
/// The entropy margin of the claim, in standard errors of the difference.
pub const SIGNIFICANCE: f64 = 2.0;
/// The share of REPS's reward improvement the middle β must keep.
pub const KEPT_IMPROVEMENT: f64 = 0.9;

/// One setting: contextual REPS or contextual Empowered Skills at β.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Setting {
    /// Contextual REPS.
    Reps,
    /// Contextual Empowered Skills.
    Empowered {
        /// The entropy weight.
        beta: f64,
    },
}

impl Setting {
    /// The table label.
    pub fn label(&self) -> String {
        match self {
            Setting::Reps => "cREPS".into(),
            Setting::Empowered { beta } => format!("cES β={beta}"),
        }
    }
}

/// What one trial of one setting gives.
#[derive(Debug, Clone, Serialize)]
pub struct TrialOutcome {
    /// Mean training reward per iteration.
    pub curve: Vec<f64>,
    /// Mean reward on the test rollouts.
    pub mean_reward: f64,
    /// Mean over test contexts of the per-context outcome entropy.
    pub outcome_entropy: f64,
    /// RMS distance of the test contexts' mean outcomes from their grand mean (successful
    /// rollouts of the contexts the entropy averages over).
    pub between_context_spread: f64,
    /// RMS distance of the successful outcomes from their test context's mean.
    pub within_context_spread: f64,
    /// Test contexts with at least [`MIN_SUCCESSES`] successful rollouts (those the
    /// entropy averages over).
    pub entropy_contexts: usize,
    /// Share of test rollouts without failure.
    pub returned: f64,
    /// Policy entropy at the end.
    pub policy_entropy: f64,
    /// The successful rollouts' outcomes per test context, for the figures (a failed
    /// rollout's outcome is a stand-in, such as a missed ball clamped onto the region).
    pub outcomes: Vec<Vec<Vec<f64>>>,
    /// Largest KL of any update (must be ≤ ε).
    pub max_kl: f64,
    /// Updates in which the covariance floor (relative to Σ₀) acted.
    pub floor_updates: usize,
    /// Eigen-directions the floor raised, summed over the updates.
    pub floored_directions: usize,
    /// How the updates' dual solves ended (status → count).
    pub statuses: BTreeMap<String, usize>,
    /// Mean effective sample size of the updates' weights.
    pub mean_ess: f64,
    /// Largest E_c KL(new ‖ old) of the fitted policies (the bound is on the weights).
    pub max_policy_kl: f64,
}

/// Mean, sample standard deviation and standard error over trials.
#[derive(Debug, Clone, Copy, Serialize)]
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

/// One row of the results table.
#[derive(Debug, Clone, Serialize)]
pub struct SettingResult {
    /// The setting.
    pub setting: Setting,
    /// Label.
    pub label: String,
    /// Mean reward on the test rollouts.
    pub mean_reward: Summary,
    /// Per-context outcome entropy.
    pub outcome_entropy: Summary,
    /// RMS distance between the test contexts' mean outcomes (see [`TrialOutcome`]).
    pub between_context_spread: Summary,
    /// RMS distance of outcomes from their context's mean.
    pub within_context_spread: Summary,
    /// Share returned.
    pub returned: Summary,
    /// Policy entropy.
    pub policy_entropy: Summary,
    /// Test contexts the entropy averages over, mean over trials.
    pub entropy_contexts: f64,
    /// Share of REPS's reward improvement (1 for REPS).
    pub kept_improvement: f64,
    /// Largest KL of any update over all trials.
    pub max_kl: f64,
    /// Share of all updates in which the covariance floor acted.
    pub floor_share: f64,
    /// Mean number of eigen-directions the floor raised per update.
    pub floor_directions: f64,
    /// How the dual solves ended, over all trials' updates.
    pub statuses: BTreeMap<String, usize>,
    /// Mean effective sample size of the weights over all updates.
    pub mean_ess: f64,
    /// Largest E_c KL(new ‖ old) of a fitted policy over all trials.
    pub max_policy_kl: f64,
}

/// One task's results.
#[derive(Debug, Clone, Serialize)]
pub struct TaskResults {
    /// Task name.
    pub task: String,
    /// The held-out test contexts.
    pub test_contexts: Vec<Vec<f64>>,
    /// The initial policy's mean reward on the test rollouts (the same in every trial).
    pub initial_reward: f64,
    /// The initial policy's per-context outcome entropy.
    pub initial_entropy: f64,
    /// The initial policy's share returned.
    pub initial_returned: f64,
    /// One row per setting.
    pub rows: Vec<SettingResult>,
    /// The claim check's verdict, one line.
    pub check: String,
    /// Whether the claim holds.
    pub passed: bool,
    /// Wall time of the task's runs in seconds.
    pub seconds: f64,
    #[serde(skip)]
    trials: Vec<Vec<TrialOutcome>>,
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

fn initial_policy<T: ContextualTask>(task: &T) -> Result<LinearGaussianPolicy, ExperimentError> {
    let var: Vec<f64> = task.initial_std().iter().map(|s| s * s).collect();
    let g = Gaussian::diagonal(task.initial_mean(), var)?;
    Ok(LinearGaussianPolicy::constant(
        g,
        task.context_region().lower.len(),
    )?)
}

struct Evaluation {
    between_spread: f64,
    within_spread: f64,
    mean_reward: f64,
    outcome_entropy: f64,
    entropy_contexts: usize,
    returned: f64,
    outcomes: Vec<Vec<Vec<f64>>>,
}

fn evaluate<T: ContextualTask>(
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
            let theta = cond.sample(&mut stream(
                seed,
                &[tags::EVALUATION, trial as u64, j as u64, s as u64],
            ));
            let r = task.rollout(
                &theta,
                c,
                derive_seed(
                    seed,
                    &[tags::EVALUATION_ROLLOUTS, trial as u64, j as u64, s as u64],
                ),
            )?;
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
    let (between_spread, within_spread) = spreads(&successes);
    Ok(Evaluation {
        between_spread,
        within_spread,
        mean_reward: total / count as f64,
        outcome_entropy: if used > 0 {
            entropy / used as f64
        } else {
            f64::NAN
        },
        entropy_contexts: used,
        returned: ok as f64 / count as f64,
        outcomes,
    })
}

/// The RMS distance of the test contexts' mean outcomes from their grand mean (how far
/// apart different contexts' outcomes lie), and the RMS distance of each outcome from its
/// context's mean (the spread within a context), over the successful rollouts of the
/// contexts the entropy averages over (a failure's outcome is a stand-in).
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

fn run_trial<T: ContextualTask>(
    task: &T,
    setting: Setting,
    trial: usize,
    seed: u64,
    iterations: usize,
    test_contexts: &[Vec<f64>],
) -> Result<TrialOutcome, ExperimentError> {
    let region = task.outcome_region();
    let region = BoxRegion::new(region.lower, region.upper)?;
    let policy = initial_policy(task)?;
    let alg_seed = derive_seed(seed, &[tags::ALGORITHM, trial as u64]);
    let mut alg: Box<dyn ContextualSearchAlgorithm> = match setting {
        Setting::Reps => Box::new(ContextualReps::new(
            policy,
            ContextualRepsConfig {
                epsilon: EPSILON,
                seed: alg_seed,
                ..ContextualRepsConfig::default()
            },
        )?),
        Setting::Empowered { beta } => Box::new(ContextualEmpoweredSkills::new(
            policy,
            region,
            ContextualEmpoweredConfig {
                epsilon: EPSILON,
                beta,
                seed: alg_seed,
                ..ContextualEmpoweredConfig::default()
            },
        )?),
    };
    let mut curve = Vec::with_capacity(iterations);
    let mut max_kl: f64 = 0.0;
    let mut max_policy_kl: f64 = 0.0;
    let mut floor_updates = 0;
    let mut floored_directions = 0;
    let mut statuses = BTreeMap::new();
    let mut ess = 0.0;
    for t in 0..iterations {
        let contexts = draw_contexts(
            task.context_region(),
            SAMPLES,
            seed,
            &[tags::TRAIN_CONTEXTS, trial as u64, t as u64],
        );
        let thetas = alg.ask(&contexts)?;
        let mut rewards = Vec::with_capacity(SAMPLES);
        let mut outcomes = Vec::with_capacity(SAMPLES);
        for (i, (theta, c)) in thetas.iter().zip(&contexts).enumerate() {
            let r = task.rollout(
                theta,
                c,
                derive_seed(
                    seed,
                    &[tags::TRAIN_ROLLOUTS, trial as u64, t as u64, i as u64],
                ),
            )?;
            rewards.push(r.reward);
            outcomes.push(r.outcome);
        }
        curve.push(rewards.iter().sum::<f64>() / SAMPLES as f64);
        let report = alg
            .tell(&ContextualBatch::with_outcomes(
                &contexts, &thetas, &rewards, &outcomes,
            ))
            .map_err(|cause| ExperimentError::Update {
                setting: setting.label(),
                trial,
                iteration: t,
                cause,
            })?;
        max_kl = max_kl.max(report.kl);
        max_policy_kl = max_policy_kl.max(report.gaussian_kl);
        floor_updates += usize::from(report.covariance_floor_applied);
        floored_directions += report.covariance_floor_directions;
        *statuses
            .entry(status_name(report.solver_status))
            .or_insert(0) += 1;
        ess += report.effective_sample_size.unwrap_or(f64::NAN);
    }
    let ev = evaluate(task, alg.policy(), test_contexts, seed, trial)?;
    Ok(TrialOutcome {
        curve,
        mean_reward: ev.mean_reward,
        outcome_entropy: ev.outcome_entropy,
        between_context_spread: ev.between_spread,
        within_context_spread: ev.within_spread,
        entropy_contexts: ev.entropy_contexts,
        returned: ev.returned,
        policy_entropy: alg.policy().entropy(),
        outcomes: ev.outcomes,
        max_kl,
        floor_updates,
        floored_directions,
        statuses,
        mean_ess: ess / iterations.max(1) as f64,
        max_policy_kl,
    })
}

fn status_name(s: empowered::SolverStatus) -> String {
    serde_json::to_value(s)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{s:?}"))
}

/// Runs every setting's trials on one task (jobs in parallel; each job's streams depend
/// only on the seed, the trial and the indices, so the results do not depend on threads).
pub fn run_task<T: ContextualTask>(
    task: &T,
    settings: &[Setting],
    trials: usize,
    iterations: usize,
    seed: u64,
) -> Result<TaskResults, ExperimentError> {
    let start = std::time::Instant::now();
    let test_contexts = draw_contexts(
        task.context_region(),
        TEST_CONTEXTS,
        seed,
        &[tags::TEST_CONTEXTS],
    );
    let initial = evaluate(task, &initial_policy(task)?, &test_contexts, seed, 0)?;
    let jobs: Vec<(usize, usize)> = (0..settings.len())
        .flat_map(|s| (0..trials).map(move |t| (s, t)))
        .collect();
    let outcomes: Vec<TrialOutcome> = jobs
        .par_iter()
        .map(|&(s, t)| run_trial(task, settings[s], t, seed, iterations, &test_contexts))
        .collect::<Result<_, _>>()?;
    let mut per_setting: Vec<Vec<TrialOutcome>> = vec![Vec::new(); settings.len()];
    for ((s, _), o) in jobs.iter().zip(outcomes) {
        per_setting[*s].push(o);
    }
    let stat = |v: &[TrialOutcome], f: fn(&TrialOutcome) -> f64| {
        Summary::of(&v.iter().map(f).collect::<Vec<_>>())
    };
    let reps_reward = settings
        .iter()
        .position(|s| *s == Setting::Reps)
        .map(|i| stat(&per_setting[i], |o| o.mean_reward).mean);
    let rows: Vec<SettingResult> = settings
        .iter()
        .zip(&per_setting)
        .map(|(s, v)| {
            let mean_reward = stat(v, |o| o.mean_reward);
            SettingResult {
                setting: *s,
                label: s.label(),
                mean_reward,
                outcome_entropy: stat(v, |o| o.outcome_entropy),
                between_context_spread: stat(v, |o| o.between_context_spread),
                within_context_spread: stat(v, |o| o.within_context_spread),
                returned: stat(v, |o| o.returned),
                policy_entropy: stat(v, |o| o.policy_entropy),
                entropy_contexts: v.iter().map(|o| o.entropy_contexts as f64).sum::<f64>()
                    / v.len().max(1) as f64,
                kept_improvement: reps_reward.map_or(f64::NAN, |r| {
                    (mean_reward.mean - initial.mean_reward) / (r - initial.mean_reward)
                }),
                max_kl: v.iter().map(|o| o.max_kl).fold(0.0, f64::max),
                floor_share: v.iter().map(|o| o.floor_updates).sum::<usize>() as f64
                    / (v.len() * iterations).max(1) as f64,
                floor_directions: v.iter().map(|o| o.floored_directions).sum::<usize>() as f64
                    / (v.len() * iterations).max(1) as f64,
                statuses: v.iter().fold(BTreeMap::new(), |mut acc, o| {
                    for (k, n) in &o.statuses {
                        *acc.entry(k.clone()).or_insert(0) += n;
                    }
                    acc
                }),
                mean_ess: v.iter().map(|o| o.mean_ess).sum::<f64>() / v.len().max(1) as f64,
                max_policy_kl: v.iter().map(|o| o.max_policy_kl).fold(0.0, f64::max),
            }
        })
        .collect();
    let (check, passed) = claim(&rows, trials);
    Ok(TaskResults {
        task: task.name().to_string(),
        test_contexts,
        initial_reward: initial.mean_reward,
        initial_entropy: initial.outcome_entropy,
        initial_returned: initial.returned,
        rows,
        check,
        passed,
        seconds: start.elapsed().as_secs_f64(),
        trials: per_setting,
    })
}

/// The claim of issue 12 on one task's rows (REPS first, then the three β in order).
fn claim(rows: &[SettingResult], trials: usize) -> (String, bool) {
    let Some(reps) = rows.iter().find(|r| r.setting == Setting::Reps) else {
        return ("no REPS row: the claim cannot be checked".into(), false);
    };
    let es: Vec<&SettingResult> = rows
        .iter()
        .filter(|r| matches!(r.setting, Setting::Empowered { .. }))
        .collect();
    let Some(mid) = es.get(es.len() / 2) else {
        return ("no Empowered Skills row".into(), false);
    };
    let diff = mid.outcome_entropy.mean - reps.outcome_entropy.mean;
    let se = mid.outcome_entropy.se.hypot(reps.outcome_entropy.se);
    if trials < 2 {
        return (
            format!("one trial has no standard error: the claim is not checked (entropy difference {diff:+.2} nats)"),
            false,
        );
    }
    let entropy_ok = diff > SIGNIFICANCE * se;
    let reward_ok = mid.kept_improvement >= KEPT_IMPROVEMENT;
    // The report's marks read ": yes" / ": NO", the wording of every other claim.
    let verdict = super::table_tennis::yes;
    (
        format!(
            "{} vs cREPS: per-context outcome entropy more than {SIGNIFICANCE} standard errors above: {} ({:+.2} nats, {:.1} standard errors); keeps ≥ {:.0} % of cREPS's reward improvement: {} ({:.1} %)",
            mid.label,
            verdict(entropy_ok),
            diff,
            diff / se,
            100.0 * KEPT_IMPROVEMENT,
            verdict(reward_ok),
            100.0 * mid.kept_improvement,
        ),
        entropy_ok && reward_ok,
    )
}

fn markdown(results: &[TaskResults], trials: usize, iterations: &[usize]) -> String {
    let mut s = String::from("# Contextual REPS vs contextual Empowered Skills\n\n");
    for (r, it) in results.iter().zip(iterations) {
        s += &format!(
            "## {}\n\n{trials} trials × {it} iterations × {SAMPLES} contexts; evaluated on {TEST_CONTEXTS} held-out contexts × {SAMPLES_PER_TEST_CONTEXT} samples. Reward, returned and policy entropy: mean ± sample std over trials; outcome entropy: mean ± standard error over trials. Initial policy: reward {:.3}, per-context outcome entropy {:.2}, returned {:.1} %.\n\n",
            r.task,
            r.initial_reward,
            r.initial_entropy,
            100.0 * r.initial_returned
        );
        s += "| setting | mean reward | per-context outcome entropy ± se (contexts) | returned | policy entropy | share of cREPS's reward gain | max KL | floor active |\n|---|---|---|---|---|---|---|---|\n";
        for row in &r.rows {
            s += &format!(
                "| {} | {} ± {} | {:.2} ± {:.2} ({:.1}) | {:.1} ± {:.1} % | {:.1} ± {:.1} | {:.1} % | {:.4} | {:.0} % |\n",
                row.label,
                sig(row.mean_reward.mean),
                sig(row.mean_reward.std),
                row.outcome_entropy.mean,
                row.outcome_entropy.se,
                row.entropy_contexts,
                100.0 * row.returned.mean,
                100.0 * row.returned.std,
                row.policy_entropy.mean,
                row.policy_entropy.std,
                100.0 * row.kept_improvement,
                row.max_kl,
                100.0 * row.floor_share
            );
        }
        s += &format!(
            "\nClaim: {}\n\nPer setting, over all updates of all trials:\n\n",
            r.check
        );
        for row in &r.rows {
            let total: usize = row.statuses.values().sum();
            let statuses: Vec<String> = row
                .statuses
                .iter()
                .map(|(k, n)| format!("{k} {:.0} %", 100.0 * *n as f64 / total.max(1) as f64))
                .collect();
            s += &format!(
                "- {}: outcomes of different test contexts {:.3} ± {:.3} apart (RMS from their grand mean), within a context {:.4} ± {:.4} (RMS over successful rollouts, outcome units); dual {}; covariance floor acted in {:.0} % of updates ({:.2} eigen-directions raised on average); effective sample size {:.1}; largest E_c KL of a fitted policy {:.3}\n",
                row.label,
                row.between_context_spread.mean,
                row.between_context_spread.std,
                row.within_context_spread.mean,
                row.within_context_spread.std,
                statuses.join(", "),
                100.0 * row.floor_share,
                row.floor_directions,
                row.mean_ess,
                row.max_policy_kl
            );
        }
        s += &format!("\nWall time of the task's runs: {:.1} s.\n\n", r.seconds);
    }
    s
}

/// Four significant digits for rewards of any scale.
fn sig(v: f64) -> String {
    if v.abs() >= 1000.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.3}")
    }
}

fn plot_error(e: empowered_plot::PlotError) -> ExperimentError {
    ExperimentError::Io(format!("figure: {e}"))
}

/// How many held-out contexts the outcome figures show.
const SHOWN_CONTEXTS: usize = 4;

fn outcome_figure(
    r: &TaskResults,
    title: &str,
    shapes: Vec<Shape>,
    targets: Option<Vec<[f64; 2]>>,
    stem: PathBuf,
) -> Result<PathBuf, ExperimentError> {
    let panels = r
        .rows
        .iter()
        .zip(&r.trials)
        .map(|(row, trials)| {
            let mut sets: Vec<PointSet> = trials[0]
                .outcomes
                .iter()
                .take(SHOWN_CONTEXTS)
                .enumerate()
                .map(|(j, os)| {
                    PointSet::new(
                        format!("test context {}", j + 1),
                        os.iter().map(|o| [o[0], o[1]]).collect(),
                    )
                    .with_color(empowered_plot::palette(j))
                })
                .collect();
            if let Some(t) = &targets {
                for (j, p) in t.iter().take(SHOWN_CONTEXTS).enumerate() {
                    sets.push(
                        PointSet::new(String::new(), vec![*p])
                            .with_color(empowered_plot::palette(j))
                            .with_marker(Marker::Square),
                    );
                }
            }
            ScatterPanel {
                title: row.label.clone(),
                sets,
                target: None,
                shapes: shapes.clone(),
            }
        })
        .collect();
    let fig = ScatterPanels::new(panels).with_title(title);
    Ok(scatter_panels(&fig, stem).map_err(plot_error)?.png)
}

fn curves_figure(results: &[TaskResults], stem: PathBuf) -> Result<PathBuf, ExperimentError> {
    let panels = results
        .iter()
        .map(|r| {
            let series = r
                .rows
                .iter()
                .zip(&r.trials)
                .map(|(row, trials)| {
                    let n = trials[0].curve.len();
                    let (mean, std): (Vec<f64>, Vec<f64>) = (0..n)
                        .map(|t| {
                            let s =
                                Summary::of(&trials.iter().map(|o| o.curve[t]).collect::<Vec<_>>());
                            (s.mean, s.std)
                        })
                        .unzip();
                    CurveSeries::new(row.label.clone(), mean).with_std(std)
                })
                .collect();
            let panel = CurvePanel::new(
                format!("{}: training reward", r.task),
                "mean reward of the batch",
                series,
            );
            if r.task.contains("reaching") {
                panel.symlog(1e3)
            } else {
                panel
            }
        })
        .collect();
    let fig = LearningCurves::new(panels)
        .with_title("Contextual learning curves (mean ± std over trials)");
    Ok(learning_curves(&fig, stem).map_err(plot_error)?.png)
}

/// The settings of one task: REPS and the three β.
pub fn settings(betas: &[f64; 3]) -> Vec<Setting> {
    std::iter::once(Setting::Reps)
        .chain(betas.iter().map(|&beta| Setting::Empowered { beta }))
        .collect()
}

/// Runs both tasks and writes `table_contextual.md`, `summary.json` and the figures into
/// `opts.out`. `opts.resume` and `opts.skip_baselines` do not apply (there are no
/// baselines, and a run takes minutes).
pub fn reproduce(opts: &ReproduceOptions) -> Result<ReproduceReport, ExperimentError> {
    let trials = opts.trials.unwrap_or(5);
    let it_reaching = opts.iterations.unwrap_or(75);
    let it_tt = opts.iterations.unwrap_or(100);
    if trials == 0 || opts.iterations == Some(0) {
        return Err(ExperimentError::Config(
            "trials and iterations must be at least 1".into(),
        ));
    }
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| ExperimentError::Io(format!("creating {}: {e}", opts.out.display())))?;
    let reaching = ContextualReaching::new(ContextualReachingConfig::default())?;
    let tt = ContextualTableTennis::new(table_tennis_config())?;
    if opts.progress {
        eprintln!(
            "contextual reaching: {} settings × {trials} trials × {it_reaching} iterations",
            4
        );
    }
    let r1 = run_task(
        &reaching,
        &settings(&super::reaching::BETAS),
        trials,
        it_reaching,
        opts.seed,
    )?;
    if opts.progress {
        eprintln!(
            "contextual table tennis: {} settings × {trials} trials × {it_tt} iterations",
            4
        );
    }
    let r2 = run_task(
        &tt,
        &settings(&super::table_tennis::BETAS),
        trials,
        it_tt,
        opts.seed,
    )?;
    let results = vec![r1, r2];
    let table = markdown(&results, trials, &[it_reaching, it_tt]);
    let out = &opts.out;
    write_atomic(&out.join("table_contextual.md"), table.as_bytes())?;
    let json = serde_json::to_vec_pretty(&results)
        .map_err(|e| ExperimentError::Io(format!("summary.json: {e}")))?;
    write_atomic(&out.join("summary.json"), &json)?;
    let mut figures = Vec::new();
    let targets: Vec<[f64; 2]> = results[0]
        .test_contexts
        .iter()
        .map(|c| [c[0], c[1]])
        .collect();
    figures.push(outcome_figure(
        &results[0],
        "Contextual reaching: middle-joint positions of 20 samples for 4 held-out targets (squares: the tip's targets; trial 1)",
        Vec::new(),
        Some(targets),
        out.join("fig_contextual_reaching_outcomes"),
    )?);
    let phys = &tt.task().config().physics;
    let (hx, hy) = (0.5 * phys.table_width, 0.5 * phys.table_length);
    let table_shapes = vec![
        Shape::Rect {
            min: [-hx, 0.0],
            max: [hx, hy],
            fill: Some(empowered_plot::Rgb(214, 228, 242)),
            stroke: Some(empowered_plot::Rgb(60, 70, 90)),
            width: 2,
        },
        Shape::Line {
            points: vec![
                [-hx - phys.net_overhang, 0.0],
                [hx + phys.net_overhang, 0.0],
            ],
            color: empowered_plot::Rgb(30, 30, 30),
            width: 3,
        },
    ];
    figures.push(outcome_figure(
        &results[1],
        "Contextual table tennis: landing points of the returned balls among 20 samples for 4 held-out incoming balls (trial 1)",
        table_shapes,
        None,
        out.join("fig_contextual_table_tennis_landings"),
    )?);
    figures.push(curves_figure(
        &results,
        out.join("fig_contextual_learning_curves"),
    )?);
    let checks = results
        .iter()
        .map(|r| format!("{}: {}", r.task, r.check))
        .collect();
    Ok(ReproduceReport {
        out: out.to_path_buf(),
        table,
        figures,
        resumed: 0,
        checks,
    })
}
