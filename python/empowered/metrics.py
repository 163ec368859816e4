"""Entropy estimates of point sets (nats), as used in the thesis's tables.

``gaussian_entropy(points)`` is the entropy of the Gaussian fitted to the points (mean and
unbiased covariance); ``knn_entropy(points, k=3)`` the Kozachenko–Leonenko
k-nearest-neighbour estimate. ``points`` is an (N, d) array.
"""

from typing import Any

import numpy as np

from ._core import gaussian_entropy
from ._core import knn_entropy as _knn_entropy

__all__ = ["gaussian_entropy", "knn_entropy"]


def knn_entropy(points: Any, k: int = 3) -> float:
    """Kozachenko–Leonenko k-nearest-neighbour entropy estimate (nats) of an (N, d) array
    with N > k ≥ 1.

    Duplicate points: the estimate takes the log of each point's distance to its k-th
    nearest neighbour, which is 0 for a point with k or more exact copies. Such a set has an
    atom, whose differential entropy is −∞, and the answer is ``-inf`` (not a huge negative
    number from a clamped logarithm). Fewer than k copies of every point are fine: the k-th
    neighbour is then at a positive distance and the estimate is finite.
    """
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
        raise ValueError(f"k must be an integer, got {k!r}")
    if k < 1:
        raise ValueError(f"knn_entropy needs 1 ≤ k < N, got k = {k}")
    value = _knn_entropy(points, k=int(k))
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 2 and len(p) > 0:
        _, counts = np.unique(p, axis=0, return_counts=True)
        if counts.max() > k:
            return float("-inf")
    return value
