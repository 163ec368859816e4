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
//! policies and the claims; `<out>/summary.json` the claims and every setting's summary;
//! the figures are written beside them. How the gun noise, the reward, β and the
//! baselines' settings were chosen, with the sweeps behind them, is in
//! `docs/reproductions/table-tennis.md`.

mod claims;
mod details;
mod figures;

use empowered::QuadratureConfig;
use empowered_tasks::table_tennis::{
    OutcomeKind, RewardShape, TableTennisConfig, TableTennisTask, TableTennisTrace,
};

pub use claims::{FAR_ABOVE_REPS, REWARD_MARGIN};

use crate::config::{ExperimentConfig, SettingSpec, TaskSpec};
use crate::experiment::ExperimentResults;
use crate::reproduce::baselines;
use crate::reproduce::driver::{self, Part, Reproduction};
use crate::reproduce::table::ThesisTable;
use crate::reproduce::{ReproduceOptions, ReproduceReport};
use crate::spec::{AlgorithmSpec, EmpoweredSpec, RepsSpec};
use crate::ExperimentError;

/// The β values of our three Empowered Skills settings, standing in for the thesis's
/// 10 / 100 / 1000, matched by behaviour (`docs/reproductions/table-tennis.md`, "Ball-gun noise, the reward, and the choice of β").
pub const BETAS: [f64; 3] = [1.5, 2.5, 4.0];

pub use crate::reproduce::baselines::{MORE_EPSILON, MORE_GAMMA, MORE_H0};

/// The ball gun's velocity noise in the reproduction (m/s, standard deviation per
/// component): of {0.001, 0.003, 0.01, 0.03} m/s the level whose REPS landing-point
/// entropy lies closest to the thesis's −8.12 nats (the sweep is in
/// `docs/reproductions/table-tennis.md`).
pub const GUN_VELOCITY_NOISE: f64 = 0.003;

/// The reward offset c of the reproduction: `TASKS-SPEC.md`'s `min(1/(d + 0.05), 20)`,
/// i.e. 20·c/(d + c) with c = 0.05 m (`docs/reproductions/table-tennis.md`, "Ball-gun noise, the reward, and the choice of β").
pub const REWARD_OFFSET: f64 = 0.05;

/// The cap radius c (m) of the capped reward reading `20·min(1, c/d)`
/// (`empowered reproduce table-tennis --reward capped`): issue 19's 0.1 m, stated before
/// the reading's first run and not tuned after it (`docs/reproductions/table-tennis.md`,
/// "Reward-shape ablation").
pub const CAP_RADIUS: f64 = 0.1;

/// Quadrature grid points of the impact-speed experiment's outcome region [0, 12] m/s
/// (Empowered Skills only): 1.2 cm/s cells for speeds that spread by 1–5 cm/s
/// (`docs/reproductions/table-tennis.md`, "Impact-speed grid"). The landing-point
/// experiment keeps the default 64 × 64 grid.
pub const SPEED_GRID_POINTS: usize = 1024;

/// The target landing spreads (m, per coordinate) of the diversity-target settings of
/// experiment 1, fixed before any targeted run by the rule of `docs/diversity-target.md`
/// §6: the issue's values, kept because they lie between REPS's spread (6 mm) and the
/// largest the half-table box allows (half its width, 0.76 m).
pub const TARGET_STDS: [f64; 3] = [0.03, 0.06, 0.10];

/// CMA-ES's initial step size, in units of the task's initial standard deviations.
pub const CMAES_SIGMA0: f64 = 1.0;

/// The thesis's Table 5.2 (landing-point experiment): (policy entropy, outcome entropy,
/// average reward), each (mean, std) over five trials; no MORE row.
pub fn thesis_table() -> ThesisTable {
    ThesisTable {
        reps: Some([(-216.863, 1.591), (-8.119, 1.765), (18.124, 0.017)]),
        more: None,
        empowered: vec![
            [(-217.805, 1.463), (-3.705, 0.891), (17.694, 0.190)],
            [(-216.498, 2.951), (-2.898, 0.616), (17.412, 0.503)],
            [(-214.432, 2.184), (-1.654, 0.830), (10.536, 5.394)],
        ],
    }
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

/// The configuration of one experiment of section 5.2 with the thesis's settings: 5
/// trials of 100 iterations with 50 samples; REPS, Empowered Skills at [`BETAS`], and
/// MORE and CMA-ES unless `opts.skip_baselines`. The reward is the offset reading with
/// c = [`REWARD_OFFSET`].
pub fn experiment_config(opts: &ReproduceOptions, experiment: Experiment) -> ExperimentConfig {
    experiment_config_with_reward(opts, experiment, RewardShape::Offset)
}

/// [`experiment_config`] with the reward read as `reward`: the offset shape with
/// c = [`REWARD_OFFSET`], or the capped one with c = [`CAP_RADIUS`]. Only the task's
/// reward options and the name differ; the settings, and so every random stream, are the
/// same.
///
/// ```
/// use empowered_experiments::reproduce::table_tennis::{experiment_config_with_reward, Experiment};
/// use empowered_experiments::reproduce::ReproduceOptions;
/// use empowered_tasks::table_tennis::{RewardShape, TableTennisConfig};
/// let opts = ReproduceOptions::new("results/table-tennis-capped");
/// let c = experiment_config_with_reward(&opts, Experiment::LandingPoint, RewardShape::Capped);
/// let task: TableTennisConfig = c.task.options_as().unwrap();
/// assert_eq!((task.reward_shape, task.reward_cap_radius), (RewardShape::Capped, 0.1));
/// assert_eq!(c.name, "table-tennis-capped-landing-point");
/// ```
pub fn experiment_config_with_reward(
    opts: &ReproduceOptions,
    experiment: Experiment,
    reward: RewardShape,
) -> ExperimentConfig {
    let quadrature = match experiment {
        Experiment::LandingPoint => None,
        Experiment::ImpactSpeed => Some(QuadratureConfig {
            grid_points_per_dim: SPEED_GRID_POINTS,
            ..QuadratureConfig::default()
        }),
    };
    let mut settings = vec![SettingSpec::new(AlgorithmSpec::Reps(RepsSpec::default()))];
    settings.extend(BETAS.iter().map(|b| {
        SettingSpec::new(AlgorithmSpec::Empowered(EmpoweredSpec {
            quadrature,
            ..EmpoweredSpec::new(*b)
        }))
    }));
    if !opts.skip_baselines {
        settings.push(baselines::more());
        settings.push(baselines::cmaes(CMAES_SIGMA0));
    }
    // The target rows come last: a setting's streams derive from its index, so the
    // thesis's rows keep the numbers they had before the targets existed.
    if experiment == Experiment::LandingPoint {
        settings.extend(
            TARGET_STDS
                .iter()
                .map(|s| crate::reproduce::targets::target_setting(*s, 2, quadrature)),
        );
    }
    let mut options = toml::Table::new();
    if experiment == Experiment::ImpactSpeed {
        options.insert("outcome".into(), toml::Value::String("impact_speed".into()));
    }
    // The offset reading's options stay as they were, so that its configurations (and
    // their stores) are unchanged.
    let name = match reward {
        RewardShape::Offset => {
            options.insert("reward_offset".into(), toml::Value::Float(REWARD_OFFSET));
            format!("table-tennis-{}", experiment.folder())
        }
        RewardShape::Capped => {
            options.insert("reward_shape".into(), toml::Value::String("capped".into()));
            options.insert("reward_cap_radius".into(), toml::Value::Float(CAP_RADIUS));
            format!("table-tennis-capped-{}", experiment.folder())
        }
    };
    options.insert("lost_return".into(), toml::Value::String("miss".into()));
    let mut gun = toml::Table::new();
    gun.insert(
        "velocity_noise".into(),
        toml::Value::Float(GUN_VELOCITY_NOISE),
    );
    options.insert("ball_gun".into(), toml::Value::Table(gun));
    let options = Some(options);
    ExperimentConfig {
        name,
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
    let task_config: TableTennisConfig = config.task.options_as()?;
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

/// The reproduction of section 5.2 as data, for the given configurations of the two
/// experiments (in [`Experiment::ALL`]'s order).
pub fn reproduction(
    landing: ExperimentConfig,
    speed: ExperimentConfig,
) -> Reproduction<ExperimentResults<TableTennisTrace>> {
    Reproduction {
        name: "table-tennis",
        table_file: "table_5_2.md",
        experiments: vec![
            Part {
                folder: Experiment::LandingPoint.folder().into(),
                config: landing,
            },
            Part {
                folder: Experiment::ImpactSpeed.folder().into(),
                config: speed,
            },
        ],
        claims: |r| claims::claims(&r[0], &r[1]),
        tables: |r, c| details::tables(&r[0], &r[1], c),
        figures: |r, out| {
            let task = task_for(&r[0].config, Experiment::LandingPoint)?;
            let mut written = figures::robot_figure(&r[0], &task, out)?;
            written.extend(figures::landing_figures(&r[0], task.config(), out)?);
            written.extend(crate::reproduce::targets::target_figure(
                &r[0],
                "Diversity targets on table tennis: β and the landing-point entropy over the iterations",
                &out.join("fig_targets"),
            )?);
            written.extend(figures::speed_figures(&r[1], task.config(), out)?);
            Ok(written)
        },
    }
}

/// Runs both experiments of section 5.2 with the thesis's settings and writes
/// `table_5_2.md`, `summary.json` and Figures 5.4–5.9 (PNG and SVG) into `opts.out`.
pub fn reproduce(opts: &ReproduceOptions) -> Result<ReproduceReport, ExperimentError> {
    reproduce_with_reward(opts, RewardShape::Offset)
}

/// [`reproduce`] with the reward read as `reward` ([`experiment_config_with_reward`]):
/// `empowered reproduce table-tennis --reward capped`, the reward-shape ablation.
pub fn reproduce_with_reward(
    opts: &ReproduceOptions,
    reward: RewardShape,
) -> Result<ReproduceReport, ExperimentError> {
    let landing = experiment_config_with_reward(opts, Experiment::LandingPoint, reward);
    let speed = experiment_config_with_reward(opts, Experiment::ImpactSpeed, reward);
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
    task_for(landing, Experiment::LandingPoint)?;
    task_for(speed, Experiment::ImpactSpeed)?;
    driver::run(&reproduction(landing.clone(), speed.clone()), opts)
}

/// Indices of the fixed-β Empowered Skills settings, in their order in the configuration
/// (the diversity-target settings are [`crate::reproduce::targets`]'s).
pub(crate) fn empowered_indices(config: &ExperimentConfig) -> Vec<usize> {
    config
        .settings
        .iter()
        .enumerate()
        .filter(|(_, s)| {
            matches!(s.algorithm, AlgorithmSpec::Empowered(_)) && !s.algorithm.has_target()
        })
        .map(|(i, _)| i)
        .collect()
}

pub(crate) fn reps_index(config: &ExperimentConfig) -> Option<usize> {
    config
        .settings
        .iter()
        .position(|s| matches!(s.algorithm, AlgorithmSpec::Reps(_)))
}
