//! CMA-ES: convergence on sphere and Rosenbrock, determinism, ask/tell contract.

use empowered::{Batch, CmaEs, CmaEsConfig, Error, SearchAlgorithm, SolverStatus};

fn sphere(t: &[f64]) -> f64 {
    t.iter().map(|x| x * x).sum()
}

fn rosenbrock(t: &[f64]) -> f64 {
    t.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Evaluations until f(mean) < target, or `None` when the budget runs out.
fn evaluations_to_target(
    es: &mut CmaEs,
    f: fn(&[f64]) -> f64,
    target: f64,
    budget: usize,
) -> Option<usize> {
    let mut evals = 0;
    while evals < budget {
        if f(es.distribution().mean().as_slice()) < target {
            return Some(evals);
        }
        let thetas = es.ask();
        let rewards: Vec<f64> = thetas.iter().map(|t| -f(t)).collect();
        evals += thetas.len();
        es.tell(&Batch::new(&thetas, &rewards)).unwrap();
    }
    None
}

/// Runs `seeds` independent starts and returns how many missed the target.
fn failures(d: usize, f: fn(&[f64]) -> f64, x0: f64, budget: usize, seeds: u64) -> usize {
    (0..seeds)
        .filter(|&seed| {
            let config = CmaEsConfig {
                sigma0: 0.5,
                seed,
                ..CmaEsConfig::default()
            };
            let mut es = CmaEs::new(vec![x0; d], config).unwrap();
            evaluations_to_target(&mut es, f, 1e-10, budget).is_none()
        })
        .count()
}

// Budgets are about 1.5 times the evaluations measured on seeds 0..5 (sphere: 10-D
// ~1 600, 30-D ~4 300; Rosenbrock from the origin: 10-D ~6 500, 30-D ~46 000), and the
// target is f(mean) < 1e-10.

#[test]
fn sphere_10_and_30_dimensions() {
    assert_eq!(failures(10, sphere, 1.0, 2_500, 10), 0);
    assert_eq!(failures(30, sphere, 1.0, 6_500, 10), 0);
}

#[test]
fn rosenbrock_10_dimensions() {
    // Rosenbrock has a local minimum near θ₀ = −1; allow one start in ten to find it.
    assert!(failures(10, rosenbrock, 0.0, 10_000, 10) <= 1);
}

#[test]
fn rosenbrock_30_dimensions() {
    assert!(failures(30, rosenbrock, 0.0, 70_000, 4) <= 1);
}

#[test]
fn same_seed_gives_identical_runs() {
    let run = |seed| {
        let config = CmaEsConfig {
            sigma0: 0.3,
            seed,
            ..CmaEsConfig::default()
        };
        let mut es = CmaEs::new(vec![0.5; 6], config).unwrap();
        let mut reports = Vec::new();
        for _ in 0..30 {
            let thetas = es.ask();
            let rewards: Vec<f64> = thetas.iter().map(|t| -rosenbrock(t)).collect();
            reports.push(es.tell(&Batch::new(&thetas, &rewards)).unwrap());
        }
        (es.distribution().clone(), reports)
    };
    let (a, ra) = run(4);
    let (b, rb) = run(4);
    assert_eq!(a, b);
    assert_eq!(ra, rb);
    let (c, _) = run(5);
    assert_ne!(a, c);
}

#[test]
fn ask_draws_from_the_reported_distribution_by_index() {
    let mut es = CmaEs::new(vec![0.0; 3], CmaEsConfig::default()).unwrap();
    let a = es.ask();
    assert_eq!(a.len(), es.population_size());
    assert_eq!(a, es.ask(), "ask without tell must not advance the streams");
    let want = empowered::sample_population(es.distribution(), a.len(), 0, 0);
    assert_eq!(a, want);
}

#[test]
fn outcomes_are_ignored() {
    let mut a = CmaEs::new(vec![1.0; 4], CmaEsConfig::default()).unwrap();
    let mut b = a.clone();
    let thetas = a.ask();
    let rewards: Vec<f64> = thetas.iter().map(|t| -sphere(t)).collect();
    let outcomes: Vec<Vec<f64>> = thetas.iter().map(|t| vec![t[0] * 7.0, -3.0]).collect();
    let ra = a.tell(&Batch::new(&thetas, &rewards)).unwrap();
    let rb = b
        .tell(&Batch::with_outcomes(&thetas, &rewards, &outcomes))
        .unwrap();
    assert_eq!(ra, rb);
    assert_eq!(a.distribution(), b.distribution());
}

#[test]
fn tell_uses_the_given_thetas_and_maximises() {
    // Hand-made samples: the best one (highest reward) pulls the mean towards it.
    let mut es = CmaEs::new(
        vec![0.0, 0.0],
        CmaEsConfig {
            population_size: Some(4),
            ..CmaEsConfig::default()
        },
    )
    .unwrap();
    let thetas = vec![
        vec![1.0, 0.0],
        vec![-1.0, 0.0],
        vec![0.0, 1.0],
        vec![0.0, -1.0],
    ];
    let rewards = [5.0, -5.0, 1.0, 0.0];
    let w = es.weights().to_vec();
    assert_eq!(w.len(), 2);
    let report = es.tell(&Batch::new(&thetas, &rewards)).unwrap();
    let m = es.distribution().mean();
    // m' = m + σ·Σ w_i y_i = w_1·(1, 0) + w_2·(0, 1) with c_m = 1.
    assert!(
        (m[0] - w[0]).abs() < 1e-12 && (m[1] - w[1]).abs() < 1e-12,
        "{m}"
    );
    assert_eq!(report.solver_status, SolverStatus::NotApplicable);
    assert_eq!(report.algorithm, "cmaes");
    assert!(report.entropy_before.is_finite() && report.entropy_after.is_finite());
    assert!(
        (report.kl
            - es.distribution()
                .kl(&empowered::Gaussian::isotropic(vec![0.0; 2], 0.25).unwrap()))
        .abs()
            < 1e-12
    );
}

#[test]
fn bad_input_is_an_error() {
    for sigma0 in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let err = CmaEs::new(
            vec![0.0; 2],
            CmaEsConfig {
                sigma0,
                ..CmaEsConfig::default()
            },
        )
        .unwrap_err();
        assert!(matches!(err, Error::InvalidParameter { ref name, .. } if name == "sigma0"));
    }
    let err = CmaEs::new(
        vec![0.0; 2],
        CmaEsConfig {
            population_size: Some(1),
            ..CmaEsConfig::default()
        },
    )
    .unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { ref name, .. } if name == "population_size"));
    assert!(CmaEs::new(vec![], CmaEsConfig::default()).is_err());
    assert!(CmaEs::new(vec![f64::NAN], CmaEsConfig::default()).is_err());

    let mut es = CmaEs::new(vec![0.0; 3], CmaEsConfig::default()).unwrap();
    let before = es.clone();
    let thetas = es.ask();
    let mut rewards: Vec<f64> = thetas.iter().map(|t| -sphere(t)).collect();
    rewards[2] = f64::NAN;
    assert!(matches!(
        es.tell(&Batch::new(&thetas, &rewards)),
        Err(Error::NonFinite { .. })
    ));
    rewards[2] = f64::INFINITY;
    assert!(es.tell(&Batch::new(&thetas, &rewards)).is_err());
    // Too few samples for the recombination.
    assert!(es.tell(&Batch::new(&thetas[..3], &rewards[..3])).is_err());
    assert_eq!(es.iteration(), 0);
    assert_eq!(es.distribution(), before.distribution());
}

#[test]
fn config_rejects_unknown_fields() {
    assert!(serde_json::from_str::<CmaEsConfig>(r#"{"sigma0": 1.0, "lambda": 10}"#).is_err());
    let c: CmaEsConfig = serde_json::from_str(r#"{"population_size": 12}"#).unwrap();
    assert_eq!(c.population_for(5), 12);
    assert_eq!(CmaEsConfig::default().population_for(10), 10);
    assert_eq!(CmaEsConfig::default().population_for(30), 14);
}

fn rastrigin(t: &[f64]) -> f64 {
    10.0 * t.len() as f64
        + t.iter()
            .map(|x| x * x - 10.0 * (2.0 * std::f64::consts::PI * x).cos())
            .sum::<f64>()
}

/// Runs `generations` of CMA-ES on Rastrigin-10 and returns the first termination
/// criteria reported, with their generation.
fn rastrigin_run(config: CmaEsConfig, generations: usize) -> (CmaEs, Option<(usize, Vec<String>)>) {
    let mut es = CmaEs::new(vec![3.0; 10], config).unwrap();
    let mut first = None;
    for g in 0..generations {
        let thetas = es.ask();
        let rewards: Vec<f64> = thetas.iter().map(|t| -rastrigin(t)).collect();
        let report = es
            .tell(&Batch::new(&thetas, &rewards))
            .unwrap_or_else(|e| panic!("generation {g}: {e}"));
        if first.is_none() && !report.termination.is_empty() {
            first = Some((g, report.termination.clone()));
        }
    }
    (es, first)
}

#[test]
fn rastrigin_survives_long_stagnation() {
    // Issue 10: at λ = 50, after 2,200–4,500 generations in a local optimum of
    // Rastrigin-10, `tell` failed with "not symmetric positive definite" (condition
    // number 2.9e16 – 1.6e17, seeds 0–3). The condition limit keeps C positive definite,
    // and the termination criteria say long before that the search has converged.
    for active in [false, true] {
        for seed in 0..4 {
            let config = CmaEsConfig {
                sigma0: 2.0,
                seed,
                population_size: Some(50),
                active,
                ..CmaEsConfig::default()
            };
            let (es, first) = rastrigin_run(config, 4600);
            assert!(es.condition_number() <= 1e14 * (1.0 + 1e-9));
            let (g, criteria) = first.expect("a termination criterion is reported");
            assert!(g < 1000, "first termination at generation {g}");
            assert!(!criteria.is_empty());
        }
    }
}

#[test]
fn ipop_restarts_double_the_population() {
    let config = CmaEsConfig {
        sigma0: 2.0,
        seed: 1,
        restarts: 3,
        ..CmaEsConfig::default()
    };
    let lambda0 = config.population_for(10);
    let (mut es, _) = rastrigin_run(config, 3000);
    assert_eq!(es.restarts_done(), 3);
    assert_eq!(es.population_size(), lambda0 * 8);
    assert_eq!(es.ask().len(), lambda0 * 8);
}

#[test]
fn tolx_and_tolfun_are_reported_at_convergence() {
    let mut es = CmaEs::new(vec![1.0; 5], CmaEsConfig::default()).unwrap();
    let mut criteria = Vec::new();
    for _ in 0..5000 {
        let thetas = es.ask();
        let rewards: Vec<f64> = thetas.iter().map(|t| -sphere(t)).collect();
        criteria = es.tell(&Batch::new(&thetas, &rewards)).unwrap().termination;
        if criteria.iter().any(|c| c == "tolx") {
            break;
        }
    }
    assert!(criteria.iter().any(|c| c == "tolx"), "{criteria:?}");
    assert!(criteria.iter().any(|c| c == "tolfun"), "{criteria:?}");
    assert!(sphere(es.distribution().mean().as_slice()) < 1e-20);
}

#[test]
fn active_cma_negative_weights_follow_the_tutorial() {
    let es = CmaEs::new(
        vec![0.0; 30],
        CmaEsConfig {
            population_size: Some(50),
            ..CmaEsConfig::default()
        },
    )
    .unwrap();
    let neg = es.negative_weights();
    assert_eq!(neg.len(), 25);
    assert!(neg.iter().all(|w| *w < 0.0));
    assert!(
        neg.windows(2).all(|w| w[0] > w[1]),
        "more negative for worse samples"
    );
    let off = CmaEs::new(
        vec![0.0; 30],
        CmaEsConfig {
            active: false,
            ..CmaEsConfig::default()
        },
    )
    .unwrap();
    assert!(off.negative_weights().is_empty());
}

#[test]
fn rosenbrock_30_with_population_50_matches_pycma() {
    // Measured (seeds 1–5, f(mean) < 1e-8): ours with active CMA 57,400–60,850
    // evaluations (median 59,100), without 71,150–74,000 (median 71,450); pycma 4.6.0
    // with its defaults 61,450–63,250 (median 62,300). The budget is 1.5 times ours.
    for seed in 1..=5 {
        let config = CmaEsConfig {
            sigma0: 0.5,
            seed,
            population_size: Some(50),
            ..CmaEsConfig::default()
        };
        let mut es = CmaEs::new(vec![0.0; 30], config).unwrap();
        assert!(
            evaluations_to_target(&mut es, rosenbrock, 1e-8, 88_000).is_some(),
            "seed {seed}"
        );
    }
}
