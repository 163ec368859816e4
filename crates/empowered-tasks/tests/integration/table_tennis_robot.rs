//! Kinematics of the table-tennis robot: Jacobians against finite differences, and inverse
//! kinematics on reachable and unreachable targets.

use empowered_tasks::table_tennis::robot::{IkError, IkTarget, Joints, Robot, RobotConfig, DOF};
use rand::{RngExt, SeedableRng};

fn robot() -> Robot {
    Robot::new(RobotConfig::default()).unwrap()
}

/// A uniformly random posture inside the limits, shrunk by `margin` on each side.
fn random_q(robot: &Robot, rng: &mut rand::rngs::ChaCha8Rng, margin: f64) -> Joints {
    let c = robot.config();
    std::array::from_fn(|i| {
        let span = c.upper[i] - c.lower[i];
        c.lower[i] + span * (margin + (1.0 - 2.0 * margin) * rng.random::<f64>())
    })
}

#[test]
fn jacobians_match_central_differences() {
    let robot = robot();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(7);
    let h = 1e-6;
    for _ in 0..50 {
        let q = random_q(&robot, &mut rng, 0.0);
        let jp = robot.position_jacobian(&q);
        let jn = robot.normal_jacobian(&q);
        for i in 0..DOF {
            let mut qp = q;
            let mut qm = q;
            qp[i] += h;
            qm[i] -= h;
            let (pp, pm) = (robot.racket_pose(&qp), robot.racket_pose(&qm));
            let dp = (pp.centre - pm.centre) / (2.0 * h);
            let dn = (pp.normal - pm.normal) / (2.0 * h);
            assert!(
                (jp.column(i) - dp).norm() < 1e-7,
                "position column {i}: {} vs {dp}",
                jp.column(i)
            );
            assert!((jn.column(i) - dn).norm() < 1e-7, "normal column {i}");
        }
    }
}

#[test]
fn racket_state_velocity_is_the_jacobian_times_qd() {
    let robot = robot();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(8);
    let h = 1e-6;
    for _ in 0..20 {
        let q = random_q(&robot, &mut rng, 0.0);
        let qd: Joints = std::array::from_fn(|_| rng.random_range(-2.0..2.0));
        let state = robot.racket_state(&q, &qd);
        let q_next: Joints = std::array::from_fn(|i| q[i] + h * qd[i]);
        let q_prev: Joints = std::array::from_fn(|i| q[i] - h * qd[i]);
        let (a, b) = (robot.racket_pose(&q_next), robot.racket_pose(&q_prev));
        assert!((state.velocity - (a.centre - b.centre) / (2.0 * h)).norm() < 1e-7);
        // The normal turns with the angular velocity: ṅ = ω × n.
        let n_dot = (a.normal - b.normal) / (2.0 * h);
        assert!((state.angular_velocity.cross(&state.normal) - n_dot).norm() < 1e-7);
        // A point on the disc 5 cm from the centre moves with v + ω × r.
        let offset = state.normal.cross(&nalgebra::Vector3::x()).normalize() * 0.05;
        let point = state.centre + offset;
        assert!(
            (state.point_velocity(&point) - state.velocity - state.angular_velocity.cross(&offset))
                .norm()
                < 1e-12
        );
    }
}

#[test]
fn ik_reaches_poses_generated_by_forward_kinematics() {
    let robot = robot();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(11);
    let rest = robot.config().rest_posture;
    let trials = 100;
    let mut reached = 0;
    for _ in 0..trials {
        // Postures between the rest posture and a random one: the task's hitting postures
        // lie in this neighbourhood.
        let far = random_q(&robot, &mut rng, 0.05);
        let q: Joints = std::array::from_fn(|i| rest[i] + 0.5 * (far[i] - rest[i]));
        let pose = robot.racket_pose(&q);
        let v = [
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
        ];
        let target = IkTarget {
            position: pose.centre.into(),
            normal: Some(pose.normal.into()),
            two_sided: false,
            velocity: Some(v),
        };
        if let Ok(sol) = robot.inverse_kinematics(&target, &rest) {
            reached += 1;
            let got = robot.racket_state(&sol.q, &sol.qd);
            assert!(robot.within_limits(&sol.q));
            assert!((got.centre - pose.centre).norm() < 1e-6);
            assert!((got.normal - pose.normal).norm() < 1e-6);
            assert!((got.velocity - nalgebra::Vector3::from(v)).norm() < 1e-6);
        }
    }
    // Measured: every one of the 100 targets is reached.
    assert_eq!(reached, trials, "reached {reached} of {trials}");
}

#[test]
fn ik_reaches_whole_workspace_poses_mostly() {
    let robot = robot();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(12);
    let trials = 100;
    let mut reached = 0;
    for _ in 0..trials {
        let q = random_q(&robot, &mut rng, 0.0);
        let pose = robot.racket_pose(&q);
        let target = IkTarget::pose(pose.centre.into(), pose.normal.into());
        if let Ok(sol) = robot.inverse_kinematics(&target, &robot.config().rest_posture) {
            reached += 1;
            assert!((robot.racket_pose(&sol.q).centre - pose.centre).norm() < 1e-6);
        }
    }
    // Local DLS from the rest posture with a few restarts cannot promise the whole
    // workspace (far postures sit behind joint limits); measured 83 of 100 (seed 12).
    assert!(reached >= 80, "reached {reached} of {trials}");
}

#[test]
fn ik_fails_cleanly_on_unreachable_poses() {
    let robot = robot();
    let rest = robot.config().rest_posture;
    // 3 m from the base: beyond the arm's 1.5 m plus the base's travel.
    let far = IkTarget::pose([0.0, 0.5, 0.5], [0.0, 1.0, 0.0]);
    match robot.inverse_kinematics(&far, &rest) {
        Err(IkError::Unreachable { position_error, .. }) => assert!(position_error > 1.0),
        other => panic!("expected Unreachable, got {other:?}"),
    }
    // Reachable position, but non-finite input is rejected up front.
    let nan = IkTarget::pose([f64::NAN, -2.2, 0.3], [0.0, 1.0, 0.0]);
    assert!(matches!(
        robot.inverse_kinematics(&nan, &rest),
        Err(IkError::InvalidTarget(_))
    ));
    let zero_normal = IkTarget::pose([0.0, -2.2, 0.3], [0.0, 0.0, 0.0]);
    assert!(matches!(
        robot.inverse_kinematics(&zero_normal, &rest),
        Err(IkError::InvalidTarget(_))
    ));
    // The error message says what to change.
    let msg = robot
        .inverse_kinematics(&far, &rest)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("unreachable") && msg.contains("closer"));
}

#[test]
fn limits_and_link_positions() {
    let robot = robot();
    let c = robot.config().clone();
    assert!(robot.within_limits(&c.rest_posture));
    let mut q = c.rest_posture;
    q[6] = 3.2; // J4 above 3.1
    assert!(!robot.within_limits(&q));
    assert!(robot.within_limits(&robot.clamp(&q)));
    let links = robot.link_positions(&c.rest_posture);
    assert_eq!(links.len(), 6);
    // Consecutive points are the link lengths apart.
    let d = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    assert!((d(links[0], links[1]) - c.shoulder).abs() < 1e-12);
    assert!((d(links[1], links[2]) - c.upper_arm).abs() < 1e-12);
    assert!((d(links[2], links[3]) - c.elbow_offset).abs() < 1e-12);
    assert!((d(links[4], links[5]) - c.racket_length).abs() < 1e-12);
    // Invalid configurations are errors, not panics.
    let bad = RobotConfig {
        upper_arm: f64::NAN,
        ..RobotConfig::default()
    };
    assert!(Robot::new(bad).is_err());
    let bad = RobotConfig {
        rest_posture: [1.0; 9],
        ..RobotConfig::default()
    };
    assert!(Robot::new(bad).is_err());
}
