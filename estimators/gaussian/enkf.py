"""The ensemble Kalman filter on filterpy's :class:`~filterpy.kalman.EnsembleKalmanFilter`.

Assumptions: the belief is Gaussian and is represented by ``ensemble_size``
members; the update is the stochastic (perturbed-observation) EnKF, a linear
regression of state on predicted measurement across the ensemble; odometry
and range noise are zero-mean Gaussian with the model's assumed spreads
(shared machinery in :mod:`filter_zoo.estimators.gaussian.base`).

Randomness. filterpy imports ``numpy.random.multivariate_normal`` into its
module and draws the initial ensemble, the process noise and the observation
perturbations from numpy's global generator. :class:`GeneratorEnsembleKalmanFilter`
runs filterpy's own ``initialize`` rebound (per instance,
:func:`~filter_zoo.estimators.gaussian.filterpy_tools.with_globals`) so that name is the
instance's ``numpy.random.Generator.multivariate_normal`` (the one given to
``reset``), and its ensemble-wide ``predict`` and ``update`` draw from it too. Runs are reproducible, two filters never share a stream, and
filterpy's module is left untouched (safe under threads).

Headings. Members keep continuous headings
(:func:`~filter_zoo.estimators.gaussian.poses.propagate_poses`) and are re-centred
within pi of their circular mean after every step, so filterpy's plain means
and differences are the circular ones.

Speed. filterpy's ``predict`` and ``update`` loop over the members in Python
(``fx``, ``hx`` and the gain's correction, once per member);
:class:`GeneratorEnsembleKalmanFilter` runs the same equations on the whole
ensemble at once, and ``hx`` reads the casts already made for the gate
(:meth:`~filter_zoo.estimators.gaussian.measurement.BatchCache.batch`).

The belief reported is the ensemble's sample mean and covariance (``N - 1``
normalisation). Truncation and covariance repair act on that Gaussian and
are carried to the members by the affine map ``m' + L' L^-1 (member - m)``
(``L``, ``L'`` Cholesky factors of the old and new covariance), which gives
the ensemble exactly the truncated moments while keeping its shape; it is not a
per-member projection onto the free space.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

import numpy as np
from filterpy.common import outer_product_sum
from filterpy.kalman import EnsembleKalmanFilter

from filter_zoo.estimators.gaussian.base import GaussianEstimator
from filter_zoo.estimators.gaussian.filterpy_tools import with_globals
from filter_zoo.estimators.gaussian.measurement import BatchCache
from filter_zoo.estimators.gaussian.poses import propagate_poses
from filter_zoo.estimators.interface import Particles
from filter_zoo.estimators.parameters import MAX_ENSEMBLE_SIZE, Interval, param
from filter_zoo.estimators.statistics import circular_mean, symmetrise
from filter_zoo.estimators.tags import EstimatorTags
from filter_zoo.world.kinematics import wrap_angle

#: Smallest ensemble: the sample covariance of fewer than 4 members is singular in 3-D.
MIN_ENSEMBLE_SIZE = 4


class GeneratorEnsembleKalmanFilter(EnsembleKalmanFilter):
    """filterpy's EnKF drawing from a given ``numpy.random.Generator``, stepping the whole ensemble at once.

    Parameters are filterpy's, plus ``rng``, except that ``fx(sigmas, dt)`` and
    ``hx(sigmas)`` take the whole ensemble, (N, dim_x) -> (N, dim_x) and
    (N, dim_z). filterpy's ``predict`` and ``update`` call them once per member
    and add the gain's correction member by member, Python loops that cost
    more than the filter's algebra (three quarters of an update at 100
    members); here those loops are array operations. Everything else is
    filterpy's: its ``initialize``, the equations below in its order, its
    attributes (``x``, ``P``, ``S``, ``SI``, ``K``, the prior and posterior
    copies) and the same draws from ``multivariate_normal`` in the same order.
    ``update`` accepts a ``z`` of any length (the step's kept beams) with an
    ``R`` of that size.
    """

    sigmas: np.ndarray

    def __init__(self, x, P, dim_z, dt, N, hx, fx, rng: np.random.Generator) -> None:  # noqa: N803 - filterpy's names
        self.rng = rng
        self.initialize = with_globals(
            EnsembleKalmanFilter.initialize, multivariate_normal=self._multivariate_normal
        ).__get__(self)
        super().__init__(x, P, dim_z, dt, N, hx, fx)

    def _multivariate_normal(self, mean: np.ndarray, cov: np.ndarray, size: int) -> np.ndarray:
        # eigh handles the rank-2 process noise G M G^T, which Cholesky would reject.
        return self.rng.multivariate_normal(mean, cov, size, method="eigh")

    def predict(self) -> None:
        """Forecast: ``sigma_i <- fx(sigma_i) + e_i``, ``e_i ~ N(0, Q)``; ``x``, ``P`` the ensemble's moments."""
        N = self.N  # noqa: N806 - filterpy's name
        members: np.ndarray = np.array(self.fx(self.sigmas, self.dt), dtype=np.float64)
        members += self._multivariate_normal(self._mean, self.Q, N)
        self.sigmas = members
        self.x = np.mean(members, axis=0)
        self.P = outer_product_sum(members - self.x) / (N - 1)
        self.x_prior = np.copy(self.x)
        self.P_prior = np.copy(self.P)

    def update(self, z: np.ndarray | None, R: np.ndarray | float | None = None) -> None:  # R: filterpy's name
        """Analysis with perturbed observations (Evensen): ``sigma_i += K (z + e_i - h(sigma_i))``, ``e_i ~ N(0, R)``."""
        if z is None:
            self.z = np.array([[None] * self.dim_z]).T
            self.x_post = self.x.copy()
            self.P_post = self.P.copy()
            return
        noise: np.ndarray = np.asarray(self.R if R is None else R, dtype=np.float64)
        if noise.ndim == 0:
            noise = np.eye(self.dim_z) * noise
        N = self.N  # noqa: N806 - filterpy's name
        members: np.ndarray = self.sigmas
        # C order, as filterpy's row-by-row fill: numpy's mean over members sums in memory order.
        sigmas_h = np.ascontiguousarray(self.hx(members), dtype=np.float64).reshape(N, len(z))
        z_mean = np.mean(sigmas_h, axis=0)
        # Innovation covariance S = P_zz and cross covariance P_xz, both over N - 1.
        P_zz = outer_product_sum(sigmas_h - z_mean) / (N - 1) + noise
        P_xz = outer_product_sum(members - self.x, sigmas_h - z_mean) / (N - 1)
        self.S = P_zz
        self.SI = self.inv(self.S)
        self.K = np.dot(P_xz, self.SI)
        e_r = self._multivariate_normal(self._mean_z, noise, N)
        # One gemv per member, as filterpy's dot(K, .) in its loop: a stacked matrix-vector product.
        members += np.matmul(self.K, (z + e_r - sigmas_h)[..., None])[..., 0]
        self.x = np.mean(members, axis=0)
        self.P = self.P - np.dot(np.dot(self.K, self.S), self.K.T)
        self.z = copy.deepcopy(z)
        self.x_post = self.x.copy()
        self.P_post = self.P.copy()


def _affine_remap(
    members: np.ndarray, old: tuple[np.ndarray, np.ndarray], new: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
    """Members with moments ``old`` moved so their moments become ``new``."""
    old_mean, old_cov = old
    new_mean, new_cov = new
    old_factor = np.linalg.cholesky(old_cov)
    new_factor = np.linalg.cholesky(new_cov)
    # (L' L^-1)^T applied to row vectors: Y = L^-T L'^T. numpy rather than
    # scipy.linalg: scipy 1.17's threaded small-matrix path was orders of magnitude slower here.
    transform = np.linalg.solve(old_factor.T, new_factor.T)
    deviations = members - old_mean
    deviations[:, 2] = wrap_angle(deviations[:, 2])
    return new_mean + deviations @ transform


class EnsembleKalman(GaussianEstimator):
    """Stochastic ensemble Kalman filter with generator-driven draws, gating and arena truncation."""

    description = (
        "Ensemble Kalman filter (filterpy, perturbed observations drawn from the reset generator), "
        "batched ray casting, gating, PDF truncation"
    )

    ensemble_size: int = param(
        Interval(int, MIN_ENSEMBLE_SIZE, MAX_ENSEMBLE_SIZE),
        default=100,
        doc="Number of members (at most ``MAX_ENSEMBLE_SIZE``; fewer than 4 give a singular sample covariance).",
    )
    inflation: float = param(
        Interval(float, 1.0, None),
        default=1.015,
        doc="Multiplicative covariance inflation applied to the forecast ensemble after each prediction "
        "(members' deviations from the mean scaled by ``sqrt(inflation)``, Anderson and Anderson 1999); "
        "1.0 is filterpy's plain EnKF. A finite ensemble's noisy gain makes the stochastic EnKF overconfident "
        "(its NEES too large), and too much inflation makes it over-cautious. The default was chosen for 100 "
        "members on the Bar-Shalom NEES test (30 runs of 60 s) and checked on other seeds; "
        "``tests/test_gaussian_consistency.py`` runs that test. Retune it with ``ensemble_size``.",
    )

    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        """A Gaussian filter that draws its ensemble and perturbations from the generator."""
        return dataclasses.replace(
            super().estimator_tags(), stochastic=True, holds_particles=True, representation="ensemble"
        )

    # ----------------------------------------------------------- state
    def _initialise(self, mean: np.ndarray, cov: np.ndarray) -> None:
        self.cache = BatchCache(self.measurement.expected)
        self._motion: tuple[float, float] = (0.0, 0.0)
        self.filter = GeneratorEnsembleKalmanFilter(
            x=mean,
            P=cov,
            dim_z=len(self.measurement.variance),
            dt=1.0,
            N=int(self.ensemble_size),
            hx=self.cache.batch,
            fx=self._move_members,
            rng=self.rng,
        )
        self._recentre()

    def _recentre(self) -> None:
        """Headings within pi of their circular mean, the mean in (-pi, pi]; refresh filterpy's x and P."""
        members = self.filter.sigmas
        centre = circular_mean(members[:, 2])
        members[:, 2] = centre + wrap_angle(members[:, 2] - centre)
        self.filter.x = members.mean(axis=0)
        self.filter.P = symmetrise(np.cov(members, rowvar=False, ddof=1))

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.filter.x, self.filter.P

    def _set_state(self, mean: np.ndarray, cov: np.ndarray) -> None:
        current = (self.filter.x.copy(), self.filter.P.copy())
        target_mean = np.array(mean, dtype=float)
        # Keep the members' heading branch: the target heading nearest the current one.
        target_mean[2] = current[0][2] + wrap_angle(target_mean[2] - current[0][2])
        target_cov = self._factorisable(cov)
        if np.array_equal(target_cov, current[1]):
            if np.array_equal(target_mean, current[0]):
                return
            self.filter.sigmas = self.filter.sigmas + (target_mean - current[0])
        else:
            self.filter.sigmas = _affine_remap(self.filter.sigmas, current, (target_mean, target_cov))
        self._recentre()

    @property
    def particles(self) -> Particles | None:
        """The ensemble as equally weighted particles (headings wrapped), for plots and diagnostics."""
        if not getattr(self, "_ready", False):
            return None
        members = self.filter.sigmas.copy()
        members[:, 2] = wrap_angle(members[:, 2])
        return Particles(members, np.full(len(members), 1.0 / len(members)))

    def _snapshot(self) -> Any:
        return self.filter.sigmas.copy(), self.filter.x.copy(), self.filter.P.copy()

    def _restore(self, snapshot: Any) -> None:
        members, mean, cov = snapshot
        self.filter.sigmas = members.copy()
        self.filter.x = mean.copy()
        self.filter.P = cov.copy()

    # ----------------------------------------------------------- steps
    def _move_members(self, members: np.ndarray, dt: float) -> np.ndarray:
        u, w = self._motion
        return propagate_poses(members, u, w, dt, self.model.motion_model)

    def _propagate(self, u: float, w: float, dt: float, F: np.ndarray, Q: np.ndarray) -> None:
        self.filter.Q = Q
        self._motion = (u, w)
        self.filter.dt = dt
        self.filter.predict()
        if self.inflation != 1.0:
            mean = self.filter.sigmas.mean(axis=0)
            self.filter.sigmas = mean + np.sqrt(self.inflation) * (self.filter.sigmas - mean)
        self._recentre()

    def _predicted_measurement(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._batched_measurement(self.cache, self.filter.sigmas, self._ensemble_moments)

    @staticmethod
    def _ensemble_moments(h: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # filterpy's own normalisation: P_zz = sum (h - mean)(h - mean)^T / (N - 1) + R.
        return h.mean(axis=0), np.atleast_2d(np.cov(h, rowvar=False, ddof=1)) + R

    def _correct(self, readings: np.ndarray, kept: np.ndarray) -> None:
        count = int(np.count_nonzero(kept))
        self.cache.select(kept)
        # filterpy sizes the observation perturbations from construction-time dim_z.
        self.filter.dim_z = count
        self.filter._mean_z = np.zeros(count)
        self.filter.update(readings[kept], R=np.diag(self.measurement.variance[kept]))
        self._recentre()
