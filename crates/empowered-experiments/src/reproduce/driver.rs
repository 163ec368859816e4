//! The one driver of the reproductions: a [`Reproduction`] is data (its experiments and
//! the functions that turn their results into claims, tables and figures), and [`run`]
//! runs any of them through the experiment runner ([`crate::run_experiment`] or
//! [`crate::run_contextual_experiment`]), with the store, `--resume`, `--force` and
//! progress, then writes the tables, `summary.json` (the claims and every setting's
//! summary) and the figures.

use std::path::{Path, PathBuf};

use empowered_tasks::contextual::{ContextualReaching, ContextualTableTennis};
use empowered_tasks::table_tennis::{TableTennisTask, TableTennisTrace};
use empowered_tasks::{ReachingTask, ReachingTrace};
use serde::Serialize;

use super::claim::{Claim, Tally};
use super::{ReproduceOptions, ReproduceReport};
use crate::config::ExperimentConfig;
use crate::contextual_runner::{run_contextual_experiment, ContextualResults};
use crate::experiment::{run_experiment, ExperimentResults, RunOptions};
use crate::ExperimentError;

/// The results of one experiment of a reproduction: how the driver runs a configuration
/// into a folder, given its task's name.
pub trait Experiment: Sized {
    /// Checks that `config` describes a task this kind of experiment runs, before
    /// anything is written.
    fn check(config: &ExperimentConfig) -> Result<(), ExperimentError>;
    /// Runs (or resumes) `config` into `out`.
    fn run(
        config: &ExperimentConfig,
        out: &Path,
        options: &RunOptions,
    ) -> Result<Self, ExperimentError>;
    /// Trials loaded from an earlier run.
    fn resumed(&self) -> usize;
    /// The per-setting summaries, for the reproduction's `summary.json`.
    fn summary(&self) -> Result<serde_json::Value, ExperimentError>;
}

fn json<T: Serialize>(v: &T) -> Result<serde_json::Value, ExperimentError> {
    serde_json::to_value(v).map_err(|e| ExperimentError::Io(e.to_string()))
}

fn expect_task(config: &ExperimentConfig, names: &[&str]) -> Result<(), ExperimentError> {
    if names.contains(&config.task.name.as_str()) {
        return Ok(());
    }
    Err(ExperimentError::Config(format!(
        "{}: task.name = {:?}, but this experiment runs {}",
        config.name,
        config.task.name,
        names.join(" or ")
    )))
}

impl Experiment for ExperimentResults<ReachingTrace> {
    fn check(config: &ExperimentConfig) -> Result<(), ExperimentError> {
        expect_task(config, &["reaching"])?;
        ReachingTask::new(config.task.options_as()?)?;
        Ok(())
    }
    fn run(c: &ExperimentConfig, out: &Path, o: &RunOptions) -> Result<Self, ExperimentError> {
        run_experiment(c, &ReachingTask::new(c.task.options_as()?)?, out, o)
    }
    fn resumed(&self) -> usize {
        self.resumed
    }
    fn summary(&self) -> Result<serde_json::Value, ExperimentError> {
        json(&self.summaries)
    }
}

impl Experiment for ExperimentResults<TableTennisTrace> {
    fn check(config: &ExperimentConfig) -> Result<(), ExperimentError> {
        expect_task(config, &["table-tennis"])?;
        TableTennisTask::new(config.task.options_as()?)?;
        Ok(())
    }
    fn run(c: &ExperimentConfig, out: &Path, o: &RunOptions) -> Result<Self, ExperimentError> {
        run_experiment(c, &TableTennisTask::new(c.task.options_as()?)?, out, o)
    }
    fn resumed(&self) -> usize {
        self.resumed
    }
    fn summary(&self) -> Result<serde_json::Value, ExperimentError> {
        json(&self.summaries)
    }
}

impl Experiment for ContextualResults {
    fn check(config: &ExperimentConfig) -> Result<(), ExperimentError> {
        expect_task(config, &["contextual-reaching", "contextual-table-tennis"])?;
        if config.task.name == "contextual-reaching" {
            ContextualReaching::new(config.task.options_as()?)?;
        } else {
            ContextualTableTennis::new(config.task.options_as()?)?;
        }
        Ok(())
    }
    fn run(c: &ExperimentConfig, out: &Path, o: &RunOptions) -> Result<Self, ExperimentError> {
        if c.task.name == "contextual-reaching" {
            run_contextual_experiment(c, &ContextualReaching::new(c.task.options_as()?)?, out, o)
        } else {
            let task = ContextualTableTennis::new(c.task.options_as()?)?;
            run_contextual_experiment(c, &task, out, o)
        }
    }
    fn resumed(&self) -> usize {
        self.resumed
    }
    fn summary(&self) -> Result<serde_json::Value, ExperimentError> {
        json(self)
    }
}

/// One experiment of a reproduction: its folder below the results folder (`""`: the
/// folder itself) and its configuration.
#[derive(Debug, Clone)]
pub struct Part {
    /// Subfolder.
    pub folder: String,
    /// Configuration.
    pub config: ExperimentConfig,
}

/// A reproduction as data.
pub struct Reproduction<E> {
    /// Its name, the prefix of its claims' ids (`reaching`).
    pub name: &'static str,
    /// The Markdown file of its tables (`table_5_1.md`).
    pub table_file: &'static str,
    /// Its experiments, run in order.
    pub experiments: Vec<Part>,
    /// The claims checked on the results (one result per experiment, in order).
    pub claims: fn(&[E]) -> Vec<Claim>,
    /// The tables, given the results and the claims.
    pub tables: fn(&[E], &[Claim]) -> String,
    /// The figures, written into the folder; returns the PNG paths.
    pub figures: fn(&[E], &Path) -> Result<Vec<PathBuf>, ExperimentError>,
}

/// What `summary.json` of a reproduction holds.
#[derive(Serialize)]
struct Summary<'a> {
    reproduction: &'a str,
    tally: Tally,
    claims: &'a [Claim],
    experiments: Vec<ExperimentSummary<'a>>,
}

#[derive(Serialize)]
struct ExperimentSummary<'a> {
    name: &'a str,
    folder: &'a str,
    settings: serde_json::Value,
}

/// Runs a reproduction into `opts.out`: every experiment (fresh, resumed or replaced as
/// `opts` says), then the claims, `<table_file>`, `summary.json` and the figures. Every
/// configuration is checked before anything is written.
pub fn run<E: Experiment>(
    r: &Reproduction<E>,
    opts: &ReproduceOptions,
) -> Result<ReproduceReport, ExperimentError> {
    for p in &r.experiments {
        p.config.validate()?;
        E::check(&p.config)?;
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| {
        ExperimentError::Io(format!(
            "cannot create the results folder {}: {e}",
            opts.out.display()
        ))
    })?;
    let run_options = opts.run_options();
    let results: Vec<E> = r
        .experiments
        .iter()
        .map(|p| E::run(&p.config, &opts.out.join(&p.folder), &run_options))
        .collect::<Result<_, _>>()?;
    let claims = (r.claims)(&results);
    let table = (r.tables)(&results, &claims);
    crate::store::write_atomic(&opts.out.join(r.table_file), table.as_bytes())?;
    let summary = Summary {
        reproduction: r.name,
        tally: Tally::of(&claims),
        claims: &claims,
        experiments: r
            .experiments
            .iter()
            .zip(&results)
            .map(|(p, e)| {
                Ok(ExperimentSummary {
                    name: &p.config.name,
                    folder: &p.folder,
                    settings: e.summary()?,
                })
            })
            .collect::<Result<_, ExperimentError>>()?,
    };
    let bytes =
        serde_json::to_vec_pretty(&summary).map_err(|e| ExperimentError::Io(e.to_string()))?;
    crate::store::write_atomic(&opts.out.join("summary.json"), &bytes)?;
    let figures = (r.figures)(&results, &opts.out)?;
    Ok(ReproduceReport {
        out: opts.out.clone(),
        table,
        figures,
        resumed: results.iter().map(E::resumed).sum(),
        claims,
    })
}
