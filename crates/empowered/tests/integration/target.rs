//! The diversity target: β as the multiplier of H_w(O) ≥ h*, the KL bound under it, and
//! what happens when the target is out of reach or infeasible.

use empowered::empowered::target::{entropy_of_std, target_weights, weighted_outcome_entropy};
use empowered::metrics::robust_gaussian_fit_entropy;
use empowered::outcome::{BoxRegion, OutcomeSpace};
use empowered::{
    empowered_update, Batch, EmpoweredConfig, EmpoweredSkills, Gaussian, SearchAlgorithm,
};

fn square() -> OutcomeSpace {
    OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap())
}

/// A quadratic reward whose optimum is a point: REPS collapses the outcomes onto it.
fn reward(t: &[f64]) -> f64 {
    -((t[0] - 0.3).powi(2) + (t[1] + 0.2).powi(2))
}

fn targeted(std: f64, seed: u64) -> EmpoweredConfig {
    EmpoweredConfig {
        target_outcome_std: Some(vec![std, std]),
        seed,
        ..Default::default()
    }
}

/// Runs `iterations` updates with outcome = θ and returns the reports and the final
/// policy's batch entropy.
fn run(
    cfg: EmpoweredConfig,
    start_std: f64,
    iterations: usize,
) -> (Vec<empowered::UpdateReport>, f64) {
    let q = Gaussian::isotropic(vec![0.0; 2], start_std * start_std).unwrap();
    let mut es = EmpoweredSkills::new(q, square(), cfg).unwrap();
    let mut reports = Vec::new();
    for _ in 0..iterations {
        let thetas = es.ask();
        let rewards: Vec<f64> = thetas.iter().map(|t| reward(t)).collect();
        reports.push(
            es.tell(&Batch::with_outcomes(&thetas, &rewards, &thetas))
                .unwrap(),
        );
    }
    let last = es.ask();
    // In the target's measure, the robust fit with uniform weights.
    let uniform = vec![1.0 / last.len() as f64; last.len()];
    (reports, robust_gaussian_fit_entropy(&last, &uniform))
}

#[test]
fn every_update_under_a_target_keeps_the_kl_bound() {
    // Targets below, near and far above the start, and one no single step can reach.
    for (std, start) in [(0.02, 0.3), (0.1, 0.3), (0.3, 0.05), (0.5, 0.01)] {
        let cfg = targeted(std, 3);
        let eps = cfg.epsilon;
        let (reports, _) = run(cfg, start, 15);
        for r in &reports {
            assert!(
                r.kl <= eps * (1.0 + 1e-9),
                "σ* = {std}, update {}: KL {} > ε {eps}",
                r.iteration,
                r.kl
            );
            let t = r
                .target
                .as_ref()
                .expect("a targeted update reports its target");
            assert!(t.beta >= 0.0 && t.beta.is_finite());
            assert!(t.achieved_entropy.is_finite());
            // The achieved entropy is that of the weights the fit used.
            assert!((t.target_entropy - entropy_of_std(&[std, std]).unwrap()).abs() < 1e-12);
        }
    }
}

#[test]
fn the_policy_settles_at_the_target_spread() {
    // The reward alone shrinks the spread to nothing; the target holds it.
    for std in [0.02, 0.1] {
        let h = entropy_of_std(&[std, std]).unwrap();
        let (reports, final_h) = run(targeted(std, 1), 0.3, 40);
        assert!(
            (final_h - h).abs() < 0.5,
            "σ* = {std}: final outcome entropy {final_h:.3}, target {h:.3}"
        );
        let tail = &reports[30..];
        assert!(
            tail.iter().all(|r| r.target.as_ref().unwrap().beta > 0.0),
            "σ* = {std}: the constraint should be active once the reward pulls inward"
        );
        // Once active, the updates meet it within the search tolerance.
        for r in tail {
            let t = r.target.as_ref().unwrap();
            assert!(t.reached);
            assert!(t.achieved_entropy >= t.target_entropy - 0.05 - 1e-12);
        }
    }
}

#[test]
fn a_target_below_reps_costs_nothing() {
    // REPS's own step is wider than a tiny target: β = 0 and the update is REPS's.
    let q = Gaussian::isotropic(vec![0.0; 2], 0.09).unwrap();
    let thetas = empowered::sample_population(&q, 50, 7, 0);
    let rewards: Vec<f64> = thetas.iter().map(|t| reward(t)).collect();
    let batch = Batch::with_outcomes(&thetas, &rewards, &thetas);
    let t_cfg = EmpoweredConfig {
        target_outcome_entropy: Some(-20.0),
        ..Default::default()
    };
    let up = empowered_update(&q, &batch, &t_cfg, &square(), 0).unwrap();
    let t = up.report.target.unwrap();
    assert_eq!((t.beta, t.evaluations), (0.0, 0));
    assert!(t.reached);
    let reps_cfg = EmpoweredConfig {
        beta: 0.0,
        ..Default::default()
    };
    let reps = empowered_update(&q, &batch, &reps_cfg, &square(), 0).unwrap();
    assert_eq!(up.report.weights, reps.report.weights);
    assert!(reps.report.target.is_none());
}

#[test]
fn failed_rollouts_cannot_meet_a_target() {
    // A 3 cm policy; 8 of its 50 rollouts "failed", their outcomes stand-ins on a corner.
    // Counted, the stand-ins (16 %, too many for the robust fit to drop) meet a 10 cm
    // target with a tiny β; flagged, the spread of the other 42 is measured, and no step
    // within the KL bound widens 3 cm to 10 cm.
    let q = Gaussian::isotropic(vec![0.3, -0.2], 9e-4).unwrap();
    let thetas = empowered::sample_population(&q, 50, 11, 0);
    let rewards: Vec<f64> = thetas.iter().map(|t| reward(t)).collect();
    let failed: Vec<bool> = (0..50).map(|i| i % 6 == 0 && i < 48).collect();
    assert_eq!(failed.iter().filter(|&&f| f).count(), 8);
    let outcomes: Vec<Vec<f64>> = thetas
        .iter()
        .zip(&failed)
        .map(|(t, &f)| if f { vec![-1.0, -1.0] } else { t.clone() })
        .collect();
    let cfg = targeted(0.1, 0);
    let counted = Batch::with_outcomes(&thetas, &rewards, &outcomes);
    let up = empowered_update(&q, &counted, &cfg, &square(), 0).unwrap();
    let t_counted = up.report.target.clone().unwrap();
    let flagged = counted.with_failures(&failed);
    let up = empowered_update(&q, &flagged, &cfg, &square(), 0).unwrap();
    let t = up.report.target.as_ref().unwrap();
    assert!(t_counted.reached, "{t_counted:?}");
    assert!((t_counted.achieved_entropy - t_counted.target_entropy).abs() <= 0.05);
    assert!(t.reps_entropy < t_counted.reps_entropy - 1.0, "{t:?}");
    assert!(!t.reached && t.beta > 100.0 * t_counted.beta, "{t:?}");
    assert!(t.reps_entropy < t.target_entropy - cfg.target_search.tolerance);
    // The reported entropy is the measure without the failed rollouts, of the chosen
    // weights, and the KL bound holds under it.
    let w = target_weights(&up.report.weights, &failed);
    assert_eq!(
        w.iter()
            .zip(&failed)
            .filter(|(&v, &f)| f && v != 0.0)
            .count(),
        0
    );
    let h = weighted_outcome_entropy(&outcomes, &w, &square());
    assert!(
        (h - t.achieved_entropy).abs() < 1e-12,
        "{h} {}",
        t.achieved_entropy
    );
    assert!(up.report.kl <= cfg.epsilon * (1.0 + 1e-9));
    // A flag per rollout or none.
    let err = empowered_update(
        &q,
        &counted.with_failures(&failed[..49]),
        &cfg,
        &square(),
        0,
    )
    .unwrap_err();
    assert!(format!("{err}").contains("failed"), "{err}");
}

#[test]
fn a_batch_too_failed_to_measure_takes_the_reps_step_and_says_so() {
    // 50 rollouts of a 3 cm policy, all but k failed. With k = 2 the two outcomes leave one
    // degree of freedom for a 2-D spread: no covariance, no measure, and the update takes
    // the β = 0 step, bit for bit the one of a target below REPS's spread (which the search
    // meets at β = 0). With k = 3 the target is measured and searched for as usual.
    let q = Gaussian::isotropic(vec![0.3, -0.2], 9e-4).unwrap();
    let thetas = empowered::sample_population(&q, 50, 11, 0);
    let rewards: Vec<f64> = thetas.iter().map(|t| reward(t)).collect();
    let batch = Batch::with_outcomes(&thetas, &rewards, &thetas);
    let cfg = targeted(0.1, 0);
    let below = empowered_update(&q, &batch, &targeted(1e-4, 0), &square(), 0).unwrap();
    assert_eq!(below.report.target.as_ref().unwrap().beta, 0.0);
    for k in [0, 1, 2] {
        let failed: Vec<bool> = (0..50).map(|i| i >= k).collect();
        let up = empowered_update(&q, &batch.with_failures(&failed), &cfg, &square(), 0).unwrap();
        let t = up.report.target.as_ref().unwrap();
        assert!(!t.measured && !t.reached, "k = {k}: {t:?}");
        assert_eq!((t.beta, t.evaluations), (0.0, 0));
        assert!(t.achieved_entropy.is_finite() && t.achieved_entropy < -300.0);
        assert_eq!(up.report.weights, below.report.weights, "k = {k}");
        assert_eq!(up.distribution.mean(), below.distribution.mean());
        assert!(up.report.kl <= cfg.epsilon * (1.0 + 1e-9));
        let note = up.report.notes.join("\n");
        assert!(
            note.contains("could not be measured") && note.contains(&format!("{k} of 50")),
            "{note}"
        );
        // The report says so in JSON; a measured one leaves the field out.
        let json = serde_json::to_value(t).unwrap();
        assert_eq!(json["measured"], serde_json::Value::Bool(false));
    }
    let failed: Vec<bool> = (0..50).map(|i| i >= 3).collect();
    let up = empowered_update(&q, &batch.with_failures(&failed), &cfg, &square(), 0).unwrap();
    let t = up.report.target.as_ref().unwrap();
    assert!(t.measured && t.evaluations > 0, "{t:?}");
    let json = serde_json::to_value(t).unwrap();
    assert!(json.get("measured").is_none(), "{json}");
    let back: empowered::TargetReport = serde_json::from_value(json).unwrap();
    assert!(back.measured);
}

#[test]
fn a_target_out_of_reach_takes_the_widest_step_and_says_so() {
    // From a 1 cm policy a 50 cm spread is many KL steps away.
    let q = Gaussian::isotropic(vec![0.0; 2], 1e-4).unwrap();
    let thetas = empowered::sample_population(&q, 50, 2, 0);
    let rewards: Vec<f64> = thetas.iter().map(|t| reward(t)).collect();
    let batch = Batch::with_outcomes(&thetas, &rewards, &thetas);
    let cfg = targeted(0.5, 0);
    let up = empowered_update(&q, &batch, &cfg, &square(), 0).unwrap();
    let t = up.report.target.as_ref().unwrap();
    assert!(!t.reached);
    assert!(up.report.kl <= cfg.epsilon * (1.0 + 1e-9));
    assert!(t.achieved_entropy < t.target_entropy);
    assert!(t.achieved_entropy > t.reps_entropy);
    assert!(up
        .report
        .notes
        .iter()
        .any(|n| n.contains("was not reached within the KL bound")));
    // Its step is the widest the search found: no β it tried gave more entropy than the
    // chosen one, so a fixed β at the cap gives no more.
    let capped = EmpoweredConfig {
        beta: t.beta,
        ..Default::default()
    };
    let fixed = empowered_update(&q, &batch, &capped, &square(), 0).unwrap();
    let h_fixed = weighted_outcome_entropy(&thetas, &fixed.report.weights, &square());
    assert!(h_fixed <= t.achieved_entropy + 1e-9);
}

#[test]
fn infeasible_and_malformed_targets_are_refused_with_the_reason() {
    let q = Gaussian::isotropic(vec![0.0; 2], 0.01).unwrap();
    // A spread above half the side of the box: no outcome distribution has it.
    let err = EmpoweredSkills::new(q.clone(), square(), targeted(1.01, 0)).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("infeasible") && msg.contains("faces"), "{msg}");
    EmpoweredSkills::new(q.clone(), square(), targeted(0.99, 0)).unwrap();
    let both = EmpoweredConfig {
        target_outcome_entropy: Some(-3.0),
        target_outcome_std: Some(vec![0.1, 0.1]),
        ..Default::default()
    };
    assert!(both
        .validate()
        .unwrap_err()
        .to_string()
        .contains("give one"));
    let wrong_len = EmpoweredConfig {
        target_outcome_std: Some(vec![0.1]),
        ..Default::default()
    };
    assert!(EmpoweredSkills::new(q.clone(), square(), wrong_len).is_err());
    let std_on_finite = EmpoweredConfig {
        target_outcome_std: Some(vec![0.1]),
        ..Default::default()
    };
    let err =
        EmpoweredSkills::new(q, OutcomeSpace::Finite { categories: 3 }, std_on_finite).unwrap_err();
    assert!(err.to_string().contains("continuous"), "{err}");
    let json = r#"{"target_outcome_std": [0.1, -0.2]}"#;
    let cfg: EmpoweredConfig = serde_json::from_str(json).unwrap();
    assert!(cfg
        .validate()
        .unwrap_err()
        .to_string()
        .contains("target_outcome_std[1]"));
}

#[test]
fn finite_outcomes_take_an_entropy_target() {
    // Three categories by the sign of θ₀; the reward prefers category 0.
    let q = Gaussian::isotropic(vec![0.0; 2], 0.25).unwrap();
    let cat = |t: &[f64]| {
        vec![if t[0] < -0.3 {
            0.0
        } else if t[0] < 0.3 {
            1.0
        } else {
            2.0
        }]
    };
    let space = OutcomeSpace::Finite { categories: 3 };
    let cfg = EmpoweredConfig {
        target_outcome_entropy: Some(0.9),
        ..Default::default()
    };
    let thetas = empowered::sample_population(&q, 50, 4, 0);
    let outcomes: Vec<Vec<f64>> = thetas.iter().map(|t| cat(t)).collect();
    let rewards: Vec<f64> = outcomes.iter().map(|o| -o[0]).collect();
    let up = empowered_update(
        &q,
        &Batch::with_outcomes(&thetas, &rewards, &outcomes),
        &cfg,
        &space,
        0,
    )
    .unwrap();
    let t = up.report.target.unwrap();
    assert!(up.report.kl <= cfg.epsilon * (1.0 + 1e-9));
    assert!(t.reached, "{t:?}");
    assert!(t.achieved_entropy >= 0.9 - 0.05 && t.achieved_entropy <= 3f64.ln());
    let too_wide = EmpoweredConfig {
        target_outcome_entropy: Some(1.2),
        ..Default::default()
    };
    assert!(EmpoweredSkills::new(q, space, too_wide).is_err());
}

#[test]
fn the_warm_start_survives_serialisation() {
    let cfg = targeted(0.1, 5);
    let q = Gaussian::isotropic(vec![0.0; 2], 0.09).unwrap();
    let mut a = EmpoweredSkills::new(q, square(), cfg).unwrap();
    for _ in 0..3 {
        let thetas = a.ask();
        let rewards: Vec<f64> = thetas.iter().map(|t| reward(t)).collect();
        a.tell(&Batch::with_outcomes(&thetas, &rewards, &thetas))
            .unwrap();
    }
    let mut b: EmpoweredSkills = serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
    let thetas = a.ask();
    assert_eq!(thetas, b.ask());
    let rewards: Vec<f64> = thetas.iter().map(|t| reward(t)).collect();
    let batch = Batch::with_outcomes(&thetas, &rewards, &thetas);
    assert_eq!(a.tell(&batch).unwrap(), b.tell(&batch).unwrap());
}

mod contextual {
    use empowered::contextual::target::conditional_outcome_entropy;
    use empowered::contextual::{
        contextual_empowered_update, ContextualBatch, ContextualEmpoweredConfig,
        ContextualEmpoweredSkills, ContextualReps, ContextualRepsConfig, ContextualSearchAlgorithm,
        LinearGaussianPolicy,
    };
    use empowered::empowered::target::entropy_of_std;
    use empowered::{BoxRegion, Gaussian, QuadratureConfig};

    fn region() -> BoxRegion {
        BoxRegion::new(vec![-2.0; 2], vec![2.0; 2]).unwrap()
    }

    fn contexts(t: usize) -> Vec<Vec<f64>> {
        (0..40)
            .map(|i| vec![((i * 7 + t) % 11) as f64 / 5.0 - 1.0])
            .collect()
    }

    /// θ should track (c, −c): the optimum is one point per context.
    fn rewards(thetas: &[Vec<f64>], cs: &[Vec<f64>]) -> Vec<f64> {
        thetas
            .iter()
            .zip(cs)
            .map(|(t, c)| -((t[0] - c[0]).powi(2) + (t[1] + c[0]).powi(2)))
            .collect()
    }

    fn config(std: f64) -> ContextualEmpoweredConfig {
        ContextualEmpoweredConfig {
            target_outcome_std: Some(vec![std, std]),
            seed: 2,
            quadrature: QuadratureConfig {
                grid_points_per_dim: 16,
                ..QuadratureConfig::default()
            },
            ..ContextualEmpoweredConfig::default()
        }
    }

    fn policy(var: f64) -> LinearGaussianPolicy {
        LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0; 2], var).unwrap(), 1).unwrap()
    }

    #[test]
    fn contextual_target_keeps_the_kl_bound() {
        for (std, var) in [(0.05, 0.09), (0.3, 0.0025)] {
            let cfg = config(std);
            let h = entropy_of_std(&[std, std]).unwrap();
            let mut es =
                ContextualEmpoweredSkills::new(policy(var), region(), cfg.clone()).unwrap();
            let mut last_h = f64::NAN;
            for t in 0..25 {
                let cs = contexts(t);
                let thetas = es.ask(&cs).unwrap();
                let r = rewards(&thetas, &cs);
                let report = es
                    .tell(&ContextualBatch::with_outcomes(&cs, &thetas, &r, &thetas))
                    .unwrap();
                assert!(
                    report.kl <= cfg.epsilon * (1.0 + 1e-9),
                    "σ* = {std}, update {t}: KL {} > ε",
                    report.kl
                );
                let target = report
                    .target
                    .as_ref()
                    .expect("a targeted update reports it");
                assert!((target.target_entropy - h).abs() < 1e-12);
                assert!(target.beta >= 0.0 && target.beta.is_finite());
                let w = vec![1.0 / thetas.len() as f64; thetas.len()];
                last_h = conditional_outcome_entropy(&thetas, &cs, &w);
            }
            // The policy's conditional spread ends near the target (the reward alone
            // would shrink it to nothing, and 25 steps reach 30 cm from 5 cm).
            assert!(
                (last_h - h).abs() < 0.5,
                "σ* = {std}: E_c H(O | c) of the last batch {last_h:.3}, target {h:.3}"
            );
        }
    }

    #[test]
    fn a_contextual_batch_whose_contexts_keep_one_success_each_takes_the_reps_step() {
        // 40 rollouts over 11 distinct contexts, all failed but the first rollout of each
        // context: every context's mean takes its one success, no residual is left, and
        // the update takes the β = 0 step of a target below cREPS's spread, bit for bit.
        // One more success in one context leaves one degree of freedom, still short of 2.
        let cs = contexts(0);
        let mut first = std::collections::HashSet::new();
        let only_one: Vec<bool> = cs.iter().map(|c| !first.insert(c[0].to_bits())).collect();
        assert_eq!(only_one.iter().filter(|&&f| !f).count(), 11);
        let second = cs
            .iter()
            .enumerate()
            .position(|(i, c)| only_one[i] && c == &cs[0])
            .unwrap();
        let mut one_more = only_one.clone();
        one_more[second] = false;
        let thetas = ContextualEmpoweredSkills::new(policy(0.09), region(), config(0.1))
            .unwrap()
            .ask(&cs)
            .unwrap();
        let r = rewards(&thetas, &cs);
        let batch = ContextualBatch::with_outcomes(&cs, &thetas, &r, &thetas);
        let tell = |cfg: ContextualEmpoweredConfig, failed: Option<&[bool]>| {
            let mut es = ContextualEmpoweredSkills::new(policy(0.09), region(), cfg).unwrap();
            let b = match failed {
                Some(f) => batch.with_failures(f),
                None => batch,
            };
            let report = es.tell(&b).unwrap();
            (report, es.ask(&cs).unwrap())
        };
        let (below, below_next) = tell(config(1e-4), None);
        assert_eq!(below.target.as_ref().unwrap().beta, 0.0);
        for failed in [&only_one, &one_more] {
            let (report, next) = tell(config(0.1), Some(failed));
            let t = report.target.as_ref().unwrap();
            assert!(!t.measured && !t.reached && t.beta == 0.0, "{t:?}");
            assert!(t.achieved_entropy.is_finite());
            assert_eq!(report.weights, below.weights);
            assert_eq!(next, below_next);
            assert!(report.kl <= config(0.1).epsilon * (1.0 + 1e-9));
            assert!(report
                .notes
                .iter()
                .any(|n| n.contains("could not be measured")));
        }
        // Two more: two degrees of freedom, a 2-D spread measured and searched for.
        let mut measurable = one_more.clone();
        let third = cs
            .iter()
            .enumerate()
            .filter(|(i, c)| one_more[*i] && *c == &cs[1])
            .map(|(i, _)| i)
            .next()
            .unwrap();
        measurable[third] = false;
        let (report, _) = tell(config(0.1), Some(&measurable));
        let t = report.target.as_ref().unwrap();
        assert!(t.measured && t.evaluations > 0, "{t:?}");
    }

    /// `updates` updates under the target `std` with `per` rollouts of each of 10 contexts,
    /// sampling seed `seed`, outcomes `outcome(θ, c)` and rewards `reward(θ, c)`, the KL
    /// bound asserted in each: the algorithm, and the last batch's contexts and outcomes.
    fn run_repeated(
        std: f64,
        (updates, per, seed): (usize, usize, u64),
        outcome: impl Fn(&[f64], &[f64]) -> Vec<f64>,
        reward: impl Fn(&[f64], &[f64]) -> f64,
    ) -> (ContextualEmpoweredSkills, Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let cfg = ContextualEmpoweredConfig {
            seed,
            ..config(std)
        };
        let mut es = ContextualEmpoweredSkills::new(policy(0.09), region(), cfg.clone()).unwrap();
        let mut last = (Vec::new(), Vec::new());
        for t in 0..updates {
            let cs: Vec<Vec<f64>> = contexts(t)[..10]
                .iter()
                .flat_map(|c| std::iter::repeat_n(c.clone(), per))
                .collect();
            let thetas = es.ask(&cs).unwrap();
            let outcomes: Vec<Vec<f64>> =
                thetas.iter().zip(&cs).map(|(t, c)| outcome(t, c)).collect();
            let r: Vec<f64> = thetas.iter().zip(&cs).map(|(t, c)| reward(t, c)).collect();
            let report = es
                .tell(&ContextualBatch::with_outcomes(&cs, &thetas, &r, &outcomes))
                .unwrap();
            assert!(
                report.kl <= cfg.epsilon * (1.0 + 1e-9),
                "update {t}: KL {}",
                report.kl
            );
            last = (cs, outcomes);
        }
        (es, last.0, last.1)
    }

    #[test]
    fn repeated_contexts_hold_the_target_within_them_where_the_mean_bends() {
        // The outcome bends with the context, o = (θ₀ + 3c², θ₁); a policy linear in c
        // cannot follow the bend, so around a mean linear in c the bend reads as
        // spread. Four rollouts of each of 10 contexts measure the spread within them.
        let std = 0.1;
        let h = entropy_of_std(&[std, std]).unwrap();
        let (_, cs, outcomes) = run_repeated(
            std,
            (25, 4, config(std).seed),
            |t, c| vec![t[0] + 3.0 * c[0] * c[0], t[1]],
            |t, c| -((t[0] - c[0]).powi(2) + (t[1] + c[0]).powi(2)),
        );
        let w = vec![1.0 / cs.len() as f64; cs.len()];
        let within = conditional_outcome_entropy(&outcomes, &cs, &w);
        // The same batch told as distinct contexts (shifted by a rounding error).
        let apart: Vec<Vec<f64>> = cs
            .iter()
            .enumerate()
            .map(|(i, c)| vec![c[0] + 1e-12 * i as f64])
            .collect();
        let single = conditional_outcome_entropy(&outcomes, &apart, &w);
        assert!(
            (within - h).abs() < 0.5,
            "within the contexts {within:.3}, target {h:.3}"
        );
        assert!(
            single > within + 0.5,
            "one rollout per context {single:.3}, within {within:.3}"
        );
    }

    #[test]
    fn clouds_that_turn_with_the_context_hold_the_mean_of_their_entropies() {
        // o = R(π/2·c)·θ: each context turns the policy's cloud, and a reward that pins θ₁
        // a hundred times harder than θ₀ stretches it, so pooled over the contexts the
        // clouds read rounder, and wider, than each is. A rotation keeps the volume, so
        // every context's outcome entropy is the policy's own: that is what must end at
        // h*, with the pooled spread above it. Around the pooled measure alone the policy
        // ended 3.5 nats below h* (seed 2).
        //
        // With the gap it ends below h* still, by a nat on average: measured on seeds 0–11
        // (2026-12-22), −1.03 (−0.38 to −2.18) with the jackknifed gap, −0.92 (−0.33 to
        // −2.69) with the Wishart correction alone. The gap is not what falls short: on
        // the last three batches of seeds 0–7 it read the sampling policy's own gap (2,000
        // rollouts per context) to +0.01 nats on average (−0.50 to +0.47). The policy fit
        // does: where an update met h* on its reweighted batch (10 of the last four of
        // seeds 0–4), the policy fitted to those weights came out 0.85 nats narrower on
        // average (0.19 to 1.57). Asserted over seeds 0–7: the mean shortfall below 1.5
        // nats, no seed beyond the 0.5-nat band on the wide side, and the clouds' turning
        // in every seed.
        let std = 0.1;
        let h = entropy_of_std(&[std, std]).unwrap();
        let mut errors = Vec::new();
        for seed in 0..8 {
            let (es, cs, outcomes) = run_repeated(
                std,
                (30, 5, seed),
                |t, c| {
                    let (s, co) = (std::f64::consts::FRAC_PI_2 * c[0]).sin_cos();
                    vec![co * t[0] - s * t[1], s * t[0] + co * t[1]]
                },
                |t, c| -((t[0] - c[0]).powi(2) + 100.0 * (t[1] + c[0]).powi(2)),
            );
            let pooled = conditional_outcome_entropy(&outcomes, &cs, &vec![1.0 / 50.0; 50]);
            let own = es.policy().entropy();
            assert!(
                own < h + 0.5 && pooled > own + 0.3,
                "seed {seed}: per-context entropy {own:.3}, pooled {pooled:.3}, target {h:.3}"
            );
            errors.push(own - h);
        }
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        assert!(mean > -1.5, "mean error {mean:.3} nats: {errors:.3?}");
    }

    #[test]
    fn a_contextual_target_below_creps_gives_creps() {
        let q = policy(0.09);
        let cs = contexts(0);
        let thetas = q.sample_batch(&cs, 3, 0).unwrap();
        let r = rewards(&thetas, &cs);
        let l0 = q.cov().clone().cholesky().unwrap().l();
        let cfg = ContextualEmpoweredConfig {
            target_outcome_entropy: Some(-30.0),
            ..config(0.1)
        };
        let cfg = ContextualEmpoweredConfig {
            target_outcome_std: None,
            ..cfg
        };
        let batch = ContextualBatch::with_outcomes(&cs, &thetas, &r, &thetas);
        let up = contextual_empowered_update(&q, &l0, &batch, &cfg, &region(), 0).unwrap();
        let t = up.report.target.as_ref().unwrap();
        assert_eq!((t.beta, t.evaluations), (0.0, 0));
        let mut creps = ContextualReps::new(
            q,
            ContextualRepsConfig {
                epsilon: cfg.epsilon,
                seed: cfg.seed,
                ..ContextualRepsConfig::default()
            },
        )
        .unwrap();
        let reps = creps.tell(&ContextualBatch::new(&cs, &thetas, &r)).unwrap();
        assert_eq!(up.report.weights, reps.weights);
    }

    #[test]
    fn an_infeasible_contextual_target_is_refused() {
        let err = ContextualEmpoweredSkills::new(policy(0.01), region(), config(2.5)).unwrap_err();
        assert!(err.to_string().contains("infeasible"), "{err}");
        let both = ContextualEmpoweredConfig {
            target_outcome_entropy: Some(-1.0),
            ..config(0.1)
        };
        assert!(both
            .validate()
            .unwrap_err()
            .to_string()
            .contains("give one"));
    }
}
