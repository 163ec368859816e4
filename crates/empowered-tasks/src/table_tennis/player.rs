//! The ball gun and the hand-coded player (after Mülling et al.) whose stroke the task's
//! DMPs imitate.
//!
//! The player predicts the ball with the task's own physics, takes the first predicted
//! state crossing the virtual hitting plane `y = −2.22`, chooses the outgoing velocity that
//! lands the ball on the target after the chosen flight time (Newton iterations on the
//! simulated, drag-affected flight), applies the mirror law for the racket normal and
//! speed, solves inverse kinematics for the hitting state (q_f, q̇_f), and moves every joint
//! along a cubic polynomial from rest to (q_f, q̇_f), then along another cubic back to rest.
//!
//! ```
//! use empowered_tasks::table_tennis::physics::{Physics, PhysicsConfig};
//! use empowered_tasks::table_tennis::player::{BallGun, Player, PlayerConfig};
//! use empowered_tasks::table_tennis::robot::{Robot, RobotConfig};
//!
//! let physics = Physics::new(PhysicsConfig::default()).unwrap();
//! let robot = Robot::new(RobotConfig::default()).unwrap();
//! let player = Player::new(physics, robot, PlayerConfig::default()).unwrap();
//! let plan = player.plan(&BallGun::default().nominal()).unwrap();
//! assert!(plan.hit_time > 0.5 && plan.hit_time < 2.0);
//! let episode = player.play(&BallGun::default().nominal(), &plan);
//! let landing = episode.landing.unwrap().position;
//! assert!((landing.x - 0.45).hypot(landing.y - 1.15) < 0.05);
//! ```

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::episode::{simulate, Episode, EpisodeOptions, JointTrajectory};
use super::physics::{Ball, Physics};
use super::robot::{IkError, IkTarget, Joints, Robot, DOF};
use crate::task::TaskError;

/// Which of the spec's ball-gun set-ups to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GunVariant {
    /// From (0.4, 1.57, 0.15) with (−1.08, −4.80, 3.84) m/s.
    #[default]
    Right,
    /// The mirror image: from (−0.4, 1.57, 0.15) with (1.08, −4.80, 3.84) m/s.
    Left,
    /// From (0, 1.57, 0.15) with (0, −4.00, 3.84) m/s. In this frame the ball falls off the
    /// robot's end of the table and crosses the default hitting plane 0.62 m below the
    /// table surface, so the default player cannot play it (it reports
    /// [`PlayerError::BelowTable`]).
    Centre,
}

/// The ball gun behind the opponent's end of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BallGun {
    /// Launch set-up.
    pub variant: GunVariant,
    /// Standard deviation of Gaussian noise on each launch position component (m); 0: off.
    pub position_noise: f64,
    /// Standard deviation of Gaussian noise on each launch velocity component (m/s); 0: off.
    pub velocity_noise: f64,
}

impl Default for BallGun {
    fn default() -> Self {
        Self {
            variant: GunVariant::Right,
            position_noise: 0.0,
            velocity_noise: 0.0,
        }
    }
}

impl BallGun {
    /// Checks that the noise levels are finite and non-negative.
    pub fn validate(&self) -> Result<(), TaskError> {
        for (what, v) in [
            ("position_noise", self.position_noise),
            ("velocity_noise", self.velocity_noise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(TaskError::InvalidConfig(format!(
                    "ball_gun.{what} = {v}: it must be finite and ≥ 0"
                )));
            }
        }
        Ok(())
    }

    /// The noise-free launch.
    pub fn nominal(&self) -> Ball {
        let (p, v) = match self.variant {
            GunVariant::Right => ([0.4, 1.57, 0.15], [-1.08, -4.80, 3.84]),
            GunVariant::Left => ([-0.4, 1.57, 0.15], [1.08, -4.80, 3.84]),
            GunVariant::Centre => ([0.0, 1.57, 0.15], [0.0, -4.00, 3.84]),
        };
        Ball::new(Vector3::from(p), Vector3::from(v))
    }

    /// A launch with the configured noise drawn from `rng` (the nominal launch when the
    /// noise is off, without touching `rng`).
    pub fn launch<R: Rng + ?Sized>(&self, rng: &mut R) -> Ball {
        let mut ball = self.nominal();
        // An invalid (negative or non-finite) level adds no noise; `validate` reports it.
        let normal = |std: f64| Normal::new(0.0, std).ok().filter(|_| std > 0.0);
        if let Some(n) = normal(self.position_noise) {
            ball.position += Vector3::from_fn(|_, _| n.sample(rng));
        }
        if let Some(n) = normal(self.velocity_noise) {
            ball.velocity += Vector3::from_fn(|_, _| n.sample(rng));
        }
        ball
    }
}

/// Settings of the hand-coded player.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlayerConfig {
    /// The virtual hitting plane y = const.
    pub hitting_plane_y: f64,
    /// Where the returned ball should land, (x, y) on the opponent's half.
    pub target: [f64; 2],
    /// Flight time from the hit to the landing, in seconds.
    pub flight_time: f64,
    /// Duration of the return from the hitting state to rest (*choice*).
    pub return_duration: f64,
    /// How long to predict the incoming ball before giving up.
    pub max_prediction_time: f64,
}

impl Default for PlayerConfig {
    fn default() -> Self {
        Self {
            hitting_plane_y: -2.22,
            target: [0.45, 1.15],
            flight_time: 0.8,
            return_duration: 0.6,
            max_prediction_time: 3.0,
        }
    }
}

/// Why the player cannot play a ball.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlayerError {
    /// The predicted ball never crosses the hitting plane.
    #[error(
        "the ball never reaches the hitting plane y = {plane} within {time} s; check the ball gun"
    )]
    NoHittingPlane {
        /// The plane's y.
        plane: f64,
        /// Prediction horizon.
        time: f64,
    },
    /// The ball crosses the hitting plane only below the table plane, where the episode
    /// has already ended.
    #[error(
        "the ball crosses the hitting plane y = {plane} at z = {z:.3} m, below the table plane; \
         move the hitting plane closer to the table or use another ball-gun variant"
    )]
    BelowTable {
        /// The plane's y.
        plane: f64,
        /// Height of the crossing.
        z: f64,
    },
    /// No outgoing velocity lands the ball on the target (the iteration did not converge).
    #[error("no outgoing velocity lands the ball on the target (landing error {error:.3} m); choose another target or flight time")]
    NoReturn {
        /// Remaining error.
        error: f64,
    },
    /// The hitting state is out of the robot's reach.
    #[error("the hitting state is unreachable: {0}")]
    Ik(#[from] IkError),
    /// A setting is invalid.
    #[error("invalid player configuration: {0}")]
    InvalidConfig(String),
}

impl From<PlayerError> for TaskError {
    fn from(e: PlayerError) -> Self {
        TaskError::InvalidConfig(e.to_string())
    }
}

/// Everything the player decided for one ball.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HitPlan {
    /// Number of physics steps from the launch to the hit.
    pub hit_step: usize,
    /// Time from the launch to the hit, a whole number of physics steps.
    pub hit_time: f64,
    /// Predicted ball centre at the hit (the first sample beyond the hitting plane).
    pub ball_position: [f64; 3],
    /// Predicted incoming velocity.
    pub velocity_in: [f64; 3],
    /// Desired outgoing velocity.
    pub velocity_out: [f64; 3],
    /// Racket normal from the mirror law.
    pub normal: [f64; 3],
    /// Racket speed along the normal.
    pub racket_speed: f64,
    /// Racket centre at the hit (one ball radius behind the ball along the normal).
    pub racket_position: [f64; 3],
    /// Joint positions at the hit, q_f.
    pub q_hit: Joints,
    /// Joint velocities at the hit, q̇_f.
    pub qd_hit: Joints,
}

/// The hand-coded player.
#[derive(Debug, Clone, PartialEq)]
pub struct Player {
    physics: Physics,
    robot: Robot,
    config: PlayerConfig,
}

impl Player {
    /// Checks the configuration.
    pub fn new(physics: Physics, robot: Robot, config: PlayerConfig) -> Result<Self, PlayerError> {
        let c = &config;
        let finite = [
            c.hitting_plane_y,
            c.target[0],
            c.target[1],
            c.flight_time,
            c.return_duration,
            c.max_prediction_time,
        ];
        if finite.iter().any(|v| !v.is_finite()) {
            return Err(PlayerError::InvalidConfig(
                "every number must be finite".into(),
            ));
        }
        if c.flight_time <= 0.0 || c.return_duration <= 0.0 || c.max_prediction_time <= 0.0 {
            return Err(PlayerError::InvalidConfig(
                "flight_time, return_duration and max_prediction_time must be positive".into(),
            ));
        }
        Ok(Self {
            physics,
            robot,
            config,
        })
    }

    /// The physics.
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The configuration.
    pub fn config(&self) -> &PlayerConfig {
        &self.config
    }

    /// The first predicted ball state beyond the hitting plane (moving towards the robot),
    /// with its time since `ball`.
    ///
    /// The prediction runs at the physics rate and returns the first 500 Hz sample with
    /// `y ≤ hitting_plane_y`, so the hit falls exactly on a sample time (within 2 ms of
    /// travel, under 1 cm, of the plane). The imitating DMP, which runs on the same grid,
    /// can then end exactly at the hit.
    pub fn predict_hitting_state(&self, ball: &Ball) -> Result<(f64, Ball), PlayerError> {
        let dt = self.physics.config().dt;
        let plane = self.config.hitting_plane_y;
        let mut b = *ball;
        let mut contacts = Vec::new();
        let steps = (self.config.max_prediction_time / dt).ceil() as usize;
        for k in 0..steps {
            let before = b;
            contacts.clear();
            self.physics.step(&mut b, None, &mut contacts);
            if b.stopped {
                break;
            }
            if before.position.y > plane && b.position.y <= plane {
                if b.position.z <= self.physics.config().ball_radius {
                    return Err(PlayerError::BelowTable {
                        plane,
                        z: b.position.z,
                    });
                }
                return Ok(((k + 1) as f64 * dt, b));
            }
        }
        Err(PlayerError::NoHittingPlane {
            plane,
            time: self.config.max_prediction_time,
        })
    }

    /// Free flight (no contacts) over `t` seconds in steps of at most `dt`.
    fn fly(&self, p: &Vector3<f64>, v: &Vector3<f64>, t: f64) -> Vector3<f64> {
        let dt = self.physics.config().dt;
        let n = (t / dt).ceil().max(1.0) as usize;
        let h = t / n as f64;
        let (mut p, mut v) = (*p, *v);
        for _ in 0..n {
            (p, v) = self.physics.flight(&p, &v, h);
        }
        p
    }

    /// The outgoing velocity that brings the ball from `from` to the target on the table
    /// plane (centre one radius above z = 0) after the flight time: a drag-free ballistic
    /// guess refined by Newton iterations on the simulated flight.
    pub fn outgoing_velocity(&self, from: &Vector3<f64>) -> Result<Vector3<f64>, PlayerError> {
        let t = self.config.flight_time;
        let g = self.physics.config().gravity;
        let goal = Vector3::new(
            self.config.target[0],
            self.config.target[1],
            self.physics.config().ball_radius,
        );
        let d = goal - from;
        let mut v = Vector3::new(d.x / t, d.y / t, (d.z + 0.5 * g * t * t) / t);
        let mut error = f64::INFINITY;
        for _ in 0..20 {
            let miss = self.fly(from, &v, t) - goal;
            error = miss.norm();
            if error < 1e-9 {
                return Ok(v);
            }
            // Finite-difference Jacobian of the landing point with respect to v.
            let eps = 1e-6;
            let mut jac = Matrix3::zeros();
            for i in 0..3 {
                let mut dv = v;
                dv[i] += eps;
                jac.set_column(i, &((self.fly(from, &dv, t) - goal - miss) / eps));
            }
            let Some(step) = jac.lu().solve(&miss) else {
                break;
            };
            v -= step;
        }
        Err(PlayerError::NoReturn { error })
    }

    /// Plans the hit of `ball` (the state at launch, time 0).
    pub fn plan(&self, ball: &Ball) -> Result<HitPlan, PlayerError> {
        let (hit_time, at_plane) = self.predict_hitting_state(ball)?;
        let v_in = at_plane.velocity;
        let v_out = self.outgoing_velocity(&at_plane.position)?;
        let e = self.physics.config().racket_restitution;
        // Mirror law.
        let dv = v_out - v_in;
        let normal = dv / dv.norm();
        let racket_speed = (v_out.dot(&normal) + e * v_in.dot(&normal)) / (1.0 + e);
        // The ball comes from the +normal side (it moves against the normal relative to
        // the racket), so the disc centre sits one radius behind the ball centre.
        let racket_position = at_plane.position - normal * self.physics.config().ball_radius;
        let target = IkTarget {
            position: racket_position.into(),
            normal: Some(normal.into()),
            two_sided: true,
            velocity: Some((normal * racket_speed).into()),
        };
        let solution = self
            .robot
            .inverse_kinematics(&target, &self.robot.config().rest_posture)?;
        let hit_step = (hit_time / self.physics.config().dt).round() as usize;
        Ok(HitPlan {
            hit_step,
            hit_time,
            ball_position: at_plane.position.into(),
            velocity_in: v_in.into(),
            velocity_out: v_out.into(),
            normal: normal.into(),
            racket_speed,
            racket_position: racket_position.into(),
            q_hit: solution.q,
            qd_hit: solution.qd,
        })
    }

    /// The stroke's joint state at time `t` since launch: a cubic from rest (zero velocity)
    /// to (q_f, q̇_f) at the hit, then back to rest over the return duration, then rest.
    ///
    /// The return is a quintic that continues the hitting cubic's acceleration (*choice*;
    /// the spec leaves the return open). A jump in acceleration at the hit would make the
    /// racket velocity, interpolated between 2 ms samples, miss the planned velocity by
    /// about 1 % and move the landing point by centimetres.
    pub fn stroke_state(&self, plan: &HitPlan, t: f64) -> (Joints, Joints) {
        let rest = self.robot.config().rest_posture;
        let th = plan.hit_time;
        let tr = self.config.return_duration;
        let mut q = rest;
        let mut qd = [0.0; DOF];
        for i in 0..DOF {
            let (a, b, v) = (rest[i], plan.q_hit[i], plan.qd_hit[i]);
            (q[i], qd[i]) = if t <= 0.0 {
                (a, 0.0)
            } else if t <= th {
                hermite(a, 0.0, b, v, th, t)
            } else if t <= th + tr {
                let acc = hermite_acceleration(a, 0.0, b, v, th, th);
                return_to_rest(b, v, acc, a, tr, t - th)
            } else {
                (a, 0.0)
            };
        }
        (q, qd)
    }

    /// The whole stroke sampled at the physics rate, from the launch until back at rest.
    pub fn stroke(&self, plan: &HitPlan) -> JointTrajectory {
        let dt = self.physics.config().dt;
        let n = ((plan.hit_time + self.config.return_duration) / dt).ceil() as usize + 1;
        JointTrajectory::sample(dt, n, |t| self.stroke_state(plan, t))
    }

    /// Plays `ball` with the planned stroke in the physics.
    pub fn play(&self, ball: &Ball, plan: &HitPlan) -> Episode {
        simulate(
            &self.physics,
            &self.robot,
            *ball,
            &self.stroke(plan),
            &EpisodeOptions::default(),
        )
    }
}

/// Cubic Hermite from (a, va) at 0 to (b, vb) at `duration`, evaluated at `t`: (position, velocity).
pub fn hermite(a: f64, va: f64, b: f64, vb: f64, duration: f64, t: f64) -> (f64, f64) {
    let s = t / duration;
    let (s2, s3) = (s * s, s * s * s);
    let p = (2.0 * s3 - 3.0 * s2 + 1.0) * a
        + (s3 - 2.0 * s2 + s) * duration * va
        + (-2.0 * s3 + 3.0 * s2) * b
        + (s3 - s2) * duration * vb;
    let v = ((6.0 * s2 - 6.0 * s) * a + (-6.0 * s2 + 6.0 * s) * b) / duration
        + (3.0 * s2 - 4.0 * s + 1.0) * va
        + (3.0 * s2 - 2.0 * s) * vb;
    (p, v)
}

/// Acceleration of the cubic Hermite of [`hermite`] at `t`.
pub fn hermite_acceleration(a: f64, va: f64, b: f64, vb: f64, duration: f64, t: f64) -> f64 {
    let s = t / duration;
    ((12.0 * s - 6.0) * (a - b) / duration + (6.0 * s - 4.0) * va + (6.0 * s - 2.0) * vb) / duration
}

/// Quintic from (position, velocity, acceleration) = (b, v, acc) at 0 to (rest, 0, 0) at
/// `duration`, evaluated at `t`: (position, velocity).
pub fn return_to_rest(b: f64, v: f64, acc: f64, rest: f64, duration: f64, t: f64) -> (f64, f64) {
    let t1 = duration;
    let d = rest - b;
    // p(t) = b + v t + acc/2 t² + c3 t³ + c4 t⁴ + c5 t⁵ with zero end velocity and acceleration.
    let c3 = (20.0 * d - 12.0 * v * t1 - 3.0 * acc * t1 * t1) / (2.0 * t1.powi(3));
    let c4 = (-30.0 * d + 16.0 * v * t1 + 3.0 * acc * t1 * t1) / (2.0 * t1.powi(4));
    let c5 = (12.0 * d - 6.0 * v * t1 - acc * t1 * t1) / (2.0 * t1.powi(5));
    let p = b + t * (v + t * (0.5 * acc + t * (c3 + t * (c4 + t * c5))));
    let vel = v + t * (acc + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5)));
    (p, vel)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomials_meet_their_boundary_conditions() {
        let (a, b, v, t) = (0.3, -0.5, 1.7, 1.2);
        let (p0, v0) = hermite(a, 0.0, b, v, t, 0.0);
        let (p1, v1) = hermite(a, 0.0, b, v, t, t);
        assert!((p0 - a).abs() < 1e-12 && v0.abs() < 1e-12);
        assert!((p1 - b).abs() < 1e-12 && (v1 - v).abs() < 1e-12);
        // Acceleration against a central difference of the velocity.
        let h = 1e-6;
        let fd =
            (hermite(a, 0.0, b, v, t, 0.7 + h).1 - hermite(a, 0.0, b, v, t, 0.7 - h).1) / (2.0 * h);
        assert!((hermite_acceleration(a, 0.0, b, v, t, 0.7) - fd).abs() < 1e-6);
        let acc = hermite_acceleration(a, 0.0, b, v, t, t);
        let (q0, w0) = return_to_rest(b, v, acc, a, 0.6, 0.0);
        let (q1, w1) = return_to_rest(b, v, acc, a, 0.6, 0.6);
        assert!((q0 - b).abs() < 1e-12 && (w0 - v).abs() < 1e-12);
        assert!((q1 - a).abs() < 1e-12 && w1.abs() < 1e-12);
        let fd0 = (return_to_rest(b, v, acc, a, 0.6, h).1 - w0) / h;
        assert!((fd0 - acc).abs() < 1e-4, "{fd0} vs {acc}");
        let fd1 = (w1 - return_to_rest(b, v, acc, a, 0.6, 0.6 - h).1) / h;
        assert!(fd1.abs() < 1e-4);
    }
}
