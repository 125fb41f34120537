"""``pf``: the standard sampling-importance-resampling particle filter (Probabilistic Robotics, Table 4.3)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from filter_zoo.estimators.model import Model
from filter_zoo.estimators.parameters import MAX_PARTICLES, Callable, Interval, Options
from filter_zoo.estimators.particle.base import ParticleEstimator
from filter_zoo.estimators.particle.resampling import RESAMPLERS, EffectiveSampleSizeTrigger, Resampler


def require_particle_count(name: str, value: object) -> int:
    """``value`` as an int >= 1, else ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


class ParticleFilter(ParticleEstimator):
    """Standard SIR particle filter with effective-sample-size triggered resampling.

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

    Parameters
    ----------
    model : Model
    particle_count : int
        Number of particles ``N``. Default 2000: global localisation from a
        uniform prior on the default 60 s recordings (five beams, 5 cm range
        noise, 4 m x 4 m arena) ended within 0.2 m in 44/50 runs with 500
        particles, 49/50 with 1000 and 50/50 with 2000, and a step at 2000
        costs about a millisecond. (Named ``particle_count`` because
        ``particles`` is the interface's property for the weighted set.)
    resampler : str or callable
        ``"systematic"`` (default), ``"stratified"``, ``"residual"`` or
        ``"multinomial"``, or any function ``(weights, rng, count=None) -> indices``.
    resample_threshold : float
        Fraction of ``N`` in [0, 1]; default 0.5.
    """

    description: ClassVar[str] = (
        "SIR particle filter: per-particle motion, configured likelihood, ESS-triggered resampling"
    )

    def __init__(
        self,
        model: Model,
        *,
        particle_count: int = 2000,
        resampler: str | Resampler = "systematic",
        resample_threshold: float = 0.5,
    ) -> None:
        super().__init__(model)
        self.particle_count = particle_count
        self.resampler = resampler
        self.resample_threshold = resample_threshold

    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        "particle_count": [Interval(int, 1, MAX_PARTICLES)],
        "resampler": [Options(tuple(RESAMPLERS)), Callable()],
        "resample_threshold": [Interval(float, 0.0, 1.0)],
    }

    def _initial_count(self) -> int:
        return int(self.particle_count)

    def _reset(self, prior) -> None:
        super()._reset(prior)
        self._trigger = EffectiveSampleSizeTrigger(self.resampler, self.resample_threshold)

    def _predict(self, u: float, w: float, dt: float) -> None:
        self._sample_motion(u, w, dt)

    def _update(self, ranges: np.ndarray) -> None:
        self._weigh(ranges)
        indices = self._trigger(self.weights, self.rng)
        if indices is not None:
            self.counters["resamples"] += 1
            self._resample_by(indices)
