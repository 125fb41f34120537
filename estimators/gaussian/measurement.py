"""The measurement model the Gaussian filters share: expected ranges, their Jacobian, usable beams.

A Gaussian filter sees the rangefinder through three questions:

* what each beam should read from a state (one state for the EKF, all sigma
  points or ensemble members at once for the others), by the model's
  measurement model (``model.measurement_model.expected``: on the arena its
  exact analytic caster);
* how each reading changes with the state (the EKF's ``H``), from the
  measurement model's ``jacobian`` (on the arena and polygon maps the
  caster's exact derivatives, :meth:`filter_zoo.world.maps.arena.Arena.cast_jacobian`);
* which beams carry information this step: a beam whose expected or measured
  reading is beyond max range (``inf``) says only "nothing within range", which
  is not a Gaussian observation of anything, so it is left out of the update
  rather than clamped to max range (the rule is applied, with the others, by
  :func:`filter_zoo.estimators.gaussian.safety.select_beams`).

filterpy's sigma-point and ensemble filters call ``hx`` once per point in a
Python loop. :class:`BatchCache` lets them instead evaluate every point in one
vectorised call and serve the per-point calls from a table keyed on the
point's bytes.

:class:`RangeMeasurement` is the adaptor from the beam form
(:class:`~filter_zoo.estimators.models.RangeMeasurementModel`) to what the
filters' update uses,
:class:`~filter_zoo.estimators.models.GaussianMeasurement`; the residual
form's adaptor is :class:`~filter_zoo.estimators.gaussian.field.FieldMeasurement`.
Any other object with the ``GaussianMeasurement`` members can stand in for
them (the tests use a direct position measurement this way, to compare the
filters with a plain linear Kalman filter).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from filter_zoo.estimators.models.measurement import GaussianMeasurement
from filter_zoo.estimators.models.model import Model, noise_variance
from filter_zoo.world.compiling import read_only
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.maps.protocol import DifferentiableMap
from filter_zoo.world.maps.raycast import cast_kernel


def expected_and_continuity(
    measurement: GaussianMeasurement, states: np.ndarray, corners_continuous: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """``measurement.expected_and_continuity(...)`` if it has one, else its ``expected`` and all continuous."""
    both = getattr(measurement, "expected_and_continuity", None)
    if both is not None:
        return both(states, corners_continuous)
    return measurement.expected(states), np.ones(len(measurement.variance), dtype=bool)


class RangeMeasurement:
    """The adaptor of a beam form (``expected`` and ``jacobian``) to a :class:`~filter_zoo.estimators.models.GaussianMeasurement`.

    The observation is the scored beams' readings, ``z = readings[beams]``
    (:meth:`targets`). Continuity across a belief is read from the surfaces
    the map's caster reports (the arena's and polygon maps'); a map without
    surface ids (an occupancy grid, a user's model without a ``world_map``)
    counts every beam as continuous.

    Parameters
    ----------
    model : Model
        Its ``measurement_model`` (expected readings, Jacobian, ``range_max``,
        assumed ``noise``).
    """

    def __init__(self, model: Model) -> None:
        # Any object with the beam-form members (make_measurement checked it has expected and jacobian).
        source: Any = model.measurement_model
        self.source = source
        self.arena = getattr(source, "world_map", None)
        self.beams = np.asarray(source.beams)
        self.angles = np.asarray(source.beam_angles)
        self.max_range = float(source.range_max)
        self._variance = np.full(len(self.beams), noise_variance(model))
        self._all_beams = np.array_equal(self.beams, np.arange(model.rangefinder.beam_count))
        if isinstance(self.arena, Arena):
            # The EKF's caster inputs, built once: the beam cosines and sines here, the arena's
            # geometry by the arena (Arena.cast would redo the trigonometry at every call, which costs
            # about what casting the EKF's seven probes does).
            angles = np.asarray(self.angles, dtype=float).reshape(-1)
            self._cast_inputs = (np.cos(angles), np.sin(angles), *self.arena.kernel_geometry)

    def targets(self, readings: np.ndarray) -> np.ndarray:
        """The observed components (B',) of a full scan (B,): the scored beams' readings."""
        return readings if self._all_beams else readings[self.beams]

    @property
    def variance(self) -> np.ndarray:
        """Assumed noise variance per beam (m^2), shape (B,)."""
        return self._variance

    def expected(self, states: np.ndarray) -> np.ndarray:
        """Expected ranges, shape (N, B), for states (N, 3); ``inf`` beyond max range."""
        return self.source.expected(np.atleast_2d(states))

    def expected_and_continuity(
        self, states: np.ndarray, corners_continuous: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """Expected ranges (N, B) at ``states`` (N, 3), and which beams are continuous across them (B,).

        One ray cast gives both. A beam that hits a cylinder from some states and
        another surface from others crosses the cylinder's silhouette, where the
        range jumps: moments of sigma points or ensemble members on both sides
        of the jump describe no Gaussian, so such a beam is left out of that
        update. A wall-to-wall switch (a corner) is continuous, with a kink: kept
        by default (a statistical linearisation copes with a kink), flagged too
        when ``corners_continuous`` is False (one tangent at the mean does not).
        """
        states = np.atleast_2d(states)
        if isinstance(self.arena, Arena):
            ranges, surface = self.arena.cast(states, self.angles, self.max_range, return_surface=True)
        elif isinstance(self.arena, DifferentiableMap):
            ranges, _, surface = self.arena.cast_jacobian(states, self.angles, self.max_range)
        else:
            return self.expected(states), np.ones(len(self.beams), dtype=bool)
        same = (surface == surface[0]).all(axis=0)
        # Only the arena numbers its surfaces so that a corner (wall to wall, ids < 4) is known to be continuous.
        if not corners_continuous or not isinstance(self.arena, Arena):
            return ranges, same
        return ranges, same | ~(surface >= 4).any(axis=0)

    @property
    def casts_surfaces(self) -> bool:
        """Whether one cast gives ranges, Jacobians and surface numbers (the assignment's arena)."""
        return isinstance(self.arena, Arena)

    def expected_jacobian_and_surfaces(self, probes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Expected ranges (B,) and ``H`` (B, 3) at ``probes[0]``, and the surface hit at every probe (M, B).

        One cast of all ``probes`` (M, 3) gives the EKF's linearisation at the
        mean and the surfaces it checks continuity with (see
        :meth:`filter_zoo.world.maps.arena.Arena.cast` for the surface numbers); only
        where :attr:`casts_surfaces`.
        """
        # Arena.cast_jacobian's compiled cast, with its inputs prepared once (see __init__).
        probes = np.ascontiguousarray(probes, dtype=float)
        count, beams = probes.shape[0], len(self.angles)
        ranges = np.empty((count, beams))
        surface = np.empty((count, beams), dtype=np.int64)
        jacobian = np.empty((count, beams, 3))
        cast_kernel(read_only(probes), *self._cast_inputs, self.max_range, ranges, surface, jacobian)
        return ranges[0], jacobian[0], surface

    def expected_and_jacobian(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Expected ranges (B,) and exact ``H = d range / d (x, y, theta)`` (B, 3) at one state.

        ``H`` rows are zero for beams with no surface within max range.
        """
        ranges, jacobian = self.source.jacobian(np.atleast_2d(state))
        return ranges[0], jacobian[0]


class BatchCache:
    """Serve a per-point function from one vectorised evaluation of a whole batch.

    filterpy's sigma-point and ensemble filters call ``hx(point)`` (or
    ``fx(point)``) once per point in a Python loop. Priming the cache with the
    batch they are about to loop over evaluates ``batch_function`` once, and
    each per-point call becomes a dictionary look-up on the point's bytes
    (the table is built on the first such call). A filter that steps the
    whole batch at once asks :meth:`batch` instead. A point not in the table
    (never expected) is evaluated on its own, so the result is always
    correct; ``misses`` counts those.

    Parameters
    ----------
    batch_function : callable ``(N, D) -> (N, M)``
    """

    def __init__(self, batch_function: Callable[[np.ndarray], np.ndarray]) -> None:
        self.batch_function = batch_function
        self._table: dict[bytes, int] | None = {}
        self.points = np.zeros((0, 0))
        self.outputs = np.zeros((0, 0))
        self.columns: np.ndarray | slice = slice(None)
        self.misses = 0

    def prime(self, points: np.ndarray, outputs: np.ndarray | None = None) -> np.ndarray:
        """Evaluate all ``points`` (N, D) at once (or take ``outputs`` (N, M) already computed for them)."""
        points = np.ascontiguousarray(points, dtype=float)
        if outputs is None:
            outputs = self.batch_function(points)
        self.outputs = np.asarray(outputs, dtype=float)
        self.points = points
        self._table = None
        self.columns = slice(None)
        return self.outputs

    @property
    def table(self) -> dict[bytes, int]:
        """Row index of each primed point, by the point's bytes."""
        if self._table is None:
            self._table = {row.tobytes(): index for index, row in enumerate(self.points)}
        return self._table

    def select(self, columns: np.ndarray | slice) -> None:
        """Make per-point calls return only these output columns (the beams kept this step)."""
        self.columns = columns

    def batch(self, points: np.ndarray) -> np.ndarray:
        """The outputs (N, M) for all ``points`` (N, D): the primed table if they are its points, else evaluated."""
        points = np.ascontiguousarray(points, dtype=float)
        if points.shape == self.points.shape and np.array_equal(points, self.points):
            return self.outputs[:, self.columns]
        self.misses += 1
        return np.asarray(self.batch_function(points), dtype=float)[:, self.columns]

    def __call__(self, point: np.ndarray, *args: object, **kwargs: object) -> np.ndarray:
        """The output for one point (extra arguments, such as filterpy's ``dt``, are ignored)."""
        index = self.table.get(np.ascontiguousarray(point, dtype=float).tobytes())
        if index is None:
            self.misses += 1
            return np.asarray(self.batch_function(np.atleast_2d(point)), dtype=float)[0][self.columns]
        return self.outputs[index][self.columns]
