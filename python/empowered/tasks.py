"""The tasks of the thesis, simulated in Rust.

``Reaching(**config)`` is the 5-link planar arm of section 5.1, ``TableTennis(**config)``
the 9-DoF robot table tennis of section 5.2 (``outcome="landing_point"`` or
``"impact_speed"``; ``reward_shape="offset"`` or ``"capped"`` with ``reward_cap_radius``),
both subclasses of :class:`Task`. Keyword arguments are the fields
of the Rust ``ReachingConfig`` / ``TableTennisConfig``; unknown names raise ``ValueError``.

``task.rollouts(thetas, seed=0, iteration=0, start=0)`` runs every row in parallel with
the GIL released; row ``i`` draws its noise from ``(seed, iteration, start + i)``, so a
population split into chunks (on Ray, say) gives the same numbers as one call;
``failures=True`` appends each rollout's failure (``"no_hit"``, ``"net"``, ... or None).

``TableTennisMatch(opponent="best_response", reach=0.3, memory=20, seed=0, **config)``
puts an opponent who learns where the returns land on the other side of the table:
``play(thetas)`` plays one rally per row, in order, and returns ``(won, landed,
outcomes)`` (docs/opponent.md).
"""

from ._core import Reaching, TableTennis, TableTennisMatch, Task

__all__ = ["Reaching", "TableTennis", "TableTennisMatch", "Task"]
