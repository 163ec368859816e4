//! The table-tennis [`Task`]: 18 DMP goal parameters in, reward and landing outcome out.
//!
//! At construction the hand-coded [`Player`] plans its stroke for the nominal ball, and one
//! goal-velocity DMP per joint ([`crate::dmp`]) imitates that stroke from the launch to the
//! hit. The shape weights stay fixed; θ = (g_1..g_9, ġ_1..ġ_9) sets the DMP goals and goal
//! velocities, and the initial mean is the player's hitting state (q_f, q̇_f).
//!
//! **Rollout.** The DMPs run from the rest posture for the player's hitting time T; after
//! T a quintic takes each joint from the DMP's final (position, velocity, acceleration) back
//! to rest over the player's return duration. The racket follows this joint trajectory
//! kinematically (see [`super::episode`]) while the ball flies from the gun (with the
//! gun's noise drawn from the seed, off by default). The episode ends when the returned
//! ball enters the table plane, when a ball that was not returned falls below it, or after
//! `max_time`.
//!
//! **Reward.** A returned ball entering the table plane (its bottom reaching z = 0, i.e.
//! its centre one radius above the surface) on the opponent's half, at distance d (in
//! x, y) from the target, earns by default (`reward_shape = "offset"`)
//! `R = 20 · c/(d + c)` with c = `reward_offset` = 2 m: 20 on the target, about 12 in the
//! far corner. `reward_shape = "capped"` reads the thesis's "inversely proportional"
//! instead as `R = 20 · min(1, c/d)` with c = `reward_cap_radius` (0.1 m): flat within
//! c of the target, 1/d beyond ([`super::reward`]). A missed ball earns `−min_distance`, the
//! smallest distance between the ball's centre and the racket disc over the stroke. A
//! ball that was hit but is lost (off the table, into the net and back, or no landing)
//! earns that miss reward too ([`LostReturn::Miss`], about −0.02): as in the thesis, a
//! ball off the table misses the objective.
//!
//! *Why c = 2 m.* The thesis says only that the reward is "inversely proportional" to d.
//! Its Table 5.2 fixes the slope: REPS lands within σ ≈ 4 mm at reward 18.12, and
//! β = 10 spreads the landings to σ ≈ 3.8 cm (entropy −3.7) for 17.69, β = 100 to
//! σ ≈ 5.7 cm for 17.41. For landings spread around the target, c/(E d + c) = 0.976 and
//! 0.961 give c ≈ 2.0 m and 1.7 m. The offset 0.05 m of `TASKS-SPEC.md` makes a 4 cm
//! spread cost half the reward; with it the learned spread either stays at millimetres or
//! jumps to the whole half, and the landings never move from the target (see
//! `empowered_experiments::reproduce::table_tennis`). `reward_offset = 0.05` with
//! `lost_return = "landing"` restores that reward. Either shape applies to every landing
//! reward, the lost returns' under `lost_return = "landing"` included; the miss reward
//! does not depend on it.
//!
//! **Failures** (the string in [`Rollout::failure`], and the reward it gets):
//!
//! | failure | when | reward |
//! |---|---|---|
//! | `"non_finite"` | the joint trajectory or the simulation is NaN/infinite | `−non_finite_distance` (2 m) for a trajectory (the outcome is then taken at the launch); the miss reward so far for the simulation |
//! | `"joint_limits"` | the joint trajectory leaves the joint limits | the miss reward of the trajectory clamped into the limits, as a miss even if it hits |
//! | `"no_hit"` | the racket never touches the ball | the miss reward |
//! | `"no_landing"` | hit, but the ball does not enter the table plane within `max_time` | the miss reward |
//! | `"net"` | the returned ball touched the net | the landing reward if it still landed on the opponent's half, else as `lost_return` says |
//! | `"off_table"` | the returned ball entered the table plane outside the opponent's half | as `lost_return` says (default: the miss reward) |
//!
//! A ball that never reaches the hitting plane simply is not hit (`"no_hit"`); a nominal
//! ball the player cannot reach makes [`TableTennisTask::new`] fail with
//! [`TaskError::InvalidConfig`].
//!
//! **Outcome.** [`OutcomeKind::LandingPoint`]: the (x, y) point where the returned ball
//! entered the table plane, in the opponent's half `[−0.7625, 0.7625] × [0, 1.37]`.
//! [`OutcomeKind::ImpactSpeed`]: the ball's speed at that moment, in `[0, 12]` m/s. For a
//! rollout without a landing the outcome is taken at the episode's exit instead (where the
//! ball fell below the table plane, or its last state), and every outcome is clamped into
//! the region, so it is always finite. A missed ball thus lands on the region's edge at
//! y = 0 (it left behind the robot).
//!
//! ```
//! use empowered_tasks::table_tennis::task::{TableTennisConfig, TableTennisTask};
//! use empowered_tasks::Task;
//!
//! let task = TableTennisTask::new(TableTennisConfig::default()).unwrap();
//! let rollout = task.rollout(&task.initial_mean(), 0).unwrap();
//! assert!(rollout.failure.is_none());
//! assert!(rollout.reward > 19.0); // the imitated stroke lands within 3 mm of the target
//! assert_eq!(rollout.outcome.len(), 2);
//! ```

use serde::{Deserialize, Serialize};

use super::episode::{simulate_with_flight, Episode, EpisodeEnd, EpisodeOptions, JointTrajectory};
use super::physics::{Ball, FreeFlight, Physics, PhysicsConfig};
use super::player::{return_to_rest, BallGun, HitPlan, Player, PlayerConfig};
use super::reward::RewardShape;
use super::robot::{Joints, Robot, RobotConfig, DOF};
use crate::dmp::{Dmp, DmpConfig, DmpTrajectory, ImitationOptions};
use crate::task::{check_theta, OutcomeRegion, Rollout, Task, TaskError};
use rand::SeedableRng;

/// Which outcome the task reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutcomeKind {
    /// Thesis experiment 1: the 2-D landing point (x, y) on the opponent's half.
    #[default]
    LandingPoint,
    /// Thesis experiment 2: the 1-D speed |v| at the landing.
    ImpactSpeed,
    /// Both, (x, y, |v|): the landing point and the impact speed as two outcome groups
    /// for the inverse diversity term.
    LandingAndSpeed,
}

/// What a returned ball that does not land on the opponent's half (off the table, on the
/// robot's side after the net, or not at all within `max_time`) earns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LostReturn {
    /// The miss reward `−min_distance`: the point is lost as if the ball had not been hit
    /// (≈ −0.02 for a hit, below every return that lands on the half).
    #[default]
    Miss,
    /// The landing reward where the ball entered the table plane, on the table or not
    /// (the literal reading of the thesis's "inversely proportional to the distance").
    Landing,
}

/// Everything that defines the task. Serde type with the spec's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TableTennisConfig {
    /// Ball model.
    pub physics: PhysicsConfig,
    /// Robot geometry, limits and rest posture.
    pub robot: RobotConfig,
    /// The hand-coded player whose stroke is imitated (also sets the target).
    pub player: PlayerConfig,
    /// The ball gun.
    pub ball_gun: BallGun,
    /// The outcome of experiment 1 or 2.
    pub outcome: OutcomeKind,
    /// Basis functions per joint DMP (*choice*: 30 reproduce the stroke's hitting posture
    /// to 1e-5 rad and land the initial mean 1.2 mm from the player's landing point; the
    /// rollout cost does not depend on it).
    pub n_basis: usize,
    /// Ridge λ of the imitation regression.
    pub ridge: f64,
    /// Episode time limit in seconds.
    pub max_time: f64,
    /// The reward of a return that lands on the target (20).
    pub max_reward: f64,
    /// The reward's offset c in metres: with `reward_shape = "offset"` a return landing
    /// at distance d from the target earns `max_reward · c/(d + c)`. See the module docs
    /// for the default. Must be finite and > 0.
    pub reward_offset: f64,
    /// How the landing reward falls with d: `"offset"` (default, `reward_offset`) or
    /// `"capped"` (`max_reward · min(1, c/d)`, c = `reward_cap_radius`).
    pub reward_shape: RewardShape,
    /// The cap radius c in metres of `reward_shape = "capped"` (default 0.1, the value
    /// issue 19 proposed): every landing within c of the target earns `max_reward`.
    /// Must be finite and > 0; unused by the offset shape.
    pub reward_cap_radius: f64,
    /// What a hit ball that does not land on the opponent's half earns.
    pub lost_return: LostReturn,
    /// Initial standard deviation of the base joints' goals (m).
    pub base_goal_std: f64,
    /// Initial standard deviation of the arm joints' goals (rad).
    pub arm_goal_std: f64,
    /// Initial standard deviation of the base joints' goal velocities (m/s).
    pub base_goal_velocity_std: f64,
    /// Initial standard deviation of the arm joints' goal velocities (rad/s).
    pub arm_goal_velocity_std: f64,
    /// A non-finite rollout earns `−non_finite_distance`, a miss by this distance.
    pub non_finite_distance: f64,
    /// Traces record the ball and racket every this many steps (5: 100 Hz).
    pub trace_every: usize,
}

impl Default for TableTennisConfig {
    fn default() -> Self {
        Self {
            physics: PhysicsConfig::default(),
            robot: RobotConfig::default(),
            player: PlayerConfig::default(),
            ball_gun: BallGun::default(),
            outcome: OutcomeKind::LandingPoint,
            n_basis: 30,
            ridge: 1e-6,
            max_time: 3.0,
            max_reward: 20.0,
            reward_offset: 2.0,
            reward_shape: RewardShape::Offset,
            reward_cap_radius: 0.1,
            lost_return: LostReturn::Miss,
            base_goal_std: 0.01,
            arm_goal_std: 0.02,
            base_goal_velocity_std: 0.05,
            arm_goal_velocity_std: 0.1,
            non_finite_distance: 2.0,
            trace_every: 5,
        }
    }
}

/// What a table-tennis rollout records for figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableTennisTrace {
    /// Ball centre every `trace_every` steps, and at the end.
    pub ball_path: Vec<[f64; 3]>,
    /// Racket centre every `trace_every` steps until the hit (after it the racket takes no
    /// part and is not computed; [`TableTennisTask::joint_trajectory`] has the full stroke).
    pub racket_path: Vec<[f64; 3]>,
    /// The returned ball's landing point (x, y) in the table plane, if it landed.
    pub landing_point: Option<[f64; 2]>,
    /// The ball's speed at the landing, if it landed.
    pub landing_speed: Option<f64>,
    /// Whether the racket hit the ball.
    pub hit: bool,
    /// Time of the hit since the launch.
    pub hit_time: Option<f64>,
    /// Link points of the robot at the hit (see [`Robot::link_positions`]).
    pub links_at_hit: Option<Vec<[f64; 3]>>,
    /// Smallest ball–racket distance before the hit (`non_finite_distance` when the
    /// trajectory was not simulated).
    pub min_distance: f64,
}

/// The table-tennis task (thesis 5.2).
#[derive(Debug, Clone)]
pub struct TableTennisTask {
    config: TableTennisConfig,
    physics: Physics,
    robot: Robot,
    player: Player,
    plan: HitPlan,
    dmp: Dmp,
    /// Imitated shape weights, one vector per joint.
    weights: Vec<Vec<f64>>,
    /// Per DMP step: (y, ẏ, ÿ) of every joint's rollout from the rest posture with the
    /// imitated weights and g = ġ = 0, stored step-major so that building a trajectory
    /// reads it contiguously.
    free: Vec<[Joints; 3]>,
    /// The rollout from 0 with zero weights, g = 1, ġ = 0 (the response to a unit goal).
    goal_response: DmpTrajectory,
    /// The rollout from 0 with zero weights, g = 0, ġ = 1.
    goal_velocity_response: DmpTrajectory,
    /// The return to rest, per sample after the hit: responses to a unit position offset
    /// from rest, unit velocity and unit acceleration at the hit.
    return_basis: Vec<ReturnSample>,
    mean: Vec<f64>,
    /// RMS residual of the imitation fit per joint.
    residuals: Vec<f64>,
    /// The nominal launch's flight without the racket, which every rollout from that
    /// launch replays up to the racket's reach (bit for bit; [`FreeFlight`]).
    flight: FreeFlight,
}

/// At most this many steps of the nominal flight are precomputed (40 s at 500 Hz; the
/// ball reaches the floor long before).
const MAX_FLIGHT_STEPS: usize = 20_000;

/// One sample of the return-to-rest responses (see `TableTennisTask::return_basis`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ReturnSample {
    position: [f64; 3],
    velocity: [f64; 3],
}

/// The task's name.
pub const NAME: &str = "table_tennis";

impl TableTennisTask {
    /// Validates the configuration, plans the player's stroke and imitates it.
    ///
    /// Fails with [`TaskError::InvalidConfig`] when a number is invalid, when the player
    /// cannot play the nominal ball (it never reaches the hitting plane, or the hitting
    /// state is unreachable), or when the imitated initial stroke leaves the joint limits.
    pub fn new(config: TableTennisConfig) -> Result<Self, TaskError> {
        let c = &config;
        let positive = [
            ("max_time", c.max_time),
            ("max_reward", c.max_reward),
            ("reward_offset", c.reward_offset),
            ("reward_cap_radius", c.reward_cap_radius),
            ("non_finite_distance", c.non_finite_distance),
        ];
        for (what, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(TaskError::InvalidConfig(format!(
                    "{what} = {v}: it must be a finite positive number"
                )));
            }
        }
        let stds = [
            c.base_goal_std,
            c.arm_goal_std,
            c.base_goal_velocity_std,
            c.arm_goal_velocity_std,
        ];
        if stds.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(TaskError::InvalidConfig(format!(
                "initial standard deviations {stds:?} must be finite and positive"
            )));
        }
        if c.n_basis == 0 || c.trace_every == 0 {
            return Err(TaskError::InvalidConfig(
                "n_basis and trace_every must be at least 1".into(),
            ));
        }
        c.ball_gun.validate()?;
        let physics = Physics::new(c.physics.clone())?;
        let robot = Robot::new(c.robot.clone())?;
        let player = Player::new(physics.clone(), robot.clone(), c.player.clone())?;
        let plan = player.plan(&c.ball_gun.nominal())?;
        let dt = physics.config().dt;
        let dmp = Dmp::new(DmpConfig {
            n_basis: c.n_basis,
            duration: plan.hit_step as f64 * dt,
            dt,
            ..DmpConfig::default()
        })?;
        // The demonstration: the player's stroke from the launch to the hit.
        let demo = JointTrajectory::sample(dt, plan.hit_step, |t| player.stroke_state(&plan, t));
        let mut weights = Vec::with_capacity(DOF);
        let mut residuals = Vec::with_capacity(DOF);
        for j in 0..DOF {
            let positions: Vec<f64> = demo.q.iter().map(|q| q[j]).collect();
            let options = ImitationOptions {
                ridge: c.ridge,
                initial_velocity: 0.0,
                goal: Some(plan.q_hit[j]),
                goal_velocity: Some(plan.qd_hit[j]),
            };
            let fit = dmp.imitate(&positions, &options)?;
            residuals.push(fit.rms_residual);
            weights.push(fit.weights);
        }
        let mean: Vec<f64> = plan.q_hit.iter().chain(&plan.qd_hit).copied().collect();
        let rest = robot.config().rest_posture;
        let free_per_joint = (0..DOF)
            .map(|j| dmp.rollout(rest[j], 0.0, &weights[j], 0.0, 0.0))
            .collect::<Result<Vec<_>, _>>()?;
        let free = (0..=dmp.n_steps())
            .map(|i| {
                let f = &free_per_joint;
                [
                    std::array::from_fn(|j| f[j].y[i]),
                    std::array::from_fn(|j| f[j].yd[i]),
                    std::array::from_fn(|j| f[j].ydd[i]),
                ]
            })
            .collect();
        let zeros = vec![0.0; c.n_basis];
        let goal_response = dmp.rollout(0.0, 0.0, &zeros, 1.0, 0.0)?;
        let goal_velocity_response = dmp.rollout(0.0, 0.0, &zeros, 0.0, 1.0)?;
        let m = (c.player.return_duration / dt).round() as usize;
        let tr = m as f64 * dt;
        let return_basis = (1..=m)
            .map(|i| {
                let t = i as f64 * dt;
                let (p0, v0) = return_to_rest(1.0, 0.0, 0.0, 0.0, tr, t);
                let (p1, v1) = return_to_rest(0.0, 1.0, 0.0, 0.0, tr, t);
                let (p2, v2) = return_to_rest(0.0, 0.0, 1.0, 0.0, tr, t);
                ReturnSample {
                    position: [p0, p1, p2],
                    velocity: [v0, v1, v2],
                }
            })
            .collect();
        let steps = (config.max_time / dt).round().min(MAX_FLIGHT_STEPS as f64) as usize;
        let flight = FreeFlight::new(&physics, config.ball_gun.nominal(), steps);
        let task = Self {
            config,
            physics,
            robot,
            player,
            plan,
            dmp,
            weights,
            free,
            goal_response,
            goal_velocity_response,
            return_basis,
            mean,
            residuals,
            flight,
        };
        let initial = task.joint_trajectory(&task.mean)?;
        if let Some(k) = initial.q.iter().position(|q| !task.robot.within_limits(q)) {
            return Err(TaskError::InvalidConfig(format!(
                "the imitated stroke leaves the joint limits at t = {:.3} s; choose another rest posture or target",
                k as f64 * dt
            )));
        }
        Ok(task)
    }

    /// The configuration.
    pub fn config(&self) -> &TableTennisConfig {
        &self.config
    }

    /// The player's plan for the nominal ball (hitting state, velocities, normal).
    pub fn plan(&self) -> &HitPlan {
        &self.plan
    }

    /// The hand-coded player.
    pub fn player(&self) -> &Player {
        &self.player
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The imitated DMP shape weights, one vector per joint.
    pub fn weights(&self) -> &[Vec<f64>] {
        &self.weights
    }

    /// The DMP shared by all joints (its grid ends at the player's hit).
    pub fn dmp(&self) -> &Dmp {
        &self.dmp
    }

    /// RMS residual of each joint's imitation fit (forcing-term units, rad/s² or m/s²).
    pub fn imitation_residuals(&self) -> &[f64] {
        &self.residuals
    }

    /// The joint trajectory θ produces: the DMPs until the hit, then the return to rest.
    /// Errors only on a wrong-length or non-finite θ; the samples may still overflow to
    /// non-finite values for absurd θ (the rollout checks).
    pub fn joint_trajectory(&self, theta: &[f64]) -> Result<JointTrajectory, TaskError> {
        Ok(self.checked_trajectory(theta)?.0)
    }

    /// [`Self::joint_trajectory`], with whether every sample is finite and whether every
    /// posture is within the joint limits, both found while it is built.
    fn checked_trajectory(
        &self,
        theta: &[f64],
    ) -> Result<(JointTrajectory, bool, bool), TaskError> {
        check_theta(NAME, 2 * DOF, theta)?;
        let limits = self.robot.config();
        let (lower, upper) = (&limits.lower, &limits.upper);
        // Branch-free accumulation, the same verdicts as checking afterwards: x·0 is 0 for
        // finite x and NaN otherwise, and a NaN stays in the sum (one sum per joint, so
        // that the additions do not wait on each other).
        let mut zero = [0.0; DOF];
        let mut in_limits = true;
        #[inline(always)]
        fn accumulate(
            (zero, in_limits): (&mut Joints, &mut bool),
            (lower, upper): (&Joints, &Joints),
            qi: &Joints,
            qdi: &Joints,
        ) {
            for j in 0..DOF {
                zero[j] += qi[j] * 0.0 + qdi[j] * 0.0;
                *in_limits &= (qi[j] >= lower[j]) & (qi[j] <= upper[j]);
            }
        }
        let mut check = |qi: &Joints, qdi: &Joints| {
            accumulate((&mut zero, &mut in_limits), (lower, upper), qi, qdi)
        };
        let dt = self.physics.config().dt;
        let rest = self.robot.config().rest_posture;
        let n = self.dmp.n_steps();
        let (gr, vr) = (&self.goal_response, &self.goal_velocity_response);
        let (g, gd): (Joints, Joints) = (
            std::array::from_fn(|j| theta[j]),
            std::array::from_fn(|j| theta[DOF + j]),
        );
        let len = n + 1 + self.return_basis.len();
        let mut q = Vec::with_capacity(len);
        let mut qd = Vec::with_capacity(len);
        for i in 0..=n {
            let (b, c) = (
                (gr.y[i], gr.yd[i], gr.ydd[i]),
                (vr.y[i], vr.yd[i], vr.ydd[i]),
            );
            let mut qi = [0.0; DOF];
            let mut qdi = [0.0; DOF];
            let [fy, fyd, fydd] = &self.free[i];
            for j in 0..DOF {
                qi[j] = fy[j] + g[j] * b.0 + gd[j] * c.0;
                let yd = fyd[j] + g[j] * b.1 + gd[j] * c.1;
                let ydd = fydd[j] + g[j] * b.2 + gd[j] * c.2;
                // The DMP's semi-implicit Euler velocity is the backward difference of the
                // positions, half a step late; the mean of it and the next one is centred
                // on the sample (second order), which the racket's velocity needs.
                qdi[j] = yd + 0.5 * dt * ydd;
            }
            check(&qi, &qdi);
            q.push(qi);
            qd.push(qdi);
        }
        // The return to rest is linear in the DMP's final state: a fixed combination of
        // precomputed quintic responses.
        let (y, v) = (q[n], qd[n]);
        let a: Joints =
            std::array::from_fn(|j| self.free[n][2][j] + g[j] * gr.ydd[n] + gd[j] * vr.ydd[n]);
        for basis in &self.return_basis {
            let mut qi = [0.0; DOF];
            let mut qdi = [0.0; DOF];
            for j in 0..DOF {
                let offset = (y[j] - rest[j], v[j], a[j]);
                qi[j] = rest[j]
                    + basis.position[0] * offset.0
                    + basis.position[1] * offset.1
                    + basis.position[2] * offset.2;
                qdi[j] = basis.velocity[0] * offset.0
                    + basis.velocity[1] * offset.1
                    + basis.velocity[2] * offset.2;
            }
            check(&qi, &qdi);
            q.push(qi);
            qd.push(qdi);
        }
        let finite = zero.iter().all(|z| *z == 0.0);
        Ok((JointTrajectory { dt, q, qd }, finite, in_limits))
    }

    fn options(&self, record: bool) -> EpisodeOptions {
        EpisodeOptions {
            max_time: self.config.max_time,
            record_every: if record { self.config.trace_every } else { 0 },
        }
    }

    fn run(
        &self,
        theta: &[f64],
        seed: u64,
        record: bool,
    ) -> Result<(Rollout, TableTennisTrace), TaskError> {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
        let ball = self.config.ball_gun.launch(&mut rng);
        self.rollout_with_ball(theta, ball, record)
    }

    /// One rollout against a given incoming ball (its launch state), instead of the ball
    /// gun's: the entry point of contextual table tennis. `record` fills the trace's paths.
    /// Errors on a wrong-length or non-finite θ, or a non-finite ball.
    pub fn rollout_with_ball(
        &self,
        theta: &[f64],
        ball: Ball,
        record: bool,
    ) -> Result<(Rollout, TableTennisTrace), TaskError> {
        if !(ball.position.iter().chain(ball.velocity.iter())).all(|v| v.is_finite()) {
            return Err(TaskError::InvalidConfig(format!(
                "the incoming ball must be finite, got position {:?} and velocity {:?}",
                ball.position, ball.velocity
            )));
        }
        let (trajectory, finite, in_limits) = self.checked_trajectory(theta)?;
        let miss_outcome =
            self.clamp_outcome(&[ball.position.x, ball.position.y], ball.velocity.norm());
        if !finite {
            let trace = TableTennisTrace {
                ball_path: Vec::new(),
                racket_path: Vec::new(),
                landing_point: None,
                landing_speed: None,
                hit: false,
                hit_time: None,
                links_at_hit: None,
                min_distance: self.config.non_finite_distance,
            };
            let rollout = Rollout {
                reward: -self.config.non_finite_distance,
                outcome: miss_outcome,
                failure: Some("non_finite".into()),
            };
            return Ok((rollout, trace));
        }
        let trajectory = if in_limits {
            trajectory
        } else {
            let q = trajectory.q.iter().map(|q| self.robot.clamp(q)).collect();
            JointTrajectory { q, ..trajectory }
        };
        let episode = simulate_with_flight(
            &self.physics,
            &self.robot,
            ball,
            &trajectory,
            &self.options(record),
            Some(&self.flight),
        );
        Ok(self.judge(&episode, in_limits))
    }

    /// Outcome vector from a landing (or exit) point and speed, clamped into the region.
    fn clamp_outcome(&self, point: &[f64; 2], speed: f64) -> Vec<f64> {
        let region = self.outcome_region();
        let raw = match self.config.outcome {
            OutcomeKind::LandingPoint => point.to_vec(),
            OutcomeKind::ImpactSpeed => vec![speed],
            OutcomeKind::LandingAndSpeed => vec![point[0], point[1], speed],
        };
        raw.iter()
            .zip(region.lower.iter().zip(&region.upper))
            .map(|(v, (lo, hi))| {
                if v.is_finite() {
                    v.clamp(*lo, *hi)
                } else {
                    *lo
                }
            })
            .collect()
    }

    fn judge(&self, episode: &Episode, in_limits: bool) -> (Rollout, TableTennisTrace) {
        let c = &self.config;
        let exit = episode.exit;
        let outcome = self.clamp_outcome(&[exit.position.x, exit.position.y], exit.velocity.norm());
        let miss_reward = if episode.min_distance.is_finite() {
            -episode.min_distance
        } else {
            -c.non_finite_distance
        };
        let (reward, failure) = if episode.end == EpisodeEnd::NonFinite {
            (miss_reward, Some("non_finite"))
        } else if !in_limits {
            (miss_reward, Some("joint_limits"))
        } else if episode.hit.is_none() {
            (miss_reward, Some("no_hit"))
        } else if let Some(landing) = episode.landing {
            let [tx, ty] = c.player.target;
            let d = (landing.position.x - tx).hypot(landing.position.y - ty);
            let half_width = 0.5 * c.physics.table_width;
            let on_half = landing.on_table
                && landing.position.y > 0.0
                && landing.position.x.abs() <= half_width;
            let length = match c.reward_shape {
                RewardShape::Offset => c.reward_offset,
                RewardShape::Capped => c.reward_cap_radius,
            };
            let landing_reward = c.reward_shape.reward(d, c.max_reward, length);
            let reward = match (on_half, c.lost_return) {
                (true, _) | (false, LostReturn::Landing) => landing_reward,
                (false, LostReturn::Miss) => miss_reward,
            };
            let failure = if episode.net {
                Some("net")
            } else if !on_half {
                Some("off_table")
            } else {
                None
            };
            (reward, failure)
        } else {
            (miss_reward, Some("no_landing"))
        };
        let landing = episode.landing;
        let trace = TableTennisTrace {
            ball_path: episode.ball_path.clone(),
            racket_path: episode.racket_path.clone(),
            landing_point: landing.map(|l| [l.position.x, l.position.y]),
            landing_speed: landing.map(|l| l.velocity.norm()),
            hit: episode.hit.is_some(),
            hit_time: episode.hit.map(|(t, _)| t),
            links_at_hit: episode.hit_posture.map(|q| self.robot.link_positions(&q)),
            min_distance: episode.min_distance,
        };
        let rollout = Rollout {
            reward,
            outcome,
            failure: failure.map(str::to_string),
        };
        (rollout, trace)
    }
}

impl Task for TableTennisTask {
    type Trace = TableTennisTrace;

    fn name(&self) -> &str {
        NAME
    }

    fn parameter_dim(&self) -> usize {
        2 * DOF
    }

    fn outcome_dim(&self) -> usize {
        match self.config.outcome {
            OutcomeKind::LandingPoint => 2,
            OutcomeKind::ImpactSpeed => 1,
            OutcomeKind::LandingAndSpeed => 3,
        }
    }

    fn outcome_region(&self) -> OutcomeRegion {
        match self.config.outcome {
            OutcomeKind::LandingPoint => {
                let w = 0.5 * self.config.physics.table_width;
                let l = 0.5 * self.config.physics.table_length;
                OutcomeRegion {
                    lower: vec![-w, 0.0],
                    upper: vec![w, l],
                }
            }
            OutcomeKind::ImpactSpeed => OutcomeRegion {
                lower: vec![0.0],
                upper: vec![12.0],
            },
            OutcomeKind::LandingAndSpeed => {
                let w = 0.5 * self.config.physics.table_width;
                let l = 0.5 * self.config.physics.table_length;
                OutcomeRegion {
                    lower: vec![-w, 0.0, 0.0],
                    upper: vec![w, l, 12.0],
                }
            }
        }
    }

    /// The player's hitting state: g = q_f, ġ = q̇_f.
    fn initial_mean(&self) -> Vec<f64> {
        self.mean.clone()
    }

    /// Per-joint goal and goal-velocity deviations from the config (defaults: 0.01 m and
    /// 0.02 rad for goals, 0.05 m/s and 0.1 rad/s for goal velocities). *Choice*, tuned so
    /// that most initial samples still hit the ball while the returns spread over
    /// decimetres on the table: of 300 seeded samples all hit, 96 % land on the opponent's
    /// half, and the landings spread with σ ≈ 14 cm in x and 12 cm in y. Twice these
    /// deviations already miss 8 % and violate joint limits in 6 %.
    fn initial_std(&self) -> Vec<f64> {
        let c = &self.config;
        (0..2 * DOF)
            .map(|i| match (i < DOF, i % DOF < 3) {
                (true, true) => c.base_goal_std,
                (true, false) => c.arm_goal_std,
                (false, true) => c.base_goal_velocity_std,
                (false, false) => c.arm_goal_velocity_std,
            })
            .collect()
    }

    fn rollout(&self, theta: &[f64], seed: u64) -> Result<Rollout, TaskError> {
        self.run(theta, seed, false).map(|(r, _)| r)
    }

    fn rollout_with_trace(
        &self,
        theta: &[f64],
        seed: u64,
    ) -> Result<(Rollout, Self::Trace), TaskError> {
        self.run(theta, seed, true)
    }
}
