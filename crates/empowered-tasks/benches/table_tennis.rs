//! Single-core rollout throughput of the table-tennis task and its parts.
//!
//! `cargo bench -p empowered-tasks --bench table_tennis -- --warm-up-time 1 --measurement-time 3`

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use empowered_tasks::table_tennis::physics::{Ball, Physics, PhysicsConfig};
use empowered_tasks::table_tennis::player::BallGun;
use empowered_tasks::table_tennis::robot::{Robot, RobotConfig};
use empowered_tasks::table_tennis::task::{TableTennisConfig, TableTennisTask};
use empowered_tasks::Task;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// Parameter vectors drawn from the initial search distribution (seeded), so the bench
/// sees the mix of hits, misses and off-table returns of a first iteration.
fn thetas(task: &TableTennisTask, n: usize) -> Vec<Vec<f64>> {
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(1);
    let (mean, std) = (task.initial_mean(), task.initial_std());
    (0..n)
        .map(|_| {
            mean.iter()
                .zip(&std)
                .map(|(m, s)| m + s * Distribution::<f64>::sample(&StandardNormal, &mut rng))
                .collect()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let task = TableTennisTask::new(TableTennisConfig::default()).expect("default config");
    let samples = thetas(&task, 64);
    let mut group = c.benchmark_group("table_tennis");
    group.throughput(Throughput::Elements(1));
    let mut i = 0;
    group.bench_function("rollout", |b| {
        b.iter(|| {
            i = (i + 1) % samples.len();
            black_box(task.rollout(black_box(&samples[i]), 0).expect("valid θ"))
        })
    });
    // A noisy gun gives every seed its own incoming ball, which no precomputed flight
    // serves: the rollout as the contextual task and noisy experiments see it.
    let noisy = TableTennisTask::new(TableTennisConfig {
        ball_gun: BallGun {
            position_noise: 0.01,
            velocity_noise: 0.05,
            ..BallGun::default()
        },
        ..TableTennisConfig::default()
    })
    .expect("noisy config");
    group.bench_function("rollout_noisy_gun", |b| {
        b.iter(|| {
            i = (i + 1) % samples.len();
            black_box(
                noisy
                    .rollout(black_box(&samples[i]), i as u64)
                    .expect("valid θ"),
            )
        })
    });
    group.bench_function("rollout_with_trace", |b| {
        b.iter(|| {
            i = (i + 1) % samples.len();
            black_box(
                task.rollout_with_trace(black_box(&samples[i]), 0)
                    .expect("valid θ"),
            )
        })
    });
    group.bench_function("joint_trajectory", |b| {
        b.iter(|| {
            i = (i + 1) % samples.len();
            black_box(
                task.joint_trajectory(black_box(&samples[i]))
                    .expect("valid θ"),
            )
        })
    });
    group.finish();

    let physics = Physics::new(PhysicsConfig::default()).expect("default config");
    let launch = BallGun::default().nominal();
    let mut contacts = Vec::with_capacity(4);
    c.bench_function("table_tennis/physics_step", |b| {
        let mut ball: Ball = launch;
        let mut k = 0;
        b.iter(|| {
            // Restart every 1.2 s of flight so the ball stays over the table.
            k += 1;
            if k % 600 == 0 {
                ball = launch;
            }
            contacts.clear();
            physics.step(&mut ball, None, &mut contacts);
            black_box(ball.position.z)
        })
    });
    let robot = Robot::new(RobotConfig::default()).expect("default config");
    let q = task.plan().q_hit;
    let qd = task.plan().qd_hit;
    c.bench_function("table_tennis/racket_state", |b| {
        b.iter(|| black_box(robot.racket_state(black_box(&q), black_box(&qd))))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
