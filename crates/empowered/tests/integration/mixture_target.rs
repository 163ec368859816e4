//! The diversity target of mixture Empowered Skills: the plain algorithm's search for β
//! on the joint-sample dual, the KL bounds under it, and the infeasible targets.

use empowered::empowered::target::entropy_of_std;
use empowered::metrics::robust_gaussian_fit_entropy;
use empowered::mixture::{mixture_update, Adaptation, MixtureConfig, MixtureEmpoweredSkills};
use empowered::outcome::{BoxRegion, OutcomeSpace};
use empowered::{Batch, EmpoweredConfig, EmpoweredSkills, Gaussian, SearchAlgorithm};

fn space() -> OutcomeSpace {
    OutcomeSpace::Continuous(BoxRegion::new(vec![-2.0; 2], vec![2.0; 2]).unwrap())
}

/// Two equally good solutions θ₀ = ±1 with θ₁ pulled to 0; the outcome is
/// (1.5·tanh θ₀, 1.5·tanh θ₁).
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

fn config(target: Option<f64>, components: usize, seed: u64) -> MixtureConfig {
    MixtureConfig {
        empowered: EmpoweredConfig {
            beta: 0.0,
            target_outcome_entropy: target,
            population_size: 60,
            seed,
            ..Default::default()
        },
        components,
        ..Default::default()
    }
}

fn initial() -> Gaussian {
    Gaussian::isotropic(vec![0.0, 0.0, 0.0], 0.5).unwrap()
}

/// Runs `iterations` updates; the reports and the final mixture's batch entropy.
fn run(cfg: MixtureConfig, iterations: usize) -> (Vec<empowered::mixture::MixtureReport>, f64) {
    let mut mix = MixtureEmpoweredSkills::new(initial(), space(), cfg).unwrap();
    let mut reports = Vec::new();
    for _ in 0..iterations {
        let thetas = mix.ask();
        let (r, o) = bimodal(&thetas);
        reports.push(mix.tell(&Batch::with_outcomes(&thetas, &r, &o)).unwrap());
    }
    let (_, o) = bimodal(&mix.ask());
    // In the target's measure, the robust fit with uniform weights.
    let uniform = vec![1.0 / o.len() as f64; o.len()];
    (reports, robust_gaussian_fit_entropy(&o, &uniform))
}

#[test]
fn one_component_under_a_target_is_targeted_empowered_skills() {
    // K = 1, no adaptation, the ML fit: the same weights, β and warm starts as the plain
    // algorithm, update after update.
    let es_config = EmpoweredConfig {
        target_outcome_std: Some(vec![0.3, 0.3]),
        seed: 9,
        ..Default::default()
    };
    let mut es = EmpoweredSkills::new(initial(), space(), es_config.clone()).unwrap();
    let mut mix = MixtureEmpoweredSkills::new(
        initial(),
        space(),
        MixtureConfig {
            empowered: es_config,
            components: 1,
            adaptation: Adaptation::off(),
            bound_fit: false,
        },
    )
    .unwrap();
    for it in 0..10 {
        let (a, b) = (es.ask(), mix.ask());
        assert_eq!(a, b, "iteration {it}");
        let (r, o) = bimodal(&a);
        let re = es.tell(&Batch::with_outcomes(&a, &r, &o)).unwrap();
        let rm = mix.tell(&Batch::with_outcomes(&b, &r, &o)).unwrap();
        let (te, tm) = (re.target.unwrap(), rm.update.target.unwrap());
        assert_eq!(te.beta, tm.beta, "iteration {it}");
        assert_eq!(te.evaluations, tm.evaluations, "iteration {it}");
        assert_eq!(te.target_entropy, tm.target_entropy);
        assert!((te.achieved_entropy - tm.achieved_entropy).abs() <= 1e-9);
        let worst = re
            .weights
            .iter()
            .zip(&rm.update.weights)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-9, "iteration {it}: weights differ by {worst:e}");
    }
}

#[test]
fn the_mixture_settles_at_its_target_within_both_kl_bounds() {
    // The reward pulls θ₁ (the outcome's y) to 0 and splits θ₀ between ±1; the target
    // holds the joint outcome cloud at h*, above what the reward alone (β = 0) leaves.
    let (_, free_h) = run(config(None, 2, 5), 40);
    for (h, seed) in [(-0.5, 1), (0.5, 2)] {
        assert!(h > free_h + 1.0, "h* = {h}: REPS-like spread {free_h:.2}");
        let cfg = config(Some(h), 2, seed);
        let eps = cfg.empowered.epsilon;
        let (reports, final_h) = run(cfg, 40);
        assert!(
            (final_h - h).abs() < 0.5,
            "h* = {h}: final outcome entropy {final_h:.3}"
        );
        for r in &reports {
            let t = r
                .update
                .target
                .as_ref()
                .expect("a targeted update reports it");
            assert_eq!(t.target_entropy, h);
            assert!(t.beta.is_finite() && t.beta >= 0.0);
            assert!(
                r.update.kl <= eps * (1.0 + 1e-9),
                "sample KL {}",
                r.update.kl
            );
            assert!(r.joint_kl <= eps * (1.0 + 1e-9), "joint KL {}", r.joint_kl);
        }
        let tail = &reports[30..];
        assert!(tail.iter().all(|r| {
            let t = r.update.target.as_ref().unwrap();
            t.reached && t.beta > 0.0 && t.achieved_entropy >= h - 0.05 - 1e-12
        }));
    }
}

#[test]
fn a_target_out_of_reach_takes_the_widest_step_and_says_so() {
    // From a narrow mixture a 1.9-per-side spread is many KL steps away.
    let narrow = Gaussian::isotropic(vec![0.0; 3], 1e-4).unwrap();
    let cfg = MixtureConfig {
        empowered: EmpoweredConfig {
            target_outcome_std: Some(vec![0.95, 0.95]),
            ..Default::default()
        },
        components: 2,
        ..Default::default()
    };
    let mut mix = MixtureEmpoweredSkills::new(narrow, space(), cfg.clone()).unwrap();
    let thetas = mix.ask();
    let (r, o) = bimodal(&thetas);
    let rep = mix.tell(&Batch::with_outcomes(&thetas, &r, &o)).unwrap();
    let t = rep.update.target.as_ref().unwrap();
    assert!(!t.reached);
    assert!(t.achieved_entropy < t.target_entropy && t.achieved_entropy > t.reps_entropy);
    assert!(rep.update.kl <= cfg.empowered.epsilon * (1.0 + 1e-9));
    assert!(rep.joint_kl <= cfg.empowered.epsilon * (1.0 + 1e-9));
    assert!(rep
        .update
        .notes
        .iter()
        .any(|n| n.contains("was not reached within the KL bound")));
}

#[test]
fn infeasible_targets_are_refused_as_for_the_plain_algorithm() {
    // Above half the box's side (2 per dimension): no outcome distribution has it.
    let cfg = |std: f64| MixtureConfig {
        empowered: EmpoweredConfig {
            target_outcome_std: Some(vec![std, std]),
            ..Default::default()
        },
        ..Default::default()
    };
    let err = MixtureEmpoweredSkills::new(initial(), space(), cfg(2.01)).unwrap_err();
    assert!(err.to_string().contains("infeasible"), "{err}");
    MixtureEmpoweredSkills::new(initial(), space(), cfg(1.99)).unwrap();
    // The offline update refuses it too, before any solve.
    let mix = empowered::mixture::GaussianMixture::single(initial());
    let (thetas, labels) = mix.sample_stratified(20, 1, 0);
    let (r, o) = bimodal(&thetas);
    let err = mixture_update(
        &mix,
        &initial(),
        &Batch::with_outcomes(&thetas, &r, &o),
        &labels,
        &cfg(2.01),
        &space(),
        0,
        None,
    )
    .unwrap_err();
    assert!(err.to_string().contains("infeasible"), "{err}");
    let wrong_len = MixtureConfig {
        empowered: EmpoweredConfig {
            target_outcome_std: Some(vec![0.3]),
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(MixtureEmpoweredSkills::new(initial(), space(), wrong_len).is_err());
    assert!(entropy_of_std(&[0.3, 0.3]).is_ok());
}

#[test]
fn the_warm_start_survives_serialisation() {
    // Until the constraint is active (β > 0), which the settling test sees by update 30.
    let mut a = MixtureEmpoweredSkills::new(initial(), space(), config(Some(0.5), 2, 2)).unwrap();
    for _ in 0..40 {
        let thetas = a.ask();
        let (r, o) = bimodal(&thetas);
        let rep = a.tell(&Batch::with_outcomes(&thetas, &r, &o)).unwrap();
        if rep.update.target.unwrap().beta > 0.0 {
            break;
        }
    }
    let json = serde_json::to_string(&a).unwrap();
    assert!(json.contains("last_beta"));
    let mut b: MixtureEmpoweredSkills = serde_json::from_str(&json).unwrap();
    let (ta, tb) = (a.ask(), b.ask());
    assert_eq!(ta, tb);
    let (r, o) = bimodal(&ta);
    let ra = a.tell(&Batch::with_outcomes(&ta, &r, &o)).unwrap();
    let rb = b.tell(&Batch::with_outcomes(&tb, &r, &o)).unwrap();
    assert_eq!(ra.update.target, rb.update.target);
    assert_eq!(ra.update.weights, rb.update.weights);
}
