"""Empowered Skills and REPS on gymnasium's MuJoCo ``Reacher-v5``: two ways to reach.

The policy is an open-loop torque profile: each of the two joints gets
``tanh(Σ_k θ_jk ψ_k(t))`` with ``n_basis`` normalised Gaussian bumps ψ_k over the
50-step episode, so θ has ``2·n_basis`` entries. As in the thesis's section 5.1, the reward
is the *final* distance of the fingertip to the target (in cm, negated) minus a control
cost 0.1·Σ_t ‖a_t‖² (at most 10, the cost of a 10 cm miss), and the outcome is where the *elbow* ends up: a
two-link arm reaches a point either elbow-up or elbow-down, so the elbow's spread is
the spread of ways to reach, not of misses. (Rewarding the summed distance and taking
the fingertip as outcome, as this example did before, let the fingertip swing away in the
last steps at little cost, and that swing was most of the measured spread.)

Both algorithms start from the same Gaussian and run ``optimize`` for the same budget
with an :class:`empowered.Logger`; the figure draws the final policies' arm postures,
and the printout gives the return, the elbow entropy and the share of elbow-up postures.
The numbers of the current build are in ``docs/reproductions/README.md``.

Any other environment plugs in the same way: write a picklable object with
``rollouts(thetas, seed=0, iteration=0, start=0) -> (rewards (N,), outcomes (N, m))``
(here :class:`ReacherTask`), declare an outcome box, and hand it to ``optimize`` (or to
``ask``/``tell``). The same object runs on a Ray cluster with
``empowered.ray.evaluate(task, thetas)``. ``gymnasium_pusher.py`` does the same on
``Pusher-v5``.

Run::

    python examples/gymnasium_reacher.py --out results/reacher
    python examples/gymnasium_reacher.py --ray          # evaluate every batch on Ray
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import empowered as em

REACH = 0.21  # link lengths 0.1 + 0.11 m: the fingertip stays in this disc
UPPER_ARM = 0.1  # the elbow stays on this circle
# Control cost per step and unit torque², so that the 50 steps cost at most 10 (a miss of
# 10 cm); gymnasium's own weight, 1, would let the control cost outweigh the distance.
CONTROL_WEIGHT = 0.1


class ReacherTask:
    """Reacher-v5 with an open-loop torque policy; a user's own simulator for empowered.

    Every episode starts from ``env.reset(seed=reset_seed)``: the same target and the same
    initial joint noise, so a rollout is a deterministic function of θ. The gymnasium
    environment is created lazily in each process and is not pickled. The outcome box is
    the square around the elbow's circle.
    """

    outcome_lower = np.array([-UPPER_ARM, -UPPER_ARM])
    outcome_upper = np.array([UPPER_ARM, UPPER_ARM])

    def __init__(self, n_basis: int = 4, reset_seed: int = 0):
        if n_basis < 1:
            raise ValueError("n_basis must be at least 1")
        self.n_basis = n_basis
        self.reset_seed = reset_seed
        self.horizon = 50
        t = np.linspace(0.0, 1.0, self.horizon)
        centres = np.linspace(0.0, 1.0, n_basis)
        width = 1.0 / max(n_basis - 1, 1)
        psi = np.exp(-0.5 * ((t[:, None] - centres[None, :]) / (0.5 * width)) ** 2)
        self.basis = psi / psi.sum(axis=1, keepdims=True)  # (horizon, n_basis)
        self._env = None

    @property
    def dim(self) -> int:
        return 2 * self.n_basis

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_env"] = None
        return state

    def _make_env(self):
        if self._env is None:
            import gymnasium as gym

            self._env = gym.make("Reacher-v5")
        return self._env

    def target(self) -> np.ndarray:
        env = self._make_env()
        env.reset(seed=self.reset_seed)
        return env.unwrapped.get_body_com("target")[:2].copy()

    def rollout(self, theta: np.ndarray):
        """(reward, elbow (2,), fingertip (2,)) of one episode."""
        env = self._make_env()
        env.reset(seed=self.reset_seed)
        torques = np.tanh(self.basis @ np.asarray(theta, dtype=np.float64).reshape(2, -1).T)
        control = 0.0
        for a in torques:
            _, _, terminated, truncated, _ = env.step(a)
            control -= CONTROL_WEIGHT * float(a @ a)
            if terminated or truncated:
                break
        u = env.unwrapped
        tip = u.get_body_com("fingertip")[:2].copy()
        elbow = u.data.body("body1").xpos[:2].copy()  # the frame of link 2 sits at the elbow
        distance = float(np.linalg.norm(tip - u.get_body_com("target")[:2]))
        return -100.0 * distance + control, elbow, tip

    def rollouts(self, thetas, seed: int = 0, iteration: int = 0, start: int = 0):
        # The episodes are deterministic, so seed/iteration/start do not change them; they
        # are accepted so that empowered.ray.evaluate treats this like the built-in tasks.
        rewards, elbows, _ = self.rollouts_with_tips(thetas)
        return rewards, elbows

    def rollouts_with_tips(self, thetas):
        thetas = np.asarray(thetas, dtype=np.float64)
        if thetas.ndim != 2 or thetas.shape[1] != self.dim:
            raise ValueError(f"thetas has shape {thetas.shape}, expected (N, {self.dim})")
        out = [self.rollout(t) for t in thetas]
        return np.array([r for r, _, _ in out]), np.array([e for _, e, _ in out]), np.array([t for _, _, t in out])


def elbow_up_share(elbows: np.ndarray, target: np.ndarray) -> float:
    """The share of postures whose elbow lies left of the line from the base to the target
    (one of the two ways a two-link arm reaches a point)."""
    cross = target[0] * elbows[:, 1] - target[1] * elbows[:, 0]
    return float(np.mean(cross > 0))


def run(
    algorithm: str,
    task: ReacherTask,
    iterations: int,
    population,
    beta: float,
    seed: int,
    out: Path,
    use_ray: bool = False,
):
    """Runs one algorithm with a Logger; returns its summary and final samples."""
    initial = em.Gaussian.isotropic(np.zeros(task.dim), 1.0)
    common = dict(epsilon=0.5, seed=seed)
    if population is not None:
        common["population_size"] = population
    if algorithm == "empowered":
        alg = em.EmpoweredSkills(initial, task.outcome_lower, task.outcome_upper, beta=beta, **common)
    else:
        alg = em.Reps(initial, **common)
    if use_ray:
        import empowered.ray

        def evaluate(thetas):
            return empowered.ray.evaluate(task, thetas, seed=seed, iteration=alg.iteration)
    else:
        evaluate = task.rollouts
    # optimize hands REPS only the rewards of the (rewards, outcomes) pair.
    with em.Logger(out / f"{algorithm}.jsonl") as log:
        alg.optimize(evaluate, iterations=iterations, callback=log)
    final = alg.distribution.sample(200, seed=seed + 1000)
    rewards, elbows, tips = task.rollouts_with_tips(final)
    return {
        "final_rewards": rewards,
        "final_elbows": elbows,
        "final_tips": tips,
        "policy_entropy": alg.distribution.entropy(),
        "elbow_entropy": em.metrics.knn_entropy(elbows, k=3),
        "elbow_up_share": elbow_up_share(elbows, task.target()),
        "best": alg.result.fbest,
        "population_size": alg.population_size,
    }


def plot(results: dict, target: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = {"reps": "REPS", "empowered": "Empowered Skills"}
    fig, axes = plt.subplots(1, 2, figsize=(10, 5.2))
    for ax, name in zip(axes, ("reps", "empowered")):
        res = results[name]
        ax.add_patch(plt.Circle((0, 0), REACH, fill=False, ls="--", color="0.7"))
        for e, t in zip(res["final_elbows"][:60], res["final_tips"][:60]):
            up = target[0] * e[1] - target[1] * e[0] > 0
            ax.plot([0, e[0], t[0]], [0, e[1], t[1]], color="tab:orange" if up else "tab:blue",
                    alpha=0.35, lw=1)
        ax.scatter([target[0]], [target[1]], marker="*", s=250, facecolors="none",
                   edgecolors="tab:red", linewidths=1.5, zorder=5, label="target")
        ax.set_title(
            f"{names[name]}: R = {res['final_rewards'].mean():.2f}, "
            f"H(elbow) = {res['elbow_entropy']:.2f}, elbow-up {100 * res['elbow_up_share']:.0f} %",
            fontsize=9,
        )
        ax.set_xlim(-0.23, 0.23)
        ax.set_ylim(-0.23, 0.23)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(loc="lower left", fontsize=8)
    fig.suptitle("Reacher-v5: final postures of 60 samples of each final policy "
                 "(orange elbow-up, blue elbow-down)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=40)
    p.add_argument("--population", type=int, default=None, help="default: the package's, 50 here")
    p.add_argument("--beta", type=float, default=1.0, help="Empowered Skills' β (cm of final distance per nat)")
    p.add_argument("--n-basis", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("results/reacher"))
    p.add_argument("--ray", action="store_true", help="evaluate every batch on Ray")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    task = ReacherTask(n_basis=args.n_basis)
    results = {}
    for name in ("reps", "empowered"):
        t0 = time.perf_counter()
        results[name] = run(name, task, args.iterations, args.population, args.beta, args.seed,
                            args.out, args.ray)
        res = results[name]
        print(
            f"{name:10s} final mean return {res['final_rewards'].mean():8.3f}, "
            f"elbow entropy {res['elbow_entropy']:7.3f}, "
            f"elbow-up {100 * res['elbow_up_share']:5.1f} %, "
            f"policy entropy {res['policy_entropy']:7.2f} ({time.perf_counter() - t0:.1f} s)"
        )
    png = args.out / "reacher_postures.png"
    plot(results, task.target(), png)
    em.Logger.plot(args.out / "empowered.jsonl", args.out / "empowered_curves.png")
    summary = {
        name: {
            "final_mean_return": float(r["final_rewards"].mean()),
            "elbow_entropy": float(r["elbow_entropy"]),
            "elbow_up_share": float(r["elbow_up_share"]),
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
