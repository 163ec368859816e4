"""The diversity target from Python: target_outcome_std / target_outcome_entropy on
EmpoweredSkills and ContextualEmpoweredSkills, the β and entropy every update reports, the
KL bound under the target, and the refusals of malformed or infeasible targets."""

import math

import numpy as np
import pytest

import empowered as em

HALF_LN_2PI_E = 0.5 * math.log(2 * math.pi * math.e)


def entropy_of_std(stds):
    return sum(math.log(s) + HALF_LN_2PI_E for s in stds)


def point_reward(thetas):
    # A point optimum: without a target REPS collapses the outcomes onto it.
    return -((thetas[:, 0] - 0.3) ** 2 + (thetas[:, 1] + 0.2) ** 2)


def run_plain(es, iterations):
    reports = []
    for _ in range(iterations):
        thetas = es.ask()
        reports.append(es.tell(thetas, point_reward(thetas), thetas[:, :2]))
    return reports


def test_target_std_sets_the_entropy_aimed_at_and_reports_beta():
    dist = em.Gaussian(np.zeros(2), 0.09 * np.eye(2))
    es = em.EmpoweredSkills(
        dist, [-1, -1], [1, 1], target_outcome_std=[0.1, 0.1], epsilon=0.5,
        population_size=40, seed=3, quadrature={"grid_points_per_dim": 32},
    )
    h = entropy_of_std([0.1, 0.1])
    for r in run_plain(es, 12):
        assert r.kl <= 0.5 * (1 + 1e-9)
        t = r.to_dict()["target"]
        assert t["target_entropy"] == pytest.approx(h, abs=1e-12)
        assert t["beta"] >= 0 and math.isfinite(t["beta"])
        assert math.isfinite(t["achieved_entropy"])
        assert isinstance(t["reached"], bool)
    # The reward alone would shrink the spread to nothing; the target holds it near 0.1.
    last = es.ask()
    cov = np.cov(last[:, :2].T)
    spread = math.exp(0.5 * math.log(np.linalg.det(cov)) / 2)
    assert 0.05 < spread < 0.2, spread


def test_target_entropy_keyword_equals_the_converted_spread():
    dist = em.Gaussian(np.zeros(2), 0.09 * np.eye(2))
    kw = dict(epsilon=0.5, population_size=30, seed=5, quadrature={"grid_points_per_dim": 16})
    a = em.EmpoweredSkills(dist, [-1, -1], [1, 1], target_outcome_std=[0.05, 0.2], **kw)
    b = em.EmpoweredSkills(
        dist, [-1, -1], [1, 1], target_outcome_entropy=entropy_of_std([0.05, 0.2]), **kw
    )
    for _ in range(3):
        ta, tb = a.ask(), b.ask()
        np.testing.assert_array_equal(ta, tb)
        ra = a.tell(ta, point_reward(ta), ta[:, :2]).to_dict()["target"]
        rb = b.tell(tb, point_reward(tb), tb[:, :2]).to_dict()["target"]
        assert ra["target_entropy"] == pytest.approx(rb["target_entropy"], abs=1e-12)
        assert ra["beta"] == pytest.approx(rb["beta"], rel=1e-9)


def test_a_fixed_beta_reports_no_target():
    dist = em.Gaussian(np.zeros(2), 0.09 * np.eye(2))
    es = em.EmpoweredSkills(dist, [-1, -1], [1, 1], beta=0.5, population_size=20,
                            quadrature={"grid_points_per_dim": 16})
    (r,) = run_plain(es, 1)
    assert "target" not in r.to_dict()


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(target_outcome_std=[0.1]), "target_outcome_std"),
        (dict(target_outcome_std=[0.1, -0.1]), "target_outcome_std[1]"),
        (dict(target_outcome_std=[0.1, 0.1], target_outcome_entropy=-2.0), "give one of them"),
        (dict(target_outcome_std=[5.0, 5.0]), "infeasible"),
        (dict(target_outcome_entropy=float("nan")), "target_outcome_entropy"),
    ],
)
def test_malformed_and_infeasible_targets_are_refused(kwargs, words):
    dist = em.Gaussian(np.zeros(2), 0.09 * np.eye(2))
    with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("]", r"\]")):
        em.EmpoweredSkills(dist, [-1, -1], [1, 1], **kwargs)


def test_finite_outcomes_take_an_entropy_target_not_a_spread():
    dist = em.Gaussian(np.zeros(2), 0.09 * np.eye(2))
    with pytest.raises(ValueError, match="continuous outcomes"):
        em.EmpoweredSkills(dist, categories=4, target_outcome_std=[0.1])
    with pytest.raises(ValueError, match="infeasible"):
        em.EmpoweredSkills(dist, categories=4, target_outcome_entropy=math.log(4) + 0.1)
    es = em.EmpoweredSkills(dist, categories=4, target_outcome_entropy=1.0,
                            population_size=40, seed=2)
    for _ in range(4):
        thetas = es.ask()
        cats = (thetas[:, 0] > 0).astype(np.int64) + 2 * (thetas[:, 1] > 0)
        r = es.tell(thetas, point_reward(thetas), cats)
        assert r.kl <= 0.5 * (1 + 1e-9)
        assert r.to_dict()["target"]["target_entropy"] == 1.0


def test_contextual_target_keeps_the_kl_bound_and_reports_beta():
    dist = em.Gaussian(np.zeros(2), 0.09 * np.eye(2))
    ces = em.ContextualEmpoweredSkills(
        dist, 1, [-2, -2], [2, 2], target_outcome_std=[0.1, 0.1], epsilon=0.5, seed=1,
        quadrature={"grid_points_per_dim": 16},
    )
    h = entropy_of_std([0.1, 0.1])
    for t in range(4):
        c = ((np.arange(30) * 7 + t) % 11)[:, None] / 5.0 - 1.0
        thetas = ces.ask(c)
        rewards = -((thetas - np.hstack([c, -c])) ** 2).sum(axis=1)
        r = ces.tell(thetas, c, rewards, thetas)
        assert r.kl <= 0.5 * (1 + 1e-9)
        d = r.to_dict()["target"]
        assert d["target_entropy"] == pytest.approx(h, abs=1e-12)
        assert d["beta"] >= 0 and math.isfinite(d["achieved_entropy"])
    with pytest.raises(ValueError, match="infeasible"):
        em.ContextualEmpoweredSkills(dist, 1, [-2, -2], [2, 2], target_outcome_std=[9.0, 9.0])


def test_contextual_target_measures_within_repeated_contexts():
    # The outcome bends with the context (o = θ + (3c², 0)): around a mean linear in c the
    # bend reads as spread; five rollouts of each of 8 contexts measure within them.
    dist = em.Gaussian(np.zeros(2), 0.01 * np.eye(2))

    def target_report(c):
        ces = em.ContextualEmpoweredSkills(
            dist, 1, [-5, -5], [5, 5], target_outcome_std=[0.1, 0.1], epsilon=0.5, seed=1,
            quadrature={"grid_points_per_dim": 16},
        )
        thetas = ces.ask(c)
        outcomes = thetas + np.hstack([3 * c**2, 0 * c])
        rewards = -((thetas - np.hstack([c, -c])) ** 2).sum(axis=1)
        return ces.tell(thetas, c, rewards, outcomes).to_dict()["target"], outcomes

    repeated = np.repeat(np.linspace(-1, 1, 8), 5)[:, None]
    apart = repeated + 1e-12 * np.arange(40)[:, None]
    within, outcomes = target_report(repeated)
    linear, same = target_report(apart)
    np.testing.assert_allclose(outcomes, same, atol=1e-9)
    # REPS's reweighting narrows the batch, so the within-context measure lies below the
    # unweighted pooled spread within the contexts, and far below the linear one.
    resid = outcomes - np.repeat(outcomes.reshape(8, 5, 2).mean(axis=1), 5, axis=0)
    pooled = resid.T @ resid / (40 - 8)
    unweighted = 0.5 * np.log(np.linalg.det(2 * np.pi * np.e * pooled))
    assert within["reps_entropy"] < unweighted + 0.1
    assert linear["reps_entropy"] > unweighted + 1.0
    assert within["achieved_entropy"] >= within["target_entropy"] - 1e-6 or not within["reached"]
    # The clouds are the policy's in every context (the bend moves only the mean), so the
    # per-context gap the measure subtracts is small; distinct contexts measure none.
    assert 0.0 <= within["per_context_gap"] < 0.5
    assert "per_context_gap" not in linear


def _with_stand_ins(es):
    # 8 of 50 rollouts "failed": their outcomes are stand-ins on a corner of the box.
    thetas = es.ask()
    outcomes = thetas[:, :2].copy()
    failed = (np.arange(len(thetas)) % 6 == 0) & (np.arange(len(thetas)) < 48)
    outcomes[failed] = [-1.0, -1.0]
    return thetas, point_reward(thetas), outcomes, failed


def _narrow(**kw):
    dist = em.Gaussian(np.array([0.3, -0.2]), 9e-4 * np.eye(2))
    return em.EmpoweredSkills(
        dist, [-1, -1], [1, 1], target_outcome_std=[0.1, 0.1], epsilon=0.5,
        population_size=50, seed=11, quadrature={"grid_points_per_dim": 32}, **kw,
    )


def test_failed_rollouts_do_not_count_toward_the_target():
    counted, flagged, as_list = _narrow(), _narrow(), _narrow()
    thetas, rewards, outcomes, failed = _with_stand_ins(counted)
    for es in (flagged, as_list):
        assert np.array_equal(es.ask(), thetas)
    a = counted.tell(thetas, rewards, outcomes).to_dict()["target"]
    b = flagged.tell(thetas, rewards, outcomes, failed=failed).to_dict()["target"]
    c = as_list.tell(thetas, rewards, outcomes, [bool(f) for f in failed]).to_dict()["target"]
    assert b == c
    # Counted, the stand-ins widen the measured spread; flagged, they are left out.
    assert b["reps_entropy"] < a["reps_entropy"] - 1.0
    assert a["reached"] and b["beta"] > 100 * a["beta"]
    # The 42 others are as narrow as the policy: far below the target.
    assert em.metrics.gaussian_entropy(outcomes[~failed]) < a["target_entropy"] - 1.0


@pytest.mark.parametrize(
    "failed, words",
    [
        ([False] * 49, "49 entries but the batch has 50"),
        ("yes", "failed must be None or"),
        ([0.5] * 50, "failed must be None or"),
    ],
)
def test_malformed_failed_flags_are_refused(failed, words):
    es = _narrow()
    thetas, rewards, outcomes, _ = _with_stand_ins(es)
    with pytest.raises(ValueError, match=words):
        es.tell(thetas, rewards, outcomes, failed=failed)


def _flagged_pair():
    # A contextual and a mixture algorithm under a 10 cm target, and a contextual batch
    # of `n` rollouts over 11 repeated contexts: (contexts, thetas, rewards).
    dist = em.Gaussian(np.zeros(2), 0.09 * np.eye(2))
    quad = {"grid_points_per_dim": 16}
    ces = em.ContextualEmpoweredSkills(
        dist, 1, [-2, -2], [2, 2], target_outcome_std=[0.1, 0.1], seed=1, quadrature=quad,
    )
    mix = em.MixtureEmpoweredSkills(
        dist, [-2, -2], [2, 2], target_outcome_std=[0.1, 0.1], seed=2, population_size=30,
        quadrature=quad,
    )

    def batch(n):
        c = (np.arange(n) % 11)[:, None] / 5.0 - 1.0
        thetas = ces.ask(c)
        return c, thetas, -((thetas - np.hstack([c, -c])) ** 2).sum(axis=1)

    return ces, mix, batch


def test_contextual_and_mixture_take_failed_flags():
    ces, mix, batch = _flagged_pair()
    c, thetas, rewards = batch(30)
    r = ces.tell(thetas, c, rewards, thetas, failed=np.arange(30) < 3)
    assert r.kl <= 0.5 * (1 + 1e-9) and r.to_dict()["target"] is not None
    with pytest.raises(ValueError, match="29 entries"):
        ces.tell(thetas, c, rewards, thetas, failed=[False] * 29)
    thetas = mix.ask()
    r = mix.tell(thetas, point_reward(thetas), thetas, failed=np.arange(len(thetas)) < 3)
    assert r.to_dict()["target"] is not None


def test_a_batch_too_failed_to_measure_takes_the_beta_zero_step():
    # Every rollout failed (plain, mixture) or each context kept one success
    # (contextual): no spread can be measured, so the update takes the β = 0 step and
    # says so, where the plain update used to raise a numerical error.
    es = _narrow()
    thetas, rewards, outcomes, _ = _with_stand_ins(es)
    r = es.tell(thetas, rewards, outcomes, failed=np.ones(len(thetas), bool))
    t = r.to_dict()["target"]
    assert t["measured"] is False and t["beta"] == 0.0 and not t["reached"]
    assert math.isfinite(t["achieved_entropy"]) and r.kl <= 0.5 * (1 + 1e-9)
    assert any("could not be measured" in n for n in r.notes)
    ces, mix, batch = _flagged_pair()
    thetas = mix.ask()
    r = mix.tell(thetas, point_reward(thetas), thetas, failed=np.ones(len(thetas), bool))
    assert r.to_dict()["target"]["measured"] is False
    c, thetas, rewards = batch(33)
    r = ces.tell(thetas, c, rewards, thetas, failed=np.arange(33) >= 11).to_dict()["target"]
    assert r["measured"] is False and r["beta"] == 0.0
    # A report that measured its target leaves the key out.
    c, thetas, rewards = batch(33)
    assert "measured" not in ces.tell(thetas, c, rewards, thetas).to_dict()["target"]
