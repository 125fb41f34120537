"""Is an estimator's reported covariance believable? Its NEES against the chi-square band, as a word.

A consistent filter's normalised estimation error squared, ``e^T P^-1 e`` with
the 3-dof pose error, is chi-square with 3 degrees of freedom at every step.
Over ``R`` independent runs, ``R`` times the run-averaged NEES of one step is
chi-square with ``3 R`` degrees of freedom (Bar-Shalom, Li and Kirubarajan,
5.4.2), whose two-sided 95 % band is
:func:`~filter_zoo.estimators.statistics.nees_band`.

The statistic judged here is the **mean NEES over runs and steps**: the
run-averaged NEES ``(1/R) sum_r e_rk^T P_rk^-1 e_rk`` at each step ``k``,
averaged over the steps, which for runs of equal length is the mean over runs
of each trial's own ``mean_nees`` (the summary table's column). Its band is
taken as the one-step band for ``R`` runs: averaging over correlated steps
narrows the statistic's spread by an unknown factor, so the one-step band is
the conservative (wider) choice, and a verdict outside it is not an artefact
of ignoring that correlation.

The word:

* **consistent**: inside the band;
* **overconfident by x**: above it, ``x = mean NEES / 3``, the factor by which
  the reported covariance is too small on average (a covariance ``c`` times
  too small gives a mean NEES of ``3 c``);
* **underconfident by x**: below it, ``x = 3 / mean NEES``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from filter_zoo.estimators.statistics import nees_band

#: Degrees of freedom of the pose error (x, y, heading).
POSE_DOF = 3
#: Two-sided probability of the band.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Consistency:
    """The verdict on one estimator's NEES in one scenario.

    Attributes
    ----------
    word : {"consistent", "overconfident", "underconfident", "unknown"}
        ``unknown`` without a finite NEES.
    factor : float
        How far off: ``mean / dof`` when overconfident, ``dof / mean`` when
        underconfident, 1 when consistent, NaN when unknown.
    mean : float
        Mean NEES over runs and steps.
    low, high : float
        The band for ``runs`` runs.
    runs : int
        Runs with a finite NEES.
    """

    word: str
    factor: float
    mean: float
    low: float
    high: float
    runs: int

    @property
    def text(self) -> str:
        """``"consistent"``, ``"overconfident by 4.3x"``, ``"underconfident by 1.6x"`` or ``"unknown"``."""
        if self.word in ("overconfident", "underconfident"):
            return f"{self.word} by {self.factor:.2g}x"
        return self.word


def consistency(mean_nees: Iterable[float], dof: int = POSE_DOF, confidence: float = CONFIDENCE) -> Consistency:
    """Judge an estimator from its trials' mean NEES (one value per run: the trial's time-averaged NEES).

    Runs with a NaN NEES (a covariance the filter never gave) are left out; a
    run whose NEES is infinite counts, and makes the filter overconfident.
    """
    values = np.asarray(list(mean_nees), dtype=float)
    values = values[~np.isnan(values)]
    if values.size == 0:
        return Consistency("unknown", math.nan, math.nan, math.nan, math.nan, 0)
    low, high = nees_band(int(values.size), dof, confidence)
    mean = float(values.mean())
    if mean > high:
        return Consistency("overconfident", mean / dof, mean, low, high, int(values.size))
    if mean < low:
        return Consistency("underconfident", dof / mean if mean > 0 else math.inf, mean, low, high, int(values.size))
    return Consistency("consistent", 1.0, mean, low, high, int(values.size))
