//! The claims of section 5.2 on the two experiments' results.

use empowered_tasks::table_tennis::TableTennisTrace;

use super::details::Details;
use super::{empowered_indices, reps_index};
use crate::experiment::ExperimentResults;
use crate::reproduce::claim::Claim;
use crate::reproduce::claims::{
    converged_claim_of, list_se, rises, with_points, with_se, TREND_SIGNIFICANCE,
};

/// How far above REPS (nats) every β's landing-point entropy must be to count as "far".
pub const FAR_ABOVE_REPS: f64 = 2.0;

/// The reward margin for the lower two β, as a share of REPS's mean reward. The thesis's
/// lower two lost 2.4 % and 3.9 % ("slightly decreased"), so the margin is 10 %, and the
/// claim shows the actual losses beside the thesis's (`docs/reproductions/table-tennis.md`
/// has the margin's history).
pub const REWARD_MARGIN: f64 = 0.10;

/// The thesis's REPS landing-point entropy (Table 5.2).
const THESIS_REPS_ENTROPY: f64 = -8.119;

/// Every claim of section 5.2: experiment 1 (`exp1.*`) and experiment 2 (`exp2.*`).
pub(super) fn claims(
    landing: &ExperimentResults<TableTennisTrace>,
    speed: &ExperimentResults<TableTennisTrace>,
) -> Vec<Claim> {
    let id = |s: &str| format!("table-tennis.{s}");
    let mut out = vec![
        prefixed(
            converged_claim_of(&id("exp1.converged"), &landing.summaries),
            1,
        ),
        prefixed(
            converged_claim_of(&id("exp2.converged"), &speed.summaries),
            2,
        ),
    ];
    out.extend(crate::reproduce::targets::target_claims(
        landing,
        &id("exp1"),
    ));
    let c1 = &landing.config;
    let es = empowered_indices(c1);
    let (Some(reps), true) = (reps_index(c1), es.len() >= 2) else {
        out.push(Claim::unchecked(
            id("comparisons"),
            "the claims compare REPS with at least two Empowered Skills settings",
            "the run lacks REPS or Empowered Skills settings",
        ));
        return out;
    };
    let exp1 = Details::of_results(landing);
    let s1 = &landing.summaries;
    let n1 = c1.trials;
    let h: Vec<(f64, f64)> = es
        .iter()
        .map(|&i| with_se(s1[i].outcome_entropy, n1))
        .collect();
    let h_reps = s1[reps].outcome_entropy.mean;
    out.push(with_points(
        Claim::new(
            id("exp1.entropy-rises"),
            format!("exp. 1: landing-point entropy rises with β (judged against {TREND_SIGNIFICANCE} standard errors over trials)"),
        )
        .ours(list_se(&h, 2))
        .thesis("−3.71 → −2.90 → −1.65")
        .holds(rises(&h)),
        "entropy",
        &h,
    ));
    out.push(
        Claim::new(
            id("exp1.entropy-far-above-reps"),
            format!("exp. 1: every β's landing-point entropy at least {FAR_ABOVE_REPS} nats above REPS's"),
        )
        .ours(format!("REPS {h_reps:.2}; lowest β {:.2}", h.iter().map(|x| x.0).fold(f64::INFINITY, f64::min)))
        .thesis("REPS −8.12, lowest β −3.71")
        .number("reps", h_reps)
        .holds(h.iter().all(|x| x.0 >= h_reps + FAR_ABOVE_REPS)),
    );
    let r_reps = s1[reps].mean_reward.mean;
    let margin = REWARD_MARGIN * r_reps.abs();
    let lower: Vec<f64> = es.iter().take(2).map(|&i| s1[i].mean_reward.mean).collect();
    let mut c = Claim::new(
        id("exp1.reward-within-margin"),
        format!(
            "exp. 1: reward of the lower two β within {:.0} % of REPS's",
            100.0 * REWARD_MARGIN
        ),
    )
    .ours(format!(
        "REPS {r_reps:.2}; {}",
        lower
            .iter()
            .map(|r| format!("{r:.2}, {:+.1} %", 100.0 * (r / r_reps - 1.0)))
            .collect::<Vec<_>>()
            .join("; ")
    ))
    .thesis("−2.4 % and −3.9 %")
    .number("reps", r_reps)
    .number("margin", margin)
    .holds(lower.iter().all(|r| *r >= r_reps - margin));
    for (i, r) in lower.iter().enumerate() {
        c = c.number(format!("reward[{i}]"), *r);
    }
    out.push(c);
    let last = *es.last().unwrap_or(&reps);
    let r_last = s1[last].mean_reward.mean;
    out.push(
        Claim::new(
            id("exp1.largest-beta-pays"),
            "exp. 1: the largest β pays for its spread",
        )
        .ours(format!(
            "reward {r_last:.2}, {:+.1} % of REPS's",
            100.0 * (r_last / r_reps - 1.0)
        ))
        .thesis("β = 1000: −41.9 %")
        .number("reward", r_last)
        .number("reps", r_reps),
    );
    // REPS first, then the β in order: (mean over trials, standard error of that mean).
    let edge: Vec<(f64, f64)> = std::iter::once(reps)
        .chain(es.iter().copied())
        .map(|i| with_se(exp1.settings[i].edge_distance, n1))
        .collect();
    out.push(with_points(
        Claim::new(
            id("exp1.away-from-edge"),
            format!("exp. 1: the mean landing point moves away from the table's edge as β grows (judged against {TREND_SIGNIFICANCE} standard errors)"),
        )
        .ours(format!("distance to the nearest edge: REPS {}; β: {} m", list_se(&edge[..1], 3), list_se(&edge[1..], 3)))
        .holds(rises(&edge)),
        "edge",
        &edge,
    ));
    // Fidelity of the baseline rows (the reproduction's own targets).
    out.push(
        Claim::new(
            id("exp1.reps-entropy-near-thesis"),
            format!("exp. 1: REPS's landing-point entropy within 5 nats of the thesis's {THESIS_REPS_ENTROPY}"),
        )
        .ours(format!("{h_reps:.2}"))
        .thesis(format!("{THESIS_REPS_ENTROPY}"))
        .number("reps", h_reps)
        .holds((h_reps - THESIS_REPS_ENTROPY).abs() <= 5.0),
    );
    let pe: Vec<f64> = std::iter::once(reps)
        .chain(es.iter().take(2).copied())
        .map(|i| s1[i].policy_entropy.mean)
        .collect();
    let spread = pe.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - pe.iter().cloned().fold(f64::INFINITY, f64::min);
    out.push(
        Claim::new(
            id("exp1.policy-entropies-close"),
            "exp. 1: policy entropies of REPS and the lower two β within 30 nats of each other",
        )
        .ours(
            pe.iter()
                .map(|v| format!("{v:.1}"))
                .collect::<Vec<_>>()
                .join(", "),
        )
        .thesis("within 1.4 nats")
        .number("spread", spread)
        .holds(spread <= 30.0),
    );
    // Experiment 2.
    let c2 = &speed.config;
    let es2 = empowered_indices(c2);
    let (Some(reps2), true) = (reps_index(c2), es2.len() >= 2) else {
        out.push(Claim::unchecked(
            id("exp2.comparisons"),
            "exp. 2: the claims need REPS and at least two Empowered Skills settings",
            "the run lacks them",
        ));
        return out;
    };
    let exp2 = Details::of_results(speed);
    let sd: Vec<(f64, f64)> = std::iter::once(reps2)
        .chain(es2.iter().copied())
        .map(|i| with_se(exp2.settings[i].speed_sd, c2.trials))
        .collect();
    out.push(with_points(
        Claim::new(
            id("exp2.speeds-spread"),
            format!("exp. 2: impact speeds spread with β (judged against {TREND_SIGNIFICANCE} standard errors)"),
        )
        .ours(format!("std of the speed: REPS {}; β: {} m/s", list_se(&sd[..1], 4), list_se(&sd[1..], 4)))
        .holds(rises(&sd)),
        "speed_sd",
        &sd,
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
    let mut c = Claim::new(
        id("exp2.landings-spread-less"),
        "exp. 2: landing points spread much less (landing-point entropy at least 1 nat lower) than in exp. 1 at the same β",
    )
    .ours(
        pairs
            .iter()
            .map(|(l, a, b)| format!("{l}: {a:.2} vs {b:.2}"))
            .collect::<Vec<_>>()
            .join("; "),
    )
    .holds(!pairs.is_empty() && pairs.iter().all(|(_, a, b)| *a <= *b - 1.0));
    for (l, a, b) in &pairs {
        c = c
            .number(format!("{l} exp2"), *a)
            .number(format!("{l} exp1"), *b);
    }
    out.push(c);
    out
}

/// The converged claim of experiment `k`, its statement marked with the experiment.
fn prefixed(mut c: Claim, k: usize) -> Claim {
    c.statement = format!("exp. {k}: {}", c.statement);
    c
}
