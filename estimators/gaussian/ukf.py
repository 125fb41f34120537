"""The unscented Kalman filter on filterpy's :class:`~filterpy.kalman.UnscentedKalmanFilter`.

Assumptions: the belief is Gaussian and is represented well by Merwe's scaled
sigma points (``2n + 1 = 7`` for the pose); odometry and range noise are
zero-mean Gaussian with the model's assumed spreads (shared machinery in
:mod:`filter_zoo.estimators.gaussian.base`).

Angles go through filterpy's hooks: ``x_mean_fn`` is
:func:`~filter_zoo.estimators.gaussian.poses.pose_mean` (circular heading mean),
``residual_x`` and the sigma points' ``subtract`` are
:func:`~filter_zoo.estimators.gaussian.poses.pose_residual` (wrapped heading difference),
``state_add`` is :func:`~filter_zoo.estimators.gaussian.poses.pose_add`. Ranges are not
angles, so ``residual_z`` is ``numpy.subtract``, which also keeps filterpy's
unscented transform of the measurements on its vectorised path.

filterpy calls ``hx`` once per sigma point. Here ``hx`` is a
:class:`~filter_zoo.estimators.gaussian.measurement.BatchCache`: before each update all
sigma points are ray-cast in one :meth:`~filter_zoo.world.maps.arena.Arena.cast` call, and
the per-point calls are table look-ups returning the step's kept beams. The
number of beams changes per step (unusable and gated beams are left out), so
``z`` and ``R`` are passed at the step's size.

filterpy's UKF also loops in Python over the sigma points when it draws them
(one ``subtract`` per point, scipy's Cholesky), propagates them (one ``fx``
per point) and forms the cross-covariance and, with a non-default
``residual_x``, the predicted covariance (one ``numpy.outer`` per point).
:class:`PoseSigmaPoints` and :class:`UnicycleUnscentedKalmanFilter` keep
filterpy's algebra but do each of these for all points at once
(:func:`broadcast_unscented_transform`), with LAPACK's Cholesky called directly
(:func:`~filter_zoo.estimators.gaussian.linalg.cholesky_factor`: the same factor, a fifth
of scipy's per-call cost on a 3x3).

Defaults ``alpha = 1, beta = 2, kappa = 0``: the points sit at
``sqrt(3)`` standard deviations with non-negative weights (the central mean
weight is 0), so the predicted covariance stays positive semi-definite and the
points probe the wall/cylinder structure at the scale of the belief; a tiny
``alpha`` would make the UKF a finite-difference EKF.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from filterpy.kalman import (
    MerweScaledSigmaPoints,
    UnscentedKalmanFilter,
    unscented_transform,
)

from filter_zoo.estimators.gaussian.base import GaussianEstimator
from filter_zoo.estimators.gaussian.linalg import upper_cholesky
from filter_zoo.estimators.gaussian.measurement import BatchCache
from filter_zoo.estimators.gaussian.poses import pose_add, pose_mean, pose_residual
from filter_zoo.estimators.parameters import Interval, param
from filter_zoo.estimators.statistics import symmetrise
from filter_zoo.world.kinematics import unicycle_step


def unicycle_transition(state: np.ndarray, dt: float, u: float = 0.0, w: float = 0.0) -> np.ndarray:
    """filterpy's ``fx(x, dt, **fx_args)``: the exact unicycle arc for one sigma point (3,) or all of them (N, 3)."""
    return unicycle_step(state, u, w, dt)


def broadcast_unscented_transform(
    sigmas: np.ndarray,
    Wm: np.ndarray,
    Wc: np.ndarray,
    noise_cov: np.ndarray | None = None,
    mean_fn: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    residual_fn: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """filterpy's :func:`~filterpy.kalman.unscented_transform` for a ``residual_fn`` that broadcasts.

    filterpy calls a custom ``residual_fn`` once per point; here it is called
    once on all points (``residual_fn((N, n), (n,)) -> (N, n)``, as
    :func:`~filter_zoo.estimators.gaussian.poses.pose_residual` and ``numpy.subtract`` do).

    Returns
    -------
    x : numpy.ndarray, shape (n,)
        ``sum_i Wm_i chi_i`` (or ``mean_fn(sigmas, Wm)``).
    P : numpy.ndarray, shape (n, n)
        ``sum_i Wc_i (chi_i - x)(chi_i - x)^T + noise_cov``, symmetrised.
    """
    x = Wm @ sigmas if mean_fn is None else mean_fn(sigmas, Wm)
    y = (residual_fn or np.subtract)(sigmas, x)
    P = y.T @ (Wc[:, np.newaxis] * y)
    if noise_cov is not None:
        P = P + noise_cov
    # Exactly symmetric, as the estimator makes every covariance after a step
    # (symmetrising twice changes nothing): the sigma points filterpy's predict
    # draws from this P are then still those of the belief after the step, and
    # need not be drawn again before the update.
    return x, symmetrise(P)


class PoseSigmaPoints(MerweScaledSigmaPoints):
    """Merwe's scaled sigma points of a pose (3,), drawn for all points at once.

    Same points as filterpy's ``MerweScaledSigmaPoints(3, alpha, beta, kappa,
    subtract=pose_residual)`` and the same weights (filterpy's): the rows of
    the upper Cholesky factor ``U`` of ``(lambda + n) P`` are added to and
    subtracted from the mean in one broadcast ``pose_residual``.
    """

    def __init__(self, alpha: float, beta: float, kappa: float) -> None:
        super().__init__(3, alpha, beta, kappa, sqrt_method=upper_cholesky, subtract=pose_residual)

    def sigma_points(self, x: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Sigma points (2n + 1, n): ``chi_0 = x``, ``chi_k = x + U_k``, ``chi_{n+k} = x - U_k``."""
        x = np.asarray(x, dtype=float).reshape(self.n)
        lambda_ = self.alpha**2 * (self.n + self.kappa) - self.n
        U = self.sqrt((lambda_ + self.n) * np.asarray(P, dtype=float))
        sigmas = self.subtract(x, np.concatenate((np.zeros((1, self.n)), -U, U)))
        sigmas[0] = x  # unwrapped, as filterpy leaves it
        return sigmas


class UnicycleUnscentedKalmanFilter(UnscentedKalmanFilter):
    """filterpy's UKF propagating all sigma points in one ``fx`` call and forming ``P_xz`` at once.

    ``fx`` must map points (N, 3) to (N, 3); ``residual_x`` and ``residual_z``
    must broadcast over points. ``predict`` uses
    :func:`broadcast_unscented_transform` unless another ``UT`` is given.
    """

    def predict(
        self, dt: float | None = None, UT: Callable | None = None, fx: Callable | None = None, **fx_args: Any
    ) -> None:
        """filterpy's unscented predict, through :func:`broadcast_unscented_transform` unless ``UT`` is given."""
        super().predict(dt=dt, UT=UT or broadcast_unscented_transform, fx=fx, **fx_args)

    def compute_process_sigmas(self, dt: float, fx: Callable | None = None, **fx_args: Any) -> None:
        """Propagate all sigma points through ``fx`` in one call (filterpy loops over them)."""
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        self.sigmas_f = (fx or self.fx)(sigmas, dt, **fx_args)

    def cross_variance(self, x: np.ndarray, z: np.ndarray, sigmas_f: np.ndarray, sigmas_h: np.ndarray) -> np.ndarray:
        """The cross-covariance (n, m) of the state and measurement sigma points, in one product."""
        # P_xz = sum_i Wc_i (chi_i - x)(Z_i - z)^T
        dx = self.residual_x(sigmas_f, x)
        dz = self.residual_z(sigmas_h, z)
        return (self.Wc[:, np.newaxis] * dx).T @ dz


class UnscentedKalman(GaussianEstimator):
    """Unscented Kalman filter with batched ray casting, circular heading and arena truncation."""

    description = "Unscented Kalman filter (filterpy, Merwe points), batched ray casting, gating, PDF truncation"

    alpha: float = param(Interval(float, 0.0, None, closed="neither"), default=1.0, doc="Sigma-point spread.")
    beta: float = param(
        Interval(float, 0.0, None), default=2.0, doc="Prior-distribution term (2 is optimal for a Gaussian)."
    )
    # 3 + kappa > 0: the sigma-point spread sqrt(3 + lambda) must be real.
    kappa: float = param(
        Interval(float, -3.0, None, closed="neither"), default=0.0, doc="Secondary scaling, with ``3 + kappa > 0``."
    )

    def _initialise(self, mean: np.ndarray, cov: np.ndarray) -> None:
        self.points = PoseSigmaPoints(self.alpha, self.beta, self.kappa)
        self.cache = BatchCache(self.measurement.expected)
        self.filter = UnicycleUnscentedKalmanFilter(
            dim_x=3,
            dim_z=len(self.measurement.variance),
            dt=1.0,
            hx=self.cache,
            fx=self._transition,
            points=self.points,
            x_mean_fn=pose_mean,
            residual_x=pose_residual,
            residual_z=np.subtract,
            state_add=pose_add,
        )
        self._drawn_from: tuple[np.ndarray, np.ndarray] | None = None
        self._set_state(mean, cov)

    def _transition(self, state: np.ndarray, dt: float, u: float = 0.0, w: float = 0.0) -> np.ndarray:
        """filterpy's ``fx``: the motion model's noise-free step for all sigma points (N, 3)."""
        return self.model.motion_model.propagate(state, u, w, dt)

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.filter.x, self.filter.P

    def _set_state(self, mean: np.ndarray, cov: np.ndarray) -> None:
        self.filter.x = np.array(mean, dtype=float)
        self.filter.P = self._factorisable(cov)

    def _sigma_points(self) -> np.ndarray:
        """filterpy's ``sigmas_f``, redrawn if the belief changed since they were drawn.

        filterpy's update uses the points its predict left; after an update or
        a truncation they no longer describe the belief, so they are redrawn
        (lazily: a predict draws its own).
        """
        drawn = self._drawn_from
        if drawn is None or not (np.array_equal(drawn[0], self.filter.x) and np.array_equal(drawn[1], self.filter.P)):
            self.filter.sigmas_f = self.points.sigma_points(self.filter.x, self.filter.P)
            self._drawn_from = (self.filter.x.copy(), self.filter.P.copy())
        return self.filter.sigmas_f

    def _propagate(self, u: float, w: float, dt: float, F: np.ndarray, Q: np.ndarray) -> None:
        self.filter.Q = Q
        self.filter.predict(dt=dt, u=u, w=w)
        # filterpy's predict ends by drawing sigma points from the predicted (x, P).
        self._drawn_from = (self.filter.x.copy(), self.filter.P.copy())

    def _predicted_measurement(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._batched_measurement(
            self.cache,
            self._sigma_points(),
            lambda h, R: unscented_transform(h, self.points.Wm, self.points.Wc, R),
        )

    def _correct(self, readings: np.ndarray, kept: np.ndarray) -> None:
        self.cache.select(kept)
        # The unscented transform of the kept beams is a block of the one the gate
        # already computed; hand it to filterpy's update instead of redoing it.
        usable, predicted, S = self._batched_moments
        index = np.flatnonzero(kept[usable])
        moments = (predicted[index], S[np.ix_(index, index)])
        self.filter.update(readings[kept], R=np.diag(self.measurement.variance[kept]), UT=lambda *_: moments)
