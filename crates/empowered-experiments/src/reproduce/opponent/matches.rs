//! Matches of skills against an adapting opponent: the skill library of a trial, the
//! rows (one skill always, or a pick from the library), the rallies and their scores.

use empowered::metrics::knn_entropy;
use empowered::rng::derive_seed;
use empowered::selector::{solve_zero_sum, Exp3S, Exp3SConfig};
use empowered_tasks::table_tennis::opponent::{
    Opponent, OpponentConfig, OpponentKind, Point, Rally,
};
use empowered_tasks::table_tennis::{TableTennisTask, TableTennisTrace};
use empowered_tasks::Task;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::experiment::ExperimentResults;
use crate::ExperimentError;
use empowered::skills::{OutcomeSummary, Skill, SkillLibrary};

/// Rallies per match (*choice*: 2,000, a hundred times the opponent's memory).
pub const RALLIES: usize = 2_000;
/// Switches of the best skill EXP3.S is tuned for (*choice*: 10 over a match).
pub const SWITCHES: usize = 10;
/// Opponent positions of the minimax game: a grid of this many columns × rows over the
/// half (*choice*: 16 × 14, about 10 cm apart).
pub const GRID: [usize; 2] = [16, 14];
/// Rounds of the minimax solve (its certified gap is reported).
pub const MINIMAX_ROUNDS: usize = 20_000;
/// The stream domain of the matches.
const MATCH: u64 = 0x6d61_7463;

/// How a row picks the skill of a rally.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pick {
    /// Always skill i.
    Fixed(usize),
    /// Uniformly from the library.
    Uniform,
    /// EXP3.S, learning from won and lost points.
    Selector,
    /// The minimax mixed strategy, computed offline from the skills' landings.
    Minimax,
}

/// One match: a row against one opponent in one trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Match {
    /// The row's label.
    pub row: String,
    /// The opponent.
    pub opponent: OpponentKind,
    /// The trial whose skills were played.
    pub trial: usize,
    /// Per rally: 1 won, 0 not.
    pub won: Vec<u8>,
    /// Returns that landed cleanly on the half.
    pub returned: usize,
    /// The task's mean reward over the rallies.
    pub mean_reward: f64,
    /// k-NN entropy (k = 3) of the clean landings, nats.
    pub landing_entropy: f64,
    /// The skill chosen per rally.
    pub skills: Vec<u8>,
    /// The first 200 clean landings and where the opponent stood, for the figure.
    pub landings: Vec<[f64; 2]>,
    /// Where the opponent stood at those landings.
    pub positions: Vec<[f64; 2]>,
}

impl Match {
    /// The share of points won.
    pub fn win_rate(&self) -> f64 {
        self.won.iter().map(|&w| w as f64).sum::<f64>() / self.won.len().max(1) as f64
    }
}

/// The library of one trial: the final distribution of every setting.
pub fn library(
    results: &ExperimentResults<TableTennisTrace>,
    trial: usize,
) -> Result<SkillLibrary, ExperimentError> {
    let skills = results
        .trials
        .iter()
        .zip(&results.summaries)
        .map(|(trials, summary)| {
            let t = trials.get(trial).ok_or_else(|| {
                ExperimentError::Config(format!("{}: no trial {trial}", summary.label))
            })?;
            let landed: Vec<&Vec<f64>> = t
                .final_samples
                .iter()
                .filter(|f| f.failure.is_none())
                .map(|f| &f.outcome)
                .collect();
            let d = landed.first().map_or(0, |o| o.len());
            let n = landed.len().max(1) as f64;
            let mean: Vec<f64> = (0..d)
                .map(|k| landed.iter().map(|o| o[k]).sum::<f64>() / n)
                .collect();
            let std: Vec<f64> = (0..d)
                .map(|k| (landed.iter().map(|o| (o[k] - mean[k]).powi(2)).sum::<f64>() / n).sqrt())
                .collect();
            let rewards: Vec<f64> = t.final_samples.iter().map(|f| f.reward).collect();
            Ok(Skill {
                name: summary.label.clone(),
                distribution: t.final_distribution.clone(),
                mean_reward: rewards.iter().sum::<f64>() / rewards.len().max(1) as f64,
                outcome: OutcomeSummary {
                    mean,
                    std,
                    successes: landed.len(),
                },
                provenance: format!(
                    "empowered reproduce opponent: setting {}, trial {}, seed {}",
                    summary.label,
                    trial + 1,
                    t.seed
                ),
            })
        })
        .collect::<Result<Vec<_>, ExperimentError>>()?;
    Ok(SkillLibrary {
        task: "table-tennis".into(),
        skills,
    })
}

/// The minimax mixed strategy over the library: the row player picks a skill, the
/// opponent a position on the grid; the payoff is the share of the skill's `samples`
/// rollouts that land cleanly farther than `reach` from the position. Returns the strategy
/// and its certified value bounds.
pub fn minimax(
    task: &TableTennisTask,
    library: &SkillLibrary,
    reach: f64,
    samples: usize,
    seed: u64,
) -> Result<(Vec<f64>, f64, f64), ExperimentError> {
    let region = task.outcome_region();
    let (lo, hi) = (&region.lower, &region.upper);
    let positions: Vec<[f64; 2]> = (0..GRID[0])
        .flat_map(|i| {
            (0..GRID[1]).map(move |j| {
                [
                    lo[0] + (i as f64 + 0.5) * (hi[0] - lo[0]) / GRID[0] as f64,
                    lo[1] + (j as f64 + 0.5) * (hi[1] - lo[1]) / GRID[1] as f64,
                ]
            })
        })
        .collect();
    let mut payoff = Vec::with_capacity(library.skills.len());
    for i in 0..library.skills.len() {
        let thetas = library.sample(i, samples, derive_seed(seed, &[MATCH, 1]))?;
        let landings: Vec<Option<[f64; 2]>> = thetas
            .par_iter()
            .enumerate()
            .map(|(k, theta)| {
                let r = task.rollout(theta, derive_seed(seed, &[MATCH, 2, i as u64, k as u64]))?;
                Ok(r.failure.is_none().then(|| [r.outcome[0], r.outcome[1]]))
            })
            .collect::<Result<_, ExperimentError>>()?;
        payoff.push(
            positions
                .iter()
                .map(|p| {
                    landings
                        .iter()
                        .filter(|l| l.is_some_and(|l| (l[0] - p[0]).hypot(l[1] - p[1]) > reach))
                        .count() as f64
                        / samples as f64
                })
                .collect(),
        );
    }
    let s = solve_zero_sum(&payoff, MINIMAX_ROUNDS)?;
    Ok((s.rows, s.lower, s.upper))
}

/// Plays one match of `RALLIES` rallies. The θ and rollout noise of rally k come from the
/// stream (seed, trial, row, opponent, k), so every row meets the same noise.
#[allow(clippy::too_many_arguments)]
pub fn play(
    task: &TableTennisTask,
    library: &SkillLibrary,
    pick: Pick,
    minimax: &[f64],
    opponent: OpponentConfig,
    label: &str,
    trial: usize,
    seed: u64,
) -> Result<Match, ExperimentError> {
    let mut opp = Opponent::for_task(opponent, task)?;
    let k = library.skills.len();
    if k == 0 || k > u8::MAX as usize {
        return Err(ExperimentError::Config(format!(
            "a match needs between 1 and 255 skills, the library has {k}"
        )));
    }
    let kind = opponent.kind as u64;
    let mut selector = Exp3S::new(
        k,
        Exp3SConfig::tuned(k, RALLIES, SWITCHES),
        derive_seed(seed, &[MATCH, 3, trial as u64, kind]),
    )?;
    let mut m = Match {
        row: label.into(),
        opponent: opponent.kind,
        trial,
        won: Vec::with_capacity(RALLIES),
        returned: 0,
        mean_reward: 0.0,
        landing_entropy: f64::NAN,
        skills: Vec::with_capacity(RALLIES),
        landings: Vec::new(),
        positions: Vec::new(),
    };
    let mut clean = Vec::new();
    for rally in 0..RALLIES {
        let path = [MATCH, 4, trial as u64, kind, rally as u64];
        // A uniform in [0, 1) from the top 53 bits of the stream's seed.
        let u = (derive_seed(seed, &[MATCH, 6, trial as u64, kind, rally as u64]) >> 11) as f64
            / (1u64 << 53) as f64;
        let skill = match pick {
            Pick::Fixed(i) => i,
            Pick::Uniform => ((u * k as f64) as usize).min(k - 1),
            Pick::Selector => selector.ask(),
            Pick::Minimax => {
                let mut acc = 0.0;
                minimax
                    .iter()
                    .position(|p| {
                        acc += p;
                        u < acc
                    })
                    .unwrap_or(k - 1)
            }
        };
        let theta = &library.sample(skill, 1, derive_seed(seed, &path))?[0];
        let r = task.rollout(
            theta,
            derive_seed(seed, &[MATCH, 5, trial as u64, kind, rally as u64]),
        )?;
        let Rally {
            point,
            landing,
            position: before,
        } = opp.rally(&r)?;
        if pick == Pick::Selector {
            selector.tell(skill, if point.won() { 1.0 } else { 0.0 })?;
        }
        if point != Point::Lost {
            m.returned += 1;
            let l = landing.expect("a clean return landed");
            clean.push(vec![l[0], l[1]]);
            if m.landings.len() < 200 {
                m.landings.push(l);
                m.positions.push(before);
            }
        }
        m.won.push(point.won() as u8);
        m.skills.push(skill as u8);
        m.mean_reward += r.reward / RALLIES as f64;
    }
    // Fewer than 10 clean landings give no meaningful estimate.
    if clean.len() >= 10 {
        m.landing_entropy = knn_entropy(&clean, 3);
    }
    Ok(m)
}
