//! The four-goal planar arm: a kinematic arm of 10 links whose end effector should reach
//! any of four goals, a task with four distinct solutions (the "planar robot, 4 goals"
//! target of Arenz et al.'s VIPS line, here as a policy-search task).
//!
//! - **Parameters θ:** the 10 relative joint angles in radians; joint point
//!   `p_k = L·Σ_{j≤k} (cos Φ_j, sin Φ_j)` with `Φ_j = θ_1 + … + θ_j`, so θ = 0 lays the
//!   arm along the x axis with the end effector at (10, 0).
//! - **Goals:** (7, 0), (0, 7), (−7, 0), (0, −7).
//! - **Reward:** `R = −d²/s²`, d the end effector's distance to the nearest goal and
//!   s = `reward_scale` (1 link length by default): R = −1 one link length from a goal,
//!   −0.25 at the coverage radius 0.5 of the mixture reproduction, 0 on a goal.
//! - **Outcome:** the end-effector position; the declared region is the square
//!   `[−nL, nL]²`, which holds every reachable position.
//! - **Initial search distribution:** θ ~ N(0, diag(σ₁², σ², …)) with σ₁ = 1 rad on the
//!   base joint (the arm sweeps about ±57° around the x axis) and σ = 0.2 rad on the
//!   others: the goal (7, 0) is near the start, (0, ±7) about 1.6 σ₁ away in the base
//!   angle, (−7, 0) about 3 σ₁.
//! - **Determinism:** no noise; `seed` is ignored.
//!
//! ```
//! use empowered_tasks::four_goal_arm::{FourGoalArm, FourGoalArmConfig};
//! use empowered_tasks::Task;
//! let arm = FourGoalArm::new(FourGoalArmConfig::default())?;
//! let straight = arm.rollout(&[0.0; 10], 0)?;
//! assert_eq!(straight.outcome, vec![10.0, 0.0]);
//! assert!((straight.reward + 9.0).abs() < 1e-12); // 3 link lengths from (7, 0)
//! # Ok::<(), empowered_tasks::TaskError>(())
//! ```

use serde::{Deserialize, Serialize};

use crate::reaching::MAX_LINKS;
use crate::task::{check_theta, OutcomeRegion, Rollout, Task, TaskError};

/// Configuration of the four-goal arm; [`FourGoalArm::new`] validates it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FourGoalArmConfig {
    /// Number of links (10).
    pub n_links: usize,
    /// Length of every link (1).
    pub link_length: f64,
    /// The goals ((7, 0), (0, 7), (−7, 0), (0, −7)).
    pub goals: Vec<[f64; 2]>,
    /// The distance s of R = −d²/s² (1).
    pub reward_scale: f64,
    /// Initial std of the base joint in radians (1).
    pub initial_base_std: f64,
    /// Initial std of every other joint in radians (0.2).
    pub initial_joint_std: f64,
}

impl Default for FourGoalArmConfig {
    fn default() -> Self {
        FourGoalArmConfig {
            n_links: 10,
            link_length: 1.0,
            goals: vec![[7.0, 0.0], [0.0, 7.0], [-7.0, 0.0], [0.0, -7.0]],
            reward_scale: 1.0,
            initial_base_std: 1.0,
            initial_joint_std: 0.2,
        }
    }
}

/// The four-goal arm ([module docs](self)).
#[derive(Debug, Clone, PartialEq)]
pub struct FourGoalArm {
    config: FourGoalArmConfig,
}

/// What [`Task::rollout_with_trace`] records: the posture and the nearest goal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FourGoalArmTrace {
    /// The base (0, 0) and every joint point; the last is the end effector.
    pub joint_positions: Vec<[f64; 2]>,
    /// The index of the nearest goal.
    pub nearest_goal: usize,
    /// The distance to it.
    pub distance: f64,
}

impl FourGoalArm {
    /// Validates the configuration.
    pub fn new(config: FourGoalArmConfig) -> Result<Self, TaskError> {
        let bad = |m: String| Err(TaskError::InvalidConfig(m));
        if config.n_links == 0 || config.n_links > MAX_LINKS {
            return bad(format!(
                "n_links must be between 1 and {MAX_LINKS}, got {}",
                config.n_links
            ));
        }
        for (name, v) in [
            ("link_length", config.link_length),
            ("reward_scale", config.reward_scale),
            ("initial_base_std", config.initial_base_std),
            ("initial_joint_std", config.initial_joint_std),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be a finite positive number, got {v}"));
            }
        }
        if config.goals.is_empty() {
            return bad("goals: at least one goal".into());
        }
        if let Some(g) = config
            .goals
            .iter()
            .find(|g| !(g[0].is_finite() && g[1].is_finite()))
        {
            return bad(format!("goals must be finite, got {g:?}"));
        }
        Ok(FourGoalArm { config })
    }

    /// The configuration.
    pub fn config(&self) -> &FourGoalArmConfig {
        &self.config
    }

    /// The goals.
    pub fn goals(&self) -> &[[f64; 2]] {
        &self.config.goals
    }

    /// The base and every joint point of the posture θ.
    pub fn joint_positions(&self, theta: &[f64]) -> Vec<[f64; 2]> {
        let mut pts = Vec::with_capacity(theta.len() + 1);
        let (mut x, mut y, mut phi) = (0.0, 0.0, 0.0);
        pts.push([x, y]);
        for t in theta {
            phi += t;
            x += self.config.link_length * phi.cos();
            y += self.config.link_length * phi.sin();
            pts.push([x, y]);
        }
        pts
    }

    /// The nearest goal to a point and the distance to it.
    pub fn nearest_goal(&self, p: [f64; 2]) -> (usize, f64) {
        let mut best = (0, f64::INFINITY);
        for (k, g) in self.config.goals.iter().enumerate() {
            let d = (p[0] - g[0]).hypot(p[1] - g[1]);
            if d < best.1 {
                best = (k, d);
            }
        }
        best
    }
}

impl Task for FourGoalArm {
    type Trace = FourGoalArmTrace;

    fn name(&self) -> &str {
        "four-goal-arm"
    }
    fn parameter_dim(&self) -> usize {
        self.config.n_links
    }
    fn outcome_dim(&self) -> usize {
        2
    }
    fn outcome_region(&self) -> OutcomeRegion {
        let r = self.config.n_links as f64 * self.config.link_length;
        OutcomeRegion {
            lower: vec![-r, -r],
            upper: vec![r, r],
        }
    }
    fn initial_mean(&self) -> Vec<f64> {
        vec![0.0; self.config.n_links]
    }
    fn initial_std(&self) -> Vec<f64> {
        let mut s = vec![self.config.initial_joint_std; self.config.n_links];
        s[0] = self.config.initial_base_std;
        s
    }
    fn rollout(&self, theta: &[f64], seed: u64) -> Result<Rollout, TaskError> {
        self.rollout_with_trace(theta, seed).map(|(r, _)| r)
    }
    fn rollout_with_trace(
        &self,
        theta: &[f64],
        _seed: u64,
    ) -> Result<(Rollout, FourGoalArmTrace), TaskError> {
        check_theta(self.name(), self.config.n_links, theta)?;
        let joint_positions = self.joint_positions(theta);
        let tip = *joint_positions.last().expect("the base is always there");
        let (nearest_goal, distance) = self.nearest_goal(tip);
        let rollout = Rollout {
            reward: -(distance / self.config.reward_scale).powi(2),
            outcome: tip.to_vec(),
            failure: None,
        };
        Ok((
            rollout,
            FourGoalArmTrace {
                joint_positions,
                nearest_goal,
                distance,
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_goal_is_reachable_with_reward_zero() {
        let arm = FourGoalArm::new(FourGoalArmConfig::default()).unwrap();
        // Base angle toward the goal, then bend every joint by b so the chord is 7.
        for (k, goal) in arm.goals().to_vec().iter().enumerate() {
            let base = goal[1].atan2(goal[0]);
            // Links at angles base − 4.5b … base + 4.5b: tip distance Σ cos((j − 4.5) b).
            let reach = |b: f64| (0..10).map(|j| ((j as f64 - 4.5) * b).cos()).sum::<f64>();
            let (mut lo, mut hi) = (0.0, 0.6);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if reach(mid) > 7.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let b = 0.5 * (lo + hi);
            let mut theta = vec![b; 10];
            theta[0] = base - 4.5 * b;
            let (r, tr) = arm.rollout_with_trace(&theta, 0).unwrap();
            assert_eq!(tr.nearest_goal, k);
            assert!(r.reward > -1e-18, "goal {k}: {}", r.reward);
        }
    }

    #[test]
    fn bad_input_is_refused() {
        let arm = FourGoalArm::new(FourGoalArmConfig::default()).unwrap();
        assert!(arm.rollout(&[0.0; 9], 0).is_err());
        assert!(arm.rollout(&[f64::NAN; 10], 0).is_err());
        for c in [
            FourGoalArmConfig {
                n_links: 0,
                ..Default::default()
            },
            FourGoalArmConfig {
                reward_scale: 0.0,
                ..Default::default()
            },
            FourGoalArmConfig {
                goals: vec![],
                ..Default::default()
            },
        ] {
            assert!(FourGoalArm::new(c).is_err());
        }
    }

    #[test]
    fn the_region_holds_every_posture() {
        let arm = FourGoalArm::new(FourGoalArmConfig::default()).unwrap();
        let reg = arm.outcome_region();
        for i in 0..200 {
            let theta: Vec<f64> = (0..10)
                .map(|j| ((i * 10 + j) as f64 * 0.77).sin() * 3.0)
                .collect();
            let o = arm.rollout(&theta, 0).unwrap().outcome;
            assert!(o.iter().zip(&reg.lower).all(|(v, l)| v >= l));
            assert!(o.iter().zip(&reg.upper).all(|(v, u)| v <= u));
        }
    }
}
