import pickle

import numpy as np
import pytest

import empowered as em
from conftest import toy_rewards


def make_all(dist):
    return {
        "reps": em.Reps(dist, epsilon=0.5, population_size=12, seed=0),
        "more": em.More(dist, epsilon=0.5, population_size=12, seed=0),
        "cmaes": em.CmaEs(dist.mean, 0.5, population_size=12, seed=0),
        "empowered": em.EmpoweredSkills(
            dist, [-1, -1], [1, 1], beta=1.0, epsilon=0.5, population_size=12, seed=0,
            quadrature={"grid_points_per_dim": 16},
        ),
        "empowered_finite": em.EmpoweredSkills(dist, categories=4, population_size=12, seed=0),
        "mixture": em.MixtureEmpoweredSkills(
            dist, [-1, -1], [1, 1], components=2, beta=1.0, epsilon=0.5, population_size=12, seed=0,
            quadrature={"grid_points_per_dim": 16},
        ),
    }


ALL = ["reps", "more", "cmaes", "empowered", "empowered_finite", "mixture"]


def covariance(alg):
    """The covariance of a Gaussian distribution; every component's of a mixture."""
    d = alg.distribution
    return d.covs if isinstance(d, em.GaussianMixture) else d.cov


def outcomes_for(name, thetas):
    if name in ("empowered", "mixture"):
        return thetas[:, :2]
    if name == "empowered_finite":
        return (thetas[:, 0] > 0).astype(np.int64) + 2 * (thetas[:, 1] > 0)
    return None


def tell(alg, name, thetas, rewards):
    o = outcomes_for(name, thetas)
    return alg.tell(thetas, rewards) if o is None else alg.tell(thetas, rewards, o)


@pytest.mark.parametrize("name", ALL)
def test_ask_tell_shapes_and_report(dist, name):
    alg = make_all(dist)[name]
    assert alg.dim == 3 and alg.population_size == 12 and alg.iteration == 0
    for it in range(3):
        thetas = alg.ask()
        assert thetas.shape == (12, 3) and thetas.dtype == np.float64
        assert thetas.flags.c_contiguous
        report = tell(alg, name, thetas, toy_rewards(thetas))
        assert isinstance(report, em.UpdateReport)
        assert report.iteration == it
        assert np.isfinite(report.kl) and np.isfinite(report.entropy_after)
        assert isinstance(report.status, str) and report.status == report.solver_status
        d = report.to_dict()
        assert d["kl"] == report.kl and d["algorithm"] == report.algorithm == alg.name
    assert alg.iteration == 3
    g = alg.distribution
    if name == "mixture":
        assert isinstance(g, em.GaussianMixture)
        k = len(g)
        assert g.means.shape == (k, 3) and g.covs.shape == (k, 3, 3) and g.weights.shape == (k,)
        np.testing.assert_array_equal(g.covs, g.covs.transpose(0, 2, 1))
        return
    assert isinstance(g, em.Gaussian)
    assert g.mean.shape == (3,) and g.cov.shape == (3, 3)
    np.testing.assert_array_equal(g.cov, g.cov.T)


@pytest.mark.parametrize("name", ["reps", "empowered", "empowered_finite", "mixture"])
def test_kl_bound_holds_and_weights_sum_to_one(dist, name):
    alg = make_all(dist)[name]
    for _ in range(4):
        thetas = alg.ask()
        report = tell(alg, name, thetas, toy_rewards(thetas))
        assert report.kl <= 0.5 * (1 + 1e-9)
        assert report.eta is not None and report.eta > 0
        w = report.weights
        assert w.shape == (12,) and abs(w.sum() - 1) < 1e-12 and (w >= 0).all()


def test_empowered_report_fields(dist):
    es = make_all(dist)["empowered"]
    thetas = es.ask()
    report = es.tell(thetas, toy_rewards(thetas), thetas[:, :2])
    assert report.mu.shape == (5,) or report.mu.shape[0] >= 1
    assert report.feature_residual is not None and report.feature_residual >= 0
    assert report.matching == "exact"
    assert report.status in {"converged", "max_iterations", "bound_hit", "fallback"}
    np.testing.assert_array_equal(es.outcome_lower, [-1, -1])
    assert es.categories is None


@pytest.mark.parametrize("name", ALL)
def test_tell_accepts_fortran_order_and_lists(dist, name):
    a, b = make_all(dist)[name], make_all(dist)[name]
    thetas = a.ask()
    assert np.array_equal(thetas, b.ask())
    r = toy_rewards(thetas)
    ra = tell(a, name, thetas, r)
    o = outcomes_for(name, thetas)
    f = np.asfortranarray(thetas)
    rb = b.tell(f, list(r)) if o is None else b.tell(f, list(r), np.asfortranarray(o))
    assert ra.kl == rb.kl
    np.testing.assert_array_equal(covariance(a), covariance(b))


@pytest.mark.parametrize("name", ALL)
def test_wrong_shapes_are_refused_with_a_message(dist, name):
    alg = make_all(dist)[name]
    thetas = alg.ask()
    r = toy_rewards(thetas)
    o = outcomes_for(name, thetas)
    extra = () if o is None else (o,)
    with pytest.raises(ValueError, match=r"thetas has shape \(12, 2\), expected \(N, 3\)"):
        alg.tell(thetas[:, :2], r, *extra)
    with pytest.raises(ValueError, match=r"thetas has shape \(12,\)"):
        alg.tell(thetas[:, 0], r, *extra)
    with pytest.raises(ValueError, match=r"rewards has shape \(11,\), expected \(12,\)"):
        alg.tell(thetas, r[:-1], *extra)
    bad = r.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        alg.tell(thetas, bad, *extra)
    if name in ("empowered", "mixture"):
        with pytest.raises(ValueError, match=r"outcomes has shape \(12, 3\), expected \(N, 2\)"):
            alg.tell(thetas, r, thetas)
    if name == "empowered_finite":
        with pytest.raises(ValueError, match="category indices 0..4"):
            alg.tell(thetas, r, np.full(12, 4))
        with pytest.raises(ValueError, match="category indices 0..4"):
            alg.tell(thetas, r, np.full(12, 0.5))
    assert alg.iteration == 0, "a refused batch must not advance the algorithm"


def test_finite_outcomes_accept_n_by_1(dist):
    a, b = make_all(dist)["empowered_finite"], make_all(dist)["empowered_finite"]
    thetas = a.ask()
    b.ask()
    o = outcomes_for("empowered_finite", thetas)
    ra = a.tell(thetas, toy_rewards(thetas), o)
    rb = b.tell(thetas, toy_rewards(thetas), o.reshape(-1, 1).astype(float))
    np.testing.assert_array_equal(ra.weights, rb.weights)
    assert ra.mu.shape == (4,)


def test_constructor_errors(dist):
    with pytest.raises(ValueError, match="epsilon"):
        em.Reps(dist, epsilon=-1.0)
    with pytest.raises(ValueError, match="unknown field `epsilonn`"):
        em.Reps(dist, epsilonn=0.5)
    with pytest.raises(ValueError, match="population_size"):
        em.Reps(dist, population_size=1)
    with pytest.raises(ValueError, match="not both"):
        em.EmpoweredSkills(dist, [-1, -1], [1, 1], categories=3)
    with pytest.raises(ValueError, match="not both"):
        em.EmpoweredSkills(dist)
    with pytest.raises(ValueError, match="categories"):
        em.EmpoweredSkills(dist, categories=1)
    with pytest.raises(ValueError, match="outcome region"):
        em.EmpoweredSkills(dist, [1, 1], [-1, -1])
    with pytest.raises(ValueError, match="sigma0"):
        em.CmaEs([0.0, 0.0], -0.5)
    with pytest.raises(ValueError, match="beta"):
        em.EmpoweredSkills(dist, [-1], [1], beta=-1.0)


def test_every_config_field_is_settable(dist):
    es = em.EmpoweredSkills(
        dist, [-1, -1], [1, 1],
        beta=2.0, epsilon=0.3, population_size=10, seed=5,
        features={"count": 4, "min_width_cells": 2.0},
        quadrature={"grid_points_per_dim": 8, "sobol_points": 64},
        matching={"l2": {"lambda": 0.01}},
        nu_bound=50.0, max_iterations=30,
        covariance_floor={"relative_to_trace": 1e-8, "relative_to_previous": 0.0, "absolute": 1e-12},
    )
    c = es.config
    assert c["beta"] == 2.0 and c["features"]["count"] == 4 and c["nu_bound"] == 50.0
    assert c["quadrature"]["grid_points_per_dim"] == 8 and c["matching"] == {"l2": {"lambda": 0.01}}
    assert c["covariance_floor"]["relative_to_trace"] == 1e-8
    thetas = es.ask()
    report = es.tell(thetas, toy_rewards(thetas), thetas[:, :2])
    assert report.matching == "l2(0.01)"
    assert report.mu.shape == (4,) and np.abs(report.mu).max() <= 2.0 * 50.0 * (1 + 1e-12)
    with pytest.raises(ValueError, match="invalid EmpoweredSkills argument"):
        em.EmpoweredSkills(dist, [-1], [1], quadrature={"grid": 8})
    with pytest.raises(ValueError, match="grid_points_per_dim"):
        em.EmpoweredSkills(dist, [-1], [1], quadrature={"grid_points_per_dim": 1})


def test_beta_zero_is_reps(dist):
    """Empowered Skills with beta = 0 is REPS, sample for sample."""
    es = em.EmpoweredSkills(dist, [-1, -1], [1, 1], beta=0.0, population_size=12, seed=3)
    reps = em.Reps(dist, population_size=12, seed=3)
    for _ in range(3):
        thetas = es.ask()
        np.testing.assert_array_equal(thetas, reps.ask())
        r = toy_rewards(thetas)
        a, b = es.tell(thetas, r, thetas[:, :2]), reps.tell(thetas, r)
        np.testing.assert_array_equal(a.weights, b.weights)
    np.testing.assert_array_equal(es.distribution.cov, reps.distribution.cov)


def test_cmaes_solves_a_sphere():
    es = em.CmaEs(np.ones(4), 0.5, seed=1)
    for _ in range(200):
        x = es.ask()
        es.tell(x, -(x**2).sum(axis=1))
    assert np.linalg.norm(es.distribution.mean) < 1e-6
    assert es.sigma > 0 and es.covariance.shape == (4, 4)


@pytest.mark.parametrize("name", ALL)
def test_pickle_round_trip_mid_run(dist, name):
    alg = make_all(dist)[name]
    for _ in range(2):
        thetas = alg.ask()
        tell(alg, name, thetas, toy_rewards(thetas))
    copy = pickle.loads(pickle.dumps(alg))
    assert type(copy) is type(alg) and copy.iteration == alg.iteration == 2
    assert copy.config == alg.config
    for _ in range(2):
        a, b = alg.ask(), copy.ask()
        np.testing.assert_array_equal(a, b)
        ra, rb = tell(alg, name, a, toy_rewards(a)), tell(copy, name, b, toy_rewards(b))
        assert ra.kl == rb.kl and ra.to_dict() == rb.to_dict()
    np.testing.assert_array_equal(covariance(alg), covariance(copy))


@pytest.mark.parametrize("name", ALL)
def test_copy_is_independent_and_of_the_same_class(dist, name):
    import copy as copy_module

    alg = make_all(dist)[name]
    assert isinstance(alg, em.SearchAlgorithm)
    assert repr(alg) == f"{type(alg).__name__}(dim=3, population_size=12, iteration=0)"
    thetas = alg.ask()
    tell(alg, name, thetas, toy_rewards(thetas))
    copies = [alg.copy(), copy_module.copy(alg), copy_module.deepcopy(alg)]
    for c in copies:
        assert type(c) is type(alg) and c is not alg and c.iteration == 1
    # Advancing a copy leaves the original where it was ...
    a = copies[0].ask()
    tell(copies[0], name, a, toy_rewards(a))
    assert copies[0].iteration == 2 and alg.iteration == 1
    # ... and the original then takes the same step.
    b = alg.ask()
    np.testing.assert_array_equal(a, b)
    tell(alg, name, b, toy_rewards(b))
    np.testing.assert_array_equal(covariance(alg), covariance(copies[0]))


def test_time_ask_tell_checks_its_input(dist):
    from empowered import _core

    es = make_all(dist)["empowered"]
    thetas = es.copy().ask()
    times = _core._time_ask_tell(es._core, toy_rewards(thetas), thetas[:, :2], repeats=2)
    assert len(times) == 2 and all(t > 0 for t in times)
    reps = make_all(dist)["reps"]
    with pytest.raises(ValueError, match="takes no outcomes"):
        _core._time_ask_tell(reps._core, toy_rewards(thetas), thetas[:, :2])
    with pytest.raises(ValueError, match=r"rewards has shape \(11,\), expected \(12,\)"):
        _core._time_ask_tell(reps._core, toy_rewards(thetas)[:-1])
    with pytest.raises(TypeError):
        _core._time_ask_tell(dist, toy_rewards(thetas))


def test_corrupt_state_is_a_value_error():
    with pytest.raises(ValueError, match="invalid pickled state"):
        em._core.Reps._from_state(b"{not json")


def test_import_does_not_import_ray(tmp_path):
    import subprocess
    import sys

    code = "import sys, empowered; assert 'ray' not in sys.modules, 'ray imported'"
    # Run outside the source tree, so that the installed package is imported.
    subprocess.run([sys.executable, "-c", code], check=True, cwd=tmp_path)
