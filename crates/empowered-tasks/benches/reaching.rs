//! Single-core rollout throughput of the reaching task and its DMP.
//!
//! `cargo bench -p empowered-tasks --bench reaching -- --warm-up-time 1 --measurement-time 3`

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use empowered_tasks::dmp::{Dmp, DmpConfig, DmpTrajectory};
use empowered_tasks::{ReachingConfig, ReachingTask, Task};

/// A fixed spread of parameter vectors at about one initial std, so the bench does not
/// measure a single, branch-predictor-friendly θ.
fn thetas(task: &ReachingTask, n: usize) -> Vec<Vec<f64>> {
    let std = task.initial_std();
    (0..n)
        .map(|s| {
            std.iter()
                .enumerate()
                .map(|(i, sd)| sd * (((s * 31 + i * 17) % 23) as f64 / 11.0 - 1.0))
                .collect()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let task = ReachingTask::new(ReachingConfig::default()).expect("default config");
    let samples = thetas(&task, 64);
    let mut group = c.benchmark_group("reaching");
    group.throughput(Throughput::Elements(1));
    let mut i = 0;
    group.bench_function("rollout", |b| {
        b.iter(|| {
            i = (i + 1) % samples.len();
            black_box(task.rollout(black_box(&samples[i]), 0).expect("valid θ"))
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
    group.finish();

    let dmp = Dmp::new(DmpConfig::default()).expect("default config");
    let weights = [120.0, -40.0, 75.0, 10.0, -90.0];
    let mut out = DmpTrajectory::default();
    c.bench_function("dmp/rollout_into", |b| {
        b.iter(|| {
            dmp.rollout_into(0.0, 0.0, black_box(&weights), 0.7, 0.0, &mut out)
                .expect("valid input");
            black_box(out.y[100])
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
