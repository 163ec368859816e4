"""Type stubs of the Rust extension ``empowered._core``."""

from typing import Any, Dict, List, Literal, Optional, Sequence, Tuple, TypeVar, Union, overload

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
    update maximise the reward subject to the reweighted outcomes' entropy ≥ the target
    (of a Gaussian fitted robustly to them: a few failed rollouts far from the rest do not
    count as spread), β found per update as the constraint's multiplier;
    ``report.to_dict()["target"]``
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
    def tell(
        self, thetas: ArrayLike, rewards: ArrayLike, outcomes: ArrayLike, failed: Optional[ArrayLike] = None
    ) -> UpdateReport: ...
    @property
    def outcome_lower(self) -> Optional[F64]: ...
    @property
    def outcome_upper(self) -> Optional[F64]: ...
    @property
    def categories(self) -> Optional[int]: ...

class GaussianMixture:
    """π(θ) = Σ_k w_k N(θ; m_k, Σ_k); weights > 0 summing to one (within 1e-9)."""

    def __init__(self, weights: ArrayLike, components: Sequence[Gaussian]) -> None: ...
    @property
    def dim(self) -> int: ...
    @property
    def weights(self) -> F64:
        """(K,)."""
    @property
    def means(self) -> F64:
        """(K, d)."""
    @property
    def covs(self) -> F64:
        """(K, d, d)."""
    @property
    def components(self) -> List[Gaussian]: ...
    def log_pdf(self, x: ArrayLike) -> Union[float, F64]:
        """ln π(x): a float for one point (d,), an (n,) array for points (n, d)."""
    def responsibilities(self, x: ArrayLike) -> F64:
        """p(k | x) of one point, (K,)."""
    def sample(self, n: int, seed: int = 0) -> F64:
        """``n`` samples, (n, d), stratified over the components as ``ask`` draws them."""
    def sample_labels(self, n: int) -> List[int]:
        """The component of each of ``sample(n, seed)``'s rows."""
    def moment_matched(self) -> Gaussian: ...
    def joint_entropy(self) -> float:
        """H(w) + Σ_k w_k H(N_k), nats: an upper bound on the mixture's entropy."""
    def __len__(self) -> int: ...

class MixtureReport(UpdateReport):
    """What one mixture ``tell`` did: the dual's ``UpdateReport`` fields, plus the KL split,
    the fit and the components that came and went."""

    @property
    def update(self) -> UpdateReport: ...
    @property
    def joint_kl(self) -> float:
        """KL(w' ‖ w) + Σ_k w'_k KL(N'_k ‖ N_k) of the fit, ≥ the mixture's KL."""
    @property
    def weight_kl(self) -> float: ...
    @property
    def component_kl(self) -> F64: ...
    @property
    def sample_weight_kl(self) -> float: ...
    @property
    def sample_component_kl(self) -> F64: ...
    @property
    def component_samples(self) -> List[int]: ...
    @property
    def fit_step(self) -> float: ...
    @property
    def ml_joint_kl(self) -> float: ...
    @property
    def deleted(self) -> List[Dict[str, Any]]: ...
    @property
    def added(self) -> Optional[Dict[str, Any]]: ...
    @property
    def components_before(self) -> int: ...
    @property
    def components_after(self) -> int: ...
    @property
    def weights_after(self) -> F64: ...
    def to_dict(self) -> Dict[str, Any]: ...
    @staticmethod
    def _from_dict(state: Any) -> "MixtureReport": ...

class MixtureEmpoweredSkills:
    """Mixture Empowered Skills over the outcome box [lower, upper]. Keywords: the fields of
    ``EmpoweredConfig``, and ``components``, ``adaptation``, ``bound_fit`` of
    ``MixtureConfig``. Not a ``SearchAlgorithm`` subclass here (its distribution is a
    mixture); the Python class ``empowered.MixtureEmpoweredSkills`` is one."""

    def __init__(self, distribution: Gaussian, lower: ArrayLike, upper: ArrayLike, **config: Any) -> None: ...
    def ask(self) -> F64: ...
    def tell(
        self, thetas: ArrayLike, rewards: ArrayLike, outcomes: ArrayLike, failed: Optional[ArrayLike] = None
    ) -> MixtureReport: ...
    @property
    def distribution(self) -> GaussianMixture: ...
    @property
    def last_labels(self) -> Optional[List[int]]: ...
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
    @property
    def outcome_lower(self) -> Optional[F64]: ...
    @property
    def outcome_upper(self) -> Optional[F64]: ...
    def copy(self) -> "MixtureEmpoweredSkills": ...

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
        self,
        thetas: ArrayLike,
        contexts: ArrayLike,
        rewards: ArrayLike,
        outcomes: ArrayLike,
        failed: Optional[ArrayLike] = None,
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
    @overload
    def rollouts(
        self, thetas: ArrayLike, seed: int = 0, iteration: int = 0, start: int = 0,
        failures: Literal[False] = False,
    ) -> Tuple[F64, F64]: ...
    @overload
    def rollouts(
        self, thetas: ArrayLike, seed: int = 0, iteration: int = 0, start: int = 0, *,
        failures: Literal[True],
    ) -> Tuple[F64, F64, List[Optional[str]]]: ...
    def rollouts(
        self, thetas: ArrayLike, seed: int = 0, iteration: int = 0, start: int = 0,
        failures: bool = False,
    ) -> Tuple[Any, ...]:
        """``(rewards (N,), outcomes (N, m))`` in parallel; row i is sample ``start + i``.
        With ``failures=True`` also the failure string of every rollout (None: none)."""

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

class TableTennisMatch:
    """Robot table tennis against an opponent who learns where the returns land
    (``opponent="best_response"`` or ``"naive"``, ``reach`` in metres, ``memory`` in
    landings); the other keywords are the fields of ``TableTennisConfig``."""

    def __init__(
        self, opponent: str = "best_response", reach: float = 0.3, memory: int = 20, seed: int = 0,
        **config: Any,
    ) -> None: ...
    @overload
    def play(self, thetas: ArrayLike, failures: Literal[False] = False) -> Tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], F64]: ...
    @overload
    def play(
        self, thetas: ArrayLike, *, failures: Literal[True]
    ) -> Tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], F64, List[Optional[str]]]: ...
    def play(self, thetas: ArrayLike, failures: bool = False) -> Tuple[Any, ...]:
        """One rally per row, in order, the opponent adapting after each:
        ``(won, landed, outcomes)`` (+ ``failures`` when asked for)."""
    def reset(self) -> None:
        """Forgets the opponent's memory and restarts the rally count."""
    @property
    def opponent_position(self) -> F64: ...
    @property
    def history(self) -> F64: ...
    @property
    def opponent(self) -> str: ...
    @property
    def reach(self) -> float: ...
    @property
    def memory(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def rallies(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def outcome_dim(self) -> int: ...
    @property
    def config(self) -> Dict[str, Any]: ...

class Skill:
    """One skill of a library: a Gaussian over a task's parameters with its mean reward,
    outcome summary and provenance."""

    def __init__(
        self, name: str, distribution: Gaussian, mean_reward: float, outcome_mean: ArrayLike,
        outcome_std: ArrayLike, successes: int, provenance: Optional[str] = None,
    ) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def provenance(self) -> str: ...
    @property
    def mean_reward(self) -> float: ...
    @property
    def outcome_mean(self) -> F64: ...
    @property
    def outcome_std(self) -> F64: ...
    @property
    def successes(self) -> int: ...
    @property
    def distribution(self) -> Gaussian: ...
    @property
    def mean(self) -> F64: ...
    @property
    def cov(self) -> F64: ...

class SkillLibrary:
    """A set of skills for one task, as ``skills.json`` holds it."""

    def __init__(self, task: str, skills: Sequence[Skill]) -> None: ...
    @staticmethod
    def load(path: Any) -> "SkillLibrary": ...
    def save(self, path: Any) -> None: ...
    @property
    def task(self) -> str: ...
    @property
    def skills(self) -> List[Skill]: ...
    @property
    def dim(self) -> int: ...
    def sample(self, i: int, n: int, seed: int = 0) -> F64:
        """``n`` θ of skill ``i``, (n, d): sample k from the stream (seed, i, k), as in Rust."""
    def to_json(self) -> str: ...
    def __len__(self) -> int: ...

class Exp3S:
    """EXP3.S over ``k`` skills, tuned for ``horizon`` episodes and ``switches`` switches of
    the best skill unless ``gamma`` / ``alpha`` are given."""

    def __init__(
        self, k: int, horizon: int, switches: int = 1, seed: int = 0,
        gamma: Optional[float] = None, alpha: Optional[float] = None,
    ) -> None: ...
    def ask(self) -> int: ...
    def tell(self, skill: int, reward: float) -> None: ...
    @property
    def probabilities(self) -> F64: ...
    @property
    def gamma(self) -> float: ...
    @property
    def alpha(self) -> float: ...
    @property
    def episodes(self) -> int: ...
    def __len__(self) -> int: ...

def solve_zero_sum(payoff: ArrayLike, iterations: int = 20000) -> Tuple[F64, float, float]:
    """The row player's minimax strategy of ``payoff`` ∈ [0, 1]: ``(strategy, value, gap)``."""
def gaussian_entropy(points: ArrayLike) -> float: ...
def knn_entropy(points: ArrayLike, k: int = 3) -> float: ...
def _time_ask_tell(
    algorithm: SearchAlgorithm, rewards: ArrayLike, outcomes: Optional[ArrayLike] = None, repeats: int = 100
) -> List[int]:
    """Benchmark support: nanoseconds of ``repeats`` clone + ask + tell runs, timed in Rust."""
