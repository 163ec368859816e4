"""Population evaluation on a Ray cluster.

``evaluate(task, thetas)`` splits the population into chunks, runs ``task.rollouts`` on Ray
workers with the task put in the object store once, and returns the same
``(rewards, outcomes)`` as ``task.rollouts(thetas)`` in this process, bit for bit: a chunk
starting at row ``a`` is evaluated with ``start=a``, so every row draws its noise from its
own index. It connects to whatever ``ray.init`` was given (``address="auto"`` on a
cluster); without a running Ray it starts a local one.

Any picklable object with a ``rollouts(thetas)`` method works (a user's own simulator).
If that method also takes ``seed``, ``iteration`` and ``start`` keyword arguments, they
are passed on, and the index rule above holds for it too.
"""

from __future__ import annotations

import inspect
from collections import OrderedDict
from typing import Any, Optional, Tuple

import numpy as np
import ray

__all__ = ["evaluate"]


def _takes_indices(obj: Any) -> bool:
    from . import _core

    if isinstance(obj, _core.Task):
        return True
    try:
        params = inspect.signature(obj.rollouts).parameters
    except (TypeError, ValueError):
        return False
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return True
    return all(name in params for name in ("seed", "iteration", "start"))


# Rebuilding a task from its pickle can cost more than a chunk of rollouts (the table-tennis
# task re-runs its imitation learning: about 30 ms), so each worker keeps the tasks it has
# unpickled, and the driver reuses the object-store copy of an immutable built-in task.
_WORKER_TASKS: "OrderedDict[str, Any]" = OrderedDict()
_DRIVER_REFS: "OrderedDict[int, Tuple[Any, Any]]" = OrderedDict()
_CACHE_SIZE = 4


@ray.remote
def _rollouts(boxed: list, thetas: np.ndarray, kwargs: dict) -> Tuple[np.ndarray, np.ndarray]:
    ref = boxed[0]  # boxed, so that Ray hands over the reference instead of the object
    key = ref.hex()
    task = _WORKER_TASKS.get(key)
    if task is None:
        task = ray.get(ref)
        _WORKER_TASKS[key] = task
        while len(_WORKER_TASKS) > _CACHE_SIZE:
            _WORKER_TASKS.popitem(last=False)
    rewards, outcomes = task.rollouts(thetas, **kwargs)
    return np.asarray(rewards, dtype=np.float64), np.asarray(outcomes, dtype=np.float64)


def _put(task: Any):
    from . import _core

    if not isinstance(task, _core.Task):
        return ray.put(task)  # a user's object may change between calls
    hit = _DRIVER_REFS.get(id(task))
    if hit is not None and hit[0] is task:
        return hit[1]
    ref = ray.put(task)
    _DRIVER_REFS[id(task)] = (task, ref)
    while len(_DRIVER_REFS) > _CACHE_SIZE:
        _DRIVER_REFS.popitem(last=False)
    return ref


def evaluate(
    task: Any,
    thetas: Any,
    chunks: Optional[int] = None,
    *,
    seed: int = 0,
    iteration: int = 0,
) -> Tuple[np.ndarray, np.ndarray]:
    """Evaluates every row of ``thetas`` with ``task.rollouts`` on Ray workers.

    ``chunks`` is the number of Ray tasks (default: the cluster's CPU count, at most one
    per row). Returns ``(rewards (N,), outcomes (N, m))`` as float64 arrays.
    """
    thetas = np.asarray(thetas, dtype=np.float64)
    if thetas.ndim != 2:
        raise ValueError(f"thetas has shape {thetas.shape}, expected (N, d)")
    n = thetas.shape[0]
    if n == 0:
        raise ValueError("thetas is empty")
    if not hasattr(task, "rollouts"):
        raise ValueError(f"{type(task).__name__} has no rollouts(thetas) method")
    if not ray.is_initialized():
        ray.init()
    if chunks is None:
        chunks = max(1, int(ray.cluster_resources().get("CPU", 1)))
    if not isinstance(chunks, (int, np.integer)) or chunks < 1:
        raise ValueError(f"chunks must be a positive integer, got {chunks!r}")
    chunks = int(min(chunks, n))
    indexed = _takes_indices(task)
    task_ref = _put(task)
    bounds = np.linspace(0, n, chunks + 1).round().astype(int)
    futures = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        kwargs = dict(seed=seed, iteration=iteration, start=int(a)) if indexed else {}
        futures.append(_rollouts.remote([task_ref], thetas[a:b], kwargs))
    parts = ray.get(futures)
    rewards = np.concatenate([p[0] for p in parts])
    outcomes = np.concatenate([np.atleast_2d(p[1]).reshape(len(p[0]), -1) for p in parts])
    return rewards, outcomes
