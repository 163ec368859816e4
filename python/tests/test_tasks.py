import pickle

import numpy as np
import pytest

import empowered as em


@pytest.fixture(scope="module")
def tasks():
    return {
        "reaching": em.tasks.Reaching(),
        "landing": em.tasks.TableTennis(outcome="landing_point"),
        "speed": em.tasks.TableTennis(outcome="impact_speed"),
    }


def test_reaching_properties(tasks):
    t = tasks["reaching"]
    assert isinstance(t, em.tasks.Task) and repr(t) == f"Reaching(dim={t.dim}, outcome_dim=2)"
    assert t.name == "reaching" and t.outcome_dim == 2
    assert t.initial_mean.shape == (t.dim,) and t.initial_std.shape == (t.dim,)
    assert (t.initial_std > 0).all()
    assert (t.outcome_lower < t.outcome_upper).all()
    g = t.initial_distribution()
    np.testing.assert_array_equal(g.mean, t.initial_mean)
    np.testing.assert_allclose(np.diag(g.cov), t.initial_std**2)


def test_table_tennis_outcomes(tasks):
    land, speed = tasks["landing"], tasks["speed"]
    assert land.dim == speed.dim == 18
    assert land.outcome_dim == 2 and speed.outcome_dim == 1
    r, o = land.rollout(land.initial_mean)
    assert np.isfinite(r) and o.shape == (2,)
    r2, o2 = speed.rollout(speed.initial_mean)
    assert o2.shape == (1,) and o2[0] > 0
    with pytest.raises(ValueError, match="unknown variant"):
        em.tasks.TableTennis(outcome="spin")


def test_table_tennis_reward_shape_keywords():
    default = em.tasks.TableTennis()
    capped = em.tasks.TableTennis(reward_shape="capped", reward_cap_radius=0.1)
    assert default.config["reward_shape"] == "offset"
    assert capped.config["reward_shape"] == "capped" and capped.config["reward_cap_radius"] == 0.1
    # The imitated stroke lands within millimetres of the target: the full reward when
    # capped, slightly less with the default offset c = 2 m.
    r_capped, o_capped = capped.rollout(capped.initial_mean)
    r_default, o_default = default.rollout(default.initial_mean)
    assert r_capped == 20.0
    assert 19.9 < r_default < 20.0
    np.testing.assert_array_equal(o_capped, o_default)
    # Beyond the radius the capped reward is 20·c/d of the landing distance d.
    thetas = default.initial_distribution().sample(24, seed=5)
    rewards, outcomes = capped.rollouts(thetas, seed=1)
    d = np.hypot(outcomes[:, 0] - 0.45, outcomes[:, 1] - 1.15)
    landed = rewards > 0
    expected = np.where(d <= 0.1, 20.0, 2.0 / d)
    np.testing.assert_allclose(rewards[landed], expected[landed], rtol=1e-12)
    assert (d[landed] > 0.1).any()
    again = pickle.loads(pickle.dumps(capped))
    assert again.config == capped.config


def test_table_tennis_reward_shape_errors():
    with pytest.raises(ValueError, match="unknown variant `flat`"):
        em.tasks.TableTennis(reward_shape="flat")
    for c in (0.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="reward_cap_radius"):
            em.tasks.TableTennis(reward_shape="capped", reward_cap_radius=c)


@pytest.mark.parametrize("name", ["reaching", "landing", "speed"])
def test_rollouts_match_rollout_and_chunks(tasks, name):
    t = tasks[name]
    thetas = t.initial_distribution().sample(16, seed=2)
    rewards, outcomes = t.rollouts(thetas, seed=7, iteration=3)
    assert rewards.shape == (16,) and outcomes.shape == (16, t.outcome_dim)
    assert rewards.dtype == outcomes.dtype == np.float64
    assert np.isfinite(rewards).all() and np.isfinite(outcomes).all()
    for i in (0, 5, 15):
        r, o = t.rollout(thetas[i], seed=7, iteration=3, index=i)
        assert r == rewards[i] and np.array_equal(o, outcomes[i])
    r_a, o_a = t.rollouts(thetas[:9], seed=7, iteration=3, start=0)
    r_b, o_b = t.rollouts(thetas[9:], seed=7, iteration=3, start=9)
    np.testing.assert_array_equal(np.concatenate([r_a, r_b]), rewards)
    np.testing.assert_array_equal(np.concatenate([o_a, o_b]), outcomes)


def test_rollouts_are_repeatable():
    task = em.tasks.TableTennis()
    thetas = np.tile(task.initial_mean, (3, 1))
    a = task.rollouts(thetas, seed=1)
    b = task.rollouts(thetas, seed=1)
    np.testing.assert_array_equal(a[0], b[0])


@pytest.mark.parametrize("name", ["reaching", "landing"])
def test_bad_theta(tasks, name):
    t = tasks[name]
    with pytest.raises(ValueError, match=rf"thetas has shape \(2, {t.dim + 1}\), expected \(N, {t.dim}\)"):
        t.rollouts(np.zeros((2, t.dim + 1)))
    with pytest.raises(ValueError, match=rf"theta has shape \(3,\), expected \({t.dim},\)"):
        t.rollout(np.zeros(3))
    bad = np.tile(t.initial_mean, (2, 1))
    bad[1, 4] = np.inf
    with pytest.raises(ValueError, match="parameter 4 is not finite"):
        t.rollouts(bad)


def test_task_config_errors():
    with pytest.raises(ValueError, match="unknown field `links`"):
        em.tasks.Reaching(links=3)
    with pytest.raises(ValueError):
        em.tasks.Reaching(n_links=0)


@pytest.mark.parametrize("name", ["reaching", "speed"])
def test_task_pickle(tasks, name):
    t = tasks[name]
    u = pickle.loads(pickle.dumps(t))
    assert u.config == t.config
    thetas = t.initial_distribution().sample(4, seed=1)
    np.testing.assert_array_equal(u.rollouts(thetas, seed=2)[0], t.rollouts(thetas, seed=2)[0])


def test_reaching_config_keywords():
    t = em.tasks.Reaching(n_links=3, target=[2.0, 1.0])
    assert t.config["n_links"] == 3 and tuple(t.config["target"]) == (2.0, 1.0)
    r, o = t.rollout(t.initial_mean)
    assert np.isfinite(r) and o.shape == (2,)


def test_empowered_skills_on_reaching_improves_reward():
    task = em.tasks.Reaching()
    es = em.EmpoweredSkills(task.initial_distribution(), task.outcome_lower, task.outcome_upper,
                            beta=30.0, epsilon=0.5, population_size=30, seed=1)
    first = None
    for it in range(15):
        thetas = es.ask()
        rewards, outcomes = task.rollouts(thetas, seed=1, iteration=it)
        if first is None:
            first = np.median(rewards)
        report = es.tell(thetas, rewards, outcomes)
        assert report.kl <= 0.5 * (1 + 1e-9)
    assert np.median(rewards) > first
