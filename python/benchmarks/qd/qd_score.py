"""One scoring for every method's result set.

Each result set is inserted into its own fresh 50 × 50 `ribs.archives.GridArchive` over the
problem's outcome box (pyribs keeps the best reward per cell; outcomes outside the box or on its
boundary, where the tasks put the stand-in outcome of a failed rollout, are left out). Then, with the same numbers for every method of a problem, seed
and budget:

- **QD-score**: Σ over the archive's elites of (reward − offset), with the offset the
  lowest reward of any solution of any method in that comparison, so every elite adds
  ≥ 0 (pyribs's ``qd_score_offset`` convention);
- **coverage**: the share of the 2,500 cells filled; **best reward**;
- **good cells** and **good k-NN entropy**: the number of elites whose reward is within a
  margin of the best reward R* found by any method, and the Kozachenko–Leonenko (k = 3)
  entropy of their outcomes (nats; ``em.metrics.knn_entropy``; NaN with fewer than 5).
  A margin m counts an elite good when R ≥ R* − m·(R* − R₀), R₀ the mean reward of the
  initial search distribution: m = 0.01 and m = 0.1 (1 % and 10 % of the improvement
  over the initial policy), both fixed before any run.
"""

from __future__ import annotations

from typing import Dict, List

import numpy as np

import empowered as em

from qd_methods import CELLS, Result
from qd_tasks import Problem, inside

MARGINS = (0.01, 0.1)
MIN_GOOD = 5


def elites(problem: Problem, result: Result):
    """The result set's elites in a fresh 50 × 50 grid: (rewards, outcomes)."""
    from ribs.archives import GridArchive

    archive = GridArchive(
        solution_dim=problem.dim,
        dims=CELLS,
        ranges=list(zip(problem.lower, problem.upper)),
    )
    ok = inside(problem, result.outcomes) & np.isfinite(result.rewards)
    if ok.any():
        archive.add(result.thetas[ok], result.rewards[ok], result.outcomes[ok])
    data = archive.data()
    return np.asarray(data["objective"], dtype=float), np.asarray(
        data["measures"], dtype=float
    ).reshape(-1, 2)


def score(problem: Problem, results: List[Result], r0: float) -> List[Dict]:
    """The scores of every result of one comparison (one problem, seed and budget)."""
    sets = [elites(problem, r) for r in results]
    offset = min(float(np.min(r.rewards)) for r in results if len(r.rewards))
    best = max(float(np.max(rw)) for rw, _ in sets if len(rw))
    rows = []
    for result, (rw, out) in zip(results, sets):
        row = {
            "method": result.method,
            "qd_score": float(np.sum(rw - offset)),
            "coverage": len(rw) / float(np.prod(CELLS)),
            "best_reward": float(np.max(rw)) if len(rw) else float("nan"),
            # The cells anything the method evaluated ever reached (the figure's last point).
            "evaluated_coverage": result.curve[-1][1] if result.curve else float("nan"),
            "rollouts": result.rollouts,
            "seconds": result.seconds,
            "offset": offset,
            "best_any": best,
        }
        for m in MARGINS:
            good = out[rw >= best - m * (best - r0)]
            row[f"good_cells_{m}"] = int(len(good))
            row[f"good_knn_entropy_{m}"] = (
                float(em.metrics.knn_entropy(good, k=3)) if len(good) >= MIN_GOOD else float("nan")
            )
        rows.append(row)
    return rows


def initial_reward(problem: Problem, seed: int) -> float:
    """R₀: the mean reward of 200 samples of the initial search distribution."""
    x = problem.initial_distribution().sample(200, seed=seed)
    if problem.theta_bounds is not None:
        x = np.clip(x, *problem.theta_bounds)
    rewards, _ = problem.evaluate(x, seed, 0)
    return float(np.mean(rewards))
