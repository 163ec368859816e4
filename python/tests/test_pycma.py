"""What a pycma user expects: stop() with named criteria, result (the best sample seen and
the counts), optimize(function, iterations=..., callback=...), minimize=True, and that the
state of all of it survives pickling and copy()."""

import math
import pickle

import numpy as np
import pytest

import empowered as em


def sphere(x):
    return ((x - 0.5) ** 2).sum(axis=1)


def episodic(minimize=False, **kw):
    dist = em.Gaussian(np.zeros(3), 0.25 * np.eye(3))
    out = {
        "reps": em.Reps(dist, population_size=16, seed=1, minimize=minimize, **kw),
        "more": em.More(dist, seed=1, minimize=minimize, **kw),
        "cmaes": em.CmaEs(np.zeros(3), 0.5, seed=1, minimize=minimize, **kw),
        "empowered": em.EmpoweredSkills(
            dist, [-2, -2], [2, 2], beta=0.1, population_size=16, seed=1, minimize=minimize,
            quadrature={"grid_points_per_dim": 16}, **kw,
        ),
    }
    return out


def evaluate(alg, x, f):
    if isinstance(alg, em.EmpoweredSkills):
        return f(x), x[:, :2]
    return f(x)


@pytest.mark.parametrize("name", ["reps", "more", "cmaes", "empowered"])
def test_minimize_flips_the_sense(name):
    """minimize=True on f goes where the default goes on −f, sample for sample."""
    lo, hi = episodic(minimize=True)[name], episodic()[name]
    for _ in range(4):
        x = lo.ask()
        np.testing.assert_array_equal(x, hi.ask())
        f = sphere(x)
        a = lo.tell(x, f, x[:, :2]) if name == "empowered" else lo.tell(x, f)
        b = hi.tell(x, -f, x[:, :2]) if name == "empowered" else hi.tell(x, -f)
        assert a.to_dict() == b.to_dict()
    assert lo.minimize and not hi.minimize
    assert lo.result.fbest == -hi.result.fbest
    np.testing.assert_array_equal(lo.result.xbest, hi.result.xbest)


@pytest.mark.parametrize("name", ["reps", "more", "cmaes", "empowered"])
def test_minimize_goes_downhill(name):
    alg = episodic(minimize=True, maxiter=30)[name]
    first = None
    alg.optimize(lambda x: evaluate(alg, x, sphere))
    assert alg.iteration == 30 and alg.stop() == {"maxiter": 30}
    r = alg.result
    first = sphere(np.zeros((1, 3)))[0]
    assert r.fbest < first
    assert r.fbest == pytest.approx(sphere(r.xbest[None, :])[0], rel=0, abs=0)
    assert np.linalg.norm(r.xfavorite - 0.5) < np.linalg.norm(np.zeros(3) - 0.5)


def test_result_tracks_the_best_sample_and_the_counts():
    alg = em.Reps(em.Gaussian(np.zeros(2), np.eye(2)), population_size=10, seed=3)
    assert alg.result.xbest is None and alg.result.evaluations == 0
    best, best_x, best_eval = -math.inf, None, 0
    for it in range(5):
        x = alg.ask()
        r = -((x - 1.0) ** 2).sum(axis=1)
        i = int(np.argmax(r))
        if r[i] > best:
            best, best_x, best_eval = r[i], x[i].copy(), it * 10 + i + 1
        alg.tell(x, r)
    res = alg.result
    assert res.fbest == best and res.evals_best == best_eval
    np.testing.assert_array_equal(res.xbest, best_x)
    assert res.evaluations == 50 == alg.evaluations and res.iterations == 5
    np.testing.assert_array_equal(res.xfavorite, alg.distribution.mean)
    np.testing.assert_array_equal(res.stds, np.sqrt(np.diag(alg.distribution.cov)))
    assert res.cbest is None


def test_stop_criteria_are_named_with_their_settings():
    dist = em.Gaussian(np.zeros(2), np.eye(2))
    f = lambda x: -((x - 1.0) ** 2).sum(axis=1)  # noqa: E731
    assert em.Reps(dist, maxfevals=100).optimize(f, iterations=10).stop() == {"maxfevals": 100}
    # ftarget in the caller's units, for both senses.
    hit = em.Reps(dist, ftarget=-0.5, seed=2).optimize(f, iterations=50)
    assert hit.stop() == {"ftarget": -0.5} and hit.result.fbest >= -0.5
    low = em.Reps(dist, ftarget=0.5, minimize=True, seed=2).optimize(lambda x: -f(x), iterations=50)
    assert low.stop() == {"ftarget": 0.5} and low.result.fbest <= 0.5
    # A flat function: tolfun after 10 + ⌈30·d/N⌉ iterations.
    flat = em.Reps(dist, population_size=30, seed=1).optimize(lambda x: np.zeros(len(x)), iterations=40)
    assert "tolfun" in flat.stop() and flat.iteration == 12
    # tolx, when every standard deviation is below it.
    tight = em.Reps(em.Gaussian(np.zeros(2), 1e-26 * np.eye(2)))
    assert tight.stop() == {"tolx": 1e-11}
    with pytest.raises(ValueError, match="needs a bound"):
        em.Reps(dist).optimize(f)
    with pytest.raises(ValueError, match="maxiter must be ≥ 0"):
        em.Reps(dist, maxiter=-1)
    with pytest.raises(ValueError, match="tolfun must be a finite number"):
        em.Reps(dist, tolfun=float("nan"))


def test_cmaes_reports_its_own_termination_criteria():
    es = em.CmaEs(np.ones(2), 0.5, seed=1, tolfun=None, tolx=None)
    es.optimize(lambda x: -(x ** 2).sum(axis=1), iterations=2000)
    stop = es.stop()
    assert stop and es.iteration < 2000
    assert set(stop) & {"tolfun", "tolx", "conditioncov", "stagnation"}


def test_diversity_target_stops_empowered_skills():
    dist = em.Gaussian(np.zeros(2), 0.2 * np.eye(2))
    es = em.EmpoweredSkills(dist, [-3, -3], [3, 3], beta=1.0, seed=0, diversity_target=-1.0,
                            quadrature={"grid_points_per_dim": 16})
    es.optimize(lambda x: (-(x ** 2).sum(axis=1), x), iterations=20)
    h = em.metrics.knn_entropy(es.last_outcomes, k=3)
    assert es.stop() == {"diversity_target": -1.0} and h >= -1.0 and es.iteration == 1


def test_callbacks_run_after_every_update_and_can_stop():
    dist = em.Gaussian(np.zeros(2), np.eye(2))
    seen = []

    def cb(alg, report):
        seen.append((alg.iteration, report.iteration))
        return alg.iteration == 3

    em.Reps(dist).optimize(lambda x: -(x ** 2).sum(axis=1), iterations=10, callback=[cb])
    assert seen == [(1, 0), (2, 1), (3, 2)]
    with pytest.raises(ValueError, match="needs outcomes"):
        em.EmpoweredSkills(dist, [-1, -1], [1, 1]).optimize(lambda x: np.zeros(len(x)), iterations=1)


def test_contextual_optimize_result_and_minimize():
    dist = em.Gaussian(np.zeros(2), 0.1 * np.eye(2))
    rng = np.random.default_rng(0)
    contexts = lambda it: rng.uniform(-1, 1, size=(30, 2))  # noqa: E731
    cost = lambda th, c: ((th - c) ** 2).sum(axis=1)  # noqa: E731
    alg = em.ContextualReps(dist, 2, seed=1, minimize=True, maxiter=8)
    alg.optimize(cost, contexts)
    r = alg.result
    assert alg.stop() == {"maxiter": 8} and r.evaluations == 240 and r.cbest.shape == (2,)
    assert r.fbest == pytest.approx(cost(r.xbest[None], r.cbest[None])[0], abs=0)
    assert np.abs(alg.gain - np.eye(2)).max() < np.abs(np.zeros((2, 2)) - np.eye(2)).max()


@pytest.mark.parametrize("name", ["reps", "more", "cmaes", "empowered"])
def test_pickle_and_copy_keep_the_python_state(name):
    alg = episodic(minimize=True, maxiter=7)[name]
    alg.optimize(lambda x: evaluate(alg, x, sphere), iterations=3)
    for other in (pickle.loads(pickle.dumps(alg)), alg.copy()):
        assert type(other) is type(alg) and other.minimize
        assert other.result._replace(stop={}) .fbest == alg.result.fbest
        assert other.stop_options == alg.stop_options and other.evaluations == alg.evaluations
        other.optimize(lambda x: evaluate(other, x, sphere))
        assert other.iteration == 7 and alg.iteration == 3
    twin = alg.copy()
    alg.optimize(lambda x: evaluate(alg, x, sphere))
    twin.optimize(lambda x: evaluate(twin, x, sphere))
    np.testing.assert_array_equal(alg.result.xbest, twin.result.xbest)
    np.testing.assert_array_equal(alg.distribution.cov, twin.distribution.cov)


def test_update_report_pickles_with_every_field():
    alg = episodic()["empowered"]
    x = alg.ask()
    report = alg.tell(x, -sphere(x), x[:, :2])
    copy = pickle.loads(pickle.dumps(report))
    assert isinstance(copy, em.UpdateReport) and copy == report
    assert copy.to_dict() == report.to_dict()
    np.testing.assert_array_equal(copy.weights, report.weights)
    cma = episodic()["cmaes"]
    x = cma.ask()
    r = cma.tell(x, -sphere(x))
    assert pickle.loads(pickle.dumps(r)).eta is None
