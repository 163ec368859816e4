"""A run's learning curves, one row per update, to JSONL or CSV, and their plot.

>>> import numpy as np, empowered as em, tempfile, os
>>> path = os.path.join(tempfile.mkdtemp(), "run.jsonl")
>>> es = em.Reps(em.Gaussian(np.zeros(2), np.eye(2)), seed=1)
>>> log = em.Logger(path)
>>> _ = es.optimize(lambda x: -(x ** 2).sum(axis=1), iterations=5, callback=log)
>>> [row["iteration"] for row in em.Logger.load(path)]
[1, 2, 3, 4, 5]

Each row is written and flushed as soon as its update finishes, so an interrupted run
keeps every finished row.
"""

import csv
import io
import json
import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np

COLUMNS = [
    "iteration",
    "evaluations",
    "value_best",
    "value_mean",
    "value_median",
    "fbest",
    "policy_entropy",
    "outcome_entropy",
    "kl",
    "epsilon",
    "eta",
    "status",
    "clamped_outcomes",
    "effective_sample_size",
]


def _number(x: Any) -> Optional[float]:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


class Logger:
    """Writes one row per update of an algorithm to ``path`` (``.jsonl`` or ``.csv``, from
    the suffix unless ``format`` says), truncating an existing file.

    Use it as the ``callback`` of ``optimize``, or call ``logger(algorithm, report)`` after
    each ``tell``. The columns (``COLUMNS``): the iteration (updates completed), the
    evaluations, the last population's best, mean and median value and the best so far
    (``fbest``), all in the caller's units (costs with ``minimize=True``); the policy
    entropy after the update and the outcome entropy of the last population
    (Kozachenko–Leonenko, k = 3, nats; empty without outcomes); the achieved KL and its
    bound ε; η; the solver status; the number of clamped outcomes; the weights' effective
    sample size. Non-finite numbers are written as null (JSONL) or empty (CSV).
    """

    def __init__(self, path: Union[str, Path], format: Optional[str] = None) -> None:
        self.path = Path(path)
        fmt = format or self.path.suffix.lstrip(".").lower()
        if fmt not in ("jsonl", "csv"):
            raise ValueError(f"format must be 'jsonl' or 'csv' (or a path ending so), got {fmt!r}")
        self.format = fmt
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "w", encoding="utf-8", newline="")
        self._csv: Optional[Any] = None
        self.rows: List[Dict[str, Any]] = []

    def row(self, algorithm: Any, report: Any) -> Dict[str, Any]:
        """The row of one update (without writing it)."""
        values = algorithm.last_values
        outcomes = algorithm.last_outcomes
        outcome_entropy = None
        if outcomes is not None and len(outcomes) > 3:
            from .metrics import knn_entropy

            outcome_entropy = _number(knn_entropy(outcomes.reshape(len(outcomes), -1), k=3))
        best = (np.min if algorithm.minimize else np.max)(values) if values is not None else None
        return {
            "iteration": int(algorithm.iteration),
            "evaluations": int(algorithm.evaluations),
            "value_best": _number(best),
            "value_mean": _number(None if values is None else np.mean(values)),
            "value_median": _number(None if values is None else np.median(values)),
            "fbest": _number(algorithm.result.fbest),
            "policy_entropy": _number(report.entropy_after),
            "outcome_entropy": outcome_entropy,
            "kl": _number(report.kl),
            "epsilon": _number(report.epsilon),
            "eta": _number(report.eta),
            "status": report.status,
            "clamped_outcomes": int(report.clamped_outcomes),
            "effective_sample_size": _number(report.effective_sample_size),
        }

    def __call__(self, algorithm: Any, report: Any) -> None:
        row = self.row(algorithm, report)
        self.rows.append(row)
        if self.format == "jsonl":
            self._file.write(json.dumps(row) + "\n")
        else:
            if self._csv is None:
                self._csv = csv.DictWriter(self._file, fieldnames=COLUMNS)
                self._csv.writeheader()
            self._csv.writerow({k: "" if v is None else v for k, v in row.items()})
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "Logger":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __getstate__(self) -> Dict[str, Any]:
        raise TypeError("a Logger holds an open file and does not pickle; pickle the algorithm")

    @staticmethod
    def load(path: Union[str, Path]) -> List[Dict[str, Any]]:
        """The rows of a JSONL or CSV log, numbers as floats or ints, missing as None."""
        path = Path(path)
        text = path.read_text(encoding="utf-8")
        if path.suffix.lower() == ".csv":
            rows = []
            for r in csv.DictReader(io.StringIO(text)):
                row: Dict[str, Any] = {}
                for k, v in r.items():
                    if v == "":
                        row[k] = None
                    elif k == "status":
                        row[k] = v
                    elif k in ("iteration", "evaluations", "clamped_outcomes"):
                        row[k] = int(v)
                    else:
                        row[k] = float(v)
                rows.append(row)
            return rows
        return [json.loads(line) for line in text.splitlines() if line.strip()]

    @staticmethod
    def plot(source: Union[str, Path, "Logger", List[Dict[str, Any]]], path: Union[None, str, Path] = None) -> Any:
        """The learning curves of a log (a path, a Logger or its rows) as a matplotlib
        Figure: the values (best, mean and best so far) against evaluations, the policy
        and outcome entropies, and the achieved KL against its bound. Saved to ``path``
        when given. Needs matplotlib (``pip install matplotlib``)."""
        try:
            from matplotlib.figure import Figure
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Logger.plot needs matplotlib: pip install matplotlib") from e
        if isinstance(source, Logger):
            rows = source.rows
        elif isinstance(source, list):
            rows = source
        else:
            rows = Logger.load(source)
        if not rows:
            raise ValueError("the log has no rows to plot")

        def col(name: str) -> np.ndarray:
            return np.array([np.nan if r.get(name) is None else r[name] for r in rows], dtype=float)

        x = col("evaluations")
        fig = Figure(figsize=(11, 3.4), layout="constrained")
        ax = fig.subplots(1, 3)
        ax[0].plot(x, col("value_mean"), label="population mean")
        ax[0].plot(x, col("value_best"), label="population best", alpha=0.7)
        ax[0].plot(x, col("fbest"), label="best so far", linestyle="--")
        ax[0].set_xlabel("evaluations")
        ax[0].set_ylabel("value")
        ax[0].legend(fontsize=8)
        ax[1].plot(x, col("policy_entropy"), label="policy")
        if np.isfinite(col("outcome_entropy")).any():
            ax[1].plot(x, col("outcome_entropy"), label="outcomes (k-NN)")
        ax[1].set_xlabel("evaluations")
        ax[1].set_ylabel("entropy (nats)")
        ax[1].legend(fontsize=8)
        ax[2].plot(x, col("kl"), label="achieved KL")
        ax[2].plot(x, col("epsilon"), label="bound ε", linestyle=":")
        top = np.nanmax(np.concatenate([col("kl"), col("epsilon")]))
        if np.isfinite(top) and top > 0:
            ax[2].set_ylim(0.0, 1.15 * top)  # from 0, so the bound reads as a level
        ax[2].set_xlabel("evaluations")
        ax[2].set_ylabel("KL")
        ax[2].legend(fontsize=8)
        if path is not None:
            fig.savefig(str(path), dpi=110)
        return fig
