//! The landing reward of table tennis: how a return's reward falls with its distance d
//! from the target.
//!
//! The thesis says only that the reward is "inversely proportional" to d. Two readings
//! are offered ([`RewardShape`]):
//!
//! - **offset** (the default): `max_reward · c/(d + c)` with c = `reward_offset`. It falls
//!   from the target on; c = 0.05 m gives `TASKS-SPEC.md`'s `min(1/(d + 0.05), 20)`, whose
//!   slope at the target is −max_reward/c (−400 per metre);
//! - **capped**: `max_reward · min(1, c/d)` with c = `reward_cap_radius`: flat
//!   (max_reward) within c of the target, then 1/d. Landings spread within the radius
//!   cost no reward, which leaves room for spreads between millimetres and the whole
//!   half.
//!
//! Both are continuous in d, equal max_reward at d = 0 and fall like 1/d far away.
//!
//! ```
//! use empowered_tasks::table_tennis::RewardShape;
//! // Offset c = 0.05 m: half the reward at 5 cm.
//! assert!((RewardShape::Offset.reward(0.05, 20.0, 0.05) - 10.0).abs() < 1e-12);
//! // Capped c = 0.1 m: the full reward within 10 cm, half of it at 20 cm.
//! assert_eq!(RewardShape::Capped.reward(0.05, 20.0, 0.1), 20.0);
//! assert!((RewardShape::Capped.reward(0.2, 20.0, 0.1) - 10.0).abs() < 1e-12);
//! ```

use serde::{Deserialize, Serialize};

/// How the reward of a return on the opponent's half falls with its distance d from the
/// target (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardShape {
    /// `max_reward · c/(d + c)`, c = `reward_offset`.
    #[default]
    Offset,
    /// `max_reward · min(1, c/d)`, c = `reward_cap_radius`.
    Capped,
}

impl RewardShape {
    /// The reward at distance `d` ≥ 0 with the shape's length `c` > 0 (the offset or the
    /// cap radius).
    ///
    /// ```
    /// use empowered_tasks::table_tennis::RewardShape;
    /// assert_eq!(RewardShape::Capped.reward(0.0, 20.0, 0.1), 20.0);
    /// assert_eq!(RewardShape::Offset.reward(0.0, 20.0, 0.05), 20.0);
    /// ```
    pub fn reward(self, d: f64, max_reward: f64, c: f64) -> f64 {
        match self {
            RewardShape::Offset => max_reward * c / (d + c),
            // min(1, c/d) without dividing by d = 0.
            RewardShape::Capped if d <= c => max_reward,
            RewardShape::Capped => max_reward * c / d,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const C: f64 = 0.1;

    #[test]
    fn capped_values_at_zero_inside_at_and_beyond_the_radius() {
        let r = |d| RewardShape::Capped.reward(d, 20.0, C);
        assert_eq!(r(0.0), 20.0);
        assert_eq!(r(0.03), 20.0);
        assert_eq!(r(C), 20.0);
        assert!((r(0.2) - 10.0).abs() < 1e-12);
        assert!((r(0.4) - 5.0).abs() < 1e-12);
        assert!((r(1.6) - 1.25).abs() < 1e-12);
    }

    #[test]
    fn capped_is_continuous_at_the_radius_and_non_increasing() {
        let r = |d| RewardShape::Capped.reward(d, 20.0, C);
        for h in [1e-3, 1e-6, 1e-9] {
            assert!((r(C + h) - 20.0).abs() <= 20.0 * h / C + 1e-12, "{h}");
            assert_eq!(r(C - h), 20.0);
        }
        let grid: Vec<f64> = (0..=400).map(|i| i as f64 * 0.005).collect();
        for w in grid.windows(2) {
            assert!(r(w[1]) <= r(w[0]));
        }
    }

    #[test]
    fn offset_is_the_reward_it_always_was() {
        for d in [0.0, 0.01, 0.05, 0.3, 1.5] {
            let expected = 20.0 * 0.05 / (d + 0.05);
            assert_eq!(RewardShape::Offset.reward(d, 20.0, 0.05), expected);
            // TASKS-SPEC.md's min(1/(d + 0.05), 20).
            assert!((expected - (1.0 / (d + 0.05)).min(20.0)).abs() < 1e-12);
        }
    }
}
