"""Noise models: what the world does to the truth before an estimator sees it.

A range noise model is one class, a subclass of :class:`RangeNoise` that
names its serialisation tag (``class StudentTRangeNoise(RangeNoise,
tag="student-t")``), written as a frozen dataclass whose fields are its
parameters. Subclassing registers it in :data:`RANGE_NOISES`, from which
recordings and results (:mod:`filter_zoo.world.config`), scenario files, the
Cramer-Rao bound and the Gaussian filters read it; nothing else names the
class. Each provides:

* ``sample(true_ranges, rng)``: noisy readings of the same shape; an ``inf``
  true range (no surface within the sensor's range) stays ``inf``;
* ``logpdf(readings, expected)``: the elementwise log-density of a reading
  given the expected range. Both arguments are finite here: the
  :class:`~filter_zoo.world.sensors.rangefinder.Rangefinder` clips ``inf`` to
  its max range before calling it, so a missing return is scored as a
  max-range reading;
* ``variance``: the variance of one reading (m^2), and
  :attr:`RangeNoise.gaussian_variance`, what a Gaussian filter uses as ``R``
  (the variance unless a model says otherwise);
* ``fisher_information()``: the information (1/m^2) of one reading about its
  expected range, ignoring the rangefinder's limits;
* ``censored_information(expected, max_range)``: the information of one
  reading as a rangefinder reports it (below 0 as 0, beyond ``max_range`` as
  no return, so that "no return" says "nothing within max range"), which the
  Cramer-Rao bound (:mod:`filter_zoo.comparisons.measures.bound`) adds up over
  beams; closed forms for the Gaussian and the Student-t, quadrature of the
  score's square from ``logpdf`` for any other model
  (:mod:`filter_zoo.world.sensors.censoring`);
* ``information_caveat()``: why the model's information does not give a lower
  bound (its density's support moves with the expected range, say), or
  ``""``.

The non-Gaussian models exist so the reference assignment's part (i) claim (a
particle filter can exploit a non-Gaussian sensor model where a Kalman filter
cannot) can be measured rather than argued.
"""

from __future__ import annotations

import abc
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numba
import numpy as np
from scipy import special

from filter_zoo.world.sensors.censoring import (
    gaussian_censored_information,
    information_table,
    numerical_censored_information,
    student_t_censored_information,
)
from filter_zoo.world.validation import require_non_negative, require_positive, require_probability, require_tag

_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


@numba.njit(cache=True, nogil=True, inline="always")
def gaussian_log_density(reading: float, expected: float, sigma: float, log_sigma: float) -> float:
    """``log N(reading; expected, sigma^2)`` with ``log_sigma = math.log(sigma)``: the one Gaussian range formula.

    :meth:`GaussianRangeNoise.logpdf` applies it elementwise and the fused
    cast-and-score kernel of :mod:`filter_zoo.world.maps.raycast` per beam, so both
    give the same bits.
    """
    z = (reading - expected) / sigma
    return -0.5 * z * z - log_sigma - _LOG_SQRT_2PI


@functools.cache
def _gaussian_log_density_ufunc() -> np.ufunc:
    """:func:`gaussian_log_density` as a numpy ufunc (broadcasting), built on first use.

    Built lazily because an eagerly compiled ufunc is loaded at import, which
    every process importing this module would pay for.
    """

    def density(reading: float, expected: float, sigma: float, log_sigma: float) -> float:
        return gaussian_log_density(reading, expected, sigma, log_sigma)

    return numba.vectorize(["float64(float64, float64, float64, float64)"], cache=True, nopython=True)(density)


def require_fields(
    owner: object,
    prefix: str,
    names: tuple[str, ...],
    check: Callable[[str, Any], None] = require_non_negative,
) -> None:
    """Apply ``check`` (default :func:`~filter_zoo.world.validation.require_non_negative`) to each named field.

    Errors name the field as ``prefix.name`` (``noise.z_hit``,
    ``odometry.speed_floor``): the one validation loop of the noise models.
    """
    for name in names:
        check(f"{prefix}.{name}", getattr(owner, name))


#: The registered range noise models by serialisation tag (filled by subclassing :class:`RangeNoise`).
RANGE_NOISES: dict[str, type[RangeNoise]] = {}


class RangeNoise(abc.ABC):
    """Base class of the range noise models (see the module docstring); subclassing with a tag registers one.

    ``isinstance(noise, RangeNoise)`` holds for any object with ``sample`` and
    ``logpdf``, which is all a rangefinder or a particle filter calls; only a
    registered subclass can be stored in a recording or a scenario file and
    tell the bound and the Gaussian filters its information and variance.

    The README's recipe "Add a noise model" adds one from outside the package.
    """

    #: The ``type`` written in files for this model (set by ``tag=`` when subclassing).
    tag: ClassVar[str] = ""

    def __init_subclass__(cls, *, tag: str | None = None, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if tag is None:
            return  # an intermediate base class, not stored in files
        require_tag("range noise tag", tag)
        known = RANGE_NOISES.get(tag)
        # The same class defined again (a module imported twice) replaces itself; another class may not take the tag.
        if known is not None and (known.__module__, known.__qualname__) != (cls.__module__, cls.__qualname__):
            raise ValueError(f"range noise tag {tag!r} is already taken by {known.__module__}.{known.__qualname__}")
        cls.tag = tag
        RANGE_NOISES[tag] = cls

    @classmethod
    def __subclasshook__(cls, other: type) -> bool | Any:
        if cls is RangeNoise:
            return all(callable(getattr(other, name, None)) for name in ("sample", "logpdf")) or NotImplemented
        return NotImplemented

    @abc.abstractmethod
    def sample(self, true_ranges: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy readings (same shape as ``true_ranges``, any shape); ``inf`` stays ``inf``."""

    @abc.abstractmethod
    def logpdf(self, readings: np.ndarray, expected: np.ndarray) -> np.ndarray:
        """Elementwise ``log p(reading | expected range)`` (broadcast shape of the two, both finite)."""

    @property
    @abc.abstractmethod
    def variance(self) -> float:
        """Variance of one reading (m^2); ``inf`` where it does not exist."""

    @abc.abstractmethod
    def fisher_information(self) -> float:
        """Fisher information (1/m^2) of one reading about its expected range, ``E[(d/dr log p)^2]``."""

    def censored_information(self, expected: np.ndarray, max_range: float) -> np.ndarray:
        """Fisher information (1/m^2) about the true range of one reading as a rangefinder reports it.

        Below 0 a reading is reported as 0, beyond ``max_range`` as no return
        (:mod:`filter_zoo.world.sensors.censoring` gives the formula). This
        default integrates the square of :meth:`logpdf`'s score numerically,
        on a table computed once per model and ``max_range`` (about a second)
        with the scale ``1 / sqrt(fisher_information())``.

        Parameters
        ----------
        expected : numpy.ndarray, any shape
            True ranges (m), ``inf`` where nothing is within any range.
        max_range : float

        Returns
        -------
        numpy.ndarray, same shape (0 where ``expected`` is ``inf``)
        """
        return numerical_censored_information(_information_table(self, float(max_range)), expected)

    def information_caveat(self) -> str:
        """Why this model's information gives no lower bound ("" when it does: a smooth density of fixed support)."""
        return ""

    @property
    def gaussian_variance(self) -> float:
        """The variance a Gaussian filter assumes for one reading (m^2): :attr:`variance` unless a model overrides it."""
        return self.variance


def _table(noise: RangeNoise, max_range: float) -> tuple[np.ndarray, np.ndarray]:
    return information_table(noise.logpdf, max_range, 1.0 / math.sqrt(noise.fisher_information()))


_cached_table = functools.lru_cache(maxsize=32)(_table)


def _information_table(noise: RangeNoise, max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~filter_zoo.world.sensors.censoring.information_table` of ``noise``, cached when it is hashable."""
    try:
        hash(noise)
    except TypeError:
        return _table(noise, max_range)
    return _cached_table(noise, max_range)


@dataclass(frozen=True)
class GaussianRangeNoise(RangeNoise, tag="gaussian"):
    """Additive zero-mean Gaussian range noise.

    Parameters
    ----------
    sigma : float
        Standard deviation (m). Default 0.05.
    """

    sigma: float = 0.05

    def __post_init__(self) -> None:
        require_positive("noise.sigma", self.sigma)

    def sample(self, true_ranges: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        true_ranges = np.asarray(true_ranges, dtype=float)
        return true_ranges + self.sigma * rng.standard_normal(true_ranges.shape)

    def logpdf(self, readings: np.ndarray, expected: np.ndarray) -> np.ndarray:
        return _gaussian_log_density_ufunc()(
            np.asarray(readings, dtype=float), np.asarray(expected, dtype=float), self.sigma, math.log(self.sigma)
        )

    @property
    def variance(self) -> float:
        """Variance of one reading (m^2), what a Gaussian filter uses as R."""
        return self.sigma**2

    def fisher_information(self) -> float:
        """``1 / sigma^2`` (1/m^2)."""
        return 1.0 / self.sigma**2

    def censored_information(self, expected: np.ndarray, max_range: float) -> np.ndarray:
        """The censored Gaussian's (Tobit) information, in closed form (:func:`~filter_zoo.world.sensors.censoring.gaussian_censored_information`)."""
        return gaussian_censored_information(expected, float(max_range), self.sigma)


@dataclass(frozen=True)
class StudentTRangeNoise(RangeNoise, tag="student-t"):
    """Heavy-tailed additive noise: a scaled Student-t.

    Parameters
    ----------
    sigma : float
        Scale (m).
    dof : float
        Degrees of freedom; small values give heavy tails. Default 3.
    """

    sigma: float = 0.05
    dof: float = 3.0

    def __post_init__(self) -> None:
        require_positive("noise.sigma", self.sigma)
        require_positive("noise.dof", self.dof)

    def sample(self, true_ranges: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        true_ranges = np.asarray(true_ranges, dtype=float)
        return true_ranges + self.sigma * rng.standard_t(self.dof, size=true_ranges.shape)

    def logpdf(self, readings: np.ndarray, expected: np.ndarray) -> np.ndarray:
        """``scipy.stats.t.logpdf(readings, dof, loc=expected, scale=sigma)``, bit for bit.

        The same operations as scipy 1.17's ``t._logpdf`` on the standardised
        reading, ``log poch(df/2, 1/2) - (log df + log pi)/2 - (df + 1)/2
        log1p(z^2/df) - log sigma``, without scipy's per-call argument handling,
        which cost a particle filter more than the density itself. NaN stays
        NaN and an infinite ``z`` gives ``-inf``, as scipy.
        """
        df = np.float64(self.dof)
        constant = np.log(special.poch(0.5 * df, 0.5)) - 0.5 * (np.log(df) + np.log(np.pi))
        with np.errstate(invalid="ignore"):
            standardised = (np.asarray(readings, dtype=float) - np.asarray(expected, dtype=float)) / self.sigma
            return (constant - (df + 1) / 2 * np.log1p(standardised * standardised / df)) - np.log(
                np.float64(self.sigma)
            )

    @property
    def variance(self) -> float:
        """Variance (m^2); infinite for dof <= 2, where a moment-matched Gaussian does not exist."""
        if self.dof <= 2:
            return math.inf
        return self.sigma**2 * self.dof / (self.dof - 2)

    @property
    def gaussian_variance(self) -> float:
        """:attr:`variance`, or ``sigma^2`` for ``dof <= 2``: the Gaussian with the t's core, the tails left to the gate."""
        return self.sigma**2 if math.isinf(self.variance) else self.variance

    def fisher_information(self) -> float:
        """``(dof + 1) / ((dof + 3) sigma^2)`` (1/m^2), finite for every ``dof > 0``."""
        return (self.dof + 1.0) / ((self.dof + 3.0) * self.sigma**2)

    def censored_information(self, expected: np.ndarray, max_range: float) -> np.ndarray:
        """In closed form, through Student-t distribution functions (:func:`~filter_zoo.world.sensors.censoring.student_t_censored_information`)."""
        return student_t_censored_information(expected, float(max_range), self.sigma, self.dof)


@dataclass(frozen=True)
class BeamMixtureNoise(RangeNoise, tag="beam-mixture"):
    """The beam model of Probabilistic Robotics (Thrun et al., ch. 6.3), as ROS amcl uses it.

    A mixture of four causes, weights normalised to sum to one:

    * ``z_hit``: the true range plus Gaussian noise ``sigma_hit``, truncated to
      ``[0, max_range]``;
    * ``z_short``: an unexpected object in front, exponential with rate
      ``lambda_short`` on ``[0, expected]``;
    * ``z_max``: a missed return, a point mass at ``max_range`` (read as ``inf``);
    * ``z_rand``: uniform clutter on ``[0, max_range]``.

    As in amcl, the point mass and the densities are added as if commensurable.
    """

    z_hit: float = 0.85
    z_short: float = 0.05
    z_max: float = 0.05
    z_rand: float = 0.05
    sigma_hit: float = 0.05
    lambda_short: float = 1.0
    max_range: float = 3.5

    def __post_init__(self) -> None:
        require_fields(self, "noise", ("z_hit", "z_short", "z_max", "z_rand"), require_probability)
        if self.z_hit + self.z_short + self.z_max + self.z_rand <= 0:
            raise ValueError("noise mixture weights z_hit + z_short + z_max + z_rand must be > 0")
        require_positive("noise.sigma_hit", self.sigma_hit)
        require_non_negative("noise.lambda_short", self.lambda_short)
        require_positive("noise.max_range", self.max_range)

    @property
    def weights(self) -> np.ndarray:
        """Normalised mixture weights (hit, short, max, rand)."""
        raw = np.array([self.z_hit, self.z_short, self.z_max, self.z_rand], dtype=float)
        return raw / raw.sum()

    def sample(self, true_ranges: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        true_ranges = np.asarray(true_ranges, dtype=float)
        expected = np.minimum(true_ranges, self.max_range)
        cause = rng.choice(4, size=true_ranges.shape, p=self.weights)
        # Truncated Gaussian hit by inverse CDF, so one uniform per reading keeps it vectorised.
        lower = special.ndtr(-expected / self.sigma_hit)
        upper = special.ndtr((self.max_range - expected) / self.sigma_hit)
        uniform = rng.uniform(size=true_ranges.shape)
        hit = expected + self.sigma_hit * special.ndtri(lower + uniform * (upper - lower))
        # Truncated exponential on [0, expected] by inverse CDF.
        if self.lambda_short > 0:
            mass = -np.expm1(-self.lambda_short * expected)
            short = -np.log1p(-uniform * mass) / self.lambda_short
        else:
            short = uniform * expected
        clutter = rng.uniform(0.0, self.max_range, size=true_ranges.shape)
        readings = np.choose(cause, [hit, short, np.full_like(expected, np.inf), clutter])
        readings = np.where((cause == 0) & ~np.isfinite(true_ranges), np.inf, readings)
        return readings

    def logpdf(self, readings: np.ndarray, expected: np.ndarray) -> np.ndarray:
        readings = np.asarray(readings, dtype=float)
        expected = np.minimum(np.asarray(expected, dtype=float), self.max_range)
        w_hit, w_short, w_max, w_rand = self.weights
        inside = (readings >= 0) & (readings <= self.max_range)
        normaliser = special.ndtr((self.max_range - expected) / self.sigma_hit) - special.ndtr(
            -expected / self.sigma_hit
        )
        z = (readings - expected) / self.sigma_hit
        p_hit = np.exp(-0.5 * z * z) / (self.sigma_hit * math.sqrt(2 * math.pi) * np.maximum(normaliser, 1e-300))
        if self.lambda_short > 0:
            mass = -np.expm1(-self.lambda_short * expected)
            p_short = np.where(
                readings <= expected,
                self.lambda_short * np.exp(-self.lambda_short * readings) / np.maximum(mass, 1e-300),
                0.0,
            )
        else:
            p_short = np.where(readings <= expected, 1.0 / np.maximum(expected, 1e-300), 0.0)
        p_max = (readings >= self.max_range).astype(float)
        density = w_hit * p_hit * inside + w_short * p_short * inside + w_max * p_max + w_rand * inside / self.max_range
        with np.errstate(divide="ignore"):
            return np.log(density)

    @property
    def variance(self) -> float:
        """Variance of the hit component (m^2): what a Gaussian filter assumes when given this model."""
        return self.sigma_hit**2

    def fisher_information(self) -> float:
        """``w_hit / sigma_hit^2`` (1/m^2): the complete-data information of the hit component.

        The density's support depends on the expected range (the "short"
        component lives on ``[0, expected]``), which breaks the regularity
        conditions of the Fisher information; this is the information as if
        each reading's cause were known.
        """
        return float(self.weights[0]) / self.sigma_hit**2

    def censored_information(self, expected: np.ndarray, max_range: float) -> np.ndarray:
        """:meth:`fisher_information` where the true range is within ``max_range`` (and this model's), else 0.

        A missed return (``z_max``) is as likely whatever the range, so "no
        return" says nothing about it inside the range; beyond it the hit
        component itself becomes "no return". Both the moving support of the
        short component and that jump break the regularity conditions
        (:meth:`information_caveat`).
        """
        r = np.asarray(expected, dtype=float)
        return np.where(r <= min(float(max_range), self.max_range), self.fisher_information(), 0.0)

    def information_caveat(self) -> str:
        """The beam model is not regular: its short component's support and its hit's jump to no return move with the range."""
        return (
            "the beam-mixture noise is not regular (its short-reading component lives on [0, expected range] and "
            "its hit component jumps to no return where the true range crosses max range)"
        )


@dataclass(frozen=True)
class OdometryNoise:
    """Zero-mean Gaussian odometry noise with standard deviations proportional to the speeds.

    ``std_u = speed_fraction * |u| + speed_floor`` and
    ``std_w = turn_fraction * |w| + turn_floor``. The assignment's particle
    motion noise is 10 % (part (c)), later 30 % (part (g)).

    Parameters
    ----------
    speed_fraction, turn_fraction : float
        Proportional parts (dimensionless).
    speed_floor : float
        Floor on the speed standard deviation (m/s), so a robot at rest still
        has some uncertainty.
    turn_floor : float
        Floor on the turn-rate standard deviation (rad/s).
    """

    speed_fraction: float = 0.1
    turn_fraction: float = 0.1
    speed_floor: float = 0.002
    turn_floor: float = 0.005

    def __post_init__(self) -> None:
        require_fields(self, "odometry", ("speed_fraction", "turn_fraction", "speed_floor", "turn_floor"))

    def std(self, u: float | np.ndarray, w: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Standard deviations ``(std_u, std_w)`` for the given speeds."""
        return (
            self.speed_fraction * np.abs(u) + self.speed_floor,
            self.turn_fraction * np.abs(w) + self.turn_floor,
        )

    def covariance(self, u: float, w: float) -> np.ndarray:
        """The 2x2 covariance ``M`` of ``(u, w)``, mapped by ``G M G^T`` in the Kalman filters."""
        std_u, std_w = self.std(u, w)
        return np.diag([float(std_u) ** 2, float(std_w) ** 2])

    def sample(
        self, u: float | np.ndarray, w: float | np.ndarray, rng: np.random.Generator, size: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Noisy copies of ``(u, w)``; ``size`` draws that many for scalar inputs.

        One generator call draws both: the ``u`` noise is the first ``shape``
        standard normals of the stream and the ``w`` noise the next, as two
        calls would draw them. They are scaled and shifted in place (the
        same roundings as ``u + std_u * z``), so no other array is made.
        """
        std_u, std_w = self.std(u, w)
        shape = np.broadcast_shapes(np.shape(u), np.shape(w)) if size is None else (size,)
        standard = rng.standard_normal((2, *shape))
        for row, value, std in ((standard[0, ...], u, std_u), (standard[1, ...], w, std_w)):
            row *= std
            row += value
        return standard[0], standard[1]
