"""``rpf``: the regularised particle filter of Musso, Oudjane and Le Gland (2001), on ``pf``'s kernel.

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
number of particles (Musso et al., eq. 12.6; 0.33 for 2000 particles).

It differs from ``pf`` in the bandwidth only: ``pf`` smooths with the
bandwidth of the weighted set's *effective* sample size (wider: the ESS is
below ``N``). Progressive correction is the chapter's other improvement
(Musso et al., section 12.4), and the kernel alone does not make the filter
consistent here: on ``tracking`` the kernel alone (``progressive_ess=0``)
keeps the run-averaged NEES inside the 95 % band at 79 % and 89 % of the
steps over 50 runs of seeds 11 and 12, with progressive correction at
``pf``'s target (0.05, chosen on other seeds) at 90 % and 95 %. On the
evaluation seeds it is still a little over-confident (the estimators guide
has the figures). ``regularise=False`` is the SIR filter without the kernel.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from filter_zoo.estimators.parameters import Interval, param
from filter_zoo.estimators.particle.regularisation import kernel_bandwidth
from filter_zoo.estimators.particle.sir import ParticleFilter


class RegularisedParticleFilter(ParticleFilter):
    """Regularised particle filter: ``pf``'s kernel after each resampling at Musso et al.'s bandwidth for ``N``."""

    description: ClassVar[str] = (
        "Regularised particle filter (Musso, Oudjane and Le Gland): pf with the Gaussian regularisation kernel "
        "at the optimal bandwidth for N particles after each resampling, progressive correction of collapsing scans"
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
