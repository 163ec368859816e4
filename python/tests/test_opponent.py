"""Skills against an opponent from Python: the match (the rally step of `reproduce
opponent`), the skill library (a file written by Rust, bit-identical samples), EXP3.S and
the minimax solver, and their refusals of bad input."""

import math
import pickle

import numpy as np
import pytest

import empowered as em

OPPONENTS = ["naive", "best_response"]


@pytest.fixture(scope="module")
def task():
    return em.tasks.TableTennis()


@pytest.fixture(scope="module")
def varied(task):
    # Wide enough that some returns fail: 40 draws of the initial search distribution.
    return task.initial_distribution().sample(40, seed=3)


@pytest.mark.parametrize("kind", OPPONENTS)
def test_a_deterministic_robot_loses_every_point_once_remembered(task, kind):
    memory = 5
    m = em.tasks.TableTennisMatch(opponent=kind, memory=memory)
    thetas = np.tile(task.initial_mean, (30, 1))
    won, landed, outcomes = m.play(thetas)
    assert won.dtype == bool and landed.dtype == bool and outcomes.shape == (30, 2)
    # Every return lands on the same point of the half ...
    assert landed.all() and (outcomes == outcomes[0]).all()
    # ... so after the first `memory` rallies (in fact after the first) the opponent
    # stands on it and reaches every ball.
    assert not won[memory:].any()
    assert not won[1:].any()
    assert m.rallies == 30 and m.history.shape == (memory, 2)
    np.testing.assert_allclose(m.opponent_position, outcomes[0], rtol=0, atol=1e-12)


def test_the_rallies_are_the_tasks_rollouts_played_in_order(task, varied):
    m = em.tasks.TableTennisMatch(seed=4)
    won, landed, outcomes, failures = m.play(varied, failures=True)
    rewards, task_outcomes, task_failures = task.rollouts(varied, seed=4, failures=True)
    assert outcomes.tolist() == task_outcomes.tolist()
    assert failures == task_failures and len(failures) == len(varied)
    assert all(f is None or isinstance(f, str) for f in failures)
    # A point lands only from a clean return; a failed one never wins.
    assert all(f is None for f, l in zip(failures, landed) if l)
    assert not (won & ~landed).any()
    assert landed.any() and not landed.all(), "the sample should hold clean and failed returns"
    # Two calls play the same match as one; reset replays it from rally 0.
    split = em.tasks.TableTennisMatch(seed=4)
    a = split.play(varied[:15])
    b = split.play(varied[15:])
    assert np.concatenate([a[0], b[0]]).tolist() == won.tolist()
    assert split.opponent_position.tolist() == m.opponent_position.tolist()
    split.reset()
    assert split.rallies == 0 and split.history.shape == (0, 2)
    assert split.play(varied)[0].tolist() == won.tolist()


def test_the_match_pickles_mid_game(varied):
    m = em.tasks.TableTennisMatch(opponent="naive", reach=0.25, memory=7, seed=2)
    m.play(varied[:20])
    copy = pickle.loads(pickle.dumps(m))
    assert (copy.opponent, copy.reach, copy.memory, copy.seed, copy.rallies) == ("naive", 0.25, 7, 2, 20)
    assert copy.opponent_position.tolist() == m.opponent_position.tolist()
    assert copy.play(varied[20:])[0].tolist() == m.play(varied[20:])[0].tolist()
    assert repr(m).startswith("TableTennisMatch(opponent=\"naive\"")


def test_a_skill_library_written_by_rust_loads_and_samples_bit_for_bit(skills_reference, tmp_path):
    ref = skills_reference
    path = tmp_path / "skills.json"
    path.write_text(ref["library"], encoding="utf-8")
    lib = em.SkillLibrary.load(path)
    assert (len(lib), lib.task, lib.dim) == (2, "table-tennis", 3)
    narrow, wide = lib.skills
    assert (narrow.name, wide.provenance) == ("narrow", "skills_reference: wide")
    assert narrow.mean_reward == 17.25 and narrow.successes == 48
    assert narrow.outcome_mean.tolist() == [0.1, 1.05] and narrow.outcome_std.tolist() == [0.02, 0.03]
    assert wide.mean.tolist() == [-1.0, 0.5, 2.0] and wide.cov[0, 1] == 0.3
    assert wide.distribution == em.Gaussian(wide.mean, wide.cov)
    assert lib.sample(0, 3, 2017).tolist() == ref["samples"]["skill_0"]
    assert lib.sample(1, 4, 9).tolist() == ref["samples"]["skill_1"]
    # Saved again, the file is the one Rust wrote, byte for byte.
    lib.save(tmp_path / "again.json")
    assert (tmp_path / "again.json").read_text(encoding="utf-8") == ref["library"]
    assert lib.to_json() == ref["library"]
    assert pickle.loads(pickle.dumps(lib)) == lib
    assert pickle.loads(pickle.dumps(narrow)) == narrow


def test_a_library_built_in_python_round_trips_and_samples_deterministically(tmp_path):
    skills = [
        em.Skill(f"s{i}", em.Gaussian.isotropic(np.full(4, float(i)), 0.1 * (i + 1)), 10.0 - i,
                 [0.1 * i, 1.0], [0.01, 0.02], 50, provenance=f"test {i}")
        for i in range(3)
    ]
    lib = em.SkillLibrary("toy", skills)
    lib.save(tmp_path / "skills.json")
    loaded = em.SkillLibrary.load(str(tmp_path / "skills.json"))
    assert loaded == lib and [s.name for s in loaded.skills] == ["s0", "s1", "s2"]
    a = loaded.sample(2, 6, seed=11)
    assert a.shape == (6, 4)
    assert a.tolist() == lib.sample(2, 6, seed=11).tolist()
    # Sample k does not depend on how many are drawn, and the seed and skill matter.
    assert lib.sample(2, 2, seed=11).tolist() == a[:2].tolist()
    assert lib.sample(2, 6, seed=12).tolist() != a.tolist()
    assert lib.sample(1, 6, seed=11).tolist() != a.tolist()
    assert lib.sample(0, 0).shape == (0, 4)


def test_exp3s_replays_the_rust_run_bit_for_bit(skills_reference):
    ref = skills_reference["exp3s"]
    s = em.Exp3S(3, horizon=60, switches=2, seed=5)
    assert (s.gamma, s.alpha) == (ref["gamma"], ref["alpha"])
    picks = []
    for t in range(60):
        i = s.ask()
        assert s.ask() == i  # asking twice before a tell gives the same skill
        won = t % 3 == 2 if i == 2 else t % 5 == 0
        s.tell(i, 1.0 if won else 0.0)
        picks.append(i)
    assert picks == ref["picks"]
    assert s.probabilities.tolist() == ref["probabilities"]
    assert s.episodes == 60 and len(s) == 3


def test_exp3s_learns_to_prefer_a_clearly_better_arm():
    # A stationary toy: arm 2 wins 80 % of points, arms 0 and 1 20 %.
    rng = np.random.default_rng(0)
    horizon = 2000
    s = em.Exp3S(3, horizon=horizon, switches=1, seed=1)
    late = np.zeros(3, dtype=int)
    for t in range(horizon):
        i = s.ask()
        s.tell(i, float(rng.random() < (0.8 if i == 2 else 0.2)))
        if t >= horizon // 2:
            late[i] += 1
    assert late[2] > 3 * max(late[0], late[1]), late
    p = s.probabilities
    assert p.argmax() == 2 and math.isclose(p.sum(), 1.0, rel_tol=0, abs_tol=1e-12)
    # Pickled mid-run, it continues with the same draws.
    copy = pickle.loads(pickle.dumps(s))
    for _ in range(20):
        i = s.ask()
        assert copy.ask() == i
        s.tell(i, 1.0)
        copy.tell(i, 1.0)
    assert copy.probabilities.tolist() == s.probabilities.tolist()


def test_solve_zero_sum_finds_the_mixed_strategy_and_certifies_it():
    strategy, value, gap = em.solve_zero_sum([[1.0, 0.0], [0.0, 1.0]])
    assert np.abs(strategy - 0.5).max() < 0.02 and 0.0 <= gap < 0.02
    assert value <= 0.5 <= value + gap
    # A dominant row is played almost always.
    strategy, value, _ = em.solve_zero_sum(np.array([[0.9, 0.8], [0.1, 0.2]]), iterations=5000)
    assert strategy[0] > 0.95


@pytest.mark.parametrize(
    "make, error, match",
    [
        (lambda: em.tasks.TableTennisMatch(opponent="smart"), ValueError, "naive"),
        (lambda: em.tasks.TableTennisMatch(reach=0.0), ValueError, "reach"),
        (lambda: em.tasks.TableTennisMatch(reach=float("nan")), ValueError, "reach"),
        (lambda: em.tasks.TableTennisMatch(memory=0), ValueError, "memory"),
        (lambda: em.tasks.TableTennisMatch(memory=-1), ValueError, "memory"),
        (lambda: em.tasks.TableTennisMatch(outcome="impact_speed"), ValueError, "landing point"),
        (lambda: em.tasks.TableTennisMatch(bogus=1), ValueError, "bogus"),
        (lambda: em.Exp3S(0, 10), ValueError, "skills"),
        (lambda: em.Exp3S(-1, 10), ValueError, "≥ 0"),
        (lambda: em.Exp3S(2, 0), ValueError, "horizon"),
        (lambda: em.Exp3S(2, 10, gamma=0.0), ValueError, "γ"),
        (lambda: em.Exp3S(2, 10, alpha=float("inf")), ValueError, "α"),
        (lambda: em.solve_zero_sum([[2.0]]), ValueError, r"\[0, 1\]"),
        (lambda: em.solve_zero_sum([[float("nan")]]), ValueError, r"\[0, 1\]"),
        (lambda: em.solve_zero_sum(np.zeros((0, 2))), ValueError, "non-empty"),
        (lambda: em.solve_zero_sum([0.5, 0.5]), ValueError, "shape"),
        (lambda: em.solve_zero_sum([[0.5]], iterations=0), ValueError, "iteration"),
        (lambda: em.Skill("a", "not a Gaussian", 1.0, [0.0], [1.0], 1), TypeError, "distribution"),
        (lambda: em.Skill("a", em.Gaussian.isotropic([0.0], 1.0), float("nan"), [0.0], [1.0], 1),
         ValueError, "mean_reward"),
        (lambda: em.Skill("a", em.Gaussian.isotropic([0.0], 1.0), 1.0, [0.0], [-1.0], 1), ValueError, "≥ 0"),
        (lambda: em.SkillLibrary("t", [1, 2]), TypeError, "skills"),
    ],
)
def test_bad_input_is_refused_with_a_clear_error(make, error, match):
    with pytest.raises(error, match=match):
        make()


def test_bad_calls_are_refused_and_leave_the_state_as_it_was(task, tmp_path):
    m = em.tasks.TableTennisMatch()
    with pytest.raises(ValueError, match="shape"):
        m.play(np.zeros((3, 5)))
    bad = np.tile(task.initial_mean, (3, 1))
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        m.play(bad)
    assert m.rallies == 0 and m.history.shape == (0, 2)

    s = em.Exp3S(2, 10)
    for skill, reward, match in [(2, 1.0, "does not exist"), (-1, 1.0, "≥ 0"), (0, 1.5, r"\[0, 1\]"),
                                 (0, float("nan"), r"\[0, 1\]")]:
        with pytest.raises(ValueError, match=match):
            s.tell(skill, reward)
    assert s.episodes == 0

    g = lambda d: em.Gaussian.isotropic(np.zeros(d), 1.0)  # noqa: E731
    two = em.Skill("two", g(2), 1.0, [0.0], [1.0], 1)
    three = em.Skill("three", g(3), 1.0, [0.0], [1.0], 1)
    with pytest.raises(ValueError, match="has 3 parameters"):
        em.SkillLibrary("t", [two, three])
    lib = em.SkillLibrary("t", [two])
    with pytest.raises(ValueError, match="does not exist"):
        lib.sample(1, 1)
    with pytest.raises(ValueError, match="≥ 0"):
        lib.sample(0, -1)
    with pytest.raises(OSError, match="missing.json"):
        em.SkillLibrary.load(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{", encoding="utf-8")
    with pytest.raises(ValueError, match="bad.json"):
        em.SkillLibrary.load(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="invalid pickled state"):
        em.SkillLibrary._from_state(b"{")
    with pytest.raises(ValueError, match="invalid pickled state"):
        em.Exp3S._from_state(b'{"config": {"gamma": 0.5, "alpha": 0.0}, "weights": [2.0], "seed": 0, "episodes": 0}')
