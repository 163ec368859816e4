"""Every method's raw result, one ``.npz`` per (problem, budget, seed, method) beside
``scores.json``, so that adding a method only runs the new one and rescores the rest.

The QD-score's offset and the margins' best reward R* are per comparison (problem, seed,
budget): a new method can change every row's score, so scoring always reads every method's
stored result set, never the old rows.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from qd_methods import Result


def path(out: Path, problem: str, budget: str, rollouts: int, seed: int, method: str) -> Path:
    """``<out>/solutions/<problem>_<budget>_<rollouts>_<seed>_<method>.npz`` (the rollouts
    keep a ``--tiny`` run apart from the budget it shrinks)."""
    return out / "solutions" / f"{problem}_{budget}_{rollouts}_{seed}_{method}.npz"


def save(file: Path, result: Result) -> None:
    file.parent.mkdir(parents=True, exist_ok=True)
    curve = np.asarray(result.curve, dtype=float).reshape(-1, 2)
    tmp = file.with_name(file.name + ".tmp.npz")
    np.savez_compressed(
        tmp,
        method=np.array(result.method),
        thetas=result.thetas,
        rewards=result.rewards,
        outcomes=result.outcomes,
        rollouts=np.array(result.rollouts),
        seconds=np.array(result.seconds),
        curve=curve,
    )
    tmp.replace(file)  # a run stopped mid-write leaves no truncated file


def load(file: Path) -> Optional[Result]:
    if not file.exists():
        return None
    with np.load(file) as z:
        return Result(
            method=str(z["method"]),
            thetas=np.asarray(z["thetas"], dtype=float),
            rewards=np.asarray(z["rewards"], dtype=float),
            outcomes=np.asarray(z["outcomes"], dtype=float),
            rollouts=int(z["rollouts"]),
            seconds=float(z["seconds"]),
            curve=[(int(r), float(c)) for r, c in z["curve"]],
        )
