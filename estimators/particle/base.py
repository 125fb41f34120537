"""What every particle filter here shares: the weighted particle set and its bookkeeping.

State is a pose array (N, 3) and log-weights (N,) kept normalised (their
``logsumexp`` is 0), so that products of many likelihoods neither underflow
nor overflow. Everything is vectorised over particles and beams.

Degeneracy is never fatal: when no particle has a positive finite weight (all
invalid, or every likelihood zero), :meth:`ParticleEstimator._recover`
re-draws the particles from the prior and weighs them with the same scan; if
even those are all impossible it falls back to uniform weights. Either way
``self.counters["recoveries"]`` counts it and the estimate stays finite.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import logsumexp

from estimators.interface import Estimate, Estimator, Particles
from estimators.particle.resampling import effective_sample_size
from estimators.priors import Prior
from estimators.statistics import weighted_pose_moments
from world.kinematics import unicycle_step
from world.rangefinder import Rangefinder


class ParticleEstimator(Estimator):
    """Base of the particle filters: holds poses and log-weights, weighs, estimates, recovers.

    Subclasses implement :meth:`_initial_count`, ``_predict`` and ``_update``
    (usually ``self._weigh(ranges)`` followed by their resampling rule), and
    may override :meth:`_likelihood_rangefinder` to score scans with a sensor
    model other than the one the model assumes.

    Attributes (after ``reset``)
    ----------------------------
    poses : numpy.ndarray, shape (N, 3)
    log_weights : numpy.ndarray, shape (N,)
        Normalised: ``logsumexp(log_weights) == 0``.
    """

    # ----------------------------------------------------------- hooks
    def _initial_count(self) -> int:
        """Number of particles drawn from the prior at reset."""
        raise NotImplementedError

    def _validate_parameters(self) -> None:
        """Check constructor parameters; called by reset before any state is made."""

    def _likelihood_rangefinder(self) -> Rangefinder:
        """The sensor model scans are scored with (default: the model's own)."""
        return self.model.rangefinder

    # ----------------------------------------------------------- state
    def _reset(self, prior: Prior) -> None:
        self._validate_parameters()
        self._prior = prior
        self._scorer = self._likelihood_rangefinder()
        self._set_particles(self._draw_prior(self._initial_count()))

    def _draw_prior(self, count: int) -> np.ndarray:
        return self._prior.sample(count, self.rng, self.model.arena)

    def _set_particles(self, poses: np.ndarray, log_weights: np.ndarray | None = None) -> None:
        """Replace the particle set; equal weights unless ``log_weights`` (normalised) is given."""
        self.poses = poses
        if log_weights is None:
            log_weights = np.full(len(poses), -math.log(len(poses)))
        self.log_weights = log_weights

    @property
    def particle_total(self) -> int:
        """Current number of particles ``N``."""
        return len(self.poses)

    @property
    def weights(self) -> np.ndarray:
        """Normalised weights (N,) (a fresh array)."""
        return np.exp(self.log_weights)

    @property
    def particles(self) -> Particles | None:
        """Copies of the poses (N, 3) and normalised weights (N,); ``None`` before reset."""
        if not getattr(self, "_ready", False):
            return None
        return Particles(self.poses.copy(), self.weights)

    # ----------------------------------------------------------- motion
    def _sample_motion(self, u: float, w: float, dt: float) -> None:
        """Move every particle along its own heading with its own noisy copy of the odometry.

        Draws ``(u_i, w_i)`` from the model's assumed odometry noise, then
        takes the exact unicycle arc: the standard sample motion model.
        """
        noisy_u, noisy_w = self.model.odometry.sample(u, w, self.rng, size=self.particle_total)
        self.poses = unicycle_step(self.poses, noisy_u, noisy_w, dt)

    # ----------------------------------------------------------- weighting
    def _scan_log_likelihood(self, ranges: np.ndarray, poses: np.ndarray | None = None) -> np.ndarray:
        """``log p(ranges | pose)`` for each particle, shape (N,), ``-inf`` for poses off the map.

        The map prior ``p(pose | map)`` is zero inside obstacles and outside
        the walls, so invalid particles get no weight (Thrun et al. 5.6).
        """
        poses = self.poses if poses is None else poses
        return self._scorer.logpdf(ranges, self.model.expected_ranges(poses)) + self._map_log_prior(poses)

    def _map_log_prior(self, poses: np.ndarray) -> np.ndarray:
        """``log p(pose | map)`` up to a constant, shape (N,): 0 on the valid region, ``-inf`` off it."""
        return np.where(self.model.arena.is_valid(poses), 0.0, -np.inf)

    def _weigh(self, ranges: np.ndarray, log_likelihood: np.ndarray | None = None) -> float:
        """Multiply the weights by the scan likelihood and normalise; recover if degenerate.

        Parameters
        ----------
        ranges : numpy.ndarray, shape (B,)
        log_likelihood : numpy.ndarray, shape (N,), optional
            Precomputed per-particle log-likelihoods (default
            :meth:`_scan_log_likelihood`).

        Returns
        -------
        float
            ``log sum_i w_i p(z | x_i)`` with the previous normalised weights:
            the log of the weighted mean likelihood (the evidence for this
            scan), ``-inf`` if every particle was impossible.
        """
        if log_likelihood is None:
            log_likelihood = self._scan_log_likelihood(ranges)
        self._assign_log_weights(self.log_weights + log_likelihood, ranges)
        return self._last_log_evidence

    def _assign_log_weights(self, unnormalised: np.ndarray, ranges: np.ndarray) -> None:
        """Normalise ``unnormalised`` log-weights into the state, recovering when none is usable."""
        with np.errstate(invalid="ignore"):
            unnormalised = np.where(np.isnan(unnormalised), -np.inf, unnormalised)
        total = logsumexp(unnormalised)
        self._last_log_evidence = float(total) if not np.isnan(total) else -math.inf
        if not np.isfinite(total):
            self._recover(ranges)
            return
        self.log_weights = unnormalised - total

    def _recover(self, ranges: np.ndarray) -> None:
        """No usable weight left: re-draw from the prior and weigh with this scan, else equal weights."""
        self.counters["recoveries"] += 1
        poses = self._draw_prior(self.particle_total)
        log_likelihood = self._scan_log_likelihood(ranges, poses)
        total = logsumexp(log_likelihood)
        if np.isfinite(total):
            self._set_particles(poses, log_likelihood - total)
        else:
            self.counters["uniform_weight_resets"] += 1
            self._set_particles(poses)

    def _resample_by(self, indices: np.ndarray) -> None:
        """Replace the set by the particles at ``indices``, with equal weights."""
        self._set_particles(self.poses[indices])

    # ----------------------------------------------------------- outputs
    def _estimate(self) -> Estimate:
        mean, cov = weighted_pose_moments(self.poses, self.weights)
        return Estimate(mean, cov)

    def diagnostics(self) -> dict[str, float]:
        """Counters plus the particle count and the effective sample size of the current weights."""
        info = super().diagnostics()
        info["particles"] = self.particle_total
        info["effective_sample_size"] = effective_sample_size(self.weights)
        return info
