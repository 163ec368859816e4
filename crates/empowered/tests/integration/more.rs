//! MORE: surrogate exactness, the dual, the bounds of every update, convergence.

use empowered::nalgebra::{DMatrix, DVector};
use empowered::rng::stream;
use empowered::{
    Batch, Error, Gaussian, More, MoreConfig, MoreDual, QuadraticModel, SearchAlgorithm,
    SolverStatus,
};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

const LN_2PI: f64 = 1.837_877_066_409_345_3;

fn normal_matrix(r: usize, c: usize, seed: u64) -> DMatrix<f64> {
    let mut g = stream(seed, &[]);
    DMatrix::from_fn(r, c, |_, _| StandardNormal.sample(&mut g))
}

fn random_gaussian(d: usize, seed: u64) -> Gaussian {
    let b = normal_matrix(d, d, seed);
    let cov = &b * b.transpose() * 0.3 + DMatrix::identity(d, d) * 0.2;
    let mean = normal_matrix(d, 1, seed + 1000).column(0).into_owned();
    Gaussian::new(mean, cov).unwrap()
}

/// A concave quadratic with strong, correlated cross terms.
fn random_concave(d: usize, seed: u64) -> QuadraticModel {
    let b = normal_matrix(d, d, seed);
    QuadraticModel {
        quadratic: -(&b * b.transpose() + DMatrix::identity(d, d) * 0.3),
        linear: normal_matrix(d, 1, seed + 1).column(0).into_owned(),
        constant: 2.5,
    }
}

fn sphere(t: &[f64]) -> f64 {
    t.iter().map(|x| x * x).sum()
}

fn rosenbrock(t: &[f64]) -> f64 {
    t.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Runs until f(mean) < target or the budget is spent; returns evaluations used and
/// the final f(mean).
fn minimise(alg: &mut More, f: fn(&[f64]) -> f64, target: f64, budget: usize) -> (usize, f64) {
    let mut evals = 0;
    loop {
        let fm = f(alg.distribution().mean().as_slice());
        if fm < target || evals >= budget {
            return (evals, fm);
        }
        let thetas = alg.ask();
        let rewards: Vec<f64> = thetas.iter().map(|t| -f(t)).collect();
        evals += thetas.len();
        let report = alg.tell(&Batch::new(&thetas, &rewards)).unwrap();
        assert!(report.kl <= alg.config().epsilon * (1.0 + 1e-3));
    }
}

#[test]
fn surrogate_is_exact_on_a_quadratic_with_cross_terms() {
    let d = 5;
    let truth = random_concave(d, 11);
    // The off-diagonal entries are of the same order as the diagonal: counting the
    // cross monomials twice would double them and fail this test.
    let off = truth.quadratic[(0, 1)]
        .abs()
        .max(truth.quadratic[(2, 4)].abs());
    assert!(
        off > 0.1,
        "test objective needs real cross terms, got {off}"
    );
    let whitening = random_gaussian(d, 12);
    let sampler = random_gaussian(d, 13);
    let thetas: Vec<Vec<f64>> = (0..80)
        .map(|i| sampler.sample(&mut stream(14, &[i])))
        .collect();
    let rewards: Vec<f64> = thetas.iter().map(|t| truth.value(t)).collect();
    let fit = QuadraticModel::fit(&thetas, &rewards, &whitening, 1e-12).unwrap();
    let scale = truth.quadratic.amax();
    assert!(
        (&fit.model.quadratic - &truth.quadratic).amax() < 1e-7 * scale,
        "A: fitted {} vs true {}",
        fit.model.quadratic,
        truth.quadratic
    );
    assert!((&fit.model.linear - &truth.linear).amax() < 1e-7 * scale);
    assert!((fit.model.constant - truth.constant).abs() < 1e-7 * scale);
    // Already negative definite: the projection leaves it alone.
    assert_eq!(fit.clamped_eigenvalues, 0);
    assert!((&fit.projected.quadratic - &truth.quadratic).amax() < 1e-7 * scale);
    assert!(fit.notes.is_empty(), "{:?}", fit.notes);
}

#[test]
fn projection_clamps_convex_directions() {
    let d = 3;
    // A saddle: concave in θ₀, convex in θ₁ and θ₂.
    let truth = QuadraticModel {
        quadratic: DMatrix::from_row_slice(3, 3, &[-1.0, 0.3, 0.0, 0.3, 0.5, 0.2, 0.0, 0.2, 0.8]),
        linear: DVector::from_vec(vec![0.1, -0.2, 0.3]),
        constant: 0.0,
    };
    let g = Gaussian::isotropic(vec![0.0; d], 1.0).unwrap();
    let thetas: Vec<Vec<f64>> = (0..40).map(|i| g.sample(&mut stream(2, &[i]))).collect();
    let rewards: Vec<f64> = thetas.iter().map(|t| truth.value(t)).collect();
    let fit = QuadraticModel::fit(&thetas, &rewards, &g, 1e-12).unwrap();
    assert!((&fit.model.quadratic - &truth.quadratic).amax() < 1e-7);
    assert_eq!(fit.clamped_eigenvalues, 2);
    let eig = fit.projected.quadratic.clone().symmetric_eigen();
    assert!(
        eig.eigenvalues.iter().all(|&v| v < 0.0),
        "{}",
        eig.eigenvalues
    );
    assert!(fit.notes.iter().any(|n| n.contains("clamped")));
}

/// The paper's dual, evaluated directly in θ-space with dense matrices.
fn paper_dual(
    old: &Gaussian,
    m: &QuadraticModel,
    eps: f64,
    beta: f64,
    eta: f64,
    omega: f64,
) -> f64 {
    let d = old.dim() as f64;
    let qinv = old.cov().clone().try_inverse().unwrap();
    let b = old.mean();
    let f = (&qinv * eta - &m.quadratic * 2.0).try_inverse().unwrap();
    let ft = &qinv * b * eta + &m.linear;
    let ln_det_2pi_q = d * LN_2PI + old.log_det();
    let ln_det_f = f.determinant().ln();
    let s = eta + omega;
    eta * eps - omega * beta
        + 0.5
            * ((ft.transpose() * &f * &ft)[(0, 0)]
                - eta * (b.transpose() * &qinv * b)[(0, 0)]
                - eta * ln_det_2pi_q
                + s * (d * LN_2PI + d * s.ln() + ln_det_f))
        + m.constant
}

#[test]
fn dual_matches_the_paper_form_and_its_gradient_matches_finite_differences() {
    for seed in 0..5 {
        let d = 4;
        let old = random_gaussian(d, 100 + seed);
        let model = random_concave(d, 200 + seed);
        let beta = old.entropy() - 0.3;
        let dual = MoreDual::new(&old, &model, 0.1, beta).unwrap();
        for &(eta, omega) in &[(0.5, 0.0), (2.0, 0.7), (10.0, 3.0), (0.05, 0.01)] {
            let want = paper_dual(&old, &model, 0.1, beta, eta, omega);
            let got = dual.value(eta, omega);
            assert!(
                (got - want).abs() < 1e-8 * want.abs().max(1.0),
                "g({eta},{omega}): {got} vs paper {want}"
            );
            let h = 1e-5;
            let fd_eta = (dual.value(eta + h * eta, omega) - dual.value(eta - h * eta, omega))
                / (2.0 * h * eta);
            let fd_omega = (dual.value(eta, omega + h) - dual.value(eta, (omega - h).max(0.0)))
                / (h + omega.min(h));
            let [g_eta, g_omega] = dual.gradient(eta, omega);
            assert!(
                (fd_eta - g_eta).abs() < 1e-5 * g_eta.abs().max(1.0),
                "dg/deta {g_eta} vs fd {fd_eta}"
            );
            assert!(
                (fd_omega - g_omega).abs() < 1e-5 * g_omega.abs().max(1.0),
                "dg/domega {g_omega} vs fd {fd_omega}"
            );
        }
        // The solution is a minimum: the dual does not decrease along either axis nearby.
        let sol = dual.solve();
        assert_eq!(sol.status, SolverStatus::Converged);
        let g0 = dual.value(sol.eta, sol.omega);
        for &(de, dw) in &[(1.01, 0.0), (0.99, 0.0), (1.0, 1e-3), (1.0, -1e-3)] {
            let w = (sol.omega + dw).max(0.0);
            assert!(dual.value(sol.eta * de, w) >= g0 - 1e-10 * g0.abs().max(1.0));
        }
    }
}

#[test]
fn update_is_the_closed_form_in_theta_space() {
    let d = 4;
    let init = random_gaussian(d, 31);
    let truth = random_concave(d, 32);
    let config = MoreConfig {
        population_size: Some(40),
        epsilon: 0.2,
        gamma: 0.9,
        h0: -50.0,
        seed: 3,
        ..MoreConfig::default()
    };
    let mut more = More::new(init.clone(), config).unwrap();
    let thetas = more.ask();
    // Rewards in large units and offset, so a units mistake in η, ω or the model shows.
    let rewards: Vec<f64> = thetas
        .iter()
        .map(|t| 250.0 * truth.value(t) + 1e3)
        .collect();
    let report = more.tell(&Batch::new(&thetas, &rewards)).unwrap();
    assert_eq!(report.solver_status, SolverStatus::Converged);
    let (eta, omega) = (report.eta.unwrap(), report.omega.unwrap());
    let a = &more.surrogate().unwrap().projected;
    let sinv = init.cov().clone().try_inverse().unwrap();
    let f = (&sinv * eta - &a.quadratic * 2.0).try_inverse().unwrap();
    let mean = &f * (&sinv * init.mean() * eta + &a.linear);
    let cov = &f * (eta + omega);
    let new = more.distribution();
    assert!((new.mean() - &mean).amax() < 1e-8 * mean.amax().max(1.0));
    assert!((new.cov() - &cov).amax() < 1e-8 * cov.amax());
    assert!((report.kl - new.kl(&init)).abs() < 1e-12);
    assert!((report.entropy_after - new.entropy()).abs() < 1e-12);
}

#[test]
fn every_update_respects_the_kl_and_entropy_bounds() {
    let mut rejected = 0;
    let mut entropy_active = 0;
    let cases = 300;
    for case in 0..cases {
        let mut r = stream(77, &[case]);
        let d = 1 + (case as usize % 10);
        let epsilon = 10f64.powf(r.random_range(-2.0..0.3));
        let gamma = r.random_range(0.5..=1.0);
        let h0 = r.random_range(-60.0..0.0);
        let init = random_gaussian(d, 500 + case);
        let config = MoreConfig {
            epsilon,
            gamma,
            h0,
            population_size: Some(r.random_range(5..40)),
            pool_size: Some(r.random_range(10..80)),
            seed: case,
            ..MoreConfig::default()
        };
        let mut more = More::new(init, config).unwrap();
        let truth = random_concave(d, 900 + case);
        let noise = r.random_range(0.0..2.0);
        for it in 0..4 {
            let thetas = more.ask();
            let rewards: Vec<f64> = thetas
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    let n: f64 = StandardNormal.sample(&mut stream(case, &[it, i as u64]));
                    // Some cases are pure noise, some saddle-shaped (negated model).
                    match case % 3 {
                        0 => n,
                        1 => truth.value(t) + noise * n,
                        _ => -truth.value(t) + noise * n,
                    }
                })
                .collect();
            let old = more.distribution().clone();
            let beta = more.entropy_target();
            let report = more.tell(&Batch::new(&thetas, &rewards)).unwrap();
            let new = more.distribution();
            assert!(report.kl.is_finite() && report.entropy_after.is_finite());
            assert!(
                new.kl(&old) <= epsilon * (1.0 + 1e-3),
                "case {case}: KL {} > {epsilon}",
                new.kl(&old)
            );
            if report.solver_status == SolverStatus::Rejected {
                rejected += 1;
                assert_eq!(new, &old);
            } else {
                assert!(
                    new.entropy() >= beta - 1e-8 * beta.abs().max(1.0),
                    "case {case}: H {} < {beta}",
                    new.entropy()
                );
                if report.omega.unwrap() > 0.0 {
                    entropy_active += 1;
                }
            }
        }
    }
    // The bounds must hold because the updates are good, not because they are refused.
    assert!(
        rejected <= cases as usize / 100,
        "{rejected} rejected updates"
    );
    // 42 of the 1200 updates had an active entropy bound when this was written.
    assert!(
        entropy_active > 20,
        "entropy bound active only {entropy_active} times"
    );
}

#[test]
fn reaches_sphere_targets_in_10_and_30_dimensions() {
    // Measured on seeds 0..3: 10-D needs about 400 evaluations, 30-D about 3800.
    for (d, population, epsilon, gamma, h0, budget) in [
        (10, 16, 0.5, 0.9, -300.0, 1_000),
        (30, 50, 0.1, 0.99, -75.0, 6_000),
    ] {
        for seed in 0..2 {
            let x0 = vec![1.0; d];
            let f0 = sphere(&x0);
            let config = MoreConfig {
                epsilon,
                gamma,
                h0,
                population_size: Some(population),
                seed,
                ..MoreConfig::default()
            };
            let mut more = More::new(Gaussian::isotropic(x0, 0.25).unwrap(), config).unwrap();
            let (evals, f) = minimise(&mut more, sphere, 1e-6 * f0, budget);
            assert!(
                f < 1e-6 * f0,
                "{d}-D sphere, seed {seed}: f = {f:e} after {evals} evaluations"
            );
        }
    }
}

#[test]
fn reaches_rosenbrock_targets_in_10_and_30_dimensions() {
    // MORE crawls along Rosenbrock's valley. Measured from the origin with variance
    // 0.01 (f0 = 9 in 10-D, 29 in 30-D): 10-D reaches f < 1e-2 after about 3 200
    // evaluations; 30-D is at f ≈ 24 after 10 000 and far from the optimum, so its
    // target only asks for steady progress.
    for (d, population, epsilon, h0, target, budget, seeds) in [
        (10, 16, 0.3, -40.0, 1e-2, 8_000, 2),
        (30, 50, 0.1, -75.0, 25.5, 10_000, 1),
    ] {
        for seed in 0..seeds {
            let config = MoreConfig {
                epsilon,
                gamma: 0.99,
                h0,
                population_size: Some(population),
                seed,
                ..MoreConfig::default()
            };
            let mut more =
                More::new(Gaussian::isotropic(vec![0.0; d], 0.01).unwrap(), config).unwrap();
            let (evals, f) = minimise(&mut more, rosenbrock, target, budget);
            assert!(
                f < target,
                "{d}-D Rosenbrock, seed {seed}: f = {f:e} after {evals} evaluations"
            );
        }
    }
}

#[test]
fn bad_hyper_parameters_are_errors() {
    let g = Gaussian::isotropic(vec![0.0; 2], 1.0).unwrap();
    let cases: Vec<(&str, MoreConfig)> = vec![
        (
            "gamma",
            MoreConfig {
                gamma: 0.0,
                ..MoreConfig::default()
            },
        ),
        (
            "gamma",
            MoreConfig {
                gamma: 1.01,
                ..MoreConfig::default()
            },
        ),
        (
            "gamma",
            MoreConfig {
                gamma: f64::NAN,
                ..MoreConfig::default()
            },
        ),
        (
            "epsilon",
            MoreConfig {
                epsilon: 0.0,
                ..MoreConfig::default()
            },
        ),
        (
            "epsilon",
            MoreConfig {
                epsilon: -0.1,
                ..MoreConfig::default()
            },
        ),
        (
            "epsilon",
            MoreConfig {
                epsilon: f64::INFINITY,
                ..MoreConfig::default()
            },
        ),
        (
            "h0",
            MoreConfig {
                h0: f64::NEG_INFINITY,
                ..MoreConfig::default()
            },
        ),
        (
            "ridge",
            MoreConfig {
                ridge: 0.0,
                ..MoreConfig::default()
            },
        ),
        (
            "population_size",
            MoreConfig {
                population_size: Some(1),
                ..MoreConfig::default()
            },
        ),
        (
            "pool_size",
            MoreConfig {
                pool_size: Some(1),
                ..MoreConfig::default()
            },
        ),
    ];
    for (field, config) in cases {
        match More::new(g.clone(), config) {
            Err(Error::InvalidParameter { name, .. }) => assert_eq!(name, field),
            other => panic!("{field}: expected InvalidParameter, got {other:?}"),
        }
    }
    assert!(MoreConfig {
        gamma: 1.0,
        ..MoreConfig::default()
    }
    .validate()
    .is_ok());
    assert!(serde_json::from_str::<MoreConfig>(r#"{"epsilon": 0.1, "kl_bound": 0.1}"#).is_err());
}

#[test]
fn non_finite_or_mismatched_input_is_an_error_and_changes_nothing() {
    let g = Gaussian::isotropic(vec![0.0; 3], 1.0).unwrap();
    let mut more = More::new(g.clone(), MoreConfig::default()).unwrap();
    let thetas = more.ask();
    let mut rewards: Vec<f64> = thetas.iter().map(|t| -sphere(t)).collect();
    rewards[1] = f64::NAN;
    assert!(matches!(
        more.tell(&Batch::new(&thetas, &rewards)),
        Err(Error::NonFinite { .. })
    ));
    rewards[1] = f64::NEG_INFINITY;
    assert!(more.tell(&Batch::new(&thetas, &rewards)).is_err());
    assert!(more.tell(&Batch::new(&thetas, &rewards[..3])).is_err());
    let mut bad = thetas.clone();
    bad[0].push(1.0);
    rewards[1] = 0.0;
    assert!(matches!(
        more.tell(&Batch::new(&bad, &rewards)),
        Err(Error::LengthMismatch { .. })
    ));
    assert_eq!(more.iteration(), 0);
    assert_eq!(more.pool_len(), 0);
    assert_eq!(more.distribution(), &g);
}

#[test]
fn a_small_pool_warns_but_updates() {
    let d = 6; // 28 surrogate coefficients
    let config = MoreConfig {
        population_size: Some(10),
        pool_size: Some(15),
        ..MoreConfig::default()
    };
    let mut more = More::new(Gaussian::isotropic(vec![1.0; d], 0.5).unwrap(), config).unwrap();
    for _ in 0..5 {
        let thetas = more.ask();
        let rewards: Vec<f64> = thetas.iter().map(|t| -sphere(t)).collect();
        let report = more.tell(&Batch::new(&thetas, &rewards)).unwrap();
        assert!(
            report.notes.iter().any(|n| n.contains("under-determined")),
            "{:?}",
            report.notes
        );
        assert_ne!(report.solver_status, SolverStatus::Rejected);
        assert!(report.kl <= 0.05 * (1.0 + 1e-3));
        assert!(more.distribution().mean().iter().all(|v| v.is_finite()));
    }
    assert_eq!(more.pool_len(), 15);
}

#[test]
fn constant_rewards_give_a_finite_update() {
    let g = Gaussian::isotropic(vec![0.5; 4], 1.0).unwrap();
    let mut more = More::new(g.clone(), MoreConfig::default()).unwrap();
    let thetas = more.ask();
    let report = more
        .tell(&Batch::new(&thetas, &vec![3.0; thetas.len()]))
        .unwrap();
    assert!(report.kl.is_finite() && report.kl <= 0.05 * (1.0 + 1e-3));
    assert!(more.distribution().mean().iter().all(|v| v.is_finite()));
    // A flat model gives no reason to move the mean.
    assert!((more.distribution().mean() - g.mean()).amax() < 1e-6);
}

#[test]
fn same_seed_gives_identical_runs() {
    let run = |seed| {
        let config = MoreConfig {
            population_size: Some(12),
            seed,
            ..MoreConfig::default()
        };
        let mut more = More::new(Gaussian::isotropic(vec![0.3; 3], 0.2).unwrap(), config).unwrap();
        let mut reports = Vec::new();
        for _ in 0..10 {
            let thetas = more.ask();
            let rewards: Vec<f64> = thetas.iter().map(|t| -rosenbrock(t)).collect();
            reports.push(more.tell(&Batch::new(&thetas, &rewards)).unwrap());
        }
        (more.distribution().clone(), reports)
    };
    let (a, ra) = run(9);
    let (b, rb) = run(9);
    assert_eq!(a, b);
    assert_eq!(ra, rb);
    assert_ne!(a, run(10).0);
}

#[test]
fn an_entropy_floor_above_the_current_entropy_is_met_or_the_update_is_rejected() {
    let d = 3;
    let init = Gaussian::isotropic(vec![0.0; d], 1e-4).unwrap();
    let h = init.entropy();
    // Floor 2 nats above the entropy and γ = 0.5: the bound is H + 1, which needs the
    // variances to grow by e^{2/3} at the least; that costs KL ≥ 0.42 however the mean
    // moves.
    let config = |epsilon| MoreConfig {
        epsilon,
        gamma: 0.5,
        h0: h + 2.0,
        population_size: Some(20),
        ..MoreConfig::default()
    };
    let rewards_for =
        |thetas: &[Vec<f64>]| -> Vec<f64> { thetas.iter().map(|t| -sphere(t)).collect() };

    let mut tight = More::new(init.clone(), config(0.05)).unwrap();
    let thetas = tight.ask();
    let report = tight
        .tell(&Batch::new(&thetas, &rewards_for(&thetas)))
        .unwrap();
    assert_eq!(report.solver_status, SolverStatus::Rejected);
    assert!(
        report.notes.iter().any(|n| n.contains("kept")),
        "{:?}",
        report.notes
    );
    assert_eq!(tight.distribution(), &init);

    let mut loose = More::new(init.clone(), config(0.5)).unwrap();
    let thetas = loose.ask();
    let beta = loose.entropy_target();
    assert!((beta - (h + 1.0)).abs() < 1e-12);
    let report = loose
        .tell(&Batch::new(&thetas, &rewards_for(&thetas)))
        .unwrap();
    assert_ne!(report.solver_status, SolverStatus::Rejected);
    assert!(loose.distribution().entropy() >= beta - 1e-8);
    assert!(report.omega.unwrap() > 0.0);
    assert!(report.kl <= 0.5 * (1.0 + 1e-3));
}
