//! Contextual REPS and contextual Empowered Skills: the two reductions of
//! docs/contextual.md §4, the KL bound, determinism and input validation.

use empowered::contextual::{
    contextual_empowered_update, contextual_reps_update, ContextualBatch,
    ContextualEmpoweredConfig, ContextualEmpoweredSkills, ContextualReps, ContextualRepsConfig,
    ContextualSearchAlgorithm, JointFeatureConfig, JointFeatures, LinearGaussianPolicy,
};
use empowered::dual::{solve_reps, EmpoweredDual, SolverOptions};
use empowered::outcome::Quadrature;
use empowered::{standardize, BoxRegion, Gaussian, QuadratureConfig, RbfFeatures, SolverStatus};

fn region() -> BoxRegion {
    BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap()
}

fn outcome_of(theta: &[f64]) -> Vec<f64> {
    vec![
        0.8 * theta[0].tanh(),
        0.8 * (theta[1] + 0.3 * theta[0]).tanh(),
    ]
}

fn start() -> LinearGaussianPolicy {
    LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0, 0.0], 0.3).unwrap(), 2).unwrap()
}

fn chol(p: &LinearGaussianPolicy) -> empowered::nalgebra::DMatrix<f64> {
    p.cov().clone().cholesky().unwrap().l()
}

#[test]
fn one_fixed_context_gives_the_empowered_skills_weights() {
    let q = start();
    let c = vec![0.3, -0.2];
    let contexts = vec![c.clone(); 40];
    let thetas = q.sample_batch(&contexts, 11, 0).unwrap();
    let rewards: Vec<f64> = thetas
        .iter()
        .map(|t| -(t[0] - 0.4).powi(2) - t[1].powi(2))
        .collect();
    let outcomes: Vec<Vec<f64>> = thetas.iter().map(|t| outcome_of(t)).collect();
    let centres: Vec<Vec<f64>> = outcomes[..6].to_vec();
    let widths = vec![0.5; 6];
    let rbf = RbfFeatures::new(centres, widths).unwrap();
    let beta = 0.3;
    let epsilon = 0.5;
    let tol = 1e-11;
    let quadrature = QuadratureConfig {
        grid_points_per_dim: 32,
        ..QuadratureConfig::default()
    };
    let cfg = ContextualEmpoweredConfig {
        epsilon,
        beta,
        quadrature,
        feature_tolerance: tol,
        max_iterations: 500,
        features: JointFeatureConfig {
            pinned: Some(
                JointFeatures::new(rbf.clone(), vec![c.clone(); 6], vec![1.0; 6], vec![1.0; 2])
                    .unwrap(),
            ),
            ..JointFeatureConfig::default()
        },
        ..ContextualEmpoweredConfig::default()
    };
    let batch = ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &outcomes);
    let up = contextual_empowered_update(&q, &chol(&q), &batch, &cfg, &region(), 0).unwrap();
    assert_ne!(up.report.solver_status, SolverStatus::BoundHit);
    assert!(up
        .report
        .notes
        .iter()
        .any(|n| n.contains("5 value feature(s)")));

    // The thesis's dual (3.28) on the same batch, features and quadrature.
    let (r, s) = standardize(&rewards);
    let phi = rbf.matrix(&outcomes);
    let quad = Quadrature::for_region(&region(), &quadrature, 0);
    let nodes = quad.node_features(&rbf);
    let log_w = vec![quad.log_weight; nodes.len()];
    let dual = EmpoweredDual {
        r: &r,
        phi: &phi,
        nodes: &nodes,
        log_w: &log_w,
        beta: beta / s,
        epsilon,
        l2: 0.0,
    };
    let opts = SolverOptions {
        max_iterations: 500,
        feature_tolerance: tol,
        joint_kl_tolerance: tol,
        ..SolverOptions::default()
    };
    let sol = dual.solve(solve_reps(&r, epsilon, &opts).eta, &opts);
    assert_ne!(sol.status, SolverStatus::BoundHit);
    let diff = up
        .report
        .weights
        .iter()
        .zip(&sol.weights)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff < 1e-6, "weights differ by {diff}");
    let mu_diff = up
        .report
        .mu
        .iter()
        .zip(&sol.nu)
        .map(|(a, b)| (a - b * beta).abs() / (1.0 + a.abs()))
        .fold(0.0, f64::max);
    assert!(mu_diff < 1e-4, "μ differs by {mu_diff} (relative)");

    // And the fitted policy is the weighted Gaussian fit of those weights.
    let (g, _) = Gaussian::weighted_fit(
        &thetas,
        &sol.weights,
        &empowered::CovarianceFloor::default(),
        &q.conditional(&c).unwrap(),
    )
    .unwrap();
    let pc = up.policy.conditional(&c).unwrap();
    assert!((pc.mean() - g.mean()).amax() < 1e-6);
    assert!((pc.cov() - g.cov()).amax() < 1e-6 * g.cov().amax());
}

/// (contexts, θ, rewards, outcomes).
type VariedBatch = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<f64>, Vec<Vec<f64>>);

/// A batch whose best θ depends on the context.
fn varied_batch(q: &LinearGaussianPolicy, n: usize, seed: u64) -> VariedBatch {
    let contexts: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            vec![
                ((i * 7 + 3) % 17) as f64 / 8.0 - 1.0,
                ((i * 5 + 1) % 13) as f64 / 6.0 - 1.0,
            ]
        })
        .collect();
    let thetas = q.sample_batch(&contexts, seed, 0).unwrap();
    let rewards: Vec<f64> = thetas
        .iter()
        .zip(&contexts)
        .map(|(t, c)| -(t[0] - 0.5 * c[0]).powi(2) - (t[1] + 0.3 * c[1]).powi(2) + c[0])
        .collect();
    let outcomes = thetas.iter().map(|t| outcome_of(t)).collect();
    (contexts, thetas, rewards, outcomes)
}

#[test]
fn beta_zero_gives_contextual_reps() {
    let q = start();
    let (contexts, thetas, rewards, outcomes) = varied_batch(&q, 50, 4);
    let tol = 1e-10;
    let reps_cfg = ContextualRepsConfig {
        feature_tolerance: tol,
        max_iterations: 500,
        ..ContextualRepsConfig::default()
    };
    let (reps, rr) = contextual_reps_update(
        &q,
        &chol(&q),
        &ContextualBatch::new(&contexts, &thetas, &rewards),
        &reps_cfg,
        0,
    )
    .unwrap();
    let es_cfg = ContextualEmpoweredConfig {
        beta: 0.0,
        feature_tolerance: tol,
        max_iterations: 500,
        // The worst case of 500 iterations, their continuation and the refined re-solve
        // is above the default work budget; this batch needs a fraction of it.
        budget: empowered::Budget {
            max_work_flops: 1e12,
            ..empowered::Budget::default()
        },
        ..ContextualEmpoweredConfig::default()
    };
    let batch = ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &outcomes);
    let up = contextual_empowered_update(&q, &chol(&q), &batch, &es_cfg, &region(), 0).unwrap();
    assert_eq!(rr.solver_status, SolverStatus::Converged, "{:?}", rr.notes);
    let diff = up
        .report
        .weights
        .iter()
        .zip(&rr.weights)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff < 1e-6, "weights differ by {diff}");
    // Continuity: a tiny β (the outcome term live, ν solved for) stays at contextual REPS.
    let tiny = ContextualEmpoweredConfig {
        beta: 1e-9,
        ..es_cfg.clone()
    };
    let up_tiny = contextual_empowered_update(&q, &chol(&q), &batch, &tiny, &region(), 0).unwrap();
    let diff_tiny = up_tiny
        .report
        .weights
        .iter()
        .zip(&rr.weights)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff_tiny < 1e-6, "β = 1e-9: weights differ by {diff_tiny}");
    assert!(up_tiny.report.feature_residual.unwrap() < 1e-6);
    for c in &contexts[..10] {
        let (a, b) = (up.policy.mean(c).unwrap(), reps.mean(c).unwrap());
        assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-6));
    }
    assert!((up.policy.cov() - reps.cov()).amax() < 1e-6 * reps.cov().amax());
    // The baseline matters: the weights are not those of REPS on the raw rewards.
    let (r, _) = standardize(&rewards);
    let plain = solve_reps(&r, 0.5, &SolverOptions::default());
    let moved = plain
        .weights
        .iter()
        .zip(&rr.weights)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(moved > 1e-3, "{moved}");
}

#[test]
fn every_update_keeps_the_kl_bound_and_learns_the_context_map() {
    let mut reps = ContextualReps::new(start(), ContextualRepsConfig::default()).unwrap();
    let mut es = ContextualEmpoweredSkills::new(
        start(),
        region(),
        ContextualEmpoweredConfig {
            beta: 0.2,
            ..ContextualEmpoweredConfig::default()
        },
    )
    .unwrap();
    for t in 0..15 {
        let (contexts, ..) = varied_batch(&start(), 40, t);
        for alg in [
            &mut reps as &mut dyn ContextualSearchAlgorithm,
            &mut es as &mut dyn ContextualSearchAlgorithm,
        ] {
            let thetas = alg.ask(&contexts).unwrap();
            let rewards: Vec<f64> = thetas
                .iter()
                .zip(&contexts)
                .map(|(t, c)| -(t[0] - 0.5 * c[0]).powi(2) - (t[1] + 0.3 * c[1]).powi(2))
                .collect();
            let outcomes: Vec<Vec<f64>> = thetas.iter().map(|t| outcome_of(t)).collect();
            let report = alg
                .tell(&ContextualBatch::with_outcomes(
                    &contexts, &thetas, &rewards, &outcomes,
                ))
                .unwrap();
            assert!(report.kl <= 0.5 * (1.0 + 1e-9), "{}", report.kl);
            assert!(report.weights.iter().all(|w| w.is_finite() && *w >= 0.0));
        }
    }
    // The optimal gain is diag(0.5, −0.3); REPS is on its way there.
    let g = reps.policy().gain();
    assert!(g[(0, 0)] > 0.25 && g[(1, 1)] < -0.1, "{g}");
}

#[test]
fn the_same_seed_gives_the_same_policy() {
    let run = || {
        let mut es = ContextualEmpoweredSkills::new(
            start(),
            region(),
            ContextualEmpoweredConfig {
                beta: 0.2,
                seed: 9,
                ..ContextualEmpoweredConfig::default()
            },
        )
        .unwrap();
        for t in 0..3 {
            let (contexts, ..) = varied_batch(&start(), 30, t);
            let thetas = es.ask(&contexts).unwrap();
            let rewards: Vec<f64> = thetas.iter().map(|t| -t[0] * t[0]).collect();
            let outcomes: Vec<Vec<f64>> = thetas.iter().map(|t| outcome_of(t)).collect();
            es.tell(&ContextualBatch::with_outcomes(
                &contexts, &thetas, &rewards, &outcomes,
            ))
            .unwrap();
        }
        (es.policy().offset().clone(), es.policy().cov().clone())
    };
    assert_eq!(run(), run());
    // Sample i depends on its index, not on the batch size.
    let q = start();
    let c: Vec<Vec<f64>> = (0..5).map(|i| vec![i as f64, 0.0]).collect();
    assert_eq!(
        q.sample_batch(&c, 1, 2).unwrap()[2],
        q.sample_batch(&c[..3], 1, 2).unwrap()[2]
    );
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let q = start();
    let l0 = chol(&q);
    let (contexts, thetas, rewards, outcomes) = varied_batch(&q, 10, 1);
    let cfg = ContextualRepsConfig::default();
    let mut bad = contexts.clone();
    bad[3][1] = f64::NAN;
    assert!(contextual_reps_update(
        &q,
        &l0,
        &ContextualBatch::new(&bad, &thetas, &rewards),
        &cfg,
        0
    )
    .is_err());
    let mut short = contexts.clone();
    short[2].pop();
    assert!(contextual_reps_update(
        &q,
        &l0,
        &ContextualBatch::new(&short, &thetas, &rewards),
        &cfg,
        0
    )
    .is_err());
    assert!(contextual_reps_update(
        &q,
        &l0,
        &ContextualBatch::new(&contexts[..9], &thetas, &rewards),
        &cfg,
        0
    )
    .is_err());
    assert!(contextual_reps_update(
        &q,
        &l0,
        &ContextualBatch::new(&contexts[..1], &thetas[..1], &rewards[..1]),
        &cfg,
        0
    )
    .is_err());
    let es_cfg = ContextualEmpoweredConfig::default();
    // Outcomes missing, and outcomes of the wrong dimension.
    assert!(contextual_empowered_update(
        &q,
        &l0,
        &ContextualBatch::new(&contexts, &thetas, &rewards),
        &es_cfg,
        &region(),
        0
    )
    .is_err());
    let wrong: Vec<Vec<f64>> = outcomes.iter().map(|o| vec![o[0]]).collect();
    assert!(contextual_empowered_update(
        &q,
        &l0,
        &ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &wrong),
        &es_cfg,
        &region(),
        0
    )
    .is_err());
    let bad_cfg = ContextualEmpoweredConfig {
        beta: -1.0,
        ..ContextualEmpoweredConfig::default()
    };
    assert!(bad_cfg.validate().is_err());
    assert!(q.sample_batch(&bad, 0, 0).is_err());
    assert!(
        LinearGaussianPolicy::constant(Gaussian::isotropic(vec![0.0], 1.0).unwrap(), 0).is_err()
    );
    // A Σ₀ factor of the wrong size.
    let l_bad = empowered::nalgebra::DMatrix::<f64>::identity(3, 3);
    assert!(contextual_reps_update(
        &q,
        &l_bad,
        &ContextualBatch::new(&contexts, &thetas, &rewards),
        &cfg,
        0
    )
    .is_err());
}

#[test]
fn the_context_width_scale_multiplies_the_median_rule_widths() {
    let q = start();
    let (contexts, thetas, rewards, outcomes) = varied_batch(&q, 40, 3);
    let batch = ContextualBatch::with_outcomes(&contexts, &thetas, &rewards, &outcomes);
    let features = |scale: f64, floor: f64| {
        let cfg = ContextualEmpoweredConfig {
            beta: 0.2,
            features: JointFeatureConfig {
                context_width_scale: scale,
                min_context_width: floor,
                ..JointFeatureConfig::default()
            },
            ..ContextualEmpoweredConfig::default()
        };
        let up = contextual_empowered_update(&q, &chol(&q), &batch, &cfg, &region(), 0).unwrap();
        assert!(up.report.kl <= cfg.epsilon * (1.0 + 1e-9));
        up.features
    };
    let (one, half) = (features(1.0, 0.0), features(0.5, 0.0));
    // Same centres (the draw does not depend on the scale), half the context widths, the
    // outcome widths untouched.
    assert_eq!(one.context_centers, half.context_centers);
    assert_eq!(one.outcome, half.outcome);
    for (a, b) in one.context_widths.iter().zip(&half.context_widths) {
        assert!((b - 0.5 * a).abs() <= 1e-15 * a, "{a} {b}");
    }
    // The floor still applies after the scale.
    let floored = features(1e-6, 0.3);
    assert!(floored.context_widths.iter().all(|&u| u == 0.3));
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let cfg = ContextualEmpoweredConfig {
            features: JointFeatureConfig {
                context_width_scale: bad,
                ..JointFeatureConfig::default()
            },
            ..ContextualEmpoweredConfig::default()
        };
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("context_width_scale"), "{e}");
    }
}
