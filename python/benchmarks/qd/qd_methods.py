"""The methods of the comparison, each run on a `Problem` for a number of rollouts.

pyribs (the ``ribs`` package) runs the Quality-Diversity methods; nothing of it is
re-implemented here. Every pyribs method searches the whitened coordinates
z = (θ − mean0) / std0, so that its step sizes are relative to the initial policy as our
algorithms' initial covariance is, and keeps its elites in a 50 × 50 `GridArchive` over the
outcome box (the measures). The settings, per method (``PYRIBS_SETTINGS``), are those of
pyribs's own examples: the emitter types, rankers, selection and restart rules and
CMA-MAE's archive learning rate 0.01 of ``examples/sphere.py`` (which follows the CMA-MAE
paper, Fontaine & Nikolaidis 2023), at the arm tutorial's scale of 150 solutions per
iteration (5 emitters × 30, or one emitter × 150), with σ₀ the problem's CMA-ES σ₀.

Every method returns a `Result`: its result set (an archive's elites; for a search
distribution, 200 samples of its final policy, rolled out), the rollouts it used, its wall
time, and the coverage of a passive archive of everything it evaluated, after each
iteration (for the coverage-against-rollouts figure).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List

import numpy as np

import empowered as em

from qd_tasks import Problem, inside

FINAL_SAMPLES = 200
CELLS = (50, 50)
PER_ITERATION = 150


@dataclass
class Result:
    """What one method produced on one problem with one seed and budget."""

    method: str
    thetas: np.ndarray
    rewards: np.ndarray
    outcomes: np.ndarray
    rollouts: int
    seconds: float
    # (rollouts so far, passive-archive coverage) after each iteration.
    curve: List[tuple] = field(default_factory=list)


class Passive:
    """A 50 × 50 grid over the outcome box that only counts the cells ever reached."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.lower, self.upper = problem.lower, problem.upper
        self.filled = np.zeros(CELLS, dtype=bool)
        self.curve: List[tuple] = []
        self.rollouts = 0

    def add(self, outcomes: np.ndarray) -> None:
        # Cells of the box only (no failed rollout's stand-in on its boundary), as scored.
        self.rollouts += len(outcomes)
        outcomes = outcomes[inside(self.problem, outcomes)]
        frac = (outcomes - self.lower) / (self.upper - self.lower)
        idx = np.clip((frac * np.array(CELLS)).astype(int), 0, np.array(CELLS) - 1)
        self.filled[idx[:, 0], idx[:, 1]] = True
        self.curve.append((self.rollouts, float(self.filled.mean())))


def _theta(problem: Problem, z: np.ndarray) -> np.ndarray:
    theta = problem.mean0 + problem.std0 * z
    if problem.theta_bounds is not None:
        theta = np.clip(theta, *problem.theta_bounds)
    return theta


# ---------------------------------------------------------------------------------------
# pyribs


def _grid(problem: Problem, seed: int, **kwargs):
    from ribs.archives import GridArchive

    return GridArchive(
        solution_dim=problem.dim,
        dims=CELLS,
        ranges=list(zip(problem.lower, problem.upper)),
        seed=seed,
        **kwargs,
    )


def _emitters(kind: str, archive, problem: Problem, seed: int):
    from ribs.emitters import EvolutionStrategyEmitter, GaussianEmitter, IsoLineEmitter

    x0 = np.zeros(problem.dim)
    s = problem.sigma0
    if kind == "map_elites":
        return [GaussianEmitter(archive, sigma=s, x0=x0, batch_size=PER_ITERATION, seed=seed)]
    if kind == "line_map_elites":
        return [
            IsoLineEmitter(
                archive, iso_sigma=s, line_sigma=0.2, x0=x0, batch_size=PER_ITERATION, seed=seed
            )
        ]
    if kind == "cma_me":
        rules = dict(ranker="2imp", selection_rule="filter", restart_rule="no_improvement")
    elif kind == "cma_mae":
        rules = dict(ranker="imp", selection_rule="mu", restart_rule="basic")
    else:
        raise ValueError(f"unknown pyribs method {kind!r}")
    return [
        EvolutionStrategyEmitter(
            archive, x0=x0, sigma0=s, batch_size=PER_ITERATION // 5, seed=seed + 1000 * k, **rules
        )
        for k in range(5)
    ]


PYRIBS_SETTINGS = {
    "map_elites": "MAP-Elites: 1 GaussianEmitter, σ = σ₀, batch 150",
    "line_map_elites": "MAP-Elites (line): 1 IsoLineEmitter, iso σ = σ₀, line σ = 0.2, batch 150",
    "cma_me": "CMA-ME: 5 EvolutionStrategyEmitters, ranker 2imp, selection filter, "
    "restart no_improvement, σ₀, batch 30",
    "cma_mae": "CMA-MAE: archive learning rate 0.01, threshold_min = the offset; 5 "
    "EvolutionStrategyEmitters, ranker imp, selection mu, restart basic, σ₀, batch 30; "
    "result archive a plain grid",
}


def run_pyribs(kind: str, problem: Problem, budget: int, seed: int, offset: float) -> Result:
    from ribs.schedulers import Scheduler

    t0 = time.perf_counter()
    if kind == "cma_mae":
        archive = _grid(problem, seed, learning_rate=0.01, threshold_min=offset)
        result_archive = _grid(problem, seed)
    else:
        archive = _grid(problem, seed)
        result_archive = None
    scheduler = Scheduler(
        archive, _emitters(kind, archive, problem, seed), result_archive=result_archive
    )
    passive = Passive(problem)
    iterations = budget // PER_ITERATION
    for it in range(iterations):
        z = scheduler.ask()
        rewards, outcomes = problem.evaluate(_theta(problem, z), seed, it)
        # pyribs sees the task as ours do: a failed return keeps its low reward and its
        # stand-in outcome on the box's edge (pyribs would clip one outside into an edge
        # cell); the scoring leaves both out.
        scheduler.tell(rewards, outcomes)
        passive.add(outcomes)
    final = result_archive if result_archive is not None else archive
    data = final.data()
    thetas = _theta(problem, np.asarray(data["solution"]).reshape(-1, problem.dim))
    return Result(
        method=kind,
        thetas=thetas,
        rewards=np.asarray(data["objective"], dtype=float),
        outcomes=np.asarray(data["measures"], dtype=float).reshape(-1, 2),
        rollouts=passive.rollouts,
        seconds=time.perf_counter() - t0,
        curve=passive.curve,
    )


# ---------------------------------------------------------------------------------------
# ours


def _ours(problem: Problem, name: str, seed: int, population: int):
    dist = problem.initial_distribution()
    if name == "reps":
        return em.Reps(dist, epsilon=problem.epsilon, population_size=population, seed=seed)
    if name == "empowered":
        return em.EmpoweredSkills(
            dist,
            problem.lower,
            problem.upper,
            beta=problem.beta,
            epsilon=problem.epsilon,
            population_size=population,
            seed=seed,
        )
    if name == "empowered_target":
        # β starts at 0, as in the reproductions' target settings; the target sets it.
        return em.EmpoweredSkills(
            dist,
            problem.lower,
            problem.upper,
            beta=0.0,
            target_outcome_std=list(problem.target_std),
            epsilon=problem.epsilon,
            population_size=population,
            seed=seed,
        )
    if name == "mixture":
        return em.MixtureEmpoweredSkills(
            dist,
            problem.lower,
            problem.upper,
            components=MIXTURE_COMPONENTS,
            beta=problem.beta,
            epsilon=problem.epsilon,
            population_size=population,
            seed=seed,
        )
    if name == "cmaes":
        # As the reproductions: CMA-ES over z with θ = mean0 + std0 ⊙ z.
        return em.CmaEs(np.zeros(problem.dim), problem.sigma0, population_size=population, seed=seed)
    raise ValueError(f"unknown method {name!r}")


# Mixture Empowered Skills starts with the Python class's default K₀ = 4 and its default
# add/delete rules (at most 6 components) and bounded fit.
MIXTURE_COMPONENTS = 4
WITH_OUTCOMES = ("empowered", "empowered_target", "mixture")

OUR_SETTINGS = {
    "reps": "REPS, ε as the reproduction",
    "empowered": "Empowered Skills at the reproduction's middle β, ε as the reproduction",
    "empowered_target": "Empowered Skills at a diversity target (target_outcome_std, β from 0)",
    "mixture": "mixture Empowered Skills, K₀ = 4, default adaptation, the middle β",
    "cmaes": "CMA-ES over whitened θ, σ₀ as the reproduction",
}


def run_ours(name: str, problem: Problem, budget: int, seed: int) -> Result:
    t0 = time.perf_counter()
    population = problem.population
    algo = _ours(problem, name, seed, population)
    whitened = name == "cmaes"
    passive = Passive(problem)
    iterations = budget // population
    for it in range(iterations):
        x = algo.ask()
        thetas = _theta(problem, x) if whitened else _clip(problem, x)
        if name in WITH_OUTCOMES and problem.evaluate_failed is not None:
            # The same rollouts, with the failed ones flagged for the diversity target.
            rewards, outcomes, failed = problem.evaluate_failed(thetas, seed, it)
            algo.tell(x, rewards, outcomes, failed=failed)
        elif name in WITH_OUTCOMES:
            rewards, outcomes = problem.evaluate(thetas, seed, it)
            algo.tell(x, rewards, outcomes)
        else:
            rewards, outcomes = problem.evaluate(thetas, seed, it)
            algo.tell(x, rewards)
        passive.add(outcomes)
    # The result of a search distribution: 200 samples of its final policy, rolled out with
    # the rollout stream of the iteration after the last.
    dist = algo.distribution
    x = dist.sample(FINAL_SAMPLES, seed=seed + 1)
    thetas = _theta(problem, x) if whitened else _clip(problem, x)
    rewards, outcomes = problem.evaluate(thetas, seed, iterations)
    return Result(
        method=name,
        thetas=thetas,
        rewards=np.asarray(rewards, dtype=float),
        outcomes=np.asarray(outcomes, dtype=float),
        rollouts=passive.rollouts + FINAL_SAMPLES,
        seconds=time.perf_counter() - t0,
        curve=passive.curve,
    )


def _clip(problem: Problem, thetas: np.ndarray) -> np.ndarray:
    if problem.theta_bounds is None:
        return thetas
    return np.clip(thetas, *problem.theta_bounds)


METHODS: Dict[str, Callable] = {
    **{k: (lambda k: lambda p, b, s, o: run_pyribs(k, p, b, s, o))(k) for k in PYRIBS_SETTINGS},
    **{k: (lambda k: lambda p, b, s, o: run_ours(k, p, b, s))(k) for k in OUR_SETTINGS},
}
LABELS = {
    "map_elites": "MAP-Elites",
    "line_map_elites": "MAP-Elites (line)",
    "cma_me": "CMA-ME",
    "cma_mae": "CMA-MAE",
    "reps": "REPS",
    "empowered": "Empowered Skills",
    "empowered_target": "Empowered Skills (target)",
    "mixture": "mixture Empowered Skills",
    "cmaes": "CMA-ES",
}
