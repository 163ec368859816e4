//! An opponent on the other side of the table, who learns where the robot's returns land.
//!
//! After every rally the opponent remembers the landing point of the robot's return (the
//! last [`OpponentConfig::memory`] landings on its half); before the next return it stands
//! where its model of those landings says it can reach the most balls. A return **wins**
//! the point when it lands on the opponent's half cleanly (no failure, not even a net
//! touch) farther than [`OpponentConfig::reach`] from where the opponent stands; it
//! **loses** when the opponent reaches it, or when it touches the net, misses the half or
//! is not returned at all.
//!
//! Two opponents ([`OpponentKind`]):
//!
//! - **naive**: stands at the mean of the remembered landings;
//! - **best response**: stands at a point that covers the most remembered landings with a
//!   disc of radius `reach` (an exact maximiser: an optimal disc can always be moved until
//!   two landings lie on its rim, or one lies at its centre, so the centres of those
//!   candidate discs contain a maximiser; ties go to the smallest summed distance to the
//!   covered landings, then to the first candidate).
//!
//! With nothing remembered yet, both stand at the centre of the half.
//!
//! [`Opponent::for_task`] defends the landing half of a [`TableTennisTask`], and
//! [`Opponent::rally`] turns one of its rollouts into a point: the one rally step that the
//! reproduction (`empowered reproduce opponent`) and the Python `TableTennisMatch` share.
//!
//! ```
//! use empowered_tasks::table_tennis::opponent::{Opponent, OpponentConfig, OpponentKind, Point};
//!
//! let half = ([-0.7625, 0.0], [0.7625, 1.37]);
//! let config = OpponentConfig { kind: OpponentKind::BestResponse, ..Default::default() };
//! let mut opponent = Opponent::new(config, half).unwrap();
//! // A robot that always lands at the same point wins the first rally, then never again.
//! assert_eq!(opponent.play(Some([0.4, 1.1]), true), Point::Won);
//! for _ in 0..10 {
//!     assert_eq!(opponent.play(Some([0.4, 1.1]), true), Point::Reached);
//! }
//! ```

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use super::task::{OutcomeKind, TableTennisTask};
use crate::{Rollout, Task, TaskError};

/// How the opponent picks where to stand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OpponentKind {
    /// At the mean of the remembered landings.
    Naive,
    /// Where a disc of radius `reach` covers the most remembered landings.
    BestResponse,
}

/// The opponent's parameters, each a stated choice.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OpponentConfig {
    /// How it picks where to stand.
    pub kind: OpponentKind,
    /// How far from where it stands it reaches a landing ball, in metres (*choice*: 0.3,
    /// a forearm and racket around a player who does not move within a rally; a disc of
    /// 0.28 m², 14 % of the 2.09 m² half).
    pub reach: f64,
    /// How many past landings it remembers (*choice*: 20 rallies, long enough to average
    /// out a spread of landings, short enough to follow a robot that changes its skill).
    pub memory: usize,
}

impl Default for OpponentConfig {
    fn default() -> Self {
        Self {
            kind: OpponentKind::BestResponse,
            reach: 0.3,
            memory: 20,
        }
    }
}

/// The largest memory accepted (the best response is cubic in it).
pub const MAX_MEMORY: usize = 1_000;

/// How a rally ended, seen from the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Point {
    /// Landed cleanly on the opponent's half out of its reach.
    Won,
    /// Landed cleanly on the half, but within the opponent's reach.
    Reached,
    /// Not a clean landing on the half: not hit, into or over the net, off the table.
    Lost,
}

impl Point {
    /// Whether the robot won the point.
    pub fn won(self) -> bool {
        self == Point::Won
    }
}

/// One rally seen from both sides: the point, where the return landed and where the
/// opponent stood when it did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rally {
    /// How the rally ended.
    pub point: Point,
    /// The landing point the opponent saw: the rollout's outcome when the ball was returned
    /// cleanly or over the net, `None` otherwise.
    pub landing: Option<[f64; 2]>,
    /// Where the opponent stood for this return (before it observed it).
    pub position: [f64; 2],
}

/// The opponent: its parameters, the half it defends and its memory of landings.
#[derive(Debug, Clone, PartialEq)]
pub struct Opponent {
    config: OpponentConfig,
    lower: [f64; 2],
    upper: [f64; 2],
    history: VecDeque<[f64; 2]>,
    position: [f64; 2],
}

impl Opponent {
    /// An opponent defending the half `(lower, upper)` (the task's outcome region of the
    /// landing point). Fails on a non-positive or non-finite reach, a memory of 0 or above
    /// [`MAX_MEMORY`], or an empty or non-finite half.
    pub fn new(config: OpponentConfig, half: ([f64; 2], [f64; 2])) -> Result<Self, TaskError> {
        let (lower, upper) = half;
        if !(config.reach.is_finite() && config.reach > 0.0) {
            return Err(TaskError::InvalidConfig(format!(
                "opponent reach must be a positive number of metres, got {}",
                config.reach
            )));
        }
        if config.memory == 0 || config.memory > MAX_MEMORY {
            return Err(TaskError::InvalidConfig(format!(
                "opponent memory must be between 1 and {MAX_MEMORY} landings, got {}",
                config.memory
            )));
        }
        if (0..2).any(|k| !(lower[k].is_finite() && upper[k].is_finite() && lower[k] < upper[k])) {
            return Err(TaskError::InvalidConfig(format!(
                "the opponent's half must be a non-empty finite box, got {lower:?}..{upper:?}"
            )));
        }
        let centre = [0.5 * (lower[0] + upper[0]), 0.5 * (lower[1] + upper[1])];
        Ok(Self {
            config,
            lower,
            upper,
            history: VecDeque::with_capacity(config.memory),
            position: centre,
        })
    }

    /// An opponent defending the half of `task`: the task's outcome region of the landing
    /// point. Fails as [`Opponent::new`] does, and when the task's outcome is not the
    /// landing point (`landing_point` or `landing_and_speed`).
    ///
    /// ```
    /// use empowered_tasks::table_tennis::opponent::{Opponent, OpponentConfig, Point};
    /// use empowered_tasks::table_tennis::{TableTennisConfig, TableTennisTask};
    /// use empowered_tasks::Task;
    ///
    /// let task = TableTennisTask::new(TableTennisConfig::default())?;
    /// let mut opponent = Opponent::for_task(OpponentConfig::default(), &task)?;
    /// let theta = task.initial_mean();
    /// let first = opponent.rally(&task.rollout(&theta, 0)?)?;
    /// assert!(first.landing.is_some());
    /// // The same stroke again: the opponent now stands where it landed.
    /// assert_eq!(opponent.rally(&task.rollout(&theta, 1)?)?.point, Point::Reached);
    /// # Ok::<(), empowered_tasks::TaskError>(())
    /// ```
    pub fn for_task(config: OpponentConfig, task: &TableTennisTask) -> Result<Self, TaskError> {
        if task.config().outcome == OutcomeKind::ImpactSpeed {
            return Err(TaskError::InvalidConfig(
                "an opponent needs the landing point as the outcome (outcome = \"landing_point\" \
                 or \"landing_and_speed\"), the task reports the impact speed"
                    .into(),
            ));
        }
        let region = task.outcome_region();
        let half = (
            [region.lower[0], region.lower[1]],
            [region.upper[0], region.upper[1]],
        );
        Self::new(config, half)
    }

    /// One rally of a return whose rollout the task produced: the landing is the first two
    /// outcome coordinates when the ball was returned cleanly or touched the net (a net
    /// ball still shows the opponent where it went), none otherwise; then the opponent
    /// judges it and observes it. Fails on a rollout whose outcome has fewer than two
    /// coordinates (a task without the landing point).
    pub fn rally(&mut self, rollout: &Rollout) -> Result<Rally, TaskError> {
        let [x, y, ..] = rollout.outcome[..] else {
            return Err(TaskError::InvalidConfig(format!(
                "a rally needs the landing point (x, y) as the outcome, got {} coordinates",
                rollout.outcome.len()
            )));
        };
        let landing = matches!(rollout.failure.as_deref(), None | Some("net")).then_some([x, y]);
        let position = self.position;
        let point = self.play(landing, rollout.failure.is_none());
        Ok(Rally {
            point,
            landing,
            position,
        })
    }

    /// Forgets every landing and goes back to the centre of the half.
    pub fn reset(&mut self) {
        self.history.clear();
        self.position = [
            0.5 * (self.lower[0] + self.upper[0]),
            0.5 * (self.lower[1] + self.upper[1]),
        ];
    }

    /// The parameters.
    pub fn config(&self) -> &OpponentConfig {
        &self.config
    }

    /// Where the opponent stands for the next return.
    pub fn position(&self) -> [f64; 2] {
        self.position
    }

    /// The remembered landings, oldest first.
    pub fn history(&self) -> impl Iterator<Item = &[f64; 2]> {
        self.history.iter()
    }

    /// Judges a return against where the opponent stands now. `landing` is the returned
    /// ball's landing point, `clean` whether the rollout had no failure (a net touch is a
    /// failure even when the ball lands on the half).
    pub fn judge(&self, landing: Option<[f64; 2]>, clean: bool) -> Point {
        match landing {
            Some(p) if clean && self.on_half(p) => {
                if distance(p, self.position) > self.config.reach {
                    Point::Won
                } else {
                    Point::Reached
                }
            }
            _ => Point::Lost,
        }
    }

    /// Remembers a landing on the half (others teach the opponent nothing) and moves to
    /// where its model says it reaches the most balls.
    pub fn observe(&mut self, landing: Option<[f64; 2]>) {
        let Some(p) = landing.filter(|p| self.on_half(*p)) else {
            return;
        };
        if self.history.len() == self.config.memory {
            self.history.pop_front();
        }
        self.history.push_back(p);
        self.position = match self.config.kind {
            OpponentKind::Naive => mean(&self.history),
            OpponentKind::BestResponse => best_response(&self.history, self.config.reach),
        };
    }

    /// One rally: judges the return, then observes it.
    pub fn play(&mut self, landing: Option<[f64; 2]>, clean: bool) -> Point {
        let point = self.judge(landing, clean);
        self.observe(landing);
        point
    }

    fn on_half(&self, p: [f64; 2]) -> bool {
        p.iter().all(|v| v.is_finite())
            && (0..2).all(|k| p[k] >= self.lower[k] && p[k] <= self.upper[k])
    }
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn mean(points: &VecDeque<[f64; 2]>) -> [f64; 2] {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
    [sx / n, sy / n]
}

/// The centre of a disc of radius `r` covering the most points (see the module docs).
pub fn best_response(points: &VecDeque<[f64; 2]>, r: f64) -> [f64; 2] {
    let pts: Vec<[f64; 2]> = points.iter().copied().collect();
    let mut candidates = pts.clone();
    for (i, a) in pts.iter().enumerate() {
        for b in &pts[i + 1..] {
            let d = distance(*a, *b);
            if d == 0.0 || d > 2.0 * r {
                continue;
            }
            let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
            let h = (r * r - 0.25 * d * d).max(0.0).sqrt();
            let (ux, uy) = ((b[0] - a[0]) / d, (b[1] - a[1]) / d);
            candidates.push([mid[0] - h * uy, mid[1] + h * ux]);
            candidates.push([mid[0] + h * uy, mid[1] - h * ux]);
        }
    }
    // A point on the rim counts as covered up to rounding of the intersection formula.
    let tol = r * (1.0 + 1e-9);
    let mut best = (0usize, f64::INFINITY, candidates[0]);
    for c in candidates {
        let (mut n, mut sum) = (0usize, 0.0);
        for p in &pts {
            let d = distance(*p, c);
            if d <= tol {
                n += 1;
                sum += d;
            }
        }
        if n > best.0 || (n == best.0 && sum < best.1) {
            best = (n, sum, c);
        }
    }
    best.2
}

#[cfg(test)]
mod tests {
    use super::*;

    const HALF: ([f64; 2], [f64; 2]) = ([-0.7625, 0.0], [0.7625, 1.37]);

    fn opponent(kind: OpponentKind) -> Opponent {
        Opponent::new(
            OpponentConfig {
                kind,
                reach: 0.3,
                memory: 5,
            },
            HALF,
        )
        .unwrap()
    }

    #[test]
    fn starts_at_the_centre_and_judges_by_distance() {
        let o = opponent(OpponentKind::Naive);
        assert_eq!(o.position(), [0.0, 0.685]);
        assert_eq!(o.judge(Some([0.0, 0.685 + 0.29]), true), Point::Reached);
        assert_eq!(o.judge(Some([0.0, 0.685 + 0.31]), true), Point::Won);
        // A net touch loses even when the ball lands out of reach; so does a miss.
        assert_eq!(o.judge(Some([0.7, 1.3]), false), Point::Lost);
        assert_eq!(o.judge(Some([0.9, 1.3]), true), Point::Lost);
        assert_eq!(o.judge(None, true), Point::Lost);
    }

    #[test]
    fn naive_stands_at_the_mean_of_its_memory() {
        let mut o = opponent(OpponentKind::Naive);
        for x in [-0.5, -0.25, 0.0, 0.25, 0.5, 0.75] {
            o.observe(Some([x, 1.0]));
        }
        // Memory 5: the first landing is forgotten.
        assert_eq!(o.history().count(), 5);
        assert!((o.position()[0] - 0.25).abs() < 1e-12);
        assert!((o.position()[1] - 1.0).abs() < 1e-12);
        // Landings off the half are not remembered.
        o.observe(Some([2.0, 1.0]));
        o.observe(None);
        assert_eq!(o.history().count(), 5);
    }

    #[test]
    fn best_response_covers_the_largest_cluster_not_the_mean() {
        let mut o = opponent(OpponentKind::BestResponse);
        // Three landings around (−0.5, 1.0), two around (0.5, 0.3): the mean (−0.1, 0.72)
        // reaches none of them, the best response the three.
        for p in [
            [-0.5, 1.0],
            [0.5, 0.3],
            [-0.45, 1.05],
            [0.55, 0.3],
            [-0.55, 0.95],
        ] {
            o.observe(Some(p));
        }
        let c = o.position();
        let covered = o
            .history()
            .filter(|p| distance(**p, c) <= 0.3 + 1e-9)
            .count();
        assert_eq!(covered, 3);
        assert!(distance(c, [-0.5, 1.0]) < 0.3);
        let mut naive = opponent(OpponentKind::Naive);
        for p in o.history() {
            naive.observe(Some(*p));
        }
        let m = naive.position();
        assert_eq!(
            naive.history().filter(|p| distance(**p, m) <= 0.3).count(),
            0
        );
    }

    #[test]
    fn best_response_is_exact_for_two_points_at_twice_the_reach() {
        // Two landings 0.6 m apart: only the midpoint covers both.
        let pts: VecDeque<[f64; 2]> = [[0.0, 0.5], [0.6, 0.5]].into_iter().collect();
        let c = best_response(&pts, 0.3);
        assert!(distance(c, [0.3, 0.5]) < 1e-9);
    }

    #[test]
    fn a_deterministic_robot_loses_every_point_to_both_once_remembered() {
        for kind in [OpponentKind::Naive, OpponentKind::BestResponse] {
            let mut o = opponent(kind);
            let landing = Some([0.6, 1.25]);
            let points: Vec<Point> = (0..50).map(|_| o.play(landing, true)).collect();
            // Only the first return, before the opponent has seen any, can win.
            assert!(points[1..].iter().all(|p| *p == Point::Reached), "{kind:?}");
        }
    }

    #[test]
    fn a_rally_lands_clean_and_net_returns_only_and_reset_forgets() {
        let mut o = opponent(OpponentKind::Naive);
        let rollout = |failure: Option<&str>| Rollout {
            reward: 0.0,
            outcome: vec![0.6, 1.25],
            failure: failure.map(str::to_string),
        };
        let r = o.rally(&rollout(Some("no_hit"))).unwrap();
        assert_eq!((r.point, r.landing), (Point::Lost, None));
        assert_eq!(o.history().count(), 0);
        // A net ball loses the point but is remembered.
        let r = o.rally(&rollout(Some("net"))).unwrap();
        assert_eq!((r.point, r.landing), (Point::Lost, Some([0.6, 1.25])));
        assert_eq!(r.position, [0.0, 0.685]);
        assert_eq!(o.position(), [0.6, 1.25]);
        let r = o.rally(&rollout(None)).unwrap();
        assert_eq!((r.point, r.position), (Point::Reached, [0.6, 1.25]));
        o.reset();
        assert_eq!((o.history().count(), o.position()), (0, [0.0, 0.685]));
        let short = Rollout {
            reward: 0.0,
            outcome: vec![3.0],
            failure: None,
        };
        assert!(o.rally(&short).is_err());
    }

    #[test]
    fn invalid_parameters_are_refused() {
        let bad = |c: OpponentConfig| Opponent::new(c, HALF).unwrap_err().to_string();
        let base = OpponentConfig::default();
        assert!(bad(OpponentConfig { reach: 0.0, ..base }).contains("reach"));
        assert!(bad(OpponentConfig {
            reach: f64::NAN,
            ..base
        })
        .contains("reach"));
        assert!(bad(OpponentConfig { memory: 0, ..base }).contains("memory"));
        assert!(bad(OpponentConfig {
            memory: MAX_MEMORY + 1,
            ..base
        })
        .contains("memory"));
        assert!(Opponent::new(base, ([0.0, 0.0], [0.0, 1.0])).is_err());
    }
}
