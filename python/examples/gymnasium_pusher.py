"""Empowered Skills and REPS on gymnasium's MuJoCo ``Pusher-v5``: where the object ends up.

The policy is an open-loop torque profile, as in ``gymnasium_reacher.py``: each of the 7
joints gets ``2·tanh(Σ_k θ_jk ψ_k(t))`` (the action range is ±2) with ``n_basis``
normalised Gaussian bumps over the 100-step episode, so θ ∈ R^(7·n_basis) (21 with the
default 3). The reward is the episode return as gymnasium defines it (the object's
distance to the goal, half the fingertip's distance to the object, and the control cost,
summed over the steps); the outcome is the object's final position (x, y) on the table,
whose top, x ∈ [−1, 1] and y ∈ [−0.5, 1.5], is the outcome box. Every episode starts from
``env.reset(seed=reset_seed)``, so a rollout is a deterministic function of θ.

Both algorithms run ``optimize`` for the same budget with an :class:`empowered.Logger`;
the figure shows where 200 samples of each final policy leave the object. The numbers of
the current build are in ``docs/reproductions/README.md``.

Run::

    python examples/gymnasium_pusher.py --out results/pusher
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import empowered as em


class PusherTask:
    """Pusher-v5 with an open-loop torque policy and the object's final position as outcome."""

    outcome_lower = np.array([-1.0, -0.5])
    outcome_upper = np.array([1.0, 1.5])

    def __init__(self, n_basis: int = 3, reset_seed: int = 0):
        if n_basis < 1:
            raise ValueError("n_basis must be at least 1")
        self.n_basis = n_basis
        self.reset_seed = reset_seed
        self.horizon = 100
        t = np.linspace(0.0, 1.0, self.horizon)
        centres = np.linspace(0.0, 1.0, n_basis)
        width = 1.0 / max(n_basis - 1, 1)
        psi = np.exp(-0.5 * ((t[:, None] - centres[None, :]) / (0.5 * width)) ** 2)
        self.basis = psi / psi.sum(axis=1, keepdims=True)
        self._env = None

    @property
    def dim(self) -> int:
        return 7 * self.n_basis

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_env"] = None
        return state

    def _make_env(self):
        if self._env is None:
            import gymnasium as gym

            self._env = gym.make("Pusher-v5")
        return self._env

    def start_and_goal(self):
        env = self._make_env()
        env.reset(seed=self.reset_seed)
        u = env.unwrapped
        return u.get_body_com("object")[:2].copy(), u.get_body_com("goal")[:2].copy()

    def rollout(self, theta: np.ndarray):
        env = self._make_env()
        env.reset(seed=self.reset_seed)
        torques = 2.0 * np.tanh(self.basis @ np.asarray(theta, dtype=np.float64).reshape(7, -1).T)
        total = 0.0
        for a in torques:
            _, reward, terminated, truncated, _ = env.step(a)
            total += float(reward)
            if terminated or truncated:
                break
        return total, env.unwrapped.get_body_com("object")[:2].copy()

    def rollouts(self, thetas, seed: int = 0, iteration: int = 0, start: int = 0):
        thetas = np.asarray(thetas, dtype=np.float64)
        if thetas.ndim != 2 or thetas.shape[1] != self.dim:
            raise ValueError(f"thetas has shape {thetas.shape}, expected (N, {self.dim})")
        out = [self.rollout(t) for t in thetas]
        return np.array([r for r, _ in out]), np.array([o for _, o in out])


def run(algorithm: str, task: PusherTask, iterations: int, population, beta: float, seed: int,
        out: Path, final_samples: int = 200):
    initial = em.Gaussian.isotropic(np.zeros(task.dim), 1.0)
    common = {"seed": seed} if population is None else {"seed": seed, "population_size": population}
    if algorithm == "empowered":
        alg = em.EmpoweredSkills(initial, task.outcome_lower, task.outcome_upper, beta=beta, **common)
    else:
        alg = em.Reps(initial, **common)
    with em.Logger(out / f"{algorithm}.jsonl") as log:
        alg.optimize(task.rollouts, iterations=iterations, callback=log)
    rewards, objects = task.rollouts(alg.distribution.sample(final_samples, seed=seed + 1000))
    return {
        "final_rewards": rewards,
        "final_objects": objects,
        "object_entropy": em.metrics.knn_entropy(objects, k=3),
        "policy_entropy": alg.distribution.entropy(),
        "population_size": alg.population_size,
    }


def plot(results: dict, start: np.ndarray, goal: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    colours = {"reps": "tab:blue", "empowered": "tab:orange"}
    names = {"reps": "REPS", "empowered": "Empowered Skills"}
    for name in ("empowered", "reps"):
        res = results[name]
        o = res["final_objects"]
        ax.scatter(o[:, 0], o[:, 1], s=10, alpha=0.6, color=colours[name], zorder=3,
                   label=f"{names[name]}: H(o) = {res['object_entropy']:.2f}, "
                         f"R = {res['final_rewards'].mean():.1f}")
    ax.scatter(*start, marker="s", s=80, color="0.3", label="object start", zorder=4)
    ax.scatter(*goal, marker="*", s=250, facecolors="none", edgecolors="tab:red",
               linewidths=1.5, label="goal", zorder=5)
    ax.set_aspect("equal")
    ax.set_xlabel("object x (m)")
    ax.set_ylabel("object y (m)")
    ax.set_title("Pusher-v5: final object positions under each final policy", fontsize=9)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=30)
    p.add_argument("--population", type=int, default=None, help="default: the package's, 66 here")
    p.add_argument("--final-samples", type=int, default=200)
    p.add_argument("--beta", type=float, default=1.0, help="Empowered Skills' β (return per nat)")
    p.add_argument("--n-basis", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("results/pusher"))
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    task = PusherTask(n_basis=args.n_basis)
    results = {}
    for name in ("reps", "empowered"):
        t0 = time.perf_counter()
        results[name] = res = run(name, task, args.iterations, args.population, args.beta, args.seed, args.out,
                                    args.final_samples)
        print(
            f"{name:10s} final mean return {res['final_rewards'].mean():8.2f}, "
            f"object entropy {res['object_entropy']:7.3f}, "
            f"policy entropy {res['policy_entropy']:7.2f}, N = {res['population_size']} "
            f"({time.perf_counter() - t0:.1f} s)"
        )
    png = args.out / "pusher_objects.png"
    plot(results, *task.start_and_goal(), png)
    summary = {
        name: {
            "final_mean_return": float(r["final_rewards"].mean()),
            "object_entropy": float(r["object_entropy"]),
            "policy_entropy": float(r["policy_entropy"]),
            "population_size": int(r["population_size"]),
            "history": em.Logger.load(args.out / f"{name}.jsonl"),
        }
        for name, r in results.items()
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(f"wrote {png}")
    return results


if __name__ == "__main__":
    main()
