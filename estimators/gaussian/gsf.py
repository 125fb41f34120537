"""``gsf``: the Gaussian-sum filter, a weighted bank of EKFs.

References: D. L. Alspach and H. W. Sorenson, "Nonlinear Bayesian estimation
using Gaussian sum approximations", IEEE Transactions on Automatic Control
17(4), 1972; D. J. Salmond, "Mixture reduction algorithms for target
tracking in clutter", SPIE 1305, 1990 (merging).

The belief is a mixture ``sum_i w_i N(m_i, P_i)``; each component is the
package's EKF (:class:`~filter_zoo.estimators.gaussian.ekf.ExtendedKalman`,
on filterpy's ``ExtendedKalmanFilter``, with its beam selection, gating,
repair and truncation), predicted and updated on its own.

Start. A :class:`~filter_zoo.estimators.priors.GaussianPrior` is one
component, the EKF itself: the filter is then the EKF, bit for bit. A
:class:`~filter_zoo.estimators.priors.UniformPrior` becomes one component per
cell of a lattice over the free space (``spacing`` m in x and y, ``headings``
heading cells; :func:`~filter_zoo.estimators.priors.free_space_lattice`;
on a map whose lattice would exceed ``max_components`` cells the spacing
widens until it fits),
each at its cell centre with the covariance of a uniform distribution over
its cell, ``diag(spacing^2 / 12, spacing^2 / 12, (2 pi / headings)^2 / 12)``,
and equal weights.

Weights. After each component's update (Alspach and Sorenson's rule), its
weight is multiplied by the likelihood of its innovation,
``N(nu_i; 0, S_i)`` over the ``K_i`` beams it used (filterpy's ``y`` and
``S``), times ``1 / max_range`` for each of the other ``B - K_i`` scored
beams (left out: gated, near max range, unusable, on a discontinuity). That
outlier density is the beam model's random-reading density; for 5 cm range
noise it equals the Gaussian density at about the 0.99 gate, so a component
gains nothing by gating a beam it cannot explain. Weights are normalised to
sum to one; a scan that no component explains at all leaves them unchanged
rather than dividing by zero.

Pruning and merging, after each update, in this order:

1. a component whose weight is below ``prune_weight`` times the largest is
   dropped;
2. components are merged greedily from the heaviest: every remaining
   component within squared Mahalanobis distance ``merge_distance`` of the
   heaviest unmerged one (under that one's covariance, heading wrapped)
   joins it, and the group becomes one component with its total weight and
   its moment-matched mean and covariance (Salmond 1990);
3. at most ``max_components`` are kept, the heaviest (then renormalised).

The defaults (0.5 m, 8 headings: about 500 components on the 4 m arena;
``prune_weight`` 1e-9) were chosen on root seeds 11, 12 and 13 of
``filter-zoo run global`` (20 runs each): pruning at 1e-4 of the heaviest
lost 3 of 20 runs on seed 12 (the right component was dropped while a
mirror-image pose still explained the scans), 1e-9 none of those three.

Estimate: the mixture's mean and covariance (heading by the circular mean,
``P = sum_i w_i (P_i + d_i d_i^T)`` with ``d_i = m_i - m`` wrapped); with one
component, that component's own estimate.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from filter_zoo.estimators.gaussian.base import GaussianEstimator
from filter_zoo.estimators.gaussian.ekf import ExtendedKalman
from filter_zoo.estimators.interface import Estimate, Estimator, Particles
from filter_zoo.estimators.parameters import Interval, param
from filter_zoo.estimators.priors import GaussianPrior, Prior, UniformPrior, free_space_lattice
from filter_zoo.estimators.statistics import symmetrise, weighted_pose_moments
from filter_zoo.estimators.tags import EstimatorTags
from filter_zoo.world.kinematics import wrap_angle


def innovation_log_likelihood(innovation: np.ndarray, S: np.ndarray) -> float:
    """``log N(innovation; 0, S)`` for an innovation (K,) and its covariance (K, K); ``-inf`` if ``S`` is not PD."""
    try:
        factor = np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        return -math.inf
    solved = np.linalg.solve(factor, innovation)
    return float(-0.5 * solved @ solved - np.log(np.diag(factor)).sum() - 0.5 * len(innovation) * math.log(2 * math.pi))


def mixture_moments(means: np.ndarray, covs: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean (3,) and covariance (3, 3) of a pose mixture: means (K, 3), covs (K, 3, 3), weights (K,) summing to 1.

    The heading mean is circular; ``P = sum_i w_i (P_i + d_i d_i^T)``, ``d_i = m_i - m`` with the heading wrapped.
    """
    mean, spread = weighted_pose_moments(means, weights)
    return mean, symmetrise(np.einsum("k,kij->ij", weights, covs) + spread)


class GaussianSumFilter(Estimator):
    """Gaussian-sum filter: a weighted bank of EKFs, a lattice of them from a uniform prior (see the module docstring)."""

    description: ClassVar[str] = (
        "Gaussian-sum filter: a bank of EKFs (one per lattice cell of the free space from a uniform prior), "
        "weights by innovation likelihood, pruned and merged"
    )

    # The components' parameters: the EKF's, declared once in GaussianEstimator.
    gate_probability: float = GaussianEstimator.gate_probability
    truncate: bool = GaussianEstimator.truncate
    truncate_after_predict: bool = GaussianEstimator.truncate_after_predict
    spacing: float = param(
        Interval(float, 0.0, None, closed="neither"),
        default=0.5,
        doc="Lattice spacing (m) in x and y of the components a uniform prior starts.",
    )
    headings: int = param(Interval(int, 1, 360), default=8, doc="Heading cells of that lattice.")
    prune_weight: float = param(
        Interval(float, 0.0, 1.0, closed="left"),
        default=1e-9,
        doc="After each update, drop components lighter than this fraction of the heaviest.",
    )
    merge_distance: float = param(
        Interval(float, 0.0, None),
        default=1.0,
        doc="Merge components within this squared Mahalanobis distance of a heavier one (0: never).",
    )
    max_components: int = param(
        Interval(int, 1, 100_000),
        default=1000,
        doc="Most components kept after each update (the heaviest).",
    )

    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        """Gaussian family, deterministic, a mixture that localises from a uniform prior; its components' means are its set."""
        return EstimatorTags(
            family="gaussian",
            stochastic=False,
            handles_uniform_prior=True,
            holds_particles=True,
            representation="mixture",
        )

    # ----------------------------------------------------------- verbs
    def _reset(self, prior: Prior) -> None:
        template = ExtendedKalman(
            self.model,
            gate_probability=self.gate_probability,
            truncate=self.truncate,
            truncate_after_predict=self.truncate_after_predict,
        )
        template.reset(prior, self.rng)
        self.counters.update({"pruned": 0, "merged": 0})
        self._beams = len(template.measurement.variance)
        limit = template._max_range if math.isfinite(template._max_range) else self.model.rangefinder.max_range
        self._outlier_log_density = -math.log(limit)
        if isinstance(prior, GaussianPrior):
            self.components: list[ExtendedKalman] = [template]
        else:
            assert isinstance(prior, UniformPrior)
            spacing = self._lattice_spacing()
            starts = free_space_lattice(self.model.arena, spacing, self.headings)
            cell = np.diag([spacing**2 / 12, spacing**2 / 12, (2 * math.pi / self.headings) ** 2 / 12])
            self.components = [template.spawn(start, cell) for start in starts]  # type: ignore[misc]
        self.log_weights = np.full(len(self.components), -math.log(len(self.components)))

    def _lattice_spacing(self) -> float:
        """``spacing``, widened on a map so large that its lattice would exceed ``max_components`` cells."""
        x_min, x_max, y_min, y_max = self.model.arena.bounds
        area = (x_max - x_min) * (y_max - y_min)
        return max(float(self.spacing), math.sqrt(area * self.headings / self.max_components))

    def _predict(self, u: float, w: float, dt: float) -> None:
        for component in self.components:
            component._predict(u, w, dt)

    def _update(self, ranges: np.ndarray) -> None:
        self.counters["updates"] += 1
        scores = np.empty(len(self.components))
        for index, component in enumerate(self.components):
            used_before = component.counters["beams_used"]
            component._update(ranges)
            used = component.counters["beams_used"] - used_before
            score = (self._beams - used) * self._outlier_log_density
            if used:
                score += innovation_log_likelihood(np.ravel(component.filter.y), component.filter.S)
            scores[index] = score
        if len(self.components) == 1:
            return
        combined = self.log_weights + scores
        peak = combined.max()
        if not math.isfinite(peak):
            return  # no component explains the scan: keep the weights
        combined -= peak + math.log(np.exp(combined - peak).sum())
        self.log_weights = combined
        self._prune()
        self._merge()
        self._cap()

    # ----------------------------------------------------------- mixture reduction
    def _keep(self, kept: np.ndarray) -> None:
        self.components = [component for component, keep in zip(self.components, kept) if keep]
        log_weights = self.log_weights[kept]
        peak = log_weights.max()
        self.log_weights = log_weights - (peak + math.log(np.exp(log_weights - peak).sum()))

    def _prune(self) -> None:
        kept = (
            self.log_weights >= self.log_weights.max() + math.log(self.prune_weight) if self.prune_weight > 0 else None
        )
        if kept is not None and not kept.all():
            self.counters["pruned"] += int((~kept).sum())
            self._keep(kept)

    def _merge(self) -> None:
        if self.merge_distance <= 0 or len(self.components) < 2:
            return
        states = [component._state() for component in self.components]
        means = np.array([mean for mean, _ in states], dtype=float)
        covs = np.array([cov for _, cov in states], dtype=float)
        weights = np.exp(self.log_weights)
        order = np.argsort(-weights, kind="stable")
        free = np.ones(len(self.components), dtype=bool)
        kept = np.zeros(len(self.components), dtype=bool)
        for root in order:
            if not free[root]:
                continue
            free[root] = False
            kept[root] = True
            candidates = np.flatnonzero(free)
            if candidates.size == 0:
                continue
            differences = means[candidates] - means[root]
            differences[:, 2] = wrap_angle(differences[:, 2])
            try:
                solved = np.linalg.solve(covs[root], differences.T)
            except np.linalg.LinAlgError:
                continue
            close = candidates[np.einsum("ij,ji->i", differences, solved) < self.merge_distance]
            if close.size == 0:
                continue
            group = np.concatenate(([root], close))
            share = weights[group] / weights[group].sum()
            mean, cov = mixture_moments(means[group], covs[group], share)
            self.components[root]._set_state(mean, cov)
            self.log_weights[root] = math.log(weights[group].sum())
            free[close] = False
            self.counters["merged"] += int(close.size)
        if not kept.all():
            self._keep(kept)

    def _cap(self) -> None:
        if len(self.components) > self.max_components:
            kept = np.zeros(len(self.components), dtype=bool)
            kept[np.argsort(-self.log_weights, kind="stable")[: self.max_components]] = True
            self.counters["pruned"] += int((~kept).sum())
            self._keep(kept)

    # ----------------------------------------------------------- outputs
    def _estimate(self) -> Estimate:
        if len(self.components) == 1:
            return self.components[0]._estimate()
        states = [component._state() for component in self.components]
        means = np.array([mean for mean, _ in states], dtype=float)
        means[:, 2] = wrap_angle(means[:, 2])
        covs = np.array([cov for _, cov in states], dtype=float)
        mean, cov = mixture_moments(means, covs, np.exp(self.log_weights))
        return Estimate(mean, cov)

    @property
    def weights(self) -> np.ndarray:
        """The components' normalised weights (K,) (a fresh array)."""
        return np.exp(self.log_weights)

    @property
    def particles(self) -> Particles | None:
        """The components' means (K, 3) with their weights (K,); ``None`` before reset."""
        if not getattr(self, "_ready", False):
            return None
        means = np.array([component._state()[0] for component in self.components], dtype=float)
        means[:, 2] = wrap_angle(means[:, 2])
        weights = self.weights
        return Particles(means, weights / weights.sum())

    def diagnostics(self) -> dict[str, float]:
        """Counters, the number of components, and the heaviest component's counters (prefixed ``heaviest_``)."""
        info = super().diagnostics()
        info["components"] = len(self.components)
        heaviest = self.components[int(np.argmax(self.log_weights))]
        info.update({f"heaviest_{name}": value for name, value in heaviest.counters.items()})
        return info


__all__ = ["GaussianSumFilter", "innovation_log_likelihood", "mixture_moments"]
