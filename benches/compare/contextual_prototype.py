"""An independent NumPy/SciPy prototype of one contextual REPS and one contextual Empowered
Skills update, written from the equations (docs/contextual.md sections 1 to 3), timed on
the problem of `cargo bench -p empowered --bench contextual`.

Settings (the benchmark's): N = 50 samples and contexts uniform in [0, 1]^dc (dc = 2 or 6),
theta from the constant linear-Gaussian policy N(0, I_30), reward
-1e4 * ((theta_0 - c_0)^2 + |theta_1:|^2), outcomes tanh(theta_j / 2) for j = 0, 1, beta = 1e4,
epsilon = 0.5, quadratic value features psi(c) (centred and scaled on the batch), k = 20
joint features phi_l(o, c) = RBF(o; o_l, w_l) * RBF(c~; c~_l, u_l) with centres drawn from
the samples and the median width rule (outcome widths at least one grid cell, context widths
at least 0.05 standard deviations), the midpoint rule on a 32 x 32 grid over [-1, 1]^2 for
each context's outcome integral. Rewards are standardised, mu = beta' * nu, and (ln eta, v, nu)
is minimised by L-BFGS-B with the analytic gradient and box bounds (|nu| <= 1e6), then the
weighted linear regression of theta on (1, c) with the ridge toward the previous gain and
the leverage normaliser of the covariance.

The prototype does not draw the same centres as the Rust update (different random
streams), so it solves a problem of the same size and kind, not the same numbers.

Prints one JSON object: the median wall time of each update in seconds, the median
L-BFGS-B iterations and how many solves SciPy reported as converged with the KL bound held
(KL(w || uniform) <= epsilon to 0.1 %). `--check` instead compares the dual's analytic
gradient with central differences.
"""

import json
import sys
import time

import numpy as np
from scipy.optimize import minimize
from scipy.special import logsumexp, softmax


def quadratic(c):
    d = c.shape[1]
    products = [c[:, j] * c[:, l] for j in range(d) for l in range(j, d)]
    return np.column_stack([c] + products)


def standardised(psi):
    sd = psi.std(0)
    keep = sd > 1e-12
    return (psi[:, keep] - psi[:, keep].mean(0)) / sd[keep]


def fit(thetas, contexts, w, ridge=1.0):
    """Weighted linear regression theta ~ a + A c with the ridge toward the previous gain
    (0 for the constant policy) and the leverage normaliser (docs/contextual.md section 3)."""
    w = w / w.sum()
    n_eff = 1.0 / (w ** 2).sum()
    cm = w @ contexts
    sd = np.sqrt(w @ (contexts - cm) ** 2)
    sd[sd <= 1e-12] = 1.0
    z = (contexts - cm) / sd
    lam = ridge / n_eff
    gram = (z * w[:, None]).T @ z + lam * np.eye(z.shape[1])
    b = np.linalg.solve(gram, (z * w[:, None]).T @ thetas)
    gain = b.T / sd
    mean_theta = w @ thetas
    intercept = mean_theta - gain @ cm
    resid = thetas - (intercept + contexts @ gain.T)
    h = w * (1.0 + np.einsum("ij,ij->i", z @ np.linalg.inv(gram), z))
    cov = (resid * w[:, None]).T @ resid / (1.0 - h.sum())
    # The covariance floor in the metric of the initial covariance (the identity here).
    vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
    cov = (vecs * np.maximum(vals, 1e-14)) @ vecs.T
    return intercept, gain, cov


def reps_update(thetas, rewards, contexts, epsilon=0.5):
    n = len(rewards)
    r = (rewards - rewards.max()) / rewards.std()
    psi = standardised(quadratic(contexts))

    def dual(x):
        eta, v = np.exp(x[0]), x[1:]
        a = (r - psi @ v) / eta
        lse = logsumexp(a)
        w = softmax(a)
        value = eta * epsilon + eta * (lse - np.log(n))
        d_eta = epsilon + lse - np.log(n) - w @ a
        return value, np.concatenate([[eta * d_eta], -psi.T @ w])

    x0 = np.zeros(1 + psi.shape[1])
    bounds = [(np.log(1e-8), np.log(1e8))] + [(None, None)] * psi.shape[1]
    res = minimize(dual, x0, jac=True, method="L-BFGS-B", bounds=bounds)
    eta, v = np.exp(res.x[0]), res.x[1:]
    w = softmax((r - psi @ v) / eta)
    fit(thetas, contexts, w)
    return res.nit, bool(res.success)


def joint_features(outcomes, contexts, rng, k, min_width, min_context_width=0.05):
    n = len(outcomes)
    scale = contexts.std(0)
    scale[scale <= 1e-12] = 1.0
    idx = rng.choice(n, size=min(k, n), replace=False)
    co, cc = outcomes[idx], contexts[idx] / scale
    d2o = ((outcomes[:, None, :] - co[None]) ** 2).sum(-1)
    d2c = ((contexts[:, None, :] / scale - cc[None]) ** 2).sum(-1)
    wo = np.maximum(np.sqrt(np.median(d2o, 0)), min_width)
    wc = np.maximum(np.sqrt(np.median(d2c, 0)), min_context_width)
    return co, wo, cc, wc, scale


def empowered_update(thetas, rewards, outcomes, contexts, rng,
                     beta=1e4, epsilon=0.5, k=20, grid=32, nu_bound=1e6, check=False):
    n = len(rewards)
    s = rewards.std()
    r = (rewards - rewards.max()) / s
    b = beta / s
    psi = standardised(quadratic(contexts))
    co, wo, cc, wc, scale = joint_features(outcomes, contexts, rng, k, 2.0 / grid)
    phi_o = np.exp(-((outcomes[:, None, :] - co[None]) ** 2).sum(-1) / (2 * wo ** 2))
    kappa = np.exp(-((contexts[:, None, :] / scale - cc[None]) ** 2).sum(-1) / (2 * wc ** 2))
    phi = phi_o * kappa  # N x k, phi_l(o_i, c_i)
    axis = -1.0 + (np.arange(grid) + 0.5) * (2.0 / grid)
    nodes = np.stack(np.meshgrid(axis, axis, indexing="ij"), -1).reshape(-1, 2)
    g = np.exp(-((nodes[:, None, :] - co[None]) ** 2).sum(-1) / (2 * wo ** 2))  # M x k
    log_w = np.full(len(nodes), 2 * np.log(2.0 / grid))
    nv = psi.shape[1]

    def dual(x):
        eta, v, nu = np.exp(x[0]), x[1:1 + nv], x[1 + nv:]
        a = (r - psi @ v + b * phi @ nu) / eta
        lse_a = logsumexp(a)
        w = softmax(a)
        # One outcome density per context j: logits ln w_m - (nu * kappa_j) . G_m.
        logits = log_w[:, None] - g @ (nu[:, None] * kappa.T)  # M x N
        lse_b = logsumexp(logits, axis=0)
        p = np.exp(logits - lse_b[None, :])
        gbar = g.T @ p  # k x N
        value = eta * epsilon + eta * (lse_a - np.log(n)) + b * lse_b.mean()
        d_eta = epsilon + lse_a - np.log(n) - w @ a
        d_nu = b * (phi.T @ w - (kappa.T * gbar).mean(1))
        return value, np.concatenate([[eta * d_eta], -psi.T @ w, d_nu])

    x0 = np.zeros(1 + nv + k)
    if check:
        return gradient_error(dual, x0 + 0.1 * rng.standard_normal(len(x0)))
    bounds = ([(np.log(1e-8), np.log(1e8))] + [(None, None)] * nv
              + [(-nu_bound, nu_bound)] * k)
    # SciPy's default tolerances (ftol 2.2e-9, gtol 1e-5) and iteration limit.
    res = minimize(dual, x0, jac=True, method="L-BFGS-B", bounds=bounds)
    eta, v, nu = np.exp(res.x[0]), res.x[1:1 + nv], res.x[1 + nv:]
    w = softmax((r - psi @ v + b * phi @ nu) / eta)
    fit(thetas, contexts, w)
    kl = float(w @ np.log(n * np.maximum(w, 1e-300)))
    return res.nit, bool(res.success) and kl <= epsilon * (1 + 1e-3)


def gradient_error(f, x, h=1e-6):
    """The largest error of f's analytic gradient against central differences, relative
    to the gradient's largest entry."""
    _, grad = f(x)
    fd = np.array([(f(x + h * e)[0] - f(x - h * e)[0]) / (2 * h) for e in np.eye(len(x))])
    return float(np.abs(fd - grad).max() / np.abs(grad).max())


def problem(dc, seed=5):
    rng = np.random.default_rng(seed)
    contexts = rng.random((50, dc))
    thetas = rng.standard_normal((50, 30))
    rewards = -1e4 * ((thetas[:, 0] - contexts[:, 0]) ** 2 + (thetas[:, 1:] ** 2).sum(1))
    outcomes = np.tanh(0.5 * thetas[:, :2])
    return thetas, rewards, outcomes, contexts


def median_time(f, repeats):
    times, iters, ok = [], [], []
    for i in range(repeats):
        t = time.perf_counter()
        nit, success = f(i)
        times.append(time.perf_counter() - t)
        iters.append(nit)
        ok.append(success)
    return {"s": float(np.median(times)), "iterations": int(np.median(iters)),
            "converged": f"{sum(ok)}/{repeats}"}


if __name__ == "__main__":
    if sys.argv[1:] == ["--check"]:
        # The prototype's own gradient against central differences (docs/benchmarks.md).
        for dc in (2, 6):
            thetas, rewards, outcomes, contexts = problem(dc)
            err = empowered_update(thetas, rewards, outcomes, contexts,
                                   np.random.default_rng(7), beta=1.0, check=True)
            print(f"dc = {dc}: gradient error {err:.1e} relative")
        sys.exit(0)
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    out = {"numpy": np.__version__, "scipy": __import__("scipy").__version__}
    for dc in (2, 6):
        thetas, rewards, outcomes, contexts = problem(dc)
        out[f"reps_c{dc}"] = median_time(
            lambda i: reps_update(thetas, rewards, contexts), 20 * repeats)
        out[f"empowered_c{dc}"] = median_time(
            lambda i: empowered_update(thetas, rewards, outcomes, contexts,
                                       np.random.default_rng(100 + i)), repeats)
    print(json.dumps(out))
