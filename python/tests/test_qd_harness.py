"""The Quality-Diversity comparison harness (python/benchmarks/qd) on a tiny budget."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import ribs  # noqa: F401  (the test extra installs pyribs, so CI runs these tests)


QD = Path(__file__).resolve().parents[1] / "benchmarks" / "qd"
sys.path.insert(0, str(QD))

import qd_compare  # noqa: E402
from qd_methods import Result  # noqa: E402
from qd_score import score  # noqa: E402
from qd_tasks import Problem, arm, arm_simulate  # noqa: E402


def _toy_problem():
    return Problem(
        name="toy",
        dim=2,
        mean0=np.zeros(2),
        std0=np.ones(2),
        lower=np.zeros(2),
        upper=np.ones(2),
        evaluate=lambda t, s, i: (-np.sum(t**2, axis=1), t),
        iterations=1,
        population=10,
        beta=1.0,
        epsilon=0.5,
        sigma0=1.0,
    )


def test_scoring_counts_cells_and_qd_score_by_hand():
    p = _toy_problem()
    # Two points in one cell (the better one is kept), one in another, one outside the box
    # and one on its boundary (a failed rollout's stand-in): both left out.
    out = np.array([[0.01, 0.01], [0.015, 0.012], [0.51, 0.51], [1.5, 0.5], [0.3, 0.0]])
    a = Result("a", out.copy(), np.array([-1.0, -0.5, -2.0, 0.0, 0.0]), out, 5, 0.0)
    b = Result("b", out[:1].copy(), np.array([-3.0]), out[:1], 1, 0.0)
    rows = {r["method"]: r for r in score(p, [a, b], r0=-3.0)}
    # Offset: the lowest reward of any solution (−3); best over elites: −0.5.
    assert rows["a"]["offset"] == -3.0
    assert rows["a"]["best_any"] == -0.5
    assert rows["a"]["coverage"] == pytest.approx(2 / 2500)
    assert rows["a"]["qd_score"] == pytest.approx((-0.5 + 3) + (-2.0 + 3))
    assert rows["b"]["qd_score"] == pytest.approx(0.0)
    # Good at 10 %: R ≥ −0.5 − 0.1·(−0.5 + 3) = −0.75: one elite of a, none of b.
    assert rows["a"]["good_cells_0.1"] == 1
    assert rows["b"]["good_cells_0.1"] == 0
    assert np.isnan(rows["a"]["good_knn_entropy_0.1"])  # fewer than 5 good elites


def test_arm_matches_the_tutorials_forward_kinematics():
    objs, meas = arm_simulate(np.zeros((1, 12)))
    assert objs[0] == 0.0 and meas[0] == pytest.approx([12.0, 0.0])
    t = np.zeros((1, 12))
    t[0, 0] = np.pi / 2
    _, meas = arm_simulate(t)
    assert meas[0] == pytest.approx([0.0, 12.0], abs=1e-12)
    assert arm().budget == 105_000


def test_the_harness_runs_every_method_and_is_reproducible(tmp_path):
    args = ["--tiny", "--no-figures", "--problems", "reaching", "table-tennis", "arm"]
    assert qd_compare.main(args + ["--out", str(tmp_path / "a")]) == 0
    assert qd_compare.main(args + ["--out", str(tmp_path / "b")]) == 0
    a = json.loads((tmp_path / "a" / "scores.json").read_text())
    b = json.loads((tmp_path / "b" / "scores.json").read_text())
    assert len(a) == 3 * len(qd_compare.METHODS)
    for ra, rb in zip(a, b):
        for key in ra:
            if key != "seconds":
                assert ra[key] == rb[key] or (ra[key] != ra[key] and rb[key] != rb[key]), key
        assert 0.0 < ra["coverage"] <= 1.0
        assert ra["qd_score"] >= 0.0
        assert ra["rollouts"] >= ra["budget_rollouts"]
    table = (tmp_path / "a" / "table.md").read_text()
    assert "MAP-Elites" in table and "Empowered Skills" in table
    for label in ("Empowered Skills (target)", "mixture Empowered Skills"):
        assert f"| {label} |" in table
    # Every method's raw result set is stored, one file per problem, budget, seed, method.
    stored = sorted(p.name for p in (tmp_path / "a" / "solutions").glob("*.npz"))
    assert len(stored) == 3 * len(qd_compare.METHODS)
    assert "arm_quick_300_2017_mixture.npz" in stored
    assert "reaching_quick_300_2017_empowered_target.npz" in stored


def test_adding_a_method_runs_only_that_method_and_rescores_every_row(tmp_path, capsys):
    base = ["--tiny", "--no-figures", "--problems", "arm", "--out", str(tmp_path)]
    assert qd_compare.main(base + ["--methods", "map_elites", "reps"]) == 0
    capsys.readouterr()
    assert qd_compare.main(base + ["--methods", "map_elites", "reps", "mixture"]) == 0
    ran = [line for line in capsys.readouterr().out.splitlines() if line.startswith("arm quick seed")]
    assert ran == [line for line in ran if line.startswith("arm quick seed 2017 mixture:")] and len(ran) == 1
    rows = json.loads((tmp_path / "scores.json").read_text())
    assert sorted(r["method"] for r in rows) == ["map_elites", "mixture", "reps"]
    # Rescoring from the stored sets alone gives the same rows as the run that made them.
    (tmp_path / "scores.json").unlink()
    assert qd_compare.main(base + ["--methods", "map_elites", "reps", "mixture"]) == 0
    assert "arm quick seed" not in capsys.readouterr().out
    again = json.loads((tmp_path / "scores.json").read_text())
    assert again == rows


def test_the_harness_keeps_finished_rows(tmp_path, capsys):
    args = ["--tiny", "--no-figures", "--problems", "arm", "--methods", "reps", "--out", str(tmp_path)]
    assert qd_compare.main(args) == 0
    first = (tmp_path / "scores.json").read_text()
    capsys.readouterr()
    assert qd_compare.main(args) == 0
    assert "arm quick seed" not in capsys.readouterr().out  # nothing re-run
    assert (tmp_path / "scores.json").read_text() == first


def test_bad_seeds_are_refused():
    with pytest.raises(SystemExit):
        qd_compare.parse(["--seeds", "-1"])


@pytest.mark.parametrize("method", ["empowered_target", "mixture"])
def test_the_arm_check_runs_the_new_methods(method):
    import arm_check

    centroids = np.random.default_rng(0).uniform(-12.0, 12.0, size=(50, 2))
    row = arm_check.ours_on_arm(method, centroids, seed=0, iterations=2)
    assert row["method"] == method and 1 <= row["final_cells"] <= 50
    assert 1 <= row["evaluated_cells"] <= 50 and np.isfinite(row["final_best"])
