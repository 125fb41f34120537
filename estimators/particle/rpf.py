"""``rpf``: the regularised particle filter (Musso, Oudjane and Le Gland 2001), ``pf`` with a kernel jitter.

Everything ``pf`` does (:mod:`filter_zoo.estimators.particle.sir`: per-particle
motion, the model's scan likelihood, ESS-triggered resampling, the wide and
tempered phase of global localisation) and one step more: after every
resampling, each resampled particle is moved by a draw of the kernel scaled
by ``h D``, where ``D D^T`` is the weighted covariance of the set before
resampling and ``h = bandwidth_scale * h_opt(N)`` with Musso et al.'s optimal
bandwidth for the ``N`` particles kept
(:mod:`filter_zoo.estimators.particle.regularisation`). The resampled set is
then a draw from a kernel density estimate of the weighted set instead of a
set of copies, so it keeps as many distinct poses as particles and its
spread does not collapse below the posterior's.

The default ``bandwidth_scale = 0.6``: ``h_opt`` minimises the integrated
squared error of a density estimate from ``N`` independent draws of a
Gaussian, which a filter's resampled set is not, and each jitter adds
``h^2 S / (n + 4)`` of covariance (Epanechnikov kernel); repeated at every
resampling, ``h_opt`` itself left the filter under-confident on
``tracking`` (median run-averaged NEES 2.4-2.5 for 3 dof), 0.6 ``h_opt``
about 2.9-3.1. The scale was chosen on root seeds 7, 8 and 9 (30 runs each,
scales 0.3-1.0); the README's figures are on other seeds.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from filter_zoo.estimators.parameters import Interval, Options, param
from filter_zoo.estimators.particle.regularisation import KERNELS, optimal_bandwidth, regularise
from filter_zoo.estimators.particle.sir import ParticleFilter
from filter_zoo.estimators.statistics import weighted_pose_moments


class RegularisedParticleFilter(ParticleFilter):
    """Regularised particle filter: ``pf`` whose every resampling is followed by a kernel jitter at the optimal bandwidth."""

    description: ClassVar[str] = (
        "Regularised particle filter (Musso, Oudjane and Le Gland): pf with an Epanechnikov kernel jitter at the "
        "optimal bandwidth after each resampling"
    )

    kernel: str = param(
        Options(KERNELS),
        default="epanechnikov",
        doc="The regularisation kernel: Epanechnikov (the optimal one) or Gaussian.",
    )
    bandwidth_scale: float = param(
        Interval(float, 0.0, None),
        default=0.6,
        doc="Multiplies the optimal bandwidth h_opt(N); 1 is Musso et al.'s bandwidth, 0 is pf.",
    )

    def bandwidth(self, count: int) -> float:
        """The kernel bandwidth ``h`` used for a resampled set of ``count`` particles."""
        return self.bandwidth_scale * optimal_bandwidth(count, 3, self.kernel)

    def _resample_by(self, indices: np.ndarray) -> None:
        _, cov = weighted_pose_moments(self.poses, self._current_weights())
        super()._resample_by(indices)
        if self.bandwidth_scale > 0:
            self.poses = regularise(self.poses, cov, self.bandwidth(len(self.poses)), self.rng, self.kernel)
            self.counters["regularisations"] += 1
