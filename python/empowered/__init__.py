"""Empowered Skills and friends on a Rust core.

Diversity-seeking episodic policy search after *Empowered Skills* (A. Gabriel, 2017):
Gaussian search distributions, episodic REPS, Empowered Skills with continuous or finite
outcomes, MORE and CMA-ES, each behind ``ask()`` / ``tell()``. The episodic algorithms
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

Submodules: :mod:`empowered.tasks` (reaching, table tennis), :mod:`empowered.metrics`
(entropy estimates) and :mod:`empowered.ray` (population evaluation on Ray; needs the
``ray`` extra and is imported only when used).
"""

from ._core import (
    CmaEs,
    ContextualEmpoweredSkills,
    ContextualReps,
    ContextualSearchAlgorithm,
    EmpoweredSkills,
    Gaussian,
    More,
    Reps,
    SearchAlgorithm,
    UpdateReport,
    __version__,
)
from . import metrics, tasks

__all__ = [
    "CmaEs",
    "ContextualEmpoweredSkills",
    "ContextualReps",
    "ContextualSearchAlgorithm",
    "EmpoweredSkills",
    "Gaussian",
    "More",
    "Reps",
    "SearchAlgorithm",
    "UpdateReport",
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
