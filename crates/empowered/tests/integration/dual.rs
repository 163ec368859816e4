//! Finite-difference checks of the duals and the KL guarantee over many random batches.

use empowered::dual::{
    kl_to_uniform, reps_dual, solve_reps, EmpoweredDual, NodeFeatures, SolverOptions,
};
use empowered::nalgebra::DMatrix;
use empowered::outcome::{BoxRegion, Quadrature, QuadratureConfig, RbfFeatures};
use empowered::rng::stream;
use empowered::standardize;
use rand::RngExt;

struct Problem {
    r: Vec<f64>,
    phi: DMatrix<f64>,
    /// The factorised grid features (the fast path the updates use).
    g: NodeFeatures,
    /// The same features as a dense Gᵀ.
    dense: NodeFeatures,
    log_w: Vec<f64>,
}

fn problem(seed: u64, n: usize, k: usize) -> Problem {
    problem_in(seed, n, k, (-0.6, 0.8), (-0.9, 0.3))
}

fn problem_in(seed: u64, n: usize, k: usize, xr: (f64, f64), yr: (f64, f64)) -> Problem {
    let mut rng = stream(seed, &[]);
    let region = BoxRegion::new(vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
    let outcomes: Vec<Vec<f64>> = (0..n)
        .map(|_| vec![rng.random_range(xr.0..xr.1), rng.random_range(yr.0..yr.1)])
        .collect();
    let raw: Vec<f64> = (0..n)
        .map(|_| -rng.random_range(0.0..100.0f64).powi(2))
        .collect();
    let (r, _) = standardize(&raw);
    let f = RbfFeatures::from_outcomes(&outcomes, k, 0.05, &mut rng).unwrap();
    let q = Quadrature::for_region(
        &region,
        &QuadratureConfig {
            grid_points_per_dim: 24,
            ..Default::default()
        },
        0,
    );
    let g = q.node_features(&f);
    assert!(matches!(g, NodeFeatures::Grid { .. }));
    let dense = NodeFeatures::Dense(q.feature_matrix(&f).transpose());
    Problem {
        r,
        phi: f.matrix(&outcomes),
        log_w: vec![q.log_weight; g.len()],
        g,
        dense,
    }
}

#[test]
fn reps_dual_derivatives_match_finite_differences() {
    let mut rng = stream(11, &[]);
    for trial in 0..50 {
        let n = 5 + trial;
        let raw: Vec<f64> = (0..n).map(|_| rng.random_range(-10.0..3.0)).collect();
        let (r, _) = standardize(&raw);
        let eta = 10f64.powf(rng.random_range(-1.5..1.5));
        let eps = rng.random_range(0.05..2.0);
        let h = 1e-6 * eta;
        let (_, dg, d2g) = reps_dual(&r, eps, eta);
        let (gp, dgp, _) = reps_dual(&r, eps, eta + h);
        let (gm, dgm, _) = reps_dual(&r, eps, eta - h);
        let fd1 = (gp - gm) / (2.0 * h);
        let fd2 = (dgp - dgm) / (2.0 * h);
        assert!(
            (fd1 - dg).abs() <= 1e-6 * (1.0 + dg.abs()),
            "trial {trial}: {fd1} vs {dg}"
        );
        assert!(
            (fd2 - d2g).abs() <= 1e-4 * (1.0 + d2g.abs()),
            "trial {trial}: {fd2} vs {d2g}"
        );
    }
}

#[test]
fn empowered_dual_gradient_and_hessian_match_finite_differences() {
    let mut rng = stream(12, &[]);
    for trial in 0..25 {
        let p = problem(100 + trial, 30, 8);
        let beta = 10f64.powf(rng.random_range(-2.0..1.0));
        let dual = EmpoweredDual {
            r: &p.r,
            phi: &p.phi,
            nodes: &p.g,
            log_w: &p.log_w,
            beta,
            epsilon: rng.random_range(0.1..1.0),
            l2: if trial % 2 == 0 { 0.0 } else { 0.3 },
        };
        let k = p.phi.ncols();
        let mut x = vec![rng.random_range(-1.5..1.5)];
        x.extend((0..k).map(|_| rng.random_range(-3.0..3.0)));
        let e = dual.eval(&x, true);
        let h = e.hessian.unwrap();
        for i in 0..=k {
            let step = 1e-5;
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[i] += step;
            xm[i] -= step;
            let ep = dual.eval(&xp, false);
            let em = dual.eval(&xm, false);
            let fd = (ep.value - em.value) / (2.0 * step);
            assert!(
                (fd - e.grad[i]).abs() <= 1e-6 * (1.0 + e.grad[i].abs()),
                "trial {trial} grad[{i}]: fd {fd} vs {}",
                e.grad[i]
            );
            for j in 0..=k {
                let fdh = (ep.grad[j] - em.grad[j]) / (2.0 * step);
                assert!(
                    (fdh - h[(j, i)]).abs() <= 1e-5 * (1.0 + h[(j, i)].abs()),
                    "trial {trial} H[{j},{i}]: fd {fdh} vs {}",
                    h[(j, i)]
                );
            }
        }
    }
}

#[test]
fn every_solution_respects_the_kl_bound() {
    let opts = SolverOptions::default();
    let mut rng = stream(13, &[]);
    for trial in 0..200 {
        let p = problem(
            1000 + trial,
            10 + (trial as usize % 60),
            1 + (trial as usize % 20),
        );
        let eps = 10f64.powf(rng.random_range(-2.0..0.5));
        let reps = solve_reps(&p.r, eps, &opts);
        assert!(
            reps.kl <= eps * (1.0 + 1e-3),
            "reps trial {trial}: {} > {eps}",
            reps.kl
        );
        assert!((kl_to_uniform(&reps.weights) - reps.kl).abs() < 1e-12);
        let beta = 10f64.powf(rng.random_range(-3.0..1.5));
        let dual = EmpoweredDual {
            r: &p.r,
            phi: &p.phi,
            nodes: &p.g,
            log_w: &p.log_w,
            beta,
            epsilon: eps,
            l2: 0.0,
        };
        let sol = dual.solve(reps.eta, &opts);
        assert!(
            sol.kl <= eps * (1.0 + 1e-3),
            "empowered trial {trial}: {} > {eps}",
            sol.kl
        );
        let s: f64 = sol.weights.iter().sum();
        assert!((s - 1.0).abs() < 1e-12 && sol.weights.iter().all(|w| w.is_finite() && *w >= 0.0));
        assert!(sol.eta.is_finite() && sol.nu.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn exact_matching_converges_on_spread_outcomes() {
    // Strict mode: solve the dual itself to tolerance, without the weight-based stop.
    let opts = SolverOptions {
        weight_tolerance: 0.0,
        ..SolverOptions::default()
    };
    for trial in 0..20 {
        let p = problem_in(5000 + trial, 50, 20, (-1.0, 1.0), (-1.0, 1.0));
        let reps = solve_reps(&p.r, 0.5, &opts);
        let dual = EmpoweredDual {
            r: &p.r,
            phi: &p.phi,
            nodes: &p.g,
            log_w: &p.log_w,
            beta: 1.0,
            epsilon: 0.5,
            l2: 0.0,
        };
        let sol = dual.solve(reps.eta, &opts);
        // RBF features are nearly collinear, so matching the sampling noise of 50 points
        // exactly can need |ν| beyond its bound; the match is then still close.
        assert!(
            sol.feature_residual < 1e-4,
            "trial {trial}: residual {} ({:?})",
            sol.feature_residual,
            sol.status
        );
        if sol.status == empowered::SolverStatus::Converged {
            // The solver's documented feature tolerance.
            assert!(
                sol.feature_residual <= SolverOptions::default().feature_tolerance,
                "trial {trial}: residual {}",
                sol.feature_residual
            );
        }
        assert!(
            (sol.kl - 0.5).abs() < 1e-6,
            "trial {trial}: the KL bound is active at the optimum, kl {}",
            sol.kl
        );
    }
}

#[test]
fn concentrated_outcomes_match_closely_or_report_the_bound() {
    // Outcomes in a quarter of the region: exact matching needs a strongly peaked p̂.
    // Strict mode: solve the dual itself to tolerance, without the weight-based stop.
    let opts = SolverOptions {
        weight_tolerance: 0.0,
        ..SolverOptions::default()
    };
    for trial in 0..20 {
        let p = problem(7000 + trial, 50, 20);
        let reps = solve_reps(&p.r, 0.5, &opts);
        let dual = EmpoweredDual {
            r: &p.r,
            phi: &p.phi,
            nodes: &p.g,
            log_w: &p.log_w,
            beta: 1.0,
            epsilon: 0.5,
            l2: 0.0,
        };
        let sol = dual.solve(reps.eta, &opts);
        assert!(sol.kl <= 0.5 * (1.0 + 1e-9));
        // KKT conditions of the box-bounded dual: a free multiplier has a matched
        // feature; one at its bound has a gradient pushing outwards.
        let mut x = vec![sol.eta.ln()];
        x.extend(&sol.nu);
        let e = dual.eval(&x, false);
        let mut at_bound = 0;
        for (j, &nu) in sol.nu.iter().enumerate() {
            let gj = e.grad[j + 1];
            if nu >= opts.nu_bound * (1.0 - 1e-9) {
                at_bound += 1;
                assert!(
                    gj <= 1e-5,
                    "trial {trial}: ν_{j} at +bound with gradient {gj}"
                );
            } else if nu <= -opts.nu_bound * (1.0 - 1e-9) {
                at_bound += 1;
                assert!(
                    gj >= -1e-5,
                    "trial {trial}: ν_{j} at −bound with gradient {gj}"
                );
            } else {
                assert!(
                    e.residual[j].abs() < 1e-5,
                    "trial {trial}: free ν_{j} has residual {}",
                    e.residual[j]
                );
            }
        }
        if at_bound > 0 {
            assert_eq!(sol.status, empowered::SolverStatus::BoundHit);
        }
    }
}

#[test]
fn the_opt_in_weight_based_stop_stays_close_to_the_strict_solution() {
    let strict = SolverOptions {
        weight_tolerance: 0.0,
        ..SolverOptions::default()
    };
    let fast = SolverOptions {
        weight_tolerance: 1e-6,
        ..SolverOptions::default()
    };
    for trial in 0..20 {
        let p = if trial % 2 == 0 {
            problem(9000 + trial, 50, 20)
        } else {
            problem_in(9000 + trial, 50, 20, (-1.0, 1.0), (-1.0, 1.0))
        };
        let reps = solve_reps(&p.r, 0.5, &strict);
        let dual = EmpoweredDual {
            r: &p.r,
            phi: &p.phi,
            nodes: &p.g,
            log_w: &p.log_w,
            beta: 1.0,
            epsilon: 0.5,
            l2: 0.0,
        };
        let a = dual.solve(reps.eta, &strict);
        let b = dual.solve(reps.eta, &fast);
        let diff = a
            .weights
            .iter()
            .zip(&b.weights)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        // Weights average 1/50 = 0.02; the early stop may move them by up to a tenth of
        // that (1.3e-3 was the largest difference measured on these 20 problems).
        assert!(diff < 2e-3, "trial {trial}: weights differ by {diff}");
        assert!(b.kl <= 0.5 * (1.0 + 1e-9));
    }
}

/// The factorised 2-D grid and the dense matrix give the same dual to rounding: values,
/// gradients, Hessians and solutions.
#[test]
fn grid_factorisation_matches_the_dense_features() {
    let mut rng = stream(21, &[]);
    for trial in 0..20 {
        let p = problem(300 + trial, 40, 12);
        assert_eq!(
            p.g.to_dense(),
            match &p.dense {
                NodeFeatures::Dense(gt) => gt.clone(),
                _ => unreachable!(),
            }
        );
        let beta = 10f64.powf(rng.random_range(-2.0..1.0));
        let dual = |nodes| EmpoweredDual {
            r: &p.r,
            phi: &p.phi,
            nodes,
            log_w: &p.log_w,
            beta,
            epsilon: 0.5,
            l2: 0.0,
        };
        let mut x = vec![rng.random_range(-2.0..1.0)];
        x.extend((0..12).map(|_| rng.random_range(-3.0..3.0)));
        assert_same_dual(&dual(&p.g), &dual(&p.dense), &x, trial);
    }
}

/// Two duals that differ only in the layout of their node features agree in value,
/// gradient and Hessian at `x`, and in their solutions.
fn assert_same_dual(a: &EmpoweredDual<'_>, b: &EmpoweredDual<'_>, x: &[f64], trial: u64) {
    let (ea, eb) = (a.eval(x, true), b.eval(x, true));
    assert!((ea.value - eb.value).abs() <= 1e-12 * (1.0 + eb.value.abs()));
    assert!((&ea.grad - &eb.grad).amax() <= 1e-11 * (1.0 + eb.grad.amax()));
    let (ha, hb) = (ea.hessian.unwrap(), eb.hessian.unwrap());
    assert!(
        (&ha - &hb).amax() <= 1e-10 * (1.0 + hb.amax()),
        "trial {trial}"
    );
    let opts = SolverOptions::default();
    let (sa, sb) = (a.solve(1.0, &opts), b.solve(1.0, &opts));
    assert_eq!(sa.status, sb.status);
    for (wa, wb) in sa.weights.iter().zip(&sb.weights) {
        assert!(
            (wa - wb).abs() <= 1e-8 * (1.0 + wb),
            "trial {trial}: {wa} vs {wb}"
        );
    }
}

/// The same on a 3-D grid of 9³ nodes, where the factorised path multiplies three factors
/// per node and loops over the blocks of the leading coordinate.
#[test]
fn three_dimensional_grid_factorisation_matches_the_dense_features() {
    let mut rng = stream(31, &[]);
    let region = BoxRegion::new(vec![-1.0, 0.0, 2.0], vec![1.0, 0.5, 5.0]).unwrap();
    let q = Quadrature::for_region(
        &region,
        &QuadratureConfig {
            grid_points_per_dim: 9,
            ..Default::default()
        },
        0,
    );
    for trial in 0..10 {
        let n = 30;
        let outcomes: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                vec![
                    rng.random_range(-0.8..0.6),
                    rng.random_range(0.1..0.4),
                    rng.random_range(2.5..4.0),
                ]
            })
            .collect();
        let raw: Vec<f64> = (0..n).map(|_| -rng.random_range(0.0..10.0f64)).collect();
        let (r, _) = standardize(&raw);
        let f = RbfFeatures::from_outcomes(&outcomes, 7, 0.1, &mut rng).unwrap();
        let grid = q.node_features(&f);
        assert!(matches!(&grid, NodeFeatures::Grid { factors } if factors.len() == 3));
        let dense_gt = q.feature_matrix_transposed(&f);
        assert!((grid.to_dense() - &dense_gt).amax() < 1e-15);
        let dense = NodeFeatures::Dense(dense_gt);
        let phi = f.matrix(&outcomes);
        let log_w = vec![q.log_weight; grid.len()];
        let beta = 10f64.powf(rng.random_range(-2.0..0.5));
        let dual = |nodes| EmpoweredDual {
            r: &r,
            phi: &phi,
            nodes,
            log_w: &log_w,
            beta,
            epsilon: 0.5,
            l2: 0.0,
        };
        let mut x = vec![rng.random_range(-2.0..1.0)];
        x.extend((0..f.len()).map(|_| rng.random_range(-3.0..3.0)));
        assert_same_dual(&dual(&grid), &dual(&dense), &x, trial);
    }
}

#[test]
fn a_grid_needs_two_or_three_matching_factors() {
    let f = |k, n| DMatrix::<f64>::from_element(k, n, 0.5);
    assert!(NodeFeatures::grid(vec![f(3, 4), f(3, 5)]).is_ok());
    assert!(NodeFeatures::grid(vec![f(3, 4), f(3, 5), f(3, 2)]).is_ok());
    assert!(NodeFeatures::grid(vec![f(3, 4)]).is_err());
    assert!(NodeFeatures::grid(vec![f(3, 4), f(2, 5)]).is_err());
    let g = NodeFeatures::grid(vec![f(3, 4), f(3, 5), f(3, 2)]).unwrap();
    assert_eq!((g.k(), g.len()), (3, 40));
    assert!(g
        .dot_nu(&[1.0, 1.0, 1.0])
        .iter()
        .all(|v| (v - 0.375).abs() < 1e-15));
    let p = vec![1.0 / 40.0; 40];
    assert!(g.expected(&p).iter().all(|v| (v - 0.125).abs() < 1e-15));
}
