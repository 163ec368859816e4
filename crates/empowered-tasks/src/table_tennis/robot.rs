//! The 9-DoF robot: three prismatic base joints and a Barrett-WAM-like 6-DoF arm hanging
//! upside down from the base, with a racket 0.30 m beyond the wrist.
//!
//! The kinematics are written here by hand: the `k` crate would do, but it has nalgebra
//! 0.30 in its public API while this workspace uses nalgebra 0.35.
//!
//! Joint order: `q[0..3]` are the base's x, y, z offsets (metres) from the base placement,
//! `q[3..9]` are the WAM's joints J1 to J6 (radians; J7 is frozen at zero). The arm follows
//! the WAM's Denavit–Hartenberg table (standard convention, `T = Rz(θ)·Tz(d)·Tx(a)·Rx(α)`):
//!
//! | joint | a | α | d |
//! |---|---|---|---|
//! | J1 | 0 | −π/2 | 0 |
//! | J2 | 0 | π/2 | 0 |
//! | J3 | 0.045 | −π/2 | 0.55 |
//! | J4 | −0.045 | π/2 | 0 |
//! | J5 | 0 | −π/2 | 0.30 |
//! | J6 | 0 | π/2 | 0 |
//!
//! The arm's frame 0 sits 0.346 m (the shoulder) along the base's z axis, and the base is
//! mounted upside down (rotated by π about the world x axis), so at q = 0 the arm hangs
//! straight down. The racket's centre lies 0.30 m along the z axis of frame 6, and its
//! normal is that frame's x axis (*choice*; the racket is two-sided).
//!
//! ```
//! use empowered_tasks::table_tennis::robot::{IkTarget, Robot, RobotConfig};
//!
//! let robot = Robot::new(RobotConfig::default()).unwrap();
//! let q = robot.config().rest_posture;
//! let pose = robot.racket_pose(&q);
//! // Ask IK for the racket 5 cm to the side of the rest pose.
//! let target = IkTarget::pose([pose.centre.x + 0.05, pose.centre.y, pose.centre.z], pose.normal.into());
//! let solution = robot.inverse_kinematics(&target, &q).unwrap();
//! let reached = robot.racket_pose(&solution.q).centre;
//! assert!((reached.x - pose.centre.x - 0.05).abs() < 1e-6);
//! ```

use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::physics::RacketState;
use crate::task::TaskError;

/// Number of joints.
pub const DOF: usize = 9;

/// A joint vector: base x, y, z (m), then J1 to J6 (rad).
pub type Joints = [f64; DOF];

/// Geometry and limits of the robot. Defaults from the spec (SL, MuJoCo WAM model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Where the base hangs when the prismatic joints are at zero.
    pub base_position: [f64; 3],
    /// Base mount to shoulder (J1/J2 axes), along the base's z axis.
    pub shoulder: f64,
    /// Upper arm length (DH d3).
    pub upper_arm: f64,
    /// Elbow offset (DH a3 = −a4).
    pub elbow_offset: f64,
    /// Forearm length (DH d5).
    pub forearm: f64,
    /// Wrist to racket centre.
    pub racket_length: f64,
    /// Lower joint limits.
    pub lower: Joints,
    /// Upper joint limits.
    pub upper: Joints,
    /// The rest posture the player's strokes start from and return to (*choice*: elbow
    /// bent, the racket hanging beside and below the base at about (0.21, −2.52, −0.29),
    /// out of the incoming ball's path).
    pub rest_posture: Joints,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            base_position: [0.0, -2.52, 0.90],
            shoulder: 0.346,
            upper_arm: 0.55,
            elbow_offset: 0.045,
            forearm: 0.30,
            racket_length: 0.30,
            lower: [-0.3, -0.3, -0.3, -2.6, -2.0, -2.8, -0.9, -4.8, -1.6],
            upper: [0.3, 0.3, 0.3, 2.6, 2.0, 2.8, 3.1, 1.3, 1.6],
            rest_posture: [0.0, 0.0, 0.0, 0.0, -0.6, 0.0, 1.6, -1.5, 0.0],
        }
    }
}

/// The racket's pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RacketPose {
    /// Centre of the disc.
    pub centre: Vector3<f64>,
    /// Unit normal of the disc.
    pub normal: Vector3<f64>,
}

/// A full forward-kinematics evaluation: every joint's origin and axis in the world.
#[derive(Debug, Clone, PartialEq)]
pub struct Kinematics {
    /// Origin of each joint's axis (the base joints all start at the base mount).
    pub origins: [Vector3<f64>; DOF],
    /// Unit axis of each joint (translation axis for the prismatic ones).
    pub axes: [Vector3<f64>; DOF],
    /// The base mount point.
    pub base: Vector3<f64>,
    /// The elbow (end of the upper arm, before the offset).
    pub elbow: Vector3<f64>,
    /// The wrist centre.
    pub wrist: Vector3<f64>,
    /// The racket.
    pub racket: RacketPose,
}

/// What inverse kinematics should achieve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IkTarget {
    /// Racket centre.
    pub position: [f64; 3],
    /// Racket normal (normalised internally), if it matters.
    pub normal: Option<[f64; 3]>,
    /// Accept the opposite normal too (the racket has two faces).
    pub two_sided: bool,
    /// Velocity of the racket centre, if it matters; the joint velocities are then the
    /// minimum-norm solution.
    pub velocity: Option<[f64; 3]>,
}

impl IkTarget {
    /// A position and a (one-sided) normal, no velocity.
    pub fn pose(position: [f64; 3], normal: [f64; 3]) -> Self {
        Self {
            position,
            normal: Some(normal),
            two_sided: false,
            velocity: None,
        }
    }
}

/// Result of inverse kinematics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IkSolution {
    /// Joint positions (within the limits).
    pub q: Joints,
    /// Joint velocities (zero when no velocity was asked for).
    pub qd: Joints,
    /// Remaining position error in metres.
    pub position_error: f64,
    /// Remaining normal error (norm of the difference of unit vectors).
    pub normal_error: f64,
}

/// Why inverse kinematics failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IkError {
    /// The target is NaN, infinite, or asks for a zero normal.
    #[error("the IK target is not valid ({0}); give finite numbers and a non-zero normal")]
    InvalidTarget(String),
    /// No posture within the joint limits reaches the target.
    #[error(
        "the racket pose is unreachable within the joint limits: best position error {position_error:.4} m, \
         normal error {normal_error:.4}; move the target closer to the robot"
    )]
    Unreachable {
        /// Best position error found.
        position_error: f64,
        /// Best normal error found.
        normal_error: f64,
    },
    /// The posture is reached but the arm cannot produce the requested racket velocity there.
    #[error(
        "the racket velocity is not achievable at the hitting posture (residual {residual:.4} m/s)"
    )]
    VelocityUnreachable {
        /// Norm of J·q̇ − v.
        residual: f64,
    },
}

/// Tolerances of the IK: reached means within these.
const IK_POSITION_TOL: f64 = 1e-6;
const IK_NORMAL_TOL: f64 = 1e-6;
const IK_ITERATIONS: usize = 300;
/// Cost weights of the joints in the IK's least-squares problems: moving the heavy base
/// by 1 m costs as much as turning an arm joint by √10 rad. Without it the minimum-norm
/// solutions lean on the base (its Jacobian columns are unit vectors, longer than most
/// lever arms) and drive it into its ±0.3 m limits.
const JOINT_WEIGHTS: Joints = [10.0, 10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
/// Gain of the secondary IK task that pulls the posture towards the rest posture inside
/// the null space of the racket constraints (keeps strokes short and away from limits).
const IK_POSTURE_GAIN: f64 = 0.1;

/// The robot: a validated [`RobotConfig`].
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    config: RobotConfig,
    base_rotation: Matrix3<f64>,
    /// DH (a, sin α, cos α, d) per arm joint; α = ±π/2 exactly, so sin α = ±1, cos α = 0.
    dh: [(f64, f64, f64, f64); 6],
}

impl Robot {
    /// Validates the configuration.
    pub fn new(config: RobotConfig) -> Result<Self, TaskError> {
        let lengths = [
            config.shoulder,
            config.upper_arm,
            config.elbow_offset,
            config.forearm,
            config.racket_length,
        ];
        let all = config
            .base_position
            .iter()
            .chain(&lengths)
            .chain(&config.lower)
            .chain(&config.upper)
            .chain(&config.rest_posture);
        if all.clone().any(|v| !v.is_finite()) {
            return Err(TaskError::InvalidConfig(
                "robot: every number must be finite".into(),
            ));
        }
        if lengths.iter().any(|&l| l < 0.0) {
            return Err(TaskError::InvalidConfig(
                "robot: link lengths must not be negative".into(),
            ));
        }
        for i in 0..DOF {
            if config.lower[i] > config.upper[i] {
                return Err(TaskError::InvalidConfig(format!(
                    "robot: joint {i} has lower limit {} above its upper limit {}",
                    config.lower[i], config.upper[i]
                )));
            }
            if config.rest_posture[i] < config.lower[i] || config.rest_posture[i] > config.upper[i]
            {
                return Err(TaskError::InvalidConfig(format!(
                    "robot: rest posture joint {i} = {} is outside its limits [{}, {}]",
                    config.rest_posture[i], config.lower[i], config.upper[i]
                )));
            }
        }
        let dh = [
            (0.0, -1.0, 0.0, 0.0),
            (0.0, 1.0, 0.0, 0.0),
            (config.elbow_offset, -1.0, 0.0, config.upper_arm),
            (-config.elbow_offset, 1.0, 0.0, 0.0),
            (0.0, -1.0, 0.0, config.forearm),
            (0.0, 1.0, 0.0, 0.0),
        ];
        // Upside down: rotated by π about the world x axis.
        let base_rotation = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        Ok(Self {
            config,
            base_rotation,
            dh,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// True if every joint is within its limits.
    pub fn within_limits(&self, q: &Joints) -> bool {
        (0..DOF).all(|i| q[i] >= self.config.lower[i] && q[i] <= self.config.upper[i])
    }

    /// `q` clamped into the joint limits.
    pub fn clamp(&self, q: &Joints) -> Joints {
        std::array::from_fn(|i| q[i].clamp(self.config.lower[i], self.config.upper[i]))
    }

    /// Forward kinematics: all joint frames and the racket pose.
    pub fn forward(&self, q: &Joints) -> Kinematics {
        let c = &self.config;
        let base = Vector3::new(
            c.base_position[0] + q[0],
            c.base_position[1] + q[1],
            c.base_position[2] + q[2],
        );
        let mut origins = [Vector3::zeros(); DOF];
        let mut axes = [Vector3::zeros(); DOF];
        for (i, axis) in axes.iter_mut().take(3).enumerate() {
            origins[i] = base;
            axis[i] = 1.0;
        }
        let mut rot = self.base_rotation;
        let mut pos = base + rot.column(2) * c.shoulder;
        let mut elbow = pos;
        for (j, &(a, sa, ca, d)) in self.dh.iter().enumerate() {
            // Joint j rotates about the current z axis through the current origin.
            origins[3 + j] = pos;
            axes[3 + j] = rot.column(2).into_owned();
            let (st, ct) = q[3 + j].sin_cos();
            // Rz(θ)·Tz(d)·Tx(a)·Rx(α) in the current frame.
            let local = Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca);
            let offset = Vector3::new(a * ct, a * st, d);
            if j == 2 {
                elbow = pos + rot * Vector3::new(0.0, 0.0, d);
            }
            pos += rot * offset;
            rot *= local;
        }
        let wrist = pos;
        let racket = RacketPose {
            centre: pos + rot.column(2) * c.racket_length,
            normal: rot.column(0).into_owned(),
        };
        Kinematics {
            origins,
            axes,
            base,
            elbow,
            wrist,
            racket,
        }
    }

    /// The shoulder (where the J1 and J2 axes meet), cheaply, without full kinematics.
    pub fn shoulder(&self, q: &Joints) -> Vector3<f64> {
        let c = &self.config;
        let base = Vector3::new(
            c.base_position[0] + q[0],
            c.base_position[1] + q[1],
            c.base_position[2] + q[2],
        );
        base + self.base_rotation.column(2) * c.shoulder
    }

    /// An upper bound on the distance from the shoulder to the racket centre in any posture
    /// (the sum of the link lengths from the shoulder on).
    pub fn reach(&self) -> f64 {
        let c = &self.config;
        c.upper_arm + 2.0 * c.elbow_offset + c.forearm + c.racket_length
    }

    /// Upper bounds, valid in every posture, on how far the racket centre moves per unit of
    /// each joint's motion (metres per metre or per radian): 1 for the base joints, and
    /// for an arm joint the length of the chain from its axis to the racket centre.
    ///
    /// Moving from posture `a` to `b` moves the racket centre by at most
    /// `Σ_i |b_i − a_i|·lever_arms()[i]`, which lets an episode bound the racket's travel
    /// without forward kinematics.
    ///
    /// ```
    /// use empowered_tasks::table_tennis::robot::{Robot, RobotConfig};
    ///
    /// let robot = Robot::new(RobotConfig::default()).unwrap();
    /// let a = robot.config().rest_posture;
    /// let mut b = a;
    /// b[4] += 0.01; // J2 by 10 mrad
    /// let moved = (robot.racket_pose(&b).centre - robot.racket_pose(&a).centre).norm();
    /// assert!(moved <= 0.01 * robot.lever_arms()[4]);
    /// ```
    pub fn lever_arms(&self) -> Joints {
        let c = &self.config;
        // J1 to J3 turn about axes through the shoulder; J4 sits at the elbow offset, J5
        // one offset further, J6 at the wrist.
        let to_wrist = [
            self.reach() - c.racket_length,
            self.reach() - c.racket_length,
            self.reach() - c.racket_length,
            c.elbow_offset + c.forearm,
            c.forearm,
            0.0,
        ];
        std::array::from_fn(|i| {
            if i < 3 {
                1.0
            } else {
                to_wrist[i - 3] + c.racket_length
            }
        })
    }

    /// Racket centre and normal.
    pub fn racket_pose(&self, q: &Joints) -> RacketPose {
        self.forward(q).racket
    }

    /// The racket's full rigid-body state for joint positions and velocities.
    pub fn racket_state(&self, q: &Joints, qd: &Joints) -> RacketState {
        let k = self.forward(q);
        let mut velocity = Vector3::zeros();
        let mut angular_velocity = Vector3::zeros();
        for (i, (axis, origin)) in k.axes.iter().zip(&k.origins).enumerate() {
            if i < 3 {
                velocity += axis * qd[i];
            } else {
                velocity += axis.cross(&(k.racket.centre - origin)) * qd[i];
                angular_velocity += axis * qd[i];
            }
        }
        RacketState {
            centre: k.racket.centre,
            normal: k.racket.normal,
            velocity,
            angular_velocity,
        }
    }

    /// Points along the arm for drawing it: base mount, shoulder, elbow, elbow offset,
    /// wrist, racket centre.
    pub fn link_positions(&self, q: &Joints) -> Vec<[f64; 3]> {
        let k = self.forward(q);
        [
            k.base,
            k.origins[3],
            k.elbow,
            k.origins[6],
            k.wrist,
            k.racket.centre,
        ]
        .iter()
        .map(|p| [p.x, p.y, p.z])
        .collect()
    }

    /// The 3×9 Jacobian of the racket centre.
    pub fn position_jacobian(&self, q: &Joints) -> SMatrix<f64, 3, DOF> {
        Self::jacobians(&self.forward(q)).0
    }

    /// The 3×9 Jacobian of the racket normal (d n/dt = J_n·q̇).
    pub fn normal_jacobian(&self, q: &Joints) -> SMatrix<f64, 3, DOF> {
        Self::jacobians(&self.forward(q)).1
    }

    fn jacobians(k: &Kinematics) -> (SMatrix<f64, 3, DOF>, SMatrix<f64, 3, DOF>) {
        let mut jp = SMatrix::<f64, 3, DOF>::zeros();
        let mut jn = SMatrix::<f64, 3, DOF>::zeros();
        for i in 0..DOF {
            if i < 3 {
                jp.set_column(i, &k.axes[i]);
            } else {
                jp.set_column(i, &k.axes[i].cross(&(k.racket.centre - k.origins[i])));
                jn.set_column(i, &k.axes[i].cross(&k.racket.normal));
            }
        }
        (jp, jn)
    }

    /// Damped-least-squares inverse kinematics on the racket position, normal and velocity.
    ///
    /// Starts from `q0` and, if that does not converge, from a few deterministic restarts
    /// (the rest posture, and `q0` perturbed towards the middle of the limits). Joint limits
    /// are enforced by projecting each iterate. Returns [`IkError::Unreachable`] when no
    /// start reaches the target within 1e-6 m and 1e-6 in the normal.
    pub fn inverse_kinematics(
        &self,
        target: &IkTarget,
        q0: &Joints,
    ) -> Result<IkSolution, IkError> {
        let p_t = Vector3::from(target.position);
        if !p_t.iter().all(|v| v.is_finite()) || !q0.iter().all(|v| v.is_finite()) {
            return Err(IkError::InvalidTarget(
                "non-finite position or start posture".into(),
            ));
        }
        let n_t = match target.normal {
            Some(n) => {
                let n = Vector3::from(n);
                let norm = n.norm();
                if !(norm.is_finite() && norm > 1e-9) {
                    return Err(IkError::InvalidTarget(format!("normal {n:?}")));
                }
                Some(n / norm)
            }
            None => None,
        };
        let mut best = (f64::INFINITY, f64::INFINITY, *q0);
        let mid: Joints =
            std::array::from_fn(|i| 0.5 * (self.config.lower[i] + self.config.upper[i]));
        let starts: [Joints; 4] = [
            *q0,
            self.config.rest_posture,
            std::array::from_fn(|i| 0.7 * q0[i] + 0.3 * mid[i]),
            std::array::from_fn(|i| 0.4 * q0[i] + 0.6 * mid[i]),
        ];
        for start in starts {
            let (q, pe, ne) =
                self.solve_pose(&p_t, n_t.as_ref(), target.two_sided, &self.clamp(&start));
            if pe <= IK_POSITION_TOL && ne <= IK_NORMAL_TOL {
                let qd = match target.velocity {
                    Some(v) => self.joint_velocity(&q, &Vector3::from(v))?,
                    None => [0.0; DOF],
                };
                return Ok(IkSolution {
                    q,
                    qd,
                    position_error: pe,
                    normal_error: ne,
                });
            }
            if pe + ne < best.0 + best.1 {
                best = (pe, ne, q);
            }
        }
        Err(IkError::Unreachable {
            position_error: best.0,
            normal_error: best.1,
        })
    }

    /// The weighted minimum-norm joint velocity that moves the racket centre at `v` in
    /// posture `q` (base joints weighted 10:1 against the arm's, see the module docs).
    pub fn joint_velocity(&self, q: &Joints, v: &Vector3<f64>) -> Result<Joints, IkError> {
        if !v.iter().all(|x| x.is_finite()) {
            return Err(IkError::InvalidTarget(format!("velocity {v:?}")));
        }
        let jp = self.position_jacobian(q);
        let jw = Self::weighted(&jp);
        let a = jp * jw.transpose() + Matrix3::identity() * 1e-10;
        let y = a
            .cholesky()
            .map(|c| c.solve(v))
            .ok_or(IkError::VelocityUnreachable { residual: v.norm() })?;
        let qd = jw.transpose() * y;
        let residual = (jp * qd - v).norm();
        if residual > 1e-6 * (1.0 + v.norm()) {
            return Err(IkError::VelocityUnreachable { residual });
        }
        Ok(std::array::from_fn(|i| qd[i]))
    }

    /// `J·W⁻¹`: the Jacobian with each column divided by its joint's weight.
    fn weighted<const R: usize>(j: &SMatrix<f64, R, DOF>) -> SMatrix<f64, R, DOF> {
        let mut jw = *j;
        for (i, w) in JOINT_WEIGHTS.iter().enumerate() {
            jw.column_mut(i).unscale_mut(*w);
        }
        jw
    }

    /// DLS iterations from one start; returns the final posture and its errors.
    fn solve_pose(
        &self,
        p_t: &Vector3<f64>,
        n_t: Option<&Vector3<f64>>,
        two_sided: bool,
        start: &Joints,
    ) -> (Joints, f64, f64) {
        let mut q = *start;
        let mut n_goal = n_t.copied();
        if let (Some(n), true) = (n_goal.as_mut(), two_sided) {
            if self.racket_pose(&q).normal.dot(n) < 0.0 {
                *n = -*n;
            }
        }
        let (mut pe, mut ne) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..IK_ITERATIONS {
            let k = self.forward(&q);
            let (jp, jn) = Self::jacobians(&k);
            let e_p = p_t - k.racket.centre;
            let e_n = n_goal.map_or(Vector3::zeros(), |n| n - k.racket.normal);
            pe = e_p.norm();
            ne = e_n.norm();
            if pe <= IK_POSITION_TOL && ne <= IK_NORMAL_TOL {
                break;
            }
            let mut j = SMatrix::<f64, 6, DOF>::zeros();
            j.fixed_view_mut::<3, DOF>(0, 0).copy_from(&jp);
            if n_goal.is_some() {
                // Weight the normal like a position error of 0.3 m per unit (a racket length).
                j.fixed_view_mut::<3, DOF>(3, 0).copy_from(&(jn * 0.3));
            }
            let e = Vector6::new(e_p.x, e_p.y, e_p.z, 0.3 * e_n.x, 0.3 * e_n.y, 0.3 * e_n.z);
            // Small damping near convergence, more when far: the step stays bounded near
            // singular postures.
            let lambda2 = (0.01 * e.norm()).powi(2) + 1e-8;
            let jw = Self::weighted(&j);
            let a: Matrix6<f64> = j * jw.transpose() + Matrix6::identity() * lambda2;
            let Some(chol) = a.cholesky() else { break };
            // Secondary task: drift towards the rest posture, projected so that it does not
            // disturb the racket constraints (to first order).
            let rest = &self.config.rest_posture;
            let dq0 = SMatrix::<f64, DOF, 1>::from_fn(|i, _| IK_POSTURE_GAIN * (rest[i] - q[i]));
            let dq = jw.transpose() * chol.solve(&(e - j * dq0)) + dq0;
            let scale = (0.5 / dq.amax()).min(1.0); // at most 0.5 rad (or m) per iteration
            let next: Joints = std::array::from_fn(|i| q[i] + scale * dq[i]);
            q = self.clamp(&next);
        }
        (q, pe, ne)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_posture_hangs_straight_down() {
        let robot = Robot::new(RobotConfig::default()).unwrap();
        let pose = robot.racket_pose(&[0.0; DOF]);
        let c = robot.config();
        let drop = c.shoulder + c.upper_arm + c.forearm + c.racket_length;
        assert!((pose.centre - Vector3::new(0.0, -2.52, 0.90 - drop)).norm() < 1e-12);
    }
}
