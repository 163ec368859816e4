"""Do we drive pyribs right? Its arm-repertoire tutorial, then our algorithms on the same arm.

    python python/benchmarks/qd/arm_check.py --out results/qd

The tutorial (pyribs ``tutorials/arm_repertoire.ipynb``): 12 links of length 1, objective
−std(θ), the end effector as measures, a 10,000-cell CVT archive over [−12, 12]², 5
``EvolutionStrategyEmitter``s (x0 = 0, σ₀ = 0.1, ranker "2imp", θ bounded to [−π, π],
batch 30), 700 iterations = 105,000 evaluations. Its stored output fills 7,906 cells; the
check passes when ours is within 5 % of that. Then REPS, Empowered Skills (β = 1, and at
its diversity target of one link length), mixture Empowered Skills (β = 1, K₀ = 4) and
CMA-ES on the same arm with the same 105,000 evaluations (population 150 × 700), scored in
an archive with the same centroids: by 200 samples of the final policy (the comparison's
rule for a distribution) and by everything they evaluated. Writes ``<out>/arm_check.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from qd_methods import FINAL_SAMPLES, WITH_OUTCOMES, _ours  # noqa: E402
from qd_tasks import arm, arm_simulate  # noqa: E402

TUTORIAL_CELLS = 7906
TOLERANCE = 0.05


def cvt_archive(seed: int, centroids=None):
    from ribs.archives import CVTArchive

    return CVTArchive(
        solution_dim=12,
        centroids=10_000 if centroids is None else centroids,
        ranges=[(-12.0, 12.0), (-12.0, 12.0)],
        seed=seed,
    )


def tutorial(seed: int, iterations: int = 700):
    from ribs.emitters import EvolutionStrategyEmitter
    from ribs.schedulers import Scheduler

    archive = cvt_archive(seed)
    emitters = [
        EvolutionStrategyEmitter(
            archive,
            x0=np.zeros(12),
            sigma0=0.1,
            ranker="2imp",
            bounds=[(-np.pi, np.pi)] * 12,
            batch_size=30,
            seed=seed + k,
        )
        for k in range(5)
    ]
    scheduler = Scheduler(archive, emitters)
    for _ in range(iterations):
        sols = scheduler.ask()
        objs, meas = arm_simulate(sols)
        scheduler.tell(objs, meas)
    return archive


def ours_on_arm(name: str, centroids, seed: int, iterations: int):
    problem = arm()
    algo = _ours(problem, name, seed, problem.population)
    everything = cvt_archive(seed, centroids)
    for _ in range(iterations):
        x = algo.ask()
        theta = problem.mean0 + problem.std0 * x if name == "cmaes" else x
        theta = np.clip(theta, -np.pi, np.pi)
        objs, meas = arm_simulate(theta)
        if name in WITH_OUTCOMES:
            algo.tell(x, objs, meas)
        else:
            algo.tell(x, objs)
        everything.add(theta, objs, meas)
    x = algo.distribution.sample(FINAL_SAMPLES, seed=seed + 1)
    theta = problem.mean0 + problem.std0 * x if name == "cmaes" else x
    theta = np.clip(theta, -np.pi, np.pi)
    objs, meas = arm_simulate(theta)
    final = cvt_archive(seed, centroids)
    final.add(theta, objs, meas)
    return {
        "method": name,
        "final_cells": len(final),
        "final_best": float(final.stats.obj_max),
        "evaluated_cells": len(everything),
        "evaluated_qd_score_offset_pi": float(np.sum(everything.data()["objective"] + np.pi)),
    }


OURS = ("reps", "empowered", "empowered_target", "mixture", "cmaes")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=2017)
    p.add_argument("--out", type=Path, default=Path("results/qd"))
    p.add_argument("--iterations", type=int, default=700)
    p.add_argument("--methods", nargs="+", default=list(OURS), choices=list(OURS))
    args = p.parse_args(argv)
    if args.iterations < 1 or args.seed < 0:
        p.error("--iterations must be positive and --seed non-negative")
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    archive = tutorial(args.seed, args.iterations)
    seconds = time.perf_counter() - t0
    cells = len(archive)
    rel = abs(cells - TUTORIAL_CELLS) / TUTORIAL_CELLS
    report = {
        "tutorial_cells": cells,
        "tutorial_stored": TUTORIAL_CELLS,
        "relative_difference": rel,
        "within_5_percent": bool(rel <= TOLERANCE) if args.iterations == 700 else None,
        "tutorial_best": float(archive.stats.obj_max),
        "tutorial_qd_score_offset_pi": float(np.sum(archive.data()["objective"] + np.pi)),
        "tutorial_seconds": seconds,
        "ours": [
            ours_on_arm(m, archive.centroids, args.seed, args.iterations)
            for m in args.methods
        ],
    }
    (args.out / "arm_check.json").write_text(json.dumps(report, indent=1))
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
