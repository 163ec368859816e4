//! One episode: the ball from the gun, the racket tracking a sampled joint trajectory, and
//! what happened (hit, landing, net, closest approach).
//!
//! The racket is moved kinematically: at every physics step its state is the forward
//! kinematics of the trajectory's sample (joint positions and velocities), and within a
//! step it is interpolated linearly. No arm dynamics or tracking controller is simulated
//! (*choice*: the thesis's SL simulator tracked with a PD controller, which adds a small,
//! smooth tracking error that the learner would absorb).
//!
//! ```
//! use empowered_tasks::table_tennis::episode::{simulate, EpisodeOptions, JointTrajectory};
//! use empowered_tasks::table_tennis::physics::{Physics, PhysicsConfig};
//! use empowered_tasks::table_tennis::player::BallGun;
//! use empowered_tasks::table_tennis::robot::{Robot, RobotConfig};
//!
//! let physics = Physics::new(PhysicsConfig::default()).unwrap();
//! let robot = Robot::new(RobotConfig::default()).unwrap();
//! // The robot stays at rest: the ball passes and the episode reports a miss.
//! let rest = JointTrajectory::constant(robot.config().rest_posture, physics.config().dt);
//! let episode = simulate(&physics, &robot, BallGun::default().nominal(), &rest, &EpisodeOptions::default());
//! assert!(episode.hit.is_none() && episode.min_distance > 0.0);
//! ```

use nalgebra::Vector3;

use super::physics::{Ball, Contact, ContactKind, FreeFlight, Physics, RacketMotion, RacketState};
use super::robot::{Joints, Robot};

/// Joint positions and velocities sampled every `dt` from time 0 (the ball's launch).
/// After the last sample the robot holds the last posture at rest. [`simulate`] reads one
/// sample per physics step, so `dt` should equal the physics time step.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTrajectory {
    /// Sampling interval; must equal the physics time step.
    pub dt: f64,
    /// Joint positions per sample.
    pub q: Vec<Joints>,
    /// Joint velocities per sample.
    pub qd: Vec<Joints>,
}

impl JointTrajectory {
    /// A robot that never moves.
    pub fn constant(q: Joints, dt: f64) -> Self {
        Self {
            dt,
            q: vec![q],
            qd: vec![[0.0; 9]],
        }
    }

    /// Samples `f(t) = (q, q̇)` at `t = k·dt` for `k = 0..=n`.
    pub fn sample(dt: f64, n: usize, f: impl Fn(f64) -> (Joints, Joints)) -> Self {
        let (q, qd) = (0..=n).map(|k| f(k as f64 * dt)).unzip();
        Self { dt, q, qd }
    }

    /// Joint state at sample `k` (held after the end).
    ///
    /// # Panics
    /// If the trajectory has no samples ([`simulate`] substitutes the rest posture for an
    /// empty trajectory).
    pub fn at(&self, k: usize) -> (Joints, Joints) {
        if k < self.q.len() {
            (self.q[k], self.qd[k])
        } else {
            (
                *self.q.last().expect("a trajectory has at least one sample"),
                [0.0; 9],
            )
        }
    }

    /// The joint positions at step k (the last sample's beyond the end), by reference.
    pub fn position(&self, k: usize) -> &Joints {
        self.q
            .get(k)
            .or(self.q.last())
            .expect("a trajectory has at least one sample")
    }

    /// True if every sample is finite.
    pub fn is_finite(&self) -> bool {
        self.q
            .iter()
            .chain(&self.qd)
            .all(|s| s.iter().all(|v| v.is_finite()))
    }
}

/// What the episode records and when it stops.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeOptions {
    /// Episode length limit in seconds.
    pub max_time: f64,
    /// Record the ball and racket paths every this many steps (0: do not record).
    pub record_every: usize,
}

impl Default for EpisodeOptions {
    fn default() -> Self {
        Self {
            max_time: 3.0,
            record_every: 0,
        }
    }
}

/// The ball's first entry into the table plane (its centre one radius above z = 0, moving down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneEntry {
    /// Time since launch.
    pub time: f64,
    /// Ball centre.
    pub position: Vector3<f64>,
    /// Ball velocity just before the entry.
    pub velocity: Vector3<f64>,
    /// Whether the ball was over the table (and bounced).
    pub on_table: bool,
}

/// How the episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeEnd {
    /// The returned ball entered the table plane.
    Landed,
    /// A ball that was not returned fell below the table plane (or reached the floor).
    FellBelow,
    /// The time limit passed.
    Timeout,
    /// The simulation produced a non-finite number.
    NonFinite,
}

/// What happened in one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// The racket contact, with the time since launch.
    pub hit: Option<(f64, Contact)>,
    /// The returned ball's first entry into the table plane.
    pub landing: Option<PlaneEntry>,
    /// Where a ball that was not returned fell below the table plane (or its last state).
    pub exit: PlaneEntry,
    /// The returned ball touched the net.
    pub net: bool,
    /// The smallest distance between the ball's centre and the racket disc before the hit
    /// (zero-thickness disc; the ball's radius is not subtracted).
    pub min_distance: f64,
    /// Why it ended.
    pub end: EpisodeEnd,
    /// Joint posture at the hit.
    pub hit_posture: Option<Joints>,
    /// Ball centre every `record_every` steps (and at the end), if recorded.
    pub ball_path: Vec<[f64; 3]>,
    /// Racket centre every `record_every` steps, if recorded.
    pub racket_path: Vec<[f64; 3]>,
}

/// Distance between a point and the racket disc.
pub fn disc_distance(point: &Vector3<f64>, racket: &RacketState, radius: f64) -> f64 {
    let offset = point - racket.centre;
    let h = offset.dot(&racket.normal);
    let radial = (offset - racket.normal * h).norm();
    let out = (radial - radius).max(0.0);
    (h * h + out * out).sqrt()
}

/// Runs one episode from the launch `ball` with the robot following `trajectory`.
///
/// Forward kinematics is the expensive part of a step, so it is skipped while the ball is
/// provably out of the racket's reach: farther from the shoulder than the arm's total
/// length, or farther from the racket centre last computed than the distance the racket
/// can have moved since ([`Robot::lever_arms`] times the joints' travel), plus the disc
/// radius and a margin in both cases. The results are those of kinematics at every step
/// bit for bit: a skipped step could not have touched the racket, and the closest
/// approach stays exact because the skipped samples are kept, with a lower bound on their
/// distance, and measured afterwards where they could hold the minimum.
///
/// An empty trajectory (or one whose `q` and `qd` differ in length) keeps the robot at its
/// rest posture.
pub fn simulate(
    physics: &Physics,
    robot: &Robot,
    ball: Ball,
    trajectory: &JointTrajectory,
    options: &EpisodeOptions,
) -> Episode {
    simulate_with_flight(physics, robot, ball, trajectory, options, None)
}

/// [`simulate`], replaying the steps of `flight` where the episode's ball is the flight's
/// and the racket takes no part: the same episode bit for bit, with fewer integrations
/// when `flight` was computed from this launch ([`FreeFlight`]). A flight of another
/// physics is ignored.
pub fn simulate_with_flight(
    physics: &Physics,
    robot: &Robot,
    ball: Ball,
    trajectory: &JointTrajectory,
    options: &EpisodeOptions,
    flight: Option<&FreeFlight>,
) -> Episode {
    // Once the ball leaves the flight it does not come back to it (except by a coincidence
    // of all its bits), so the comparisons stop at the first mismatch.
    let mut flight = flight.filter(|f| f.serves(physics));
    let cfg = physics.config();
    let dt = cfg.dt;
    let r = cfg.ball_radius;
    let steps = (options.max_time / dt).round() as usize;
    let rest;
    let trajectory = if trajectory.q.is_empty() || trajectory.qd.len() != trajectory.q.len() {
        rest = JointTrajectory::constant(robot.config().rest_posture, dt);
        &rest
    } else {
        trajectory
    };
    let mut ball = ball;
    let mut contacts: Vec<Contact> = Vec::with_capacity(4);
    let state_at = |k: usize| {
        let (q, qd) = trajectory.at(k);
        robot.racket_state(&q, &qd)
    };
    // Balls farther than this from the shoulder cannot touch the racket within the step.
    let out_of_reach = robot.reach() + cfg.racket_radius + r + SKIP_MARGIN;
    let levers = robot.lever_arms();
    // A bound on how far the racket centre moves from sample k to k + 1.
    let drift = |k: usize| {
        let (a, b) = (trajectory.position(k), trajectory.position(k + 1));
        (0..a.len()).fold(0.0, |sum, i| sum + (b[i] - a[i]).abs() * levers[i])
    };
    // A skipped step checks no racket velocity for finiteness; below this bound on the
    // joint velocities the racket's velocity cannot overflow, so skipping hides nothing.
    let tame = |k: usize| {
        trajectory
            .qd
            .get(k)
            .is_none_or(|qd| qd.iter().all(|v| v.abs() < 1e300))
    };
    let near_disc = cfg.racket_radius + r + SKIP_MARGIN;
    // The racket state at the current step's start, if computed.
    let mut racket: Option<RacketState> = None;
    // Sized for a usual episode, not by `max_time`, which may be huge.
    let mut skipped: Vec<Skipped> = Vec::with_capacity(steps.min(4096));
    let first = state_at(0);
    // The racket centre last computed, and a bound on the distance it has moved since.
    let mut anchor = first.centre;
    let mut drifted = 0.0;
    // The shoulder at the current step's start (sample k).
    let mut shoulder = robot.shoulder(trajectory.position(0));
    let mut episode = Episode {
        hit: None,
        landing: None,
        exit: PlaneEntry {
            time: 0.0,
            position: ball.position,
            velocity: ball.velocity,
            on_table: false,
        },
        net: false,
        min_distance: disc_distance(&ball.position, &first, cfg.racket_radius),
        end: EpisodeEnd::Timeout,
        hit_posture: None,
        ball_path: Vec::new(),
        racket_path: Vec::new(),
    };
    let record = options.record_every;
    for k in 0..steps {
        let hit_before = episode.hit.is_some();
        if record > 0 && k % record == 0 {
            episode.ball_path.push(ball.position.into());
            if !hit_before {
                let centre = racket.map_or_else(|| state_at(k).centre, |s| s.centre);
                episode.racket_path.push(centre.into());
            }
        }
        let before = ball;
        // After the hit the racket takes no further part: at most one hit per stroke (and
        // its reach is not even checked).
        let (mut moved, mut active) = (0.0, false);
        if !hit_before {
            // The ball's travel within the step (generously, twice its speed times dt).
            // Squared distances: where rounding flips a comparison, the margin still
            // holds, so either verdict leaves the results unchanged.
            let travel = 2.0 * ball.velocity.norm() * dt;
            let next_shoulder = robot.shoulder(trajectory.position(k + 1));
            let limit = (out_of_reach + travel).powi(2);
            let far = (ball.position - shoulder).norm_squared() > limit
                && (ball.position - next_shoulder).norm_squared() > limit;
            shoulder = next_shoulder;
            moved = drifted + drift(k);
            let gap = near_disc + travel + moved;
            let anchor_far = (ball.position - anchor).norm_squared() > gap * gap && tame(k + 1);
            active = !(far || anchor_far);
        }
        let motion = if active {
            let start = racket.unwrap_or_else(|| state_at(k));
            let end = state_at(k + 1);
            racket = Some(end);
            (anchor, drifted) = (end.centre, 0.0);
            Some(RacketMotion { start, end })
        } else {
            racket = None;
            drifted = moved;
            None
        };
        contacts.clear();
        let replayed = match (flight, &motion) {
            (Some(f), None) => f.step_unchecked(k, &ball),
            _ => None,
        };
        match replayed {
            Some((next, cached)) => {
                ball = *next;
                contacts.extend_from_slice(cached);
            }
            None => {
                // A step with the racket may leave the ball on the flight (a miss), so
                // only a step without it that finds no match ends the replay.
                if motion.is_none() {
                    flight = None;
                }
                physics.step(&mut ball, motion.as_ref(), &mut contacts);
            }
        }
        let t0 = k as f64 * dt;
        let racket_finite = motion.is_none_or(|m| {
            m.end
                .centre
                .iter()
                .chain(m.end.velocity.iter())
                .all(|v| v.is_finite())
        });
        if !(ball
            .position
            .iter()
            .chain(ball.velocity.iter())
            .all(|v| v.is_finite())
            && racket_finite)
        {
            episode.end = EpisodeEnd::NonFinite;
            episode.exit = PlaneEntry {
                time: t0,
                position: before.position,
                velocity: before.velocity,
                on_table: false,
            };
            return finish(
                episode,
                &before,
                record,
                &skipped,
                robot,
                trajectory,
                cfg.racket_radius,
            );
        }
        if !hit_before {
            match &motion {
                Some(m) => {
                    episode.min_distance = episode.min_distance.min(disc_distance(
                        &ball.position,
                        &m.end,
                        cfg.racket_radius,
                    ))
                }
                None => skipped.push(Skipped {
                    step: k + 1,
                    ball: ball.position,
                    anchor,
                    moved,
                }),
            }
        }
        let mut entry: Option<PlaneEntry> = None;
        for c in &contacts {
            let t = t0 + c.step_fraction * dt;
            match c.kind {
                ContactKind::Racket => {
                    episode.hit = Some((t, *c));
                    episode.min_distance = episode.min_distance.min(r);
                    let (q, _) = trajectory.at(k + usize::from(c.step_fraction >= 0.5));
                    episode.hit_posture = Some(q);
                }
                ContactKind::Net if episode.hit.is_some() => episode.net = true,
                ContactKind::Table if entry.is_none() => {
                    entry = Some(PlaneEntry {
                        time: t,
                        position: c.position,
                        velocity: c.velocity_in,
                        on_table: true,
                    });
                }
                _ => {}
            }
        }
        // A downward crossing of the table plane outside the table produces no contact.
        if entry.is_none() && before.position.z > r && ball.position.z <= r && !ball.stopped {
            entry = Some(plane_crossing(
                physics,
                &before,
                &ball,
                contacts.is_empty(),
                t0,
            ));
        }
        if ball.stopped && entry.is_none() {
            // The floor contact of this step (a ball launched at rest on the floor has none).
            let (time, position, velocity) = contacts
                .last()
                .map_or((t0, ball.position, before.velocity), |c| {
                    (t0 + c.step_fraction * dt, c.position, c.velocity_in)
                });
            entry = Some(PlaneEntry {
                time,
                position,
                velocity,
                on_table: false,
            });
        }
        if let Some(e) = entry {
            // The entry must come after the hit in the same step to count as a landing.
            let returned = episode.hit.is_some_and(|(th, _)| th <= e.time);
            if returned {
                episode.landing = Some(e);
                episode.exit = e;
                episode.end = EpisodeEnd::Landed;
                return finish(
                    episode,
                    &ball,
                    record,
                    &skipped,
                    robot,
                    trajectory,
                    cfg.racket_radius,
                );
            }
            if !e.on_table {
                episode.exit = e;
                episode.end = EpisodeEnd::FellBelow;
                return finish(
                    episode,
                    &ball,
                    record,
                    &skipped,
                    robot,
                    trajectory,
                    cfg.racket_radius,
                );
            }
        }
    }
    episode.exit = PlaneEntry {
        time: steps as f64 * dt,
        position: ball.position,
        velocity: ball.velocity,
        on_table: false,
    };
    finish(
        episode,
        &ball,
        record,
        &skipped,
        robot,
        trajectory,
        cfg.racket_radius,
    )
}

/// Extra distance (m) on top of the reach bound before the racket is skipped.
const SKIP_MARGIN: f64 = 0.05;

/// A step whose racket kinematics was skipped: the ball's centre at its end, and what bounds
/// the racket's distance there (the racket centre last computed and how far it can have
/// moved since).
struct Skipped {
    step: usize,
    ball: Vector3<f64>,
    anchor: Vector3<f64>,
    moved: f64,
}

fn finish(
    mut episode: Episode,
    ball: &Ball,
    record: usize,
    skipped: &[Skipped],
    robot: &Robot,
    trajectory: &JointTrajectory,
    racket_radius: f64,
) -> Episode {
    if record > 0 {
        episode.ball_path.push(ball.position.into());
    }
    // Skipped samples were at least `SKIP_MARGIN` beyond reach; they can only hold the
    // minimum of a stroke that never came that close, and only where their lower bound
    // lies below the minimum so far.
    if episode.min_distance > SKIP_MARGIN {
        for s in skipped {
            // Disc points lie within the disc radius of the centre, the centre within
            // `reach` of the shoulder and within `moved` of the anchor; less a rounding
            // allowance far above the bounds' own rounding.
            let from_shoulder =
                (s.ball - robot.shoulder(trajectory.position(s.step))).norm() - robot.reach();
            let from_anchor = (s.ball - s.anchor).norm() - s.moved;
            let bound = from_shoulder.max(from_anchor) - racket_radius - 1e-9;
            if bound < episode.min_distance {
                let (q, qd) = trajectory.at(s.step);
                let state = robot.racket_state(&q, &qd);
                episode.min_distance =
                    episode
                        .min_distance
                        .min(disc_distance(&s.ball, &state, racket_radius));
            }
        }
    }
    episode
}

/// The exact crossing of z = r inside one step (bisection on the flight when the step had
/// no contacts, linear interpolation otherwise).
fn plane_crossing(
    physics: &Physics,
    before: &Ball,
    after: &Ball,
    free_flight: bool,
    t0: f64,
) -> PlaneEntry {
    let dt = physics.config().dt;
    let r = physics.config().ball_radius;
    let (p, v, s) = if free_flight {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            let (p, _) = physics.flight(&before.position, &before.velocity, mid * dt);
            if p.z <= r {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let (p, v) = physics.flight(&before.position, &before.velocity, hi * dt);
        (p, v, hi)
    } else {
        let s = ((before.position.z - r) / (before.position.z - after.position.z)).clamp(0.0, 1.0);
        (
            before.position.lerp(&after.position, s),
            before.velocity.lerp(&after.velocity, s),
            s,
        )
    };
    PlaneEntry {
        time: t0 + s * dt,
        position: p,
        velocity: v,
        on_table: false,
    }
}
