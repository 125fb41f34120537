"""How many runs a success-rate test needs: power of the one-sided exact binomial test.

A statistical test of a claim "the success rate is at least ``claimed``" runs
``n`` independent trials, counts the successes ``X`` and rejects the claim when
the exact one-sided binomial p-value ``P(X <= x | n, claimed)`` is below
``alpha`` (``scipy.stats.binomtest(x, n, claimed, alternative="less")``, as
:func:`filter_zoo.estimators.pytest_plugin.assert_success_rate` decides). The
rejection region is therefore ``X <= c`` with the *critical count* ``c`` the
largest count whose p-value is below ``alpha`` (``-1``: no count rejects), and
the power against a true rate ``p`` is ``P(X <= c | n, p)``.

Exact binomial power is not monotone in ``n`` (it saw-tooths as ``c`` steps),
so :func:`required_runs` returns the smallest ``n`` that reaches the power, and
a test author who wants a margin may take a larger one and check it with
:func:`binomial_power`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import stats

#: Largest run count :func:`required_runs` searches.
MAX_RUNS = 100_000


class RunRequirement(NamedTuple):
    """What a one-sided exact binomial test of a claimed rate needs.

    Attributes
    ----------
    runs : int
        Number of trials ``n``.
    critical_count : int
        The test fails (rejects the claim) at ``critical_count`` successes or fewer.
    power : float
        ``P(X <= critical_count | n, claimed - shortfall)``.
    size : float
        ``P(X <= critical_count | n, claimed)``, the actual false-alarm rate (< alpha).
    """

    runs: int
    critical_count: int
    power: float
    size: float


def _check_rate(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) or not 0 <= value <= 1:
        raise ValueError(f"{name} must be a number in [0, 1], got {value!r}")
    return float(value)


def _check_open_unit(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) or not 0 < value < 1:
        raise ValueError(f"{name} must be a number in (0, 1), got {value!r}")
    return float(value)


def critical_count(runs: int | np.ndarray, claimed: float, alpha: float = 0.05) -> int | np.ndarray:
    """Largest success count whose one-sided p-value ``P(X <= c | runs, claimed)`` is below ``alpha``.

    Parameters
    ----------
    runs : int or numpy.ndarray of int, any shape
    claimed : float
        Claimed rate in [0, 1].
    alpha : float
        Significance level in (0, 1).

    Returns
    -------
    int or numpy.ndarray of int, shape of ``runs``
        ``-1`` where even 0 successes is not significant.
    """
    n = np.asarray(runs)
    # binom.ppf gives the smallest k with cdf(k) >= alpha; the region is the counts strictly below it.
    k = stats.binom.ppf(alpha, n, claimed)
    below = np.where(stats.binom.cdf(k, n, claimed) < alpha, k, k - 1).astype(int)
    return int(below) if below.ndim == 0 else below


def binomial_power(runs: int, claimed: float, true_rate: float, alpha: float = 0.05) -> float:
    """Power of the one-sided exact binomial test of ``rate >= claimed`` when the rate is ``true_rate``.

    Parameters
    ----------
    runs : int
        Number of trials, >= 1.
    claimed : float
        The rate the test defends, in [0, 1].
    true_rate : float
        The rate the trials really have, in [0, 1].
    alpha : float
        Significance level in (0, 1).

    Returns
    -------
    float
        ``P(X <= critical_count(runs, claimed, alpha) | runs, true_rate)``.
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1, got {runs!r}")
    claimed = _check_rate("claimed", claimed)
    true_rate = _check_rate("true_rate", true_rate)
    alpha = _check_open_unit("alpha", alpha)
    count = critical_count(int(runs), claimed, alpha)
    return float(stats.binom.cdf(count, int(runs), true_rate)) if count >= 0 else 0.0


def required_runs(claimed: float, shortfall: float, alpha: float = 0.05, power: float = 0.8) -> RunRequirement:
    """Smallest number of runs at which the test of ``rate >= claimed`` detects ``claimed - shortfall``.

    Parameters
    ----------
    claimed : float
        The claimed rate, in (0, 1].
    shortfall : float
        How far below the claim the true rate is, in (0, claimed].
    alpha : float
        Significance level in (0, 1).
    power : float
        Required probability of failing the test at the lower rate, in (0, 1).

    Returns
    -------
    RunRequirement
        ``runs``, ``critical_count``, the achieved ``power`` and the ``size``.

    Raises
    ------
    ValueError
        Bad arguments, or no ``n`` up to :data:`MAX_RUNS` reaches the power.

    Examples
    --------
    Defending 90 % against a true 80 % at alpha = 0.05 with power 0.8 takes
    78 runs, failing at 65 successes or fewer (power 0.808, size 0.045):

    >>> required_runs(0.9, 0.1)[:2]
    (78, 65)
    """
    claimed = _check_rate("claimed", claimed)
    if claimed == 0:
        raise ValueError("claimed must be > 0 (no count falls below a claimed rate of 0)")
    shortfall = _check_rate("shortfall", shortfall)
    if not 0 < shortfall <= claimed:
        raise ValueError(f"shortfall must be in (0, claimed={claimed}], got {shortfall!r}")
    alpha = _check_open_unit("alpha", alpha)
    power = _check_open_unit("power", power)
    alternative = claimed - shortfall
    start = 1
    while start <= MAX_RUNS:
        runs = np.arange(start, min(start + 4096, MAX_RUNS + 1))
        counts = critical_count(runs, claimed, alpha)
        powers = np.where(counts >= 0, stats.binom.cdf(counts, runs, alternative), 0.0)
        hits = np.flatnonzero(powers >= power)
        if hits.size:
            i = int(hits[0])
            size = float(stats.binom.cdf(counts[i], runs[i], claimed))
            return RunRequirement(int(runs[i]), int(counts[i]), float(powers[i]), size)
        start = int(runs[-1]) + 1
    raise ValueError(f"no run count up to {MAX_RUNS} gives power {power} against {alternative} at alpha {alpha}")
