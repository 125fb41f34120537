"""The one interface every estimator speaks: ``reset``, ``predict``, ``update``, ``estimate``.

Conventions, in the spirit of scikit-learn and Gymnasium:

* Each class declares each parameter once, with its default, constraints and
  doc, as an annotated class attribute ``name: type = param(...)``
  (:mod:`filter_zoo.estimators.parameters`). From the declarations the class
  gets a constructor ``__init__(self, model, *, name=default, ...)`` that only
  stores (no work, no validation, no state), the constraint table
  ``_parameter_constraints`` and the Parameters section of its docstring.
  :meth:`Estimator.get_params` reads the parameters back from the signature,
  :meth:`Estimator.clone` builds a fresh copy for the next Monte Carlo run,
  :meth:`Estimator.validate_params` checks them on the class, without state,
  and :meth:`Estimator.reset` calls it before making any. A hand-written
  constructor that stores each keyword parameter, with its own
  ``_parameter_constraints``, works the same.
* :meth:`Estimator.estimator_tags` says what the estimator is
  (:class:`~filter_zoo.estimators.tags.EstimatorTags`).
* State is made in :meth:`Estimator.reset`, which also receives the only source
  of randomness, a ``numpy.random.Generator``.
* The public verbs validate their arguments and then call the protected
  ``_reset``, ``_predict``, ``_update`` and ``_estimate`` that subclasses write.
  A rejected call raises ``ValueError`` naming the argument before anything
  changes, so it leaves the state as it was.
"""

from __future__ import annotations

import abc
import inspect
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numba
import numpy as np

from filter_zoo.estimators.declarations import EstimatorType, declare_parameters, model_field
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.parameters import Constraint, Parameter, check_values
from filter_zoo.estimators.priors import GaussianPrior, Prior, UniformPrior
from filter_zoo.estimators.tags import EstimatorTags
from filter_zoo.world.validation import require_generator


@dataclass(frozen=True, eq=False)
class Estimate:
    """A pose estimate.

    Attributes
    ----------
    mean : numpy.ndarray, shape (3,)
        ``(x, y, theta)`` with theta in (-pi, pi].
    cov : numpy.ndarray, shape (3, 3)
        Symmetric positive semi-definite covariance (heading in rad^2).
    """

    mean: np.ndarray
    cov: np.ndarray


@dataclass(frozen=True, eq=False)
class Particles:
    """A weighted particle set, for plots and diagnostics.

    Attributes
    ----------
    poses : numpy.ndarray, shape (N, 3)
    weights : numpy.ndarray, shape (N,)
        Normalised to sum to one.
    """

    poses: np.ndarray
    weights: np.ndarray


@numba.njit(cache=True, nogil=True)
def _all_at_least_zero(values: np.ndarray) -> bool:
    """Whether every value is ``>= 0`` (so none is NaN): ``(values >= 0).all()`` in a tenth of its time."""
    for value in values:
        if not value >= 0.0:
            return False
    return True


class Estimator(abc.ABC, metaclass=EstimatorType):
    """Base class of every estimator.

    Subclasses declare their parameters (``name: type = param(...)``, see
    :mod:`filter_zoo.estimators.parameters`) and write the four protected
    verbs. Counters an estimator wants reported (gating rejections,
    recoveries...) go in ``self.counters``, reset by :meth:`reset`.

    Attributes
    ----------
    description : str
        One line for listings (``filter-zoo list`` reads it from the class).
    _parameter_constraints : dict of str to list of Constraint
        What each constructor parameter may be; derived from the
        declarations, or written by a class with a hand-written constructor.
        Parameters left out are not checked.
    _declared_parameters : dict of str to Parameter, or None
        The declarations in constructor order; ``None`` below a hand-written
        constructor.
    """

    description: ClassVar[str] = ""
    _parameter_constraints: ClassVar[Mapping[str, Sequence[Constraint]]] = {}
    _declared_parameters: ClassVar[Mapping[str, Parameter] | None] = {}
    if TYPE_CHECKING:  # the constructor's first argument, by position (see EstimatorType)
        model: Model = model_field(kw_only=False)

    def __init__(self, model: Model) -> None:
        self.model = model

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        declare_parameters(cls)

    # ----------------------------------------------------------- parameters
    @classmethod
    def parameter_names(cls) -> tuple[str, ...]:
        """Names of the keyword parameters the constructor takes (``model`` excluded)."""
        signature = inspect.signature(cls.__init__)
        names = []
        for name, parameter in signature.parameters.items():
            if name in ("self", "model"):
                continue
            if parameter.kind in (parameter.VAR_POSITIONAL, parameter.VAR_KEYWORD):
                raise TypeError(f"{cls.__name__}.__init__ must list its parameters explicitly (no *args or **kwargs)")
            names.append(name)
        return tuple(names)

    @classmethod
    def canonical_params(cls, params: Mapping[str, Any]) -> dict[str, Any]:
        """``params`` under the names the constructor takes (a copy; the hook for classes with other spellings).

        The registry (:func:`~filter_zoo.estimators.registry.make`,
        :func:`~filter_zoo.estimators.registry.validate`), :meth:`validate_params`
        and the comparisons' estimator specs translate through it before
        building, so ``get_params()`` shows only canonical names. amcl accepts
        nav2's and ROS 1's spellings and ROS parameter files here.
        """
        return dict(params)

    @classmethod
    def validate_params(cls, params: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Check parameters against the class's declared constraints, without building anything.

        Parameters
        ----------
        params : mapping, optional
            Some or all constructor parameters; the others take their defaults.

        Returns
        -------
        dict
            Every parameter, defaults filled in, in signature order.

        Raises
        ------
        ValueError
            Naming the class, the parameter and the value: an unknown
            parameter, a value outside its declared constraints, or a broken
            rule between parameters (``_check_parameter_relations``).
        """
        names = cls.parameter_names()
        given = cls.canonical_params(params or {})
        unknown = sorted(set(given) - set(names))
        if unknown:
            raise ValueError(f"{cls.__name__} has no parameter {unknown[0]!r}; its parameters are {list(names)}")
        signature = inspect.signature(cls.__init__)
        complete = {
            name: given[name] if name in given else signature.parameters[name].default
            for name in names
            if name in given or signature.parameters[name].default is not inspect.Parameter.empty
        }
        check_values(cls.__name__, cls._parameter_constraints, complete)
        try:
            cls._check_parameter_relations(complete)
        except ValueError as error:
            raise ValueError(f"{cls.__name__}: {error}") from None
        return complete

    @classmethod  # noqa: B027 - an optional hook, empty by design
    def _check_parameter_relations(cls, params: Mapping[str, Any]) -> None:
        """Rules between parameters (e.g. ``min <= max``); raise ``ValueError`` naming both.

        Called by :meth:`validate_params` after every single value passed its
        own constraints.
        """

    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        """What this estimator is (family, stochastic, ...); subclasses amend their parent's."""
        return EstimatorTags()

    def get_params(self) -> dict[str, Any]:
        """The constructor's keyword parameters as stored, for report tables and cloning."""
        return {name: getattr(self, name) for name in self.parameter_names()}

    def clone(self, **overrides: Any) -> Estimator:
        """A fresh, unreset estimator with the same model and parameters (``overrides`` replace some)."""
        unknown = set(overrides) - set(self.parameter_names())
        if unknown:
            raise ValueError(
                f"{type(self).__name__} has no parameter {sorted(unknown)[0]!r}; "
                f"its parameters are {list(self.parameter_names())}"
            )
        return type(self)(self.model, **{**self.get_params(), **overrides})

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({params})"

    # ----------------------------------------------------------- the verbs
    def reset(self, prior: Prior, rng: np.random.Generator) -> None:
        """Start from ``prior``, drawing all randomness from ``rng``.

        Parameters are validated first (:meth:`validate_params`), so a bad one
        fails here, with nothing allocated and the previous state kept.
        """
        type(self).validate_params(self.get_params())
        if not isinstance(prior, (GaussianPrior, UniformPrior)):
            raise ValueError(f"prior must be a GaussianPrior or UniformPrior, got {prior!r}")
        require_generator("rng", rng)
        if isinstance(prior, GaussianPrior):
            prior.check_within(self.model.arena)  # a prior off the map is refused, for every estimator
        self.rng = rng
        self.counters: Counter[str] = Counter()
        self._reset(prior)
        self._ready = True

    def predict(self, u: float, w: float, dt: float) -> None:
        """Propagate the belief with reported odometry: speed ``u`` (m/s), turn rate ``w`` (rad/s), over ``dt`` (s)."""
        self._require_reset()
        for name, value in (("u", u), ("w", w), ("dt", dt)):
            # Fast path for the usual finite float (numpy's float64 included): a step
            # of a Kalman filter costs less than the general checks below.
            if isinstance(value, float) and math.isfinite(value):
                continue
            if not np.isscalar(value) and np.shape(value) != ():
                raise ValueError(f"{name} must be a scalar, got {value!r}")
            if np.asarray(value).dtype.kind not in "iuf":
                raise ValueError(f"{name} must be a real number, got {value!r}")
            if not np.isfinite(float(value)):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if float(dt) <= 0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        self._predict(float(u), float(w), float(dt))

    def update(self, ranges: np.ndarray) -> None:
        """Correct the belief with one reading per beam (``inf`` = no return within max range)."""
        self._require_reset()
        beams = self.model.rangefinder.beam_count
        # Fast path for the usual scan: a float64 array of the right shape, no NaN, none negative.
        if (
            isinstance(ranges, np.ndarray)
            and ranges.dtype == np.float64
            and ranges.shape == (beams,)
            and _all_at_least_zero(ranges)
        ):
            readings = ranges.copy()
        else:
            readings = self._checked_readings(ranges, beams)
        readings.setflags(write=False)
        self._update(readings)

    @staticmethod
    def _checked_readings(ranges: Any, beams: int) -> np.ndarray:
        """``ranges`` as a float array (B,), or a ``ValueError`` naming what is wrong with it."""
        if np.asarray(ranges).dtype.kind not in "iuf":
            raise ValueError(f"ranges must be real numbers, got {ranges!r}")
        readings = np.array(ranges, dtype=float)
        if readings.shape != (beams,):
            raise ValueError(f"ranges must have shape ({beams},), one reading per beam, got {readings.shape}")
        if np.isnan(readings).any():
            raise ValueError(f"ranges must not contain NaN, got {readings.tolist()}")
        if (readings < 0).any():
            raise ValueError(f"ranges must be >= 0, got {readings.tolist()}")
        return readings

    def estimate(self) -> Estimate:
        """The current pose estimate."""
        self._require_reset()
        return self._estimate()

    @property
    def particles(self) -> Particles | None:
        """The weighted particle set, for estimators that hold one; ``None`` otherwise."""
        return None

    def diagnostics(self) -> dict[str, float]:
        """Counters since the last reset (gating rejections, recoveries, ...) and sizes."""
        self._require_reset()
        return dict(self.counters)

    def _require_reset(self) -> None:
        if not getattr(self, "_ready", False):
            raise RuntimeError(f"{type(self).__name__}: call reset(prior, rng) before predict/update/estimate")

    # ----------------------------------------------------------- for subclasses
    @abc.abstractmethod
    def _reset(self, prior: Prior) -> None:
        """Make fresh state from ``prior``; ``self.rng`` is already set."""

    @abc.abstractmethod
    def _predict(self, u: float, w: float, dt: float) -> None:
        """Motion step with validated scalars."""

    @abc.abstractmethod
    def _update(self, ranges: np.ndarray) -> None:
        """Measurement step with a validated, read-only array of shape (B,)."""

    @abc.abstractmethod
    def _estimate(self) -> Estimate:
        """Current mean (3,) and covariance (3, 3)."""
