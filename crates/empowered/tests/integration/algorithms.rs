//! Whole-algorithm properties: invariances, the β → 0 limit, determinism, the toy problem.

use empowered::metrics::gaussian_fit_entropy;
use empowered::outcome::{BoxRegion, OutcomeSpace};
use empowered::{
    empowered_update, reps_update, Batch, EmpoweredConfig, EmpoweredSkills, Error, Gaussian, Reps,
    RepsConfig, SearchAlgorithm,
};
use rayon::prelude::*;

fn toy_reward(t: &[f64]) -> f64 {
    -((t[0] - 0.4).powi(2) + (t[1] + 0.2).powi(2))
}

fn square() -> OutcomeSpace {
    OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap())
}

fn batch_of(q: &Gaussian, seed: u64) -> (Vec<Vec<f64>>, Vec<f64>) {
    let thetas = empowered::sample_population(q, 50, seed, 0);
    let rewards = thetas.iter().map(|t| toy_reward(t)).collect();
    (thetas, rewards)
}

#[test]
fn reps_is_invariant_to_affine_reward_transforms() {
    let q = Gaussian::isotropic(vec![0.0; 2], 0.3).unwrap();
    for seed in 0..20 {
        let (thetas, rewards) = batch_of(&q, seed);
        // Offsets large against a·range cancel digits in the caller's own arithmetic, so
        // keep them moderate; the update itself standardises exactly.
        let (a, b) = (0.5 + seed as f64 * 37.0, -10.0 + seed as f64);
        let scaled: Vec<f64> = rewards.iter().map(|r| a * r + b).collect();
        let cfg = RepsConfig::default();
        let (g1, r1) = reps_update(&q, &Batch::new(&thetas, &rewards), &cfg, 0).unwrap();
        let (g2, r2) = reps_update(&q, &Batch::new(&thetas, &scaled), &cfg, 0).unwrap();
        for (w1, w2) in r1.weights.iter().zip(&r2.weights) {
            assert!((w1 - w2).abs() < 1e-10, "seed {seed}: {w1} vs {w2}");
        }
        assert!(g1.kl(&g2) < 1e-12);
        // η scales with the rewards.
        assert!((r2.eta.unwrap() / r1.eta.unwrap() - a).abs() < 1e-6 * a);
    }
}

#[test]
fn empowered_with_vanishing_beta_gives_the_reps_weights() {
    let q = Gaussian::isotropic(vec![0.0; 2], 0.3).unwrap();
    for seed in 0..10 {
        let (thetas, rewards) = batch_of(&q, seed);
        let (_, reps) = reps_update(
            &q,
            &Batch::new(&thetas, &rewards),
            &RepsConfig::default(),
            0,
        )
        .unwrap();
        for beta in [0.0, 1e-10, 1e-8] {
            let cfg = EmpoweredConfig {
                beta,
                ..Default::default()
            };
            let up = empowered_update(
                &q,
                &Batch::with_outcomes(&thetas, &rewards, &thetas),
                &cfg,
                &square(),
                0,
            )
            .unwrap();
            let diff = up
                .report
                .weights
                .iter()
                .zip(&reps.weights)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                diff < 1e-6,
                "seed {seed} β {beta}: max weight difference {diff}"
            );
        }
    }
}

#[test]
fn updates_respect_the_kl_bound_across_random_batches() {
    for seed in 0..60 {
        let q = Gaussian::isotropic(vec![0.1 * seed as f64 % 0.5; 2], 0.05 + 0.01 * seed as f64)
            .unwrap();
        let (thetas, rewards) = batch_of(&q, seed);
        let eps = [0.05, 0.2, 0.5, 1.0, 2.0][seed as usize % 5];
        let beta = [1e-3, 0.01, 0.1, 1.0, 10.0][(seed as usize / 5) % 5];
        let cfg = EmpoweredConfig {
            beta,
            epsilon: eps,
            ..Default::default()
        };
        let up = empowered_update(
            &q,
            &Batch::with_outcomes(&thetas, &rewards, &thetas),
            &cfg,
            &square(),
            0,
        )
        .unwrap();
        assert!(
            up.report.kl <= eps * (1.0 + 1e-3),
            "seed {seed}: kl {} > ε {eps}",
            up.report.kl
        );
        let s: f64 = up.report.weights.iter().sum();
        assert!((s - 1.0).abs() < 1e-12);
        assert!(up.distribution.entropy().is_finite());
    }
}

fn run_toy(
    alg: &mut dyn SearchAlgorithm,
    iterations: usize,
    threads: usize,
) -> (f64, f64, Gaussian) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mut last = (0.0, 0.0);
    for _ in 0..iterations {
        let thetas = alg.ask();
        let rewards: Vec<f64> = pool.install(|| thetas.par_iter().map(|t| toy_reward(t)).collect());
        let outcomes: Vec<Vec<f64>> = thetas
            .iter()
            .map(|t| t.iter().map(|v| v.clamp(-1.0, 1.0)).collect())
            .collect();
        alg.tell(&Batch::with_outcomes(&thetas, &rewards, &outcomes))
            .unwrap();
        last = (
            gaussian_fit_entropy(&outcomes),
            rewards.iter().sum::<f64>() / rewards.len() as f64,
        );
    }
    (last.0, last.1, alg.distribution().clone())
}

#[test]
fn toy_problem_empowered_keeps_outcome_entropy_at_a_small_cost_in_reward() {
    let q = Gaussian::isotropic(vec![0.0; 2], 0.25).unwrap();
    let mut reps = Reps::new(
        q.clone(),
        RepsConfig {
            seed: 5,
            ..Default::default()
        },
    )
    .unwrap();
    let (h_reps, r_reps, _) = run_toy(&mut reps, 50, 2);
    // Rewards here are O(0.1): β = 0.05 is "large" (the reward lost to spread of σ² per
    // axis is 2σ², the entropy gained ln σ²).
    let cfg = EmpoweredConfig {
        beta: 0.05,
        seed: 5,
        ..Default::default()
    };
    let mut es = EmpoweredSkills::new(q, square(), cfg).unwrap();
    let (h_es, r_es, _) = run_toy(&mut es, 50, 2);
    eprintln!("toy: REPS H {h_reps:.3} R {r_reps:.4}; ES H {h_es:.3} R {r_es:.4}");
    assert!(
        h_es >= h_reps + 2.0,
        "outcome entropy {h_es} vs REPS {h_reps}"
    );
    // Margin: the mean reward stays within 0.1 of REPS (the reward range over the
    // region is about 3).
    assert!(r_es >= r_reps - 0.1, "reward {r_es} vs REPS {r_reps}");
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let q = Gaussian::isotropic(vec![0.0; 2], 0.25).unwrap();
    let cfg = EmpoweredConfig {
        beta: 0.05,
        seed: 9,
        ..Default::default()
    };
    let mut a = EmpoweredSkills::new(q.clone(), square(), cfg.clone()).unwrap();
    let mut b = EmpoweredSkills::new(q, square(), cfg).unwrap();
    let (ha, ra, ga) = run_toy(&mut a, 10, 1);
    let (hb, rb, gb) = run_toy(&mut b, 10, 4);
    assert_eq!(ha.to_bits(), hb.to_bits());
    assert_eq!(ra.to_bits(), rb.to_bits());
    assert_eq!(ga, gb);
}

#[test]
fn finite_outcomes_spread_over_categories() {
    // Outcome = quadrant of θ; reward prefers quadrant 0 (θ > 0, θ > 0).
    let quadrant =
        |t: &[f64]| -> f64 { ((t[0] < 0.0) as usize + 2 * (t[1] < 0.0) as usize) as f64 };
    let space = OutcomeSpace::Finite { categories: 4 };
    let q = Gaussian::isotropic(vec![0.3, 0.3], 0.25).unwrap();
    let mut counts = Vec::new();
    for beta in [0.0, 0.5] {
        let cfg = EmpoweredConfig {
            beta,
            seed: 3,
            ..Default::default()
        };
        let mut es = EmpoweredSkills::new(q.clone(), space.clone(), cfg).unwrap();
        let mut outcomes = Vec::new();
        for _ in 0..30 {
            let thetas = es.ask();
            let rewards: Vec<f64> = thetas
                .iter()
                .map(|t| -((t[0] - 0.5).powi(2) + (t[1] - 0.5).powi(2)))
                .collect();
            outcomes = thetas.iter().map(|t| vec![quadrant(t)]).collect();
            let rep = es
                .tell(&Batch::with_outcomes(&thetas, &rewards, &outcomes))
                .unwrap();
            assert!(rep.kl <= 0.5 * (1.0 + 1e-3));
        }
        let other = outcomes.iter().filter(|o| o[0] != 0.0).count();
        counts.push(other);
    }
    assert!(
        counts[1] > counts[0] + 5,
        "samples outside quadrant 0: β=0 {} vs β>0 {}",
        counts[0],
        counts[1]
    );
}

#[test]
fn bad_input_gives_clear_errors() {
    let q = Gaussian::isotropic(vec![0.0; 2], 0.3).unwrap();
    let (thetas, rewards) = batch_of(&q, 1);
    let cfg = EmpoweredConfig::default();
    let sq = square();
    let upd = |t: &[Vec<f64>], r: &[f64], o: &[Vec<f64>], c: &EmpoweredConfig| {
        empowered_update(&q, &Batch::with_outcomes(t, r, o), c, &sq, 0)
    };
    let mut bad = rewards.clone();
    bad[3] = f64::NAN;
    assert!(matches!(
        upd(&thetas, &bad, &thetas, &cfg),
        Err(Error::NonFinite { .. })
    ));
    bad[3] = f64::INFINITY;
    assert!(matches!(
        upd(&thetas, &bad, &thetas, &cfg),
        Err(Error::NonFinite { .. })
    ));
    let mut bad_o = thetas.clone();
    bad_o[0][1] = f64::NAN;
    assert!(matches!(
        upd(&thetas, &rewards, &bad_o, &cfg),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        upd(&thetas, &rewards[..10], &thetas, &cfg),
        Err(Error::LengthMismatch { .. })
    ));
    assert!(matches!(
        upd(&thetas[..1], &rewards[..1], &thetas[..1], &cfg),
        Err(Error::TooFewSamples { .. })
    ));
    let c = EmpoweredConfig {
        epsilon: 0.0,
        ..Default::default()
    };
    assert!(matches!(
        upd(&thetas, &rewards, &thetas, &c),
        Err(Error::InvalidParameter { .. })
    ));
    let c = EmpoweredConfig {
        beta: -1.0,
        ..Default::default()
    };
    assert!(matches!(
        upd(&thetas, &rewards, &thetas, &c),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(BoxRegion::new(vec![0.0, 1.0], vec![1.0, 1.0]).is_err());
    assert!(BoxRegion::new(vec![], vec![]).is_err());
    // Equal rewards still give a valid update.
    let flat = vec![-3.0; 50];
    let up = upd(&thetas, &flat, &thetas, &cfg).unwrap();
    assert!(up.report.kl <= cfg.epsilon * (1.0 + 1e-3));
    let (g, rep) = reps_update(&q, &Batch::new(&thetas, &flat), &RepsConfig::default(), 0).unwrap();
    assert!(rep.kl < 1e-12 && g.entropy().is_finite());
    // Outcomes outside the box are clamped and counted.
    let mut far = thetas.clone();
    far[0] = vec![5.0, 0.0];
    far[1] = vec![0.0, -7.0];
    let outside = far
        .iter()
        .filter(|o| o.iter().any(|v| v.abs() > 1.0))
        .count();
    assert!(outside >= 2);
    let up = upd(&thetas, &rewards, &far, &cfg).unwrap();
    assert_eq!(up.report.clamped_outcomes, outside);
}
