"""The issue-18 spelling of signed outcome groups, shared by the classes with outcomes.

``beta=[1.0, -0.5], outcome_groups=[[0, 1], [2]]`` (one signed β per group) is the Rust
config's ``outcome_groups={"groups": [[0, 1], [2]], "betas": [1.0, -0.5]}``; both are
accepted, the second as is.
"""

from typing import Any, Dict

import numpy as np


def signed_groups(config: Dict[str, Any]) -> None:
    """Rewrites ``beta=[...]`` with ``outcome_groups=[[...], ...]`` in place into the Rust
    form; refuses either list without the other."""
    groups = config.get("outcome_groups")
    beta = config.get("beta")
    beta_is_list = beta is not None and not isinstance(beta, (str, bytes, dict)) and np.ndim(beta) > 0
    if isinstance(groups, (list, tuple)):
        if not beta_is_list:
            raise ValueError(
                f"outcome_groups={groups!r} needs one signed β per group, beta=[β₁, …]; got "
                f"beta={beta!r} (or give outcome_groups={{'groups': ..., 'betas': ...}})"
            )
        rows = []
        for g in groups:
            if isinstance(g, (str, bytes)) or np.ndim(g) != 1:
                raise TypeError(f"every outcome group is a list of coordinates, got {g!r}")
            rows.append([_coordinate(c) for c in g])
        config["outcome_groups"] = {"groups": rows, "betas": [float(b) for b in np.ravel(beta)]}
        del config["beta"]
    elif beta_is_list:
        raise ValueError(
            f"beta={beta!r}: one β per outcome group needs outcome_groups=[[coordinates], ...]"
        )


def _coordinate(c: Any) -> int:
    if isinstance(c, bool) or not isinstance(c, (int, np.integer)):
        raise TypeError(f"an outcome coordinate is an integer index, got {c!r}")
    if c < 0:
        raise ValueError(f"an outcome coordinate is ≥ 0, got {c}")
    return int(c)
