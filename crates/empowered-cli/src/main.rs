//! `empowered`: diversity-seeking policy search from the command line.
//!
//! - `empowered reproduce reaching` reproduces the thesis's section 5.1;
//! - `empowered reproduce table-tennis` reproduces its section 5.2 (`--reward capped`:
//!   with the capped reward reading, the reward-shape ablation);
//! - `empowered reproduce contextual` runs contextual REPS against contextual Empowered
//!   Skills;
//! - `empowered reproduce mixture` runs mixture Empowered Skills on the four-goal arm and
//!   the inverse diversity term on table tennis;
//! - `empowered reproduce all` runs all of them and writes a self-contained `report.html`;
//! - `empowered run experiment.toml` runs an experiment described in TOML (plain or
//!   contextual task);
//! - `empowered update batch.json` performs one offline update (JSON in, JSON out).

use std::io::{IsTerminal, Read, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use empowered_experiments::contextual_runner::ContextualSummary;
use empowered_experiments::reproduce::claim::Tally;
use empowered_experiments::reproduce::{self, ReproduceOptions};
use empowered_experiments::{
    run_contextual_experiment, run_experiment, ExperimentConfig, RunOptions, SettingSummary,
};
use empowered_tasks::contextual::{ContextualReaching, ContextualTableTennis};
use empowered_tasks::table_tennis::{RewardShape, TableTennisTask};
use empowered_tasks::ReachingTask;

#[derive(Parser)]
#[command(
    name = "empowered",
    version,
    about = "Diversity-seeking policy search: REPS, Empowered Skills, MORE and CMA-ES"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Reproduce an experiment of the thesis's chapter 5.
    Reproduce {
        /// Which experiment.
        #[command(subcommand)]
        which: Which,
    },
    /// Run an experiment described by a TOML file.
    #[command(
        after_help = "The experiment format is documented in docs/experiment-format.md; \
        examples/reaching-small.toml is a complete example."
    )]
    Run {
        /// The experiment file.
        config: PathBuf,
        /// Results folder [default: results/<name>, with the experiment's `name`].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue an interrupted run in the same folder.
        #[arg(long, conflicts_with = "force")]
        resume: bool,
        /// Replace the results of an earlier run in the same folder.
        #[arg(long)]
        force: bool,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        #[command(flatten)]
        budget: BudgetArgs,
    },
    /// One offline update: reads a JSON batch from FILE (or stdin with `-` or a pipe),
    /// writes JSON to stdout.
    #[command(after_help = "The input and output formats are documented in \
        docs/update-format.md; examples/update-*.json are complete inputs.")]
    Update {
        /// The batch file, or `-` for stdin (read without an argument only from a pipe).
        input: Option<String>,
        #[command(flatten)]
        budget: BudgetArgs,
    },
}

/// The resource budget (see docs/update-format.md, "Resource budget").
#[derive(Args)]
struct BudgetArgs {
    /// Memory budget: the largest estimated allocation, in bytes or with a unit (KiB,
    /// MiB, GiB, TiB; KB, MB, GB, TB), checked before anything is allocated
    /// [default: 4GiB, or `[budget] max_memory_bytes` of the experiment file].
    #[arg(long, value_name = "SIZE", value_parser = parse_size)]
    max_memory: Option<f64>,
    /// Work budget of one update, in estimated floating-point operations; 2e11 is about
    /// 12 s on a loaded 2-core machine [default: 2e11, or `[budget] max_work_flops`].
    #[arg(long, value_name = "FLOPS", value_parser = parse_positive)]
    max_work: Option<f64>,
}

impl BudgetArgs {
    /// `base` with the limits given on the command line.
    fn over(&self, base: empowered::Budget) -> empowered::Budget {
        empowered::Budget {
            max_memory_bytes: self.max_memory.unwrap_or(base.max_memory_bytes),
            max_work_flops: self.max_work.unwrap_or(base.max_work_flops),
        }
    }
}

fn parse_positive(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && !v.is_nan() => Ok(v),
        _ => Err(format!("{s:?} is not a positive number")),
    }
}

/// `4GiB`, `500MB`, `1e9`, … in bytes.
fn parse_size(s: &str) -> std::result::Result<f64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E')
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let factor = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kib" => 1024.0,
        "m" | "mib" => 1024f64.powi(2),
        "g" | "gib" => 1024f64.powi(3),
        "t" | "tib" => 1024f64.powi(4),
        "kb" => 1e3,
        "mb" => 1e6,
        "gb" => 1e9,
        "tb" => 1e12,
        other => {
            return Err(format!(
                "unknown unit {other:?} in {s:?}; use B, KiB, MiB, GiB, TiB, KB, MB, GB or TB"
            ))
        }
    };
    parse_positive(num).map(|v| v * factor)
}

/// Reads a whole file or stdin, refusing input larger than the memory budget before
/// reading it.
fn read_limited(source: Option<&std::path::Path>, limit: f64) -> Result<String> {
    let too_big = |what: String, size: f64| {
        anyhow::anyhow!(
            "{what} is {} long, above the memory budget of {}; raise it with --max-memory",
            empowered::budget::format_bytes(size),
            empowered::budget::format_bytes(limit)
        )
    };
    let mut bytes = Vec::new();
    match source {
        Some(p) => {
            let len = std::fs::metadata(p)
                .with_context(|| format!("cannot read {}", p.display()))?
                .len() as f64;
            if len > limit {
                return Err(too_big(p.display().to_string(), len));
            }
            std::fs::File::open(p)
                .and_then(|f| f.take(limit as u64 + 1).read_to_end(&mut bytes))
                .with_context(|| format!("cannot read {}", p.display()))?;
        }
        None => {
            std::io::stdin()
                .lock()
                .take(limit as u64 + 1)
                .read_to_end(&mut bytes)
                .context("cannot read the batch from stdin")?;
        }
    }
    if bytes.len() as f64 > limit {
        return Err(too_big("the input".into(), bytes.len() as f64));
    }
    String::from_utf8(bytes).map_err(|e| {
        anyhow::anyhow!(
            "the input is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        )
    })
}

#[derive(Subcommand)]
enum Which {
    /// Section 5.1: planar reaching (Table 5.1, Figures 5.1–5.3).
    Reaching(ReproduceArgs),
    /// Section 5.2: robot table tennis, landing-point and impact-speed experiments
    /// (Table 5.2, Figures 5.4–5.9).
    TableTennis(TableTennisArgs),
    /// Every experiment of chapter 5, the contextual and the mixture experiments, each in its own
    /// folder, and a self-contained `report.html` (claims, tables, figures, settings)
    /// beside them.
    All(ReproduceArgs),
    /// Contextual REPS vs contextual Empowered Skills on contextual reaching and table
    /// tennis (docs/contextual.md); `--no-baselines` does not apply (there are none).
    Contextual(ReproduceArgs),
    /// Skills against an opponent who learns where the returns land: REPS and Empowered
    /// Skills, a skill library with a uniform pick, EXP3.S and the minimax strategy
    /// (docs/opponent.md); `--no-baselines` does not apply.
    Opponent(ReproduceArgs),
    /// REPS, Empowered Skills and mixture Empowered Skills on the four-goal arm
    /// (docs/reproductions/mixture.md); `--no-baselines` does not apply.
    Mixture(ReproduceArgs),
}

#[derive(Args)]
struct ReproduceArgs {
    /// Results folder [default: results/<experiment>, or results for `all`].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue an interrupted run in the same folder.
    #[arg(long, conflicts_with = "force")]
    resume: bool,
    /// Replace the results of an earlier run in the same folder.
    #[arg(long)]
    force: bool,
    /// Master seed.
    #[arg(long, default_value_t = 2017)]
    seed: u64,
    /// Trials per setting (thesis: 5).
    #[arg(long)]
    trials: Option<usize>,
    /// Iterations per trial (thesis: 75 for reaching, 100 for table tennis).
    #[arg(long)]
    iterations: Option<usize>,
    /// Leave out the MORE and CMA-ES baselines.
    #[arg(long)]
    no_baselines: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct TableTennisArgs {
    #[command(flatten)]
    common: ReproduceArgs,
    /// The reading of the thesis's "inversely proportional" reward: `offset`,
    /// min(1/(d + 0.05), 20), or `capped`, 20·min(1, 0.1/d) [default out:
    /// results/table-tennis-capped].
    #[arg(long, value_enum, default_value_t = Reward::Offset)]
    reward: Reward,
}

/// The table-tennis reward readings (`docs/reproductions/table-tennis.md`).
#[derive(Clone, Copy, ValueEnum)]
enum Reward {
    Offset,
    Capped,
}

impl ReproduceArgs {
    fn options(&self, default_out: &str) -> Result<ReproduceOptions> {
        for (name, v) in [("--trials", self.trials), ("--iterations", self.iterations)] {
            if v == Some(0) {
                bail!("{name} must be at least 1");
            }
        }
        Ok(ReproduceOptions {
            out: self
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from(default_out)),
            resume: self.resume,
            force: self.force,
            progress: !self.quiet,
            seed: self.seed,
            trials: self.trials,
            iterations: self.iterations,
            skip_baselines: self.no_baselines,
        })
    }
}

fn print_summary(summaries: &[SettingSummary]) {
    println!(
        "{:<12} {:>22} {:>22} {:>22}",
        "setting", "policy entropy", "outcome entropy", "average reward"
    );
    for s in summaries {
        println!(
            "{:<12} {:>22} {:>22} {:>22}",
            s.label,
            format!("{:.2} ± {:.2}", s.policy_entropy.mean, s.policy_entropy.std),
            format!(
                "{:.3} ± {:.3}",
                s.outcome_entropy.mean, s.outcome_entropy.std
            ),
            format!("{:.1} ± {:.1}", s.mean_reward.mean, s.mean_reward.std),
        );
    }
}

fn print_contextual(summaries: &[ContextualSummary]) {
    println!(
        "{:<14} {:>22} {:>28} {:>12}",
        "setting", "held-out reward", "per-context outcome entropy", "returned"
    );
    for s in summaries {
        println!(
            "{:<14} {:>22} {:>28} {:>12}",
            s.label,
            format!("{:.3} ± {:.3}", s.mean_reward.mean, s.mean_reward.std),
            format!(
                "{:.2} ± {:.2} (se)",
                s.outcome_entropy.mean, s.outcome_entropy.se
            ),
            format!("{:.1} %", 100.0 * s.returned.mean),
        );
    }
}

fn print_report(report: &reproduce::ReproduceReport, start: std::time::Instant) {
    println!("{}", report.table);
    for f in &report.figures {
        println!("figure: {}", f.display());
    }
    println!(
        "results in {} ({:.1} s{})",
        report.out.display(),
        start.elapsed().as_secs_f64(),
        if report.resumed > 0 {
            format!(", {} trials resumed", report.resumed)
        } else {
            String::new()
        }
    );
}

fn run() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Update { input, budget } => {
            let budget = budget.over(empowered::Budget::default());
            let text = match input.as_deref() {
                Some("-") => read_limited(None, budget.max_memory_bytes)?,
                Some(path) => {
                    read_limited(Some(std::path::Path::new(path)), budget.max_memory_bytes)?
                }
                None if std::io::stdin().is_terminal() => {
                    // Waiting silently for a batch typed at the terminal helps nobody.
                    let mut cmd = <Cli as clap::CommandFactory>::command();
                    let help = cmd
                        .find_subcommand_mut("update")
                        .map(|c| {
                            c.clone()
                                .bin_name("empowered update")
                                .render_help()
                                .to_string()
                        })
                        .unwrap_or_default();
                    eprintln!("{help}");
                    bail!("no batch given: pass a FILE, `-` for stdin, or pipe the batch in");
                }
                None => read_limited(None, budget.max_memory_bytes)?,
            };
            let out = if empowered_experiments::offline_contextual::is_contextual(&text) {
                empowered_experiments::offline_contextual::update_json_contextual(&text)?
            } else {
                empowered_experiments::offline::update_json_with(&text, &budget)?
            };
            writeln!(std::io::stdout().lock(), "{out}")?;
        }
        Command::Run {
            config,
            out,
            resume,
            force,
            quiet,
            budget,
        } => {
            let limits = budget.over(empowered::Budget::default());
            let text = read_limited(Some(&config), limits.max_memory_bytes)?;
            let mut cfg = ExperimentConfig::from_toml(&text)
                .with_context(|| format!("in {}", config.display()))?;
            cfg.budget = budget.over(cfg.budget);
            cfg.validate()
                .with_context(|| format!("in {}", config.display()))?;
            let out = out.unwrap_or_else(|| PathBuf::from("results").join(&cfg.name));
            let opts = RunOptions {
                resume,
                progress: !quiet,
                force,
            };
            let options = |what: &str| format!("in [task.options] for the {what} task");
            match cfg.task.name.as_str() {
                "reaching" => {
                    let task =
                        ReachingTask::new(cfg.task.options_as().context(options("reaching"))?)?;
                    print_summary(&run_experiment(&cfg, &task, &out, &opts)?.summaries);
                }
                "table-tennis" => {
                    let task = TableTennisTask::new(
                        cfg.task.options_as().context(options("table-tennis"))?,
                    )?;
                    print_summary(&run_experiment(&cfg, &task, &out, &opts)?.summaries);
                }
                "contextual-reaching" => {
                    let tc = cfg
                        .task
                        .options_as()
                        .context(options("contextual-reaching"))?;
                    let task = ContextualReaching::new(tc)?;
                    print_contextual(
                        &run_contextual_experiment(&cfg, &task, &out, &opts)?.summaries,
                    );
                }
                "contextual-table-tennis" => {
                    let tc = cfg
                        .task
                        .options_as()
                        .context(options("contextual-table-tennis"))?;
                    let task = ContextualTableTennis::new(tc)?;
                    print_contextual(
                        &run_contextual_experiment(&cfg, &task, &out, &opts)?.summaries,
                    );
                }
                "four-goal-arm" => {
                    let task = empowered_tasks::FourGoalArm::new(
                        cfg.task.options_as().context(options("four-goal-arm"))?,
                    )?;
                    let r = reproduce::mixture::run_arm_experiment(&cfg, &task, &out, &opts)?;
                    print_summary(&r.summaries);
                }
                other => bail!("task {other:?} is not available in `run`"),
            }
            println!("results in {}", out.display());
        }
        Command::Reproduce { which } => match which {
            Which::Reaching(args) => {
                let opts = args.options("results/reaching")?;
                let start = std::time::Instant::now();
                let report = reproduce::reaching::reproduce(&opts)?;
                print_report(&report, start);
            }
            Which::TableTennis(args) => {
                let (shape, out) = match args.reward {
                    Reward::Offset => (RewardShape::Offset, "results/table-tennis"),
                    Reward::Capped => (RewardShape::Capped, "results/table-tennis-capped"),
                };
                let opts = args.common.options(out)?;
                let start = std::time::Instant::now();
                let report = reproduce::table_tennis::reproduce_with_reward(&opts, shape)?;
                print_report(&report, start);
            }
            Which::All(args) => {
                let opts = args.options("results")?;
                let build = reproduce::all::BuildInfo {
                    commit: env!("EMPOWERED_COMMIT").to_string(),
                    command: std::env::args().collect::<Vec<_>>().join(" "),
                };
                let all = reproduce::all::reproduce(&opts, &build)?;
                for s in &all.sections {
                    println!("{}", s.report.table);
                }
                let t = Tally::of(all.sections.iter().flat_map(|s| &s.report.claims));
                println!(
                    "{} of {} checked claims hold ({} not checked); report in {} ({:.1} s)",
                    t.holds,
                    t.holds + t.fails,
                    t.unchecked,
                    all.html.display(),
                    all.wall.as_secs_f64()
                );
            }
            Which::Contextual(args) => {
                let opts = args.options("results/contextual")?;
                let start = std::time::Instant::now();
                let report = reproduce::contextual::reproduce(&opts)?;
                print_report(&report, start);
            }
            Which::Opponent(args) => {
                let opts = args.options("results/opponent")?;
                let start = std::time::Instant::now();
                let report = reproduce::opponent::reproduce(&opts)?;
                print_report(&report, start);
            }
            Which::Mixture(args) => {
                let opts = args.options("results/mixture")?;
                let start = std::time::Instant::now();
                let report = reproduce::mixture::reproduce(&opts)?;
                print_report(&report, start);
            }
        },
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        // A closed pipe (`empowered update x.json | head -1`) is the reader's choice.
        Err(e)
            if e.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
