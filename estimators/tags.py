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
FAMILIES = ("particle", "gaussian", "other")


@dataclass(frozen=True)
class EstimatorTags:
    """What an estimator is.

    Attributes
    ----------
    family : {"particle", "gaussian", "other"}
        A weighted particle set, a Gaussian (Kalman-type) belief, or anything
        else. Default ``"other"``.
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
        weighted set after ``reset``. Default False.
    """

    family: Literal["particle", "gaussian", "other"] = "other"
    stochastic: bool | None = None
    uses_measurements: bool = True
    handles_uniform_prior: bool = False
    holds_particles: bool = False

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"EstimatorTags: family must be one of {list(FAMILIES)}, got {self.family!r}")
        for name in ("uses_measurements", "handles_uniform_prior", "holds_particles"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"EstimatorTags: {name} must be True or False, got {getattr(self, name)!r}")
        if self.stochastic is not None and not isinstance(self.stochastic, bool):
            raise ValueError(f"EstimatorTags: stochastic must be True, False or None, got {self.stochastic!r}")


__all__ = ["FAMILIES", "EstimatorTags"]
