"""``pf``: the standard sampling-importance-resampling particle filter (Probabilistic Robotics, Table 4.3)."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from filter_zoo.estimators.parameters import MAX_PARTICLES, Callable, Interval, Options, param
from filter_zoo.estimators.particle.base import RegularisedParticleEstimator
from filter_zoo.estimators.particle.regularisation import position_spread, tempering_exponent
from filter_zoo.estimators.particle.resampling import (
    RESAMPLERS,
    EffectiveSampleSizeTrigger,
    Resampler,
    get_resampler,
)
from filter_zoo.estimators.priors import Prior


class ParticleFilter(RegularisedParticleEstimator):
    """SIR particle filter with ESS-triggered resampling, widened and tempered while the belief is wide.

    * Motion: every particle draws its own noisy ``(u, w)`` from the model's
      assumed odometry noise and follows the exact unicycle arc from its own
      heading.
    * Measurement: weights are multiplied by the model's rangefinder
      likelihood, whatever noise model it carries (Gaussian, Student-t or the
      beam mixture, so a non-Gaussian sensor is exploited rather than
      approximated); poses off the map get zero weight.
    * Resampling: by ``resampler`` only when the effective sample size drops
      below ``resample_threshold * N`` (Liu & Chen 1995), weights then reset
      to equal.
    * While the belief is wide (position spread ``sqrt(var x + var y)`` of
      the weighted set above ``wide_spread``), which is global localisation:

      - the set holds ``wide_particle_count`` particles (drawn so many from
        the prior at reset, kept at each resampling while wide), and sheds the
        surplus down to ``particle_count`` at the first update at which the
        belief is narrow (for a tight Gaussian prior, the first update);
      - the scan likelihood is tempered, ``p(z | x)^beta`` with the largest
        ``beta`` in (0, 1] that keeps the effective sample size at least
        ``wide_ess * N`` (:func:`tempering_exponent`, as in adaptive
        tempering of SMC samplers, e.g. Jasra et al. 2011). Five sharp beams
        otherwise leave a handful of particles carrying all the weight after
        the first scan, and the set collapses onto whichever of the arena's
        near-symmetric poses happened to be sampled closest, often the wrong
        one. Tempering spends a few scans narrowing the belief instead of
        one, and counts each tempered update in ``tempered_updates``. With
        the defaults (``wide_ess = resample_threshold = 0.5``) a tempered
        update leaves the effective sample size at the trigger, so the wide
        set is not resampled: its weights sharpen scan by scan until the
        belief is narrow, and the first resampling then sheds the surplus.

      Once narrow (tracking), the filter is the SIR filter with
      ``particle_count`` particles and the exact likelihood, regularised
      (:class:`~filter_zoo.estimators.particle.base.RegularisedParticleEstimator`):
      a resampled set is moved by the regularisation kernel, and a scan that
      would collapse the set is applied by progressive correction.
      ``progressive_ess=0, regularise=False`` gives the plain SIR filter.

    Notes
    -----
    The defaults were tuned on ``filter-zoo run global`` with root seeds 101
    and 102 (40 runs each) and 303 (120 runs, which chose 0.5 over 0.3 for
    ``wide_ess``); measured success rates, on other seeds, are in the README.
    """

    description: ClassVar[str] = (
        "SIR particle filter: per-particle motion, configured likelihood, ESS-triggered resampling, "
        "regularised once narrow, more particles and a tempered likelihood while the belief is wide"
    )

    particle_count: int = param(
        Interval(int, 1, MAX_PARTICLES),
        default=2000,
        doc="Number of particles ``N`` once the belief is narrow. (Named ``particle_count`` because "
        "``particles`` is the interface's property for the weighted set.)",
    )
    resampler: str | Resampler = param(
        Options(tuple(RESAMPLERS)),
        Callable(),
        default="systematic",
        doc="A resampling scheme by name, or any function ``(weights, rng, count=None) -> indices``.",
    )
    resample_threshold: float = param(
        Interval(float, 0.0, 1.0),
        default=0.5,
        doc="Resample when the effective sample size is below this fraction of ``N``.",
    )
    wide_particle_count: int = param(
        Interval(int, 1, MAX_PARTICLES),
        default=10000,
        doc="Number of particles while the belief is wide. A value no larger than ``particle_count`` keeps "
        "the count fixed.",
    )
    wide_spread: float = param(
        Interval(float, 0.0, None, closed="neither"),
        default=0.5,
        doc="Position spread (m) above which the belief counts as wide.",
    )
    wide_ess: float = param(
        Interval(float, 0.0, 1.0),
        default=0.5,
        doc="Fraction of ``N`` the tempered update keeps as effective sample size while wide; 0 switches "
        "tempering off.",
    )

    def _initial_count(self) -> int:
        return self._count_for(math.inf)

    def _narrow_spread(self) -> float:
        """Regularisation and progressive correction act where the set is not widened: spread <= ``wide_spread``."""
        return float(self.wide_spread)

    def _count_for(self, spread: float) -> int:
        """Particles to keep for a belief of position spread ``spread`` (m): the wide count above ``wide_spread``."""
        if spread > self.wide_spread:
            return max(int(self.particle_count), int(self.wide_particle_count))
        return int(self.particle_count)

    def _reset(self, prior: Prior) -> None:
        super()._reset(prior)
        self._trigger = EffectiveSampleSizeTrigger(self.resampler, self.resample_threshold)
        self._scheme = get_resampler(self.resampler)

    def _predict(self, u: float, w: float, dt: float) -> None:
        self._sample_motion(u, w, dt)

    def position_spread(self) -> float:
        """``sqrt(var x + var y)`` of the weighted particle set (m)."""
        return position_spread(self.poses, self._current_weights())

    def _update(self, ranges: np.ndarray) -> None:
        log_likelihood = self._scan_log_likelihood(ranges)
        if self.wide_ess > 0 and self.position_spread() > self.wide_spread:
            log_likelihood = log_likelihood * tempering_exponent(
                self.log_weights, log_likelihood, self.wide_ess * self.particle_total
            )
            self.counters["tempered_updates"] += 1
        self._weigh(ranges, log_likelihood)
        # Read only: the trigger and the scheme do not write to it, and resampling replaces it.
        weights = self._current_weights()
        resample = self._trigger.should_resample(weights)
        count = self.particle_total
        if resample or count > self.particle_count:
            count = self._count_for(self.position_spread())
            # A narrowed belief sheds its surplus particles at once, even while its weights are healthy.
            resample = resample or count != self.particle_total
        if resample:
            self.counters["resamples"] += 1
            self._resample_by(self._scheme(weights, self.rng, count))
