//! The table-tennis task in a few lines: the hand-coded player's landing point and the
//! reward of the initial policy mean.
//!
//! `cargo run --release -p empowered-tasks --example table_tennis`

use empowered_tasks::table_tennis::player::BallGun;
use empowered_tasks::table_tennis::task::{TableTennisConfig, TableTennisTask};
use empowered_tasks::{Task, TaskError};

fn main() -> Result<(), TaskError> {
    let config = TableTennisConfig::default();
    let target = config.player.target;
    let task = TableTennisTask::new(config)?;

    // The player's own stroke (cubic polynomials from the rest posture).
    let plan = task.plan();
    let ball = BallGun::default().nominal();
    let episode = task.player().play(&ball, plan);
    println!(
        "hit planned at t = {:.3} s at ({:.3}, {:.3}, {:.3}), racket speed {:.2} m/s along the normal",
        plan.hit_time, plan.ball_position[0], plan.ball_position[1], plan.ball_position[2], plan.racket_speed
    );
    match episode.landing {
        Some(l) => println!(
            "player's landing point: ({:.4}, {:.4}), {:.3} mm from the target ({}, {})",
            l.position.x,
            l.position.y,
            1e3 * (l.position.x - target[0]).hypot(l.position.y - target[1]),
            target[0],
            target[1]
        ),
        None => println!("the player's stroke did not return the ball"),
    }

    // The DMP imitation at the initial mean θ = (q_f, q̇_f).
    let (rollout, trace) = task.rollout_with_trace(&task.initial_mean(), 0)?;
    println!(
        "initial mean: reward {:.3}, outcome {:?}, landing speed {:.2} m/s, failure {:?}",
        rollout.reward,
        rollout.outcome,
        trace.landing_speed.unwrap_or(f64::NAN),
        rollout.failure
    );
    Ok(())
}
