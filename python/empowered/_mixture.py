"""Mixture Empowered Skills in the Python layer: :class:`MixtureEmpoweredSkills`, a
:class:`SearchAlgorithm` whose distribution is a :class:`GaussianMixture`.

Everything the episodic classes share (``stop()``, ``result``, ``optimize``,
``minimize=True``, the clamped-outcome warning, callbacks, pickling and ``copy()``) is
inherited from :class:`SearchAlgorithm`; the Rust object of ``_core`` only answers to the
same names. ``stop()`` and ``result`` read the mixture's moment-matched Gaussian (its mean
and covariance).
"""

from typing import Any, Optional

import numpy as np

from . import _core
from ._config_docs import CONFIG_DOCS
from ._groups import signed_groups
from ._keywords import BETA_GUIDANCE, Keyword, config_keywords, docstring
from ._search import (
    _DISTRIBUTION,
    _POPULATION,
    _SENSE_NOTE,
    F64,
    SearchAlgorithm,
    _check_count,
    _split_options,
    _table,
    default_population_size,
)

#: The number of components the Python class starts with (issue 18's signature); the
#: Rust default is one.
DEFAULT_COMPONENTS = 4


class MixtureEmpoweredSkills(SearchAlgorithm):
    _CORE = _core.MixtureEmpoweredSkills
    _CONFIG = "MixtureConfig"
    _EXTRA_STOP = ("diversity_target",)
    _HAS_OUTCOMES = True

    def __init__(self, distribution: _core.Gaussian, lower: Any, upper: Any, **config: Any) -> None:
        if not isinstance(distribution, _core.Gaussian):
            raise TypeError(
                f"distribution must be an empowered.Gaussian, got {type(distribution).__name__}"
            )
        options = _split_options(config, self._EXTRA_STOP)
        config.setdefault("components", DEFAULT_COMPONENTS)
        _check_count("components", config["components"], 1)
        config.setdefault("population_size", default_population_size(distribution.dim))
        _check_flags(config)
        signed_groups(config)
        self._setup(_core.MixtureEmpoweredSkills(distribution, lower, upper, **config), options)

    def tell(self, thetas: Any, values: Any, outcomes: Any, failed: Any = None) -> _core.MixtureReport:
        """Updates from an evaluated population: thetas (N, d), values (N,) and outcomes
        (N, m) in the outcome region (clamped onto it with a ``RuntimeWarning``). θ that
        ``ask`` did not propose are labelled by their most responsible component. Returns a
        :class:`MixtureReport`: the dual's fields of an :class:`UpdateReport`, plus the joint
        KL, each component's KL and the components that came and went. ``failed`` (N,)
        booleans mark failed rollouts, which a diversity target leaves out of its measure
        (as in :meth:`EmpoweredSkills.tell`)."""
        return self._tell(thetas, values, outcomes, failed)

    @property
    def distribution(self) -> _core.GaussianMixture:  # type: ignore[override]
        """The current search distribution, a :class:`GaussianMixture`."""
        return self._core.distribution

    @property
    def last_labels(self) -> Optional[np.ndarray]:
        """The component that drew each sample of the last ``ask`` (None before the first
        ``ask`` and after a ``tell``)."""
        labels = self._core.last_labels
        return None if labels is None else np.asarray(labels, dtype=np.intp)

    @property
    def outcome_lower(self) -> F64:
        """The outcome region's lower corner."""
        return self._core.outcome_lower

    @property
    def outcome_upper(self) -> F64:
        """The outcome region's upper corner."""
        return self._core.outcome_upper

    def _mean(self) -> F64:
        return self._core.distribution.moment_matched().mean

    def _covariance(self) -> F64:
        return self._core.distribution.moment_matched().cov


def _check_flags(config: Any) -> None:
    # The keyword conversion takes any object's truth value for a bool; "no" would be True.
    adaptation = config.get("adaptation")
    flags = [("bound_fit", config.get("bound_fit"))]
    if isinstance(adaptation, dict):
        flags.append(("adaptation.enabled", adaptation.get("enabled")))
    for name, value in flags:
        if value is not None and not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False, got {value!r}")


_EXAMPLE = """
Examples
--------
Two equally good solutions, θ₀ = ±1; the outcome is θ itself:

>>> import numpy as np, empowered as em
>>> es = em.MixtureEmpoweredSkills(em.Gaussian.isotropic([0.0, 0.0], 0.5), [-4, -4], [4, 4],
...                                components=2, beta=0.1, population_size=40, seed=0)
>>> for _ in range(5):
...     x = es.ask()
...     report = es.tell(x, -(np.abs(x[:, 0]) - 1) ** 2 - x[:, 1] ** 2, x)
>>> bool(report.joint_kl <= 0.5 * (1 + 1e-9)), len(es.distribution)
(True, 2)
>>> float(es.distribution.weights.sum())
1.0

Signed β per outcome group (the inverse term): spread coordinate 0, concentrate
coordinate 1, on this class and on :class:`EmpoweredSkills` alike:

>>> es = em.MixtureEmpoweredSkills(em.Gaussian.isotropic([0.0, 0.0], 0.5), [-4, -4], [4, 4],
...                                beta=[1.0, -0.5], outcome_groups=[[0], [1]])
>>> es.config["outcome_groups"]
{'groups': [[0], [1]], 'betas': [1.0, -0.5]}
"""

_NOTES = """\
The update (docs/mixture.md): the Empowered Skills dual over the joint samples
(component, θ), whose outcome term is the entropy of the whole mixture's outcome density,
then every component and the weights fitted from the reweighted samples. The sample KL is
held ≤ ε by the dual; the fitted joint KL KL(w' ‖ w) + Σ_k w'_k KL(N'_k ‖ N_k), an upper
bound on the mixture's KL, is held ≤ ε by the bounded fit (``bound_fit``). ``adaptation``
deletes components below a weight and adds one where the mixture explains up-weighted
samples badly, each step with its own KL bound. With ``components=1``,
``adaptation={'enabled': False}`` and ``bound_fit=False`` the update is Empowered Skills'.

Signed outcome groups: ``beta=[β₁, …]`` with ``outcome_groups=[[coordinates], …]``, at
most one β > 0 (its group's entropy is spread) and any number of β < 0 (concentrated
through the tangent lower bound of −H, which adds |β|·ln p̂(o) to the rewards); the
config holds them as ``outcome_groups={'groups': …, 'betas': …}``, which is accepted too."""


def _document() -> None:
    cls = MixtureEmpoweredSkills
    defaults = dict(_core.MixtureEmpoweredSkills(_core.Gaussian.isotropic([0.0], 1.0), [-1.0], [1.0]).config)
    mixture_keys = ("components", "adaptation", "bound_fit")
    empowered = {k: v for k, v in defaults.items() if k not in mixture_keys}
    rows = config_keywords("EmpoweredConfig", empowered, {"population_size": _POPULATION})
    # The optional fields the config leaves out of its dict while unset (the diversity
    # target, signed outcome groups) are keywords all the same.
    for name, (ty, meaning) in CONFIG_DOCS["EmpoweredConfig"].items():
        if name not in empowered:
            default = "None" if ty.startswith("Option<") else "the Rust default"
            rows.append(Keyword(name, default, meaning))
    rows += config_keywords(
        "MixtureConfig",
        {k: defaults[k] for k in mixture_keys},
        {
            "components": Keyword(
                "components",
                repr(DEFAULT_COMPONENTS),
                "The number of components K₀ the search starts with (≥ 1; the Rust default is "
                "1): K₀ components of the distribution's covariance, means drawn from it, "
                "equal weights.",
            )
        },
    )
    table = _table(cls, {})
    keywords = rows + table
    cls.__module__ = "empowered"
    summary = (
        "Mixture Empowered Skills: a K-component Gaussian mixture as the search distribution, "
        "with E[R] + β·H(O) of the whole mixture's outcome density over the outcome box "
        "[lower, upper], and components that come and go."
    )
    positional = [_DISTRIBUTION, Keyword("lower, upper", "", "arrays (m,): the outcome region's corners.")]
    notes = "\n\n".join([_SENSE_NOTE, _NOTES, BETA_GUIDANCE])
    cls.__doc__ = docstring(summary, positional, keywords, notes) + _EXAMPLE
    setattr(cls, "_KEYWORDS", keywords)


_document()
