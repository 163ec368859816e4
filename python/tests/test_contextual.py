"""Contextual REPS and contextual Empowered Skills from Python: ask(contexts) / tell with
contexts, the two reductions (one fixed context gives REPS; β = 0 gives contextual REPS),
the KL bound, and bad input."""

import numpy as np
import pytest

import empowered as em


def contexts_for(iteration, n=30):
    i = np.arange(n)
    return np.stack(
        [((i * 7 + iteration) % 11) / 5.0 - 1.0, ((i * 3) % 13) / 6.0 - 1.0], axis=1
    )


def tracking_rewards(thetas, contexts):
    # θ should equal the context: the policy must learn the gain A = I.
    return -((thetas - contexts) ** 2).sum(axis=1)


def test_one_fixed_context_gives_reps():
    dist = em.Gaussian(np.zeros(3), 0.2 * np.eye(3))
    reps = em.Reps(dist, epsilon=0.5, population_size=25, seed=4)
    creps = em.ContextualReps(dist, 2, epsilon=0.5, seed=4)
    fixed = np.tile([0.3, -0.7], (25, 1))
    for _ in range(3):
        thetas = reps.ask()
        rewards = -((thetas - [0.5, -0.2, 0.1]) ** 2).sum(axis=1)
        a = reps.tell(thetas, rewards)
        b = creps.tell(thetas, fixed, rewards)
        np.testing.assert_allclose(b.weights, a.weights, rtol=0, atol=1e-6)
        assert b.kl <= 0.5 * (1 + 1e-9)
        # The policy features are constant on the batch: the gain stays 0 and the
        # conditional at that context is REPS's Gaussian.
        np.testing.assert_array_equal(creps.gain, np.zeros((3, 2)))
        g = reps.distribution
        np.testing.assert_allclose(creps.mean([0.3, -0.7]), g.mean, rtol=0, atol=1e-6)
        np.testing.assert_allclose(creps.cov, g.cov, rtol=1e-5, atol=1e-12)


def test_beta_zero_gives_contextual_reps():
    dist = em.Gaussian(np.zeros(2), 0.1 * np.eye(2))
    creps = em.ContextualReps(dist, 2, epsilon=0.4, seed=1)
    ces = em.ContextualEmpoweredSkills(
        dist, 2, [-2, -2], [2, 2], beta=0.0, epsilon=0.4, seed=1,
        quadrature={"grid_points_per_dim": 16},
    )
    for t in range(3):
        c = contexts_for(t)
        thetas = creps.ask(c)
        np.testing.assert_array_equal(thetas, ces.ask(c))
        rewards = tracking_rewards(thetas, c)
        a = creps.tell(thetas, c, rewards)
        b = ces.tell(thetas, c, rewards, thetas)
        np.testing.assert_allclose(b.weights, a.weights, rtol=0, atol=1e-6)
        np.testing.assert_allclose(ces.gain, creps.gain, rtol=0, atol=1e-6)


@pytest.mark.parametrize("which", ["reps", "empowered"])
def test_kl_bound_holds_and_the_context_map_is_learned(which):
    dist = em.Gaussian(np.zeros(2), 1.0 * np.eye(2))
    if which == "reps":
        alg = em.ContextualReps(dist, 2, epsilon=0.5, seed=3)
    else:
        alg = em.ContextualEmpoweredSkills(
            dist, 2, [-3, -3], [3, 3], beta=0.1, epsilon=0.5, seed=3,
            quadrature={"grid_points_per_dim": 16},
        )
    assert alg.dim == 2 and alg.context_dim == 2 and alg.iteration == 0
    assert isinstance(alg, em.ContextualSearchAlgorithm) and not isinstance(alg, em.SearchAlgorithm)
    for t in range(30):
        c = contexts_for(t, 40)
        thetas = alg.ask(c)
        assert thetas.shape == (40, 2) and thetas.dtype == np.float64
        rewards = tracking_rewards(thetas, c)
        report = (
            alg.tell(thetas, c, rewards)
            if which == "reps"
            else alg.tell(thetas, c, rewards, thetas)
        )
        assert report.kl <= 0.5 * (1 + 1e-9)
        assert abs(report.weights.sum() - 1.0) < 1e-9
    assert alg.iteration == 30
    assert repr(alg) == f"{type(alg).__name__}(dim=2, context_dim=2, iteration=30)"
    m = alg.mean([0.5, -0.5])
    assert abs(m[0] - 0.5) < 0.2 and abs(m[1] + 0.5) < 0.2
    g = alg.conditional([0.5, -0.5])
    np.testing.assert_allclose(g.mean, m)
    assert np.isfinite(alg.entropy)


def test_bad_input_is_a_value_error():
    dist = em.Gaussian(np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match="features"):
        em.ContextualReps(dist, 2, features="cubic")
    with pytest.raises(ValueError):
        em.ContextualReps(dist, 0)
    with pytest.raises(ValueError):
        em.ContextualReps(dist, 2, epsilon=-1.0)
    with pytest.raises(ValueError):
        em.ContextualReps(dist, 2, no_such_key=1)
    alg = em.ContextualReps(dist, 2)
    with pytest.raises(ValueError, match="contexts"):
        alg.ask(np.zeros((5, 3)))
    c = np.zeros((5, 2))
    thetas = alg.ask(c)
    with pytest.raises(ValueError):
        alg.tell(thetas, c[:4], np.zeros(5))
    with pytest.raises(ValueError):
        alg.tell(thetas, c, np.full(5, np.nan))
    with pytest.raises(ValueError):
        alg.mean([1.0])
    with pytest.raises(ValueError):
        em.ContextualEmpoweredSkills(dist, 2, [1, 1], [0, 0])


def contextual_pair():
    dist = em.Gaussian(np.zeros(2), 0.2 * np.eye(2))
    return {
        "reps": em.ContextualReps(dist, 2, features="quadratic", seed=3, minimize=True, maxiter=9),
        "empowered": em.ContextualEmpoweredSkills(
            dist, 2, [-2, -2], [2, 2], beta=0.5, seed=3, minimize=True, maxiter=9,
            quadrature={"grid_points_per_dim": 8},
        ),
    }


def contextual_step(alg, it):
    c = contexts_for(it)
    x = alg.ask(c)
    cost = -tracking_rewards(x, c)
    if isinstance(alg, em.ContextualEmpoweredSkills):
        return alg.tell(x, c, cost, np.clip(x, -2, 2))
    return alg.tell(x, c, cost)


@pytest.mark.parametrize("name", ["reps", "empowered"])
def test_contextual_pickle_and_copy_continue_bit_for_bit(name):
    import copy
    import pickle

    alg = contextual_pair()[name]
    contextual_step(alg, 0)
    contextual_step(alg, 1)
    restored = pickle.loads(pickle.dumps(alg))
    twins = [restored, alg.copy(), copy.deepcopy(alg)]
    for t in twins:
        assert type(t) is type(alg) and t.minimize and t.iteration == 2
        assert t.evaluations == alg.evaluations and t.result.fbest == alg.result.fbest
        np.testing.assert_array_equal(t.gain, alg.gain)
    for it in range(2, 4):
        reports = [contextual_step(a, it) for a in [alg, *twins]]
        assert all(r == reports[0] for r in reports[1:])
    for t in twins:
        np.testing.assert_array_equal(t.cov, alg.cov)
        np.testing.assert_array_equal(t.offset, alg.offset)
    # A copy is independent: stepping it leaves the original alone.
    before = alg.cov.copy()
    contextual_step(twins[1], 9)
    np.testing.assert_array_equal(alg.cov, before)
    assert twins[1].iteration == alg.iteration + 1


def test_corrupt_contextual_state_is_a_value_error():
    with pytest.raises(ValueError, match="invalid pickled state"):
        em._core.ContextualReps._from_state(b'{"config": 1}')
