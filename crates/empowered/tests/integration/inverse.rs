//! The inverse diversity term: signed β over outcome groups, on a toy problem with two
//! outcome coordinates o = θ and the reward −|θ|², for the plain and the mixture
//! algorithm.

use empowered::mixture::{Adaptation, MixtureConfig, MixtureEmpoweredSkills};
use empowered::outcome::{BoxRegion, OutcomeGroups, OutcomeSpace};
use empowered::{Batch, EmpoweredConfig, EmpoweredSkills, Gaussian, SearchAlgorithm};

const ITERATIONS: usize = 12;

fn space() -> OutcomeSpace {
    OutcomeSpace::Continuous(BoxRegion::new(vec![-3.0; 2], vec![3.0; 2]).unwrap())
}

fn rewards(thetas: &[Vec<f64>]) -> Vec<f64> {
    thetas
        .iter()
        .map(|t| -(t[0] * t[0] + t[1] * t[1]))
        .collect()
}

fn config(betas: Option<[f64; 2]>, seed: u64) -> EmpoweredConfig {
    EmpoweredConfig {
        beta: 0.0,
        seed,
        population_size: 60,
        outcome_groups: betas.map(|b| OutcomeGroups {
            groups: vec![vec![0], vec![1]],
            betas: b.to_vec(),
        }),
        ..Default::default()
    }
}

/// The final per-coordinate std of the plain algorithm's Gaussian.
fn plain(betas: Option<[f64; 2]>, seed: u64) -> [f64; 2] {
    let initial = Gaussian::isotropic(vec![0.0, 0.0], 1.0).unwrap();
    let mut es = EmpoweredSkills::new(initial, space(), config(betas, seed)).unwrap();
    for _ in 0..ITERATIONS {
        let t = es.ask();
        let r = rewards(&t);
        let rep = es.tell(&Batch::with_outcomes(&t, &r, &t)).unwrap();
        assert!(rep.kl <= 0.5 * (1.0 + 1e-9));
    }
    let c = es.distribution().cov();
    [c[(0, 0)].sqrt(), c[(1, 1)].sqrt()]
}

/// The per-coordinate std of 400 samples of the final mixture (two components).
fn mixture(betas: Option<[f64; 2]>, seed: u64) -> [f64; 2] {
    let initial = Gaussian::isotropic(vec![0.0, 0.0], 1.0).unwrap();
    let mut es = MixtureEmpoweredSkills::new(
        initial,
        space(),
        MixtureConfig {
            empowered: config(betas, seed),
            components: 2,
            adaptation: Adaptation::off(),
            bound_fit: true,
        },
    )
    .unwrap();
    for _ in 0..ITERATIONS {
        let t = es.ask();
        let r = rewards(&t);
        let rep = es.tell(&Batch::with_outcomes(&t, &r, &t)).unwrap();
        assert!(rep.update.kl <= 0.5 * (1.0 + 1e-9));
    }
    let (t, _) = es.distribution().sample_stratified(400, 99, 0);
    let std = |j: usize| {
        let m = t.iter().map(|x| x[j]).sum::<f64>() / t.len() as f64;
        (t.iter().map(|x| (x[j] - m).powi(2)).sum::<f64>() / (t.len() - 1) as f64).sqrt()
    };
    [std(0), std(1)]
}

/// β₁ > 0, β₂ < 0 against β₂ = 0 (same β₁): the second coordinate shrinks more; against
/// REPS (β = 0 everywhere): the first stays wider. Every seed, both algorithms.
#[test]
fn a_negative_beta_concentrates_its_group_and_a_positive_one_spreads_its_own() {
    for algorithm in [plain as fn(Option<[f64; 2]>, u64) -> [f64; 2], mixture] {
        for seed in 0..3 {
            let signed = algorithm(Some([1.0, -1.0]), seed);
            let spread_only = algorithm(Some([1.0, 0.0]), seed);
            let reps = algorithm(None, seed);
            assert!(
                signed[1] < spread_only[1],
                "seed {seed}: std of o₂ {} (β₂ < 0) vs {} (β₂ = 0)",
                signed[1],
                spread_only[1]
            );
            assert!(
                signed[0] > reps[0],
                "seed {seed}: std of o₁ {} (β₁ > 0) vs {} (REPS)",
                signed[0],
                reps[0]
            );
        }
    }
}

/// A single group with β > 0 over every coordinate is plain Empowered Skills.
#[test]
fn one_positive_group_over_everything_is_empowered_skills() {
    let initial = Gaussian::isotropic(vec![0.2, -0.1], 0.5).unwrap();
    let grouped = EmpoweredConfig {
        outcome_groups: Some(OutcomeGroups {
            groups: vec![vec![0, 1]],
            betas: vec![0.7],
        }),
        ..config(None, 5)
    };
    let plain_config = EmpoweredConfig {
        beta: 0.7,
        ..config(None, 5)
    };
    let mut a = EmpoweredSkills::new(initial.clone(), space(), grouped).unwrap();
    let mut b = EmpoweredSkills::new(initial, space(), plain_config).unwrap();
    for _ in 0..4 {
        let t = a.ask();
        assert_eq!(t, b.ask());
        let r = rewards(&t);
        let (ra, rb) = (
            a.tell(&Batch::with_outcomes(&t, &r, &t)).unwrap(),
            b.tell(&Batch::with_outcomes(&t, &r, &t)).unwrap(),
        );
        let worst = ra
            .weights
            .iter()
            .zip(&rb.weights)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-12, "{worst:e}");
    }
}

#[test]
fn groups_that_do_not_fit_the_outcome_are_refused() {
    let initial = Gaussian::isotropic(vec![0.0, 0.0], 1.0).unwrap();
    let bad = EmpoweredConfig {
        outcome_groups: Some(OutcomeGroups {
            groups: vec![vec![0], vec![2]],
            betas: vec![1.0, -1.0],
        }),
        ..config(None, 0)
    };
    assert!(EmpoweredSkills::new(initial.clone(), space(), bad).is_err());
    let finite = OutcomeSpace::Finite { categories: 3 };
    assert!(EmpoweredSkills::new(initial, finite, config(Some([1.0, -1.0]), 0)).is_err());
}
