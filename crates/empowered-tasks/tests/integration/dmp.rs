use empowered_tasks::dmp::{Dmp, DmpConfig, DmpError, ImitationOptions};
use empowered_tasks::TaskError;
use proptest::prelude::*;

fn default_dmp() -> Dmp {
    Dmp::new(DmpConfig::default()).expect("default config is valid")
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn relative_error(truth: &[f64], estimate: &[f64]) -> f64 {
    let num: f64 = truth
        .iter()
        .zip(estimate)
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    let den: f64 = truth.iter().map(|a| a * a).sum();
    (num / den).sqrt()
}

#[test]
fn default_grid_matches_the_reaching_task() {
    let dmp = default_dmp();
    assert_eq!(dmp.n_steps(), 100);
    assert_eq!(dmp.n_basis(), 5);
    assert_eq!(dmp.times().len(), 101);
    assert!((dmp.duration() - 3.0).abs() < 1e-12);
    assert!((dmp.alpha_z() - 2.0 / 3.0).abs() < 1e-12);
}

#[test]
fn zero_weights_converge_to_the_goal() {
    let dmp = default_dmp();
    for (y0, goal) in [(0.0, 1.0), (2.0, -1.5), (-0.3, 0.7)] {
        let traj = dmp.rollout(y0, 0.0, &[0.0; 5], goal, 0.0).unwrap();
        let n = dmp.n_steps();
        assert_eq!(traj.y[0], y0);
        assert!((traj.y[n] - goal).abs() < 1e-6, "y(T) = {}", traj.y[n]);
        assert!(traj.yd[n].abs() < 1e-5, "ẏ(T) = {}", traj.yd[n]);
        // Critical damping: no overshoot past the goal.
        let overshoot = traj
            .y
            .iter()
            .map(|y| (y - goal) * (y0 - goal).signum())
            .fold(f64::INFINITY, f64::min);
        assert!(overshoot > -1e-9, "overshoot {overshoot}");
    }
}

#[test]
fn goal_velocity_ends_at_goal_and_goal_velocity() {
    let dmp = default_dmp();
    let (goal, gv) = (0.8, 1.5);
    let traj = dmp.rollout(0.0, 0.0, &[0.0; 5], goal, gv).unwrap();
    let n = dmp.n_steps();
    assert!((traj.y[n] - goal).abs() < 1e-6, "y(T) = {}", traj.y[n]);
    assert!((traj.yd[n] - gv).abs() < 1e-6, "ẏ(T) = {}", traj.yd[n]);
}

#[test]
fn goal_velocity_with_a_longer_horizon_and_more_bases() {
    let dmp = Dmp::new(DmpConfig {
        n_basis: 15,
        duration: 2.0,
        dt: 0.002,
        ..Default::default()
    })
    .unwrap();
    let traj = dmp.rollout(-0.5, 0.3, &[0.0; 15], 0.4, -2.0).unwrap();
    let n = dmp.n_steps();
    assert_eq!(n, 1000);
    assert!((traj.y[n] - 0.4).abs() < 1e-4, "y(T) = {}", traj.y[n]);
    assert!((traj.yd[n] + 2.0).abs() < 1e-3, "ẏ(T) = {}", traj.yd[n]);
}

#[test]
fn weights_shape_the_path_but_the_end_stays_near_the_goal() {
    let dmp = default_dmp();
    let flat = dmp.rollout(0.0, 0.0, &[0.0; 5], 1.0, 0.0).unwrap();
    let shaped = dmp
        .rollout(0.0, 0.0, &[200.0, -100.0, 50.0, 0.0, 0.0], 1.0, 0.0)
        .unwrap();
    assert!(max_abs_diff(&flat.y, &shaped.y) > 0.1);
    // The forcing term decays with z(T) = e^-2; the last two bases are zero here.
    assert!((shaped.y[dmp.n_steps()] - 1.0).abs() < 0.02);
}

#[test]
fn imitating_own_rollout_recovers_weights() {
    let dmp = default_dmp();
    let weights = [150.0, -80.0, 40.0, 120.0, -60.0];
    let (y0, yd0, goal, gv) = (0.2, 0.5, -0.7, 0.9);
    let demo = dmp.rollout(y0, yd0, &weights, goal, gv).unwrap();
    let options = ImitationOptions {
        initial_velocity: yd0,
        goal: Some(goal),
        goal_velocity: Some(gv),
        ..Default::default()
    };
    let fit = dmp.imitate(&demo.y, &options).unwrap();
    let err = relative_error(&weights, &fit.weights);
    assert!(err < 1e-4, "relative weight error {err}");
    assert!(fit.rms_residual < 1e-3, "rms residual {}", fit.rms_residual);
    assert_eq!(fit.y0, y0);
}

#[test]
fn imitating_with_goal_from_the_demo_reproduces_the_path() {
    // With the goal read off the demo's end, the weights absorb the (small) offset of the
    // end from the true goal, so test the reproduced path, not the weights.
    let dmp = Dmp::new(DmpConfig {
        n_basis: 10,
        ..Default::default()
    })
    .unwrap();
    let weights: Vec<f64> = (0..10).map(|k| 60.0 * ((k as f64) * 0.9).sin()).collect();
    let demo = dmp.rollout(0.0, 0.0, &weights, 1.2, 0.0).unwrap();
    let fit = dmp.imitate(&demo.y, &ImitationOptions::default()).unwrap();
    assert_eq!(fit.goal, demo.y[dmp.n_steps()]);
    let replay = dmp
        .rollout(fit.y0, fit.yd0, &fit.weights, fit.goal, fit.goal_velocity)
        .unwrap();
    let err = max_abs_diff(&demo.y, &replay.y);
    assert!(err < 5e-3, "max path error {err}");
}

#[test]
fn imitating_a_smooth_curve_fits_it() {
    let dmp = Dmp::new(DmpConfig {
        n_basis: 20,
        ..Default::default()
    })
    .unwrap();
    let demo: Vec<f64> = dmp
        .times()
        .iter()
        .map(|&t| {
            let s = t / dmp.duration();
            // A minimum-jerk move from 0 to 1 with a bump.
            s * s * s * (10.0 - 15.0 * s + 6.0 * s * s) + 0.3 * (std::f64::consts::PI * s).sin()
        })
        .collect();
    let fit = dmp.imitate(&demo, &ImitationOptions::default()).unwrap();
    let replay = dmp
        .rollout(fit.y0, fit.yd0, &fit.weights, fit.goal, fit.goal_velocity)
        .unwrap();
    let err = max_abs_diff(&demo, &replay.y);
    assert!(err < 0.02, "max path error {err}");
}

#[test]
fn bad_configs_are_errors() {
    let bad = [
        DmpConfig {
            n_basis: 0,
            ..Default::default()
        },
        DmpConfig {
            dt: 0.0,
            ..Default::default()
        },
        DmpConfig {
            dt: -0.01,
            ..Default::default()
        },
        DmpConfig {
            dt: f64::NAN,
            ..Default::default()
        },
        DmpConfig {
            duration: 0.03,
            ..Default::default()
        },
        DmpConfig {
            duration: f64::INFINITY,
            ..Default::default()
        },
        DmpConfig {
            duration: 1.0,
            dt: 0.3,
            ..Default::default()
        },
        DmpConfig {
            alpha_y: 0.0,
            ..Default::default()
        },
        DmpConfig {
            beta_y: -1.0,
            ..Default::default()
        },
        DmpConfig {
            tau: f64::NAN,
            ..Default::default()
        },
        DmpConfig {
            duration: 1e6,
            dt: 1e-6,
            ..Default::default()
        },
    ];
    for config in bad {
        match Dmp::new(config.clone()) {
            Err(DmpError::InvalidConfig(msg)) => assert!(!msg.is_empty()),
            other => panic!("{config:?} gave {other:?}"),
        }
    }
}

#[test]
fn bad_inputs_are_errors() {
    let dmp = default_dmp();
    assert_eq!(
        dmp.rollout(0.0, 0.0, &[0.0; 4], 1.0, 0.0),
        Err(DmpError::WeightCount {
            expected: 5,
            got: 4
        })
    );
    assert!(matches!(
        dmp.rollout(0.0, 0.0, &[0.0, f64::NAN, 0.0, 0.0, 0.0], 1.0, 0.0),
        Err(DmpError::NonFinite {
            name: "weights",
            ..
        })
    ));
    assert!(matches!(
        dmp.rollout(0.0, 0.0, &[0.0; 5], f64::INFINITY, 0.0),
        Err(DmpError::NonFinite { name: "goal", .. })
    ));
    assert!(matches!(
        dmp.imitate(&[0.0; 10], &ImitationOptions::default()),
        Err(DmpError::DemoLength {
            expected: 101,
            got: 10
        })
    ));
    let options = ImitationOptions {
        ridge: -1.0,
        ..Default::default()
    };
    assert!(matches!(
        dmp.imitate(&[0.0; 101], &options),
        Err(DmpError::InvalidConfig(_))
    ));
    let mut demo = vec![0.0; 101];
    demo[7] = f64::NAN;
    assert!(matches!(
        dmp.imitate(&demo, &ImitationOptions::default()),
        Err(DmpError::NonFinite { .. })
    ));
}

#[test]
fn errors_convert_to_task_errors() {
    let e: TaskError = Dmp::new(DmpConfig {
        n_basis: 0,
        ..Default::default()
    })
    .unwrap_err()
    .into();
    assert!(matches!(e, TaskError::InvalidConfig(msg) if msg.contains("n_basis")));
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 64,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn imitation_inverts_rollout(
        weights in proptest::collection::vec(-300.0f64..300.0, 5),
        y0 in -2.0f64..2.0,
        goal in -2.0f64..2.0,
        gv in -2.0f64..2.0,
    ) {
        let dmp = default_dmp();
        let demo = dmp.rollout(y0, 0.0, &weights, goal, gv).unwrap();
        let options = ImitationOptions { goal: Some(goal), goal_velocity: Some(gv), ..Default::default() };
        let fit = dmp.imitate(&demo.y, &options).unwrap();
        // The ridge bias scales with the weights' size.
        let scale = weights.iter().fold(1.0f64, |m, w| m.max(w.abs()));
        for (w, f) in weights.iter().zip(&fit.weights) {
            prop_assert!((w - f).abs() < 1e-4 * scale, "{w} vs {f}");
        }
    }

    #[test]
    fn rollouts_of_finite_inputs_are_finite(
        weights in proptest::collection::vec(-1e4f64..1e4, 5),
        goal in -10.0f64..10.0,
    ) {
        let dmp = default_dmp();
        let traj = dmp.rollout(0.0, 0.0, &weights, goal, 0.0).unwrap();
        prop_assert!(traj.y.iter().chain(&traj.yd).chain(&traj.ydd).all(|v| v.is_finite()));
    }
}
