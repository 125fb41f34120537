"""What every particle filter here shares: the weighted particle set and its bookkeeping.

State is a pose array (N, 3) and log-weights (N,) kept normalised (their
``logsumexp`` is 0), so that products of many likelihoods neither underflow
nor overflow. Everything is vectorised over particles and beams.

Cost (measured by ``filter-zoo bench``): three things keep a step linear in
the particle count and cheap per particle.

* Motion and the scan likelihood are compiled passes without (N, B)
  temporaries: the unicycle step is one numba loop
  (:func:`~filter_zoo.estimators.models.move_particles`) fed by one
  generator call for all particles' odometry noise, and the beam model on
  the arena casts and scores each pose in one kernel
  (:func:`~filter_zoo.world.maps.raycast.gaussian_scan_log_likelihood_kernel`).
  Scan likelihoods are asked for in blocks of
  :data:`~filter_zoo.estimators.models.PARTICLE_BLOCK` particles, so the
  temporaries of models that make them (other maps and noises) stay in a
  core's L2 cache; blocking changes no result.
* Weights are ``exp(log_weights)`` with every result below the smallest normal
  double (``log w < log(tiny) = -708.4``) set to exactly 0: numpy's ``exp``
  takes about 100 times longer for a subnormal result than for a normal one,
  and after a sharp scan most particles' log-weights lie far below -708. They
  are computed once per change of ``log_weights`` and cached.
* Normalising fuses the log-sum-exp with that masked ``exp`` (same arithmetic
  as :func:`scipy.special.logsumexp`, without its generic-array overhead,
  which costs more than the rest of the normalisation at 10,000 particles).

A motion step that leaves any particle non-finite, or so far out (beyond
:data:`POSITION_LIMIT`) that the moments of the set would overflow, comes
from absurd (finite) odometry such as ``predict(0, 5, 1e308)``: the whole step
is undone (the particles are left as they were) and counted in
``self.counters["failed_steps"]``, as the Kalman filters do, so ``estimate()``
stays finite.

Degeneracy is never fatal: when no particle has a positive finite weight (all
invalid, or every likelihood zero), :meth:`ParticleEstimator._recover`
re-draws the particles from the prior and weighs them with the same scan; if
even those are all impossible it falls back to uniform weights. Either way
``self.counters["recoveries"]`` counts it and the estimate stays finite.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from filter_zoo.estimators.interface import Estimate, Estimator, Particles
from filter_zoo.estimators.models import PARTICLE_BLOCK, MeasurementModel, particle_blocks
from filter_zoo.estimators.parameters import Boolean, Interval, param
from filter_zoo.estimators.particle.regularisation import (
    kernel_bandwidth,
    position_spread,
    regularise,
    tempering_exponent,
    weighted_moments,
)
from filter_zoo.estimators.particle.resampling import effective_sample_size, systematic
from filter_zoo.estimators.priors import Prior
from filter_zoo.estimators.statistics import weighted_pose_moments
from filter_zoo.estimators.tags import EstimatorTags

#: ``log`` of the smallest normal double: weights below ``exp`` of it are zero.
LOG_SMALLEST_WEIGHT = math.log(np.finfo(float).tiny)
#: Largest ``|x|`` or ``|y|`` (m) a predicted particle may reach: squared residuals of
#: such positions (<= (2e150)^2 = 4e300) and their weighted sums stay finite.
POSITION_LIMIT = 1e150


@numba.njit(cache=True, nogil=True)
def poses_within(poses: np.ndarray, limit: float) -> bool:
    """Whether every pose (N, 3) is finite with ``|x|, |y| < limit``: one compiled pass, stopping at the first failure."""
    for i in range(poses.shape[0]):
        if not (math.isfinite(poses[i, 2]) and abs(poses[i, 0]) < limit and abs(poses[i, 1]) < limit):
            return False
    return True


def exp_weights(log_weights: np.ndarray) -> np.ndarray:
    """``exp(log_weights)`` with results below the smallest normal double set to exactly 0.

    Parameters
    ----------
    log_weights : numpy.ndarray, shape (N,)

    Returns
    -------
    numpy.ndarray, shape (N,)
        Equal to ``numpy.exp(log_weights)`` wherever that is at least
        ``numpy.finfo(float).tiny`` (about 2.2e-308), 0 elsewhere: skipping the
        subnormal results, which numpy's ``exp`` computes on a slow path, makes
        it much faster on a typical particle set, where most weights underflow.
    """
    return np.exp(log_weights, out=np.zeros_like(log_weights), where=log_weights >= LOG_SMALLEST_WEIGHT)


def normalising_log_constant(log_values: np.ndarray) -> float:
    """``log sum exp(log_values)`` for a 1-D array, computed as :func:`scipy.special.logsumexp` does.

    The largest values (``m`` of them) are taken out of the sum for precision:
    ``log1p(s / m) + log(m) + max`` with ``s`` the sum of ``exp(v - max)`` over
    the others, those below :data:`LOG_SMALLEST_WEIGHT` counting as 0 (they
    cannot change ``s`` by more than 1e-308). ``-inf`` when every value is
    ``-inf``; ``inf`` when any is ``inf``. No NaN may be passed.
    """
    peak = float(np.max(log_values))
    if not math.isfinite(peak):
        return peak
    shifted = log_values - peak
    others = np.exp(shifted, out=np.zeros_like(shifted), where=(shifted < 0.0) & (shifted >= LOG_SMALLEST_WEIGHT))
    count = int(np.count_nonzero(shifted == 0.0))
    total = float(others.sum())
    if total != 0.0:
        total /= count
    # numpy's log1p and log, not math's: they round differently in the last bit.
    return float(np.log1p(total) + np.log(float(count)) + peak)


class ParticleEstimator(Estimator):
    """Base of the particle filters: holds poses and log-weights, weighs, estimates, recovers.

    Subclasses implement :meth:`_initial_count`, ``_predict`` and ``_update``
    (usually ``self._weigh(ranges)`` followed by their resampling rule), and
    may override :meth:`_likelihood_model` to score scans with a measurement
    model other than the model's own. Motion comes from
    ``model.motion_model.sample``, scan likelihoods from
    ``model.measurement_model.log_likelihood``, the map prior from
    ``model.arena.is_valid``.

    Attributes
    ----------
    poses : numpy.ndarray, shape (N, 3)
        The particles (set by ``reset``).
    log_weights : numpy.ndarray, shape (N,)
        Their log-weights (set by ``reset``), normalised: ``logsumexp(log_weights) == 0``.
    """

    # ----------------------------------------------------------- hooks
    def _initial_count(self) -> int:
        """Number of particles drawn from the prior at reset."""
        raise NotImplementedError

    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        """Particle family: stochastic, holds a weighted set, localises from a uniform prior."""
        return EstimatorTags(
            family="particle",
            stochastic=True,
            handles_uniform_prior=True,
            holds_particles=True,
            representation="particles",
        )

    def _likelihood_model(self) -> MeasurementModel:
        """The measurement model scans are scored with (default: the model's own)."""
        return self.model.measurement_model

    # ----------------------------------------------------------- state
    @property
    def log_weights(self) -> np.ndarray:
        """Normalised log-weights, shape (N,)."""
        return self._log_weights

    @log_weights.setter
    def log_weights(self, value: np.ndarray) -> None:
        self._log_weights = value
        self._cached_weights: np.ndarray | None = None

    def _reset(self, prior: Prior) -> None:
        self._prior = prior
        self._scorer = self._likelihood_model()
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
        """Normalised weights (N,) (a fresh array): :func:`exp_weights` of the log-weights."""
        return self._current_weights().copy()

    def _current_weights(self) -> np.ndarray:
        """The cached :func:`exp_weights` of the log-weights itself, not a copy: for reading only."""
        if self._cached_weights is None:
            self._cached_weights = exp_weights(self._log_weights)
        return self._cached_weights

    @property
    def particles(self) -> Particles | None:
        """Copies of the poses (N, 3) and normalised weights (N,); ``None`` before reset."""
        if not getattr(self, "_ready", False):
            return None
        return Particles(self.poses.copy(), self.weights)

    # ----------------------------------------------------------- motion
    def predict(self, u: float, w: float, dt: float) -> None:
        """Propagate the particles; a step that makes them non-finite is undone and counted (``failed_steps``)."""
        self._require_reset()
        before = self._motion_state()
        # An overflow is caught below as a non-finite result and counted, not warned about.
        with np.errstate(over="ignore", invalid="ignore"):
            super().predict(u, w, dt)
        if not self._motion_is_finite():
            self._restore_motion_state(before)
            self.counters["failed_steps"] += 1

    def _motion_state(self) -> tuple:
        """What a predict changes, to undo it (subclasses with more motion state extend it).

        Motion replaces ``self.poses`` by a new array and never writes into it,
        so keeping the reference is enough.
        """
        return (self.poses,)

    def _restore_motion_state(self, state: tuple) -> None:
        self.poses = state[0]

    def _motion_is_finite(self) -> bool:
        return poses_within(self.poses, POSITION_LIMIT)

    def _sample_motion(self, u: float, w: float, dt: float) -> None:
        """Move every particle by its own draw of the model's motion model (the sample motion model).

        By default each particle draws ``(u_i, w_i)`` from the assumed
        odometry noise and follows the exact unicycle arc.
        """
        self.poses = self.model.motion_model.sample(self.poses, u, w, dt, self.rng)

    # ----------------------------------------------------------- weighting
    def _scan_log_likelihood(self, ranges: np.ndarray, poses: np.ndarray | None = None) -> np.ndarray:
        """``log p(ranges | pose)`` for each particle, shape (N,), ``-inf`` for poses off the map.

        The map prior ``p(pose | map)`` is zero inside obstacles and outside
        the walls, so invalid particles get no weight (Thrun et al. 5.6).
        """
        poses = self.poses if poses is None else poses
        if len(poses) <= PARTICLE_BLOCK:
            return self._block_log_likelihood(ranges, poses)
        log_likelihood = np.empty(len(poses))
        for block in particle_blocks(len(poses)):
            log_likelihood[block] = self._block_log_likelihood(ranges, poses[block])
        return log_likelihood

    def _block_log_likelihood(self, ranges: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """:meth:`_scan_log_likelihood` of one block of poses (M, 3) -> (M,)."""
        return self._scorer.log_likelihood(poses, ranges) + self._map_log_prior(poses)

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
        total = normalising_log_constant(unnormalised)
        self._last_log_evidence = total
        if not math.isfinite(total):
            self._recover(ranges)
            return
        self.log_weights = unnormalised - total

    def _recover(self, ranges: np.ndarray) -> None:
        """No usable weight left: re-draw from the prior and weigh with this scan, else equal weights."""
        self.counters["recoveries"] += 1
        poses = self._draw_prior(self.particle_total)
        log_likelihood = self._scan_log_likelihood(ranges, poses)
        # A NaN anywhere makes the whole scan unusable here (as logsumexp's NaN did): equal weights.
        total = math.nan if np.isnan(log_likelihood).any() else normalising_log_constant(log_likelihood)
        if math.isfinite(total):
            self._set_particles(poses, log_likelihood - total)
        else:
            self.counters["uniform_weight_resets"] += 1
            self._set_particles(poses)

    def _resample_by(self, indices: np.ndarray) -> None:
        """Replace the set by the particles at ``indices``, with equal weights."""
        # take copies whole rows; fancy indexing gathers element by element (several times slower here).
        self._set_particles(np.take(self.poses, indices, axis=0))

    # ----------------------------------------------------------- outputs
    def _estimate(self) -> Estimate:
        mean, cov = weighted_pose_moments(self.poses, self._current_weights())
        return Estimate(mean, cov)

    def diagnostics(self) -> dict[str, float]:
        """Counters plus the particle count and the effective sample size of the current weights."""
        info = super().diagnostics()
        info["particles"] = self.particle_total
        info["effective_sample_size"] = effective_sample_size(self._current_weights())
        return info


class RegularisedParticleEstimator(ParticleEstimator):
    """A particle filter that keeps its set diverse (:mod:`~filter_zoo.estimators.particle.regularisation`).

    What it adds to :class:`ParticleEstimator`, both only while the belief is
    narrow (position spread of the weighted set at most
    :meth:`_narrow_spread`, where one Gaussian kernel describes it):

    * **regularisation**: a set that was resampled after its last weighting
      is moved by the shrunk kernel of
      :func:`~filter_zoo.estimators.particle.regularisation.regularise`
      (bandwidth :func:`~filter_zoo.estimators.particle.regularisation.kernel_bandwidth`,
      covariance of the weighted set it was drawn from) before its next motion
      step, whichever rule resampled it; counted in ``regularisations``;
    * **progressive correction**: a scan that would leave fewer than
      ``progressive_ess * N`` effective particles is applied in stages, each
      keeping ``N / 2`` effective particles, with systematic resampling and
      the kernel between stages; counted in ``progressive_updates`` and
      ``correction_stages``. :meth:`_weigh` returns the log evidence summed
      over the stages (the product of the stages' mean likelihoods).

    ``progressive_ess=0, regularise=False`` is the plain particle filter of
    :class:`ParticleEstimator`, step for step.
    """

    #: Position spread (m) up to which the belief counts as narrow (:meth:`_narrow_spread`).
    NARROW_SPREAD = 0.5
    #: Effective sample size, as a fraction of ``N``, that each progressive stage keeps.
    STAGE_ESS = 0.5
    #: Most stages of one progressive update; what is left of the likelihood is applied in the last.
    MAX_STAGES = 30
    #: Halvings of each stage's exponent search: a stage's ``beta`` to within 2^-12 (from below) is plenty.
    STAGE_HALVINGS = 12

    progressive_ess: float = param(
        Interval(float, 0.0, 1.0),
        default=0.05,
        doc="Split a scan into tempered stages (progressive correction) when applied at once it would leave fewer "
        "than this fraction of ``N`` effective particles; 0 switches it off.",
    )
    regularise: bool = param(
        Boolean(),
        default=True,
        doc="Move a resampled set by the regularisation kernel before its next motion step (while the belief is "
        "narrow).",
    )

    def _narrow_spread(self) -> float:
        """Position spread (m) up to which the belief counts as narrow: :data:`NARROW_SPREAD`."""
        return self.NARROW_SPREAD

    def _reset(self, prior: Prior) -> None:
        super()._reset(prior)
        # The weighted set of the last update (poses, weights): a set replaced since was resampled from it.
        self._weighed: tuple[np.ndarray, np.ndarray] | None = None

    def _is_narrow(self, poses: np.ndarray, weights: np.ndarray) -> bool:
        return position_spread(poses, weights) <= self._narrow_spread()

    def _regularise_from(self, poses: np.ndarray, weights: np.ndarray) -> None:
        """Move the current (equally weighted) set by the kernel of the weighted set ``(poses, weights)``."""
        mean, cov = weighted_moments(poses, weights)
        # No validity check: a particle the kernel moves off the map gets no weight at the next scan, as one the
        # motion noise moves there does.
        self.poses = regularise(self.poses, mean, cov, self.rng, self._kernel_bandwidth(weights))
        self.counters["regularisations"] += 1

    def _kernel_bandwidth(self, weights: np.ndarray) -> float:
        """The kernel's bandwidth ``h`` for the weighted set of normalised ``weights`` (N,) it smooths.

        :func:`~filter_zoo.estimators.particle.regularisation.kernel_bandwidth`
        of the set's effective sample size: that (not the resampled count,
        which KLD-sampling may make 15 times larger) is the sample size of the
        density estimate the kernel smooths.
        """
        return kernel_bandwidth(max(int(effective_sample_size(weights)), 1))

    def _diversify(self) -> None:
        """Regularise a set resampled since its last weighting; a subclass whose motion is its own calls it first."""
        weighed, self._weighed = self._weighed, None
        if self.regularise and weighed is not None and weighed[0] is not self.poses and self._is_narrow(*weighed):
            self._regularise_from(*weighed)

    def _sample_motion(self, u: float, w: float, dt: float) -> None:
        self._diversify()
        super()._sample_motion(u, w, dt)

    def _weigh(self, ranges: np.ndarray, log_likelihood: np.ndarray | None = None) -> float:
        if log_likelihood is None:
            log_likelihood = self._scan_log_likelihood(ranges)
        before = self.log_weights
        log_evidence = super()._weigh(ranges, log_likelihood)
        # Weighed at once first: the effective sample size of the result is cheap (its weights are needed anyway),
        # and only a collapse, with the predicted belief narrow, undoes it and weighs in stages instead.
        if (
            self.progressive_ess > 0
            and math.isfinite(log_evidence)
            and effective_sample_size(self._current_weights()) < self.progressive_ess * self.particle_total
            and self._is_narrow(self.poses, exp_weights(before))
        ):
            self.log_weights = before
            log_evidence = self._weigh_in_stages(ranges, log_likelihood)
        self._weighed = (self.poses, self._current_weights())
        return log_evidence

    def _weigh_in_stages(self, ranges: np.ndarray, log_likelihood: np.ndarray) -> float:
        """Progressive correction: the scan in tempered stages, resampled and regularised between them."""
        self.counters["progressive_updates"] += 1
        remaining, log_evidence = 1.0, 0.0
        for stage in range(self.MAX_STAGES):
            beta = remaining
            if stage < self.MAX_STAGES - 1:
                target = self.STAGE_ESS * self.particle_total
                beta = min(tempering_exponent(self.log_weights, log_likelihood, target, self.STAGE_HALVINGS), remaining)
            self.counters["correction_stages"] += 1
            log_evidence += super()._weigh(ranges, log_likelihood * beta)
            remaining -= beta
            # Done when the whole scan is applied; a recovery (no usable weight) has re-drawn and weighed with it.
            if remaining <= 0.0 or not math.isfinite(log_evidence):
                break
            poses, weights = self.poses, self._current_weights()
            self._resample_by(systematic(weights, self.rng))
            self._regularise_from(poses, weights)
            log_likelihood = self._scan_log_likelihood(ranges)
        return log_evidence
