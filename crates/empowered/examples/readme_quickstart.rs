//! The README's library example, compiled by `cargo build --examples` so the README stays true.
//!
//! `my_simulator` is a toy: θ ∈ R² are the joint angles of a two-link planar arm with links of
//! 0.5 m, the outcome is where its tip ends up, and the reward is minus the squared distance
//! of the tip from a circle of radius 0.8 m around the shoulder, in cm². Every point of the
//! circle is equally good, so REPS (run after the snippet with the same budget) settles on
//! one arc of it, while Empowered Skills keeps tips all around the circle.
//!
//! Run with `cargo run --release -p empowered --example readme_quickstart`.

use empowered::outcome::{BoxRegion, OutcomeSpace};
use empowered::{Batch, EmpoweredConfig, EmpoweredSkills, Gaussian, SearchAlgorithm};
use empowered::{Reps, RepsConfig};

/// Rewards and tip positions of a batch of joint angles.
fn my_simulator(thetas: &[Vec<f64>]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let outcomes: Vec<Vec<f64>> = thetas
        .iter()
        .map(|t| {
            let (a, b) = (t[0], t[0] + t[1]);
            vec![0.5 * (a.cos() + b.cos()), 0.5 * (a.sin() + b.sin())]
        })
        .collect();
    let rewards = outcomes
        .iter()
        .map(|o| -(100.0 * (o[0].hypot(o[1]) - 0.8)).powi(2))
        .collect();
    (rewards, outcomes)
}

/// Mean distance of the tips from the circle (mm), and the arc of the circle they cover
/// (degrees: 360 minus the widest angular gap between neighbouring tips).
fn spread(outcomes: &[Vec<f64>]) -> (f64, f64) {
    let n = outcomes.len() as f64;
    let off = outcomes
        .iter()
        .map(|o| 1e3 * (o[0].hypot(o[1]) - 0.8).abs())
        .sum::<f64>()
        / n;
    let mut angles: Vec<f64> = outcomes
        .iter()
        .map(|o| o[1].atan2(o[0]).to_degrees())
        .collect();
    angles.sort_by(f64::total_cmp);
    let wrap = angles[0] + 360.0 - angles[angles.len() - 1];
    let widest = angles.windows(2).map(|w| w[1] - w[0]).fold(wrap, f64::max);
    (off, 360.0 - widest)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // --- the README's snippet, verbatim ---
    let space = OutcomeSpace::Continuous(BoxRegion::new(vec![-1.0; 2], vec![1.0; 2])?);
    let config = EmpoweredConfig {
        beta: 1.0,
        epsilon: 0.5,
        seed: 7,
        ..Default::default()
    };
    let mut es = EmpoweredSkills::new(Gaussian::isotropic(vec![0.0; 2], 0.2)?, space, config)?;
    for _ in 0..50 {
        let thetas = es.ask(); // 50 parameter vectors
        let (rewards, outcomes) = my_simulator(&thetas); // any simulator or robot
        let report = es.tell(&Batch::with_outcomes(&thetas, &rewards, &outcomes))?;
        assert!(report.kl <= 0.5 * (1.0 + 1e-9)); // the KL bound holds
    }
    // --- end of the snippet ---

    let config = RepsConfig {
        epsilon: 0.5,
        seed: 7,
        ..Default::default()
    };
    let mut reps = Reps::new(Gaussian::isotropic(vec![0.0; 2], 0.2)?, config)?;
    for _ in 0..50 {
        let thetas = reps.ask();
        let (rewards, _) = my_simulator(&thetas);
        reps.tell(&Batch::new(&thetas, &rewards))?;
    }

    println!("after 50 updates of 50 rollouts, the next 50 rollouts' tips:");
    for (name, algorithm) in [
        ("Empowered Skills", &mut es as &mut dyn SearchAlgorithm),
        ("REPS", &mut reps),
    ] {
        let (_, outcomes) = my_simulator(&algorithm.ask());
        let (off, arc) = spread(&outcomes);
        println!("  {name:<16} {off:6.2} mm from the circle on average, covering {arc:5.1}° of it");
    }
    Ok(())
}
