"""Estimator tags: what an estimator is, for the kit, the comparisons and the reports.

In the spirit of scikit-learn's ``__sklearn_tags__``: a class method
(:meth:`filter_zoo.estimators.Estimator.estimator_tags`) returns a frozen
:class:`EstimatorTags`, and a subclass amends its parent's::

    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        return dataclasses.replace(super().estimator_tags(), uses_measurements=False)

The defaults fit a typical plug-in, which therefore overrides nothing. Read
tags with :func:`filter_zoo.estimators.get_tags`, which takes a class, an
instance or a registered name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

#: The families reports group estimators by.
FAMILIES = ("particle", "gaussian", "grid", "other")
#: What a belief can be held as (the ``representation`` tag).
REPRESENTATIONS = ("gaussian", "particles", "ensemble", "mixture", "grid", "other")
#: The representations that can hold a multimodal belief through an update (a uniform prior, a kidnap).
MULTIMODAL_REPRESENTATIONS = ("particles", "mixture", "grid")


@dataclass(frozen=True)
class EstimatorTags:
    """What an estimator is.

    Attributes
    ----------
    family : {"particle", "gaussian", "grid", "other"}
        A weighted particle set, a Gaussian (Kalman-type) belief or a sum of
        them, a grid of cells (histogram filters), or anything else. Default
        ``"other"``.
    stochastic : bool or None
        Whether the output depends on the generator given to ``reset``.
        ``None`` (default): not declared, so the kit learns it from behaviour
        (two seeds, same recording) instead of failing a deterministic filter.
        ``True`` or ``False`` is a promise the kit holds the estimator to.
    uses_measurements : bool
        Whether ``update`` changes the belief. ``False`` (dead reckoning) makes
        the kit skip its measurement and tracking checks. Default True.
    handles_uniform_prior : bool
        Whether the estimator can localise from a
        :class:`~filter_zoo.estimators.priors.UniformPrior` (global
        localisation), rather than only accept it. Default False: accepting it
        (e.g. as its moment-matched Gaussian) is required of everyone, solving
        it is a claim.
    holds_particles : bool
        Whether :attr:`~filter_zoo.estimators.Estimator.particles` returns a
        weighted set after ``reset`` (particles, ensemble members, a
        mixture's component means or a grid's cell centres). Default False.
    representation : {"gaussian", "particles", "ensemble", "mixture", "grid", "other"}
        What the belief is held as: one Gaussian (Kalman filters), weighted
        particles, an ensemble, a Gaussian mixture (Gaussian-sum filters), a
        grid of cells with their probabilities, or something else. Default
        ``"other"``. :attr:`multimodal` reads it.
    """

    family: Literal["particle", "gaussian", "grid", "other"] = "other"
    stochastic: bool | None = None
    uses_measurements: bool = True
    handles_uniform_prior: bool = False
    holds_particles: bool = False
    representation: Literal["gaussian", "particles", "ensemble", "mixture", "grid", "other"] = "other"

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"EstimatorTags: family must be one of {list(FAMILIES)}, got {self.family!r}")
        if self.representation not in REPRESENTATIONS:
            raise ValueError(
                f"EstimatorTags: representation must be one of {list(REPRESENTATIONS)}, got {self.representation!r}"
            )
        for name in ("uses_measurements", "handles_uniform_prior", "holds_particles"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"EstimatorTags: {name} must be True or False, got {getattr(self, name)!r}")
        if self.stochastic is not None and not isinstance(self.stochastic, bool):
            raise ValueError(f"EstimatorTags: stochastic must be True, False or None, got {self.stochastic!r}")

    @property
    def multimodal(self) -> bool:
        """Whether the representation can hold several modes through an update (particles, a mixture, a grid)."""
        return self.representation in MULTIMODAL_REPRESENTATIONS


__all__ = ["FAMILIES", "MULTIMODAL_REPRESENTATIONS", "REPRESENTATIONS", "EstimatorTags"]
