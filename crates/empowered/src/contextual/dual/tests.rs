//! Tests of the contextual dual: derivatives, the Hessian subsets, the solver's warm start
//! and the η floor.

use super::*;

/// (r, ψ̃, Φ, G, ln w, κ).
type Problem = (
    Vec<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    Vec<f64>,
    DMatrix<f64>,
);

/// A small batch with every term of the dual active.
fn problem() -> Problem {
    let n = 12;
    let r: Vec<f64> = (0..n).map(|i| -(((i * 7) % 5) as f64) / 2.0).collect();
    let psi = DMatrix::from_fn(n, 2, |i, j| (((i * (j + 3)) % 7) as f64 - 3.0) / 2.0);
    let phi = DMatrix::from_fn(n, 3, |i, l| (-(((i + 2 * l) % 6) as f64) / 3.0).exp());
    let m = 9;
    let nodes = DMatrix::from_fn(m, 3, |i, l| (-(((i * (l + 1)) % 8) as f64) / 4.0).exp());
    let log_w = vec![(0.5f64).ln(); m];
    let kappa = DMatrix::from_fn(3, 4, |l, j| 0.3 + 0.7 * (-(((l + j) % 3) as f64)).exp());
    (r, psi, phi, nodes, log_w, kappa)
}

/// The dual of [`problem`] with every term active.
fn dual_of(p: &Problem) -> ContextualDual<'_> {
    let (r, psi, phi, nodes, log_w, kappa) = p;
    ContextualDual {
        r,
        psi,
        outcome: Some(OutcomeTerm {
            phi,
            nodes,
            log_w,
            kappa,
            hessian_nodes: None,
        }),
        beta: 0.7,
        epsilon: 0.4,
    }
}

/// p̂ with one column per context (M×J), however many contexts share one.
fn expanded(sm: &OutcomeSoftmax) -> DMatrix<f64> {
    DMatrix::from_fn(sm.p.nrows(), sm.col.len(), |i, j| sm.of(j)[i])
}

#[test]
fn contextual_dual_gradient_matches_finite_differences() {
    let p = problem();
    let dual = dual_of(&p);
    let x = [0.3f64.ln(), 0.2, -0.4, 1.5, -0.8, 0.3];
    let ev = dual.eval(&x, true);
    let h = 1e-6;
    for i in 0..x.len() {
        let (mut a, mut b) = (x, x);
        a[i] += h;
        b[i] -= h;
        let fd = (dual.value(&a) - dual.value(&b)) / (2.0 * h);
        assert!(
            (fd - ev.grad[i]).abs() < 1e-7 * (1.0 + fd.abs()),
            "{i}: {fd} vs {}",
            ev.grad[i]
        );
    }
    assert!((dual.value(&x) - ev.value).abs() < 1e-14 * (1.0 + ev.value.abs()));
}

#[test]
fn contextual_dual_hessian_matches_finite_differences() {
    let p = problem();
    let dual = dual_of(&p);
    let x = [0.3f64.ln(), 0.2, -0.4, 1.5, -0.8, 0.3];
    let hess = dual.eval(&x, true).hessian.unwrap();
    let h = 1e-5;
    for i in 0..x.len() {
        let (mut a, mut b) = (x, x);
        a[i] += h;
        b[i] -= h;
        let (ga, gb) = (dual.eval(&a, false).grad, dual.eval(&b, false).grad);
        for j in 0..x.len() {
            let fd = (ga[j] - gb[j]) / (2.0 * h);
            assert!(
                (fd - hess[(i, j)]).abs() < 1e-6 * (1.0 + fd.abs()),
                "({i},{j}): {fd} vs {}",
                hess[(i, j)]
            );
        }
    }
    // Convex in (η, v, ν): undo the chain rule for t = ln η, then the Hessian is
    // positive semi-definite.
    let ev = dual.eval(&x, false);
    let eta = x[0].exp();
    let mut he = hess.clone();
    he[(0, 0)] -= eta * ev.d_eta;
    for j in 0..x.len() {
        he[(0, j)] /= eta;
        he[(j, 0)] /= eta;
    }
    let eig = he.symmetric_eigen().eigenvalues;
    assert!(eig.iter().all(|&e| e > -1e-10), "{eig}");
}

#[test]
fn subset_hessian_and_reused_densities_match_the_direct_forms() {
    let p = problem();
    let subset = [0usize, 2, 3, 7];
    let mut dual = dual_of(&p);
    if let Some(o) = dual.outcome.as_mut() {
        o.hessian_nodes = Some(&subset);
    }
    let x = [0.3f64.ln(), 0.2, -0.4, 1.5, -0.8, 0.3];
    // A trial's densities reused by the full evaluation: the same bits.
    let (_, kept) = dual.value_keeping(&x);
    let (a, b) = (
        dual.eval_reusing(&x, true, kept.as_ref()),
        dual.eval(&x, true),
    );
    assert_eq!(
        (a.value, &a.grad, &a.hessian),
        (b.value, &b.grad, &b.hessian)
    );
    // The moment expansion against the centred sum over the subset's nodes.
    let o = dual.outcome.unwrap();
    let nu = &x[3..];
    let sm = dual.outcome_softmax(nu).unwrap();
    // Contexts 0 and 3 of the problem share κ, and so one density.
    assert_eq!((sm.p.ncols(), sm.col.len()), (3, 4));
    let pf = expanded(&sm);
    let gt = o.nodes.transpose();
    let e = &gt * &pf;
    let (k, jn) = (o.kappa.nrows(), o.kappa.ncols());
    let mut want = DMatrix::zeros(k, k);
    for j in 0..jn {
        let mass: f64 = subset.iter().map(|&i| pf[(i, j)]).sum();
        for &i in &subset {
            let d = DVector::from_fn(k, |l, _| (o.nodes[(i, l)] - e[(l, j)]) * o.kappa[(l, j)]);
            want += &d * d.transpose() * (pf[(i, j)] / mass / jn as f64);
        }
    }
    let got = subset_hessian(o, &gt, &sm, &(&gt * &sm.p), 1.0 / jn as f64);
    assert!(
        (&got - &want).amax() < 1e-13 * want.amax(),
        "{got} vs {want}"
    );
    assert!(want.amax() > 1e-3);
}

#[test]
fn a_narrow_density_takes_the_hessian_from_the_nodes_that_carry_it() {
    let p = problem();
    let (mut with_subset, full) = (dual_of(&p), dual_of(&p));
    // A subset that misses where p̂ sits once ν is large.
    let subset = [0usize, 1, 2];
    if let Some(o) = with_subset.outcome.as_mut() {
        o.hessian_nodes = Some(&subset);
    }
    let x = [0.3f64.ln(), 0.2, -0.4, 40.0, -45.0, 35.0];
    let o = full.outcome.unwrap();
    let sm = full.outcome_softmax(&x[3..]).unwrap();
    let m = o.nodes.nrows();
    let pf = expanded(&sm);
    let mean: Vec<f64> = (0..m).map(|i| pf.row(i).sum()).collect();
    let top = top_mass_nodes(&mean, subset.len()).expect("p̂ narrowed onto 3 nodes");
    assert!(top.iter().any(|i| !subset.contains(i)), "{top:?}");
    let (a, b) = (
        with_subset.eval(&x, true).hessian.unwrap(),
        full.eval(&x, true).hessian.unwrap(),
    );
    // Only the outcome block differs, by less than the missing mass's share (10⁻³).
    let ob = |h: &DMatrix<f64>| h.view((3, 3), (3, 3)).clone_owned();
    let diff = (ob(&a) - ob(&b)).amax();
    assert!(diff <= 1e-3 * ob(&b).amax(), "{diff} of {}", ob(&b).amax());
    assert!(ob(&b).amax() > 1e-6);
    // The fixed subset alone would have missed the curvature.
    let gt = o.nodes.transpose();
    let e = &gt * &pf;
    let jn = o.kappa.ncols();
    let mut only_lattice = DMatrix::zeros(3, 3);
    for j in 0..jn {
        let mass: f64 = subset.iter().map(|&i| pf[(i, j)]).sum();
        for &i in &subset {
            let d = DVector::from_fn(3, |l, _| (o.nodes[(i, l)] - e[(l, j)]) * o.kappa[(l, j)]);
            only_lattice += &d * d.transpose() * (pf[(i, j)] / mass / jn as f64);
        }
    }
    // (measured: off by 47 times the Hessian's largest entry, against 7·10⁻⁵ of it)
    let wrong = (only_lattice * full.beta - ob(&b)).amax();
    assert!(wrong > ob(&b).amax(), "{wrong} of {}", ob(&b).amax());
}

#[test]
fn a_solve_cut_short_is_finished_from_where_it_stopped() {
    let p = problem();
    let dual = dual_of(&p);
    let opts = SolverOptions::default();
    let full = dual.solve(1.0, &opts);
    assert_eq!(full.status, SolverStatus::Converged, "{:?}", full.notes);
    let short = dual.solve(
        1.0,
        &SolverOptions {
            max_iterations: 2,
            ..opts
        },
    );
    assert_ne!(short.status, SolverStatus::Converged);
    let mut x0 = vec![short.eta.ln()];
    x0.extend(&short.v);
    x0.extend(&short.nu);
    let warm = dual.solve_from(x0, &opts);
    assert_eq!(warm.status, SolverStatus::Converged, "{:?}", warm.notes);
    for (a, b) in warm.weights.iter().zip(&full.weights) {
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    }
}

#[test]
fn with_the_kl_bound_inactive_the_eta_floor_costs_at_most_eta_min_epsilon() {
    // ε above ln N: no weights can reach the bound, so the dual's infimum lies at
    // η → 0 (a linear programme over the moment-matching weights).
    let (r, psi, ..) = problem();
    let epsilon = 3.0;
    assert!(epsilon > (r.len() as f64).ln());
    let dual = ContextualDual {
        r: &r,
        psi: &psi,
        outcome: None,
        beta: 0.0,
        epsilon,
    };
    let floored = dual.solve(
        1.0,
        &crate::contextual::reps::solver_options(100, 1e3, 1e-5),
    );
    assert_eq!(
        floored.status,
        SolverStatus::Converged,
        "{:?}",
        floored.notes
    );
    let eta_min = crate::contextual::reps::CONTEXTUAL_ETA_MIN;
    assert!(
        (floored.eta - eta_min).abs() <= 1e-12 * eta_min,
        "{}",
        floored.eta
    );
    assert!(floored.context_residual < 1e-5);
    // Near the infimum: the same dual with the plain floor 1e-8, given the iterations
    // the ill-conditioned walk towards it takes.
    let deep = dual.solve(
        1.0,
        &SolverOptions {
            max_iterations: 5000,
            ..SolverOptions::default()
        },
    );
    assert!(deep.context_residual < 1e-5, "{:?}", deep.notes);
    let expected = |w: &[f64]| w.iter().zip(&r).map(|(w, r)| w * r).sum::<f64>();
    // Both meet the matching only to its tolerance, which moves E_p[r] by up to
    // ‖v‖₁ times the residual (the multipliers price the constraints).
    let slack = [&floored, &deep]
        .iter()
        .map(|s| s.v.iter().map(|v| v.abs()).sum::<f64>() * s.context_residual)
        .sum::<f64>();
    let gap = expected(&deep.weights) - expected(&floored.weights);
    assert!(gap >= -slack, "{gap} vs slack {slack}");
    assert!(
        gap <= (eta_min + deep.eta) * epsilon + slack,
        "{gap} vs slack {slack}"
    );
}

#[test]
fn contextual_reps_solution_keeps_the_context_moments_and_the_bound() {
    let (r, psi, ..) = problem();
    let dual = ContextualDual {
        r: &r,
        psi: &psi,
        outcome: None,
        beta: 0.0,
        epsilon: 0.3,
    };
    let sol = dual.solve(1.0, &SolverOptions::default());
    assert_eq!(sol.status, SolverStatus::Converged, "{:?}", sol.notes);
    assert!(sol.kl <= 0.3 * (1.0 + 1e-9));
    assert!((sol.kl - 0.3).abs() < 1e-5, "{}", sol.kl);
    assert!(sol.context_residual < 1e-5);
    // The optimum of the dual: its gradient in v vanishes there.
    let mut x = vec![sol.eta.ln()];
    x.extend(&sol.v);
    let ev = dual.eval(&x, false);
    assert!(ev.grad.iter().skip(1).all(|g| g.abs() < 1e-5));
}

#[test]
fn repeated_contexts_give_the_same_evaluation_to_the_bit() {
    // The reproduction's size: 1,024 nodes, 6 features, 10 contexts of 5 rollouts, each
    // context's five columns apart in the batch. Densities, moments and Hessian computed
    // once per distinct ν∘κ_j equal those computed for each of the 50 columns, bit for
    // bit: for repeated contexts, and at ν = 0 (where every solve starts) for any.
    let (k, distinct, per) = (6, 10, 5);
    let n = distinct * per;
    let kappa = DMatrix::from_fn(k, n, |l, j| {
        1.0 + 0.1 * (((j % distinct) * 7 + l * 3) % 11) as f64
    });
    let nu: Vec<f64> = (0..k).map(|l| 0.3 * l as f64 - 0.7).collect();
    assert!(first_equal_columns(&kappa).is_some());
    assert_sharing_is_exact(&kappa, &nu, distinct);
    // Distinct contexts take one column each, but at ν = 0 they share one.
    let apart = DMatrix::from_fn(k, n, |l, j| kappa[(l, j)] + 1e-9 * j as f64);
    assert!(first_equal_columns(&apart).is_none());
    assert_sharing_is_exact(&apart, &nu, n);
    assert_sharing_is_exact(&apart, &[0.0; 6], 1);
    let wide = DMatrix::from_fn(20, n, |l, j| (0.3 * (j * 7 + l * 3) as f64).cos().abs());
    assert_sharing_is_exact(&wide, &[0.0; 20], 1);
    let nu: Vec<f64> = (0..20).map(|l| (1.3 * l as f64).sin()).collect();
    assert_sharing_is_exact(&wide, &nu, n);
}

/// The dual on 1,024 nodes and the given κ shares `distinct` densities at ν, and its
/// densities, value, gradient and Hessian equal those of one density per column.
fn assert_sharing_is_exact(kappa: &DMatrix<f64>, nu: &[f64], distinct: usize) {
    let (m, k, n) = (1024, kappa.nrows(), kappa.ncols());
    // Values of full precision, so that sums in another order round differently.
    let nodes = DMatrix::from_fn(m, k, |i, l| (0.37 * (i * (l + 3)) as f64).sin());
    let log_w: Vec<f64> = (0..m)
        .map(|i| -(m as f64).ln() + 0.1 * (i as f64).cos())
        .collect();
    let phi = DMatrix::from_fn(n, k, |i, l| ((i * 5 + l * 2) % 9) as f64 / 9.0 - 0.4);
    let hessian_nodes: Vec<usize> = (0..m).step_by(4).collect();
    let o = OutcomeTerm {
        phi: &phi,
        nodes: &nodes,
        log_w: &log_w,
        kappa,
        hessian_nodes: Some(&hessian_nodes),
    };
    let r: Vec<f64> = (0..n).map(|i| -(((i * 7) % 5) as f64) / 2.0).collect();
    let psi = DMatrix::from_fn(n, 1, |i, _| ((i % 10) as f64 - 4.5) / 3.0);
    let dual = ContextualDual {
        r: &r,
        psi: &psi,
        outcome: Some(o),
        beta: 1.0,
        epsilon: 0.5,
    };
    let shared = dual.outcome_softmax(nu).unwrap();
    let used: std::collections::BTreeSet<usize> = shared.col.iter().copied().collect();
    assert_eq!(used.len(), distinct);
    // Padded to the width at which every product runs on matrixmultiply's kernel, as J
    // columns would.
    assert_eq!(shared.p.ncols(), distinct.max(6.min(n)));
    let scaled = DMatrix::from_fn(k, n, |l, j| kappa[(l, j)] * nu[l]);
    let (full, lse) = softmax_columns(o, &scaled, &(0..n).collect::<Vec<_>>());
    let bits = |s: &[f64]| s.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    for j in 0..n {
        assert_eq!(
            bits(shared.of(j)),
            bits(&full.as_slice()[j * m..(j + 1) * m])
        );
    }
    assert_eq!(shared.value.to_bits(), lse.iter().sum::<f64>().to_bits());
    // The whole evaluation, from the shared densities and from one column per context.
    let mut x = vec![0.2, 0.1];
    x.extend(nu);
    let unshared = OutcomeSoftmax {
        p: full,
        col: (0..n).collect(),
        value: lse.iter().sum(),
    };
    let (a, b) = (
        dual.eval(&x, true),
        dual.eval_reusing(&x, true, Some(&unshared)),
    );
    assert_eq!(a.value.to_bits(), b.value.to_bits());
    assert_eq!(bits(a.grad.as_slice()), bits(b.grad.as_slice()));
    let (ha, hb) = (a.hessian.unwrap(), b.hessian.unwrap());
    assert_eq!(bits(ha.as_slice()), bits(hb.as_slice()));
    assert!(ha.amax() > 1e-3);
}
