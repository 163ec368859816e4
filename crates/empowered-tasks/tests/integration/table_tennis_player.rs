//! The hand-coded player: its stroke, simulated in the physics, returns the default ball
//! onto the target.

use empowered_tasks::table_tennis::episode::EpisodeEnd;
use empowered_tasks::table_tennis::physics::{Physics, PhysicsConfig};
use empowered_tasks::table_tennis::player::{
    BallGun, GunVariant, Player, PlayerConfig, PlayerError,
};
use empowered_tasks::table_tennis::robot::{Robot, RobotConfig};

fn player(config: PlayerConfig) -> Player {
    let physics = Physics::new(PhysicsConfig::default()).unwrap();
    let robot = Robot::new(RobotConfig::default()).unwrap();
    Player::new(physics, robot, config).unwrap()
}

#[test]
fn stroke_returns_the_default_ball_onto_the_target() {
    let player = player(PlayerConfig::default());
    let ball = BallGun::default().nominal();
    let plan = player.plan(&ball).unwrap();
    let stroke = player.stroke(&plan);
    assert!(
        stroke.q.iter().all(|q| player.robot().within_limits(q)),
        "the stroke stays within the joint limits"
    );
    let episode = player.play(&ball, &plan);
    let (t_hit, _) = episode.hit.expect("the racket hits the ball");
    assert!(
        (t_hit - plan.hit_time).abs() < 1e-5,
        "hit at {t_hit}, planned {}",
        plan.hit_time
    );
    assert_eq!(episode.end, EpisodeEnd::Landed);
    assert!(!episode.net);
    let landing = episode.landing.unwrap();
    assert!(
        landing.on_table && landing.position.y > 0.0,
        "on the opponent's half"
    );
    let d = (landing.position.x - 0.45).hypot(landing.position.y - 1.15);
    // Measured: 0.003 mm (the hit falls on a 500 Hz sample, where the racket state is exact).
    assert!(d < 1e-3, "landing error {d} m");
    // The flight took the planned 0.8 s.
    assert!((landing.time - t_hit - 0.8).abs() < 2e-3);
}

#[test]
fn mirror_law_of_the_plan() {
    let player = player(PlayerConfig::default());
    let plan = player.plan(&BallGun::default().nominal()).unwrap();
    let n = nalgebra::Vector3::from(plan.normal);
    let (v_in, v_out) = (
        nalgebra::Vector3::from(plan.velocity_in),
        nalgebra::Vector3::from(plan.velocity_out),
    );
    // The racket law with the planned racket velocity s·n gives back v_out exactly.
    let v_r = n * plan.racket_speed;
    let predicted = v_in + n * (1.78 * n.dot(&(v_r - v_in)));
    assert!((predicted - v_out).norm() < 1e-12);
    assert!((n.norm() - 1.0).abs() < 1e-12);
    // The joint state at the hit realises the planned racket state.
    let state = player.robot().racket_state(&plan.q_hit, &plan.qd_hit);
    assert!((state.centre - nalgebra::Vector3::from(plan.racket_position)).norm() < 1e-6);
    assert!(state.normal.dot(&n).abs() > 1.0 - 1e-9);
    assert!((state.velocity - v_r).norm() < 1e-6);
}

#[test]
fn left_variant_is_returned_too() {
    let player = player(PlayerConfig::default());
    let gun = BallGun {
        variant: GunVariant::Left,
        ..BallGun::default()
    };
    let ball = gun.nominal();
    let plan = player.plan(&ball).unwrap();
    let landing = player.play(&ball, &plan).landing.expect("returned");
    assert!((landing.position.x - 0.45).hypot(landing.position.y - 1.15) < 1e-3);
}

#[test]
fn centre_variant_cannot_be_played_at_the_default_plane() {
    let player = player(PlayerConfig::default());
    let gun = BallGun {
        variant: GunVariant::Centre,
        ..BallGun::default()
    };
    match player.plan(&gun.nominal()) {
        Err(PlayerError::BelowTable { z, .. }) => assert!(z < -0.5),
        other => panic!("expected BelowTable, got {other:?}"),
    }
}

#[test]
fn unreachable_configurations_are_errors() {
    // A hitting plane the ball never reaches.
    let p = player(PlayerConfig {
        hitting_plane_y: -9.0,
        ..PlayerConfig::default()
    });
    assert!(matches!(
        p.plan(&BallGun::default().nominal()),
        Err(PlayerError::NoHittingPlane { .. })
    ));
    // A hitting plane far out of the robot's reach (the ball is still above the table there).
    let p = player(PlayerConfig {
        hitting_plane_y: 0.5,
        ..PlayerConfig::default()
    });
    assert!(matches!(
        p.plan(&BallGun::default().nominal()),
        Err(PlayerError::Ik(_))
    ));
    // Invalid numbers.
    let physics = Physics::new(PhysicsConfig::default()).unwrap();
    let robot = Robot::new(RobotConfig::default()).unwrap();
    assert!(Player::new(
        physics,
        robot,
        PlayerConfig {
            flight_time: -1.0,
            ..PlayerConfig::default()
        }
    )
    .is_err());
}

#[test]
fn gun_noise_is_seeded_and_off_by_default() {
    use rand::SeedableRng;
    let gun = BallGun::default();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(3);
    assert_eq!(gun.launch(&mut rng), gun.nominal());
    let noisy = BallGun {
        velocity_noise: 0.1,
        ..BallGun::default()
    };
    let a = noisy.launch(&mut rand::rngs::ChaCha8Rng::seed_from_u64(3));
    let b = noisy.launch(&mut rand::rngs::ChaCha8Rng::seed_from_u64(3));
    let c = noisy.launch(&mut rand::rngs::ChaCha8Rng::seed_from_u64(4));
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!((a.velocity - gun.nominal().velocity).norm() < 1.0);
}
