import math
import pickle

import numpy as np
import pytest

import empowered as em


def test_properties_and_entropy():
    cov = np.array([[2.0, 0.5], [0.5, 1.0]])
    g = em.Gaussian([0.0, 1.0], cov)
    assert g.dim == 2
    assert g.mean.dtype == np.float64 and g.mean.shape == (2,)
    np.testing.assert_array_equal(g.cov, cov)
    expected = 0.5 * math.log(np.linalg.det(2 * math.pi * math.e * cov))
    assert abs(g.entropy() - expected) < 1e-12
    assert g.kl(g) == 0.0


def test_kl_matches_closed_form():
    a = em.Gaussian([0.0, 0.0], np.eye(2))
    b = em.Gaussian.diagonal([1.0, 0.0], [2.0, 0.5])
    sa, sb = np.eye(2), np.diag([2.0, 0.5])
    d = np.array([-1.0, 0.0])
    inv = np.linalg.inv(sb)
    kl = 0.5 * (np.trace(inv @ sa) + d @ inv @ d - 2 + math.log(np.linalg.det(sb) / np.linalg.det(sa)))
    assert abs(a.kl(b) - kl) < 1e-12


def test_sample_shape_seed_and_statistics():
    g = em.Gaussian.isotropic([1.0, -1.0, 0.0], 4.0)
    x = g.sample(4000, seed=3)
    assert x.shape == (4000, 3) and x.dtype == np.float64
    np.testing.assert_array_equal(x, g.sample(4000, seed=3))
    assert not np.array_equal(x, g.sample(4000, seed=4))
    # Sample i depends on its index only, not on how many are drawn.
    np.testing.assert_array_equal(x[:10], g.sample(10, seed=3))
    np.testing.assert_allclose(x.mean(axis=0), [1.0, -1.0, 0.0], atol=0.15)
    np.testing.assert_allclose(np.cov(x.T), 4.0 * np.eye(3), atol=0.4)


def test_accepts_fortran_order_and_integer_arrays():
    cov = np.asfortranarray([[2.0, 0.3], [0.3, 1.0]])
    g = em.Gaussian(np.array([1, 2]), cov)
    np.testing.assert_array_equal(g.mean, [1.0, 2.0])
    np.testing.assert_array_equal(g.cov, cov)


@pytest.mark.parametrize(
    "mean, cov, message",
    [
        ([0.0, 0.0], np.eye(3), "shape"),
        ([0.0, 0.0], [[1.0, 2.0], [0.0, 1.0]], "not symmetric"),
        ([0.0, 0.0], [[1.0, 0.0], [0.0, -1.0]], "positive definite"),
        ([0.0, float("nan")], np.eye(2), "finite"),
        ([], np.zeros((0, 0)), "dimension"),
    ],
)
def test_bad_input_is_a_value_error(mean, cov, message):
    with pytest.raises(ValueError, match=message):
        em.Gaussian(mean, cov)


def test_bad_calls():
    g = em.Gaussian.isotropic([0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="dimension"):
        g.kl(em.Gaussian.isotropic([0.0], 1.0))
    with pytest.raises(ValueError, match="exceed"):
        g.sample(2**40)
    with pytest.raises(ValueError, match=r"n must be ≥ 0, got -1"):
        g.sample(-1)
    with pytest.raises(ValueError, match="positive"):
        em.Gaussian.isotropic([0.0], -1.0)


def test_shape_messages_name_the_expected_shape():
    with pytest.raises(ValueError, match=r"cov has shape \(2, 2\), expected \(3, 3\) for a mean of length 3"):
        em.Gaussian(np.zeros(3), np.eye(2))
    with pytest.raises(ValueError, match=r"cov has shape \(3,\), expected \(3, 3\)"):
        em.Gaussian(np.zeros(3), np.ones(3))


def test_cholesky_factor_is_the_one_numpy_computes():
    g = em.Gaussian([0.5, 1.0], [[2.0, 0.5], [0.5, 1.0]])
    np.testing.assert_allclose(g.cholesky, np.linalg.cholesky(g.cov), rtol=1e-14)
    np.testing.assert_array_equal(np.triu(g.cholesky, 1), 0)


def test_pickle_round_trip():
    g = em.Gaussian([0.5, 1.0], [[2.0, 0.5], [0.5, 1.0]])
    h = pickle.loads(pickle.dumps(g))
    assert h == g
    np.testing.assert_array_equal(h.sample(5, 1), g.sample(5, 1))
