"""Empowered Skills and friends on a Rust core.

Diversity-seeking episodic policy search after *Empowered Skills* (A. Gabriel, 2017):
Gaussian search distributions, episodic REPS, Empowered Skills with continuous or finite
outcomes, mixture Empowered Skills (a Gaussian-mixture search distribution), MORE and
CMA-ES, each behind ``ask()`` / ``tell()``. The episodic algorithms
share the base class :class:`SearchAlgorithm`, the contextual ones (``ask(contexts)``)
:class:`ContextualSearchAlgorithm`, so ``isinstance`` tells the two families apart.

>>> import numpy as np, empowered as em
>>> dist = em.Gaussian(np.zeros(2), 0.04 * np.eye(2))
>>> es = em.EmpoweredSkills(dist, [-1, -1], [1, 1], beta=1.0, epsilon=0.5, seed=7)
>>> for _ in range(5):
...     thetas = es.ask()
...     rewards = -((thetas - 0.5) ** 2).sum(axis=1)
...     report = es.tell(thetas, rewards, thetas)
>>> report.kl <= 0.5 * (1 + 1e-9)
True

Like pycma: ``stop()`` returns the criteria that hold, ``result`` the best sample seen,
``optimize(function, iterations=..., callback=...)`` runs the loop, and :class:`Logger`
writes the learning curves (JSONL or CSV) and plots them. Unlike pycma, rewards are
*maximised* by default; ``minimize=True`` minimises.

Skills against an opponent: :class:`SkillLibrary` reads the ``skills.json`` that
``empowered reproduce opponent`` writes, :class:`Exp3S` picks a skill per rally and learns
from the points, :func:`solve_zero_sum` gives the minimax mix, and
:class:`empowered.tasks.TableTennisMatch` plays against an opponent who learns.

Submodules: :mod:`empowered.tasks` (reaching, table tennis), :mod:`empowered.metrics`
(entropy estimates) and :mod:`empowered.ray` (population evaluation on Ray; needs the
``ray`` extra and is imported only when used).
"""

from ._core import Gaussian, UpdateReport, __version__
from ._search import (
    CmaEs,
    ContextualEmpoweredSkills,
    ContextualReps,
    ContextualSearchAlgorithm,
    EmpoweredSkills,
    More,
    Reps,
    Result,
    SearchAlgorithm,
    default_population_size,
)
from ._core import GaussianMixture, MixtureReport
from ._mixture import MixtureEmpoweredSkills
from ._core import Exp3S, Skill, SkillLibrary, solve_zero_sum
from .logger import Logger
from . import metrics, tasks

# The public algorithm classes, for the tests and tools that iterate over them.
ALGORITHMS = (
    Reps,
    More,
    CmaEs,
    EmpoweredSkills,
    MixtureEmpoweredSkills,
    ContextualReps,
    ContextualEmpoweredSkills,
)

__all__ = [
    "ALGORITHMS",
    "CmaEs",
    "ContextualEmpoweredSkills",
    "ContextualReps",
    "ContextualSearchAlgorithm",
    "EmpoweredSkills",
    "Gaussian",
    "GaussianMixture",
    "Logger",
    "MixtureEmpoweredSkills",
    "MixtureReport",
    "More",
    "Reps",
    "Result",
    "SearchAlgorithm",
    "UpdateReport",
    "default_population_size",
    "Exp3S",
    "Skill",
    "SkillLibrary",
    "solve_zero_sum",
    "metrics",
    "tasks",
    "ray",
    "__version__",
]


def __getattr__(name: str):
    # `empowered.ray` imports Ray; load it only on first use so that `import empowered`
    # never does.
    if name == "ray":
        import importlib

        return importlib.import_module(".ray", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
