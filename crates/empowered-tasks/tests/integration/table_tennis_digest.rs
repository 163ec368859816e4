//! Speed work on the table-tennis rollout must not change a single bit of its results: 4,000
//! rollouts (with and without their traces) are folded into digests that were computed
//! before the changes and are compared here: with a noisy gun before the 2026-12-21 changes
//! (at a4990d0), with the noise-free gun before the precomputed free flight (at 5119f84).

use empowered_tasks::table_tennis::player::BallGun;
use empowered_tasks::table_tennis::task::{TableTennisConfig, TableTennisTask};
use empowered_tasks::Task;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// FNV-1a over 64-bit words.
struct Digest(u64);

impl Digest {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn float(&mut self, x: f64) {
        self.word(x.to_bits());
    }
    fn text(&mut self, s: Option<&str>) {
        match s {
            None => self.word(u64::MAX),
            Some(s) => s.bytes().for_each(|b| self.word(u64::from(b))),
        }
    }
}

/// θ for sample `i`: the initial mean plus its spread scaled by 1, 2, 4 or 8 in turn, so
/// that hits, misses, nets, off-table returns and joint-limit violations all occur.
fn theta(task: &TableTennisTask, i: u64) -> Vec<f64> {
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(i);
    let scale = [1.0, 2.0, 4.0, 8.0][(i % 4) as usize];
    task.initial_mean()
        .iter()
        .zip(task.initial_std())
        .map(|(m, s)| m + scale * s * Distribution::<f64>::sample(&StandardNormal, &mut rng))
        .collect()
}

/// Rolls out 4,000 θ (every 10th with its trace) and folds them into two digests.
fn digests(task: &TableTennisTask) -> (u64, u64) {
    let (mut rollouts, mut traces) = (Digest::new(), Digest::new());
    let mut failures = std::collections::BTreeMap::<String, usize>::new();
    for i in 0..4000u64 {
        let theta = theta(task, i);
        let r = if i % 10 == 0 {
            let (r, t) = task.rollout_with_trace(&theta, i).unwrap();
            t.ball_path
                .iter()
                .chain(&t.racket_path)
                .flatten()
                .for_each(|&x| traces.float(x));
            t.landing_point
                .iter()
                .flatten()
                .chain(&t.landing_speed)
                .chain(&t.hit_time)
                .for_each(|&x| traces.float(x));
            t.links_at_hit
                .iter()
                .flatten()
                .flatten()
                .for_each(|&x| traces.float(x));
            traces.float(t.min_distance);
            traces.word(u64::from(t.hit));
            r
        } else {
            task.rollout(&theta, i).unwrap()
        };
        rollouts.float(r.reward);
        r.outcome.iter().for_each(|&x| rollouts.float(x));
        rollouts.text(r.failure.as_deref());
        *failures
            .entry(r.failure.unwrap_or_else(|| "none".into()))
            .or_default() += 1;
    }
    println!("{failures:?}");
    // Every kind of ending is exercised.
    for kind in ["none", "no_hit", "joint_limits", "off_table"] {
        assert!(
            failures.get(kind).copied().unwrap_or(0) >= 20,
            "{failures:?}"
        );
    }
    (rollouts.0, traces.0)
}

#[test]
fn four_thousand_rollouts_are_bit_identical_to_the_reference() {
    // A noisy gun, so that the seed moves the incoming ball too.
    let config = TableTennisConfig {
        ball_gun: BallGun {
            position_noise: 0.01,
            velocity_noise: 0.05,
            ..BallGun::default()
        },
        ..TableTennisConfig::default()
    };
    let (rollouts, traces) = digests(&TableTennisTask::new(config).unwrap());
    assert_eq!(
        (rollouts, traces),
        (REFERENCE_ROLLOUTS, REFERENCE_TRACES),
        "digests {rollouts:#018x} {traces:#018x}"
    );
}

/// The default, noise-free gun: every rollout meets the same incoming ball, the case the
/// task's precomputed free flight serves.
#[test]
fn four_thousand_rollouts_of_the_noise_free_gun_are_bit_identical_to_the_reference() {
    let (rollouts, traces) = digests(&TableTennisTask::new(TableTennisConfig::default()).unwrap());
    assert_eq!(
        (rollouts, traces),
        (REFERENCE_NOISE_FREE_ROLLOUTS, REFERENCE_NOISE_FREE_TRACES),
        "digests {rollouts:#018x} {traces:#018x}"
    );
}

/// The digests of the rollouts and traces at a4990d0.
const REFERENCE_ROLLOUTS: u64 = 0xee36_5c9b_d9b5_76e3;
const REFERENCE_TRACES: u64 = 0x27dd_f556_3d5f_9da4;

/// The digests of the noise-free gun's rollouts and traces at 5119f84, before the free
/// flight was precomputed.
const REFERENCE_NOISE_FREE_ROLLOUTS: u64 = 0x7f30_f8d4_0566_3cae;
const REFERENCE_NOISE_FREE_TRACES: u64 = 0x57c6_cc9c_9e18_5af7;
