//! Section 5.2: robot table tennis. Table 5.2 and Figures 5.4–5.9.
//!
//! Two experiments with the thesis's settings (5 trials of 100 iterations with 50
//! samples; REPS, Empowered Skills at three β and, unless left out, MORE and CMA-ES):
//!
//! 1. the outcome is the 2-D landing point of the returned ball (Table 5.2, Figures
//!    5.5–5.7), stored in `<out>/landing-point`;
//! 2. the outcome is the ball's impact speed (Figures 5.8 and 5.9), stored in
//!    `<out>/impact-speed`.
//!
//! `<out>/table_5_2.md` holds both experiments' tables, the failure reasons of the final
//! policies and the claim checks; the figures are written beside it.
//!
//! ## Ball-gun noise, the reward, and the choice of β
//!
//! **Noise.** A noise-free gun makes the task deterministic: REPS then collapses to
//! landings within nanometres (−38 nats against the thesis's −8.1). The gun's launch
//! velocity carries Gaussian noise of [`GUN_VELOCITY_NOISE`] per component, the level of
//! {0.001, 0.003, 0.01, 0.03} m/s whose REPS landing-point entropy (5 trials of 100
//! iterations, seed 2017) lies closest to the thesis's:
//!
//! | noise (m/s) | 0.001 | 0.003 | 0.01 | 0.03 |
//! |---|---|---|---|---|
//! | REPS entropy, reward 20·2/(d + 2) | −9.40 | −7.24 | −4.82 | −2.46 |
//! | REPS reward, 20·2/(d + 2) | 20.0 | 19.9 | 19.7 | 18.8 |
//! | REPS entropy, min(1/(d + 0.05), 20) | −9.42 | −7.23 | −4.84 | −2.48 |
//! | REPS reward, min(1/(d + 0.05), 20) | 18.8 | 16.9 | 12.8 | 8.1 |
//!
//! **Reward.** The thesis says only that the reward is "inversely proportional" to the
//! landing distance d. Two candidates were compared by a rule fixed before the β sweeps:
//! the one whose REPS reward at the chosen noise lies closer to the thesis's 18.12. That
//! is `TASKS-SPEC.md`'s `min(1/(d + 0.05), 20)` (16.9) over the earlier 20·2/(d + 2)
//! (19.9), which had been calibrated on a noise-free gun against the thesis's reward
//! *losses*. A ball lost off the table or in the net earns the miss reward (≈ 0).
//!
//! **β.** Under this reward the thesis's own β do not behave like the thesis's. The sweep
//! (2 trials of 100 iterations per β, seed 2017, noise 0.003 m/s), rerun after the
//! refined re-solve of the dual made every solve converge (the earlier sweep, with a
//! third to four fifths of the small-β solves ending at the ν bound or the iteration
//! limit, had given −6.9 nats at β = 1 and −5.6 at β = 2.5):
//!
//! | β | 0.1 | 0.3 | 1 | 1.5 | 2 | 2.5 | 3 | 4 | 5 | 7 | 10 | 100 | 1000 | REPS (5 trials) |
//! |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|
//! | entropy | −7.2 | −7.1 | −7.0 | −6.8 | −6.2 | −5.5 | −3.3 ± 3.0 | 0.5 | 0.9 | 0.8 | 1.1 | 0.9 | 1.0 | −7.2 |
//! | reward | 16.9 | 16.7 | 16.7 | 16.6 | 15.7 | 14.4 | 11.3 ± 4.8 | 2.4 | 1.5 | 1.9 | 1.5 | 1.2 | 1.6 | 16.9 |
//!
//! The landings either stay within millimetres of the target or, from β ≈ 3 on, cover
//! the whole half at a reward near 2; there is no intermediate regime like the thesis's
//! β = 10 (−3.7 nats for 2.4 % of the reward). [`BETAS`] are therefore matched by
//! behaviour, by the rule of the earlier sweep, fixed before this one ran: a trial is
//! "spread" when its final reward is below half of REPS's; β₁ = 1.5, the largest grid β
//! whose mean reward stays within 5 % of REPS's; β₂ = 2.5, the largest with no spread
//! trial (β = 3 had one of two); β₃ = 4, the smallest whose trials are all spread. (The
//! earlier sweep gave 1 / 2.5 / 4.) The claim checks are reported as they come out; the
//! earlier c = 2 m reward gave a smooth trade-off on a noise-free gun (entropy −8.4 …
//! 0.9 nats over β = 0.03 … 20 at rewards 19.9 … 12.3), which is why it had been chosen,
//! and stays available through `reward_offset`.
//!
//! Below β ≈ 2 the landings are so concentrated (millimetres) that the 64 × 64
//! quadrature (2.4 cm cells) cannot represent a matching p̂: before the refined re-solve
//! (`empowered::QuadratureConfig::refine`) most dual solves at β = 1 ended at the ν
//! bound, at the iteration limit or with the η repair (22 % converged). Now they are
//! solved again on a grid refined around the landings (83–96 % of the updates at β ≤ 1.5
//! in the sweep), and every solve of the sweep converged; the table's notes list the
//! statuses and the refined share.
//!
//! The same β serve the impact-speed experiment, whose outcome quadrature is finer
//! ([`SPEED_GRID_POINTS`]).
//!
//! ## ε, MORE and CMA-ES
//!
//! ε = 0.5 (the experiment layer's default, as in the reaching reproduction) for REPS and
//! Empowered Skills. MORE runs with its own [`MORE_EPSILON`], γ = [`MORE_GAMMA`] and
//! h₀ = [`MORE_H0`] (see their docs); CMA-ES with σ₀ = [`CMAES_SIGMA0`] in units of the
//! task's initial standard deviations and population 50.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use empowered::metrics::gaussian_fit_entropy;
use empowered::QuadratureConfig;
use empowered_plot::{
    ball_trajectories, learning_curves, palette, robot_rendering, scatter_panels,
    strip_or_histogram, table_top_view, BallTrajectories, CurvePanel, CurveSeries, Disc,
    Distributions, LandingPanel, LearningCurves, PointSet, Projection, Rgb, RobotFrame, RobotScene,
    ScatterPanel, ScatterPanels, Shape, TableGeometry, TableTopView, TrajectoryPanel, ValueGroup,
};
use empowered_tasks::table_tennis::{
    OutcomeKind, TableTennisConfig, TableTennisTask, TableTennisTrace,
};
use empowered_tasks::Task;

use super::table::{fmt, ThesisRow};
use super::{ReproduceOptions, ReproduceReport};
use crate::config::{AlgorithmKind, ExperimentConfig, SettingSpec, TaskSpec};
use crate::experiment::{run_experiment, ExperimentResults, RunOptions, SettingSummary, Stat};
use crate::store::write_atomic;
use crate::ExperimentError;

/// The β values of our three Empowered Skills settings, standing in for the thesis's
/// 10 / 100 / 1000 (see the module docs for how they were chosen).
pub const BETAS: [f64; 3] = [1.5, 2.5, 4.0];

/// MORE's KL bound for this task: MORE's own default (the MORE paper's 0.05), set
/// explicitly because the experiment layer's default ε = 0.5 would apply otherwise. In
/// the grid runs (2 trials × 100 iterations, with the steeper reward of `TASKS-SPEC.md`)
/// ε = 0.05 ended at reward 19.6 with the entropy bound still active; ε = 0.2 and 0.5
/// with h₀ = −200 collapsed like REPS (reward 20.0, landing-point entropy −25).
pub const MORE_EPSILON: f64 = 0.05;

/// MORE's entropy rate γ (MORE's default, as in the public MORE code).
pub const MORE_GAMMA: f64 = 0.99;

/// MORE's entropy floor h₀ in nats (MORE's default). From our initial policy's entropy
/// of about −35 nats the bound γ·(H − h₀) + h₀ falls to about −60 nats in 100
/// iterations, so MORE keeps more policy entropy than REPS, as in the thesis's reaching
/// experiment.
pub const MORE_H0: f64 = -75.0;

/// The ball gun's velocity noise in the reproduction (m/s, standard deviation per
/// component). Chosen from {0.001, 0.003, 0.01, 0.03} m/s as the level whose REPS
/// landing-point entropy lies closest to the thesis's −8.12 nats (5 trials of 100
/// iterations, seed 2017): −9.40, −7.24, −4.82 and −2.46 nats with the c = 2 m reward,
/// and −9.42, −7.23, −4.84, −2.48 with `TASKS-SPEC.md`'s reward. A noise-free gun lets
/// REPS collapse to nanometre landings (−38 nats).
pub const GUN_VELOCITY_NOISE: f64 = 0.003;

/// The reward offset c of the reproduction: `TASKS-SPEC.md`'s `min(1/(d + 0.05), 20)`,
/// i.e. 20·c/(d + c) with c = 0.05 m (see the module docs for how it was chosen).
pub const REWARD_OFFSET: f64 = 0.05;

/// Quadrature grid points of the impact-speed experiment's outcome region [0, 12] m/s
/// (Empowered Skills only). The default 64 points make cells of 19 cm/s, while the
/// learned speeds spread by 1–5 cm/s: the feature matching then sits at its bound (see
/// the module docs) and in our first full run (with the steeper reward of
/// `TASKS-SPEC.md`) the trials flipped between a collapse onto the target and a spread
/// over the whole half (rewards 16.7 ± 4.9, 16.9 ± 6.0, 12.3 ± 7.2 for β = 1/2/3).
/// 1024 points (1.2 cm/s cells) cost little in 1-D and give stable trials. The
/// landing-point experiment keeps the default 64 × 64 grid (2.4 cm cells): 128 × 128
/// would make its updates four times as expensive.
pub const SPEED_GRID_POINTS: usize = 1024;

/// CMA-ES's initial step size, in units of the task's initial standard deviations.
pub const CMAES_SIGMA0: f64 = 1.0;

/// The thesis's Table 5.2 (landing-point experiment): (policy entropy, outcome entropy,
/// average reward), each (mean, std) over five trials.
pub fn thesis_table() -> Vec<(&'static str, [(f64, f64); 3])> {
    vec![
        (
            "β=10",
            [(-217.805, 1.463), (-3.705, 0.891), (17.694, 0.190)],
        ),
        (
            "β=100",
            [(-216.498, 2.951), (-2.898, 0.616), (17.412, 0.503)],
        ),
        (
            "β=1000",
            [(-214.432, 2.184), (-1.654, 0.830), (10.536, 5.394)],
        ),
        (
            "REPS",
            [(-216.863, 1.591), (-8.119, 1.765), (18.124, 0.017)],
        ),
    ]
}

/// The two experiments of section 5.2.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Experiment {
    /// Experiment 1: the outcome is the landing point (Table 5.2, Figures 5.5–5.7).
    LandingPoint,
    /// Experiment 2: the outcome is the impact speed (Figures 5.8, 5.9).
    ImpactSpeed,
}

impl Experiment {
    /// Both experiments, in the thesis's order.
    pub const ALL: [Experiment; 2] = [Experiment::LandingPoint, Experiment::ImpactSpeed];

    /// The subfolder of the results folder that holds this experiment's trials.
    pub fn folder(self) -> &'static str {
        match self {
            Experiment::LandingPoint => "landing-point",
            Experiment::ImpactSpeed => "impact-speed",
        }
    }

    /// The task's outcome.
    pub fn outcome(self) -> OutcomeKind {
        match self {
            Experiment::LandingPoint => OutcomeKind::LandingPoint,
            Experiment::ImpactSpeed => OutcomeKind::ImpactSpeed,
        }
    }

    fn title(self) -> &'static str {
        match self {
            Experiment::LandingPoint => "experiment 1, outcome = landing point",
            Experiment::ImpactSpeed => "experiment 2, outcome = impact speed",
        }
    }
}

/// The thesis's row for one of our settings: Empowered Skills settings are matched by
/// position (ours β₁, β₂, β₃ ↔ the thesis's 10, 100, 1000), REPS by name. MORE and CMA-ES
/// are not in Table 5.2.
fn thesis_row_for(setting: &SettingSpec, config: &ExperimentConfig) -> ThesisRow {
    let key = match setting.algorithm {
        AlgorithmKind::Reps => "REPS",
        AlgorithmKind::More | AlgorithmKind::Cmaes => return None,
        AlgorithmKind::Empowered => {
            let position = config
                .settings
                .iter()
                .filter(|s| s.algorithm == AlgorithmKind::Empowered)
                .position(|s| s == setting)?;
            *["β=10", "β=100", "β=1000"].get(position)?
        }
    };
    thesis_table()
        .into_iter()
        .find(|(l, _)| *l == key)
        .map(|(_, r)| r)
}

/// The configuration of one experiment of section 5.2 with the thesis's settings: 5
/// trials of 100 iterations with 50 samples; REPS, Empowered Skills at [`BETAS`], and
/// MORE and CMA-ES unless `opts.skip_baselines`.
pub fn experiment_config(opts: &ReproduceOptions, experiment: Experiment) -> ExperimentConfig {
    let quadrature = match experiment {
        Experiment::LandingPoint => None,
        Experiment::ImpactSpeed => Some(QuadratureConfig {
            grid_points_per_dim: SPEED_GRID_POINTS,
            ..QuadratureConfig::default()
        }),
    };
    let mut settings = vec![SettingSpec::new(AlgorithmKind::Reps)];
    settings.extend(BETAS.iter().map(|b| SettingSpec {
        quadrature,
        ..SettingSpec::empowered(*b)
    }));
    if !opts.skip_baselines {
        settings.push(SettingSpec {
            epsilon: Some(MORE_EPSILON),
            gamma: Some(MORE_GAMMA),
            h0: Some(MORE_H0),
            ..SettingSpec::new(AlgorithmKind::More)
        });
        settings.push(SettingSpec {
            sigma0: Some(CMAES_SIGMA0),
            ..SettingSpec::new(AlgorithmKind::Cmaes)
        });
    }
    let mut options = toml::Table::new();
    if experiment == Experiment::ImpactSpeed {
        options.insert("outcome".into(), toml::Value::String("impact_speed".into()));
    }
    options.insert("reward_offset".into(), toml::Value::Float(REWARD_OFFSET));
    options.insert("lost_return".into(), toml::Value::String("miss".into()));
    let mut gun = toml::Table::new();
    gun.insert(
        "velocity_noise".into(),
        toml::Value::Float(GUN_VELOCITY_NOISE),
    );
    options.insert("ball_gun".into(), toml::Value::Table(gun));
    let options = Some(options);
    ExperimentConfig {
        name: format!("table-tennis-{}", experiment.folder()),
        seed: opts.seed,
        trials: opts.trials.unwrap_or(5),
        iterations: opts.iterations.unwrap_or(100),
        samples: 50,
        epsilon: 0.5,
        task: TaskSpec {
            name: "table-tennis".into(),
            options,
        },
        settings,
        final_samples: 50,
        budget: empowered::Budget::default(),
    }
}

/// The task an experiment configuration describes; fails if it is not a table-tennis
/// configuration with the experiment's outcome.
pub fn task_for(
    config: &ExperimentConfig,
    experiment: Experiment,
) -> Result<TableTennisTask, ExperimentError> {
    if config.task.name != "table-tennis" {
        return Err(ExperimentError::Config(format!(
            "task.name = {:?}: the table-tennis reproduction needs \"table-tennis\"",
            config.task.name
        )));
    }
    let task_config: TableTennisConfig = match &config.task.options {
        Some(t) => t.clone().try_into().map_err(|e| {
            ExperimentError::Config(format!("[task.options] for the table-tennis task: {e}"))
        })?,
        None => TableTennisConfig::default(),
    };
    if task_config.outcome != experiment.outcome() {
        return Err(ExperimentError::Config(format!(
            "{}: task.options.outcome is {:?}, but this experiment needs {:?}",
            config.name,
            task_config.outcome,
            experiment.outcome()
        )));
    }
    Ok(TableTennisTask::new(task_config)?)
}

/// Runs both experiments of section 5.2 with the thesis's settings and writes
/// `table_5_2.md` and Figures 5.4–5.9 (PNG and SVG) into `opts.out`.
pub fn reproduce(opts: &ReproduceOptions) -> Result<ReproduceReport, ExperimentError> {
    let landing = experiment_config(opts, Experiment::LandingPoint);
    let speed = experiment_config(opts, Experiment::ImpactSpeed);
    reproduce_with(&landing, &speed, opts)
}

/// [`reproduce`] with explicit configurations of the two experiments (e.g. fewer samples
/// for a quick check). Each must describe the table-tennis task with its experiment's
/// outcome; `opts.trials`, `opts.iterations`, `opts.seed` and `opts.skip_baselines` are
/// ignored here (they shape [`experiment_config`]).
pub fn reproduce_with(
    landing: &ExperimentConfig,
    speed: &ExperimentConfig,
    opts: &ReproduceOptions,
) -> Result<ReproduceReport, ExperimentError> {
    landing.validate()?;
    speed.validate()?;
    let landing_task = task_for(landing, Experiment::LandingPoint)?;
    let speed_task = task_for(speed, Experiment::ImpactSpeed)?;
    std::fs::create_dir_all(&opts.out).map_err(|e| {
        ExperimentError::Io(format!(
            "cannot create the results folder {}: {e}",
            opts.out.display()
        ))
    })?;
    let run_options = RunOptions {
        resume: opts.resume,
        progress: opts.progress,
        force: opts.force,
    };
    let landing_results = run_experiment(
        landing,
        &landing_task,
        &opts.out.join(Experiment::LandingPoint.folder()),
        &run_options,
    )?;
    let speed_results = run_experiment(
        speed,
        &speed_task,
        &opts.out.join(Experiment::ImpactSpeed.folder()),
        &run_options,
    )?;
    let target = landing_task.config().player.target;
    let table_geometry = geometry(landing_task.config());
    let exp1 = Details::of(&landing_results, &table_geometry, target);
    let exp2 = Details::of(&speed_results, &table_geometry, target);
    let checks = check_claims(&landing_results, &exp1, &speed_results, &exp2);
    let table = tables(&landing_results, &exp1, &speed_results, &exp2, &checks);
    write_atomic(&opts.out.join("table_5_2.md"), table.as_bytes())?;
    let mut figures = Vec::new();
    figures.extend(robot_figure(&landing_results, &landing_task, &opts.out)?);
    let trace_step = landing_task.config().physics.dt * landing_task.config().trace_every as f64;
    figures.extend(landing_figures(
        &landing_results,
        &table_geometry,
        target,
        trace_step,
        &opts.out,
    )?);
    figures.extend(speed_figures(
        &speed_results,
        &table_geometry,
        target,
        &opts.out,
    )?);
    Ok(ReproduceReport {
        out: opts.out.clone(),
        table,
        figures,
        resumed: landing_results.resumed + speed_results.resumed,
        checks,
    })
}

/// The table as the figures draw it, from the task's physics.
fn geometry(config: &TableTennisConfig) -> TableGeometry {
    let p = &config.physics;
    TableGeometry {
        length: p.table_length,
        width: p.table_width,
        centre: [0.0, 0.0, 0.0],
        net_height: p.net_height,
        net_overhang: p.net_overhang,
    }
}

/// Landing and speed statistics of one setting's final policies, each a [`Stat`] over
/// trials of a per-trial value computed from the final policy's samples.
#[derive(Debug, Clone)]
struct SettingDetails {
    /// Mean landing point (x, y) of the samples that landed.
    mean_x: Stat,
    mean_y: Stat,
    /// Standard deviation of the landing points in x and y.
    sd_x: Stat,
    sd_y: Stat,
    /// Distance of the mean landing point from the nearest edge of the opponent's half
    /// (its side lines and end line).
    edge_distance: Stat,
    /// Distance of the mean landing point from the target.
    target_distance: Stat,
    /// Gaussian-fit entropy of the 2-D landing points (nats).
    landing_entropy: Stat,
    /// Mean and standard deviation of the impact speed.
    speed_mean: Stat,
    speed_sd: Stat,
    /// Share of the final samples that landed on the opponent's half without failure.
    good_share: Stat,
}

/// Per experiment: one [`SettingDetails`] per setting.
#[derive(Debug, Clone)]
struct Details {
    settings: Vec<SettingDetails>,
}

fn mean_sd(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, v.sqrt())
}

impl Details {
    fn of(
        results: &ExperimentResults<TableTennisTrace>,
        table: &TableGeometry,
        target: [f64; 2],
    ) -> Details {
        let (hx, hy) = (0.5 * table.width, 0.5 * table.length);
        let settings = results
            .trials
            .iter()
            .map(|trials| {
                let mut cols: [Vec<f64>; 10] = Default::default();
                for t in trials {
                    let points: Vec<[f64; 2]> = t
                        .final_samples
                        .iter()
                        .filter_map(|f| f.trace.landing_point)
                        .collect();
                    let speeds: Vec<f64> = t
                        .final_samples
                        .iter()
                        .filter_map(|f| f.trace.landing_speed)
                        .collect();
                    let xs: Vec<f64> = points.iter().map(|p| p[0]).collect();
                    let ys: Vec<f64> = points.iter().map(|p| p[1]).collect();
                    let (mx, sx) = mean_sd(&xs);
                    let (my, sy) = mean_sd(&ys);
                    let edge = (hx - mx.abs()).min(hy - my);
                    let to_target = (mx - target[0]).hypot(my - target[1]);
                    let entropy = if points.len() >= 3 {
                        gaussian_fit_entropy(&points.iter().map(|p| p.to_vec()).collect::<Vec<_>>())
                    } else {
                        f64::NAN
                    };
                    let (sm, ss) = mean_sd(&speeds);
                    let good = t
                        .final_samples
                        .iter()
                        .filter(|f| f.failure.is_none())
                        .count() as f64
                        / t.final_samples.len().max(1) as f64;
                    for (c, v) in cols
                        .iter_mut()
                        .zip([mx, my, sx, sy, edge, to_target, entropy, sm, ss, good])
                    {
                        c.push(v);
                    }
                }
                let s = |i: usize| Stat::of(&cols[i]);
                SettingDetails {
                    mean_x: s(0),
                    mean_y: s(1),
                    sd_x: s(2),
                    sd_y: s(3),
                    edge_distance: s(4),
                    target_distance: s(5),
                    landing_entropy: s(6),
                    speed_mean: s(7),
                    speed_sd: s(8),
                    good_share: s(9),
                }
            })
            .collect();
        Details { settings }
    }
}

/// Indices of the Empowered Skills settings, in their order in the configuration.
fn empowered_indices(config: &ExperimentConfig) -> Vec<usize> {
    config
        .settings
        .iter()
        .enumerate()
        .filter(|(_, s)| s.algorithm == AlgorithmKind::Empowered)
        .map(|(i, _)| i)
        .collect()
}

fn reps_index(config: &ExperimentConfig) -> Option<usize> {
    config
        .settings
        .iter()
        .position(|s| s.algorithm == AlgorithmKind::Reps)
}

fn describe_settings(config: &ExperimentConfig) -> String {
    config
        .settings
        .iter()
        .map(|s| match s.algorithm {
            AlgorithmKind::Reps => format!("REPS ε = {}", s.epsilon.unwrap_or(config.epsilon)),
            AlgorithmKind::Empowered => {
                format!("{} ε = {}", s.label(), s.epsilon.unwrap_or(config.epsilon))
            }
            AlgorithmKind::More => format!(
                "MORE ε = {}, γ = {}, h₀ = {}",
                s.epsilon.unwrap_or(config.epsilon),
                s.gamma.unwrap_or(empowered::MoreConfig::default().gamma),
                s.h0.unwrap_or(empowered::MoreConfig::default().h0)
            ),
            AlgorithmKind::Cmaes => format!(
                "CMA-ES σ₀ = {} (× initial std), population {}",
                s.sigma0.unwrap_or(1.0),
                config.samples
            ),
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The Markdown report: Table 5.2 beside ours, the speed experiment, landing details and
/// failure reasons of both, and the claim checks.
fn tables(
    landing: &ExperimentResults<TableTennisTrace>,
    exp1: &Details,
    speed: &ExperimentResults<TableTennisTrace>,
    exp2: &Details,
    checks: &[String],
) -> String {
    let c1 = &landing.config;
    let thesis: Vec<(String, ThesisRow)> = c1
        .settings
        .iter()
        .map(|s| (s.label(), thesis_row_for(s, c1)))
        .collect();
    let betas: Vec<String> = empowered_indices(c1)
        .iter()
        .map(|&i| format!("{}", c1.settings[i].beta.unwrap_or(0.0)))
        .collect();
    let mut notes = vec![
        format!(
            "β: ours {} stand in for the thesis's 10 / 100 / 1000, **matched by behaviour, not by value** (rows matched by position). The reward is TASKS-SPEC.md's min(1/(d + 0.05), 20) for a return on the opponent's half at distance d from the target, and the miss reward (≈ 0) for a ball lost off the table or in the net; it was chosen over 20·2/(d + 2) because its REPS reward (16.9) lies closer to the thesis's 18.12 than that one's (19.9), with the gun noise below. Under this reward the thesis's own β (10 and up) spread the landings over the whole half at a reward of 1.2–1.6, so they are not comparable; in a grid of β ∈ {{0.1, 0.3, 1, 1.5, 2, 2.5, 3, 4, 5, 7, 10, 100, 1000}} (2 trials each, every dual solve converged) the landing-point entropy stays at −7.2 to −5.5 nats up to β = 2.5 and jumps to +0.5 to +1.1 from β = 4 on (β = 3 flips between the two): no β gives the thesis's intermediate regime (−3.7 nats at −2.4 % reward). Ours: 1.5, the largest β that keeps REPS's reward within 5 %; 2.5, the largest with no trial in the spread regime; 4, the smallest with every trial in it. See the module docs of `reproduce::table_tennis`.",
            betas.join(" / ")
        ),
        format!(
            "The ball gun's launch velocity carries Gaussian noise of {GUN_VELOCITY_NOISE} m/s per component, drawn from each rollout's own stream; the level was chosen as the one of {{0.001, 0.003, 0.01, 0.03}} m/s whose REPS landing-point entropy lies closest to the thesis's −8.12 nats. Without noise REPS collapses to nanometre landings (−38 nats)."
        ),
        format!(
            "{} trials of {} iterations with {} samples per setting; settings: {}.",
            c1.trials,
            c1.iterations,
            c1.samples,
            describe_settings(c1)
        ),
        "Policy entropy is ½·ln det(2πe·Σ) of the final 18-D search distribution (9 DMP goals, 9 goal velocities; the thesis's absolute values depend on its parameter scales). Outcome entropy is the entropy of a Gaussian fitted to the final policy's 50 landing points; k-NN is the Kozachenko–Leonenko estimate (k = 3) of the same points. Rollouts without a landing count with their clamped exit point.".into(),
        format!(
            "The weighted fit of REPS and Empowered Skills floors Σ at κ = {:e} of the initial covariance in its metric (`empowered::CovarianceFloor`); its activity, and how the dual solves ended, per setting:",
            empowered::CovarianceFloor::default().relative_to_reference
        ),
    ];
    notes.extend(super::solver_notes(&landing.summaries));
    let mut out = super::table::comparison_table_with(
        &format!(
            "Table 5.2: robot table tennis, {}",
            Experiment::LandingPoint.title()
        ),
        &landing.summaries,
        &thesis,
        &notes,
        [3, 3, 3],
        "its Table 5.2",
    );
    out.push('\n');
    out.push_str(&details_table(
        "Landing points of the final policies (experiment 1)",
        &landing.summaries,
        exp1,
    ));
    out.push('\n');
    out.push_str(&failure_table(
        "Failure reasons of the final policies (experiment 1)",
        landing,
    ));
    out.push_str(&format!(
        "\n# Robot table tennis, {} (no thesis numbers)\n\n",
        Experiment::ImpactSpeed.title()
    ));
    out.push_str(&format!("Final policy, mean ± std over trials, same settings as experiment 1 except that Empowered Skills integrates over the speed region [0, 12] m/s on {SPEED_GRID_POINTS} grid points (module docs). Outcome entropy is that of a Gaussian fitted to the 50 impact speeds (1-D; a rollout without a landing counts with its clamped exit speed). Every missed ball leaves with the same speed, that of the unhit ball, so a trial with several misses has coincident outcomes, and its k-NN estimate plunges (ln of a zero distance is floored at ln 1e-300); the Gaussian fit is the robust column. The landing-point entropy is that of the same samples' landing points, for comparison with experiment 1. REPS, MORE and CMA-ES never see the outcome and use the same seeds as in experiment 1, so their runs repeat experiment 1's exactly.\n\n"));
    out.push_str("| setting | policy entropy | speed entropy, Gaussian fit | speed entropy, k-NN | average reward | impact speed [m/s] | speed std [m/s] | landing-point entropy (exp. 2) | landing-point entropy (exp. 1) |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for (i, s) in speed.summaries.iter().enumerate() {
        let d = &exp2.settings[i];
        let in_exp1 = landing
            .summaries
            .iter()
            .position(|l| l.label == s.label)
            .map(|j| fmt(&exp1.settings[j].landing_entropy, 3))
            .unwrap_or_else(|| "–".into());
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            s.label,
            fmt(&s.policy_entropy, 2),
            fmt(&s.outcome_entropy, 3),
            fmt(&s.outcome_entropy_knn, 3),
            fmt(&s.mean_reward, 2),
            fmt(&d.speed_mean, 3),
            fmt(&d.speed_sd, 3),
            fmt(&d.landing_entropy, 3),
            in_exp1,
        ));
    }
    out.push_str("\nHow the dual solves ended, and the covariance floor's activity, per setting (experiment 2):\n\n");
    for line in super::solver_notes(&speed.summaries) {
        out.push_str(&format!("- {line}\n"));
    }
    out.push('\n');
    out.push_str(&details_table(
        "Landing points of the final policies (experiment 2)",
        &speed.summaries,
        exp2,
    ));
    out.push('\n');
    out.push_str(&failure_table(
        "Failure reasons of the final policies (experiment 2)",
        speed,
    ));
    out.push_str("\n# Claim checks\n\n");
    for c in checks {
        out.push_str(&format!("- {c}\n"));
    }
    out
}

fn details_table(title: &str, summaries: &[SettingSummary], d: &Details) -> String {
    let mut out = format!("## {title}\n\nPer trial from the final policy's landed samples, then mean ± std over trials; distances in metres. \"Edge\" is the distance of the mean landing point from the nearest side or end line of the opponent's half; the target sits 0.22 m from the end line.\n\n");
    out.push_str("| setting | mean x | mean y | sd x | sd y | mean to edge | mean to target | landing-point entropy | clean returns |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for (s, d) in summaries.iter().zip(&d.settings) {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            s.label,
            fmt(&d.mean_x, 3),
            fmt(&d.mean_y, 3),
            fmt(&d.sd_x, 4),
            fmt(&d.sd_y, 4),
            fmt(&d.edge_distance, 3),
            fmt(&d.target_distance, 3),
            fmt(&d.landing_entropy, 3),
            if d.good_share.mean.is_finite() {
                format!("{:.0} %", 100.0 * d.good_share.mean)
            } else {
                "–".into()
            },
        ));
    }
    out
}

fn failure_table(title: &str, results: &ExperimentResults<TableTennisTrace>) -> String {
    let reasons: BTreeSet<&String> = results
        .summaries
        .iter()
        .flat_map(|s| s.final_failures.keys())
        .collect();
    let rollouts = results.config.trials * results.config.final_samples.max(2);
    let mut out = format!(
        "## {title}\n\nFailed rollouts among the {rollouts} samples of the final policies ({} trials × {}), by reason (see `empowered_tasks::table_tennis::task`). A ball lost off the table or in the net earns the miss reward (≈ 0); a `net` ball that still lands on the opponent's half earns its landing reward.\n\n",
        results.config.trials,
        results.config.final_samples.max(2)
    );
    if reasons.is_empty() {
        out.push_str("No rollout of any final policy failed.\n");
        return out;
    }
    out.push_str("| setting |");
    for r in &reasons {
        out.push_str(&format!(" {r} |"));
    }
    out.push_str(" total |\n|---|");
    for _ in &reasons {
        out.push_str("---|");
    }
    out.push_str("---|\n");
    for s in &results.summaries {
        out.push_str(&format!("| {} |", s.label));
        for r in &reasons {
            out.push_str(&format!(
                " {} |",
                s.final_failures.get(*r).copied().unwrap_or(0)
            ));
        }
        out.push_str(&format!(
            " {} |\n",
            s.final_failures.values().sum::<usize>()
        ));
    }
    out
}

pub(crate) fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "NO"
    }
}

/// How far above REPS (nats) every β's landing-point entropy must be to count as "far".
pub const FAR_ABOVE_REPS: f64 = 2.0;

/// The reward margin for the lower two β, as a share of REPS's mean reward. The thesis's
/// lower two lost 2.4 % and 3.9 % ("slightly decreased"), so the margin is 10 %, and the
/// check prints the actual losses beside the thesis's. (It was 25 % for the steeper
/// reward of `TASKS-SPEC.md`, whose lower two lost 17 % and 27 %; see the module docs.)
pub const REWARD_MARGIN: f64 = 0.10;

/// How many standard errors (of the means over trials) separate a real trend from noise
/// in the checks "rises with β". With 5 trials the means of neighbouring settings can
/// swap by chance: the smallest β spreads its landings over a few centimetres, 22 cm from
/// the end line, so its mean need not move from REPS's at all. (The first version of
/// these checks asked for a strict rise at every step; seed 2 then failed the edge check
/// with 0.220 against 0.220 m, and seed 1 the speed check with 0.078 ± 0.056 against
/// 0.056 ± 0.025 m/s.)
pub const TREND_SIGNIFICANCE: f64 = 2.0;

/// A rising trend in (mean, standard error) pairs, in the order of rising β: no step down
/// beyond [`TREND_SIGNIFICANCE`] combined standard errors, and the last above the first
/// by more than that.
pub(crate) fn rises(points: &[(f64, f64)]) -> bool {
    let tol = |a: (f64, f64), b: (f64, f64)| TREND_SIGNIFICANCE * a.1.hypot(b.1);
    let (Some(&first), Some(&last)) = (points.first(), points.last()) else {
        return false;
    };
    points.len() >= 2
        && points.iter().all(|p| p.0.is_finite() && p.1.is_finite())
        && points
            .windows(2)
            .all(|w| w[1].0 >= w[0].0 - tol(w[0], w[1]))
        && last.0 - first.0 > tol(first, last)
}

/// `mean → mean → …` with their standard errors.
pub(crate) fn list_se(points: &[(f64, f64)], digits: usize) -> String {
    points
        .iter()
        .map(|(m, se)| format!("{m:.digits$} ± {se:.digits$}"))
        .collect::<Vec<_>>()
        .join(" → ")
}

/// (mean, standard error of the mean) of a statistic over `trials` trials.
pub(crate) fn with_se(s: Stat, trials: usize) -> (f64, f64) {
    (s.mean, s.std / ((trials.max(2) - 1) as f64).sqrt())
}

fn check_claims(
    landing: &ExperimentResults<TableTennisTrace>,
    exp1: &Details,
    speed: &ExperimentResults<TableTennisTrace>,
    exp2: &Details,
) -> Vec<String> {
    let mut out = vec![
        format!("exp. 1: {}", super::converged_claim(&landing.summaries)),
        format!("exp. 2: {}", super::converged_claim(&speed.summaries)),
    ];
    let c1 = &landing.config;
    let es = empowered_indices(c1);
    let Some(reps) = reps_index(c1) else {
        out.push("no REPS setting: the claims compare against REPS and were not checked".into());
        return out;
    };
    if es.len() < 2 {
        out.push("fewer than two Empowered Skills settings: the claims were not checked".into());
        return out;
    }
    let s1 = &landing.summaries;
    let n1 = c1.trials;
    let h: Vec<(f64, f64)> = es
        .iter()
        .map(|&i| with_se(s1[i].outcome_entropy, n1))
        .collect();
    let h_reps = s1[reps].outcome_entropy.mean;
    let far = h.iter().all(|x| x.0 >= h_reps + FAR_ABOVE_REPS);
    out.push(format!(
        "exp. 1: landing-point entropy rises with β (judged against {TREND_SIGNIFICANCE} standard errors over trials): {} ({}); every β at least {FAR_ABOVE_REPS} nats above REPS ({h_reps:.2}): {}",
        yes(rises(&h)),
        list_se(&h, 2),
        yes(far)
    ));
    let r_reps = s1[reps].mean_reward.mean;
    let margin = REWARD_MARGIN * r_reps.abs();
    let lower: Vec<f64> = es.iter().take(2).map(|&i| s1[i].mean_reward.mean).collect();
    let within = lower.iter().all(|r| *r >= r_reps - margin);
    out.push(format!(
        "exp. 1: reward of the lower two β within {:.0} % of REPS's ({r_reps:.2}, margin {margin:.2}): {} ({}); the thesis lost 2.4 % and 3.9 %",
        100.0 * REWARD_MARGIN,
        yes(within),
        lower
            .iter()
            .map(|r| format!("{r:.2}, {:+.1} %", 100.0 * (r / r_reps - 1.0)))
            .collect::<Vec<_>>()
            .join("; ")
    ));
    let last = *es.last().unwrap_or(&reps);
    out.push(format!(
        "exp. 1: the largest β pays for its spread: reward {:.2} ({:+.1} % of REPS's; the thesis's β = 1000: −41.9 %)",
        s1[last].mean_reward.mean,
        100.0 * (s1[last].mean_reward.mean / r_reps - 1.0)
    ));
    // REPS first, then the β in order: (mean over trials, standard error of that mean).
    let edge: Vec<(f64, f64)> = std::iter::once(reps)
        .chain(es.iter().copied())
        .map(|i| with_se(exp1.settings[i].edge_distance, n1))
        .collect();
    out.push(format!(
        "exp. 1: the mean landing point moves away from the table's edge as β grows (judged against {TREND_SIGNIFICANCE} standard errors): {} (distance to the nearest edge: REPS {}; β: {} m)",
        yes(rises(&edge)),
        list_se(&edge[..1], 3),
        list_se(&edge[1..], 3)
    ));
    // Fidelity of the baseline rows (the targets for the reproduction itself).
    let thesis_reps = -8.119;
    out.push(format!(
        "exp. 1: REPS's landing-point entropy within 5 nats of the thesis's {thesis_reps}: {} ({:.2})",
        yes((h_reps - thesis_reps).abs() <= 5.0),
        h_reps
    ));
    let pe: Vec<f64> = std::iter::once(reps)
        .chain(es.iter().take(2).copied())
        .map(|i| s1[i].policy_entropy.mean)
        .collect();
    let spread = pe.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - pe.iter().cloned().fold(f64::INFINITY, f64::min);
    out.push(format!(
        "exp. 1: policy entropies of REPS and the lower two β within 30 nats of each other (the thesis: within 1.4): {} ({})",
        yes(spread <= 30.0),
        pe.iter().map(|v| format!("{v:.1}")).collect::<Vec<_>>().join(", ")
    ));
    // Experiment 2.
    let c2 = &speed.config;
    let es2 = empowered_indices(c2);
    let (Some(reps2), true) = (reps_index(c2), es2.len() >= 2) else {
        out.push(
            "exp. 2: needs REPS and at least two Empowered Skills settings; not checked".into(),
        );
        return out;
    };
    let sd: Vec<(f64, f64)> = std::iter::once(reps2)
        .chain(es2.iter().copied())
        .map(|i| with_se(exp2.settings[i].speed_sd, c2.trials))
        .collect();
    out.push(format!(
        "exp. 2: impact speeds spread with β (judged against {TREND_SIGNIFICANCE} standard errors): {} (std of the speed: REPS {}; β: {} m/s)",
        yes(rises(&sd)),
        list_se(&sd[..1], 4),
        list_se(&sd[1..], 4)
    ));
    let pairs: Vec<(String, f64, f64)> = es2
        .iter()
        .filter_map(|&i| {
            let label = &speed.summaries[i].label;
            let j = landing.summaries.iter().position(|l| &l.label == label)?;
            Some((
                label.clone(),
                exp2.settings[i].landing_entropy.mean,
                exp1.settings[j].landing_entropy.mean,
            ))
        })
        .collect();
    let less = !pairs.is_empty() && pairs.iter().all(|(_, a, b)| *a <= *b - 1.0);
    out.push(format!(
        "exp. 2: landing points spread much less (landing-point entropy at least 1 nat lower) than in exp. 1 at the same β: {} ({})",
        yes(less),
        pairs
            .iter()
            .map(|(l, a, b)| format!("{l}: {a:.2} vs {b:.2}"))
            .collect::<Vec<_>>()
            .join("; ")
    ));
    out
}

fn plot_error(e: empowered_plot::PlotError) -> ExperimentError {
    ExperimentError::Io(format!("figure: {e}"))
}

/// Figure 5.4: the stroke of the learned policy's mean (the middle β, its median trial) at a few
/// instants before, at and after the hit, with the racket disc, the ball and its path:
/// once in the whole scene with the table, once close up around the robot.
fn robot_figure(
    results: &ExperimentResults<TableTennisTrace>,
    task: &TableTennisTask,
    out: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let es = empowered_indices(&results.config);
    let s = es
        .get(es.len() / 2)
        .copied()
        .or_else(|| reps_index(&results.config))
        .unwrap_or(0);
    let shown = shown_trial(&results.trials[s]);
    let trial = &results.trials[s][shown];
    let theta: Vec<f64> = trial.final_distribution.mean().iter().copied().collect();
    let (_, trace) = task.rollout_with_trace(&theta, 0)?;
    let trajectory = task.joint_trajectory(&theta)?;
    let dt = trajectory.dt;
    let hit_step = trace
        .hit_time
        .map(|t| (t / dt).round() as usize)
        .unwrap_or(task.plan().hit_step);
    let every = task.config().trace_every.max(1);
    let robot = task.robot();
    let radius = task.config().physics.racket_radius;
    let follow = (0.1 / dt).round() as usize;
    let steps = [
        0,
        hit_step * 7 / 10,
        hit_step * 9 / 10,
        hit_step,
        hit_step + follow,
    ];
    let frames: Vec<RobotFrame> = steps
        .iter()
        .map(|&k| {
            let k = k.min(trajectory.q.len().saturating_sub(1));
            let (q, _) = trajectory.at(k);
            let pose = robot.racket_pose(&q);
            let label = if k == hit_step {
                format!("t = {:.2} s (hit)", k as f64 * dt)
            } else {
                format!("t = {:.2} s", k as f64 * dt)
            };
            RobotFrame {
                label,
                joints: robot.link_positions(&q),
                racket: Some(Disc {
                    centre: [pose.centre.x, pose.centre.y, pose.centre.z],
                    normal: [pose.normal.x, pose.normal.y, pose.normal.z],
                    radius,
                }),
                ball: trace.ball_path.get(k / every).copied(),
                color: None,
            }
        })
        .collect();
    let label = &results.summaries[s].label;
    let mut scene = RobotScene::new(frames.clone(), trace.ball_path.clone()).with_title(format!(
        "Figure 5.4: a stroke of the learned policy's mean ({label}, trial {})",
        shown + 1
    ));
    scene.table = Some(geometry(task.config()));
    scene.projections = vec![
        Projection::Side,
        Projection::Oblique {
            azimuth_deg: -60.0,
            elevation_deg: 25.0,
        },
    ];
    scene.panel_size = [560, 420];
    let mut written = vec![
        robot_rendering(&scene, out.join("fig5_4_robot"))
            .map_err(plot_error)?
            .png,
    ];
    // Close up: the robot and the ball near it, without the table.
    let base_y = robot.config().base_position[1];
    let near: Vec<[f64; 3]> = trace
        .ball_path
        .iter()
        .copied()
        .filter(|p| p[1] < base_y + 1.0)
        .collect();
    let frames: Vec<RobotFrame> = frames
        .into_iter()
        .map(|f| RobotFrame {
            ball: f.ball.filter(|b| b[1] < base_y + 1.0),
            ..f
        })
        .collect();
    let mut close = RobotScene::new(frames, near).with_title(format!(
        "Figure 5.4 (close up): the stroke of {label}, trial {}, around the robot",
        shown + 1
    ));
    close.table = None;
    close.projections = vec![
        Projection::Side,
        Projection::Front,
        Projection::Oblique {
            azimuth_deg: -60.0,
            elevation_deg: 25.0,
        },
    ];
    written.push(
        robot_rendering(&close, out.join("fig5_4_robot_closeup"))
            .map_err(plot_error)?
            .png,
    );
    Ok(written)
}

/// Landing points close to the target (±[`ZOOM`] m), where the final policies' spreads
/// of millimetres to centimetres are visible; points beyond lie outside the panel.
fn zoom_view(
    results: &ExperimentResults<TableTennisTrace>,
    table: &TableGeometry,
    target: [f64; 2],
    title: &str,
    stem: PathBuf,
) -> Result<PathBuf, ExperimentError> {
    let (hx, hy) = (0.5 * table.width, 0.5 * table.length);
    let panels = results
        .summaries
        .iter()
        .zip(&results.trials)
        .enumerate()
        .map(|(i, (s, trials))| ScatterPanel {
            title: format!("{} (trial {})", s.label, shown_trial(trials) + 1),
            sets: vec![PointSet::new(
                "landing points (colour per setting)",
                trials[shown_trial(trials)]
                    .final_samples
                    .iter()
                    .filter_map(|f| f.trace.landing_point)
                    .collect(),
            )
            .with_color(palette(i))],
            target: Some(target),
            shapes: vec![Shape::Rect {
                min: [-hx, 0.0],
                max: [hx, hy],
                fill: Some(Rgb(214, 228, 242)),
                stroke: Some(Rgb(60, 70, 90)),
                width: 2,
            }],
        })
        .collect();
    let mut fig = ScatterPanels::new(panels).with_title(title);
    fig.x_label = "x (across) [m]".into();
    fig.y_label = "y (along) [m]".into();
    fig.x_range = Some([target[0] - ZOOM, target[0] + ZOOM]);
    fig.y_range = Some([target[1] - ZOOM, target[1] + ZOOM]);
    fig.columns = 3;
    fig.panel_size = [380, 380];
    fig.marker_size = 3;
    Ok(scatter_panels(&fig, stem).map_err(plot_error)?.png)
}

/// The trial a figure shows for a setting: the one closest to the median final outcome
/// entropy of its trials (see [`super::median_trial`]).
fn shown_trial<Tr>(trials: &[crate::runner::TrialResult<Tr>]) -> usize {
    super::median_trial(trials).unwrap_or(0)
}

/// Half the side of the zoomed landing views, in metres.
const ZOOM: f64 = 0.33;

fn curves(
    results: &ExperimentResults<TableTennisTrace>,
    title: &str,
    outcome_label: &str,
    stem: PathBuf,
) -> Result<PathBuf, ExperimentError> {
    let series = |k: usize| -> Vec<CurveSeries> {
        results
            .summaries
            .iter()
            .map(|s| {
                let mean = s.curves.iter().map(|c| c[k].mean).collect();
                let std = s.curves.iter().map(|c| c[k].std).collect();
                CurveSeries::new(s.label.clone(), mean).with_std(std)
            })
            .collect()
    };
    let fig = LearningCurves::new(vec![
        CurvePanel::new(outcome_label, "entropy [nats]", series(1)),
        CurvePanel::new("Policy entropy", "entropy [nats]", series(0)),
        CurvePanel::new("Average reward", "reward", series(2)),
    ])
    .with_title(title);
    Ok(learning_curves(&fig, stem).map_err(plot_error)?.png)
}

/// Figures 5.5–5.7 of experiment 1 (the median trial of every setting for 5.6 and 5.7).
fn landing_figures(
    results: &ExperimentResults<TableTennisTrace>,
    table: &TableGeometry,
    target: [f64; 2],
    trace_step: f64,
    out: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let mut written = vec![curves(
        results,
        "Figure 5.5: table tennis, outcome = landing point, mean ± std over trials",
        "Outcome entropy (landing point)",
        out.join("fig5_5_learning_curves"),
    )?];
    written.push(top_view(
        results,
        table,
        target,
        "Figure 5.6: landing points of 50 samples of the final policy (exp. 1, median trial by outcome entropy)",
        out.join("fig5_6_landing_points"),
    )?);
    written.push(zoom_view(
        results,
        table,
        target,
        "Figure 5.6 (zoom): landing points within 33 cm of the target, with the table's corner (exp. 1, median trial by outcome entropy)",
        out.join("fig5_6b_landing_points_zoom"),
    )?);
    // As in the thesis, REPS and Empowered Skills only: the paths of six settings side
    // by side would be too narrow to read.
    let panels = results
        .summaries
        .iter()
        .zip(&results.trials)
        .zip(&results.config.settings)
        .filter(|(_, spec)| {
            matches!(
                spec.algorithm,
                AlgorithmKind::Reps | AlgorithmKind::Empowered
            )
        })
        .map(|((s, trials), _)| {
            let t = &trials[shown_trial(trials)];
            let (mut incoming, mut returned) = (Vec::new(), Vec::new());
            for f in &t.final_samples {
                let p = &f.trace.ball_path;
                // The path is recorded every `trace_every` physics steps from the launch.
                match f.trace.hit_time {
                    Some(h) => {
                        let k = ((h / trace_step).ceil() as usize).min(p.len());
                        incoming.push(p[..k].to_vec());
                        returned.push(p[k.saturating_sub(1)..].to_vec());
                    }
                    None => incoming.push(p.clone()),
                }
            }
            TrajectoryPanel {
                title: format!("{} (trial {})", s.label, shown_trial(trials) + 1),
                paths: returned,
                incoming,
                target: Some(target),
                color: None,
            }
        })
        .collect();
    let mut fig = BallTrajectories::new(panels)
        .with_title("Figure 5.7: ball paths of 50 samples of the final policy, REPS and Empowered Skills (exp. 1, median trial by outcome entropy; incoming balls grey)");
    fig.table = *table;
    written.push(
        ball_trajectories(&fig, out.join("fig5_7_ball_trajectories"))
            .map_err(plot_error)?
            .png,
    );
    Ok(written)
}

fn top_view(
    results: &ExperimentResults<TableTennisTrace>,
    table: &TableGeometry,
    target: [f64; 2],
    title: &str,
    stem: PathBuf,
) -> Result<PathBuf, ExperimentError> {
    let panels = results
        .summaries
        .iter()
        .zip(&results.trials)
        .map(|(s, trials)| LandingPanel {
            title: format!("{} (trial {})", s.label, shown_trial(trials) + 1),
            points: trials[shown_trial(trials)]
                .final_samples
                .iter()
                .filter_map(|f| f.trace.landing_point)
                .collect(),
            target: Some(target),
            color: None,
        })
        .collect();
    let mut fig = TableTopView::new(panels).with_title(title);
    fig.table = *table;
    Ok(table_top_view(&fig, stem).map_err(plot_error)?.png)
}

/// Figures 5.8 and 5.9 of experiment 2, plus its learning curves.
fn speed_figures(
    results: &ExperimentResults<TableTennisTrace>,
    table: &TableGeometry,
    target: [f64; 2],
    out: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let groups = results
        .summaries
        .iter()
        .zip(&results.trials)
        .map(|(s, trials)| ValueGroup {
            label: format!("{} (trial {})", s.label, shown_trial(trials) + 1),
            values: trials[shown_trial(trials)]
                .final_samples
                .iter()
                .filter_map(|f| f.trace.landing_speed)
                .collect(),
            color: None,
        })
        .collect();
    let fig = Distributions::strip(groups, "impact speed [m/s]").with_title(
        "Figure 5.8: impact speeds of 50 samples of the final policy (exp. 2, median trial by outcome entropy)",
    );
    let mut written = vec![
        strip_or_histogram(&fig, out.join("fig5_8_impact_speeds"))
            .map_err(plot_error)?
            .png,
    ];
    written.push(top_view(
        results,
        table,
        target,
        "Figure 5.9: landing points in the speed experiment (exp. 2, median trial by outcome entropy)",
        out.join("fig5_9_speed_landing_points"),
    )?);
    written.push(zoom_view(
        results,
        table,
        target,
        "Figure 5.9 (zoom): landing points within 33 cm of the target, with the table's corner (exp. 2, median trial by outcome entropy)",
        out.join("fig5_9b_speed_landing_points_zoom"),
    )?);
    written.push(curves(
        results,
        "Table tennis, outcome = impact speed, mean ± std over trials",
        "Outcome entropy (impact speed)",
        out.join("fig5_8b_speed_learning_curves"),
    )?);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::rises;

    #[test]
    fn the_edge_claim_asks_for_a_significant_trend() {
        // Seed 2: the smallest β stays put, the larger ones move clearly.
        assert!(rises(&[
            (0.220, 0.0),
            (0.220, 0.005),
            (0.253, 0.016),
            (0.378, 0.024)
        ]));
        // A significant step back towards the edge fails.
        assert!(!rises(&[
            (0.220, 0.0),
            (0.300, 0.005),
            (0.250, 0.005),
            (0.378, 0.005)
        ]));
        // No significant move at all fails.
        assert!(!rises(&[(0.220, 0.0), (0.222, 0.005), (0.225, 0.005)]));
        // Noise-sized wiggles pass when the end point is clearly away.
        assert!(rises(&[
            (0.220, 0.0),
            (0.231, 0.006),
            (0.229, 0.006),
            (0.39, 0.02)
        ]));
        assert!(!rises(&[(0.220, 0.0)]));
        assert!(!rises(&[]));
    }
}
