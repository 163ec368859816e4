//! A higher-level policy that picks one of K skills per episode and learns from a reward
//! in [0, 1] (a won point: 1, a lost one: 0), against an adversary that adapts meanwhile.
//!
//! [`Exp3S`] is EXP3.S (Auer, Cesa-Bianchi, Freund & Schapire, "The nonstochastic
//! multiarmed bandit problem", SIAM J. Comput. 32(1), 2002, section 8): exponential
//! weights over the skills with bandit feedback, uniform exploration γ, and a share α of
//! the total weight given back to every skill after each update, so that a skill that was
//! bad can become the choice again when the adversary moves. With horizon T and S switches
//! of the best skill, α = 1/T and γ = min(1, √(K(S·ln(KT) + e)/((e − 1)T))) bound the
//! expected regret against the best S-switching sequence of skills by
//! 2√(e − 1)·√(K T (S ln(KT) + e)) ([`Exp3SConfig::tuned`]). Per episode:
//!
//! - p_i = (1 − γ)·w_i/Σw + γ/K; the skill I is drawn from p;
//! - with reward x ∈ [0, 1]: x̂_I = x/p_I (unbiased), x̂_j = 0 for j ≠ I;
//! - w_i ← w_i·exp(γ·x̂_i/K) + (e·α/K)·Σ_j w_j.
//!
//! The weights are kept normalised (the update is linear in w, so this changes no p), so
//! nothing overflows: γ·x̂_i/K ≤ 1.
//!
//! [`solve_zero_sum`] computes the minimax mixed strategy of a matrix game (the row player
//! maximises), by multiplicative weights for the rows against best responses of the
//! columns (Freund & Schapire 1999), with the certified gap between the two bounds.
//!
//! ```
//! use empowered::selector::{Exp3S, Exp3SConfig};
//!
//! // Skill 1 wins 80 % of points, skill 0 20 %: the selector learns to pick skill 1.
//! let mut s = Exp3S::new(2, Exp3SConfig::tuned(2, 2000, 1), 7).unwrap();
//! let mut picks = [0usize; 2];
//! for t in 0..2000u64 {
//!     let i = s.ask();
//!     let won = (t * 7919 % 100) < if i == 1 { 80 } else { 20 };
//!     s.tell(i, if won { 1.0 } else { 0.0 }).unwrap();
//!     if t >= 1000 { picks[i] += 1; }
//! }
//! assert!(picks[1] > 3 * picks[0]);
//! ```

use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::rng::{domain, stream};
use crate::Error;

/// The largest number of skills accepted.
pub const MAX_SKILLS: usize = 100_000;

/// EXP3.S's two rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Exp3SConfig {
    /// Uniform exploration γ ∈ (0, 1].
    pub gamma: f64,
    /// Share α ≥ 0 of the total weight returned to each skill per update (0: EXP3).
    pub alpha: f64,
}

impl Exp3SConfig {
    /// The paper's tuning for `k` skills, horizon `horizon` and `switches` switches of the
    /// best skill (Auer et al. 2002, corollary 8.3): α = 1/T and
    /// γ = min(1, √(K(S·ln(KT) + e)/((e − 1)T))).
    pub fn tuned(k: usize, horizon: usize, switches: usize) -> Self {
        let (k, t, s) = (k.max(1) as f64, horizon.max(1) as f64, switches as f64);
        let e = std::f64::consts::E;
        Self {
            gamma: (k * (s * (k * t).ln() + e) / ((e - 1.0) * t))
                .sqrt()
                .min(1.0),
            alpha: 1.0 / t,
        }
    }
}

/// EXP3.S over K skills (see the module docs).
///
/// Its serde state (rates, weights, seed, episodes) resumes the same draws; a state whose
/// weights are not a probability vector is refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Exp3SState")]
pub struct Exp3S {
    config: Exp3SConfig,
    weights: Vec<f64>,
    seed: u64,
    episodes: u64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Exp3SState {
    config: Exp3SConfig,
    weights: Vec<f64>,
    seed: u64,
    episodes: u64,
}

impl TryFrom<Exp3SState> for Exp3S {
    type Error = Error;

    fn try_from(s: Exp3SState) -> Result<Self, Error> {
        let mut selector = Exp3S::new(s.weights.len(), s.config, s.seed)?;
        let total: f64 = s.weights.iter().sum();
        // Normalised after every update, so the sum is 1 up to rounding.
        if s.weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) || (total - 1.0).abs() > 1e-9 {
            return Err(Error::InvalidInput(
                "EXP3.S's weights must be finite, non-negative and sum to 1".into(),
            ));
        }
        selector.weights = s.weights;
        selector.episodes = s.episodes;
        Ok(selector)
    }
}

impl Exp3S {
    /// A selector over `k` skills, its draws from the stream of `seed`. Fails on k = 0 or
    /// above [`MAX_SKILLS`], γ outside (0, 1] or α negative or non-finite.
    pub fn new(k: usize, config: Exp3SConfig, seed: u64) -> Result<Self, Error> {
        if k == 0 || k > MAX_SKILLS {
            return Err(Error::InvalidInput(format!(
                "the selector needs between 1 and {MAX_SKILLS} skills, got {k}"
            )));
        }
        if !(config.gamma > 0.0 && config.gamma <= 1.0) {
            return Err(Error::InvalidInput(format!(
                "EXP3.S's exploration γ must lie in (0, 1], got {}",
                config.gamma
            )));
        }
        if !(config.alpha >= 0.0 && config.alpha.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "EXP3.S's share α must be a finite number ≥ 0, got {}",
                config.alpha
            )));
        }
        Ok(Self {
            config,
            weights: vec![1.0 / k as f64; k],
            seed,
            episodes: 0,
        })
    }

    /// The number of skills.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Always false: a selector has at least one skill.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The rates.
    pub fn config(&self) -> &Exp3SConfig {
        &self.config
    }

    /// Episodes told so far.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// The probabilities p with which the next skill is drawn.
    pub fn probabilities(&self) -> Vec<f64> {
        let k = self.weights.len() as f64;
        let g = self.config.gamma;
        self.weights.iter().map(|w| (1.0 - g) * w + g / k).collect()
    }

    /// Draws the skill of the next episode, from the stream (seed, episode): asking twice
    /// before a `tell` gives the same skill.
    pub fn ask(&self) -> usize {
        let p = self.probabilities();
        let u: f64 = stream(self.seed, &[domain::SELECT, self.episodes]).random();
        let mut acc = 0.0;
        for (i, pi) in p.iter().enumerate() {
            acc += pi;
            if u < acc {
                return i;
            }
        }
        p.len() - 1
    }

    /// The reward `reward ∈ [0, 1]` of skill `skill` in the episode just played.
    pub fn tell(&mut self, skill: usize, reward: f64) -> Result<(), Error> {
        if skill >= self.weights.len() {
            return Err(Error::InvalidInput(format!(
                "skill {skill} does not exist: the selector has {} skills",
                self.weights.len()
            )));
        }
        if !(0.0..=1.0).contains(&reward) {
            return Err(Error::InvalidInput(format!(
                "EXP3.S needs a reward in [0, 1] (a won point 1, a lost one 0), got {reward}"
            )));
        }
        let k = self.weights.len() as f64;
        let p = self.probabilities()[skill];
        let share = std::f64::consts::E * self.config.alpha / k;
        let gain = (self.config.gamma * reward / (p * k)).exp();
        // Σw = 1 before the update, so the share term is e·α/K for every skill.
        self.weights[skill] *= gain;
        let mut total = 0.0;
        for w in &mut self.weights {
            *w += share;
            total += *w;
        }
        for w in &mut self.weights {
            *w /= total;
        }
        self.episodes += 1;
        Ok(())
    }
}

/// The minimax solution of a zero-sum matrix game.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZeroSumSolution {
    /// The row player's mixed strategy (the averaged multiplicative weights).
    pub rows: Vec<f64>,
    /// The column player's mixed strategy (the average of its best responses).
    pub columns: Vec<f64>,
    /// min over columns of the row strategy's payoff: a lower bound on the game's value.
    pub lower: f64,
    /// max over rows against the column strategy: an upper bound on the value.
    pub upper: f64,
}

/// The minimax mixed strategy of the row player, who maximises `payoff[i][j] ∈ [0, 1]`
/// against the column player, by `iterations` rounds of multiplicative weights (step
/// √(8 ln n / T)) against best responses. `upper − lower` certifies the accuracy; it
/// shrinks as O(√(ln n / T)).
///
/// ```
/// use empowered::selector::solve_zero_sum;
/// // Matching pennies: value 1/2, both players 50/50.
/// let s = solve_zero_sum(&[vec![1.0, 0.0], vec![0.0, 1.0]], 20_000).unwrap();
/// assert!((s.rows[0] - 0.5).abs() < 0.02 && s.upper - s.lower < 0.02);
/// ```
pub fn solve_zero_sum(payoff: &[Vec<f64>], iterations: usize) -> Result<ZeroSumSolution, Error> {
    let n = payoff.len();
    let m = payoff.first().map_or(0, |r| r.len());
    if n == 0 || m == 0 || payoff.iter().any(|r| r.len() != m) {
        return Err(Error::InvalidInput(
            "the payoff matrix must be non-empty and rectangular".into(),
        ));
    }
    if payoff.iter().flatten().any(|v| !(0.0..=1.0).contains(v)) {
        return Err(Error::InvalidInput("the payoffs must lie in [0, 1]".into()));
    }
    if iterations == 0 {
        return Err(Error::InvalidInput(
            "at least one iteration is needed".into(),
        ));
    }
    let eta = (8.0 * (n as f64).ln().max(1e-12) / iterations as f64).sqrt();
    let mut logw = vec![0.0; n];
    let mut rows = vec![0.0; n];
    let mut columns = vec![0.0; m];
    for _ in 0..iterations {
        let max = logw.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = logw.iter().map(|l| (l - max).exp()).collect();
        let total: f64 = w.iter().sum();
        let x: Vec<f64> = w.iter().map(|v| v / total).collect();
        // The column player's best response to x: the column where x earns the least.
        let j = (0..m)
            .map(|j| (j, (0..n).map(|i| x[i] * payoff[i][j]).sum::<f64>()))
            .fold((0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b })
            .0;
        columns[j] += 1.0;
        for i in 0..n {
            rows[i] += x[i];
            logw[i] += eta * payoff[i][j];
        }
    }
    let t = iterations as f64;
    rows.iter_mut().for_each(|v| *v /= t);
    columns.iter_mut().for_each(|v| *v /= t);
    let lower = (0..m)
        .map(|j| (0..n).map(|i| rows[i] * payoff[i][j]).sum::<f64>())
        .fold(f64::INFINITY, f64::min);
    let upper = (0..n)
        .map(|i| (0..m).map(|j| columns[j] * payoff[i][j]).sum::<f64>())
        .fold(f64::NEG_INFINITY, f64::max);
    Ok(ZeroSumSolution {
        rows,
        columns,
        lower,
        upper,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probabilities_sum_to_one_and_keep_the_exploration_floor() {
        let mut s = Exp3S::new(
            4,
            Exp3SConfig {
                gamma: 0.2,
                alpha: 0.0,
            },
            1,
        )
        .unwrap();
        for t in 0..500 {
            let i = s.ask();
            s.tell(i, if i == 2 { 1.0 } else { (t % 2) as f64 * 0.1 })
                .unwrap();
            let p = s.probabilities();
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(p.iter().all(|v| *v >= 0.2 / 4.0 - 1e-15));
        }
        assert!(s.probabilities()[2] > 0.8);
    }

    #[test]
    fn the_share_lets_it_follow_a_switch_that_exp3_is_slow_to_follow() {
        // Skill 0 wins the first 3000 episodes, skill 1 the next 1000.
        let run = |alpha: f64| {
            let mut s = Exp3S::new(2, Exp3SConfig { gamma: 0.05, alpha }, 3).unwrap();
            let mut late = 0usize;
            for t in 0..4000 {
                let i = s.ask();
                let good = if t < 3000 { 0 } else { 1 };
                s.tell(i, if i == good { 1.0 } else { 0.0 }).unwrap();
                if t >= 3500 && i == 1 {
                    late += 1;
                }
            }
            late
        };
        let (shared, plain) = (run(1e-3), run(0.0));
        assert!(
            shared > 400,
            "EXP3.S picked the new best skill {shared} of 500 times"
        );
        assert!(shared > plain, "EXP3.S {shared} vs EXP3 {plain}");
    }

    #[test]
    fn the_same_seed_gives_the_same_draws() {
        let draws = |seed| {
            let mut s = Exp3S::new(3, Exp3SConfig::tuned(3, 100, 2), seed).unwrap();
            (0..100)
                .map(|t| {
                    let i = s.ask();
                    s.tell(i, (t % 3 == i) as u8 as f64).unwrap();
                    i
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(draws(5), draws(5));
        assert_ne!(draws(5), draws(6));
    }

    #[test]
    fn the_serde_state_resumes_the_same_draws_and_refuses_bad_weights() {
        let mut s = Exp3S::new(3, Exp3SConfig::tuned(3, 100, 2), 4).unwrap();
        for t in 0..10 {
            let i = s.ask();
            s.tell(i, (t % 2) as f64).unwrap();
        }
        let json = serde_json::to_string(&s).unwrap();
        let mut resumed: Exp3S = serde_json::from_str(&json).unwrap();
        assert_eq!(resumed, s);
        for t in 0..10 {
            let (i, j) = (s.ask(), resumed.ask());
            assert_eq!(i, j);
            s.tell(i, (t % 3 == 0) as u8 as f64).unwrap();
            resumed.tell(j, (t % 3 == 0) as u8 as f64).unwrap();
        }
        let bad = json.replacen("\"weights\":[", "\"weights\":[2.0,", 1);
        assert!(serde_json::from_str::<Exp3S>(&bad).is_err());
    }

    #[test]
    fn bad_input_is_refused() {
        let c = Exp3SConfig::tuned(2, 10, 1);
        assert!(Exp3S::new(0, c, 0).is_err());
        assert!(Exp3S::new(2, Exp3SConfig { gamma: 0.0, ..c }, 0).is_err());
        assert!(Exp3S::new(2, Exp3SConfig { alpha: -1.0, ..c }, 0).is_err());
        let mut s = Exp3S::new(2, c, 0).unwrap();
        assert!(s.tell(2, 1.0).is_err());
        assert!(s.tell(0, 1.5).is_err());
        assert!(s.tell(0, f64::NAN).is_err());
        assert!(solve_zero_sum(&[], 10).is_err());
        assert!(solve_zero_sum(&[vec![0.5], vec![0.5, 0.5]], 10).is_err());
        assert!(solve_zero_sum(&[vec![2.0]], 10).is_err());
    }

    #[test]
    fn the_zero_sum_solution_certifies_its_gap() {
        // Rock-paper-scissors shifted into [0, 1]: value 1/2, uniform strategies.
        let a = vec![
            vec![0.5, 0.0, 1.0],
            vec![1.0, 0.5, 0.0],
            vec![0.0, 1.0, 0.5],
        ];
        let s = solve_zero_sum(&a, 50_000).unwrap();
        assert!(s.lower <= 0.5 + 1e-12 && s.upper >= 0.5 - 1e-12);
        assert!(s.upper - s.lower < 0.02, "gap {}", s.upper - s.lower);
        assert!(s.rows.iter().all(|v| (v - 1.0 / 3.0).abs() < 0.02));
        // A dominant row is played with probability ≈ 1.
        let s = solve_zero_sum(&[vec![0.9, 0.8], vec![0.1, 0.2]], 5_000).unwrap();
        assert!(s.rows[0] > 0.95 && (s.lower - 0.8).abs() < 0.05);
    }
}
