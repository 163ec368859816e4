//! Reference numbers for the Python bindings' skill library and selector
//! (`python/tests/test_opponent.py`): a `skills.json` written by Rust, samples of its
//! skills, and a run of EXP3.S, printed as JSON. The Python side loads the file, draws the
//! same samples and replays the run, and must reproduce every number bit for bit.
//!
//! ```sh
//! cargo run -p empowered --example skills_reference
//! ```

use empowered::selector::{Exp3S, Exp3SConfig};
use empowered::skills::{OutcomeSummary, Skill, SkillLibrary};
use empowered::Gaussian;
use serde_json::json;

fn main() {
    let skill = |name: &str, mean: Vec<f64>, cov: &[Vec<f64>]| Skill {
        name: name.into(),
        distribution: Gaussian::from_rows(mean, cov).expect("a valid covariance"),
        mean_reward: 17.25,
        outcome: OutcomeSummary {
            mean: vec![0.1, 1.05],
            std: vec![0.02, 0.03],
            successes: 48,
        },
        provenance: format!("skills_reference: {name}"),
    };
    let library = SkillLibrary {
        task: "table-tennis".into(),
        skills: vec![
            skill(
                "narrow",
                vec![0.1, -0.2, 0.3],
                &[
                    vec![0.01, 0.002, 0.0],
                    vec![0.002, 0.02, 0.001],
                    vec![0.0, 0.001, 0.03],
                ],
            ),
            skill(
                "wide",
                vec![-1.0, 0.5, 2.0],
                &[
                    vec![1.0, 0.3, 0.1],
                    vec![0.3, 0.5, 0.0],
                    vec![0.1, 0.0, 0.25],
                ],
            ),
        ],
    };
    // Skill 2 wins the episodes t with t % 3 == 2, the others every fifth.
    let mut selector = Exp3S::new(3, Exp3SConfig::tuned(3, 60, 2), 5).expect("valid rates");
    let mut picks = Vec::new();
    for t in 0..60usize {
        let i = selector.ask();
        let won = if i == 2 { t % 3 == 2 } else { t % 5 == 0 };
        selector
            .tell(i, if won { 1.0 } else { 0.0 })
            .expect("a valid reward");
        picks.push(i);
    }
    let out = json!({
        "library": library.to_json().expect("serialisable"),
        "samples": {
            "skill_0": library.sample(0, 3, 2017).expect("skill 0"),
            "skill_1": library.sample(1, 4, 9).expect("skill 1"),
        },
        "exp3s": {
            "picks": picks,
            "probabilities": selector.probabilities(),
            "gamma": selector.config().gamma,
            "alpha": selector.config().alpha,
        },
    });
    println!("{out}");
}
