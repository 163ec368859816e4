//! The table-tennis task: the imitated stroke, rewards, outcomes, failure reasons and bad input.

use empowered_tasks::table_tennis::player::{BallGun, GunVariant, PlayerConfig};
use empowered_tasks::table_tennis::task::{
    LostReturn, OutcomeKind, TableTennisConfig, TableTennisTask,
};
use empowered_tasks::table_tennis::RewardShape;
use empowered_tasks::{Task, TaskError};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

fn task() -> TableTennisTask {
    TableTennisTask::new(TableTennisConfig::default()).unwrap()
}

const FAILURES: [&str; 6] = [
    "non_finite",
    "joint_limits",
    "no_hit",
    "no_landing",
    "net",
    "off_table",
];

fn assert_well_formed(task: &TableTennisTask, r: &empowered_tasks::Rollout) {
    assert!(r.reward.is_finite() && r.reward <= 20.0);
    let region = task.outcome_region();
    assert_eq!(r.outcome.len(), task.outcome_dim());
    for (i, o) in r.outcome.iter().enumerate() {
        assert!(
            o.is_finite() && *o >= region.lower[i] && *o <= region.upper[i],
            "{:?}",
            r.outcome
        );
    }
    if let Some(f) = &r.failure {
        assert!(FAILURES.contains(&f.as_str()), "unknown failure {f}");
    }
}

#[test]
fn initial_mean_returns_the_ball_onto_the_target() {
    let task = task();
    assert_eq!(task.parameter_dim(), 18);
    let mean = task.initial_mean();
    // g = q_f, ġ = q̇_f.
    assert_eq!(&mean[..9], &task.plan().q_hit[..]);
    assert_eq!(&mean[9..], &task.plan().qd_hit[..]);
    let (rollout, trace) = task.rollout_with_trace(&mean, 0).unwrap();
    assert_eq!(rollout.failure, None);
    let [x, y] = trace.landing_point.unwrap();
    let d = (x - 0.45).hypot(y - 1.15);
    // Measured: 1.2 mm (reward 19.99); the player's own stroke lands within 0.01 mm.
    assert!(d < 3e-3, "landing {d} m from the target");
    assert!((rollout.reward - 20.0 * 2.0 / (d + 2.0)).abs() < 1e-12);
    assert_eq!(rollout.outcome, vec![x, y]);
    // The trace is complete and agrees with the plain rollout.
    assert_eq!(task.rollout(&mean, 0).unwrap(), rollout);
    assert!(trace.hit);
    assert!((trace.hit_time.unwrap() - task.plan().hit_time).abs() < 3e-3);
    assert_eq!(trace.links_at_hit.as_ref().unwrap().len(), 6);
    assert!(trace.ball_path.len() > 100 && trace.racket_path.len() > 100);
    assert!(trace.min_distance <= 0.02 + 1e-12);
    let speed = trace.landing_speed.unwrap();
    assert!(speed > 3.0 && speed < 8.0, "{speed}");
}

#[test]
fn superposed_dmp_trajectory_equals_direct_rollouts() {
    let task = task();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(5);
    let rest = task.robot().config().rest_posture;
    let dt = task.dmp().dt();
    for _ in 0..5 {
        let theta: Vec<f64> = task
            .initial_mean()
            .iter()
            .map(|m| m + 0.3 * Distribution::<f64>::sample(&StandardNormal, &mut rng))
            .collect::<Vec<f64>>();
        let traj = task.joint_trajectory(&theta).unwrap();
        for j in 0..9 {
            let direct = task
                .dmp()
                .rollout(rest[j], 0.0, &task.weights()[j], theta[j], theta[9 + j])
                .unwrap();
            for i in 0..=task.dmp().n_steps() {
                assert!((traj.q[i][j] - direct.y[i]).abs() < 1e-9);
                let centred = direct.yd[i] + 0.5 * dt * direct.ydd[i];
                assert!((traj.qd[i][j] - centred).abs() < 1e-9);
            }
        }
        // The return ends at rest.
        let last = traj.q.last().unwrap();
        assert!((0..9).all(|j| (last[j] - rest[j]).abs() < 1e-9));
    }
}

#[test]
fn imitation_reproduces_the_hitting_state() {
    let task = task();
    let traj = task.joint_trajectory(&task.initial_mean()).unwrap();
    let n = task.plan().hit_step;
    for j in 0..9 {
        assert!(
            (traj.q[n][j] - task.plan().q_hit[j]).abs() < 1e-4,
            "joint {j}"
        );
        assert!(
            (traj.qd[n][j] - task.plan().qd_hit[j]).abs() < 2e-3,
            "joint {j}"
        );
    }
}

#[test]
fn rollouts_are_deterministic_given_theta_and_seed() {
    let config = TableTennisConfig {
        ball_gun: BallGun {
            velocity_noise: 0.1,
            ..BallGun::default()
        },
        ..Default::default()
    };
    let task = TableTennisTask::new(config).unwrap();
    let mean = task.initial_mean();
    let a = task.rollout(&mean, 42).unwrap();
    assert_eq!(a, task.rollout(&mean, 42).unwrap());
    // The gun noise depends on the seed.
    let others: Vec<_> = (0..5).map(|s| task.rollout(&mean, s).unwrap()).collect();
    assert!(others.iter().any(|o| o.outcome != a.outcome));
    // Without noise the seed does not matter.
    let quiet = self::task();
    assert_eq!(
        quiet.rollout(&mean, 1).unwrap(),
        quiet.rollout(&mean, 2).unwrap()
    );
}

#[test]
fn wrong_length_and_non_finite_theta_are_errors() {
    let task = task();
    assert!(matches!(
        task.rollout(&[0.0; 17], 0),
        Err(TaskError::ParameterLength {
            expected: 18,
            got: 17,
            ..
        })
    ));
    let mut theta = task.initial_mean();
    theta[3] = f64::NAN;
    assert!(matches!(
        task.rollout(&theta, 0),
        Err(TaskError::NonFiniteParameter { index: 3, .. })
    ));
    theta[3] = f64::INFINITY;
    assert!(task.rollout_with_trace(&theta, 0).is_err());
}

#[test]
fn overflowing_theta_is_a_non_finite_failure() {
    let task = task();
    // Finite but absurd: the superposition g·B + ġ·C overflows to infinity.
    let theta: Vec<f64> = (0..18)
        .map(|i| if i < 9 { 1e308 } else { -1e308 })
        .collect();
    let r = task.rollout(&theta, 0).unwrap();
    assert_eq!(r.failure.as_deref(), Some("non_finite"));
    assert_eq!(r.reward, -2.0);
    assert_well_formed(&task, &r);
}

#[test]
fn joint_limit_violation_is_a_miss() {
    let task = task();
    let mut theta = task.initial_mean();
    theta[3] = 2.5; // J1 goal near its ±2.6 limit: the DMP overshoots it
    theta[12] = 5.0;
    let (r, trace) = task.rollout_with_trace(&theta, 0).unwrap();
    assert_eq!(r.failure.as_deref(), Some("joint_limits"));
    assert!(r.reward <= 0.0 && r.reward > -2.0, "{}", r.reward);
    assert!((r.reward + trace.min_distance).abs() < 1e-12);
    assert_well_formed(&task, &r);
}

#[test]
fn missing_the_ball_earns_minus_the_closest_distance() {
    let task = task();
    let mut theta = task.initial_mean();
    theta[0] += 0.2; // the base 20 cm to the side: the disc (radius 7.6 cm) passes beside the ball
    let (r, trace) = task.rollout_with_trace(&theta, 0).unwrap();
    assert_eq!(r.failure.as_deref(), Some("no_hit"));
    assert!(!trace.hit && trace.landing_point.is_none());
    assert!((r.reward + trace.min_distance).abs() < 1e-12);
    // The disc's rim passes roughly 20 − 7.6 cm from the ball's centre (the disc is tilted).
    assert!(r.reward < -0.05 && r.reward > -0.2, "{}", r.reward);
    // The missed ball falls behind the robot: its outcome is clamped to the region's y = 0 edge.
    assert_eq!(r.outcome[1], 0.0);
    assert_well_formed(&task, &r);
    // Moving farther away makes the reward worse (the miss reward has a useful slope).
    theta[0] = task.initial_mean()[0] - 0.2;
    let other_side = task.rollout(&theta, 0).unwrap();
    assert_eq!(other_side.failure.as_deref(), Some("no_hit"));
    let mut theta_far = task.initial_mean();
    theta_far[0] += 0.26;
    let far = task.rollout(&theta_far, 0).unwrap();
    assert_eq!(far.failure.as_deref(), Some("no_hit"));
    assert!(far.reward < r.reward, "{} vs {}", far.reward, r.reward);
}

#[test]
fn a_ball_into_the_net_is_recorded() {
    // A target just behind the net: the steeply falling ball meets the net first.
    let config = TableTennisConfig {
        player: PlayerConfig {
            target: [0.45, 0.05],
            ..Default::default()
        },
        ..Default::default()
    };
    let task = TableTennisTask::new(config).unwrap();
    let (r, trace) = task.rollout_with_trace(&task.initial_mean(), 0).unwrap();
    assert_eq!(r.failure.as_deref(), Some("net"));
    let [_, y] = trace.landing_point.unwrap();
    assert!(y < 0.0, "the ball dropped on the robot's side");
    assert_well_formed(&task, &r);
    // A lost return earns the miss reward by default.
    assert!(
        (r.reward + trace.min_distance).abs() < 1e-12,
        "{}",
        r.reward
    );
}

/// The default loses the point for a ball off the table; `LostReturn::Landing` scores
/// it by its distance like any landing, and the offset sets the slope.
#[test]
fn off_table_returns_lose_the_point_unless_configured() {
    // A target just beyond the end line: the imitated stroke lands off the table.
    let off = |lost_return, reward_offset| {
        let config = TableTennisConfig {
            player: PlayerConfig {
                target: [0.3, 1.45],
                ..Default::default()
            },
            lost_return,
            reward_offset,
            ..Default::default()
        };
        let task = TableTennisTask::new(config).unwrap();
        task.rollout_with_trace(&task.initial_mean(), 0).unwrap()
    };
    let (miss, trace) = off(LostReturn::Miss, 2.0);
    assert_eq!(miss.failure.as_deref(), Some("off_table"));
    let [x, y] = trace.landing_point.unwrap();
    assert!(y > 1.37, "landed at y = {y}");
    assert!((miss.reward + trace.min_distance).abs() < 1e-12);
    assert!(miss.reward < 0.0 && miss.reward > -0.05, "{}", miss.reward);
    let d = (x - 0.3).hypot(y - 1.45);
    let (landing, _) = off(LostReturn::Landing, 2.0);
    assert_eq!(landing.failure.as_deref(), Some("off_table"));
    assert!((landing.reward - 40.0 / (d + 2.0)).abs() < 1e-12);
    // The specification's original reward min(1/(d + 0.05), 20).
    let (spec, _) = off(LostReturn::Landing, 0.05);
    assert!((spec.reward - 1.0 / (d + 0.05)).abs() < 1e-12);
}

/// The capped shape changes the landing reward only: a lost return still earns the miss
/// reward by default, and under `LostReturn::Landing` the capped reward of its distance.
#[test]
fn capped_reward_keeps_the_lost_return_cases() {
    let off = |lost_return, reward_shape| {
        let config = TableTennisConfig {
            player: PlayerConfig {
                target: [0.3, 1.45],
                ..Default::default()
            },
            lost_return,
            reward_shape,
            reward_cap_radius: 0.1,
            ..Default::default()
        };
        let task = TableTennisTask::new(config).unwrap();
        task.rollout_with_trace(&task.initial_mean(), 0).unwrap()
    };
    let (offset_miss, _) = off(LostReturn::Miss, RewardShape::Offset);
    let (miss, trace) = off(LostReturn::Miss, RewardShape::Capped);
    assert_eq!(miss.failure.as_deref(), Some("off_table"));
    assert_eq!(miss.reward, offset_miss.reward);
    assert!((miss.reward + trace.min_distance).abs() < 1e-12);
    let [x, y] = trace.landing_point.unwrap();
    let d = (x - 0.3).hypot(y - 1.45);
    let (landing, _) = off(LostReturn::Landing, RewardShape::Capped);
    assert_eq!(landing.failure.as_deref(), Some("off_table"));
    let expected = if d <= 0.1 { 20.0 } else { 20.0 * 0.1 / d };
    assert!(
        (landing.reward - expected).abs() < 1e-12,
        "{} at d = {d}",
        landing.reward
    );
    assert_eq!(landing.outcome, miss.outcome);
}

/// Capped at c = 0.1 m, the imitated stroke (within millimetres of the target) earns the
/// full reward, and samples around it earn `20·min(1, c/d)` of their distance; the
/// offset shape's default stays `20·2/(d + 2)` (checked by the next test).
#[test]
fn capped_reward_is_flat_within_the_radius() {
    let config = TableTennisConfig {
        reward_shape: RewardShape::Capped,
        ..Default::default()
    };
    let task = TableTennisTask::new(config).unwrap();
    let r = task.rollout(&task.initial_mean(), 0).unwrap();
    assert!(r.failure.is_none());
    assert_eq!(r.reward, 20.0);
    let mean = task.initial_mean();
    let std = task.initial_std();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(7);
    let (mut inside, mut beyond) = (0, 0);
    for i in 0..60 {
        let theta: Vec<f64> = mean
            .iter()
            .zip(&std)
            .map(|(m, s)| m + s * Distribution::<f64>::sample(&StandardNormal, &mut rng))
            .collect();
        let (r, trace) = task.rollout_with_trace(&theta, i).unwrap();
        if r.failure.is_none() {
            let [x, y] = trace.landing_point.unwrap();
            let d = (x - 0.45).hypot(y - 1.15);
            if d <= 0.1 {
                inside += 1;
                assert_eq!(r.reward, 20.0);
            } else {
                beyond += 1;
                assert!((r.reward - 2.0 / d).abs() < 1e-12);
            }
        }
    }
    assert!(inside > 0 && beyond > 0, "{inside} inside, {beyond} beyond");
}

#[test]
fn a_bad_cap_radius_is_refused_by_name() {
    for c in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        let config = TableTennisConfig {
            reward_shape: RewardShape::Capped,
            reward_cap_radius: c,
            ..Default::default()
        };
        let err = TableTennisTask::new(config).unwrap_err();
        assert!(
            matches!(&err, TaskError::InvalidConfig(m) if m.contains("reward_cap_radius")),
            "{err}"
        );
    }
}

/// The reward falls with the distance from the target: 20 on it, 12 at 1.33 m.
#[test]
fn reward_falls_gently_with_distance() {
    let task = task();
    let mean = task.initial_mean();
    let std = task.initial_std();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(7);
    let mut landed = Vec::new();
    for i in 0..60 {
        let theta: Vec<f64> = mean
            .iter()
            .zip(&std)
            .map(|(m, s)| m + s * Distribution::<f64>::sample(&StandardNormal, &mut rng))
            .collect();
        let (r, trace) = task.rollout_with_trace(&theta, i).unwrap();
        if r.failure.is_none() {
            let [x, y] = trace.landing_point.unwrap();
            landed.push(((x - 0.45).hypot(y - 1.15), r.reward));
        }
    }
    assert!(landed.len() > 40, "{}", landed.len());
    landed.sort_by(|a, b| a.0.total_cmp(&b.0));
    for w in landed.windows(2) {
        assert!(w[1].1 <= w[0].1, "{w:?}");
    }
    for (d, r) in &landed {
        assert!((r - 40.0 / (d + 2.0)).abs() < 1e-12);
        assert!(*r > 12.0 && *r <= 20.0);
    }
}

#[test]
fn balls_that_never_arrive_are_misses_not_panics() {
    // Wild gun noise: many balls never reach the hitting plane or miss the table.
    let config = TableTennisConfig {
        ball_gun: BallGun {
            velocity_noise: 3.0,
            position_noise: 0.3,
            ..BallGun::default()
        },
        ..Default::default()
    };
    let task = TableTennisTask::new(config).unwrap();
    let mean = task.initial_mean();
    let mut no_hit = 0;
    for seed in 0..60 {
        let r = task.rollout(&mean, seed).unwrap();
        assert_well_formed(&task, &r);
        if r.failure.as_deref() == Some("no_hit") {
            no_hit += 1;
            assert!(r.reward < 0.0);
        }
    }
    assert!(no_hit > 30, "{no_hit}");
}

#[test]
fn unplayable_configurations_are_config_errors() {
    let below = TableTennisConfig {
        ball_gun: BallGun {
            variant: GunVariant::Centre,
            ..BallGun::default()
        },
        ..Default::default()
    };
    let err = TableTennisTask::new(below).unwrap_err();
    assert!(
        matches!(&err, TaskError::InvalidConfig(m) if m.contains("below the table plane")),
        "{err}"
    );
    let unreachable = TableTennisConfig {
        player: PlayerConfig {
            hitting_plane_y: 0.5,
            ..Default::default()
        },
        ..Default::default()
    };
    let err = TableTennisTask::new(unreachable).unwrap_err();
    assert!(
        matches!(&err, TaskError::InvalidConfig(m) if m.contains("unreachable")),
        "{err}"
    );
    let never = TableTennisConfig {
        player: PlayerConfig {
            hitting_plane_y: -9.0,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(TableTennisTask::new(never).is_err());
    let bad = TableTennisConfig {
        arm_goal_std: 0.0,
        ..Default::default()
    };
    assert!(TableTennisTask::new(bad).is_err());
    let bad = TableTennisConfig {
        max_time: f64::NAN,
        ..Default::default()
    };
    assert!(TableTennisTask::new(bad).is_err());
}

#[test]
fn impact_speed_outcome() {
    let task = TableTennisTask::new(TableTennisConfig {
        outcome: OutcomeKind::ImpactSpeed,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(task.outcome_dim(), 1);
    assert_eq!(task.outcome_region().upper, vec![12.0]);
    let (r, trace) = task.rollout_with_trace(&task.initial_mean(), 0).unwrap();
    assert!((r.outcome[0] - trace.landing_speed.unwrap()).abs() < 1e-12);
    assert_well_formed(&task, &r);
}

/// The initial search distribution: most samples hit, the returns spread over decimetres.
#[test]
fn initial_distribution_mostly_hits_and_explores() {
    let task = task();
    let mean = task.initial_mean();
    let std = task.initial_std();
    assert_eq!(std.len(), 18);
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(2026);
    let n = 300;
    let (mut hits, mut on_table) = (0, 0);
    let mut points = Vec::new();
    for i in 0..n {
        let theta: Vec<f64> = mean
            .iter()
            .zip(&std)
            .map(|(m, s)| m + s * Distribution::<f64>::sample(&StandardNormal, &mut rng))
            .collect::<Vec<f64>>();
        let r = task.rollout(&theta, i).unwrap();
        assert_well_formed(&task, &r);
        if !matches!(
            r.failure.as_deref(),
            Some("no_hit" | "joint_limits" | "non_finite")
        ) {
            hits += 1;
        }
        if r.failure.is_none() {
            on_table += 1;
            points.push(r.outcome);
        }
    }
    // Measured (seed 2026): 300 of 300 hit, 288 land on the opponent's half.
    assert!(hits as f64 >= 0.95 * n as f64, "hits {hits}/{n}");
    assert!(
        on_table as f64 >= 0.85 * n as f64,
        "on the table {on_table}/{n}"
    );
    let spread = |k: usize| {
        let m = points.iter().map(|p| p[k]).sum::<f64>() / points.len() as f64;
        (points.iter().map(|p| (p[k] - m).powi(2)).sum::<f64>() / points.len() as f64).sqrt()
    };
    let (sx, sy) = (spread(0), spread(1));
    // Measured: 14 cm in x and 12 cm in y.
    assert!(
        sx > 0.05 && sx < 0.3 && sy > 0.05 && sy < 0.3,
        "spread ({sx}, {sy})"
    );
}

#[test]
fn left_ball_gun_variant_is_imitated_too() {
    let config = TableTennisConfig {
        ball_gun: BallGun {
            variant: GunVariant::Left,
            ..BallGun::default()
        },
        ..Default::default()
    };
    let task = TableTennisTask::new(config).unwrap();
    let r = task.rollout(&task.initial_mean(), 0).unwrap();
    // Measured: 19.53.
    assert_eq!(r.failure, None);
    assert!(r.reward > 19.0, "{}", r.reward);
}
