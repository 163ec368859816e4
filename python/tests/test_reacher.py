"""The gymnasium/MuJoCo examples (Reacher-v5, Pusher-v5) on a tiny budget."""

import importlib.util
import json
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("mujoco")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load_example(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # so that pickle finds the task class by its module
    spec.loader.exec_module(mod)
    return mod


def test_reacher_task_is_deterministic_and_picklable():
    mod = load_example("gymnasium_reacher")
    task = mod.ReacherTask(n_basis=3)
    thetas = np.random.default_rng(0).normal(size=(4, task.dim))
    r, elbows, tips = task.rollouts_with_tips(thetas)
    assert r.shape == (4,) and elbows.shape == (4, 2) and np.isfinite(r).all()
    # The elbow stays on the upper arm's circle, the fingertip in the reach disc.
    np.testing.assert_allclose(np.linalg.norm(elbows, axis=1), mod.UPPER_ARM, rtol=1e-6)
    assert (np.linalg.norm(tips, axis=1) <= mod.REACH + 1e-6).all()
    # The reward is the final distance in cm plus the control cost (≤ 0).
    d = np.linalg.norm(tips - task.target(), axis=1)
    assert (r <= -100 * d + 1e-9).all() and (r >= -100 * d - 50 * 0.1 * 2).all()
    r2, o2 = pickle.loads(pickle.dumps(task)).rollouts(thetas)
    np.testing.assert_array_equal(r, r2)
    np.testing.assert_array_equal(elbows, o2)


def test_reacher_example_runs_and_plots(tmp_path):
    mod = load_example("gymnasium_reacher")
    results = mod.main(["--iterations", "3", "--population", "10", "--out", str(tmp_path)])
    for png in ("reacher_postures.png", "empowered_curves.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((tmp_path / "summary.json").read_text())
    for name in ("reps", "empowered"):
        assert [h["iteration"] for h in summary[name]["history"]] == [1, 2, 3]
        assert all(h["kl"] <= 0.5 * (1 + 1e-9) for h in summary[name]["history"])
        assert np.isfinite(summary[name]["final_mean_return"])
        assert 0.0 <= summary[name]["elbow_up_share"] <= 1.0
        assert results[name]["final_elbows"].shape == (200, 2)


def test_pusher_example_runs_and_plots(tmp_path):
    mod = load_example("gymnasium_pusher")
    task = mod.PusherTask()
    assert task.dim == 21
    r, o = task.rollouts(np.zeros((2, 21)))
    np.testing.assert_array_equal(r[0], r[1])
    assert (o >= task.outcome_lower).all() and (o <= task.outcome_upper).all()
    results = mod.main(["--iterations", "1", "--population", "8", "--final-samples", "8",
                        "--out", str(tmp_path)])
    assert (tmp_path / "pusher_objects.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["empowered"]["population_size"] == 8
    assert results["reps"]["final_objects"].shape == (8, 2)
