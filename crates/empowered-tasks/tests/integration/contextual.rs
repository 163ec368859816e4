//! The contextual tasks reuse the base tasks' physics: at the base task's own context they
//! give its rollout exactly, and bad contexts are errors.

use empowered_tasks::contextual::{
    ContextRegion, ContextualReaching, ContextualReachingConfig, ContextualTableTennis,
    ContextualTableTennisConfig, ContextualTask,
};
use empowered_tasks::table_tennis::{TableTennisConfig, TableTennisTask};
use empowered_tasks::{ReachingConfig, ReachingTask, Task};

#[test]
fn reaching_at_the_default_target_is_the_reaching_task() {
    let ctx = ContextualReaching::new(ContextualReachingConfig::default()).unwrap();
    let base = ReachingTask::new(ReachingConfig::default()).unwrap();
    let mut theta = base.initial_mean();
    theta[5] = 0.7;
    theta[11] = -0.4;
    let a = ctx.rollout(&theta, &[4.0, 1.0], 0).unwrap();
    let b = base.rollout(&theta, 0).unwrap();
    assert_eq!(a, b);
    // Another target changes the reward but not the posture (the outcome).
    let c = ctx.rollout(&theta, &[3.6, 1.4], 0).unwrap();
    assert_eq!(c.outcome, a.outcome);
    assert_ne!(c.reward, a.reward);
}

#[test]
fn table_tennis_at_the_nominal_ball_is_the_table_tennis_task() {
    let ctx = ContextualTableTennis::new(ContextualTableTennisConfig::default()).unwrap();
    let base = TableTennisTask::new(TableTennisConfig::default()).unwrap();
    let theta = base.initial_mean();
    let a = ctx.rollout(&theta, &ctx.nominal_context(), 0).unwrap();
    assert_eq!(a, base.rollout(&theta, 3).unwrap());
    // A different ball gives a different landing.
    let mut c = ctx.nominal_context();
    c[3] += 0.08;
    let b = ctx.rollout(&theta, &c, 0).unwrap();
    assert_ne!(a.outcome, b.outcome);
    assert_eq!(ctx.context_region().lower.len(), 6);
}

#[test]
fn table_tennis_gun_noise_is_the_table_tennis_tasks() {
    // With the reproduction's gun noise, the nominal context and a seed give the plain
    // task's noisy rollout with that seed: the same draws around the same launch.
    let mut base_cfg = TableTennisConfig::default();
    base_cfg.ball_gun.velocity_noise = 0.003;
    base_cfg.reward_offset = 0.05;
    let base = TableTennisTask::new(base_cfg.clone()).unwrap();
    let ctx = ContextualTableTennis::new(ContextualTableTennisConfig {
        table_tennis: base_cfg,
        ..Default::default()
    })
    .unwrap();
    let theta = base.initial_mean();
    let nominal = ctx.nominal_context();
    for seed in [1, 2, 77] {
        assert_eq!(
            ctx.rollout(&theta, &nominal, seed).unwrap(),
            base.rollout(&theta, seed).unwrap()
        );
    }
    let a = ctx.rollout(&theta, &nominal, 1).unwrap();
    let b = ctx.rollout(&theta, &nominal, 2).unwrap();
    assert_ne!(a.outcome, b.outcome, "the noise must move the landing");
}

#[test]
fn bad_contexts_are_errors() {
    let r = ContextualReaching::new(ContextualReachingConfig::default()).unwrap();
    let theta = r.initial_mean();
    assert!(r.rollout(&theta, &[4.0], 0).is_err());
    assert!(r.rollout(&theta, &[f64::NAN, 1.0], 0).is_err());
    assert!(r.rollout(&theta, &[9.0, 1.0], 0).is_err());
    assert!(r.rollout(&theta[1..], &[4.0, 1.0], 0).is_err());
    let t = ContextualTableTennis::new(ContextualTableTennisConfig::default()).unwrap();
    let mut c = t.nominal_context();
    c[1] += 1.0;
    assert!(t.rollout(&t.initial_mean(), &c, 0).is_err());
    assert!(ContextRegion::new(vec![1.0], vec![0.0]).is_err());
    assert!(ContextualTableTennis::new(ContextualTableTennisConfig {
        velocity_range: [0.1, -0.1, 0.0],
        ..Default::default()
    })
    .is_err());
    assert!(ContextualReaching::new(ContextualReachingConfig {
        target_lower: [5.0, 0.0],
        target_upper: [4.0, 1.0],
        ..Default::default()
    })
    .is_err());
}
