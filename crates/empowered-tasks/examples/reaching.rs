//! Runs the reaching task.
//!
//! `cargo run -p empowered-tasks --example reaching` prints the reward and outcome of the
//! initial mean and of a hand-made reach.
//!
//! `cargo run -p empowered-tasks --example reaching -- spread [weight_std goal_std]`
//! samples 50 parameter vectors of the initial search distribution (seeded ChaCha8) and
//! prints how far their tips and middle joints spread; this is how the default initial
//! stds were chosen.

use empowered_tasks::{ReachingConfig, ReachingTask, Task};
use rand::{rngs::ChaCha8Rng, RngExt, SeedableRng};
use rand_distr::StandardNormal;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("spread") {
        let mut config = ReachingConfig::default();
        if let [_, w, g] = args.as_slice() {
            config.initial_weight_std = w.parse()?;
            config.initial_goal_std = g.parse()?;
        }
        return spread(config);
    }

    let task = ReachingTask::new(ReachingConfig::default())?;
    let mean = task.initial_mean();
    let (rollout, trace) = task.rollout_with_trace(&mean, 0)?;
    println!(
        "initial mean: reward {:.1}, outcome {:?}, tip {:?}",
        rollout.reward, rollout.outcome, trace.end_effector
    );

    // Joints 1-3 straight at angle a, joints 4-5 straight at angle b, solved so that
    // 3·(sin a, cos a) + 2·(sin b, cos b) = (4, 1).
    let a = (11.0f64 / 3.0 / 17f64.sqrt()).asin() - 0.25f64.atan();
    let rest = [4.0 - 3.0 * a.sin(), 1.0 - 3.0 * a.cos()];
    let b = rest[0].atan2(rest[1]);
    let theta = task.compose_theta(&[0.0; 25], &[a, 0.0, 0.0, b - a, 0.0])?;
    let (rollout, trace) = task.rollout_with_trace(&theta, 0)?;
    println!(
        "hand-made reach: reward {:.1}, outcome {:?}, tip {:?}, distance {:.4}, Σuᵀu {:.1}",
        rollout.reward, rollout.outcome, trace.end_effector, trace.distance, trace.action_cost
    );
    Ok(())
}

fn spread(config: ReachingConfig) -> Result<(), Box<dyn std::error::Error>> {
    let task = ReachingTask::new(config)?;
    let (mean, std) = (task.initial_mean(), task.initial_std());
    let mut rng = ChaCha8Rng::seed_from_u64(2017);
    let target = task.config().target;
    let (mut tips, mut mids, mut rewards) = (Vec::new(), Vec::new(), Vec::new());
    // How far the weights alone bend each joint's reference path (goal 0), in radians,
    // to compare with the goal std.
    let mut bends = Vec::new();
    let k = task.dmp().n_basis();
    let mut failures = 0;
    for _ in 0..50 {
        let theta: Vec<f64> = mean
            .iter()
            .zip(&std)
            .map(|(m, s)| m + s * rng.sample::<f64, _>(StandardNormal))
            .collect();
        for block in theta.chunks_exact(k + 1) {
            let path = task.dmp().rollout(0.0, 0.0, &block[..k], 0.0, 0.0)?;
            bends.push(path.y.iter().fold(0.0f64, |m, y| m.max(y.abs())));
        }
        let (rollout, trace) = task.rollout_with_trace(&theta, 0)?;
        failures += usize::from(rollout.failure.is_some());
        tips.push(trace.end_effector);
        mids.push(trace.middle_joint);
        rewards.push(rollout.reward);
    }
    let stats = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let s = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt();
        let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        format!("mean {m:7.3} std {s:6.3} range [{lo:7.3}, {hi:7.3}]")
    };
    let col = |p: &[[f64; 2]], i: usize| p.iter().map(|x| x[i]).collect::<Vec<_>>();
    let angle: Vec<f64> = tips.iter().map(|p| p[0].atan2(p[1]).to_degrees()).collect();
    let radius: Vec<f64> = tips.iter().map(|p| p[0].hypot(p[1])).collect();
    let near = tips
        .iter()
        .filter(|p| (p[0] - target[0]).hypot(p[1] - target[1]) < 1.0)
        .count();
    let right = tips.iter().filter(|p| p[0] > 0.0).count();
    let below = tips.iter().filter(|p| p[1] < 0.0).count();
    rewards.sort_by(f64::total_cmp);
    println!(
        "weight std {}, goal std {} rad, 50 samples, {failures} failures",
        task.config().initial_weight_std,
        task.config().initial_goal_std
    );
    println!("tip x        {}", stats(&col(&tips, 0)));
    println!("tip y        {}", stats(&col(&tips, 1)));
    println!("tip angle°   {}", stats(&angle));
    println!("tip radius   {}", stats(&radius));
    println!("weight bend  {}", stats(&bends));
    println!("p2 x         {}", stats(&col(&mids, 0)));
    println!("p2 y         {}", stats(&col(&mids, 1)));
    println!(
        "tips right of the base {right}/50, below the base {below}/50, within 1 of the target {near}/50"
    );
    println!(
        "reward median {:.3e}, best {:.3e}",
        rewards[25], rewards[49]
    );
    Ok(())
}
