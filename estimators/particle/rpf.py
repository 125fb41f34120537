r"""``rpf``: the regularised particle filter of Musso, Oudjane and Le Gland (2001), on ``pf``'s kernel.

Reference: C. Musso, N. Oudjane and F. Le Gland, "Improving regularised
particle filters", in A. Doucet, N. de Freitas and N. Gordon (eds.),
*Sequential Monte Carlo Methods in Practice*, Springer 2001, chapter 12.

Everything ``pf`` does (:mod:`filter_zoo.estimators.particle.sir`: per-particle
motion, the model's scan likelihood, ESS-triggered resampling, the wide and
tempered phase of global localisation, progressive correction of a scan that
would collapse the set), with the regularisation step as Musso et al. define
it: after every resampling of a narrow belief, the set is moved by the shared kernel of
:func:`~filter_zoo.estimators.particle.regularisation.regularise`
(a Gaussian kernel of covariance ``h^2 S``, ``S`` the weighted set's
covariance, with Liu and West's shrinkage so the set keeps its mean and
covariance) at the bandwidth

    h = bandwidth_scale * (4 / (N (n + 2)))^(1 / (n + 4)),   n = 3,

the optimal bandwidth for ``N`` draws of a Gaussian density with ``N`` the
number of particles (Musso et al., eq. 12.6; 0.28 for 6000 particles).

It differs from ``pf`` in the bandwidth (``pf`` smooths with the bandwidth
of the weighted set's *effective* sample size, which is wider: the ESS is
below ``N``) and in the particle count: 6000 once the belief is narrow, where
``pf`` keeps 2000. Progressive correction is the chapter's other improvement
(Musso et al., section 12.4), applied at ``pf``'s target.

Why 6000: with the kernel what is left of the filter's over-confidence on
``tracking`` is Monte Carlo error, not impoverishment (the heading's NEES is
consistent, the position's a little high), and it falls with ``N``; without
the kernel more particles do not help (the SIR filter,
``pf:progressive_ess=0:regularise=False:particle_count=10000``, has a mean
NEES of 14.7 on the same runs of seed 11). The count is the smallest of 2000, 4000,
6000 and 10,000 whose mean NEES over 50 runs is within 3 % of 3 (the
consistent value) on both development seeds, 11 and 12::

    filter-zoo run tracking --runs 50 --seed 11 --out DIR --estimators \
        rpf:particle_count=2000,rpf:particle_count=4000,rpf,rpf:particle_count=10000

gives 3.22, 3.19, 3.07 and 3.05 (seed 12: 3.08, 3.00, 2.97 and 2.94).
``regularise=False`` is the SIR filter without the kernel. The estimators
guide has the figures on seeds the count was not chosen on.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from filter_zoo.estimators.parameters import Interval, param
from filter_zoo.estimators.particle.regularisation import kernel_bandwidth
from filter_zoo.estimators.particle.sir import ParticleFilter


class RegularisedParticleFilter(ParticleFilter):
    """Regularised particle filter: ``pf``'s kernel after each resampling at Musso et al.'s bandwidth for ``N`` = 6000."""

    description: ClassVar[str] = (
        "Regularised particle filter (Musso, Oudjane and Le Gland): pf with 6000 particles, the Gaussian "
        "regularisation kernel at the optimal bandwidth for N after each resampling, progressive correction"
    )

    particle_count: int = param(
        default=6000,
        doc="Number of particles ``N`` once the belief is narrow: 6000, three times ``pf``'s, because the "
        "regularised filter's remaining over-confidence is Monte Carlo error that falls with ``N`` (module "
        "docstring).",
    )
    bandwidth_scale: float = param(
        Interval(float, 0.0, 1.0),
        default=1.0,
        doc="Multiplies the optimal bandwidth h_opt(N) = (4 / (5 N))^(1/7); 1 is Musso et al.'s bandwidth.",
    )

    def bandwidth(self, count: int) -> float:
        """The kernel bandwidth ``h`` for a set of ``count`` particles: ``bandwidth_scale * h_opt(count)``."""
        return self.bandwidth_scale * kernel_bandwidth(count)

    def _kernel_bandwidth(self, weights: np.ndarray) -> float:
        return self.bandwidth(len(weights))
