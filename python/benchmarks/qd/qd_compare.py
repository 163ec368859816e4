"""Empowered Skills against Quality-Diversity (pyribs) on the same rollouts: one command.

    pip install './python[qd]'
    python python/benchmarks/qd/qd_compare.py --budget quick --out results/qd
    python python/benchmarks/qd/qd_compare.py --budget both --seeds 2017 1 2 --out results/qd

``quick`` is each problem's own budget (reaching 75 × 50 rollouts, table tennis 100 × 50,
the arm 700 × 150), ``full`` ten times that, for every method. Writes
``<out>/scores.json`` (every row of every problem, seed and budget), every method's raw
result set in ``<out>/solutions/`` (one ``.npz`` per problem, budget, seed and method,
reused by later runs: adding a method runs only that method and rescores every row of its
comparisons), ``<out>/table.md`` (means over seeds), the archive heatmaps side by side and coverage against rollouts per
problem and budget (``<out>/<problem>_<budget>_*.png``). ``--tiny`` shrinks every budget
to two iterations (for tests). See docs/qd-comparison.md for the settings and results.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from qd_methods import LABELS, METHODS, OUR_SETTINGS, PYRIBS_SETTINGS  # noqa: E402
from qd_score import MARGINS, elites, initial_reward, score  # noqa: E402
from qd_tasks import PROBLEMS  # noqa: E402
import qd_store  # noqa: E402

BUDGETS = {"quick": 1, "full": 10}


def parse(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--budget", choices=["quick", "full", "both"], default="quick")
    p.add_argument("--problems", nargs="+", default=list(PROBLEMS), choices=list(PROBLEMS))
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    p.add_argument("--seeds", nargs="+", type=int, default=[2017])
    p.add_argument("--out", type=Path, default=Path("results/qd"))
    p.add_argument("--tiny", action="store_true", help="two iterations per method (tests)")
    p.add_argument("--no-figures", action="store_true")
    args = p.parse_args(argv)
    if any(s < 0 for s in args.seeds):
        p.error("seeds must be non-negative integers")
    return args


def main(argv=None) -> int:
    args = parse(argv)
    try:
        import ribs  # noqa: F401
    except ImportError:
        print("pyribs is missing: pip install './python[qd]'", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    budgets = ["quick", "full"] if args.budget == "both" else [args.budget]
    path = args.out / "scores.json"
    # A long run never loses finished work: rows already in scores.json are kept and skipped.
    rows = json.loads(path.read_text()) if path.exists() else []
    done = {(r["problem"], r["budget"], r["seed"], r["method"]) for r in rows}
    for name in args.problems:
        problem = PROBLEMS[name]()
        for budget in budgets:
            n = problem.budget * BUDGETS[budget]
            if args.tiny:
                n = 2 * max(problem.population, 150)
            for seed in args.seeds:
                keys = [(name, budget, seed, m) for m in args.methods]
                if all(k in done for k in keys):
                    continue
                r0 = initial_reward(problem, seed)
                results = []
                for m in args.methods:
                    file = qd_store.path(args.out, name, budget, n, seed, m)
                    result = qd_store.load(file)
                    if result is None:
                        t0 = time.perf_counter()
                        result = METHODS[m](problem, n, seed, r0_floor(problem, seed))
                        qd_store.save(file, result)
                        print(f"{name} {budget} seed {seed} {m}: "
                              f"{time.perf_counter() - t0:.1f} s", flush=True)
                    results.append(result)
                new = score(problem, results, r0)
                for row in new:
                    row.update(problem=name, budget=budget, seed=seed, r0=r0, budget_rollouts=n)
                rows = [r for r in rows if (r["problem"], r["budget"], r["seed"]) != (name, budget, seed)]
                rows.extend(new)
                path.write_text(json.dumps(rows, indent=1))
                if not args.no_figures and seed == args.seeds[0]:
                    figures(problem, results, args.out / f"{name}_{budget}")
    (args.out / "table.md").write_text(table(rows))
    print(table(rows))
    return 0


def r0_floor(problem, seed) -> float:
    """CMA-MAE's threshold_min: the lowest reward of 200 initial samples (a stated choice)."""
    x = problem.initial_distribution().sample(200, seed=seed)
    if problem.theta_bounds is not None:
        x = np.clip(x, *problem.theta_bounds)
    rewards, _ = problem.evaluate(x, seed, 0)
    return float(np.min(rewards))


def table(rows) -> str:
    """Means (± standard deviation over seeds) per problem, budget and method."""
    out = []
    for name in dict.fromkeys(r["problem"] for r in rows):
        for budget in dict.fromkeys(r["budget"] for r in rows if r["problem"] == name):
            sel = [r for r in rows if r["problem"] == name and r["budget"] == budget]
            seeds = sorted({r["seed"] for r in sel})
            out.append(f"\n### {name}, {budget} budget ({sel[0]['budget_rollouts']} rollouts; "
                       f"seeds {', '.join(map(str, seeds))})\n")
            head = ["method", "QD-score", "coverage", "best reward"]
            for m in MARGINS:
                head += [f"good cells ({m:g})", f"good k-NN H ({m:g})"]
            head += ["evaluated coverage", "rollouts", "wall s"]
            out.append("| " + " | ".join(head) + " |")
            out.append("|" + "---|" * len(head))
            for method in dict.fromkeys(r["method"] for r in sel):
                rs = [r for r in sel if r["method"] == method]

                def f(key, fmt="{:.3g}"):
                    v = np.array([r[key] for r in rs], dtype=float)
                    v = v[np.isfinite(v)]
                    if len(v) == 0:
                        return "–"
                    s = fmt.format(v.mean())
                    return s + (f" ± {fmt.format(v.std(ddof=1))}" if len(v) > 1 else "")

                cells = [LABELS.get(method, method), f("qd_score"), f("coverage", "{:.1%}"),
                         f("best_reward")]
                for m in MARGINS:
                    cells += [f(f"good_cells_{m}", "{:.1f}"), f(f"good_knn_entropy_{m}", "{:.2f}")]
                cells += [f("evaluated_coverage", "{:.1%}"), f("rollouts", "{:.0f}"),
                          f("seconds", "{:.1f}")]
                out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def figures(problem, results, stem: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(results)
    fig, axes = plt.subplots(1, n, figsize=(2.6 * n, 2.9), squeeze=False)
    sets = [elites(problem, r) for r in results]
    # Colour: a reward's percentile among all elites of the comparison, since the rewards
    # span orders of magnitude (reaching: −4·10⁶ to −10³).
    pooled = np.sort(np.concatenate([rw for rw, _ in sets]))
    for ax, result, (rw, out) in zip(axes[0], results, sets):
        pct = 100.0 * np.searchsorted(pooled, rw, side="right") / max(len(pooled), 1)
        sc = ax.scatter(out[:, 0], out[:, 1], c=pct, s=4, marker="s", vmin=0, vmax=100,
                        cmap="viridis")
        ax.set_xlim(problem.lower[0], problem.upper[0])
        ax.set_ylim(problem.lower[1], problem.upper[1])
        ax.set_title(f"{LABELS[result.method]}\n{len(rw)} cells", fontsize=8)
        ax.tick_params(labelsize=6)
    fig.colorbar(sc, ax=axes[0].tolist(), shrink=0.8, label="reward percentile")
    fig.suptitle(f"{problem.name}: elites in the 50 × 50 outcome grid", fontsize=9, y=1.08)
    fig.savefig(f"{stem}_archives.png", dpi=130, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 3.2))
    for result in results:
        x, y = zip(*result.curve) if result.curve else ([], [])
        ax.plot(x, y, label=LABELS[result.method])
    ax.set_xlabel("rollouts")
    ax.set_ylabel("cells ever reached (share)")
    ax.set_title(f"{problem.name}: coverage of everything evaluated", fontsize=9)
    ax.legend(fontsize=7)
    fig.savefig(f"{stem}_coverage.png", dpi=130, bbox_inches="tight")
    plt.close(fig)


SETTINGS = {**PYRIBS_SETTINGS, **OUR_SETTINGS}

if __name__ == "__main__":
    sys.exit(main())
