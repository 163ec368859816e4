"""Mixture Empowered Skills from Python: ask/tell on two separated goals, the K = 1
identity with Empowered Skills, signed outcome groups (the inverse term), pickling,
determinism, the GaussianMixture object and clear errors for bad input."""

import copy
import doctest
import pickle

import numpy as np
import pytest

import empowered as em

BOX = ([-5.0, -5.0], [5.0, 5.0])
GOALS = np.array([[-1.5, 0.0], [1.5, 0.0]])


def two_goals(thetas):
    """The reward −min_g |θ − g|² of two goals at (±1.5, 0); the outcome is θ."""
    d2 = ((thetas[:, None, :] - GOALS[None, :, :]) ** 2).sum(axis=2)
    return -d2.min(axis=1), thetas


def run(alg, iterations, task=two_goals):
    reports = []
    for _ in range(iterations):
        x = alg.ask()
        r, o = task(x)
        reports.append(alg.tell(x, r, o))
    return reports


def make(**kw):
    args = dict(components=4, beta=0.1, population_size=60, seed=0)
    args.update(kw)
    return em.MixtureEmpoweredSkills(em.Gaussian.isotropic([0.0, 0.0], 0.5), *BOX, **args)


def test_two_separated_goals_keep_more_than_one_weighted_component():
    es = make()
    assert isinstance(es, em.SearchAlgorithm)
    reports = run(es, 25)
    for rep in reports:
        assert isinstance(rep, em.MixtureReport) and isinstance(rep, em.UpdateReport)
        assert rep.kl <= 0.5 * (1 + 1e-9)
        assert rep.joint_kl <= 0.5 * (1 + 1e-9)
        assert rep.component_kl.shape == (rep.components_before,)
        # The chain rule of the sample KL, as Rust checks it.
        split = rep.sample_weight_kl + np.dot(_masses(rep), rep.sample_component_kl)
        assert abs(split - rep.kl) <= 1e-9 * max(rep.kl, 1.0)
        assert abs(rep.weights_after.sum() - 1.0) < 1e-12
    mix = es.distribution
    assert isinstance(mix, em.GaussianMixture)
    heavy = mix.weights > 0.1
    assert heavy.sum() >= 2, mix.weights
    # The weighted components sit at both goals, not between them.
    x = mix.means[heavy, 0]
    assert x.min() < -0.75 and x.max() > 0.75, mix.means
    samples = mix.sample(400, seed=1)
    near = [(np.linalg.norm(samples - g, axis=1) < 0.5).mean() for g in GOALS]
    assert min(near) > 0.1, near


def _masses(rep):
    """The components' sample masses P_k of the dual's weights, in ask's block order."""
    w = rep.weights
    bounds = np.cumsum([0] + list(rep.component_samples))
    return np.array([w[a:b].sum() for a, b in zip(bounds[:-1], bounds[1:])])


def test_one_component_without_adaptation_is_empowered_skills():
    g = em.Gaussian.isotropic([0.3, -0.2, 0.1], 0.4)
    common = dict(beta=0.3, seed=9, population_size=50)
    es = em.EmpoweredSkills(g, [-2, -2], [2, 2], **common)
    mix = em.MixtureEmpoweredSkills(
        g, [-2, -2], [2, 2], components=1, adaptation={"enabled": False}, bound_fit=False, **common
    )
    for it in range(8):
        a, b = es.ask(), mix.ask()
        np.testing.assert_array_equal(a, b)
        r = -(np.abs(a[:, 0]) - 1.0) ** 2 - 0.5 * (a[:, 1:] ** 2).sum(axis=1)
        o = 1.5 * np.tanh(a[:, :2])
        re, rm = es.tell(a, r, o), mix.tell(b, r, o)
        np.testing.assert_allclose(rm.weights, re.weights, rtol=0, atol=1e-9, err_msg=f"it {it}")
        assert len(mix.distribution) == 1
        np.testing.assert_allclose(mix.distribution.means[0], es.distribution.mean, rtol=0, atol=1e-9)
        np.testing.assert_allclose(mix.distribution.covs[0], es.distribution.cov, rtol=0, atol=1e-9)
        assert abs(rm.joint_kl - re.gaussian_kl) <= 1e-9 * max(re.gaussian_kl, 1.0)
        assert abs(rm.sample_weight_kl) <= 1e-12


def _coordinate_std(alg, iterations=12):
    run(alg, iterations, lambda t: (-(t ** 2).sum(axis=1), t))
    return alg.distribution.sample(400, seed=99).std(axis=0, ddof=1)


@pytest.mark.parametrize("cls", ["plain", "mixture"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_negative_beta_concentrates_its_group(cls, seed):
    """β₂ < 0 shrinks coordinate 1 against β₂ = 0 at the same β₁ (the Rust test's toy,
    reward −|θ|², outcome θ), given in the issue's spelling."""

    def build(betas):
        g = em.Gaussian.isotropic([0.0, 0.0], 1.0)
        kw = dict(seed=seed, population_size=60, beta=betas, outcome_groups=[[0], [1]])
        if cls == "plain":
            return em.EmpoweredSkills(g, *BOX, **kw)
        return em.MixtureEmpoweredSkills(g, *BOX, components=2, adaptation={"enabled": False}, **kw)

    signed, spread_only = build([1.0, -1.0]), build([1.0, 0.0])
    assert signed.config["outcome_groups"] == {"groups": [[0], [1]], "betas": [1.0, -1.0]}
    s, o = _coordinate_std(signed), _coordinate_std(spread_only)
    assert s[1] < o[1], (s, o)


def test_the_dict_spelling_of_outcome_groups_is_the_same_update():
    g = em.Gaussian.isotropic([0.0, 0.0], 1.0)
    a = em.MixtureEmpoweredSkills(g, *BOX, beta=[1.0, -0.5], outcome_groups=[[0], [1]], seed=3)
    b = em.MixtureEmpoweredSkills(
        g, *BOX, outcome_groups={"groups": [[0], [1]], "betas": [1.0, -0.5]}, seed=3
    )
    ra, rb = run(a, 3), run(b, 3)
    assert [r.to_dict() for r in ra] == [r.to_dict() for r in rb]


def test_pickle_round_trip_continues_identically():
    es = make(population_size=40)
    run(es, 6)
    es.ask()  # mid-iteration: the asked labels travel along
    labels = es.last_labels
    back = pickle.loads(pickle.dumps(es))
    assert type(back) is em.MixtureEmpoweredSkills and back.iteration == 6
    np.testing.assert_array_equal(back.last_labels, labels)
    assert back.config == es.config and back.distribution == es.distribution
    for _ in range(6):
        a, b = es.ask(), back.ask()
        np.testing.assert_array_equal(a, b)
        r, o = two_goals(a)
        ra, rb = es.tell(a, r, o), back.tell(b, r, o)
        assert ra == rb and ra.to_dict() == rb.to_dict()
        assert pickle.loads(pickle.dumps(ra)) == ra
    assert back.distribution == es.distribution
    assert back.evaluations == es.evaluations and back.result.fbest == es.result.fbest
    mix = es.distribution
    assert pickle.loads(pickle.dumps(mix)) == mix


def test_copy_is_independent():
    es = make(population_size=40)
    run(es, 2)
    for c in (es.copy(), copy.copy(es), copy.deepcopy(es)):
        assert type(c) is type(es) and c is not es
    c = es.copy()
    run(c, 2)
    assert c.iteration == 4 and es.iteration == 2
    run(es, 2)
    assert es.distribution == c.distribution
    assert repr(es) == "MixtureEmpoweredSkills(dim=2, population_size=40, iteration=4)"


def test_the_seed_determines_the_run():
    a, b, c = make(seed=5), make(seed=5), make(seed=6)
    for _ in range(4):
        xa, xb, xc = a.ask(), b.ask(), c.ask()
        np.testing.assert_array_equal(xa, xb)
        assert not np.array_equal(xa, xc)
        for alg, x in ((a, xa), (b, xb), (c, xc)):
            alg.tell(x, *two_goals(x))
    assert a.distribution == b.distribution and a.distribution != c.distribution


def test_labels_and_stratified_sampling():
    es = make(population_size=40)
    assert es.last_labels is None
    x = es.ask()
    labels = es.last_labels
    assert labels.shape == (40,) and labels.dtype == np.intp
    np.testing.assert_array_equal(np.bincount(labels, minlength=4), [10, 10, 10, 10])
    mix = es.distribution
    np.testing.assert_array_equal(mix.sample_labels(40), labels)
    # ask draws at the algorithm's seed and iteration 0 as mix.sample does at that seed.
    np.testing.assert_array_equal(mix.sample(40, seed=0), x)
    es.tell(x, *two_goals(x))
    assert es.last_labels is None


def test_the_gaussian_mixture_object():
    a = em.Gaussian.isotropic([-1.0, 0.0], 0.1)
    b = em.Gaussian([1.0, 0.5], [[0.2, 0.05], [0.05, 0.1]])
    mix = em.GaussianMixture([0.25, 0.75], [a, b])
    assert len(mix) == 2 and mix.dim == 2
    assert mix.means.shape == (2, 2) and mix.covs.shape == (2, 2, 2)
    np.testing.assert_array_equal(mix.covs[1], b.cov)
    x = np.array([0.3, 0.2])
    expected = np.log(0.25 * np.exp(a.log_density(x)) + 0.75 * np.exp(b.log_density(x)))
    assert abs(mix.log_pdf(x) - expected) < 1e-12
    pts = mix.sample(1000, seed=2)
    lp = mix.log_pdf(pts)
    assert lp.shape == (1000,) and np.isfinite(lp).all()
    assert abs(lp[7] - mix.log_pdf(pts[7])) < 1e-15
    np.testing.assert_allclose(mix.responsibilities(x).sum(), 1.0, atol=1e-12)
    mm = mix.moment_matched()
    np.testing.assert_allclose(mm.mean, 0.25 * a.mean + 0.75 * b.mean, atol=1e-12)
    assert mix.joint_entropy() >= 0.25 * a.entropy() + 0.75 * b.entropy()
    assert [c == g for c, g in zip(mix.components, [a, b])] == [True, True]


def test_optimize_stop_and_result_work_on_the_mixture():
    es = make(population_size=40, maxiter=4)
    seen = []
    es.optimize(two_goals, callback=lambda alg, rep: seen.append(rep.components_after))
    assert es.iteration == 4 and len(seen) == 4 and es.stop() == {"maxiter": 4}
    res = es.result
    assert res.xfavorite.shape == (2,) and res.stds.shape == (2,) and res.evaluations == 160
    np.testing.assert_allclose(res.xfavorite, es.distribution.moment_matched().mean)
    costs = make(population_size=40, minimize=True)
    x = costs.ask()
    r, o = two_goals(x)
    costs.tell(x, -r, o)
    assert costs.result.fbest == pytest.approx(-r.max())


def test_clamped_outcomes_warn():
    es = make(population_size=40)
    x = es.ask()
    o = x.copy()
    o[:3] = 10.0
    with pytest.warns(RuntimeWarning, match="3 of 40 outcomes lay outside"):
        rep = es.tell(x, two_goals(x)[0], o)
    assert rep.clamped_outcomes == 3


def test_the_docstring_example_runs():
    doc = em.MixtureEmpoweredSkills.__doc__
    assert "components : default 4" in doc and "bound_fit : default True" in doc
    assert "outcome_groups : default None" in doc and "target_outcome_std : default None" in doc
    parser = doctest.DocTestParser()
    test = parser.get_doctest(doc, {}, "MixtureEmpoweredSkills", None, 0)
    runner = doctest.DocTestRunner()
    runner.run(test)
    assert test.examples and runner.failures == 0


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(components=0), ValueError, "components must be ≥ 1"),
        (dict(components=2.5), ValueError, "components must be an integer"),
        (dict(adaptation={"max_components": 100}), ValueError, "max_components"),
        (dict(adaptation={"max_component": 3}), ValueError, "unknown field `max_component`"),
        (dict(adaptation={"delete_below": 0.7}), ValueError, "delete_below"),
        (dict(bound_fit="yes"), TypeError, "bound_fit must be True or False"),
        (dict(adaptation={"enabled": 1}), TypeError, "adaptation.enabled must be True or False"),
        (dict(adaptation=3), ValueError, "invalid MixtureEmpoweredSkills argument"),
        (dict(epsilonn=0.5), ValueError, "unknown field `epsilonn`"),
        (dict(epsilon=-1.0), ValueError, "epsilon"),
        (dict(beta=[1.0, -0.5]), ValueError, "needs outcome_groups"),
        (dict(outcome_groups=[[0], [1]]), ValueError, "one signed β per group"),
        (dict(beta=[1.0, -0.5], outcome_groups=[[0], [2]]), ValueError, "coordinate 2"),
        (dict(beta=[1.0, 0.5], outcome_groups=[[0], [1]]), ValueError, "at most one group"),
        (dict(beta=[1.0], outcome_groups=[[0], [1]]), ValueError, "2 groups but 1 betas"),
        (dict(beta=[1.0, -1.0], outcome_groups=[[0.5], [1]]), TypeError, "integer index"),
        (dict(population_size=-3), ValueError, "population_size must be ≥ 0"),
    ],
)
def test_bad_keywords_are_clear_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        make(**kwargs)


def test_bad_input_is_refused_and_leaves_the_state():
    g = em.Gaussian.isotropic([0.0, 0.0], 0.5)
    with pytest.raises(ValueError, match="outcome region"):
        em.MixtureEmpoweredSkills(g, [1, 1], [-1, -1])
    with pytest.raises(ValueError, match=r"upper has shape \(1,\), expected \(2,\)"):
        em.MixtureEmpoweredSkills(g, [-1, -1], [1])
    with pytest.raises(TypeError, match="empowered.Gaussian"):
        em.MixtureEmpoweredSkills(np.zeros(2), [-1], [1])
    es = make(population_size=40)
    x = es.ask()
    r, o = two_goals(x)
    with pytest.raises(ValueError, match=r"thetas has shape \(40, 1\), expected \(N, 2\)"):
        es.tell(x[:, :1], r, o)
    with pytest.raises(ValueError, match=r"rewards has shape \(39,\), expected \(40,\)"):
        es.tell(x, r[:-1], o)
    with pytest.raises(ValueError, match=r"outcomes has shape \(40, 3\), expected \(N, 2\)"):
        es.tell(x, r, np.hstack([o, o[:, :1]]))
    bad = r.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="finite"):
        es.tell(x, bad, o)
    bad_o = o.copy()
    bad_o[2, 1] = np.inf
    with pytest.raises(ValueError, match="finite"):
        es.tell(x, r, bad_o)
    assert es.iteration == 0 and es.evaluations == 0
    es.tell(x, r, o)
    assert es.iteration == 1
    with pytest.raises(ValueError, match="invalid pickled state"):
        em._core.MixtureEmpoweredSkills._from_state(b"{not json")


def test_bad_mixtures_are_refused():
    a = em.Gaussian.isotropic([0.0], 1.0)
    with pytest.raises(ValueError, match="sum to"):
        em.GaussianMixture([0.5, 0.6], [a, a])
    with pytest.raises(ValueError, match="must be > 0"):
        em.GaussianMixture([1.0, 0.0], [a, a])
    with pytest.raises(ValueError, match=r"weights has shape \(1,\), expected \(2,\)"):
        em.GaussianMixture([1.0], [a, a])
    with pytest.raises(ValueError, match="at least one component"):
        em.GaussianMixture([], [])
    with pytest.raises(TypeError, match="components must be Gaussians"):
        em.GaussianMixture([1.0], [np.zeros(1)])
    with pytest.raises(ValueError, match="component 1"):
        em.GaussianMixture([0.5, 0.5], [a, em.Gaussian.isotropic([0.0, 0.0], 1.0)])
    mix = em.GaussianMixture([1.0], [a])
    with pytest.raises(ValueError, match=r"x has shape \(2,\), expected \(1,\)"):
        mix.log_pdf([0.0, 1.0])
    with pytest.raises(ValueError, match="must be ≥ 0"):
        mix.sample(-1)
    with pytest.raises(ValueError, match="exceed the limit"):
        mix.sample(1 << 40)


def test_the_package_readme_example_runs():
    import re
    from pathlib import Path

    readme = Path(__file__).resolve().parents[1] / "README.md"
    if not readme.exists():
        pytest.skip("needs the source tree")
    blocks = re.findall(r"```python\n(.*?)```", readme.read_text(encoding="utf-8"), flags=re.S)
    block = next(b for b in blocks if "MixtureEmpoweredSkills" in b)
    namespace = {}
    exec(compile(block.replace("print(", "(lambda *a: a)("), str(readme), "exec"), namespace)
    mix, report = namespace["mix"], namespace["report"]
    assert mix.iteration == 20 and isinstance(report, em.MixtureReport)
    assert report.joint_kl <= 0.5 * (1 + 1e-9) and abs(mix.distribution.weights.sum() - 1) < 1e-12
