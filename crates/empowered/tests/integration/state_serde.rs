//! Every algorithm's whole state survives a serde round trip (the Python bindings pickle
//! through it): the restored copy asks and tells exactly as the original.

use empowered::outcome::{BoxRegion, OutcomeSpace};
use empowered::{
    Batch, CmaEs, CmaEsConfig, EmpoweredConfig, EmpoweredSkills, Gaussian, More, MoreConfig, Reps,
    RepsConfig, SearchAlgorithm,
};
use serde::de::DeserializeOwned;
use serde::Serialize;

fn rewards(thetas: &[Vec<f64>]) -> Vec<f64> {
    thetas
        .iter()
        .map(|t| -t.iter().map(|x| (x - 0.5) * (x - 0.5)).sum::<f64>())
        .collect()
}

fn step<A: SearchAlgorithm>(alg: &mut A, with_outcomes: bool) -> f64 {
    let thetas = alg.ask();
    let r = rewards(&thetas);
    let o: Vec<Vec<f64>> = thetas.iter().map(|t| vec![t[0], t[1]]).collect();
    let batch = if with_outcomes {
        Batch::with_outcomes(&thetas, &r, &o)
    } else {
        Batch::new(&thetas, &r)
    };
    alg.tell(&batch).unwrap().kl
}

fn round_trip<A>(mut alg: A, with_outcomes: bool)
where
    A: SearchAlgorithm + Serialize + DeserializeOwned,
{
    for _ in 0..3 {
        step(&mut alg, with_outcomes);
    }
    let json = serde_json::to_string(&alg).unwrap();
    let mut copy: A = serde_json::from_str(&json).unwrap();
    assert_eq!(copy.iteration(), alg.iteration());
    for _ in 0..2 {
        assert_eq!(copy.ask(), alg.ask());
        assert_eq!(
            step(&mut copy, with_outcomes).to_bits(),
            step(&mut alg, with_outcomes).to_bits()
        );
    }
    assert_eq!(copy.distribution(), alg.distribution());
}

fn initial() -> Gaussian {
    Gaussian::isotropic(vec![0.1; 4], 0.25).unwrap()
}

#[test]
fn reps_state_round_trips() {
    let config = RepsConfig {
        population_size: 10,
        seed: 1,
        ..Default::default()
    };
    round_trip(Reps::new(initial(), config).unwrap(), false);
}

#[test]
fn empowered_state_round_trips() {
    let space = OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; 2], vec![1.0; 2]).unwrap());
    let config = EmpoweredConfig {
        population_size: 10,
        seed: 2,
        ..Default::default()
    };
    round_trip(
        EmpoweredSkills::new(initial(), space, config).unwrap(),
        true,
    );
}

#[test]
fn more_state_round_trips() {
    let config = MoreConfig {
        population_size: Some(10),
        seed: 3,
        ..Default::default()
    };
    round_trip(More::new(initial(), config).unwrap(), false);
}

#[test]
fn cmaes_state_round_trips() {
    let config = CmaEsConfig {
        population_size: Some(10),
        seed: 4,
        ..Default::default()
    };
    round_trip(CmaEs::new(vec![0.1; 4], config).unwrap(), false);
}
