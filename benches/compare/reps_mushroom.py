"""Times MushroomRL's REPS core on the batch of `cargo bench -p empowered --bench update`
(N = 50, d = 30, reward -1e4 * |theta|^2, epsilon 0.5), single-threaded.

The core is MushroomRL's own code, loaded from the installed `mushroom-rl` package:
`REPS._update` (eta by SciPy's L-BFGS-B on the dual with its gradient, the weights) and
`GaussianCholeskyDistribution.mle` (the weighted fit and its Cholesky factor). Only the
two base classes they inherit from are stubbed, because importing the package pulls in
torch, OpenCV and pygame, which the update never calls.

Usage: reps_mushroom.py BATCH_JSON [REPEATS]. Prints one JSON object: the median time of
one update in seconds, the repeats and the versions.
"""

import importlib.util
import json
import sys
import time
import types

import numpy as np
import scipy


class _Serializable:
    """Stands for MushroomRL's base classes: only their save bookkeeping is called."""

    def __init__(self, *args, **kwargs):
        pass

    def _add_save_attr(self, **attrs):
        pass


def load_core():
    """REPS and GaussianCholeskyDistribution from the installed package's files."""
    spec = importlib.util.find_spec("mushroom_rl")
    root = spec.submodule_search_locations[0]
    stubs = {
        "mushroom_rl.algorithms.policy_search.black_box_optimization": {
            "BlackBoxOptimization": _Serializable
        },
        "mushroom_rl.utils.parameters": {"to_parameter": lambda v: (lambda: v)},
        "mushroom_rl.distributions.distribution": {"Distribution": _Serializable},
    }
    for name, attrs in stubs.items():
        parts = name.split(".")
        for i in range(1, len(parts) + 1):
            sys.modules.setdefault(".".join(parts[:i]), types.ModuleType(".".join(parts[:i])))
        for k, v in attrs.items():
            setattr(sys.modules[name], k, v)

    def module(name, rel):
        s = importlib.util.spec_from_file_location(name, f"{root}/{rel}")
        m = importlib.util.module_from_spec(s)
        sys.modules[name] = m
        s.loader.exec_module(m)
        return m

    reps = module(
        "mushroom_rl.algorithms.policy_search.black_box_optimization.reps",
        "algorithms/policy_search/black_box_optimization/reps.py",
    )
    sys.modules["mushroom_rl.distributions"].__path__ = [f"{root}/distributions"]
    gauss = module("mushroom_rl.distributions.gaussian", "distributions/gaussian.py")
    return reps.REPS, gauss.GaussianCholeskyDistribution


def main():
    batch = json.load(open(sys.argv[1]))
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 2000
    REPS, Dist = load_core()
    thetas = np.array(batch["thetas"])
    rewards = np.array(batch["rewards"])
    d = thetas.shape[1]

    class State:  # the two attributes REPS._update reads
        pass

    state = State()
    state._eps = lambda: batch["epsilon"]
    state.distribution = Dist(np.zeros(d), np.eye(d))
    times = []
    for _ in range(repeats):
        j = rewards.copy()  # _update shifts Jep in place
        t = time.perf_counter()
        REPS._update(state, j, thetas)
        times.append(time.perf_counter() - t)
    print(
        json.dumps(
            {
                "reps_s": float(np.median(times)),
                "repeats": repeats,
                "numpy": np.__version__,
                "scipy": scipy.__version__,
            }
        )
    )


if __name__ == "__main__":
    main()
