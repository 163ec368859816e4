"""The public algorithm classes: the Rust algorithms of :mod:`empowered._core` behind a
Python layer that adds what pycma users expect (``stop()``, ``result``, ``optimize``,
``minimize=True``), warnings for clamped outcomes, default population sizes, and
docstrings generated from one keyword table per class (:mod:`empowered._keywords`).

Each class holds its Rust object in ``_core``; pickling and ``copy()`` carry it along with
the Python state (counts, the best sample, the value history of ``tolfun``).

A new Rust algorithm joins by a subclass of :class:`SearchAlgorithm` (or
:class:`ContextualSearchAlgorithm`) that sets ``_CORE`` to the Rust class, ``_CONFIG`` to its
Rust config struct's name (listed in ``scripts/gen_config_docs.py``), builds ``_core`` in
``__init__`` through ``_setup``, and declares its ``tell``; the tests iterate over every
class in ``empowered.__all__``.
"""

import math
import warnings
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import _core
from ._groups import signed_groups
from ._keywords import (
    BETA_GUIDANCE,
    DIVERSITY_TARGET,
    SENSE,
    STOP,
    Keyword,
    config_keywords,
    docstring,
)

F64 = npt.NDArray[np.float64]
Callback = Callable[[Any, _core.UpdateReport], Optional[bool]]

_STOP_DEFAULTS: Dict[str, Optional[float]] = {
    "maxiter": None,
    "maxfevals": None,
    "ftarget": None,
    "tolfun": 1e-11,
    "tolx": 1e-11,
}
_CONDITION_LIMIT = 1e14


def default_population_size(dim: int) -> int:
    """The default N of REPS and Empowered Skills in dimension d: max(50, 3·(d + 1)).

    The weighted fit of a full covariance sees every direction only with about d + 1
    effective samples, and at the default ε = 0.5 the weights keep an effective sample
    size of about e⁻¹ ≈ 0.37·N (log-normal weights with KL = s²/2 to uniform have
    ESS/N = e^(−s²)); 3·(d + 1) keeps it above d + 1. 50 is the thesis's N, kept for small d.
    pycma's 4 + ⌊3 ln d⌋ suits CMA-ES's rank-μ update, which adapts over many iterations,
    not a fit from one population (CmaEs keeps it).
    """
    return max(50, 3 * (int(dim) + 1))


def _check_count(name: str, value: Any, minimum: int = 0) -> None:
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be ≥ {minimum}, got {value}")


def _split_options(config: Dict[str, Any], extra: Sequence[str]) -> Dict[str, Any]:
    """Pops the Python-layer keywords (sense and stop criteria) out of ``config``."""
    options: Dict[str, Any] = dict(_STOP_DEFAULTS)
    options["minimize"] = False
    for name in extra:
        options[name] = None
    for name in list(options):
        if name in config:
            options[name] = config.pop(name)
    if not isinstance(options["minimize"], (bool, np.bool_)):
        raise ValueError(f"minimize must be True or False, got {options['minimize']!r}")
    for name in ("maxiter", "maxfevals"):
        _check_count(name, options[name])
    for name in ("ftarget", "tolfun", "tolx", *extra):
        v = options[name]
        if v is not None and not (isinstance(v, (int, float, np.number)) and math.isfinite(v)):
            raise ValueError(f"{name} must be a finite number or None, got {v!r}")
    for name in ("population_size", "pool_size"):
        _check_count(name, config.get(name))
    return options


class Result(NamedTuple):
    """The best sample seen and the counts, named as pycma's ``es.result``.

    ``fbest`` is in the caller's units (a reward, or the minimised value with
    ``minimize=True``); ``xfavorite`` is the current mean, ``stds`` the current standard
    deviations; ``stop`` is ``stop()``'s answer. For the contextual classes ``xbest`` was
    drawn at the context ``cbest``; for the episodic ones ``cbest`` is None.
    """

    xbest: Optional[F64]
    fbest: Optional[float]
    evals_best: int
    evaluations: int
    iterations: int
    xfavorite: F64
    stds: F64
    stop: Dict[str, Any]
    cbest: Optional[F64] = None


class _Search:
    """What both families share: the sense, the counts, the best sample, stop()."""

    _CORE: Any = None
    _CONFIG = ""
    _EXTRA_STOP: Tuple[str, ...] = ()
    _KEYWORDS: List[Keyword] = []  # the docstring's table, set by _document()

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        raise TypeError(f"{type(self).__name__} is a base class; use one of its subclasses")

    # -- construction -------------------------------------------------------------------

    def _setup(self, core: Any, options: Dict[str, Any]) -> None:
        self._core = core
        self._minimize = bool(options.pop("minimize"))
        self._stop_options = options
        self._evaluations = 0
        self._best: Optional[Tuple[float, F64, int, Optional[F64]]] = None
        # Best objective of each iteration, and the last population's values, for tolfun.
        self._history: List[float] = []
        self._last_values: Optional[F64] = None
        self._last_outcomes: Optional[F64] = None

    # -- shared accessors ---------------------------------------------------------------

    @property
    def minimize(self) -> bool:
        """True when the values given to ``tell`` are minimised."""
        return self._minimize

    @property
    def dim(self) -> int:
        return int(self._core.dim)

    @property
    def iteration(self) -> int:
        """The number of completed updates."""
        return int(self._core.iteration)

    @property
    def evaluations(self) -> int:
        """The number of samples told so far."""
        return self._evaluations

    @property
    def name(self) -> str:
        return str(self._core.name)

    @property
    def config(self) -> Dict[str, Any]:
        """The resolved Rust configuration, as a dict of keyword arguments."""
        return dict(self._core.config)

    @property
    def stop_options(self) -> Dict[str, Any]:
        """The stop criteria's settings (maxiter, maxfevals, ftarget, tolfun, tolx, ...)."""
        return dict(self._stop_options)

    @property
    def last_values(self) -> Optional[F64]:
        """The values (rewards, or costs with ``minimize=True``) of the last ``tell``."""
        return None if self._last_values is None else self._last_values.copy()

    @property
    def last_outcomes(self) -> Optional[F64]:
        """The outcomes of the last ``tell`` (None for algorithms without outcomes)."""
        return None if self._last_outcomes is None else self._last_outcomes.copy()

    def copy(self) -> Any:
        """An independent copy of the whole state."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._core = self._core.copy()
        new._stop_options = dict(self._stop_options)
        new._history = list(self._history)
        return new

    def __copy__(self) -> Any:
        return self.copy()

    def __deepcopy__(self, memo: Any) -> Any:
        return self.copy()

    def __repr__(self) -> str:
        inner = repr(self._core)
        return type(self).__name__ + inner[inner.index("("):]

    # -- the tell bookkeeping -----------------------------------------------------------

    def _objective(self, values: Any) -> Tuple[Any, Any]:
        """The caller's values and the maximised objective handed to Rust."""
        v = np.asarray(values, dtype=np.float64)
        return v, (-v if self._minimize else v)

    def _record(
        self,
        thetas: Any,
        values: Any,
        report: _core.UpdateReport,
        outcomes: Any = None,
        contexts: Any = None,
    ) -> _core.UpdateReport:
        v = np.asarray(values, dtype=np.float64)
        g = -v if self._minimize else v
        n = len(v)
        self._evaluations += n
        i = int(np.argmax(g))
        if self._best is None or g[i] > self._best[0]:
            x = np.array(np.asarray(thetas, dtype=np.float64)[i], copy=True)
            c = None if contexts is None else np.array(np.asarray(contexts, dtype=np.float64)[i])
            self._best = (float(g[i]), x, self._evaluations - n + i + 1, c)
        self._history.append(float(g[i]))
        self._last_values = v.copy()
        if outcomes is not None:
            self._last_outcomes = np.array(outcomes, dtype=np.float64, copy=True)
        if report.clamped_outcomes:
            warnings.warn(
                f"{report.clamped_outcomes} of {n} outcomes lay outside the outcome region "
                "and were clamped onto its boundary; widen the region if they should count "
                "as different outcomes (report.clamped_outcomes has the count)",
                RuntimeWarning,
                stacklevel=4,  # the caller of tell() or optimize()
            )
        return report

    # -- stop and result ----------------------------------------------------------------

    def _covariance(self) -> F64:
        raise NotImplementedError

    def _mean(self) -> F64:
        raise NotImplementedError

    def _extra_criteria(self) -> Dict[str, Any]:
        return {}

    def stop(self) -> Dict[str, Any]:
        """The stop criteria that hold, as pycma's ``es.stop()``: a dict from criterion to
        its setting, empty while the search should go on.

        Criteria: ``maxiter``, ``maxfevals``, ``ftarget``, ``tolfun``, ``tolx`` (settings
        from the constructor's keywords), ``conditioncov`` (the covariance's condition
        number above 1e14), CMA-ES's own (``report.termination``: tolfun, tolx,
        conditioncov, stagnation) and, for algorithms with outcomes, ``diversity_target``.
        """
        o = self._stop_options
        out: Dict[str, Any] = {}
        if o["maxiter"] is not None and self.iteration >= o["maxiter"]:
            out["maxiter"] = o["maxiter"]
        if o["maxfevals"] is not None and self._evaluations >= o["maxfevals"]:
            out["maxfevals"] = o["maxfevals"]
        if o["ftarget"] is not None and self._best is not None:
            target = -o["ftarget"] if self._minimize else o["ftarget"]
            if self._best[0] >= target:
                out["ftarget"] = o["ftarget"]
        if o["tolfun"] is not None and self._last_values is not None and self._history:
            n = len(self._last_values)
            window = 10 + math.ceil(30 * self.dim / max(n, 1))
            if len(self._history) >= window:
                recent = self._history[-window:]
                span = max(np.ptp(self._last_values), max(recent) - min(recent))
                if span < o["tolfun"]:
                    out["tolfun"] = o["tolfun"]
        cov = self._covariance()
        if o["tolx"] is not None and np.all(np.sqrt(np.diag(cov)) < o["tolx"]):
            out["tolx"] = o["tolx"]
        eig = np.linalg.eigvalsh(cov)
        if eig[0] <= 0 or eig[-1] / eig[0] > _CONDITION_LIMIT:
            out["conditioncov"] = _CONDITION_LIMIT
        out.update(self._extra_criteria())
        target = o.get("diversity_target")
        if target is not None and self._last_outcomes is not None and len(self._last_outcomes) > 3:
            from .metrics import knn_entropy

            outcomes = self._last_outcomes.reshape(len(self._last_outcomes), -1)
            if knn_entropy(outcomes, k=3) >= target:
                out["diversity_target"] = target
        return out

    @property
    def result(self) -> Result:
        """The best sample seen, its value, the counts and the current distribution."""
        mean, cov = self._mean(), self._covariance()
        if self._best is None:
            xbest, fbest, evals_best, cbest = None, None, 0, None
        else:
            g, x, evals_best, c = self._best
            xbest, fbest, cbest = x.copy(), (-g if self._minimize else g), (None if c is None else c.copy())
        return Result(
            xbest, fbest, evals_best, self._evaluations, self.iteration,
            mean, np.sqrt(np.diag(cov)), self.stop(), cbest,
        )


def _evaluate(function: Callable[..., Any], *args: Any) -> Tuple[Any, Any]:
    out = function(*args)
    if isinstance(out, tuple):
        if len(out) != 2:
            raise ValueError(
                f"the function returned a tuple of {len(out)} items; return the values, or "
                "(values, outcomes)"
            )
        return out[0], out[1]
    return out, None


def _check_loop_bound(alg: _Search, iterations: Optional[int]) -> None:
    _check_count("iterations", iterations)
    o = alg._stop_options
    if iterations is None and o["maxiter"] is None and o["maxfevals"] is None:
        raise ValueError(
            "optimize needs a bound: give iterations=..., or maxiter or maxfevals to the "
            "constructor (tolfun, tolx and ftarget may never hold)"
        )


def _call_back(callback: Union[None, Callback, Sequence[Callback]], alg: Any, report: Any) -> bool:
    if callback is None:
        return False
    callbacks: Sequence[Callback] = [callback] if callable(callback) else callback
    return any(cb(alg, report) is True for cb in callbacks)


# ======================================================================================
# Episodic algorithms


class SearchAlgorithm(_Search):
    """The base class of the episodic algorithms (not constructible itself): ``ask()`` and
    ``tell(thetas, values, ...)`` over a Gaussian search distribution, with ``stop()``,
    ``result`` and ``optimize``."""

    _HAS_OUTCOMES = False

    def ask(self) -> F64:
        """The next population, a (population_size, dim) float64 array."""
        return self._core.ask()

    @property
    def distribution(self) -> _core.Gaussian:
        """The current search distribution."""
        return self._core.distribution

    @property
    def population_size(self) -> int:
        return int(self._core.population_size)

    def _mean(self) -> F64:
        return self._core.distribution.mean

    def _covariance(self) -> F64:
        return self._core.distribution.cov

    def _tell(self, thetas: Any, values: Any, outcomes: Any = None, failed: Any = None) -> _core.UpdateReport:
        v, objective = self._objective(values)
        if outcomes is None:
            report = self._core.tell(thetas, objective)
        elif failed is None:
            report = self._core.tell(thetas, objective, outcomes)
        else:
            report = self._core.tell(thetas, objective, outcomes, failed)
        return self._record(thetas, v, report, outcomes)

    def optimize(
        self,
        function: Callable[[F64], Any],
        iterations: Optional[int] = None,
        callback: Union[None, Callback, Sequence[Callback]] = None,
    ) -> "SearchAlgorithm":
        """Runs ask → ``function`` → tell until ``stop()`` holds or ``iterations`` updates
        are done; returns ``self`` (as pycma's ``optimize``).

        ``function(thetas)`` takes the whole (N, d) population and returns the N values,
        or ``(values, outcomes)`` for algorithms with outcomes (``task.rollouts`` fits).
        ``callback(algorithm, report)`` (or a list of them, such as an
        :class:`empowered.Logger`) runs after every update; one returning True stops.
        """
        _check_loop_bound(self, iterations)
        done = 0
        while not self.stop() and (iterations is None or done < iterations):
            thetas = self.ask()
            values, outcomes = _evaluate(function, thetas)
            if self._HAS_OUTCOMES and outcomes is None:
                raise ValueError(f"{type(self).__name__} needs outcomes: return (values, outcomes)")
            report = self._tell(thetas, values, outcomes if self._HAS_OUTCOMES else None)
            done += 1
            if _call_back(callback, self, report):
                break
        return self


_THETAS = "thetas (N, d) float64, one row per sample"
_VALUES = "values (N,): rewards, maximised, or costs with ``minimize=True``"


def _episodic_defaults(core_class: Any, *args: Any) -> Dict[str, Any]:
    return dict(core_class(_core.Gaussian.isotropic([0.0], 1.0), *args).config)


_DISTRIBUTION = Keyword(
    "distribution",
    "",
    "Gaussian: the initial search distribution. Its covariance Σ₀ is the covariance "
    "floor's reference and must have a condition number below 1/(10⁴·d·ε) "
    "(``ValueError`` otherwise; 9·10⁹ for d = 50).",
)
_POPULATION = Keyword(
    "population_size",
    "max(50, 3·(d + 1))",
    "Samples per iteration N (≥ 2). The default grows with the dimension d so that the "
    "weighted covariance fit sees every direction: see ``empowered.default_population_size``.",
)


class Reps(SearchAlgorithm):
    _CORE = _core.Reps
    _CONFIG = "RepsConfig"

    def __init__(self, distribution: _core.Gaussian, **config: Any) -> None:
        options = _split_options(config, self._EXTRA_STOP)
        config.setdefault("population_size", default_population_size(distribution.dim))
        self._setup(_core.Reps(distribution, **config), options)

    def tell(self, thetas: Any, values: Any) -> _core.UpdateReport:
        """Updates from an evaluated population: thetas (N, d) and values (N,)."""
        return self._tell(thetas, values)


class More(SearchAlgorithm):
    _CORE = _core.More
    _CONFIG = "MoreConfig"

    def __init__(self, distribution: _core.Gaussian, **config: Any) -> None:
        options = _split_options(config, self._EXTRA_STOP)
        self._setup(_core.More(distribution, **config), options)

    def tell(self, thetas: Any, values: Any) -> _core.UpdateReport:
        """Updates from an evaluated population: thetas (N, d) and values (N,)."""
        return self._tell(thetas, values)


class CmaEs(SearchAlgorithm):
    _CORE = _core.CmaEs
    _CONFIG = "CmaEsConfig"

    def __init__(self, mean: Any, sigma0: float, **config: Any) -> None:
        options = _split_options(config, self._EXTRA_STOP)
        self._setup(_core.CmaEs(mean, sigma0, **config), options)
        self._termination: List[str] = []

    def tell(self, thetas: Any, values: Any) -> _core.UpdateReport:
        """Updates from an evaluated population: thetas (N, d) and values (N,)."""
        return self._tell(thetas, values)

    def _tell(self, thetas: Any, values: Any, outcomes: Any = None) -> _core.UpdateReport:
        report = super()._tell(thetas, values, outcomes)
        self._termination = list(report.termination)
        return report

    def _extra_criteria(self) -> Dict[str, Any]:
        limit = self._core.config["condition_limit"]
        own = {"tolfun": "tolfun", "tolx": "tolx", "conditioncov": "conditioncov"}
        out: Dict[str, Any] = {}
        for name in self._termination:
            key = own.get(name, name)
            out[key] = limit if key == "conditioncov" else True
        return out

    @property
    def sigma(self) -> float:
        """The step size σ."""
        return float(self._core.sigma)

    @property
    def covariance(self) -> F64:
        """The covariance matrix C (the distribution's covariance is σ²C)."""
        return self._core.covariance


class EmpoweredSkills(SearchAlgorithm):
    _CORE = _core.EmpoweredSkills
    _CONFIG = "EmpoweredConfig"
    _EXTRA_STOP = ("diversity_target",)
    _HAS_OUTCOMES = True

    def __init__(
        self,
        distribution: _core.Gaussian,
        lower: Any = None,
        upper: Any = None,
        *,
        categories: Optional[int] = None,
        **config: Any,
    ) -> None:
        _check_count("categories", categories)
        options = _split_options(config, self._EXTRA_STOP)
        config.setdefault("population_size", default_population_size(distribution.dim))
        signed_groups(config)
        core = _core.EmpoweredSkills(distribution, lower, upper, categories=categories, **config)
        self._setup(core, options)

    def tell(self, thetas: Any, values: Any, outcomes: Any, failed: Any = None) -> _core.UpdateReport:
        """Updates from an evaluated population: thetas (N, d), values (N,) and outcomes
        (N, m) in the outcome region, or (N,) integer categories in 0..K. Outcomes outside
        the region are clamped onto it, with a ``RuntimeWarning`` giving their count.

        ``failed`` (N,) booleans mark rollouts that failed, whose outcome is a stand-in (a
        missed ball given a landing point on the region's edge). They still enter the
        update as outcomes, but a diversity target (``target_outcome_std`` /
        ``target_outcome_entropy``) measures the spread of the others only, so that
        failures cannot meet it. ``em.tasks`` rollouts return them with
        ``failures=True`` (``failed = [f is not None for f in failures]``)."""
        return self._tell(thetas, values, outcomes, failed)

    @property
    def outcome_lower(self) -> Optional[F64]:
        """The outcome region's lower corner (None for finite outcomes)."""
        return self._core.outcome_lower

    @property
    def outcome_upper(self) -> Optional[F64]:
        """The outcome region's upper corner (None for finite outcomes)."""
        return self._core.outcome_upper

    @property
    def categories(self) -> Optional[int]:
        """K for finite outcomes, None for continuous ones."""
        return self._core.categories


# ======================================================================================
# Contextual algorithms


class ContextualSearchAlgorithm(_Search):
    """The base class of the contextual algorithms (not constructible itself): a
    linear-Gaussian policy π(θ | c) = N(a + A·φ(c), Σ) behind ``ask(contexts)`` /
    ``tell(thetas, contexts, values, ...)``, with ``stop()``, ``result`` and ``optimize``."""

    _HAS_OUTCOMES = False

    def ask(self, contexts: Any) -> F64:
        """One θ per context: contexts (N, c) in, an (N, d) float64 array out."""
        return self._core.ask(contexts)

    def mean(self, context: Any) -> F64:
        """The mean a + A·φ(c) of π(θ | c), a (d,) array."""
        return self._core.mean(context)

    def conditional(self, context: Any) -> _core.Gaussian:
        """π(· | c) as a Gaussian."""
        return self._core.conditional(context)

    @property
    def offset(self) -> F64:
        """The offset a, (d,)."""
        return self._core.offset

    @property
    def gain(self) -> F64:
        """The gain A, (d, features)."""
        return self._core.gain

    @property
    def cov(self) -> F64:
        """The covariance Σ, (d, d)."""
        return self._core.cov

    @property
    def entropy(self) -> float:
        """Entropy of π(· | c) in nats (the same for every c)."""
        return float(self._core.entropy)

    @property
    def context_dim(self) -> int:
        return int(self._core.context_dim)

    def _mean(self) -> F64:
        return self._core.offset

    def _covariance(self) -> F64:
        return self._core.cov

    def _tell(
        self, thetas: Any, contexts: Any, values: Any, outcomes: Any = None, failed: Any = None
    ) -> _core.UpdateReport:
        v, objective = self._objective(values)
        if outcomes is None:
            report = self._core.tell(thetas, contexts, objective)
        elif failed is None:
            report = self._core.tell(thetas, contexts, objective, outcomes)
        else:
            report = self._core.tell(thetas, contexts, objective, outcomes, failed)
        return self._record(thetas, v, report, outcomes, contexts)

    def optimize(
        self,
        function: Callable[[F64, F64], Any],
        contexts: Callable[[int], Any],
        iterations: Optional[int] = None,
        callback: Union[None, Callback, Sequence[Callback]] = None,
    ) -> "ContextualSearchAlgorithm":
        """Runs ask → ``function`` → tell until ``stop()`` holds or ``iterations`` updates
        are done; returns ``self``.

        ``contexts(iteration)`` returns the (N, c) contexts of an iteration;
        ``function(thetas, contexts)`` returns the N values, or ``(values, outcomes)`` for
        contextual Empowered Skills; ``callback(algorithm, report)`` runs after every
        update, and one returning True stops.
        """
        _check_loop_bound(self, iterations)
        done = 0
        while not self.stop() and (iterations is None or done < iterations):
            c = np.asarray(contexts(self.iteration), dtype=np.float64)
            thetas = self.ask(c)
            values, outcomes = _evaluate(function, thetas, c)
            if self._HAS_OUTCOMES and outcomes is None:
                raise ValueError(f"{type(self).__name__} needs outcomes: return (values, outcomes)")
            report = self._tell(thetas, c, values, outcomes if self._HAS_OUTCOMES else None)
            done += 1
            if _call_back(callback, self, report):
                break
        return self


_FEATURES = Keyword(
    "features",
    "'linear'",
    "The policy features φ(c): ``'linear'`` (the context) or ``'quadratic'`` (and its "
    "products).",
)
_CONTEXT_DIM = Keyword("context_dim", "", "int: the context dimension c (≥ 1).")


_JOINT = Keyword(
    "features",
    "'linear'",
    "The *policy* features φ(c) (see above). The config's joint outcome–context features "
    "(``JointFeatureConfig``: 20 centres drawn from the batch) keep their defaults.",
)


def _contextual_defaults(core_class: Any, *args: Any) -> Dict[str, Any]:
    return dict(core_class(_core.Gaussian.isotropic([0.0], 1.0), 1, *args).config)


class ContextualReps(ContextualSearchAlgorithm):
    _CORE = _core.ContextualReps
    _CONFIG = "ContextualRepsConfig"

    def __init__(
        self, distribution: _core.Gaussian, context_dim: int, *, features: str = "linear", **config: Any
    ) -> None:
        _check_count("context_dim", context_dim, 1)
        options = _split_options(config, self._EXTRA_STOP)
        self._setup(_core.ContextualReps(distribution, context_dim, features=features, **config), options)

    def tell(self, thetas: Any, contexts: Any, values: Any) -> _core.UpdateReport:
        """Updates from thetas (N, d), their contexts (N, c) and values (N,)."""
        return self._tell(thetas, contexts, values)


class ContextualEmpoweredSkills(ContextualSearchAlgorithm):
    _CORE = _core.ContextualEmpoweredSkills
    _CONFIG = "ContextualEmpoweredConfig"
    _EXTRA_STOP = ("diversity_target",)
    _HAS_OUTCOMES = True

    def __init__(
        self,
        distribution: _core.Gaussian,
        context_dim: int,
        lower: Any,
        upper: Any,
        *,
        features: str = "linear",
        **config: Any,
    ) -> None:
        _check_count("context_dim", context_dim, 1)
        options = _split_options(config, self._EXTRA_STOP)
        core = _core.ContextualEmpoweredSkills(
            distribution, context_dim, lower, upper, features=features, **config
        )
        self._setup(core, options)

    def tell(
        self, thetas: Any, contexts: Any, values: Any, outcomes: Any, failed: Any = None
    ) -> _core.UpdateReport:
        """Updates from thetas (N, d), their contexts (N, c), values (N,) and outcomes
        (N, m) in the outcome region (clamped onto it with a ``RuntimeWarning``).
        ``failed`` (N,) booleans mark failed rollouts, which a diversity target leaves out
        of its measure (as in :meth:`EmpoweredSkills.tell`)."""
        return self._tell(thetas, contexts, values, outcomes, failed)


# ======================================================================================
# Docstrings, from one keyword table per class

_SENSE_NOTE = (
    "Sense: rewards are maximised by default; ``minimize=True`` minimises (pycma minimises "
    "by default, so a pycma user passes ``minimize=True`` or negates f)."
)


def _table(cls: Any, defaults: Dict[str, Any], overrides: Optional[Dict[str, Keyword]] = None) -> List[Keyword]:
    rows = config_keywords(cls._CONFIG, defaults, overrides)
    rows.append(SENSE)
    rows += STOP
    if "diversity_target" in cls._EXTRA_STOP:
        rows.append(DIVERSITY_TARGET)
    return rows


def _document() -> None:
    box = ([-1.0], [1.0])
    pop = {"population_size": _POPULATION}
    tables = {
        Reps: (
            "Episodic REPS: sample weights w ∝ exp(r/η) under the KL bound ε, then a "
            "weighted Gaussian fit.",
            [_DISTRIBUTION],
            _table(Reps, _episodic_defaults(_core.Reps), pop),
            "",
        ),
        More: (
            "MORE (model-based relative entropy stochastic search): a quadratic surrogate "
            "of the rewards and a closed-form update under KL and entropy bounds.",
            [_DISTRIBUTION],
            _table(More, _episodic_defaults(_core.More)),
            "",
        ),
        CmaEs: (
            "CMA-ES with the tutorial's defaults (active CMA, optional IPOP restarts).",
            [
                Keyword("mean", "", "array (d,): the initial mean."),
                Keyword("sigma0", "", "float: the initial step size σ₀ > 0."),
            ],
            [k for k in _table(CmaEs, dict(_core.CmaEs([0.0], 0.5).config)) if k.name != "sigma0"],
            "",
        ),
        EmpoweredSkills: (
            "Empowered Skills: REPS plus β times the entropy of the outcomes, over the "
            "outcome box [lower, upper] or ``categories=K`` finite outcomes.",
            [
                _DISTRIBUTION,
                Keyword("lower, upper", "", "arrays (m,): the outcome region's corners (continuous outcomes)."),
                Keyword("categories", "None", "int K ≥ 2: finite outcomes 0..K−1, instead of lower and upper."),
            ],
            _table(EmpoweredSkills, _episodic_defaults(_core.EmpoweredSkills, *box), pop),
            BETA_GUIDANCE,
        ),
        ContextualReps: (
            "Contextual REPS: a linear-Gaussian policy π(θ | c) = N(a + A·φ(c), Σ).",
            [_DISTRIBUTION, _CONTEXT_DIM, _FEATURES],
            _table(ContextualReps, _contextual_defaults(_core.ContextualReps)),
            "",
        ),
        ContextualEmpoweredSkills: (
            "Contextual Empowered Skills: contextual REPS plus β times the expected "
            "conditional outcome entropy, over the outcome box [lower, upper].",
            [
                _DISTRIBUTION,
                _CONTEXT_DIM,
                Keyword("lower, upper", "", "arrays (m,): the outcome region's corners."),
            ],
            _table(
                ContextualEmpoweredSkills,
                _contextual_defaults(_core.ContextualEmpoweredSkills, *box),
            ),
            BETA_GUIDANCE,
        ),
    }
    ces = tables[ContextualEmpoweredSkills]
    ces[2][:] = [_JOINT if k.name == "features" else k for k in ces[2]]
    for cls, (summary, positional, keywords, notes) in tables.items():
        # Pickles name the public module, so they survive moves inside the package.
        cls.__module__ = "empowered"
        cls.__doc__ = docstring(summary, positional, keywords, "\n\n".join(filter(None, [_SENSE_NOTE, notes])))
        setattr(cls, "_KEYWORDS", keywords)


_document()
for _cls in (SearchAlgorithm, ContextualSearchAlgorithm, Result):
    _cls.__module__ = "empowered"
