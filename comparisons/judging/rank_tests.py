"""One statistic for estimate, interval and test: Hodges-Lehmann with the exact signed-rank interval.

For paired effects ``d_1 .. d_n`` (per-run log ratios or differences) the
Wilcoxon signed-rank statistic for a null shift ``theta`` is the number of
Walsh averages ``(d_i + d_j) / 2, i <= j`` above ``theta`` (Hollander, Wolfe and
Chicken, *Nonparametric Statistical Methods*, 3rd ed., 4.1-4.3). So one set
of numbers gives all three answers:

* the **estimate** is the Hodges-Lehmann estimator, the median of the Walsh
  averages;
* the **interval** at level ``1 - alpha`` is ``[W_(k+1), W_(N-k)]`` of the sorted
  Walsh averages, with ``k`` the largest count whose lower tail under the null
  signed-rank distribution is at most ``alpha / 2`` (one-sided bounds use
  ``alpha``);
* the **p-value** for ``theta_0`` is the tail probability of the observed count
  of Walsh averages above ``theta_0``.

A null value lies outside the interval exactly when its test rejects at that
level, and the estimate always lies inside the interval, so direction,
interval and significance can never disagree. The null distribution is exact
(computed by convolution, :func:`signed_rank_distribution`), which assumes
no ties among the ``|d_i - theta_0|``; continuous metrics of stochastic
filters essentially never tie, and zero effects (two deterministic filters
giving the same value) count half above and half below.

Above :data:`EXACT_MAX_PAIRS` pairs (stores of thousands of runs, never a
registered claim, whose designs stop at tens of runs) the null distribution is
its normal approximation with continuity correction (mean ``n(n+1)/4``,
variance ``n(n+1)(2n+1)/24``; the exact one costs O(n^3) time), and the Walsh
averages are never formed: their order statistics and counts come from the
sorted effects in O(n log n) per query (:func:`walsh_order_statistic`,
:func:`walsh_count_at_most`), so memory stays O(n).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

#: What a one-sided or two-sided interval bounds.
ALTERNATIVES = ("two-sided", "less", "greater")

#: Most pairs for which the null distribution is exact and the Walsh averages are formed; above, the
#: normal approximation (its error in a tail probability is below 1e-3 at 200 pairs) and O(n) memory.
EXACT_MAX_PAIRS = 200


@functools.lru_cache(maxsize=256)
def signed_rank_distribution(n: int) -> np.ndarray:
    """Null probabilities of the signed-rank statistic ``T+`` for ``n`` untied pairs, shape (n(n+1)/2 + 1,).

    ``T+`` is the sum of the ranks of the positive differences; under the null
    each rank is added with probability 1/2 independently, so its generating
    function is ``prod_i (1 + x^i) / 2`` (built by ``n`` shift-and-add steps).
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n!r}")
    probabilities = np.zeros(n * (n + 1) // 2 + 1)
    probabilities[0] = 1.0
    for rank in range(1, n + 1):
        shifted = np.zeros_like(probabilities)
        shifted[rank:] = probabilities[:-rank]
        probabilities = 0.5 * (probabilities + shifted)
    probabilities.setflags(write=False)
    return probabilities


def walsh_averages(effects: np.ndarray) -> np.ndarray:
    """The ``n (n + 1) / 2`` Walsh averages ``(d_i + d_j) / 2, i <= j`` of effects (n,), sorted."""
    effects = np.asarray(effects, dtype=float)
    upper = np.triu_indices(effects.size)
    return np.sort((effects[upper[0]] + effects[upper[1]]) / 2.0)


def _partner_ends(sorted_effects: np.ndarray, value: float) -> np.ndarray:
    """For each i, one past the last j with ``(d_i + d_j) / 2 <= value`` (n,), in the averages' own rounding.

    ``searchsorted`` on ``2 value - d_i`` finds the boundary up to rounding; it
    is then moved until it agrees with ``(d_i + d_j) / 2`` as
    :func:`walsh_averages` computes it (a monotone function of ``d_j``, so
    the partners form a prefix).
    """
    n = sorted_effects.size
    ends = np.searchsorted(sorted_effects, 2.0 * value - sorted_effects, side="right")
    while True:
        grow = (ends < n) & ((sorted_effects + sorted_effects[np.minimum(ends, n - 1)]) / 2.0 <= value)
        shrink = (ends > 0) & ((sorted_effects + sorted_effects[np.maximum(ends - 1, 0)]) / 2.0 > value)
        if not (grow.any() or shrink.any()):
            return ends
        ends = ends + grow - shrink


def walsh_count_at_most(sorted_effects: np.ndarray, value: float) -> int:
    """Number of Walsh averages ``(d_i + d_j) / 2, i <= j`` at most ``value``, from sorted effects (n,)."""
    return int(np.maximum(_partner_ends(sorted_effects, value) - np.arange(sorted_effects.size), 0).sum())


def _next_walsh_above(sorted_effects: np.ndarray, value: float) -> float:
    """Smallest Walsh average strictly above ``value`` (inf if none)."""
    n = sorted_effects.size
    starts = np.maximum(_partner_ends(sorted_effects, value), np.arange(n))
    inside = starts < n
    if not inside.any():
        return math.inf
    return float(((sorted_effects[inside] + sorted_effects[starts[inside]]) / 2.0).min())


def walsh_order_statistic(sorted_effects: np.ndarray, index: int) -> float:
    """The ``index``-th smallest (0-based) Walsh average of sorted effects (n,), without forming them.

    Bisection on the value by :func:`walsh_count_at_most` narrows the answer to
    an interval holding almost no Walsh average, then a step to each next
    average finds it exactly: O(n log n) per step, O(n) memory.
    """
    low = float(sorted_effects[0]) - 1.0  # no Walsh average is at most this
    high = float(sorted_effects[-1])  # every one is
    for _ in range(64):
        middle = 0.5 * (low + high)
        if not low < middle < high:
            break
        if walsh_count_at_most(sorted_effects, middle) >= index + 1:
            high = middle
        else:
            low = middle
    value = low
    while True:
        value = _next_walsh_above(sorted_effects, value)
        if walsh_count_at_most(sorted_effects, value) >= index + 1:
            return value


def _normal_cdf_of_count(n: int, count: float) -> float:
    """Normal approximation with continuity correction of ``P(T+ <= count)`` for ``n`` pairs."""
    mean = n * (n + 1) / 4.0
    sd = math.sqrt(n * (n + 1) * (2 * n + 1) / 24.0)
    return float(0.5 * math.erfc(-(count + 0.5 - mean) / (sd * math.sqrt(2.0))))


def _lower_tail(n: int, count: float) -> float:
    """``P(T+ <= count)`` under the null: exact up to :data:`EXACT_MAX_PAIRS` pairs, normal above."""
    if count < 0:
        return 0.0
    if n > EXACT_MAX_PAIRS:
        return _normal_cdf_of_count(n, count)
    cumulative = np.cumsum(signed_rank_distribution(n))
    return float(cumulative[min(int(count), cumulative.size - 1)])


def _critical_count(n: int, tail: float) -> int:
    """Largest ``k`` with ``P(T+ <= k) <= tail``, or -1 if even ``P(T+ = 0)`` exceeds it."""
    if n > EXACT_MAX_PAIRS:
        from scipy.stats import norm

        mean = n * (n + 1) / 4.0
        sd = math.sqrt(n * (n + 1) * (2 * n + 1) / 24.0)
        k = math.floor(mean + sd * float(norm.ppf(tail)) - 0.5)
        # The floor may sit one count off the approximation's own boundary; settle it exactly.
        while k >= 0 and _normal_cdf_of_count(n, k) > tail * (1 + 1e-12):
            k -= 1
        while _normal_cdf_of_count(n, k + 1) <= tail * (1 + 1e-12):
            k += 1
        return max(k, -1)
    cumulative = np.cumsum(signed_rank_distribution(n))
    # A relative slack keeps an exact tie of the tail with the level on the rejecting side.
    below = np.flatnonzero(cumulative <= tail * (1 + 1e-12))
    return int(below[-1]) if below.size else -1


@dataclass(frozen=True)
class ShiftInterval:
    """The Hodges-Lehmann estimate of a paired shift, its exact interval, and the test of one null value.

    Attributes
    ----------
    estimate : float
        Median of the Walsh averages (NaN without pairs).
    low, high : float
        Exact signed-rank confidence limits; ``-inf`` / ``inf`` where the runs
        are too few for the level (or for a one-sided bound, on the open side).
    p_value : float
        Exact p-value of ``null`` against ``alternative``.
    null : float
        The tested shift.
    alternative : {"two-sided", "less", "greater"}
        ``less``: the shift is below ``null``; ``greater``: above.
    confidence : float
    n : int
        Pairs.
    """

    estimate: float
    low: float
    high: float
    p_value: float
    null: float
    alternative: str
    confidence: float
    n: int

    @property
    def rejects(self) -> bool:
        """Whether the interval excludes ``null`` (the test rejects at ``1 - confidence``)."""
        return not (self.low <= self.null <= self.high)


def shift_interval(
    effects: np.ndarray, *, null: float = 0.0, confidence: float = 0.95, alternative: str = "two-sided"
) -> ShiftInterval:
    """Hodges-Lehmann estimate, exact signed-rank interval and p-value of paired effects (n,) (module docstring).

    Parameters
    ----------
    effects : numpy.ndarray, shape (n,)
        Finite per-pair effects.
    null : float
        The null shift ``theta_0`` (0 for "no difference", ``log 1.1`` for a
        non-inferiority margin on the log scale).
    confidence : float
        Level of the interval, in (0, 1).
    alternative : {"two-sided", "less", "greater"}
        ``less`` gives an upper bound only (``low = -inf``) and the one-sided
        p-value of "the shift is below ``null``"; ``greater`` the mirror.

    Raises
    ------
    ValueError
        Non-finite effects, a level outside (0, 1) or an unknown alternative.
    """
    effects = np.asarray(effects, dtype=float).ravel()
    if not np.isfinite(effects).all():
        raise ValueError("effects must be finite")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if alternative not in ALTERNATIVES:
        raise ValueError(f"alternative must be one of {list(ALTERNATIVES)}, got {alternative!r}")
    n = int(effects.size)
    if n == 0:
        return ShiftInterval(math.nan, -math.inf, math.inf, 1.0, null, alternative, confidence, 0)
    total = n * (n + 1) // 2
    alpha = 1.0 - confidence
    k = _critical_count(n, alpha / 2 if alternative == "two-sided" else alpha)
    if n > EXACT_MAX_PAIRS:
        ordered = np.sort(effects)

        def order_statistic(index: int) -> float:
            return walsh_order_statistic(ordered, index)

        at_most = walsh_count_at_most(ordered, null)
        equal = at_most - walsh_count_at_most(ordered, float(np.nextafter(null, -math.inf)))
        above = float(total - at_most + 0.5 * equal)
    else:
        walsh = walsh_averages(effects)

        def order_statistic(index: int) -> float:
            return float(walsh[index])

        # The count of Walsh averages above the null is T+ for the shifted data; equal ones count half.
        above = float(np.sum(walsh > null) + 0.5 * np.sum(walsh == null))
    middle = (total - 1) // 2
    estimate = order_statistic(middle) if total % 2 else 0.5 * (order_statistic(middle) + order_statistic(middle + 1))
    low_limit = order_statistic(k) if k >= 0 else -math.inf
    high_limit = order_statistic(total - 1 - k) if k >= 0 else math.inf
    low = -math.inf if alternative == "less" else low_limit
    high = math.inf if alternative == "greater" else high_limit
    lower_tail = _lower_tail(n, math.floor(above))  # P(T+ <= observed): evidence the shift is below null
    upper_tail = 1.0 - _lower_tail(n, math.ceil(above) - 1)
    if alternative == "less":
        p_value = lower_tail
    elif alternative == "greater":
        p_value = upper_tail
    else:
        p_value = min(1.0, 2.0 * min(lower_tail, upper_tail))
    return ShiftInterval(estimate, low, high, min(p_value, 1.0), null, alternative, confidence, n)


def fewest_pairs(level: float, alternative: str = "two-sided") -> int:
    """Fewest pairs with which the exact signed-rank test can reject at ``level`` at all."""
    tail = level / 2 if alternative == "two-sided" else level
    # The most extreme count has probability 2^-n.
    return max(1, math.ceil(math.log2(1.0 / tail) - 1e-12))
