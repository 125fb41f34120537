"""What the four Gaussian filters (EKF, UKF, CKF, EnKF) share, written once.

:class:`GaussianEstimator` turns the :class:`~filter_zoo.estimators.interface.Estimator`
verbs into one template that each filter fills with its filterpy algebra:

reset
    A :class:`~filter_zoo.estimators.priors.GaussianPrior` is used as given; a
    :class:`~filter_zoo.estimators.priors.UniformPrior` becomes its moment-matched Gaussian
    (``prior.moments(arena)``: the mean of the free space, its covariance, heading
    variance ``pi^2/3``). From that start a Gaussian filter usually fails at
    global localisation; that is the point of comparing it, and nothing crashes.
predict
    Process noise ``Q = G M G^T`` from ``model.motion_model``: its input-noise
    covariance ``M = input_covariance(u, w, dt)`` mapped through its Jacobian
    ``G`` at the current mean (by default the *assumed* odometry covariance
    ``model.odometry.covariance(u, w)`` through the exact unicycle arc's
    Jacobian with respect to ``(u, w)``); the mean moves by its noise-free
    ``propagate``.
update
    The measurement comes from ``model.measurement_model``
    (:meth:`GaussianEstimator.make_measurement`: a beam model's expected
    readings and Jacobian, or the likelihood field's residual form), with
    ``R = sigma^2 I`` from its assumed range noise
    (:func:`~filter_zoo.estimators.gaussian.measurement.noise_variance`) or
    ``sigma_hit``. Each beam is
    used only if its expected and measured readings are finite
    (:func:`~filter_zoo.estimators.gaussian.safety.select_beams` applies these rules), its range is
    continuous over the belief (no cylinder silhouette inside it), it is not
    predicted within ``CENSORING_SIGMAS = 3`` innovation standard deviations of
    max range (beyond max range the sensor reports ``inf``, so a finite reading
    there is a short-biased, censored one, which makes the filter
    overconfident; ``tests/test_gaussian_consistency.py`` runs the Bar-Shalom
    NEES test that measures it), and it passes a
    per-beam chi-square innovation gate: ``nu_b^2 / S_bb <= chi2.ppf(p, 1)``
    with ``p = gate_probability`` (1.0 disables the gate). A beam that flips
    between wall and cylinder breaks the linearisation; the gate throws such a
    reading away for that step instead of letting it drag the mean.
after every step
    The heading is wrapped to (-pi, pi]; the covariance is symmetrised and, if
    its Cholesky factorisation fails, lifted to the nearest positive definite
    matrix with a jitter floor (``recoveries`` counts it); a step that raises a
    linear-algebra error or produces a non-finite number is undone and counted
    (``recoveries`` and ``failed_steps``): a comparison never dies in the middle
    and ``estimate()`` never returns NaN. Then, if enabled, the belief is
    truncated to the map's free space (the arena or a polygon map:
    :func:`~filter_zoo.estimators.gaussian.truncation.truncate_to_map`; on an
    occupancy grid there are no half-plane constraints, truncation is off and
    the counter ``truncation_unavailable`` is 1): after each update
    when ``truncate`` (default on), after each prediction too when
    ``truncate_after_predict``.

Counters (``diagnostics()``): ``updates``, ``beams_used``, ``beams_unusable``
(expected or measured beyond max range), ``beams_near_max_range``,
``gating_rejections``,
``beams_discontinuous`` (sigma points or members straddling a cylinder's
silhouette, see :meth:`~filter_zoo.estimators.gaussian.measurement.RangeMeasurement.expected_and_continuity`),
``truncations`` (steps the truncation changed the belief),
``truncated_constraints`` (constraint applications), ``recoveries``,
``failed_steps``.
"""

from __future__ import annotations

import abc
import copy
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy import stats

from filter_zoo.estimators.gaussian.field import FieldMeasurement
from filter_zoo.estimators.gaussian.linalg import ABSOLUTE_JITTER, RELATIVE_JITTER, repair_covariance
from filter_zoo.estimators.gaussian.measurement import (
    BatchCache,
    RangeMeasurement,
    expected_and_continuity,
)
from filter_zoo.estimators.gaussian.poses import process_noise
from filter_zoo.estimators.gaussian.safety import COUNT_NAMES, BeliefWatch, check_belief, select_beams
from filter_zoo.estimators.gaussian.truncation import (
    CYLINDER_SIGMA_REACH,
    INACTIVE_DISTANCE,
    map_constraints,
    truncate_to_map,
    wall_constraints,
)
from filter_zoo.estimators.interface import Estimate, Estimator
from filter_zoo.estimators.models import FieldMeasurementModel, GaussianMeasurement
from filter_zoo.estimators.parameters import Boolean, Interval, param
from filter_zoo.estimators.priors import Prior
from filter_zoo.estimators.statistics import nearest_positive_definite, symmetrise
from filter_zoo.estimators.tags import EstimatorTags
from filter_zoo.world.compiling import read_only
from filter_zoo.world.kinematics import wrap_angle
from filter_zoo.world.maps.arena import Arena

#: A beam predicted within this many innovation standard deviations of max
#: range is left out: the sensor reports inf beyond max range, so a finite
#: reading there comes from a censored (short-biased) distribution.
CENSORING_SIGMAS = 3.0

# What a filterpy step raises when the numbers go bad (ArithmeticError covers
# overflow and floating-point errors; scipy raises ValueError on non-finite input).
_STEP_FAILURES = (np.linalg.LinAlgError, ValueError, ArithmeticError)


@np.errstate(over="ignore", invalid="ignore", divide="ignore")
def _quietly(action: Callable[[], Any]) -> Any:
    """``action()`` with floating-point warnings silenced (one errstate built once, not one per step)."""
    return action()


_COUNTERS = (
    "updates",
    "beams_used",
    "beams_unusable",
    "beams_discontinuous",
    "beams_near_max_range",
    "gating_rejections",
    "truncations",
    "truncated_constraints",
    "recoveries",
    "failed_steps",
)


# --------------------------------------------------------------------- the template
class GaussianEstimator(Estimator):
    """Base of the Gaussian filters (see the module docstring for what it does).

    Subclasses implement ``_initialise``, ``_state``, ``_set_state``,
    ``_propagate``, and ``_predicted_measurement`` and ``_correct`` (which the
    default ``_select_and_correct`` gates with) or ``_select_and_correct``
    itself (the EKF, whose gating is one compiled call). The three safety
    parameters below are declared here once; a subclass declares its own
    parameters after them.
    """

    gate_probability: float = param(
        Interval(float, 0.0, 1.0, closed="right"),
        default=0.99,
        doc="Per-beam chi-square(1) innovation gate probability; 1.0 accepts every usable beam.",
    )
    truncate: bool = param(
        Boolean(),
        default=True,
        doc="Truncate the belief to the map's free space after each update (the arena and polygon maps; "
        'on an occupancy grid truncation is unavailable and ``diagnostics()["truncation_unavailable"]`` is 1).',
    )
    truncate_after_predict: bool = param(Boolean(), default=False, doc="Also truncate after each prediction.")

    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        """Gaussian family, deterministic unless a subclass draws from the generator."""
        return EstimatorTags(family="gaussian", stochastic=False, representation="gaussian")

    # ----------------------------------------------------------- measurement model
    def make_measurement(self) -> GaussianMeasurement:
        """The measurement the filter linearises, built at each reset from ``model.measurement_model``.

        A beam model (``expected`` and ``jacobian``, e.g. the default ray
        caster) becomes a :class:`~filter_zoo.estimators.gaussian.measurement.RangeMeasurement`;
        a likelihood field (``distances`` and ``sigma_hit``) its residual form,
        :class:`~filter_zoo.estimators.gaussian.field.FieldMeasurement`.
        Override in a subclass to run the filter with another object with the
        same members (:class:`~filter_zoo.estimators.models.GaussianMeasurement`),
        e.g. a linear one in tests.

        Raises
        ------
        ValueError
            If the measurement model offers neither form.
        """
        source = self.model.measurement_model
        if callable(getattr(source, "expected", None)) and callable(getattr(source, "jacobian", None)):
            return RangeMeasurement(self.model)
        if isinstance(source, FieldMeasurementModel):
            return FieldMeasurement(source)
        raise ValueError(
            f"model.measurement {type(source).__name__} gives a Gaussian filter neither expected readings and "
            "their jacobian nor end-point distances and sigma_hit"
        )

    @property
    def gate_threshold(self) -> float:
        """Largest accepted normalised squared innovation ``nu^2 / S`` (``inf`` = no gate)."""
        # Cached per probability: scipy's ppf costs more than the rest of an update.
        if getattr(self, "_gate_for", None) != self.gate_probability:
            self._gate_value = float(stats.chi2.ppf(self.gate_probability, 1))
            self._gate_for = self.gate_probability
        return self._gate_value

    # ----------------------------------------------------------- verbs
    def _reset(self, prior: Prior) -> None:
        self.counters.update({name: 0 for name in _COUNTERS})
        self.measurement = self.make_measurement()
        self._max_range = float(getattr(self.measurement, "max_range", np.inf))
        self._constraints = map_constraints(self.model.arena)
        # On a map without half-plane constraints (an occupancy grid) truncation is off, and said so.
        self.counters["truncation_unavailable"] = int(self._constraints is None)
        self._watch = BeliefWatch(self.model.arena)
        self.counters.update({name: 0 for name in BeliefWatch.COUNTERS})
        # The compiled "would truncation change nothing?" check knows the arena's walls and cylinders;
        # on any other map the full truncation decides every step.
        arena = self.model.arena
        self._quick_truncation_check = isinstance(arena, Arena)
        reference = arena if isinstance(arena, Arena) else Arena()
        self._wall_bounds = wall_constraints(reference)[1]
        self._cylinders = np.array(
            [[c.x, c.y, c.radius + reference.robot_radius] for c in reference.cylinders], dtype=float
        ).reshape(-1, 3)
        mean, cov = prior.moments(self.model.arena)
        mean = np.array(mean, dtype=float)
        mean[2] = wrap_angle(mean[2])
        self._initialise(mean, symmetrise(np.array(cov, dtype=float)))

    def spawn(self, mean: np.ndarray, cov: np.ndarray) -> GaussianEstimator:
        """A copy of this reset filter started at ``N(mean, cov)`` (mean (3,), cov (3, 3)), with fresh counters.

        It shares this filter's measurement model and map constraints, which
        reset builds and a bank of filters (the Gaussian sum) would otherwise
        build once per member.
        """
        self._require_reset()
        member = copy.copy(self)
        member.counters = Counter({name: 0 for name in _COUNTERS})
        member.counters["truncation_unavailable"] = self.counters["truncation_unavailable"]
        mean = np.array(mean, dtype=float)
        mean[2] = wrap_angle(mean[2])
        member._initialise(mean, symmetrise(np.array(cov, dtype=float)))
        return member

    def _predict(self, u: float, w: float, dt: float) -> None:
        snapshot = self._snapshot()

        def step() -> None:
            mean, _ = self._state()
            F, Q = self._process_noise(mean, u, w, dt)
            self._propagate(u, w, dt, F, Q)

        self._guarded(step, snapshot)
        self._finish_step(snapshot, self.truncate_after_predict)

    def _update(self, ranges: np.ndarray) -> None:
        snapshot = self._snapshot()
        self.counters["updates"] += 1
        self._watch.before_update(*self._state())
        # The observed components: the scored beams' readings (or, for a likelihood field, zeros).
        targets = getattr(self.measurement, "targets", None)
        if targets is not None:
            ranges = targets(ranges)

        def step() -> tuple[int, ...]:
            # Runs under _guarded's errstate: comparisons with inf or NaN only give
            # False, and every such beam is left out by select_beams anyway.
            return self._select_and_correct(np.asarray(ranges, dtype=float))

        counts = self._guarded(step, snapshot)
        if counts is not None:
            counters = self.counters
            for name, count in zip(COUNT_NAMES, counts, strict=True):
                if count:  # most reasons count nothing in a step
                    counters[name] += count
        self._finish_step(snapshot, self.truncate)

    def _select_and_correct(self, readings: np.ndarray) -> tuple[int, ...]:
        """Choose the beams this update uses and correct with them; return the counts in ``COUNT_NAMES`` order.

        Usable beams (finite, continuous), minus those near max range (the sensor
        censors there: a finite reading is biased short), minus those failing the
        per-beam chi-square(1) gate ``nu_b^2 <= gate S_bb`` on ``nu_b = z_b - h_b(x)``
        (:func:`~filter_zoo.estimators.gaussian.safety.select_beams`), from
        :meth:`_predicted_measurement`; then :meth:`_correct` with those beams.
        The EKF overrides this with one compiled call for its linearisation.
        """
        predicted, variance, discontinuous = self._predicted_measurement()
        passed = np.empty(len(readings), dtype=bool)
        counts = select_beams(
            np.asarray(predicted, dtype=float),
            np.asarray(variance, dtype=float),
            np.asarray(discontinuous, dtype=bool),
            read_only(readings),
            self._max_range,
            CENSORING_SIGMAS,
            self.gate_threshold,
            passed,
        )
        if counts[-1]:
            self._correct(readings, passed)
        return counts

    def _process_noise(self, mean: np.ndarray, u: float, w: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Motion Jacobian ``F`` and ``Q = G M G^T`` at ``mean`` (:func:`~filter_zoo.estimators.gaussian.poses.process_noise`)."""
        return process_noise(self.model, mean, u, w, dt)

    def _estimate(self) -> Estimate:
        mean, cov = self._state()
        mean = np.array(mean, dtype=float)
        mean[2] = wrap_angle(mean[2])
        return Estimate(mean, np.array(cov, dtype=float))

    # ----------------------------------------------------------- safety
    def _guarded(self, action: Callable[[], Any], snapshot: Any) -> Any:
        """Run one filterpy step; on a linear-algebra failure repair ``P`` and retry once, else undo.

        Returns what ``action`` returned, or ``None`` if the step was undone.
        Floating-point warnings are silenced: an overflow or NaN is caught as a
        non-finite result by :meth:`_finish_step` and counted instead.
        """
        for retry in (False, True):
            try:
                return _quietly(action)
            except _STEP_FAILURES:
                self._restore(snapshot)
            if retry:
                self.counters["failed_steps"] += 1
                return None
            self.counters["recoveries"] += 1
            mean, cov = self._state()
            cov, _ = repair_covariance(cov)
            floor = max(ABSOLUTE_JITTER, RELATIVE_JITTER * float(np.trace(cov)) / len(cov))
            self._set_state(mean, nearest_positive_definite(cov, floor=10 * floor))
        return None

    def _finish_step(self, snapshot: Any, truncate: bool) -> None:
        """Wrap, check, repair and (optionally) truncate the belief after a step."""
        mean, cov = self._state()
        finite, cov, factorisable, inactive = self._check_belief(mean, cov)
        if not finite:
            self._restore(snapshot)
            self.counters["recoveries"] += 1
            self.counters["failed_steps"] += 1
            mean, cov = self._state()
            finite, cov, factorisable, inactive = self._check_belief(mean, cov)
        # cov is new (the symmetrised copy); mean is copied only to be wrapped: nothing
        # here writes into the filter's arrays, and _set_state copies or keeps new ones.
        if not -np.pi < mean[2] <= np.pi:
            mean = np.array(mean, dtype=float)
            mean[2] = wrap_angle(mean[2])
        if not self._watch.accept(mean, cov, self.counters):
            self._restore(snapshot)
            return
        if not factorisable:
            cov, repaired = repair_covariance(cov)
            self.counters["recoveries"] += int(repaired)
        # The compiled check answers "would truncation change nothing?" for the usual
        # belief far from every arena constraint; otherwise the full truncation runs.
        skip = factorisable and inactive and self._quick_truncation_check
        if truncate and self._constraints is not None and not skip:
            mean, cov, applied = truncate_to_map(self._constraints, mean, cov)
            self.counters["truncations"] += int(applied > 0)
            self.counters["truncated_constraints"] += applied
        try:
            self._set_state(mean, cov)
        except _STEP_FAILURES:
            self._restore(snapshot)
            self.counters["failed_steps"] += 1

    def _check_belief(self, mean: np.ndarray, cov: np.ndarray) -> tuple[bool, np.ndarray, bool, bool]:
        """:func:`~filter_zoo.estimators.gaussian.safety.check_belief` against this arena."""
        cov = np.ascontiguousarray(cov, dtype=float)
        return check_belief(
            np.ascontiguousarray(mean, dtype=float),
            cov,
            self._wall_bounds,
            self._cylinders,
            INACTIVE_DISTANCE,
            CYLINDER_SIGMA_REACH,
            np.empty_like(cov),  # given, as the EKF gives it, so both are one compiled signature
        )

    def _factorisable(self, cov: np.ndarray) -> np.ndarray:
        """``cov``, or its positive definite repair (counted in ``recoveries``) if Cholesky fails.

        For ``_set_state`` of filters that factorise ``P`` to draw points.
        """
        repaired, changed = repair_covariance(cov)
        if changed:
            self.counters["recoveries"] += 1
            return repaired
        return np.asarray(cov, dtype=float)

    def _snapshot(self) -> Any:
        """Whatever is needed to undo a step (default: copies of mean and covariance)."""
        mean, cov = self._state()
        return np.array(mean, dtype=float), np.array(cov, dtype=float)

    def _restore(self, snapshot: Any) -> None:
        self._set_state(*snapshot)

    # ----------------------------------------------------------- for subclasses
    @abc.abstractmethod
    def _initialise(self, mean: np.ndarray, cov: np.ndarray) -> None:
        """Build the filterpy filter at ``N(mean, cov)``; ``self.rng`` and ``self.measurement`` are set."""

    @abc.abstractmethod
    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current mean (3,) and covariance (3, 3)."""

    @abc.abstractmethod
    def _set_state(self, mean: np.ndarray, cov: np.ndarray) -> None:
        """Replace the belief by ``N(mean, cov)`` (heading already wrapped)."""

    @abc.abstractmethod
    def _propagate(self, u: float, w: float, dt: float, F: np.ndarray, Q: np.ndarray) -> None:
        """Motion step; ``F`` and ``Q`` are the motion Jacobian and process noise at the mean."""

    def _predicted_measurement(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Predicted measurement (B,), innovation variance ``S_bb`` (B,) (noise included), discontinuous (B,).

        A component is ``inf`` (unusable) where any point the filter evaluates
        sees nothing within max range; ``discontinuous`` marks beams whose
        points straddle a jump of the measurement function (left out too).
        Needed by the default :meth:`_select_and_correct`.
        """
        raise NotImplementedError(f"{type(self).__name__} overrides neither _select_and_correct nor this")

    def _batched_measurement(
        self,
        cache: BatchCache,
        points: np.ndarray,
        moments: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``_predicted_measurement`` for sigma-point and ensemble filters.

        Casts every point in one call (priming ``cache`` for filterpy's
        per-point ``hx``), then takes the filter's own measurement moments,
        ``moments(h (N, m), R (m, m)) -> (mean (m,), S (m, m))``, over the beams
        that are finite and continuous at every point.
        """
        expected, continuous = expected_and_continuity(self.measurement, points)
        cache.prime(points, expected)
        finite = np.isfinite(expected).all(axis=0)
        discontinuous = finite & ~continuous
        kept = finite & ~discontinuous
        predicted = np.full(expected.shape[1], np.inf)
        variance = np.full(expected.shape[1], np.inf)
        mean, S = np.zeros(0), np.zeros((0, 0))
        if kept.any():
            mean, S = moments(expected[:, kept], np.diag(self.measurement.variance[kept]))
            predicted[kept] = np.ravel(mean)
            variance[kept] = np.diag(S)
        # Kept for filters that can reuse the moments in their update.
        self._batched_moments = (kept, np.ravel(mean), S)
        return predicted, variance, discontinuous

    def _correct(self, readings: np.ndarray, kept: np.ndarray) -> None:
        """filterpy update with the readings where ``kept`` (B,) is True (for the default :meth:`_select_and_correct`)."""
        raise NotImplementedError(f"{type(self).__name__} overrides neither _select_and_correct nor this")
