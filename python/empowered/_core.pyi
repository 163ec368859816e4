"""Type stubs of the Rust extension ``empowered._core``."""

from typing import Any, Dict, List, Optional, Tuple, TypeVar

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
F64 = npt.NDArray[np.float64]
_A = TypeVar("_A", bound="SearchAlgorithm")
_C = TypeVar("_C", bound="ContextualSearchAlgorithm")

__version__: str

class Gaussian:
    """N(mean, cov) with full covariance; ``cov`` must be symmetric positive definite."""

    def __init__(self, mean: ArrayLike, cov: ArrayLike) -> None: ...
    @staticmethod
    def isotropic(mean: ArrayLike, variance: float) -> "Gaussian": ...
    @staticmethod
    def diagonal(mean: ArrayLike, variances: ArrayLike) -> "Gaussian": ...
    @property
    def dim(self) -> int: ...
    @property
    def mean(self) -> F64: ...
    @property
    def cov(self) -> F64: ...
    @property
    def cholesky(self) -> F64:
        """The lower Cholesky factor L of ``cov`` (cov = L Lᵀ), as the library holds it."""
    def entropy(self) -> float:
        """Differential entropy in nats."""
    def kl(self, other: "Gaussian") -> float:
        """KL(self ‖ other)."""
    def log_density(self, x: ArrayLike) -> float: ...
    def sample(self, n: int, seed: int = 0) -> F64:
        """``n`` samples, (n, d); sample i from the stream (seed, i)."""

class UpdateReport:
    """What one ``tell`` did. Multipliers are in the caller's reward units."""

    @property
    def algorithm(self) -> str: ...
    @property
    def iteration(self) -> int: ...
    @property
    def eta(self) -> Optional[float]:
        """The KL multiplier η (None for CMA-ES)."""
    @property
    def mu(self) -> F64:
        """The feature multipliers μ (empty without outcomes)."""
    @property
    def omega(self) -> Optional[float]:
        """MORE's entropy multiplier ω."""
    @property
    def kl(self) -> float:
        """The achieved KL, which the bound ε constrains."""
    @property
    def gaussian_kl(self) -> float: ...
    @property
    def epsilon(self) -> float: ...
    @property
    def feature_residual(self) -> Optional[float]: ...
    @property
    def matching(self) -> Optional[str]: ...
    @property
    def clamped_outcomes(self) -> int: ...
    @property
    def solver_iterations(self) -> int: ...
    @property
    def status(self) -> str:
        """"converged", "max_iterations", "bound_hit", "fallback", "rejected" or "not_applicable"."""
    @property
    def solver_status(self) -> str:
        """The same as ``status``."""
    @property
    def entropy_before(self) -> float: ...
    @property
    def entropy_after(self) -> float: ...
    @property
    def covariance_floor_applied(self) -> bool: ...
    @property
    def effective_sample_size(self) -> Optional[float]: ...
    @property
    def weights(self) -> F64: ...
    @property
    def notes(self) -> List[str]: ...
    @property
    def termination(self) -> List[str]:
        """Termination criteria that hold after this update (CMA-ES); empty otherwise."""
    @property
    def covariance_floor_directions(self) -> int: ...
    @property
    def quadrature_refined(self) -> bool: ...
    def to_dict(self) -> Dict[str, Any]: ...
    @staticmethod
    def _from_dict(state: Any) -> "UpdateReport": ...

class SearchAlgorithm:
    """The base class of the episodic algorithms (not constructible itself): ask/tell over a
    Gaussian search distribution. Each subclass adds its ``tell(thetas, rewards, ...)``."""

    def ask(self) -> F64:
        """The next population, (population_size, dim) float64."""
    @property
    def distribution(self) -> Gaussian: ...
    @property
    def dim(self) -> int: ...
    @property
    def population_size(self) -> int: ...
    @property
    def iteration(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def config(self) -> Dict[str, Any]: ...
    def copy(self: _A) -> _A:
        """An independent copy of the whole state."""

class Reps(SearchAlgorithm):
    """Episodic REPS. Keywords: the fields of ``RepsConfig`` (epsilon, population_size,
    seed, max_iterations, covariance_floor)."""

    def __init__(self, distribution: Gaussian, **config: Any) -> None: ...
    def tell(self, thetas: ArrayLike, rewards: ArrayLike) -> UpdateReport: ...

class More(SearchAlgorithm):
    """MORE. Keywords: the fields of ``MoreConfig`` (epsilon, gamma, h0, pool_size, ridge,
    population_size, seed)."""

    def __init__(self, distribution: Gaussian, **config: Any) -> None: ...
    def tell(self, thetas: ArrayLike, rewards: ArrayLike) -> UpdateReport: ...

class CmaEs(SearchAlgorithm):
    """CMA-ES, maximising. Keywords: population_size, seed."""

    def __init__(self, mean: ArrayLike, sigma0: float, **config: Any) -> None: ...
    def tell(self, thetas: ArrayLike, rewards: ArrayLike) -> UpdateReport: ...
    @property
    def sigma(self) -> float: ...
    @property
    def covariance(self) -> F64: ...

class EmpoweredSkills(SearchAlgorithm):
    """Empowered Skills over the outcome box [lower, upper], or over ``categories=K``
    finite outcomes. Keywords: the fields of ``EmpoweredConfig`` (epsilon, beta,
    target_outcome_std, target_outcome_entropy, target_search, population_size, seed,
    features, quadrature, matching, nu_bound, max_iterations, covariance_floor).

    Say how diverse, not which β: ``target_outcome_std=[0.05, 0.05]`` (one spread per
    outcome dimension, outcome units) or ``target_outcome_entropy=h`` (nats) makes every
    update maximise the reward subject to the reweighted outcomes' entropy ≥ the target,
    β found per update as the constraint's multiplier; ``report.to_dict()["target"]``
    holds the β used and the entropy aimed at. β is in reward units and does not transfer
    between tasks; a spread does."""

    def __init__(
        self,
        distribution: Gaussian,
        lower: Optional[ArrayLike] = None,
        upper: Optional[ArrayLike] = None,
        *,
        categories: Optional[int] = None,
        **config: Any,
    ) -> None: ...
    def tell(self, thetas: ArrayLike, rewards: ArrayLike, outcomes: ArrayLike) -> UpdateReport: ...
    @property
    def outcome_lower(self) -> Optional[F64]: ...
    @property
    def outcome_upper(self) -> Optional[F64]: ...
    @property
    def categories(self) -> Optional[int]: ...

class ContextualSearchAlgorithm:
    """The base class of the contextual algorithms (not constructible itself): a
    linear-Gaussian policy π(θ | c) = N(a + A·φ(c), Σ) behind ``ask(contexts)`` / ``tell``."""

    def ask(self, contexts: ArrayLike) -> F64: ...
    def mean(self, context: ArrayLike) -> F64: ...
    def conditional(self, context: ArrayLike) -> Gaussian: ...
    @property
    def offset(self) -> F64: ...
    @property
    def gain(self) -> F64: ...
    @property
    def cov(self) -> F64: ...
    @property
    def entropy(self) -> float: ...
    @property
    def dim(self) -> int: ...
    @property
    def context_dim(self) -> int: ...
    @property
    def iteration(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def config(self) -> Dict[str, Any]: ...
    def copy(self: _C) -> _C:
        """An independent copy of the whole state."""

class ContextualReps(ContextualSearchAlgorithm):
    """Contextual REPS with the policy π(θ | c) = N(a + A·φ(c), Σ), φ "linear" or
    "quadratic". Keywords: the fields of ``ContextualRepsConfig`` (epsilon, seed,
    value_features, regularizer, max_iterations, feature_tolerance)."""

    def __init__(
        self, distribution: Gaussian, context_dim: int, *, features: str = "linear", **config: Any
    ) -> None: ...
    def tell(self, thetas: ArrayLike, contexts: ArrayLike, rewards: ArrayLike) -> UpdateReport: ...

class ContextualEmpoweredSkills(ContextualSearchAlgorithm):
    """Contextual Empowered Skills over the outcome box [lower, upper]. Keywords: the fields
    of ``ContextualEmpoweredConfig`` (epsilon, beta, target_outcome_std,
    target_outcome_entropy, target_search, seed, features, quadrature, nu_bound,
    max_iterations, feature_tolerance, value_features, regularizer, budget).
    ``target_outcome_std`` / ``target_outcome_entropy`` set a target on E_c[H(O | c)] (the
    spread within one context) instead of β."""

    def __init__(
        self,
        distribution: Gaussian,
        context_dim: int,
        lower: ArrayLike,
        upper: ArrayLike,
        *,
        features: str = "linear",
        **config: Any,
    ) -> None: ...
    def tell(
        self, thetas: ArrayLike, contexts: ArrayLike, rewards: ArrayLike, outcomes: ArrayLike
    ) -> UpdateReport: ...

class Task:
    """The base class of the tasks (not constructible itself): a black-box function from θ
    to a reward and an outcome vector."""

    @property
    def dim(self) -> int: ...
    @property
    def outcome_dim(self) -> int: ...
    @property
    def initial_mean(self) -> F64: ...
    @property
    def initial_std(self) -> F64: ...
    def initial_distribution(self) -> Gaussian: ...
    @property
    def outcome_lower(self) -> F64: ...
    @property
    def outcome_upper(self) -> F64: ...
    @property
    def name(self) -> str: ...
    @property
    def config(self) -> Dict[str, Any]: ...
    def rollout(
        self, theta: ArrayLike, seed: int = 0, iteration: int = 0, index: int = 0
    ) -> Tuple[float, F64]: ...
    def rollouts(
        self, thetas: ArrayLike, seed: int = 0, iteration: int = 0, start: int = 0
    ) -> Tuple[F64, F64]: ...

class Reaching(Task):
    """The 5-link planar reaching arm of the thesis's section 5.1. Keywords: the fields of
    ``ReachingConfig``."""

    def __init__(self, **config: Any) -> None: ...

class TableTennis(Task):
    """Robot table tennis of the thesis's section 5.2. Keywords: the fields of
    ``TableTennisConfig`` (``outcome="landing_point"`` or ``"impact_speed"``, ...).
    The landing reward: ``reward_shape="offset"`` (default, ``20·c/(d + c)`` with
    ``reward_offset`` c, 2 m; 0.05 m gives ``min(1/(d + 0.05), 20)``) or ``"capped"``
    (``20·min(1, c/d)`` with ``reward_cap_radius`` c, 0.1 m)."""

    def __init__(self, **config: Any) -> None: ...

def gaussian_entropy(points: ArrayLike) -> float: ...
def knn_entropy(points: ArrayLike, k: int = 3) -> float: ...
def _time_ask_tell(
    algorithm: SearchAlgorithm, rewards: ArrayLike, outcomes: Optional[ArrayLike] = None, repeats: int = 100
) -> List[int]:
    """Benchmark support: nanoseconds of ``repeats`` clone + ask + tell runs, timed in Rust."""
