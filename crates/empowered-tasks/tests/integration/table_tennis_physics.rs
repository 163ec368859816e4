//! Ball physics of the table-tennis task: bounce height, energy, net, tunnelling and the
//! accuracy of the flight integration.

use empowered_tasks::table_tennis::physics::{
    Ball, ContactKind, Physics, PhysicsConfig, RacketMotion, RacketState,
};
use empowered_tasks::table_tennis::Vector3;

fn physics() -> Physics {
    Physics::new(PhysicsConfig::default()).unwrap()
}

/// Runs `steps` steps without a racket and returns every contact.
fn run(physics: &Physics, ball: &mut Ball, steps: usize) -> Vec<(usize, ContactKind)> {
    let mut all = Vec::new();
    let mut contacts = Vec::new();
    for k in 0..steps {
        contacts.clear();
        physics.step(ball, None, &mut contacts);
        all.extend(contacts.iter().map(|c| (k, c.kind)));
    }
    all
}

#[test]
fn thirty_centimetre_drop_rebounds_to_about_23_cm() {
    let p = physics();
    let r = p.config().ball_radius;
    let mut ball = Ball::new(Vector3::new(0.2, -0.6, 0.30 + r), Vector3::zeros());
    let mut contacts = Vec::new();
    let mut bounced = false;
    let mut apex = f64::NEG_INFINITY;
    for _ in 0..600 {
        contacts.clear();
        p.step(&mut ball, None, &mut contacts);
        if contacts.iter().any(|c| c.kind == ContactKind::Table) {
            if bounced {
                break; // second bounce
            }
            bounced = true;
            // The contact is found at the exact height of the ball's radius.
            assert!((contacts[0].position.z - r).abs() < 1e-9);
        }
        if bounced {
            apex = apex.max(ball.position.z - r);
        }
    }
    assert!(bounced);
    // Without drag the rebound would be 0.88² · 0.30 = 0.2323 m; the spec's drag
    // (k_d = 0.1414) takes about 1.6 cm of it: measured 0.2160 m.
    assert!((apex - 0.216).abs() < 0.002, "rebound apex {apex}");
    assert!(
        (apex - 0.23).abs() < 0.02,
        "about 23 cm, as in the ITTF test"
    );
    let vacuum = Physics::new(PhysicsConfig {
        drag: 0.0,
        ..PhysicsConfig::default()
    })
    .unwrap();
    let mut ball = Ball::new(Vector3::new(0.2, -0.6, 0.30 + r), Vector3::zeros());
    let mut apex = f64::NEG_INFINITY;
    let mut bounced = false;
    for _ in 0..450 {
        contacts.clear();
        vacuum.step(&mut ball, None, &mut contacts);
        bounced |= !contacts.is_empty();
        if bounced {
            apex = apex.max(ball.position.z - r);
        }
    }
    assert!(
        (apex - 0.88f64.powi(2) * 0.30).abs() < 1e-4,
        "drag-free apex {apex}"
    );
}

#[test]
fn energy_never_rises_in_flight() {
    let p = physics();
    let g = p.config().gravity;
    for (i, v) in [
        [0.0, 3.0, 6.0],
        [-2.0, 8.0, 1.0],
        [1.0, -15.0, 4.0],
        [0.0, 0.0, 0.0],
        [0.3, 0.2, -9.0],
    ]
    .iter()
    .enumerate()
    {
        let mut ball = Ball::new(Vector3::new(0.0, 0.0, 3.0 + i as f64), Vector3::from(*v));
        let mut e = ball.specific_energy(g);
        let mut contacts = Vec::new();
        for _ in 0..400 {
            p.step(&mut ball, None, &mut contacts);
            let e_new = ball.specific_energy(g);
            assert!(e_new <= e + 1e-12, "energy rose from {e} to {e_new}");
            e = e_new;
        }
        assert!(contacts.is_empty(), "the ball stayed in the air");
    }
}

#[test]
fn ball_aimed_at_the_net_stops_at_the_net() {
    let p = physics();
    let r = p.config().ball_radius;
    // Launched from the robot's half, flat and low: it would cross y = 0 at z ≈ 0.08.
    let mut ball = Ball::new(Vector3::new(0.1, -0.8, 0.1), Vector3::new(0.0, 5.0, 0.5));
    let contacts = run(&p, &mut ball, 1000);
    assert_eq!(
        contacts.first().map(|c| c.1),
        Some(ContactKind::Net),
        "{contacts:?}"
    );
    let mut ball = Ball::new(Vector3::new(0.1, -0.8, 0.1), Vector3::new(0.0, 5.0, 0.5));
    let mut buf = Vec::new();
    for _ in 0..1000 {
        p.step(&mut ball, None, &mut buf);
        assert!(
            ball.position.y <= -r + 1e-9,
            "the ball passed the net: {:?}",
            ball.position
        );
    }
    // It drops onto the robot's side of the table and bounces there.
    assert!(contacts.iter().any(|c| c.1 == ContactKind::Table));
    // Without the net (it is higher than the ball's path) the ball would pass.
    let mut over = Ball::new(Vector3::new(0.1, -0.8, 0.3), Vector3::new(0.0, 5.0, 0.5));
    let contacts = run(&p, &mut over, 100);
    assert!(contacts.is_empty() && over.position.y > 0.0);
}

#[test]
fn ball_beside_the_net_overhang_passes() {
    let p = physics();
    let c = p.config();
    let x = 0.5 * c.table_width + c.net_overhang + 0.05;
    let mut ball = Ball::new(Vector3::new(x, -0.8, 0.1), Vector3::new(0.0, 5.0, 0.5));
    let contacts = run(&p, &mut ball, 100);
    assert!(!contacts.iter().any(|c| c.1 == ContactKind::Net) && ball.position.y > 0.0);
}

#[test]
fn fast_ball_is_hit_by_a_thin_moving_racket_not_tunnelled() {
    let p = physics();
    let dt = p.config().dt;
    // The ball flies at 10 m/s along −y; the racket (normal along y) moves at 15 m/s
    // along +y: they close 5 cm per step, more than the ball's diameter, so a test of the
    // step ends alone would miss the hit.
    let ball_v = Vector3::new(0.0, -10.0, 0.0);
    let racket_v = Vector3::new(0.0, 15.0, 0.0);
    let mut ball = Ball::new(Vector3::new(0.0, -1.0, 3.0), ball_v);
    let mut racket = RacketState {
        centre: Vector3::new(0.01, -1.6, 3.0),
        normal: Vector3::new(0.0, 1.0, 0.0),
        velocity: racket_v,
        angular_velocity: Vector3::zeros(),
    };
    let mut contacts = Vec::new();
    let mut naive_detects = false;
    for _ in 0..60 {
        let mut end = racket;
        end.centre += racket_v * dt;
        let before = ball.position;
        p.step(
            &mut ball,
            Some(&RacketMotion { start: racket, end }),
            &mut contacts,
        );
        // A distance check at the step ends.
        let gap = |b: Vector3<f64>, r: &RacketState| (b - r.centre).dot(&r.normal).abs();
        naive_detects |= gap(before, &racket) <= 0.02 || gap(ball.position, &end) <= 0.02;
        racket = end;
        if !contacts.is_empty() {
            break;
        }
    }
    assert!(
        !naive_detects,
        "the set-up should defeat a discrete distance test"
    );
    assert_eq!(contacts.len(), 1);
    let hit = contacts[0];
    assert_eq!(hit.kind, ContactKind::Racket);
    // v_out = v_in + 1.78·(15 − (−10))·n along y, plus the drag and gravity of the step.
    let vy_exact = hit.velocity_in.y + 1.78 * (15.0 - hit.velocity_in.y);
    assert!((hit.velocity_out.y - vy_exact).abs() < 1e-9);
    assert!(
        (hit.velocity_in.y + 10.0).abs() < 0.5,
        "incoming speed was about 10 m/s (less drag)"
    );
    // 1.78·25 − 10 = 34.5 m/s outgoing, minus a little drag and the x, z parts unchanged.
    assert!((ball.velocity.y - 34.5).abs() < 0.5, "{}", ball.velocity.y);
    assert!((hit.velocity_out.x - hit.velocity_in.x).abs() < 1e-12);
}

#[test]
fn ball_passing_beside_the_disc_is_not_hit() {
    let p = physics();
    let dt = p.config().dt;
    let mut ball = Ball::new(Vector3::new(0.0, -1.0, 3.0), Vector3::new(0.0, -10.0, 0.0));
    let racket = RacketState {
        centre: Vector3::new(0.2, -1.3, 3.0), // 20 cm beside the flight line; radius 7.6 cm
        normal: Vector3::new(0.0, 1.0, 0.0),
        velocity: Vector3::zeros(),
        angular_velocity: Vector3::zeros(),
    };
    let mut contacts = Vec::new();
    for _ in 0..60 {
        p.step(
            &mut ball,
            Some(&RacketMotion {
                start: racket,
                end: racket,
            }),
            &mut contacts,
        );
    }
    assert!(contacts.is_empty());
    assert!(ball.position.y < -1.5);
    let _ = dt;
}

#[test]
fn floor_stops_the_ball() {
    let p = physics();
    let mut ball = Ball::new(Vector3::new(1.5, 0.0, 0.5), Vector3::new(0.0, 0.0, 0.0));
    let contacts = run(&p, &mut ball, 1000);
    assert_eq!(
        contacts.iter().map(|c| c.1).collect::<Vec<_>>(),
        vec![ContactKind::Floor]
    );
    assert!(ball.stopped && ball.velocity == Vector3::zeros());
    assert!((ball.position.z - (p.config().floor_z + p.config().ball_radius)).abs() < 1e-9);
}

/// An independent reference: classical RK4 with a step 200 times finer.
fn reference_flight(
    p0: Vector3<f64>,
    v0: Vector3<f64>,
    t: f64,
    cfg: &PhysicsConfig,
) -> Vector3<f64> {
    let acc = |v: Vector3<f64>| -cfg.drag * v.norm() * v - Vector3::new(0.0, 0.0, cfg.gravity);
    let n = (t / 1e-5).round() as usize;
    let h = t / n as f64;
    let (mut p, mut v) = (p0, v0);
    for _ in 0..n {
        let (k1p, k1v) = (v, acc(v));
        let (k2p, k2v) = (v + 0.5 * h * k1v, acc(v + 0.5 * h * k1v));
        let (k3p, k3v) = (v + 0.5 * h * k2v, acc(v + 0.5 * h * k2v));
        let (k4p, k4v) = (v + h * k3v, acc(v + h * k3v));
        p += h / 6.0 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    p
}

#[test]
fn flight_matches_a_fine_reference_integration_within_a_millimetre() {
    let p = physics();
    let cfg = p.config().clone();
    // The ball gun's launch, lifted 3 m so it meets nothing for 0.8 s.
    let p0 = Vector3::new(0.4, 1.57, 3.15);
    let v0 = Vector3::new(-1.08, -4.80, 3.84);
    let mut ball = Ball::new(p0, v0);
    let contacts = run(&p, &mut ball, 400);
    assert!(contacts.is_empty());
    let reference = reference_flight(p0, v0, 400.0 * cfg.dt, &cfg);
    let err = (ball.position - reference).norm();
    assert!(err < 1e-3, "error {err} m");
    // In fact RK4 at 500 Hz is far better than required.
    assert!(err < 1e-6, "error {err} m");
    // Drag matters: the drag-free parabola is centimetres away.
    let t = 0.8;
    let vacuum = p0 + v0 * t - Vector3::new(0.0, 0.0, 0.5 * cfg.gravity * t * t);
    assert!((vacuum - reference).norm() > 0.05);
}

#[test]
fn table_bounce_applies_the_three_factors() {
    let p = physics();
    let mut ball = Ball::new(Vector3::new(0.0, -0.5, 0.1), Vector3::new(1.0, 2.0, -3.0));
    let mut contacts = Vec::new();
    for _ in 0..100 {
        p.step(&mut ball, None, &mut contacts);
        if !contacts.is_empty() {
            break;
        }
    }
    let c = contacts[0];
    assert_eq!(c.kind, ContactKind::Table);
    let expected = Vector3::new(
        0.68 * c.velocity_in.x,
        0.72 * c.velocity_in.y,
        -0.88 * c.velocity_in.z,
    );
    assert!((c.velocity_out - expected).norm() < 1e-12);
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// Whatever the closing speed, a ball flying at the disc is hit exactly once and
        /// leaves with the racket law's normal velocity; it never tunnels.
        #[test]
        fn a_ball_aimed_at_the_disc_never_tunnels(
            ball_speed in 2.0..30.0f64,
            racket_speed in 0.0..20.0f64,
            offset_x in -0.03..0.03f64,
            offset_z in -0.03..0.03f64,
            phase in 0.0..1.0f64,
        ) {
            let p = physics();
            let dt = p.config().dt;
            // Start 6 to 9 cm apart, so contacts fall anywhere in a step and gravity moves
            // the ball by at most a centimetre before the hit.
            let gap = 0.06 + phase * 0.03;
            let mut ball = Ball::new(Vector3::new(0.0, 0.0, 3.0), Vector3::new(0.0, -ball_speed, 0.0));
            let v_r = Vector3::new(0.0, racket_speed, 0.0);
            let mut racket = RacketState {
                centre: Vector3::new(offset_x, -gap, 3.0 + offset_z),
                normal: Vector3::new(0.0, 1.0, 0.0),
                velocity: v_r,
                angular_velocity: Vector3::zeros(),
            };
            let mut contacts = Vec::new();
            let mut hit = None;
            for _ in 0..2000 {
                let mut end = racket;
                end.centre += v_r * dt;
                contacts.clear();
                let motion = RacketMotion { start: racket, end };
                p.step(&mut ball, hit.is_none().then_some(&motion), &mut contacts);
                racket = end;
                if let Some(c) = contacts.first() {
                    hit = Some(*c);
                }
                if ball.position.y > 0.5 || ball.position.y < -2.0 {
                    break;
                }
            }
            let c = hit.expect("the ball was hit");
            prop_assert_eq!(c.kind, ContactKind::Racket);
            let expected = c.velocity_in.y + 1.78 * (racket_speed - c.velocity_in.y);
            prop_assert!((c.velocity_out.y - expected).abs() < 1e-9);
            prop_assert!(ball.velocity.y > 0.0, "the ball flies back");
        }

        /// Drag only removes energy, with or without spin.
        #[test]
        fn flight_energy_is_non_increasing(
            vx in -10.0..10.0f64, vy in -20.0..20.0f64, vz in -10.0..10.0f64,
            magnus in 0.0..0.01f64, wx in -100.0..100.0f64, wz in -100.0..100.0f64,
        ) {
            let config = PhysicsConfig { magnus, spin: [wx, 0.0, wz], ..PhysicsConfig::default() };
            let p = Physics::new(config).unwrap();
            let g = p.config().gravity;
            let mut ball = Ball::new(Vector3::new(0.0, 0.0, 50.0), Vector3::new(vx, vy, vz));
            let mut e = ball.specific_energy(g);
            let mut contacts = Vec::new();
            for _ in 0..250 {
                p.step(&mut ball, None, &mut contacts);
                let e_new = ball.specific_energy(g);
                prop_assert!(e_new <= e + 1e-9 * e.abs().max(1.0), "{} -> {}", e, e_new);
                e = e_new;
            }
        }
    }
}
