//! Mixture Empowered Skills: the dual over joint samples, the K = 1 identity with
//! Empowered Skills, the chain-rule split of the KL, and the add/delete rules.

use empowered::dual::{EmpoweredDual, SolverOptions};
use empowered::mixture::{
    mixture_update, Adaptation, GaussianMixture, MixtureConfig, MixtureEmpoweredSkills,
};
use empowered::outcome::{BoxRegion, OutcomeSpace, Quadrature, QuadratureConfig, RbfFeatures};
use empowered::rng::stream;
use empowered::{standardize, Batch, EmpoweredConfig, EmpoweredSkills, Gaussian, SearchAlgorithm};

fn space() -> OutcomeSpace {
    OutcomeSpace::Continuous(BoxRegion::new(vec![-2.0; 2], vec![2.0; 2]).unwrap())
}

/// Two equally good solutions θ₀ = ±1; the outcome is (tanh θ₀, tanh θ₁).
fn bimodal(thetas: &[Vec<f64>]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let r = thetas
        .iter()
        .map(|t| -(t[0].abs() - 1.0).powi(2) - 0.5 * t[1..].iter().map(|v| v * v).sum::<f64>())
        .collect();
    let o = thetas
        .iter()
        .map(|t| vec![1.5 * t[0].tanh(), 1.5 * t[1].tanh()])
        .collect();
    (r, o)
}

fn two_components() -> GaussianMixture {
    GaussianMixture::new(
        vec![0.4, 0.6],
        vec![
            Gaussian::isotropic(vec![-0.8, 0.2, 0.0], 0.3).unwrap(),
            Gaussian::isotropic(vec![0.7, -0.1, 0.1], 0.2).unwrap(),
        ],
    )
    .unwrap()
}

#[test]
fn one_component_without_adaptation_is_empowered_skills() {
    let initial = Gaussian::isotropic(vec![0.3, -0.2, 0.1], 0.4).unwrap();
    let es_config = EmpoweredConfig {
        beta: 0.3,
        seed: 9,
        ..Default::default()
    };
    let mut es = EmpoweredSkills::new(initial.clone(), space(), es_config.clone()).unwrap();
    let mut mix = MixtureEmpoweredSkills::new(
        initial,
        space(),
        MixtureConfig {
            empowered: es_config,
            components: 1,
            adaptation: Adaptation::off(),
            // Empowered Skills' own (unbounded) ML fit, so that the Gaussians match too.
            bound_fit: false,
        },
    )
    .unwrap();
    for it in 0..8 {
        let (a, b) = (es.ask(), mix.ask());
        assert_eq!(a, b, "iteration {it}: the same samples");
        let (r, o) = bimodal(&a);
        let re = es.tell(&Batch::with_outcomes(&a, &r, &o)).unwrap();
        let rm = mix.tell(&Batch::with_outcomes(&b, &r, &o)).unwrap();
        let worst = re
            .weights
            .iter()
            .zip(&rm.update.weights)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-9, "iteration {it}: weights differ by {worst:e}");
        let (g, m) = (es.distribution(), &mix.distribution().components()[0]);
        assert!((g.mean() - m.mean()).amax() <= 1e-9, "iteration {it}");
        assert!((g.cov() - m.cov()).amax() <= 1e-9, "iteration {it}");
        assert_eq!(mix.distribution().len(), 1);
        // One component: the sample KL is all component KL, and the joint KL is the
        // Gaussian KL Empowered Skills reports.
        assert!(rm.sample_weight_kl.abs() <= 1e-12);
        assert!((rm.joint_kl - re.gaussian_kl).abs() <= 1e-9 * re.gaussian_kl.max(1.0));
    }
}

#[test]
fn the_dual_over_joint_samples_has_the_finite_difference_gradient() {
    let mix = two_components();
    let (thetas, labels) = mix.sample_stratified(40, 3, 0);
    let (rewards, outcomes) = bimodal(&thetas);
    let config = MixtureConfig {
        empowered: EmpoweredConfig {
            beta: 0.5,
            seed: 4,
            quadrature: QuadratureConfig {
                grid_points_per_dim: 32,
                ..Default::default()
            },
            ..Default::default()
        },
        components: 2,
        adaptation: Adaptation::off(),
        bound_fit: true,
    };
    let up = mixture_update(
        &mix,
        &mix.components()[0],
        &Batch::with_outcomes(&thetas, &rewards, &outcomes),
        &labels,
        &config,
        &space(),
        0,
        None,
    )
    .unwrap();
    // The same dual, built by hand from the joint samples: the features are drawn from
    // the outcomes on the update's stream, as the update draws them.
    let region = BoxRegion::new(vec![-2.0; 2], vec![2.0; 2]).unwrap();
    let q = Quadrature::for_region(&region, &config.empowered.quadrature, 0);
    let cell = q.resolution.iter().cloned().fold(0.0, f64::max);
    let f = RbfFeatures::from_outcomes(
        &outcomes,
        config.empowered.features.count,
        cell.max(empowered::outcome::WIDTH_RANGE.0),
        &mut stream(4, &[empowered::rng::domain::TELL, 0]),
    )
    .unwrap();
    let (r, s) = standardize(&rewards);
    let phi = f.matrix(&outcomes);
    let nodes = q.node_features(&f);
    let log_w = vec![q.log_weight; nodes.len()];
    let dual = EmpoweredDual {
        r: &r,
        phi: &phi,
        nodes: &nodes,
        log_w: &log_w,
        beta: config.empowered.beta / s,
        epsilon: config.empowered.epsilon,
        l2: 0.0,
    };
    let eta0 = empowered::dual::solve_reps(&r, 0.5, &SolverOptions::default()).eta;
    let sol = dual.solve(
        eta0,
        &SolverOptions {
            nu_bound: config.empowered.nu_bound,
            ..Default::default()
        },
    );
    let worst = sol
        .weights
        .iter()
        .zip(&up.report.update.weights)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-9, "the update solves this dual: {worst:e}");
    // Finite differences at the solution and at points around it.
    let mut rng = stream(21, &[]);
    let k = phi.ncols();
    for trial in 0..10 {
        let mut x = vec![sol.eta.ln()];
        x.extend(sol.nu.iter().cloned());
        if trial > 0 {
            use rand::RngExt;
            for v in x.iter_mut() {
                *v += rng.random_range(-0.5..0.5);
            }
        }
        let e = dual.eval(&x, false);
        for i in 0..=k {
            let step = 1e-5;
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[i] += step;
            xm[i] -= step;
            let fd = (dual.value(&xp) - dual.value(&xm)) / (2.0 * step);
            assert!(
                (fd - e.grad[i]).abs() <= 1e-6 * (1.0 + e.grad[i].abs()),
                "trial {trial} grad[{i}]: fd {fd} vs {}",
                e.grad[i]
            );
        }
    }
}

#[test]
fn every_update_holds_the_bound_and_its_chain_rule_split() {
    let initial = Gaussian::isotropic(vec![0.0; 3], 0.5).unwrap();
    let mut mix = MixtureEmpoweredSkills::new(
        initial,
        space(),
        MixtureConfig {
            empowered: EmpoweredConfig {
                beta: 0.2,
                population_size: 60,
                seed: 5,
                ..Default::default()
            },
            components: 3,
            ..Default::default()
        },
    )
    .unwrap();
    for it in 0..15 {
        let thetas = mix.ask();
        let (r, o) = bimodal(&thetas);
        let rep = mix.tell(&Batch::with_outcomes(&thetas, &r, &o)).unwrap();
        let u = &rep.update;
        assert!(u.kl <= 0.5 * (1.0 + 1e-9), "iteration {it}: {}", u.kl);
        // The split, recomputed from the reported masses.
        let labels_mass: Vec<f64> = {
            let mut m = vec![0.0; rep.components_before];
            let mut i = 0;
            for (k, &c) in rep.component_samples.iter().enumerate() {
                for _ in 0..c {
                    m[k] += u.weights[i];
                    i += 1;
                }
            }
            m
        };
        let split = rep.sample_weight_kl
            + labels_mass
                .iter()
                .zip(&rep.sample_component_kl)
                .map(|(p, k)| p * k)
                .sum::<f64>();
        assert!(
            (split - u.kl).abs() <= 1e-9 * u.kl.max(1.0),
            "iteration {it}"
        );
        assert_eq!(rep.component_kl.len(), rep.components_before);
        // The bounded fit: the joint KL (an upper bound on the mixture's KL) ≤ ε, and
        // recomputed from its parts.
        assert!(
            rep.joint_kl <= 0.5 * (1.0 + 1e-9),
            "iteration {it}: {}",
            rep.joint_kl
        );
        assert!(
            rep.fit_step > 0.0 && rep.fit_step <= 1.0 && rep.ml_joint_kl >= rep.joint_kl - 1e-12
        );
        assert!(rep.weight_kl <= rep.joint_kl + 1e-12, "iteration {it}");
        assert!(rep.component_kl.iter().all(|c| c.is_finite() && *c >= 0.0));
        let w = mix.distribution().weights();
        assert!(
            (w.iter().sum::<f64>() - 1.0).abs() <= 1e-12,
            "iteration {it}"
        );
        assert_eq!(rep.components_after, w.len());
    }
}

#[test]
fn deleting_keeps_the_weights_normalised_and_within_its_bound() {
    let mix = GaussianMixture::new(
        vec![0.5, 0.49, 0.01],
        vec![
            Gaussian::isotropic(vec![-1.0, 0.0, 0.0], 0.2).unwrap(),
            Gaussian::isotropic(vec![1.0, 0.0, 0.0], 0.2).unwrap(),
            Gaussian::isotropic(vec![0.0, 1.0, 0.0], 0.2).unwrap(),
        ],
    )
    .unwrap();
    let fewer = mix.without(2).unwrap();
    assert_eq!(fewer.len(), 2);
    assert!((fewer.weights().iter().sum::<f64>() - 1.0).abs() <= 1e-15);
    assert!(mix.without(3).is_err());
    let kl = mc_kl(&fewer, &mix, 20_000);
    assert!(kl <= -(-0.01f64).ln_1p() + 1e-3, "{kl}");
    // Through the update: the 1 %-component gets one sample at most and is deleted.
    let (thetas, labels) = mix.sample_stratified(50, 2, 0);
    let (r, o) = bimodal(&thetas);
    let up = mixture_update(
        &mix,
        &mix.components()[0],
        &Batch::with_outcomes(&thetas, &r, &o),
        &labels,
        &MixtureConfig {
            components: 3,
            adaptation: Adaptation {
                add_threshold: f64::MAX,
                ..Default::default()
            },
            ..Default::default()
        },
        &space(),
        0,
        None,
    )
    .unwrap();
    let w = up.mixture.weights();
    assert!((w.iter().sum::<f64>() - 1.0).abs() <= 1e-12, "{w:?}");
    assert!(w.iter().all(|&v| v >= 0.02), "{w:?}");
    assert!(!up.report.deleted.is_empty(), "{:?}", up.report);
    for d in &up.report.deleted {
        assert!(d.weight < 0.02 && d.kl_bound <= 0.0203, "{d:?}");
    }
}

/// KL(a ‖ b) by Monte Carlo over `n` samples of a.
fn mc_kl(a: &GaussianMixture, b: &GaussianMixture, n: usize) -> f64 {
    let (xs, _) = a.sample_stratified(n, 77, 0);
    xs.iter()
        .map(|x| a.log_pdf(x).unwrap() - b.log_pdf(x).unwrap())
        .sum::<f64>()
        / n as f64
}

#[test]
fn adding_a_component_keeps_the_kl_bound() {
    let mix = two_components();
    for (i, mean) in [[0.0, 1.0, 0.0], [2.0, 0.0, -1.0], [-0.8, 0.2, 0.1]]
        .iter()
        .enumerate()
    {
        let g = mix.components()[i % 2]
            .with_mean(empowered::nalgebra::DVector::from_column_slice(mean))
            .unwrap();
        let per = mix.add_kl_bound(&g);
        let delta = (0.2f64).min(0.5 / per);
        let more = mix.with_component(g, delta).unwrap();
        assert_eq!(more.len(), 3);
        assert!((more.weights().iter().sum::<f64>() - 1.0).abs() <= 1e-15);
        let kl = mc_kl(&more, &mix, 40_000);
        assert!(delta * per <= 0.5 + 1e-12);
        assert!(
            kl <= delta * per + 0.01,
            "case {i}: KL {kl} > bound {}",
            delta * per
        );
    }
    // Through the update: a component added by the rule stays within add_kl.
    let initial = Gaussian::isotropic(vec![0.0; 3], 0.6).unwrap();
    let mut es = MixtureEmpoweredSkills::new(
        initial,
        space(),
        MixtureConfig {
            empowered: EmpoweredConfig {
                beta: 0.2,
                population_size: 80,
                seed: 1,
                ..Default::default()
            },
            adaptation: Adaptation {
                add_threshold: 0.0,
                add_interval: 1,
                add_kl: 0.1,
                ..Default::default()
            },
            ..Default::default()
        },
    )
    .unwrap();
    let mut adds = 0;
    for _ in 0..6 {
        let before = es.distribution().clone();
        let thetas = es.ask();
        let (r, o) = bimodal(&thetas);
        let rep = es.tell(&Batch::with_outcomes(&thetas, &r, &o)).unwrap();
        if let Some(a) = &rep.added {
            adds += 1;
            assert!(a.kl_bound <= 0.1 * (1.0 + 1e-12), "{a:?}");
            assert!(a.weight >= 0.02 && a.weight <= 0.2, "{a:?}");
            assert_eq!(es.distribution().len(), rep.components_after);
            assert!(es.distribution().len() <= before.len() + 1);
        }
    }
    assert!(adds > 0, "a threshold of 0 nats adds components");
}

#[test]
fn the_state_round_trips_through_serde_and_continues_identically() {
    let mut a = MixtureEmpoweredSkills::new(
        Gaussian::isotropic(vec![0.0; 3], 0.5).unwrap(),
        space(),
        MixtureConfig {
            components: 2,
            ..Default::default()
        },
    )
    .unwrap();
    let t = a.ask();
    let (r, o) = bimodal(&t);
    a.tell(&Batch::with_outcomes(&t, &r, &o)).unwrap();
    let json = serde_json::to_string(&a).unwrap();
    let mut b: MixtureEmpoweredSkills = serde_json::from_str(&json).unwrap();
    let (ta, tb) = (a.ask(), b.ask());
    assert_eq!(ta, tb);
    let (r, o) = bimodal(&ta);
    let ra = a.tell(&Batch::with_outcomes(&ta, &r, &o)).unwrap();
    let rb = b.tell(&Batch::with_outcomes(&tb, &r, &o)).unwrap();
    assert_eq!(ra, rb);
}

#[test]
fn bad_input_is_refused_with_a_clear_error() {
    let g = Gaussian::isotropic(vec![0.0; 2], 0.5).unwrap();
    let bad = |c: MixtureConfig| MixtureEmpoweredSkills::new(g.clone(), space(), c).unwrap_err();
    let e = bad(MixtureConfig {
        components: 0,
        ..Default::default()
    });
    assert!(e.to_string().contains("components"), "{e}");
    let e = bad(MixtureConfig {
        components: 8,
        ..Default::default()
    });
    assert!(e.to_string().contains("max_components"), "{e}");
    let mix = GaussianMixture::single(g.clone());
    let t = vec![vec![0.0, 0.0]; 10];
    let r = vec![0.0; 10];
    let e = mixture_update(
        &mix,
        &g,
        &Batch::with_outcomes(&t, &r, &t),
        &[1; 10],
        &MixtureConfig::default(),
        &space(),
        0,
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains("label"), "{e}");
    // θ that ask did not return are labelled by responsibility.
    let mut es = MixtureEmpoweredSkills::new(g, space(), MixtureConfig::default()).unwrap();
    let t: Vec<Vec<f64>> = (0..50).map(|i| vec![i as f64 / 50.0, 0.1]).collect();
    let r: Vec<f64> = t.iter().map(|v| -v[0]).collect();
    assert!(es.tell(&Batch::with_outcomes(&t, &r, &t)).is_ok());
    let nan = vec![f64::NAN; 50];
    assert!(es.tell(&Batch::with_outcomes(&t, &nan, &t)).is_err());
}
