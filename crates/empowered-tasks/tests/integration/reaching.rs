use empowered_tasks::dmp::DmpConfig;
use empowered_tasks::reaching::forward_kinematics;
use empowered_tasks::{ReachingConfig, ReachingTask, Task, TaskError};
use proptest::prelude::*;
use std::f64::consts::FRAC_PI_2;

fn task() -> ReachingTask {
    ReachingTask::new(ReachingConfig::default()).expect("default config is valid")
}

fn close(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
    (a[0] - b[0]).abs() < tol && (a[1] - b[1]).abs() < tol
}

/// Joints 1-3 straight at angle a, joints 4-5 straight at angle b, with
/// 3·(sin a, cos a) + 2·(sin b, cos b) = (4, 1): a posture whose tip is on the target.
fn reaching_goals() -> [f64; 5] {
    let a = (11.0f64 / 3.0 / 17f64.sqrt()).asin() - 0.25f64.atan();
    let b = (4.0 - 3.0 * a.sin()).atan2(1.0 - 3.0 * a.cos());
    [a, 0.0, 0.0, b - a, 0.0]
}

#[test]
fn kinematics_straight_up() {
    let p = forward_kinematics(&[0.0; 5], 1.0);
    assert_eq!(p.len(), 6);
    assert_eq!(p[0], [0.0, 0.0]);
    for (k, point) in p.iter().enumerate() {
        assert!(close(*point, [0.0, k as f64], 1e-15));
    }
}

#[test]
fn kinematics_known_postures() {
    // First joint turned right by 90°: the whole arm lies along +x.
    let p = forward_kinematics(&[FRAC_PI_2, 0.0, 0.0, 0.0, 0.0], 1.0);
    assert!(close(p[2], [2.0, 0.0], 1e-12));
    assert!(close(p[5], [5.0, 0.0], 1e-12));
    // Right, then back up: one link along +x, four straight up from there.
    let p = forward_kinematics(&[FRAC_PI_2, -FRAC_PI_2, 0.0, 0.0, 0.0], 1.0);
    assert!(close(p[1], [1.0, 0.0], 1e-12));
    assert!(close(p[5], [1.0, 4.0], 1e-12));
    // Folded back on itself at joint 2, with links of 0.5.
    let p = forward_kinematics(&[0.0, std::f64::consts::PI, 0.0, 0.0, 0.0], 0.5);
    assert!(close(p[2], [0.0, 0.0], 1e-12));
    assert!(close(p[5], [0.0, -1.5], 1e-12));
    // The hand-made reach posture.
    let p = forward_kinematics(&reaching_goals(), 1.0);
    assert!(close(p[5], [4.0, 1.0], 1e-12));
}

#[test]
fn dimensions_region_and_initial_distribution() {
    let task = task();
    assert_eq!(task.name(), "reaching");
    assert_eq!(task.parameter_dim(), 30);
    assert_eq!(task.outcome_dim(), 2);
    let region = task.outcome_region();
    assert_eq!(region.lower, vec![-2.0, -2.0]);
    assert_eq!(region.upper, vec![2.0, 2.0]);
    assert_eq!(task.initial_mean(), vec![0.0; 30]);
    let std = task.initial_std();
    assert_eq!(std.len(), 30);
    for (i, s) in std.iter().enumerate() {
        let expected = if i % 6 == 5 { 1.0 } else { 150.0 };
        assert_eq!(*s, expected, "std[{i}]");
    }
}

#[test]
fn compose_theta_follows_the_documented_layout() {
    let task = task();
    let weights: Vec<f64> = (0..25).map(f64::from).collect();
    let goals = [100.0, 101.0, 102.0, 103.0, 104.0];
    let theta = task.compose_theta(&weights, &goals).unwrap();
    assert_eq!(&theta[..6], &[0.0, 1.0, 2.0, 3.0, 4.0, 100.0]);
    assert_eq!(&theta[24..], &[20.0, 21.0, 22.0, 23.0, 24.0, 104.0]);
    assert!(task.compose_theta(&weights[..24], &goals).is_err());
}

#[test]
fn zero_parameters_keep_the_arm_up() {
    let task = task();
    let (rollout, trace) = task.rollout_with_trace(&[0.0; 30], 0).unwrap();
    // Tip (0, 5), target (4, 1): d² = 32, and no control is ever needed.
    assert!((rollout.reward - -3.2e6).abs() < 1e-6, "{}", rollout.reward);
    assert_eq!(rollout.outcome, vec![0.0, 2.0]);
    assert_eq!(rollout.failure, None);
    assert_eq!(trace.end_effector, [0.0, 5.0]);
    assert_eq!(trace.middle_joint, [0.0, 2.0]);
    assert_eq!(trace.joint_positions.len(), 6);
    assert_eq!(trace.action_cost, 0.0);
    assert!((trace.distance - 32f64.sqrt()).abs() < 1e-12);
    assert_eq!(trace.joint_trajectory, None);
}

#[test]
fn feed_forward_tracking_reproduces_the_dmp_and_its_cost() {
    // Without clipping the PD error stays zero and u equals the DMP acceleration, so the
    // arm ends where the DMP does and the action cost is Σ ÿ².
    let task = task();
    let goals = [0.5, -0.3, 0.2, 0.0, 0.4];
    let theta = task.compose_theta(&[0.0; 25], &goals).unwrap();
    let (rollout, trace) = task.rollout_with_trace(&theta, 0).unwrap();
    let dmp = task.dmp();
    let mut cost = 0.0;
    for (j, &g) in goals.iter().enumerate() {
        let path = dmp.rollout(0.0, 0.0, &[0.0; 5], g, 0.0).unwrap();
        assert!((trace.final_angles[j] - path.y[dmp.n_steps()]).abs() < 1e-12);
        cost += path.ydd[..dmp.n_steps()].iter().map(|a| a * a).sum::<f64>();
    }
    assert!((trace.action_cost - cost).abs() < 1e-9 * cost);
    let expected = -1e5 * trace.distance.powi(2) - 0.7 * cost;
    assert!((rollout.reward - expected).abs() < 1e-9 * expected.abs());
}

#[test]
fn hand_made_reach_beats_zero() {
    let task = task();
    let theta = task.compose_theta(&[0.0; 25], &reaching_goals()).unwrap();
    let (rollout, trace) = task.rollout_with_trace(&theta, 0).unwrap();
    let zero = task.rollout(&[0.0; 30], 0).unwrap();
    assert!(trace.distance < 1e-3, "distance {}", trace.distance);
    assert!(rollout.reward > -1e5, "reward {}", rollout.reward);
    // Both are negative: the reach costs less than a thirtieth of staying put.
    assert!(
        rollout.reward > zero.reward / 30.0,
        "{} vs {}",
        rollout.reward,
        zero.reward
    );
    assert!(close(trace.end_effector, [4.0, 1.0], 1e-3));
}

#[test]
fn rollouts_are_deterministic_and_ignore_the_seed() {
    let task = task();
    let theta: Vec<f64> = (0..30)
        .map(|i| ((i * 7919) % 13) as f64 * 10.0 - 60.0)
        .collect();
    let a = task.rollout(&theta, 1).unwrap();
    let b = task.rollout(&theta, 1).unwrap();
    let c = task.rollout(&theta, 987_654_321).unwrap();
    assert_eq!(a, b);
    assert_eq!(a, c);
    let (d, _) = task.rollout_with_trace(&theta, 5).unwrap();
    assert_eq!(a, d);
}

#[test]
fn bad_theta_is_an_error() {
    let task = task();
    assert_eq!(
        task.rollout(&[0.0; 29], 0),
        Err(TaskError::ParameterLength {
            task: "reaching".into(),
            expected: 30,
            got: 29
        })
    );
    assert!(task.rollout(&[], 0).is_err());
    let mut theta = vec![0.0; 30];
    theta[11] = f64::NAN;
    assert!(matches!(
        task.rollout(&theta, 0),
        Err(TaskError::NonFiniteParameter { index: 11, .. })
    ));
    theta[11] = f64::NEG_INFINITY;
    assert!(matches!(
        task.rollout_with_trace(&theta, 0),
        Err(TaskError::NonFiniteParameter { index: 11, .. })
    ));
}

#[test]
fn absurd_theta_fails_softly() {
    let task = task();
    // Large but representable θ only saturates the controls.
    let saturated = task.rollout(&[1e300; 30], 0).unwrap();
    assert_eq!(saturated.failure, None);
    assert!(saturated.reward >= task.config().worst_finite_reward());
    // Near the top of the f64 range the reference overflows to inf - inf = NaN.
    let (rollout, trace) = task.rollout_with_trace(&[1e307; 30], 0).unwrap();
    assert!(rollout.failure.is_some());
    assert_eq!(rollout.reward, task.config().failure_reward);
    assert!(rollout.reward < task.config().worst_finite_reward());
    assert_eq!(rollout.outcome, vec![0.0, 2.0]);
    assert_eq!(trace.joint_positions.len(), 6);
}

#[test]
fn joint_trajectory_on_request() {
    let task = ReachingTask::new(ReachingConfig {
        record_joint_trajectory: true,
        ..Default::default()
    })
    .unwrap();
    let theta = task.compose_theta(&[30.0; 25], &reaching_goals()).unwrap();
    let (rollout, trace) = task.rollout_with_trace(&theta, 0).unwrap();
    let rows = trace.joint_trajectory.expect("recorded");
    assert_eq!(rows.len(), 101);
    assert!(rows.iter().all(|r| r.len() == 5));
    assert_eq!(rows[0], vec![0.0; 5]);
    assert_eq!(rows[100], trace.final_angles);
    // Recording must not change the rollout.
    assert_eq!(task.rollout(&theta, 0).unwrap(), rollout);
}

#[test]
fn bad_configs_are_errors() {
    let bad = [
        ReachingConfig {
            n_links: 0,
            ..Default::default()
        },
        ReachingConfig {
            outcome_joint: 0,
            ..Default::default()
        },
        ReachingConfig {
            outcome_joint: 6,
            ..Default::default()
        },
        ReachingConfig {
            link_length: 0.0,
            ..Default::default()
        },
        ReachingConfig {
            u_max: f64::INFINITY,
            ..Default::default()
        },
        ReachingConfig {
            kp: -1.0,
            ..Default::default()
        },
        ReachingConfig {
            action_weight: f64::NAN,
            ..Default::default()
        },
        ReachingConfig {
            initial_goal_std: -0.1,
            ..Default::default()
        },
        ReachingConfig {
            target: [f64::NAN, 0.0],
            ..Default::default()
        },
        ReachingConfig {
            failure_reward: -1e6,
            ..Default::default()
        },
        ReachingConfig {
            dmp: DmpConfig {
                n_basis: 0,
                ..Default::default()
            },
            ..Default::default()
        },
    ];
    for config in bad {
        match ReachingTask::new(config.clone()) {
            Err(TaskError::InvalidConfig(msg)) => assert!(!msg.is_empty()),
            other => panic!("{config:?} gave {other:?}"),
        }
    }
}

#[test]
fn other_arm_sizes_work() {
    let task = ReachingTask::new(ReachingConfig {
        n_links: 3,
        link_length: 0.5,
        outcome_joint: 1,
        target: [1.0, 0.5],
        dmp: DmpConfig {
            n_basis: 4,
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
    assert_eq!(task.parameter_dim(), 15);
    assert_eq!(task.outcome_region().upper, vec![0.5, 0.5]);
    let rollout = task.rollout(&[0.0; 15], 0).unwrap();
    assert_eq!(rollout.outcome, vec![0.0, 0.5]);
    // Tip (0, 1.5): d² = 1 + 1.
    assert!((rollout.reward + 2e5).abs() < 1e-6);
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 128,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn rollouts_stay_in_bounds(z in proptest::collection::vec(-4.0f64..4.0, 30)) {
        let task = task();
        let theta: Vec<f64> = z.iter().zip(task.initial_std()).map(|(z, s)| z * s).collect();
        let rollout = task.rollout(&theta, 0).unwrap();
        prop_assert!(rollout.failure.is_none());
        prop_assert!(rollout.reward.is_finite());
        prop_assert!(rollout.reward <= 0.0);
        prop_assert!(rollout.reward >= task.config().worst_finite_reward());
        let region = task.outcome_region();
        for (o, (lo, hi)) in rollout.outcome.iter().zip(region.lower.iter().zip(&region.upper)) {
            prop_assert!(o.is_finite() && lo <= o && o <= hi, "outcome {o}");
        }
    }
}
