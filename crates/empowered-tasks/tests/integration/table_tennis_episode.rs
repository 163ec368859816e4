//! Episodes: the out-of-reach shortcut keeps the closest approach exact, a replayed free
//! flight changes no bit, and the episode ends where the spec says.

use empowered_tasks::table_tennis::episode::{
    disc_distance, simulate, simulate_with_flight, EpisodeEnd, EpisodeOptions, JointTrajectory,
};
use empowered_tasks::table_tennis::physics::{Ball, FreeFlight, Physics, PhysicsConfig};
use empowered_tasks::table_tennis::player::BallGun;
use empowered_tasks::table_tennis::task::{TableTennisConfig, TableTennisTask};
use empowered_tasks::table_tennis::Vector3;
use empowered_tasks::Task;

/// Closest ball–disc distance by brute force: racket kinematics at every step.
fn brute_force_min_distance(task: &TableTennisTask, trajectory: &JointTrajectory) -> f64 {
    let physics = task.player().physics();
    let robot = task.robot();
    let mut ball = BallGun::default().nominal();
    let mut contacts = Vec::new();
    let state = |k: usize| {
        let (q, qd) = trajectory.at(k);
        robot.racket_state(&q, &qd)
    };
    let radius = physics.config().racket_radius;
    let mut best = disc_distance(&ball.position, &state(0), radius);
    for k in 0..1500 {
        physics.step(&mut ball, None, &mut contacts);
        best = best.min(disc_distance(&ball.position, &state(k + 1), radius));
        if ball.position.z < physics.config().ball_radius {
            break; // the episode ends when the missed ball falls below the table plane
        }
    }
    best
}

#[test]
fn skipping_out_of_reach_steps_keeps_the_closest_approach_exact() {
    let task = TableTennisTask::new(TableTennisConfig::default()).unwrap();
    let mut compared = 0;
    for (joint, offset) in [(0, 0.2), (0, -0.2), (3, 0.6), (4, -0.5), (8, 1.0)] {
        let mut theta = task.initial_mean();
        theta[joint] += offset;
        let trajectory = task.joint_trajectory(&theta).unwrap();
        let episode = simulate(
            task.player().physics(),
            task.robot(),
            BallGun::default().nominal(),
            &trajectory,
            &EpisodeOptions::default(),
        );
        if episode.hit.is_some() {
            continue; // after a hit the two simulations differ
        }
        compared += 1;
        let brute = brute_force_min_distance(&task, &trajectory);
        assert!(
            (episode.min_distance - brute).abs() < 1e-12,
            "joint {joint} {offset}: {} vs {brute}",
            episode.min_distance
        );
    }
    assert!(compared >= 3, "only {compared} misses compared");
    // A robot that stays at rest is far from the ball all the time: the second pass over
    // the skipped samples finds the true minimum.
    let rest = JointTrajectory::constant(task.robot().config().rest_posture, 0.002);
    let episode = simulate(
        task.player().physics(),
        task.robot(),
        BallGun::default().nominal(),
        &rest,
        &EpisodeOptions::default(),
    );
    assert!(episode.hit.is_none());
    let brute = brute_force_min_distance(&task, &rest);
    assert!(
        (episode.min_distance - brute).abs() < 1e-12,
        "{} vs {brute}",
        episode.min_distance
    );
}

#[test]
fn a_missed_ball_ends_the_episode_when_it_falls_below_the_table_plane() {
    let task = TableTennisTask::new(TableTennisConfig::default()).unwrap();
    let physics = task.player().physics();
    let rest = JointTrajectory::constant(task.robot().config().rest_posture, 0.002);
    let episode = simulate(
        physics,
        task.robot(),
        BallGun::default().nominal(),
        &rest,
        &EpisodeOptions::default(),
    );
    assert_eq!(episode.end, EpisodeEnd::FellBelow);
    assert!(episode.landing.is_none());
    let r = physics.config().ball_radius;
    // It bounced on the robot's half and fell past the end of the table.
    assert!((episode.exit.position.z - r).abs() < 1e-9);
    assert!(episode.exit.position.y < -1.37 && !episode.exit.on_table);
    // Empty trajectories keep the robot at rest instead of panicking.
    let empty = JointTrajectory {
        dt: 0.002,
        q: Vec::new(),
        qd: Vec::new(),
    };
    let same = simulate(
        physics,
        task.robot(),
        BallGun::default().nominal(),
        &empty,
        &EpisodeOptions::default(),
    );
    assert_eq!(same.exit, episode.exit);
}

#[test]
fn time_limit_and_recording() {
    let physics = Physics::new(PhysicsConfig::default()).unwrap();
    let task = TableTennisTask::new(TableTennisConfig::default()).unwrap();
    // A lob straight up from high above the table: still in the air after 0.5 s.
    let ball = Ball::new(Vector3::new(0.0, 0.5, 2.0), Vector3::new(0.0, 0.0, 3.0));
    let rest = JointTrajectory::constant(task.robot().config().rest_posture, 0.002);
    let options = EpisodeOptions {
        max_time: 0.5,
        record_every: 10,
    };
    let episode = simulate(&physics, task.robot(), ball, &rest, &options);
    assert_eq!(episode.end, EpisodeEnd::Timeout);
    assert!((episode.exit.time - 0.5).abs() < 1e-12);
    // 250 steps recorded every 10 steps, plus the final position.
    assert_eq!(episode.ball_path.len(), 26);
    assert_eq!(episode.racket_path.len(), 25);
}

#[test]
fn a_huge_or_infinite_time_limit_allocates_nothing_by_it() {
    let physics = Physics::new(PhysicsConfig::default()).unwrap();
    let task = TableTennisTask::new(TableTennisConfig::default()).unwrap();
    let rest = JointTrajectory::constant(task.robot().config().rest_posture, 0.002);
    for max_time in [1e12, f64::INFINITY] {
        let options = EpisodeOptions {
            max_time,
            record_every: 0,
        };
        // The missed ball still ends the episode when it falls below the table plane.
        let episode = simulate(
            &physics,
            task.robot(),
            BallGun::default().nominal(),
            &rest,
            &options,
        );
        assert_eq!(episode.end, EpisodeEnd::FellBelow, "max_time {max_time}");
    }
}

#[test]
fn replaying_the_free_flight_changes_no_bit_of_an_episode() {
    let task = TableTennisTask::new(TableTennisConfig::default()).unwrap();
    let physics = task.player().physics();
    let robot = task.robot();
    let launch = BallGun::default().nominal();
    let options = EpisodeOptions {
        record_every: 5,
        ..EpisodeOptions::default()
    };
    let flight = FreeFlight::new(physics, launch, 1500);
    let short = FreeFlight::new(physics, launch, 40);
    let other = Physics::new(PhysicsConfig {
        drag: physics.config().drag * 1.01,
        ..physics.config().clone()
    })
    .unwrap();
    let foreign = FreeFlight::new(&other, launch, 1500);
    let mut ends = std::collections::BTreeSet::new();
    let mean = task.initial_mean();
    for i in 0..120 {
        // From the initial stroke to strokes far off it: hits, misses and near misses.
        let theta: Vec<f64> = mean
            .iter()
            .enumerate()
            .map(|(j, m)| {
                m + 0.02 * (i as f64) * ((i * 7 + j * 3) % 11) as f64 / 11.0
                    - 0.1 * (j % 2) as f64 * (i % 3) as f64
            })
            .collect();
        let trajectory = task.joint_trajectory(&theta).unwrap();
        let direct = simulate(physics, robot, launch, &trajectory, &options);
        for f in [&flight, &short, &foreign] {
            let replayed =
                simulate_with_flight(physics, robot, launch, &trajectory, &options, Some(f));
            // Debug prints every float to the bit (shortest round trip, signed zeros).
            assert_eq!(format!("{replayed:?}"), format!("{direct:?}"), "θ {i}");
        }
        // Another launch matches nothing in the flight and is simulated as before.
        let moved = Ball::new(
            launch.position + Vector3::new(1e-9, 0.0, 0.0),
            launch.velocity,
        );
        let direct = simulate(physics, robot, moved, &trajectory, &options);
        let replayed =
            simulate_with_flight(physics, robot, moved, &trajectory, &options, Some(&flight));
        assert_eq!(
            format!("{replayed:?}"),
            format!("{direct:?}"),
            "θ {i}, moved launch"
        );
        ends.insert((direct.hit.is_some(), format!("{:?}", direct.end)));
    }
    // Both returns and misses were compared.
    assert!(ends.contains(&(true, "Landed".into())), "{ends:?}");
    assert!(ends.contains(&(false, "FellBelow".into())), "{ends:?}");
}
