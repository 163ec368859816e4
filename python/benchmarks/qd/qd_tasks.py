"""The problems of the comparison, each with the protocol of its reproduction.

Every method sees a problem through one interface: θ of dimension ``dim``, the initial
search distribution N(mean0, diag(std0²)), the outcome box [lower, upper] (the measures of
the QD methods), and ``evaluate(thetas, seed, iteration)`` → (rewards, outcomes)
(``evaluate_failed`` also flags the failed rollouts, for the diversity target). The
reaching and table-tennis problems are the package's own task objects with the settings
of ``empowered reproduce reaching`` / ``reproduce table-tennis`` (experiment 1); the arm is
pyribs's arm-repertoire problem (12 links of length 1, objective −std(θ), end effector as
measures, θ clipped to [−π, π]).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Dict, Optional, Tuple

import numpy as np

import empowered as em

Evaluate = Callable[[np.ndarray, int, int], Tuple[np.ndarray, np.ndarray]]


@dataclass
class Problem:
    """One problem and its protocol (the reproduction's budget and settings)."""

    name: str
    dim: int
    mean0: np.ndarray
    std0: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    evaluate: Evaluate
    # The reproduction's own budget: iterations × population.
    iterations: int
    population: int
    # Empowered Skills at the reproduction's middle β, REPS/ES's ε, CMA-ES's σ₀ (relative
    # to std0, as in the reproductions: CMA-ES searches z with θ = mean0 + std0 ⊙ z).
    beta: float
    epsilon: float
    sigma0: float
    # The diversity target of Empowered Skills (target): one spread per outcome coordinate,
    # in outcome units (the rule is in each problem's docstring and docs/qd-comparison.md).
    target_std: Tuple[float, float] = (0.05, 0.05)
    # Units of the outcome, for tables.
    outcome_units: str = ""
    # θ bounds of the problem, if any (the arm's joint limits).
    theta_bounds: Optional[Tuple[float, float]] = None
    extra: Dict[str, float] = field(default_factory=dict)
    # The same rollouts as `evaluate`, with which of them failed (their outcomes are
    # stand-ins, which a diversity target leaves out): (rewards, outcomes, failed). None for
    # a problem without failures.
    evaluate_failed: Optional[Callable[[np.ndarray, int, int], Tuple[np.ndarray, np.ndarray, np.ndarray]]] = None

    @property
    def budget(self) -> int:
        return self.iterations * self.population

    def initial_distribution(self) -> em.Gaussian:
        return em.Gaussian.diagonal(self.mean0, self.std0**2)


def _from_task(task, name, iterations, beta, sigma0, units, target) -> Problem:
    def evaluate(thetas: np.ndarray, seed: int, iteration: int):
        rewards, outcomes = task.rollouts(
            np.ascontiguousarray(thetas, dtype=float), seed=seed, iteration=iteration
        )
        return np.asarray(rewards), np.asarray(outcomes)

    def evaluate_failed(thetas: np.ndarray, seed: int, iteration: int):
        rewards, outcomes, failures = task.rollouts(
            np.ascontiguousarray(thetas, dtype=float), seed=seed, iteration=iteration,
            failures=True,
        )
        failed = np.array([f is not None for f in failures], dtype=bool)
        return np.asarray(rewards), np.asarray(outcomes), failed

    return Problem(
        name=name,
        dim=task.dim,
        mean0=np.asarray(task.initial_mean, dtype=float),
        std0=np.asarray(task.initial_std, dtype=float),
        lower=np.asarray(task.outcome_lower, dtype=float),
        upper=np.asarray(task.outcome_upper, dtype=float),
        evaluate=evaluate,
        iterations=iterations,
        population=50,
        beta=beta,
        epsilon=0.5,
        sigma0=sigma0,
        target_std=(target, target),
        outcome_units=units,
        evaluate_failed=evaluate_failed,
    )


def reaching() -> Problem:
    """`reproduce reaching`: 75 × 50, β = 1000 (the middle of the thesis's 100/1000/10000),
    ε = 0.5, CMA-ES σ₀ = 0.3; outcome the middle joint's position (m). Diversity target
    5 cm per coordinate, the reproduction's larger target (docs/diversity-target.md §7)."""
    return _from_task(em.tasks.Reaching(), "reaching", 75, 1000.0, 0.3, "m", 0.05)


def table_tennis() -> Problem:
    """`reproduce table-tennis` experiment 1: 100 × 50, β = 2.5 (the middle of 1.5/2.5/4),
    ε = 0.5, CMA-ES σ₀ = 1.0, the reproduction's gun noise (0.003), reward offset (0.05)
    and lost-return rule ("miss"); outcome the landing point (m). Diversity target 6 cm per
    coordinate, the middle of the reproduction's 3/6/10 cm."""
    task = em.tasks.TableTennis(
        outcome="landing_point",
        reward_offset=0.05,
        lost_return="miss",
        ball_gun={"velocity_noise": 0.003},
    )
    return _from_task(task, "table-tennis", 100, 2.5, 1.0, "m", 0.06)


ARM_LINKS = 12


def arm_simulate(thetas: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """pyribs's arm repertoire: objective −std(θ), measures the end effector of 12 unit links."""
    thetas = np.clip(np.asarray(thetas, dtype=float), -np.pi, np.pi)
    objs = -np.std(thetas, axis=1)
    cum = np.cumsum(thetas, axis=1)
    meas = np.stack([np.cos(cum).sum(axis=1), np.sin(cum).sum(axis=1)], axis=1)
    return objs, meas


def arm() -> Problem:
    """The arm of pyribs's tutorial: 700 iterations × 150 = 105,000 evaluations, θ₀ = 0 and
    σ₀ = 0.1 as the tutorial's emitters. β = 1 for Empowered Skills: the order of the
    objective's range (−std(θ) ∈ [−π, 0]), fixed before any run. Diversity target one link
    length per coordinate (1/24 of the box's side, between reaching's 5 cm of 4 m and
    table tennis's 6 cm of 0.7 m), fixed before any targeted run."""
    n = ARM_LINKS
    return Problem(
        name="arm",
        dim=n,
        mean0=np.zeros(n),
        std0=np.full(n, 0.1),
        lower=np.full(2, -float(n)),
        upper=np.full(2, float(n)),
        evaluate=lambda thetas, seed, iteration: arm_simulate(thetas),
        iterations=700,
        population=150,
        beta=1.0,
        epsilon=0.5,
        sigma0=1.0,
        target_std=(1.0, 1.0),
        outcome_units="link lengths",
        theta_bounds=(-np.pi, np.pi),
    )


def inside(problem: Problem, outcomes: np.ndarray) -> np.ndarray:
    """Rows strictly inside the outcome box. pyribs clips measures outside its ranges into
    the edge cells; the comparison leaves them out, and outcomes exactly on the boundary
    too: that is where the tasks clamp the stand-in outcome of a failed rollout (a missed
    ball lands at y = 0), which is no solution."""
    o = np.asarray(outcomes, dtype=float)
    return np.all(np.isfinite(o), axis=1) & np.all(
        (o > problem.lower) & (o < problem.upper), axis=1
    )


PROBLEMS = {"reaching": reaching, "table-tennis": table_tennis, "arm": arm}
