"""One ask + tell through Python against the same update in Rust, and pycma beside ours.

N = 50 samples, d = 30 parameters; Empowered Skills with 2-D outcomes on the default 64×64
grid and k = 20 features, β = 1e4. Each timed call starts from the same state (a copy of the
algorithm) and tells the rewards and outcomes of the batch that state asks for. The Rust
side of the same work (clone + ask + tell) is timed inside the extension
(``_core._time_ask_tell``) in blocks alternating with the Python calls, so that both see the
same load on a shared machine (call by call: Python, Rust, Python, ...); the criterion
benchmark times it standalone:

    cargo bench -p empowered --bench python_overhead      # the Rust side
    python python/benchmarks/bench_ask_tell.py             # this side (needs the bench extra: cma)

pycma and our CMA-ES run 300 iterations of the 30-D sphere with λ = 50, σ0 = 1; the time
of each iteration's ask + tell is recorded (the objective is evaluated outside the timer).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

# Single-threaded BLAS for pycma (our core is single-threaded too); on a shared 2-core
# machine OpenBLAS's threads made pycma's tell 15 times slower.
for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402

import empowered as em  # noqa: E402
from empowered import _core  # noqa: E402

N, D = 50, 30


def interleaved(py_step, rust_step, repeats: int):
    """Medians (µs) of the Python timings, the Rust timings and their paired differences,
    measured call by call in alternation so that each pair sees the same machine load."""
    py_step()
    rust_step(5)
    py_times, rust_times = [], []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        py_step()
        py_times.append(time.perf_counter_ns() - t0)
        rust_times.extend(rust_step(1))
    diffs = [p - r for p, r in zip(py_times, rust_times)]
    med = statistics.median
    return med(py_times) / 1e3, med(rust_times) / 1e3, med(diffs) / 1e3


def fixed_state(repeats: int) -> dict:
    dist = em.Gaussian.isotropic(np.zeros(D), 1.0)
    algs = {
        "Empowered Skills": em.EmpoweredSkills(dist, [-1, -1], [1, 1], beta=1e4, population_size=N),
        "REPS": em.Reps(dist, population_size=N),
        "CMA-ES": em.CmaEs(np.zeros(D), 1.0, population_size=N),
    }
    thetas = algs["Empowered Skills"].copy().ask()
    r = -1e4 * (thetas**2).sum(axis=1)
    o = np.tanh(0.5 * thetas[:, :2])
    out = {}
    for name, alg in algs.items():
        extra = (o,) if name == "Empowered Skills" else ()

        def py_step(alg=alg, extra=extra):
            e = alg.copy()
            e.tell(e.ask(), r, *extra)

        def rust_step(n, alg=alg, extra=extra):
            return _core._time_ask_tell(alg._core, r, *extra, repeats=n)

        out[name] = interleaved(py_step, rust_step, repeats)
    return out


def sphere(iterations: int) -> dict:
    out = {}
    ours = em.CmaEs(np.ones(D), 1.0, population_size=N, seed=1)
    t_ours = []
    for _ in range(iterations):
        t0 = time.perf_counter_ns()
        x = ours.ask()
        t1 = time.perf_counter_ns()
        f = -(x**2).sum(axis=1)
        t2 = time.perf_counter_ns()
        ours.tell(x, f)
        t_ours.append((t1 - t0) + (time.perf_counter_ns() - t2))
    out["empowered.CmaEs"] = statistics.median(t_ours) / 1e3
    try:
        import cma
    except ImportError:
        return out
    es = cma.CMAEvolutionStrategy(np.ones(D), 1.0, {"popsize": N, "seed": 1, "verbose": -9})
    t_cma = []
    for _ in range(iterations):
        t0 = time.perf_counter_ns()
        x = es.ask()
        t1 = time.perf_counter_ns()
        f = [float((xi**2).sum()) for xi in x]
        t2 = time.perf_counter_ns()
        es.tell(x, f)
        t_cma.append((t1 - t0) + (time.perf_counter_ns() - t2))
    out[f"pycma {cma.__version__}"] = statistics.median(t_cma) / 1e3
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=1000)
    p.add_argument("--iterations", type=int, default=300)
    args = p.parse_args(argv)
    fixed = fixed_state(args.repeats)
    print("| N = 50, d = 30: copy + ask + tell | Python (median) | Rust (median) | overhead (median of paired differences) |")
    print("|---|---|---|---|")
    for k, (py, rs, diff) in fixed.items():
        print(f"| {k} | {py:.1f} µs | {rs:.1f} µs | {diff:+.1f} µs ({100 * diff / rs:+.1f} %) |")
    print()
    print("| CMA-ES, 30-D sphere, λ = 50: ask + tell per iteration | median |")
    print("|---|---|")
    for k, v in sphere(args.iterations).items():
        print(f"| {k} | {v:.1f} µs |")


if __name__ == "__main__":
    main()
