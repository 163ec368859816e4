//! Section 5.1: the planar reaching task. Table 5.1 and Figures 5.1–5.3.
//!
//! The settings are the thesis's (5 trials of 75 iterations with 50 samples; REPS,
//! Empowered Skills at [`BETAS`], MORE and CMA-ES); the claims, the table and the
//! figures are functions of the results, run by [`crate::reproduce::driver`]. How β, the
//! covariance floor and the baselines' settings were chosen, with the sweeps behind
//! them, is in `docs/reproductions/reaching.md`.

use empowered::metrics::convex_hull_area;
use empowered_tasks::ReachingTrace;

mod figures;

use crate::config::{ExperimentConfig, SettingSpec, TaskSpec};
use crate::experiment::{ExperimentResults, SettingSummary, Stat};
use crate::reproduce::baselines::{self, MORE_EPSILON, MORE_GAMMA, MORE_H0};
use crate::reproduce::claim::Claim;
use crate::reproduce::claims::{
    converged_claim_of, list_se, rises, solver_notes, with_points, with_se, TREND_SIGNIFICANCE,
};
use crate::reproduce::driver::{Part, Reproduction};
use crate::reproduce::table::{comparison_table, ThesisTable};
use crate::reproduce::targets;
use crate::reproduce::{ReproduceOptions, ReproduceReport};
use crate::spec::{AlgorithmSpec, RepsSpec};
use crate::ExperimentError;

/// The β values of our three Empowered Skills settings: the thesis's own, since our
/// reward is the thesis's formula (`docs/reproductions/reaching.md`).
pub const BETAS: [f64; 3] = [100.0, 1_000.0, 10_000.0];

/// The target spreads (m, per coordinate of the middle joint) of the diversity-target
/// settings, fixed before any targeted run by the rule of `docs/diversity-target.md` §6:
/// the values, kept because they lie between REPS's spread (0.03 mm) and the
/// largest the outcome box allows (half its side, 2 m).
pub const TARGET_STDS: [f64; 2] = [0.02, 0.05];

/// The thesis's claim on the middle joint's spread: REPS covers less than this area (m²).
pub const REPS_HULL_LIMIT: f64 = 0.01e-6;

/// The thesis's claim on the middle joint's spread: its smallest β covers more than this
/// multiple of REPS's area.
pub const HULL_RATIO: f64 = 220.0;

/// How far (nats) above REPS every Empowered Skills setting's policy entropy may lie for
/// "only marginally increased": the thesis's largest β is 47 nats above its REPS.
pub const POLICY_ENTROPY_MARGIN: f64 = 50.0;

/// CMA-ES's initial step size, in units of the initial standard deviations.
pub const CMAES_SIGMA0: f64 = 0.3;

/// Table 5.1 of the thesis: (policy entropy, outcome entropy, average reward).
// The thesis's std 6.28 happens to look like τ; it is a measurement.
#[allow(clippy::approx_constant)]
pub fn thesis_table() -> ThesisTable {
    ThesisTable {
        reps: Some([(-311.48, 1.44), (-17.394, 0.989), (-3900.0, 3270.0)]),
        more: Some([(-49.56, 0.00), (-14.291, 0.262), (-2144.0, 1946.0)]),
        empowered: vec![
            [(-302.47, 6.28), (-10.980, 1.496), (-4032.0, 3329.0)],
            [(-289.72, 10.04), (-8.675, 1.533), (-4316.0, 3363.0)],
            [(-264.36, 10.87), (-5.677, 1.429), (-4406.0, 2480.0)],
        ],
    }
}

/// The section 5.1 experiment with the thesis's settings: 5 trials of 75 iterations with
/// 50 samples; REPS, Empowered Skills at [`BETAS`], MORE and CMA-ES.
pub fn reaching_config(opts: &ReproduceOptions) -> ExperimentConfig {
    let mut settings = vec![SettingSpec::new(AlgorithmSpec::Reps(RepsSpec::default()))];
    settings.extend(BETAS.iter().map(|b| SettingSpec::empowered(*b)));
    if !opts.skip_baselines {
        settings.push(baselines::more());
        settings.push(baselines::cmaes(CMAES_SIGMA0));
    }
    // The target rows come last: a setting's streams derive from its index, so the
    // thesis's rows keep the numbers they had before the targets existed.
    settings.extend(
        TARGET_STDS
            .iter()
            .map(|s| targets::target_setting(*s, 2, None)),
    );
    ExperimentConfig {
        name: "reaching".into(),
        seed: opts.seed,
        trials: opts.trials.unwrap_or(5),
        iterations: opts.iterations.unwrap_or(75),
        samples: 50,
        epsilon: 0.5,
        task: TaskSpec::named("reaching"),
        settings,
        final_samples: 50,
        budget: empowered::Budget::default(),
    }
}

/// The reproduction of section 5.1 as data.
pub fn reproduction(opts: &ReproduceOptions) -> Reproduction<ExperimentResults<ReachingTrace>> {
    Reproduction {
        name: "reaching",
        table_file: "table_5_1.md",
        experiments: vec![Part {
            folder: String::new(),
            config: reaching_config(opts),
        }],
        claims: |r| claims(&r[0]),
        tables: |r, claims| tables(&r[0], claims),
        figures: figures::figures,
    }
}

/// Runs section 5.1 and writes `table_5_1.md`, `summary.json` and Figures 5.1–5.3.
pub fn reproduce(opts: &ReproduceOptions) -> Result<ReproduceReport, ExperimentError> {
    crate::reproduce::driver::run(&reproduction(opts), opts)
}

fn tables(results: &ExperimentResults<ReachingTrace>, claims: &[Claim]) -> String {
    let config = &results.config;
    let mut notes = vec![
        format!(
            "β: the thesis's own {BETAS:?}: our reward is the thesis's formula (−10⁵·d² − 0.7·Σuᵀu), so its β are in the same units; docs/reproductions/reaching.md gives a sweep."
        ),
        "Policy entropy is ½·ln det(2πe·Σ) of the final 30-D search distribution; outcome entropy is the entropy of a Gaussian fitted to the 50 middle-joint positions; k-NN is the Kozachenko–Leonenko estimate (k = 3) of the same points.".into(),
        format!(
            "The weighted fit of REPS and Empowered Skills floors Σ at κ = {:e} of the initial covariance, in its metric (affine-invariant; see `empowered::CovarianceFloor`). With 50 samples for 30 parameters the fit is rank-deficient in most updates, so the floor sets the unseen directions' variance and with it the *absolute* policy entropy of every row alike (each factor 100 in κ moves every row by 50–60 nats); the differences between rows are the algorithm's. Its activity per setting is listed below.",
            empowered::CovarianceFloor::default().relative_to_reference
        ),
        format!(
            "ε = {} for REPS and Empowered Skills; MORE runs with the MORE paper's ε = {MORE_EPSILON}, γ = {MORE_GAMMA}, h₀ = {MORE_H0} (with a KL of 0.05 per update MORE does not reach its entropy bound γ·(H − h₀) + h₀ in 75 iterations, unlike the thesis's MORE, whose ± 0.00 says it ended at its bound); CMA-ES uses population {} and σ₀ = {CMAES_SIGMA0} in units of the initial standard deviations.",
            config.epsilon, config.samples
        ),
    ];
    notes.extend(solver_notes(&results.summaries));
    notes.extend(claims.iter().map(Claim::line));
    let mut table = comparison_table(
        "Table 5.1: planar reaching",
        &results.summaries,
        &thesis_table().rows_for(&config.settings),
        &notes,
        [2, 3, 1],
        "its table",
    );
    table.push_str(&hull_table(&results.summaries, &hull_areas(results)));
    table.push_str(&targets::target_table(results, 2, (100.0, "cm")));
    table
}

/// Per setting: the convex-hull area (m²) of the final policy's middle-joint positions,
/// as a [`Stat`] over trials.
pub fn hull_areas(results: &ExperimentResults<ReachingTrace>) -> Vec<Stat> {
    results
        .trials
        .iter()
        .map(|trials| {
            let a: Vec<f64> = trials
                .iter()
                .map(|t| {
                    let pts: Vec<[f64; 2]> = t
                        .final_samples
                        .iter()
                        .map(|f| f.trace.middle_joint)
                        .collect();
                    convex_hull_area(&pts)
                })
                .collect();
            Stat::of(&a)
        })
        .collect()
}

fn hull_table(summaries: &[SettingSummary], hulls: &[Stat]) -> String {
    let mut out = String::from(
        "\n## Area covered by the middle joint\n\nConvex hull of the final policy's 50 middle-joint positions, mean ± std over trials (the thesis: REPS below 0.01 mm², its β = 100 more than 220 times larger).\n\n| setting | hull area [mm²] |\n|---|---|\n",
    );
    for (s, h) in summaries.iter().zip(hulls) {
        let mm2 = Stat {
            mean: h.mean * 1e6,
            std: h.std * 1e6,
        };
        out.push_str(&format!("| {} | {} |\n", s.label, fmt_sig(&mm2)));
    }
    out
}

/// `mean ± std` with three significant digits of the mean, for values spanning decades.
fn fmt_sig(s: &Stat) -> String {
    if !s.mean.is_finite() {
        return "–".into();
    }
    format!("{:.3e} ± {:.1e}", s.mean, s.std)
}

/// The claims of section 5.1 on the results.
pub fn claims(results: &ExperimentResults<ReachingTrace>) -> Vec<Claim> {
    let (summaries, config) = (&results.summaries, &results.config);
    let hulls = hull_areas(results);
    let mut out = vec![converged_claim_of("reaching.converged", summaries)];
    out.extend(targets::target_claims(results, "reaching"));
    let n = config.trials;
    let find = |f: fn(&AlgorithmSpec) -> bool| config.settings.iter().position(|s| f(&s.algorithm));
    let reps = find(|a| matches!(a, AlgorithmSpec::Reps(_)));
    let more = find(|a| matches!(a, AlgorithmSpec::More(_)));
    let es: Vec<usize> = BETAS
        .iter()
        .filter_map(|b| {
            config
                .settings
                .iter()
                .position(|s| matches!(&s.algorithm, AlgorithmSpec::Empowered(e) if e.beta == *b))
        })
        .collect();
    let (Some(reps), true) = (reps, es.len() == 3) else {
        out.push(Claim::unchecked(
            "reaching.comparisons",
            "the claims compare REPS with three Empowered Skills settings",
            "the run lacks REPS or one of the three β",
        ));
        return out;
    };
    let s = |i: usize| &summaries[i];
    let h: Vec<(f64, f64)> = es
        .iter()
        .map(|&i| with_se(s(i).outcome_entropy, n))
        .collect();
    out.push(
        with_points(
            Claim::new(
                "reaching.entropy-rises",
                format!("outcome entropy rises with β (judged against {TREND_SIGNIFICANCE} standard errors over trials)"),
            )
            .ours(list_se(&h, 2))
            .thesis("−10.98 → −8.68 → −5.68")
            .holds(rises(&h)),
            "entropy",
            &h,
        ),
    );
    let baselines: Vec<(String, f64)> = std::iter::once(reps)
        .chain(more)
        .map(|i| (s(i).label.clone(), s(i).outcome_entropy.mean))
        .collect();
    let above = h.iter().all(|x| baselines.iter().all(|b| x.0 > b.1));
    let mut c = Claim::new(
        "reaching.entropy-above-baselines",
        format!(
            "every β's outcome entropy above {}'s",
            baselines
                .iter()
                .map(|b| b.0.as_str())
                .collect::<Vec<_>>()
                .join(" and ")
        ),
    )
    .ours(
        baselines
            .iter()
            .map(|(l, v)| format!("{l} {v:.2}"))
            .collect::<Vec<_>>()
            .join(", "),
    )
    .thesis("REPS −17.39, MORE −14.29")
    .holds(above);
    for (l, v) in &baselines {
        c = c.number(l.clone(), *v);
    }
    out.push(c);
    // The margin: the middle setting keeps at least 99% of the reward improvement
    // REPS makes over the initial policy (rewards start near −3e6 and end near −1e3).
    let start = s(reps)
        .curves
        .first()
        .map(|c| c[2].mean)
        .unwrap_or(f64::NAN);
    let (r_reps, r_mid) = (s(reps).mean_reward.mean, s(es[1]).mean_reward.mean);
    let kept = (r_mid - start) / (r_reps - start);
    out.push(
        Claim::new(
            "reaching.reward-kept",
            "the middle β keeps ≥ 99 % of REPS's reward improvement over the initial policy",
        )
        .ours(format!(
            "{:.2} % (mean reward {start:.0} → REPS {r_reps:.0}, middle β {r_mid:.0})",
            100.0 * kept
        ))
        .thesis("REPS −3900, β = 1000 −4316")
        .number("kept", kept)
        .number("initial", start)
        .number("reps", r_reps)
        .number("middle", r_mid)
        .holds(kept >= 0.99),
    );
    let p_reps = s(reps).policy_entropy.mean;
    let dp: Vec<f64> = es
        .iter()
        .map(|&i| s(i).policy_entropy.mean - p_reps)
        .collect();
    let mut c = Claim::new(
        "reaching.policy-entropy-marginal",
        format!(
            "policy entropy only marginally above REPS's (within {POLICY_ENTROPY_MARGIN} nats)"
        ),
    )
    .ours(
        dp.iter()
            .map(|d| format!("{d:+.1}"))
            .collect::<Vec<_>>()
            .join(", "),
    )
    .thesis("+9, +22, +47")
    .holds(dp.iter().all(|d| d.abs() <= POLICY_ENTROPY_MARGIN));
    for (i, d) in dp.iter().enumerate() {
        c = c.number(format!("difference[{i}]"), *d);
    }
    out.push(c);
    let below = Claim::new(
        "reaching.policy-entropy-below-more",
        "every β's policy entropy below MORE's",
    );
    out.push(match more {
        Some(m) => {
            let p_more = s(m).policy_entropy.mean;
            below
                .ours(format!("MORE {p_more:.1}"))
                .thesis("MORE −49.56")
                .number("more", p_more)
                .holds(es.iter().all(|&i| s(i).policy_entropy.mean < p_more))
        }
        None => below.ours("not checked: the run has no MORE setting"),
    });
    let (a_reps, a_first) = (hulls[reps].mean, hulls[es[0]].mean);
    out.push(
        Claim::new(
            "reaching.reps-hull",
            "REPS's middle joint covers less than 0.01 mm²",
        )
        .ours(format!("{:.3e} mm²", a_reps * 1e6))
        .thesis("< 0.01 mm²")
        .number("area_m2", a_reps)
        .holds(a_reps < REPS_HULL_LIMIT),
    );
    out.push(
        Claim::new(
            "reaching.hull-ratio",
            format!("the smallest β's middle joint covers more than {HULL_RATIO}× REPS's area"),
        )
        .ours(format!(
            "{:.3e} mm², {:.3e}×",
            a_first * 1e6,
            a_first / a_reps
        ))
        .thesis(format!("> {HULL_RATIO}×"))
        .number("area_m2", a_first)
        .number("ratio", a_first / a_reps)
        .holds(a_first > HULL_RATIO * a_reps),
    );
    out
}
