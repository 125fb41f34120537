"""The extended Kalman filter on filterpy's :class:`~filterpy.kalman.ExtendedKalmanFilter`.

Assumptions: the belief is Gaussian; the unicycle motion and the ray-cast
ranges are close to linear over the belief's spread (first-order Taylor
expansion); odometry and range noise are zero-mean Gaussian with the model's
assumed spreads. The shared machinery (priors, ``Q = G M G^T``, usable beams,
gating, repair, truncation) is in :mod:`filter_zoo.estimators.gaussian.base`.

filterpy's EKF predicts linearly (``x = F x + B u``). Its documented extension
point is ``predict_x``, which :class:`UnicycleExtendedKalmanFilter` overrides
with the exact unicycle arc, ``x = f(x, u)``; filterpy's ``predict`` then
applies ``P = F P F^T + Q`` with ``F`` and ``Q`` set for the step. filterpy's
``update`` already uses the Joseph form ``P = (I - K H) P (I - K H)^T + K R K^T``,
and is called with only the usable, ungated beams (``z``, ``H`` and ``R`` of the
step's size), with ``H`` from the caster's exact derivatives.

One guard beyond gating: a beam whose ray crosses a cylinder's silhouette
within the belief (its range jumps from cylinder to wall) has no useful
linearisation, and gating alone let such beams through often enough to make
the filter overconfident (by the Bar-Shalom NEES test that
``tests/test_gaussian_consistency.py`` runs). The beam's
surface is checked at the mean +- sqrt(3) standard deviations along each
Cholesky direction (one extra batched cast of 7 points); a beam that hits a
different surface anywhere there (a cylinder silhouette, or a corner, whose
kink one tangent cannot follow either) is left out of that update and counted
in ``beams_discontinuous``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from filter_zoo.estimators.gaussian.base import CENSORING_SIGMAS, GaussianEstimator
from filter_zoo.estimators.gaussian.measurement import expected_and_continuity
from filter_zoo.estimators.gaussian.safety import check_belief, probe_points, select_linearised_beams, unpack_kept_beams
from filter_zoo.estimators.gaussian.truncation import CYLINDER_SIGMA_REACH, INACTIVE_DISTANCE
from filter_zoo.estimators.models import MotionModel, UnicycleMotionModel
from filter_zoo.world.compiling import read_only

#: The continuity probes' distance from the mean, in standard deviations along each Cholesky direction.
_PROBE_SCALE = float(np.sqrt(3.0))


class UnicycleExtendedKalmanFilter(ExtendedKalmanFilter):
    """filterpy's EKF with the nonlinear prediction ``x = f(x, u)`` of a motion model.

    ``predict(u=(speed, turn_rate, dt))`` moves the mean by ``motion.propagate``
    (default the exact unicycle arc); set ``F`` and ``Q`` for the step first.
    """

    motion: MotionModel = UnicycleMotionModel()
    x: np.ndarray

    def predict_x(self, u: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> None:
        """Move the mean by the unicycle's exact arc for ``u = (speed, turn_rate, dt)``."""
        speed, turn_rate, dt = u
        self.x = self.motion.propagate(np.asarray(self.x), speed, turn_rate, dt)


class ExtendedKalman(GaussianEstimator):
    """Extended Kalman filter with analytic ray-cast Jacobians and arena truncation."""

    description = "Extended Kalman filter (filterpy), exact ray-cast Jacobians, per-beam gating, PDF truncation"

    def _initialise(self, mean: np.ndarray, cov: np.ndarray) -> None:
        self.filter = UnicycleExtendedKalmanFilter(dim_x=3, dim_z=len(self.measurement.variance))
        self.filter.motion = self.model.motion_model
        # The arena: one compiled cast gives the linearisation and the surface at every probe.
        self._casts_surfaces = bool(getattr(self.measurement, "casts_surfaces", False))
        # The probes of each update, in one buffer: the measurement model reads them and lets go.
        self._probes = np.empty((2 * len(mean) + 1, len(mean)))
        # Which beams the last update kept (written by the compiled selection).
        self._passed = np.zeros(len(self.measurement.variance), dtype=bool)
        self._set_state(mean, cov)

    # filterpy's EKF replaces x and P by new arrays at every predict and update and
    # never writes into them; here only the end-of-step check writes into P (its
    # symmetrisation, which no one else holds but the snapshot, taken at the step's
    # start and used to restore only a belief that check found not finite). So the
    # snapshot can be the arrays themselves, and _set_state can keep the arrays it is given.
    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.filter.x, self.filter.P

    def _check_belief(self, mean: np.ndarray, cov: np.ndarray) -> tuple[bool, np.ndarray, bool, bool]:
        # Symmetrised in place (a new array costs more than the check itself, see check_belief);
        # P is a float64 array of filterpy's or _set_state's, so this converts nothing.
        cov = np.ascontiguousarray(cov, dtype=float)
        return check_belief(
            np.ascontiguousarray(mean, dtype=float),
            cov,
            self._wall_bounds,
            self._cylinders,
            INACTIVE_DISTANCE,
            CYLINDER_SIGMA_REACH,
            cov,
        )

    _snapshot = _state

    def _set_state(self, mean: np.ndarray, cov: np.ndarray) -> None:
        self.filter.x = np.asarray(mean, dtype=float)
        self.filter.P = np.asarray(cov, dtype=float)

    def _propagate(self, u: float, w: float, dt: float, F: np.ndarray, Q: np.ndarray) -> None:
        self.filter.F = F
        self.filter.Q = Q
        self.filter.predict(u=(u, w, dt))

    def _select_and_correct(self, readings: np.ndarray) -> tuple[int, ...]:
        counts, packed = self._select_linearised_beams(readings)
        if counts[-1]:
            z, h, H, R = unpack_kept_beams(packed, counts[-1], len(self._probes[0]))
            self._correct_beams(z, h, H, R)
        return counts

    @property
    def kept_beams(self) -> np.ndarray:
        """Which scored beams the last update used, shape (B',), bool (a copy; all False before any update)."""
        return self._passed.copy()

    def _correct_beams(self, z: np.ndarray, h: np.ndarray, H: np.ndarray, R: np.ndarray) -> None:
        """filterpy's update with the kept beams: readings ``z`` (K,), predictions ``h`` (K,), ``H`` (K, 3), ``R`` (K, K).

        The iterated and invariant EKFs override this; which beams were kept is
        in ``self._passed`` (B,).
        """
        self.filter.update(z, HJacobian=lambda x: H, Hx=lambda x: h, R=R)

    def _select_linearised_beams(self, readings: np.ndarray) -> tuple[tuple[int, ...], np.ndarray]:
        """The beams an update uses, linearised at the mean: counts in ``COUNT_NAMES`` order and the packed beams.

        Fills ``self._passed``; :func:`~filter_zoo.estimators.gaussian.safety.unpack_kept_beams`
        unpacks the beams' ``z``, ``h``, ``H`` and ``R``.
        """
        x, P = self._state()
        # The linearisation is only trusted where the range is continuous over the
        # belief: probe it at the mean +- sqrt(3) standard deviations along each
        # Cholesky direction (the points an unscented transform would use).
        probes, factorised = probe_points(x, P, _PROBE_SCALE, self._probes)
        if not factorised:
            raise np.linalg.LinAlgError("the covariance is not positive definite")
        if self._casts_surfaces:
            # A RangeMeasurement on the arena (looked up each time: the bench's split times it).
            arena_measurement: Any = self.measurement
            expected, H, surface = arena_measurement.expected_jacobian_and_surfaces(probes)
        else:
            # Any other map or model: continuity from the probes' expected readings; a
            # discontinuous beam is one whose surface "changes" at some probe.
            expected, H = self.measurement.expected_and_jacobian(x)
            expected, H = np.asarray(expected, dtype=float), np.asarray(H, dtype=float)
            _, continuous = expected_and_continuity(self.measurement, probes, corners_continuous=False)
            surface = np.zeros((2, len(expected)), dtype=np.int64)
            surface[1] = ~np.asarray(continuous, dtype=bool)
        # Per-beam S_bb = H_b P H_b^T + R_b, the rules of select_beams, and the kept
        # beams' z, h, H and R, in one compiled call.
        return select_linearised_beams(
            expected,
            H,
            P,
            self.measurement.variance,
            surface,
            read_only(readings),
            self._max_range,
            CENSORING_SIGMAS,
            self.gate_threshold,
            self._passed,
        )
