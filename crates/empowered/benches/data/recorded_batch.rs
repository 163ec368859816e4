//! The recorded batch of `table_tennis_update_11.json`, shared by the `update` bench and the
//! test that keeps its premise (`tests/integration/refined_quadrature.rs`).
//!
//! The file is an `empowered update` input document (`docs/update-format.md`): update 11 of
//! trial 0 of table tennis β = 1.5 at seed 2017, the trial's first update whose dual did not
//! converge on the 64×64 grid and was solved again on the grid refined around the outcomes.
//! The reproduction spends most of its update time in such re-solves, which the synthetic
//! bench batch (11 iterations on the coarse grid) never needs.

use empowered::outcome::{BoxRegion, OutcomeSpace};
use empowered::{EmpoweredConfig, Gaussian};
use nalgebra::{DMatrix, DVector};
use serde_json::Value;

/// The batch, the search distribution that drew it and the update's settings.
pub struct Recorded {
    pub dist: Gaussian,
    pub thetas: Vec<Vec<f64>>,
    pub rewards: Vec<f64>,
    pub outcomes: Vec<Vec<f64>>,
    pub config: EmpoweredConfig,
    pub space: OutcomeSpace,
    pub iteration: usize,
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

impl Recorded {
    pub fn load() -> Self {
        let doc: Value = serde_json::from_str(include_str!("table_tennis_update_11.json"))
            .expect("the recorded batch is JSON");
        let mean = numbers(&doc["distribution"]["mean"]);
        let d = mean.len();
        let rows: Vec<f64> = doc["distribution"]["cov"]
            .as_array()
            .expect("cov rows")
            .iter()
            .flat_map(numbers)
            .collect();
        let dist = Gaussian::new(
            DVector::from_vec(mean),
            DMatrix::from_row_slice(d, d, &rows),
        )
        .expect("a valid Gaussian");
        let samples = doc["samples"].as_array().expect("samples");
        let bx = &doc["outcome_space"];
        Recorded {
            dist,
            thetas: samples.iter().map(|s| numbers(&s["theta"])).collect(),
            rewards: samples
                .iter()
                .map(|s| s["reward"].as_f64().expect("a reward"))
                .collect(),
            outcomes: samples.iter().map(|s| numbers(&s["outcome"])).collect(),
            config: EmpoweredConfig {
                beta: doc["beta"].as_f64().expect("beta"),
                epsilon: doc["epsilon"].as_f64().expect("epsilon"),
                seed: doc["seed"].as_u64().expect("seed"),
                ..Default::default()
            },
            space: OutcomeSpace::Continuous(
                BoxRegion::new(numbers(&bx["lower"]), numbers(&bx["upper"])).expect("a box"),
            ),
            iteration: doc["iteration"].as_u64().expect("iteration") as usize,
        }
    }
}
