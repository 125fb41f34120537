"""The cubature Kalman filter on filterpy's :class:`~filterpy.kalman.CubatureKalmanFilter`.

Assumptions: the belief is Gaussian and the third-degree spherical-radial
cubature rule (Arasaratnam and Haykin, 2009: ``2n = 6`` equally weighted
points at ``+-sqrt(n)`` standard deviations) integrates the motion and the
ray-cast ranges well enough; odometry and range noise are zero-mean Gaussian
with the model's assumed spreads (shared machinery in
:mod:`filter_zoo.estimators.gaussian.base`).

filterpy's CKF has no angle hooks in its algebra: it stores ``x_mean_fn`` and
``residual_x`` but never calls them, averages the propagated points with a
plain mean, and its ``update`` reuses the *propagated* points, so the process
noise ``Q`` never reaches the state-measurement cross-covariance. The one
documented override, :meth:`UnicycleCubatureKalmanFilter.predict`, keeps
filterpy's ``spherical_radial_sigmas`` and ``ckf_transform`` but propagates
with continuous headings (:func:`~filter_zoo.estimators.gaussian.poses.propagate_poses`),
so the plain mean of the points is the circular mean for spreads below pi;
the estimator then redraws the cubature points from the predicted ``(x, P)``
before filterpy's unmodified ``update`` runs, as the published CKF does. The
filter keeps filterpy's column-vector convention (``x`` of shape (3, 1), ``z``
of shape (m, 1)). Per-point ``hx`` calls are served from one batched ray cast.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import CubatureKalmanFilter
from filterpy.kalman.CubatureKalmanFilter import ckf_transform, spherical_radial_sigmas

from filter_zoo.estimators.gaussian.base import GaussianEstimator
from filter_zoo.estimators.gaussian.filterpy_tools import with_globals
from filter_zoo.estimators.gaussian.linalg import upper_cholesky
from filter_zoo.estimators.gaussian.measurement import BatchCache
from filter_zoo.estimators.gaussian.poses import propagate_poses
from filter_zoo.estimators.models import MotionModel

#: filterpy's cubature points, with the factor scipy's ``cholesky`` gives (upper ``U``) taken from LAPACK's
#: ``potrf`` directly (:func:`~filter_zoo.estimators.gaussian.linalg.upper_cholesky`): the same bits without
#: scipy's validation and dispatch, several microseconds per call at three calls per step.
_cubature_points = with_globals(spherical_radial_sigmas, cholesky=upper_cholesky)


class UnicycleCubatureKalmanFilter(CubatureKalmanFilter):
    """filterpy's CKF whose prediction keeps headings continuous and propagates all points at once.

    ``predict(dt, fx_args=(u, w))``; ``fx`` must map (N, 3) points to (N, 3).
    ``update`` is filterpy's, rebound to invert ``S`` with ``numpy.linalg.inv``:
    scipy 1.17's ``scipy.linalg.inv`` (filterpy's choice) goes through a
    threaded batched path that took milliseconds per 5x5 matrix on two busy
    cores, versus microseconds for numpy.
    """

    update = with_globals(CubatureKalmanFilter.update, inv=np.linalg.inv)

    x: np.ndarray
    P: np.ndarray

    def predict(self, dt: float | None = None, fx_args: tuple = ()) -> None:
        """The cubature predict: the points propagated through ``fx`` in one call, then their mean and covariance plus ``Q``."""
        dt = self._dt if dt is None else dt
        points = _cubature_points(np.asarray(self.x), np.asarray(self.P))
        self.sigmas_f = self.fx(points, dt, *fx_args)
        self.x, self.P = ckf_transform(self.sigmas_f, self.Q)
        self.x_prior = self.x.copy()
        self.P_prior = self.P.copy()


def _propagate_points(points: np.ndarray, dt: float, u: float, w: float, motion: MotionModel) -> np.ndarray:
    return propagate_poses(points, u, w, dt, motion)


class CubatureKalman(GaussianEstimator):
    """Cubature Kalman filter with batched ray casting, continuous heading and arena truncation."""

    description = "Cubature Kalman filter (filterpy), batched ray casting, gating, PDF truncation"

    def _initialise(self, mean: np.ndarray, cov: np.ndarray) -> None:
        self.cache = BatchCache(self.measurement.expected)
        self.filter = UnicycleCubatureKalmanFilter(
            dim_x=3, dim_z=len(self.measurement.variance), dt=1.0, hx=self.cache, fx=_propagate_points
        )
        self._set_state(mean, cov)

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.filter.x.ravel(), self.filter.P

    def _set_state(self, mean: np.ndarray, cov: np.ndarray) -> None:
        self.filter.x = np.array(mean, dtype=float).reshape(3, 1)
        self.filter.P = self._factorisable(cov)
        # Redraw the cubature points from the belief as it now is: filterpy's
        # update would otherwise use the propagated points, which miss Q.
        self.filter.sigmas_f = _cubature_points(self.filter.x, self.filter.P)

    def _propagate(self, u: float, w: float, dt: float, F: np.ndarray, Q: np.ndarray) -> None:
        self.filter.Q = Q
        self.filter.predict(dt=dt, fx_args=(u, w, self.model.motion_model))

    def _predicted_measurement(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._batched_measurement(self.cache, self.filter.sigmas_f, ckf_transform)

    def _correct(self, readings: np.ndarray, kept: np.ndarray) -> None:
        self.cache.select(kept)
        # filterpy preallocates sigmas_h at the constructor's dim_z; this step's is smaller.
        self.filter.sigmas_h = np.zeros((len(self.filter.sigmas_f), int(np.count_nonzero(kept))))
        self.filter.update(readings[kept].reshape(-1, 1), R=np.diag(self.measurement.variance[kept]))
