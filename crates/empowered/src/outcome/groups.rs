//! Outcome groups with signed β: the inverse diversity term (`docs/mixture.md`, "The
//! inverse term").
//!
//! A group with β > 0 enters the dual as the Empowered Skills entropy term of its own
//! coordinates. A group with β < 0 asks for *less* outcome entropy; −H is convex, so it
//! cannot enter the concave dual as it is. Instead it is replaced by its tangent lower
//! bound at the current outcome density p̂: for every density p,
//! −H(p) = E_p[ln p] ≥ E_p[ln p̂] (Gibbs' inequality), with equality at p = p̂. The update
//! therefore adds |β|·ln p̂(o_g) to every sample's reward, which is linear in the sample
//! weights; maximising that lower bound cannot decrease the objective beyond the error of
//! the estimate p̂ (a minorise–maximise step).

use serde::{Deserialize, Serialize};

use super::{BoxRegion, OutcomeSpace};
use crate::error::{check_finite, Error};

/// Outcome coordinates in groups, each with its own signed β.
///
/// At most one group may have β > 0 (the dual holds one entropy term); any number may
/// have β < 0 or β = 0. Coordinates in no group do not enter the update.
///
/// ```
/// use empowered::outcome::OutcomeGroups;
/// let g: OutcomeGroups =
///     serde_json::from_str(r#"{"groups": [[0, 1], [2]], "betas": [1.0, -0.5]}"#).unwrap();
/// g.validate(3).unwrap();
/// assert_eq!(g.spreading(), Some((1.0, &[0usize, 1][..])));
/// assert!(g.validate(2).is_err()); // coordinate 2 of a 2-D outcome
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutcomeGroups {
    /// The outcome coordinates of every group (disjoint, each non-empty).
    pub groups: Vec<Vec<usize>>,
    /// The β of every group: > 0 spreads it, < 0 concentrates it.
    pub betas: Vec<f64>,
}

/// The Scott's-rule bandwidth factor's floor relative to the region's side, so that a
/// collapsed group keeps a finite density.
const MIN_BANDWIDTH: f64 = 1e-6;

impl OutcomeGroups {
    /// Checks the groups against the outcome dimension.
    pub fn validate(&self, outcome_dim: usize) -> Result<(), Error> {
        if self.groups.is_empty() {
            return Err(Error::InvalidInput(
                "outcome_groups: at least one group".into(),
            ));
        }
        if self.groups.len() != self.betas.len() {
            return Err(Error::InvalidInput(format!(
                "outcome_groups: {} groups but {} betas",
                self.groups.len(),
                self.betas.len()
            )));
        }
        check_finite("outcome_groups.betas", &self.betas)?;
        let mut seen = vec![false; outcome_dim];
        for (g, coords) in self.groups.iter().enumerate() {
            if coords.is_empty() {
                return Err(Error::InvalidInput(format!("outcome group {g} is empty")));
            }
            for &c in coords {
                if c >= outcome_dim {
                    return Err(Error::InvalidInput(format!(
                        "outcome group {g} names coordinate {c}, but the outcome has {outcome_dim}"
                    )));
                }
                if seen[c] {
                    return Err(Error::InvalidInput(format!(
                        "outcome coordinate {c} is in two groups"
                    )));
                }
                seen[c] = true;
            }
        }
        if self.betas.iter().filter(|&&b| b > 0.0).count() > 1 {
            return Err(Error::InvalidInput(
                "outcome_groups: at most one group may have β > 0 (the dual holds one entropy \
                 term)"
                    .into(),
            ));
        }
        Ok(())
    }

    /// The group with β > 0, if any: its β and coordinates.
    pub fn spreading(&self) -> Option<(f64, &[usize])> {
        self.betas
            .iter()
            .zip(&self.groups)
            .find(|(b, _)| **b > 0.0)
            .map(|(b, g)| (*b, g.as_slice()))
    }

    /// The outcome space of the spreading group's coordinates (the whole space when no
    /// group spreads, where β = 0 makes the update REPS).
    pub fn spreading_space(&self, space: &OutcomeSpace) -> Result<OutcomeSpace, Error> {
        let OutcomeSpace::Continuous(region) = space else {
            return Err(Error::InvalidInput(
                "outcome_groups need a continuous outcome space".into(),
            ));
        };
        self.validate(region.dim())?;
        match self.spreading() {
            None => Ok(space.clone()),
            Some((_, coords)) => Ok(OutcomeSpace::Continuous(BoxRegion::new(
                coords.iter().map(|&c| region.lower()[c]).collect(),
                coords.iter().map(|&c| region.upper()[c]).collect(),
            )?)),
        }
    }

    /// The outcomes restricted to the spreading group (all of them when none spreads).
    pub fn project(&self, outcomes: &[Vec<f64>]) -> Vec<Vec<f64>> {
        match self.spreading() {
            None => outcomes.to_vec(),
            Some((_, coords)) => outcomes
                .iter()
                .map(|o| coords.iter().map(|&c| o[c]).collect())
                .collect(),
        }
    }

    /// Per sample, Σ over the groups with β < 0 of |β|·ln p̂(o_g), p̂ the batch's
    /// leave-one-out Gaussian kernel density of that group (diagonal bandwidth by Scott's
    /// rule, σ_j·n^(−1/(d+4))): the tangent lower bound of −|β|·H at the current outcome
    /// density, as a reward term. Every returned value is finite.
    pub fn concentration_bonus(
        &self,
        outcomes: &[Vec<f64>],
        region: &BoxRegion,
    ) -> Result<Vec<f64>, Error> {
        self.validate(region.dim())?;
        let n = outcomes.len();
        let mut bonus = vec![0.0; n];
        if n < 2 {
            return Ok(bonus);
        }
        for (coords, &beta) in self.groups.iter().zip(&self.betas) {
            if beta >= 0.0 {
                continue;
            }
            let d = coords.len();
            let scott = (n as f64).powf(-1.0 / (d as f64 + 4.0));
            let h: Vec<f64> = coords
                .iter()
                .map(|&c| {
                    let mean = outcomes.iter().map(|o| o[c]).sum::<f64>() / n as f64;
                    let var = outcomes.iter().map(|o| (o[c] - mean).powi(2)).sum::<f64>()
                        / (n - 1) as f64;
                    let side = region.upper()[c] - region.lower()[c];
                    (var.sqrt() * scott).max(MIN_BANDWIDTH * side)
                })
                .collect();
            let log_norm = -h.iter().map(|v| v.ln()).sum::<f64>()
                - 0.5 * d as f64 * (2.0 * std::f64::consts::PI).ln()
                - ((n - 1) as f64).ln();
            for i in 0..n {
                let terms: Vec<f64> = (0..n)
                    .filter(|&j| j != i)
                    .map(|j| {
                        -0.5 * coords
                            .iter()
                            .zip(&h)
                            .map(|(&c, hc)| ((outcomes[i][c] - outcomes[j][c]) / hc).powi(2))
                            .sum::<f64>()
                    })
                    .collect();
                let log_p = log_norm + crate::dual::log_sum_exp(&terms);
                if !log_p.is_finite() {
                    return Err(Error::Numerical(format!(
                        "the outcome density of group {coords:?} at sample {i} is not finite"
                    )));
                }
                bonus[i] += -beta * log_p;
            }
        }
        Ok(bonus)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bonus_is_the_log_density_that_favours_the_crowd() {
        let region = BoxRegion::new(vec![-5.0; 2], vec![5.0; 2]).unwrap();
        let g = OutcomeGroups {
            groups: vec![vec![0], vec![1]],
            betas: vec![1.0, -2.0],
        };
        // Coordinate 1: a crowd at 0 and one straggler at 3.
        let mut o: Vec<Vec<f64>> = (0..20)
            .map(|i| vec![i as f64 * 0.1, 0.01 * i as f64])
            .collect();
        o.push(vec![0.0, 3.0]);
        let b = g.concentration_bonus(&o, &region).unwrap();
        assert!(b[..20].iter().all(|&v| v > b[20]), "{b:?}");
        // β = 0 everywhere: no bonus.
        let z = OutcomeGroups {
            groups: vec![vec![0, 1]],
            betas: vec![0.0],
        };
        assert!(z
            .concentration_bonus(&o, &region)
            .unwrap()
            .iter()
            .all(|&v| v == 0.0));
    }

    #[test]
    fn bad_groups_are_refused() {
        for (groups, betas) in [
            (vec![vec![0], vec![0]], vec![1.0, -1.0]),
            (vec![vec![0], vec![1]], vec![1.0, 1.0]),
            (vec![vec![]], vec![1.0]),
            (vec![vec![0]], vec![1.0, 2.0]),
            (vec![vec![0]], vec![f64::NAN]),
            (vec![], vec![]),
        ] {
            assert!(OutcomeGroups { groups, betas }.validate(2).is_err());
        }
    }
}
