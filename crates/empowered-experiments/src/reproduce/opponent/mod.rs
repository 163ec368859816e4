//! `empowered reproduce opponent`: skills against an opponent who learns where the
//! returns land (docs/opponent.md).
//!
//! The thesis motivates diversity with an adversary ("the lack of diversity renders the
//! behavior predictable and hence easy to counter for the opponent") but never measures
//! it. Here: the table-tennis landing-point experiment (REPS and Empowered Skills at the
//! reproduction's β, 5 trials × 100 iterations × 50 samples) trains the skills; each
//! trial's final policies are a skill library (`skills.json`); then every row plays
//! [`matches::RALLIES`] rallies against a naive and a best-responding opponent
//! (`empowered_tasks::table_tennis::opponent`): one skill always, the library with a
//! uniform pick, EXP3.S learning from the points (`empowered::selector`), and the minimax
//! mixed strategy computed offline from the skills' landings.

pub mod matches;

mod figures;

use std::path::Path;

use empowered_tasks::table_tennis::opponent::{OpponentConfig, OpponentKind};
use empowered_tasks::table_tennis::TableTennisTrace;
use rayon::prelude::*;
use serde::Serialize;

use self::matches::{Match, Pick};
use super::claim::{markdown_list, Claim};
use super::driver::{self, Experiment, Part, Reproduction};
use super::table_tennis::{self as tt, task_for, Experiment as TtExperiment};
use super::{ReproduceOptions, ReproduceReport};
use crate::experiment::{run_experiment, ExperimentResults, RunOptions};
use crate::{ExperimentConfig, ExperimentError};
use empowered::skills::SkillLibrary;

/// Landing samples per skill for the minimax game's payoffs.
pub const MINIMAX_SAMPLES: usize = 400;

/// The opponents: both with the default reach (0.3 m) and memory (20 landings).
pub fn opponents() -> [OpponentConfig; 2] {
    [OpponentKind::Naive, OpponentKind::BestResponse].map(|kind| OpponentConfig {
        kind,
        ..OpponentConfig::default()
    })
}

/// The skills' training and the matches of every trial.
#[derive(Debug, Clone, Serialize)]
pub struct OpponentResults {
    /// The table-tennis experiment that trained the skills.
    #[serde(skip)]
    pub training: ExperimentResults<TableTennisTrace>,
    /// The libraries, one per trial.
    pub libraries: Vec<SkillLibrary>,
    /// The minimax strategy of each trial's library and its value bounds.
    pub minimax: Vec<(Vec<f64>, f64, f64)>,
    /// Every match: trial-major, then row, then opponent.
    pub matches: Vec<Match>,
    /// The row labels, in order.
    pub rows: Vec<String>,
}

impl OpponentResults {
    /// The matches of `row` against `kind`, one per trial.
    pub fn of(&self, row: &str, kind: OpponentKind) -> Vec<&Match> {
        self.matches
            .iter()
            .filter(|m| m.row == row && m.opponent == kind)
            .collect()
    }
}

impl Experiment for OpponentResults {
    fn check(config: &ExperimentConfig) -> Result<(), ExperimentError> {
        task_for(config, TtExperiment::LandingPoint).map(|_| ())
    }

    fn run(c: &ExperimentConfig, out: &Path, o: &RunOptions) -> Result<Self, ExperimentError> {
        let task = task_for(c, TtExperiment::LandingPoint)?;
        let training = run_experiment(c, &task, out, o)?;
        let libraries = (0..c.trials)
            .map(|t| matches::library(&training, t))
            .collect::<Result<Vec<_>, _>>()?;
        let reach = OpponentConfig::default().reach;
        let minimax = libraries
            .iter()
            .enumerate()
            .map(|(t, lib)| {
                matches::minimax(
                    &task,
                    lib,
                    reach,
                    MINIMAX_SAMPLES,
                    training.trials[0][t].seed,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let k = c.settings.len();
        let mut picks: Vec<(String, Pick)> = training
            .summaries
            .iter()
            .enumerate()
            .map(|(i, s)| (s.label.clone(), Pick::Fixed(i)))
            .collect();
        picks.push(("library, uniform".into(), Pick::Uniform));
        picks.push(("library, EXP3.S".into(), Pick::Selector));
        picks.push(("library, minimax".into(), Pick::Minimax));
        let jobs: Vec<(usize, usize, OpponentConfig)> = (0..c.trials)
            .flat_map(|t| (0..picks.len()).flat_map(move |r| opponents().map(|o| (t, r, o))))
            .collect();
        let played = jobs
            .par_iter()
            .map(|&(t, r, o)| {
                let (label, pick) = &picks[r];
                matches::play(
                    &task,
                    &libraries[t],
                    *pick,
                    &minimax[t].0,
                    o,
                    label,
                    t,
                    c.seed,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        for (t, lib) in libraries.iter().enumerate() {
            lib.save(&out.join(format!("skills-trial-{}.json", t + 1)))
                .map_err(|e| ExperimentError::Io(e.to_string()))?;
        }
        if let Some(first) = libraries.first() {
            first
                .save(&out.join("skills.json"))
                .map_err(|e| ExperimentError::Io(e.to_string()))?;
        }
        debug_assert_eq!(played.len(), c.trials * (k + 3) * 2);
        Ok(OpponentResults {
            training,
            libraries,
            minimax,
            matches: played,
            rows: picks.into_iter().map(|(l, _)| l).collect(),
        })
    }

    fn resumed(&self) -> usize {
        self.training.resumed
    }

    fn summary(&self) -> Result<serde_json::Value, ExperimentError> {
        serde_json::to_value(table_rows(self)).map_err(|e| ExperimentError::Io(e.to_string()))
    }
}

/// One row of the table: a row's numbers against one opponent, over the trials.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The row's label.
    pub row: String,
    /// The opponent.
    pub opponent: OpponentKind,
    /// Win rate: mean and standard error over the trials.
    pub win_rate: (f64, f64),
    /// Share of clean returns onto the half.
    pub return_rate: f64,
    /// The task's mean reward.
    pub mean_reward: f64,
    /// k-NN entropy of the clean landings (mean over trials with enough of them).
    pub landing_entropy: f64,
}

/// Every row against both opponents.
pub fn table_rows(r: &OpponentResults) -> Vec<Row> {
    let mut rows = Vec::new();
    for o in opponents() {
        for label in &r.rows {
            let ms = r.of(label, o.kind);
            let n = ms.len().max(1) as f64;
            let wins: Vec<f64> = ms.iter().map(|m| m.win_rate()).collect();
            let mean = wins.iter().sum::<f64>() / n;
            let var = wins.iter().map(|w| (w - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
            let h: Vec<f64> = ms
                .iter()
                .map(|m| m.landing_entropy)
                .filter(|h| h.is_finite())
                .collect();
            rows.push(Row {
                row: label.clone(),
                opponent: o.kind,
                win_rate: (mean, (var / n).sqrt()),
                return_rate: ms
                    .iter()
                    .map(|m| m.returned as f64 / m.won.len().max(1) as f64)
                    .sum::<f64>()
                    / n,
                mean_reward: ms.iter().map(|m| m.mean_reward).sum::<f64>() / n,
                landing_entropy: if h.is_empty() {
                    f64::NAN
                } else {
                    h.iter().sum::<f64>() / h.len() as f64
                },
            });
        }
    }
    rows
}

fn row<'a>(rows: &'a [Row], label: &str, kind: OpponentKind) -> &'a Row {
    rows.iter()
        .find(|r| r.row == label && r.opponent == kind)
        .expect("every row plays both opponents")
}

/// The claims: the thesis's motivating one against the best-responding opponent, and
/// the selector against a uniform pick.
pub fn claims(results: &[OpponentResults]) -> Vec<Claim> {
    let r = &results[0];
    let rows = table_rows(r);
    let es = tt::empowered_indices(&r.training.config);
    let reps = tt::reps_index(&r.training.config).unwrap_or(0);
    let (reps_label, es_label) = (
        &r.rows[reps],
        &r.rows[es.get(es.len() / 2).copied().unwrap_or(0)],
    );
    let best = OpponentKind::BestResponse;
    let (a, b) = (row(&rows, es_label, best), row(&rows, reps_label, best));
    let gap = a.win_rate.0 - b.win_rate.0;
    let se = a.win_rate.1.hypot(b.win_rate.1);
    let (sel, uni) = (
        row(&rows, "library, EXP3.S", best),
        row(&rows, "library, uniform", best),
    );
    vec![
        Claim::new(
            "opponent.diverse-wins-more",
            format!(
                "diverse skills win more points against an opponent who learns: {es_label} \
                 wins more points than {reps_label} against the best-responding opponent, by \
                 more than 2 standard errors"
            ),
        )
        .thesis("motivated, never measured")
        .ours(format!(
            "{:.1} % vs {:.1} % ({:+.1} points, {:.1} se)",
            100.0 * a.win_rate.0,
            100.0 * b.win_rate.0,
            100.0 * gap,
            gap / se.max(1e-12)
        ))
        .number("empowered", a.win_rate.0)
        .number("reps", b.win_rate.0)
        .number("se", se)
        .holds(gap > 2.0 * se),
        Claim::new(
            "opponent.selector-at-least-uniform",
            "EXP3.S over the library wins at least as many points as a uniform pick against \
             the best-responding opponent (within 2 standard errors or above)",
        )
        .ours(format!(
            "{:.1} % vs {:.1} %",
            100.0 * sel.win_rate.0,
            100.0 * uni.win_rate.0
        ))
        .number("selector", sel.win_rate.0)
        .number("uniform", uni.win_rate.0)
        .holds(sel.win_rate.0 + 2.0 * sel.win_rate.1.hypot(uni.win_rate.1) >= uni.win_rate.0),
    ]
}

/// The table: win rate, return rate, reward and landing entropy per row and opponent.
pub fn tables(results: &[OpponentResults], claims: &[Claim]) -> String {
    let r = &results[0];
    let o = OpponentConfig::default();
    let mut t = format!(
        "# Skills against an opponent who learns\n\n{} trials of the table-tennis landing \
         experiment train the skills; each trial's final policies are its library. {} \
         rallies per match; the opponent remembers the last {} landings and reaches {} m. \
         Win rate: mean ± standard error over the trials.\n",
        r.libraries.len(),
        matches::RALLIES,
        o.memory,
        o.reach
    );
    let rows = table_rows(r);
    for kind in [OpponentKind::Naive, OpponentKind::BestResponse] {
        t.push_str(&format!(
            "\n## Against the {} opponent\n\n| row | win rate | returned | mean reward | landing entropy (k-NN, nats) |\n|---|---|---|---|---|\n",
            if kind == OpponentKind::Naive { "naive" } else { "best-responding" }
        ));
        for x in rows.iter().filter(|x| x.opponent == kind) {
            t.push_str(&format!(
                "| {} | {:.1} ± {:.1} % | {:.1} % | {:.2} | {:.2} |\n",
                x.row,
                100.0 * x.win_rate.0,
                100.0 * x.win_rate.1,
                100.0 * x.return_rate,
                x.mean_reward,
                x.landing_entropy
            ));
        }
    }
    t.push_str(
        "\nMinimax strategy per trial (skills in the settings' order; certified value bounds):\n\n",
    );
    for (i, (p, lo, hi)) in r.minimax.iter().enumerate() {
        let p: Vec<String> = p.iter().map(|v| format!("{v:.2}")).collect();
        t.push_str(&format!(
            "- trial {}: [{}], value in [{lo:.3}, {hi:.3}]\n",
            i + 1,
            p.join(", ")
        ));
    }
    t.push_str("\n## Claims\n\n");
    t.push_str(&markdown_list(claims));
    t
}

/// The experiment that trains the skills: the table-tennis landing experiment without
/// the baselines.
pub fn experiment_config(opts: &ReproduceOptions) -> ExperimentConfig {
    let mut o = opts.clone();
    o.skip_baselines = true;
    let mut c = tt::experiment_config(&o, TtExperiment::LandingPoint);
    c.name = "opponent".into();
    c
}

/// The reproduction as data.
pub fn reproduction(config: ExperimentConfig) -> Reproduction<OpponentResults> {
    Reproduction {
        name: "opponent",
        table_file: "table_opponent.md",
        experiments: vec![Part {
            folder: String::new(),
            config,
        }],
        claims,
        tables,
        figures: |r, out| figures::figures(&r[0], out),
    }
}

/// Runs the opponent experiment and writes its table, figures and `skills.json`.
pub fn reproduce(opts: &ReproduceOptions) -> Result<ReproduceReport, ExperimentError> {
    reproduce_with(&experiment_config(opts), opts)
}

/// [`reproduce`] with an explicit training configuration (e.g. fewer samples for a quick
/// check): a table-tennis landing-point experiment with a REPS setting.
pub fn reproduce_with(
    config: &ExperimentConfig,
    opts: &ReproduceOptions,
) -> Result<ReproduceReport, ExperimentError> {
    config.validate()?;
    OpponentResults::check(config)?;
    if tt::reps_index(config).is_none() || config.settings.len() > u8::MAX as usize {
        return Err(ExperimentError::Config(format!(
            "{}: the opponent experiment needs a REPS setting and at most 255 settings",
            config.name
        )));
    }
    driver::run(&reproduction(config.clone()), opts)
}
