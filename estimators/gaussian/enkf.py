"""The ensemble Kalman filter on filterpy's :class:`~filterpy.kalman.EnsembleKalmanFilter`.

Assumptions: the belief is Gaussian and is represented by ``ensemble_size``
members; the update is the stochastic (perturbed-observation) EnKF, a linear
regression of state on predicted measurement across the ensemble; odometry
and range noise are zero-mean Gaussian with the model's assumed spreads
(shared machinery in :mod:`filter_zoo.estimators.gaussian.base`).

Randomness. filterpy imports ``numpy.random.multivariate_normal`` into its
module and draws the initial ensemble, the process noise and the observation
perturbations from numpy's global generator. :class:`GeneratorEnsembleKalmanFilter`
runs filterpy's own ``initialize``, ``predict`` and ``update`` rebound (per
instance, :func:`~filter_zoo.estimators.gaussian.filterpy_tools.with_globals`) so that name is the
instance's ``numpy.random.Generator.multivariate_normal`` (the one given to
``reset``). Runs are reproducible, two filters never share a stream, and
filterpy's module is left untouched (safe under threads).

Headings. Members keep continuous headings
(:func:`~filter_zoo.estimators.gaussian.poses.propagate_poses`) and are re-centred
within pi of their circular mean after every step, so filterpy's plain means
and differences are the circular ones.

Speed. filterpy calls ``fx`` and ``hx`` per member; both are served from one
vectorised evaluation of the whole ensemble
(:class:`~filter_zoo.estimators.gaussian.measurement.BatchCache`).

The belief reported is the ensemble's sample mean and covariance (``N - 1``
normalisation). Truncation and covariance repair act on that Gaussian and
are carried to the members by the affine map ``m' + L' L^-1 (member - m)``
(``L``, ``L'`` Cholesky factors of the old and new covariance), which gives
the ensemble exactly the truncated moments while keeping its shape; it is not a
per-member projection onto the free space.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np
from filterpy.kalman import EnsembleKalmanFilter

from filter_zoo.estimators.gaussian.base import GaussianEstimator, shares_safety_parameters
from filter_zoo.estimators.gaussian.filterpy_tools import with_globals
from filter_zoo.estimators.gaussian.measurement import BatchCache
from filter_zoo.estimators.gaussian.poses import propagate_poses
from filter_zoo.estimators.interface import Particles
from filter_zoo.estimators.model import Model
from filter_zoo.estimators.parameters import MAX_ENSEMBLE_SIZE, Interval
from filter_zoo.estimators.statistics import circular_mean, symmetrise
from filter_zoo.estimators.tags import EstimatorTags
from filter_zoo.world.kinematics import wrap_angle

#: Smallest ensemble: the sample covariance of fewer than 4 members is singular in 3-D.
MIN_ENSEMBLE_SIZE = 4


class GeneratorEnsembleKalmanFilter(EnsembleKalmanFilter):
    """filterpy's EnKF drawing from a given ``numpy.random.Generator``.

    Parameters are filterpy's, plus ``rng``. ``update`` accepts a ``z`` of
    any length (the step's kept beams) with an ``R`` of that size.
    """

    def __init__(self, x, P, dim_z, dt, N, hx, fx, rng: np.random.Generator) -> None:  # noqa: N803 - filterpy's names
        self.rng = rng
        for name in ("initialize", "predict", "update"):
            method = with_globals(getattr(EnsembleKalmanFilter, name), multivariate_normal=self._multivariate_normal)
            setattr(self, name, method.__get__(self))
        super().__init__(x, P, dim_z, dt, N, hx, fx)

    def _multivariate_normal(self, mean: np.ndarray, cov: np.ndarray, size: int) -> np.ndarray:
        # eigh handles the rank-2 process noise G M G^T, which Cholesky would reject.
        return self.rng.multivariate_normal(mean, cov, size, method="eigh")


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


@shares_safety_parameters
class EnsembleKalman(GaussianEstimator):
    """Stochastic ensemble Kalman filter with generator-driven draws, gating and arena truncation.

    Parameters
    ----------
    model : Model
    ensemble_size : int
        Number of members, in [4, ``MAX_ENSEMBLE_SIZE`` = 10,000]. Default 100.
    inflation : float
        Multiplicative covariance inflation applied to the forecast ensemble
        after each prediction (members' deviations from the mean scaled by
        ``sqrt(inflation)``, Anderson and Anderson 1999), >= 1; 1.0 is
        filterpy's plain EnKF. A finite ensemble's noisy gain makes the
        stochastic EnKF overconfident (its NEES too large), and too much
        inflation makes it over-cautious. Default 1.015, chosen for 100
        members on the Bar-Shalom NEES test (30 runs of 60 s) and checked on
        other seeds; ``tests/test_gaussian_consistency.py`` runs that test.
        Retune it with ``ensemble_size``.
    """

    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        **GaussianEstimator._parameter_constraints,
        "ensemble_size": [Interval(int, MIN_ENSEMBLE_SIZE, MAX_ENSEMBLE_SIZE)],
        "inflation": [Interval(float, 1.0, None)],
    }
    description = "Ensemble Kalman filter (filterpy, perturbed observations), batched ray casting, gating, truncation"

    def __init__(
        self,
        model: Model,
        *,
        ensemble_size: int = 100,
        inflation: float = 1.015,
        gate_probability: float = 0.99,
        truncate: bool = True,
        truncate_after_predict: bool = False,
    ) -> None:
        super().__init__(
            model, gate_probability=gate_probability, truncate=truncate, truncate_after_predict=truncate_after_predict
        )
        self.ensemble_size = ensemble_size
        self.inflation = inflation

    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        """A Gaussian filter that draws its ensemble and perturbations from the generator."""
        return dataclasses.replace(super().estimator_tags(), stochastic=True, holds_particles=True)

    # ----------------------------------------------------------- state
    def _initialise(self, mean: np.ndarray, cov: np.ndarray) -> None:
        self.cache = BatchCache(self.measurement.expected)
        self.motion = BatchCache(lambda poses: poses)
        self.filter = GeneratorEnsembleKalmanFilter(
            x=mean,
            P=cov,
            dim_z=len(self.measurement.variance),
            dt=1.0,
            N=int(self.ensemble_size),
            hx=self.cache,
            fx=self.motion,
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
    def _propagate(self, u: float, w: float, dt: float, F: np.ndarray, Q: np.ndarray) -> None:
        self.filter.Q = Q
        self.motion.batch_function = lambda poses: propagate_poses(poses, u, w, dt, self.model.motion_model)
        self.motion.prime(self.filter.sigmas)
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
