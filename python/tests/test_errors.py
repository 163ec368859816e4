"""Clear answers to bad or borderline input: a RuntimeWarning with the count when outcomes
are clamped, ValueErrors for negative sizes and ill-conditioned covariances, knn_entropy's
rule for duplicate points."""

import numpy as np
import pytest

import empowered as em


def test_clamped_outcomes_warn_with_their_count():
    es = em.EmpoweredSkills(em.Gaussian(np.zeros(2), np.eye(2)), [-1, -1], [1, 1],
                            population_size=10, quadrature={"grid_points_per_dim": 16})
    x = es.ask()
    outcomes = np.zeros((10, 2))
    outcomes[[2, 5, 7]] = [3.0, 0.0]
    with pytest.warns(RuntimeWarning, match=r"3 of 10 outcomes lay outside the outcome region"):
        report = es.tell(x, -(x ** 2).sum(axis=1), outcomes)
    assert report.clamped_outcomes == 3
    x = es.ask()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        es.tell(x, -(x ** 2).sum(axis=1), np.zeros((10, 2)))


@pytest.mark.parametrize(
    "make",
    [
        lambda g: em.Reps(g, population_size=-1),
        lambda g: em.EmpoweredSkills(g, categories=-3),
        lambda g: em.MixtureEmpoweredSkills(g, [-1], [1], population_size=-1),
        lambda g: em.MixtureEmpoweredSkills(g, [-1], [1], components=-2),
        lambda g: em.ContextualReps(g, -1),
        lambda g: em.More(g, pool_size=-2),
        lambda g: em.CmaEs([0.0, 0.0], 0.5, population_size=-5),
        lambda g: g.sample(-1),
        lambda g: em.metrics.knn_entropy(np.zeros((5, 2)), k=-1),
    ],
)
def test_negative_sizes_are_value_errors(make):
    g = em.Gaussian(np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match=r"must be ≥|needs 1 ≤ k"):
        make(g)


def test_ill_conditioned_initial_covariances_are_refused_by_name():
    g = em.Gaussian.diagonal([0.0, 0.0], [1e-140, 1e140])
    for make in (
        lambda: em.Reps(g),
        lambda: em.EmpoweredSkills(g, [-1], [1]),
        lambda: em.MixtureEmpoweredSkills(g, [-1], [1]),
        lambda: em.ContextualReps(g, 1),
        lambda: em.ContextualEmpoweredSkills(g, 1, [-1], [1]),
    ):
        with pytest.raises(ValueError, match=r"condition number 1\.0e280 .* above the 2\.3e11"):
            make()
    # Far from the bound, anisotropic scales are fine.
    em.Reps(em.Gaussian.diagonal([0.0, 0.0], [1e-4, 1e4]))


def test_knn_entropy_of_duplicates():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(40, 2))
    base = em.metrics.knn_entropy(pts, k=3)
    # Up to k copies of a point: the k-th neighbour is at a positive distance, finite.
    twice = np.vstack([pts, pts[:5]])
    assert np.isfinite(em.metrics.knn_entropy(twice, k=3))
    assert abs(em.metrics.knn_entropy(twice, k=3) - base) < 1.0
    # k or more copies: an atom, −∞ (not the −1281 of a clamped logarithm).
    atom = np.vstack([pts, np.repeat(pts[:1], 3, axis=0)])
    assert em.metrics.knn_entropy(atom, k=3) == -np.inf
    assert em.metrics.knn_entropy(np.zeros((10, 2)), k=3) == -np.inf


def _factors(cov):
    np.linalg.cholesky(cov)  # raises LinAlgError when NumPy cannot factor it
    return True


def test_few_samples_in_many_dimensions_give_covariances_numpy_can_factor():
    """Issue 22's case: 3 samples in 50 dimensions put the floor κ = 1e-14 of Σ₀ at rounding
    level; the factorisation margin (τ·Σ₀, named in the notes) keeps NumPy able to factor."""
    d = 50
    g = em.Gaussian.isotropic(np.zeros(d), 1.0)
    margins = 0
    for make in (
        lambda: em.Reps(g, population_size=3, seed=0),
        lambda: em.EmpoweredSkills(g, [-3.0], [3.0], population_size=3, seed=0,
                                   quadrature={"grid_points_per_dim": 16}),
    ):
        alg = make()
        for _ in range(4):
            x = alg.ask()
            r = -((x - 0.5) ** 2).sum(axis=1)
            report = alg.tell(x, r, x[:, :1]) if isinstance(alg, em.EmpoweredSkills) else alg.tell(x, r)
            margins += any("Cholesky implementation" in n for n in report.notes)
            assert _factors(alg.distribution.cov)
            np.testing.assert_allclose(alg.distribution.cholesky @ alg.distribution.cholesky.T,
                                       alg.distribution.cov, rtol=0, atol=1e-12)
    assert margins > 0
    ctx = em.ContextualReps(em.Gaussian.isotropic(np.zeros(30), 1.0), 2, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        c = rng.uniform(-1, 1, size=(4, 2))
        x = ctx.ask(c)
        ctx.tell(x, c, -((x - c.sum(axis=1, keepdims=True)) ** 2).sum(axis=1))
        assert _factors(ctx.cov)


@pytest.mark.parametrize("name", ["more", "cmaes"])
def test_long_runs_keep_covariances_numpy_can_factor(name):
    d = 10
    alg = (em.More(em.Gaussian.isotropic(np.zeros(d), 1.0), seed=0) if name == "more"
           else em.CmaEs(np.ones(d), 1.0, seed=0))
    scales = 10.0 ** np.linspace(0, 4, d)
    for _ in range(150):
        x = alg.ask()
        alg.tell(x, -((scales * (x - 0.3)) ** 2).sum(axis=1))
        assert _factors(alg.distribution.cov)
