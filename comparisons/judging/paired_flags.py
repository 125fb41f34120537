"""Paired success flags: an exact test and the exact interval of the difference of success rates.

Two estimators run on the same ``n`` recordings; each run is a pair of
success flags. With ``b`` runs where only ``other`` succeeded and ``c`` where
only ``baseline`` did, the difference of success rates is
``Delta = (b - c) / n``. Its distribution depends on ``Delta`` and on a
nuisance parameter (how often the two disagree), so the interval is the
**exact unconditional** one (in the manner of Suissa and Shuster 1985):
for a candidate ``Delta_0`` the p-value is the largest, over the nuisance
parameter, probability of a difference at least as extreme as observed under
the trinomial model of ``(b, c, n - b - c)``, "as extreme" meaning as far
from ``Delta_0`` by McNemar's standardised statistic (:func:`ordering`); the
interval holds every
``Delta_0`` not rejected at the level. The test of "no difference" is the
same computation at ``Delta_0 = 0``, so the test and the interval agree by
construction, and the interval is never of zero width (with every pair
concordant it is still the range of differences those runs cannot exclude).

The maximum over the nuisance parameter is taken on a grid of
:data:`NUISANCE_POINTS` values, which can only make the p-value a little
smaller than the exact supremum: the tests pin it against a brute-force
maximisation.

The exact computation costs O(n^2) outcomes per tail; above
:data:`EXACT_MAX_PAIRS` pairs (stores of thousands of runs, never a registered
claim) the interval is Tango's (1998) asymptotic score interval, the same
McNemar-type statistic standardised by its variance at the restricted maximum
likelihood (:func:`tango_statistic`), and the test McNemar's normal one.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import special

#: Grid of the nuisance parameter (the share of pairs where only ``baseline`` succeeded).
NUISANCE_POINTS = 201
#: Bisection steps per interval limit (resolution 2 / 2^32).
_BISECTIONS = 32
#: Most pairs for the exact unconditional computation; above, Tango's score interval.
EXACT_MAX_PAIRS = 150


@functools.lru_cache(maxsize=64)
def _trinomial_table(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All ``(b, c)`` with ``b + c <= n``: arrays b, c and the log multinomial coefficients, each (M,)."""
    b, c = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = b + c <= n
    b, c = b[keep].astype(float), c[keep].astype(float)
    rest = n - b - c
    log_coefficient = (
        special.gammaln(n + 1) - special.gammaln(b + 1) - special.gammaln(c + 1) - special.gammaln(rest + 1)
    )
    return b, c, log_coefficient


def ordering(b: np.ndarray | float, c: np.ndarray | float, n: int, delta: float) -> np.ndarray | float:
    """How far an outcome ``(b, c)`` is from difference ``delta``: ``(b - c - n delta) / sqrt(b + c + 1)``.

    McNemar's standardised statistic, shifted to ``delta`` (the ``+ 1`` keeps
    an outcome without discordant pairs finite). Any ordering keeps the test
    exact; this one ranks outcomes the way McNemar's test does, so the
    interval is not wasted on outcomes with many discordant pairs.
    """
    return (b - c - n * delta) / np.sqrt(b + c + 1.0)


def _tail(n: int, b_obs: int, c_obs: int, delta: float, upper: bool) -> float:
    """``max over nuisance P(T >= t_obs)`` (``upper``) or ``P(T <= t_obs)`` at ``delta``, ``T`` the :func:`ordering`."""
    b, c, log_coefficient = _trinomial_table(n)
    statistic, observed = ordering(b, c, n, delta), ordering(b_obs, c_obs, n, delta)
    extreme = (statistic >= observed - 1e-9) if upper else (statistic <= observed + 1e-9)
    # p_b - p_c = delta with p_b, p_c >= 0 and p_b + p_c <= 1: p_c ranges over [max(0, -delta), (1 - delta) / 2].
    low, high = max(0.0, -delta), (1.0 - delta) / 2.0
    if high < low:
        return 0.0
    p_c = np.linspace(low, high, NUISANCE_POINTS)[:, None]
    p_b = p_c + delta
    rest = np.clip(1.0 - p_b - p_c, 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_p = (
            log_coefficient[extreme]
            + special.xlogy(b[extreme], p_b)
            + special.xlogy(c[extreme], p_c)
            + special.xlogy(n - b[extreme] - c[extreme], rest)
        )
    # Terms below exp(-745) underflow to 0: they could not move a tail compared with a level anyway.
    return float(np.exp(log_p).sum(axis=1).max())


def tango_statistic(b: int, c: int, n: int, delta: float) -> float:
    """Tango's score statistic ``(b - c - n delta) / sqrt(n (2 p_c + delta (1 - delta)))`` at ``delta``.

    ``p_c`` is the maximum-likelihood share of "only baseline" pairs under the
    trinomial model restricted to ``p_b - p_c = delta``: the positive root of
    ``2 n p^2 - B p - c delta (1 - delta) = 0`` with
    ``B = b (1 - delta) + c (1 - 3 delta) - 2 (n - b - c) delta`` (Tango 1998, eq. 3).
    An outcome the restricted model gives no variance (no discordant pairs at
    ``delta = 0``) has statistic 0.
    """
    concordant = n - b - c
    linear = b * (1 - delta) + c * (1 - 3 * delta) - 2 * concordant * delta
    p_c = (linear + math.sqrt(max(linear * linear + 8 * n * c * delta * (1 - delta), 0.0))) / (4 * n)
    p_c = max(p_c, -delta, 0.0)
    variance = n * (2 * p_c + delta * (1 - delta))
    numerator = b - c - n * delta
    if variance <= 0:
        return 0.0 if numerator == 0 else math.copysign(math.inf, numerator)
    return numerator / math.sqrt(variance)


def _score_limit(b: int, c: int, n: int, critical: float, upper_limit: bool) -> float:
    """The limit of Tango's interval: where the score statistic crosses ``-critical`` (upper) or ``critical``."""
    lo, hi = -1.0, 1.0
    for _ in range(_BISECTIONS * 2):
        middle = 0.5 * (lo + hi)
        # The statistic falls as delta rises.
        statistic = tango_statistic(b, c, n, middle)
        if upper_limit:
            lo, hi = (middle, hi) if statistic > -critical else (lo, middle)
        else:
            lo, hi = (lo, middle) if statistic < critical else (middle, hi)
    return lo if upper_limit else hi


@dataclass(frozen=True)
class RateDifference:
    """The paired difference of success rates ``other - baseline`` with its exact interval and test.

    Attributes
    ----------
    effect : float
        ``(b - c) / n``.
    low, high : float
        Exact unconditional confidence limits (``-1`` / ``1`` on the open side of a one-sided bound).
    p_value : float
        Exact p-value of ``Delta = 0`` against ``alternative``.
    n, only_other, only_baseline : int
        Pairs, and the discordant counts ``b`` and ``c``.
    alternative : {"two-sided", "less", "greater"}
    confidence : float
    """

    effect: float
    low: float
    high: float
    p_value: float
    n: int
    only_other: int
    only_baseline: int
    alternative: str
    confidence: float

    @property
    def rejects(self) -> bool:
        """Whether the interval excludes 0."""
        return not (self.low <= 0.0 <= self.high)


def rate_difference(
    baseline: np.ndarray, other: np.ndarray, *, confidence: float = 0.95, alternative: str = "two-sided"
) -> RateDifference:
    """Exact test and interval of ``mean(other) - mean(baseline)`` for paired flags (n,) (module docstring).

    Raises
    ------
    ValueError
        Different shapes, a level outside (0, 1) or an unknown alternative.
    """
    baseline = np.asarray(baseline, dtype=bool)
    other = np.asarray(other, dtype=bool)
    if baseline.shape != other.shape or baseline.ndim != 1:
        raise ValueError(f"baseline and other must be 1-d of equal length, got {baseline.shape} and {other.shape}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if alternative not in ("two-sided", "less", "greater"):
        raise ValueError(f"alternative must be 'two-sided', 'less' or 'greater', got {alternative!r}")
    n = int(baseline.size)
    b = int(np.sum(other & ~baseline))
    c = int(np.sum(baseline & ~other))
    if n == 0:
        return RateDifference(math.nan, -1.0, 1.0, 1.0, 0, 0, 0, alternative, confidence)
    tail = (1.0 - confidence) / (2.0 if alternative == "two-sided" else 1.0)
    if n > EXACT_MAX_PAIRS:
        return _asymptotic(b, c, n, tail, confidence, alternative)

    def limit(upper_tail: bool) -> float:
        # upper_tail: the lower limit, the smallest delta under which so large a b - c is still plausible.
        lo, hi = -1.0, 1.0
        for _ in range(_BISECTIONS):
            middle = 0.5 * (lo + hi)
            plausible = _tail(n, b, c, middle, upper_tail) > tail
            if upper_tail:
                hi, lo = (middle, lo) if plausible else (hi, middle)
            else:
                lo, hi = (middle, hi) if plausible else (lo, middle)
        return hi if upper_tail else lo

    low = -1.0 if alternative == "less" else limit(True)
    high = 1.0 if alternative == "greater" else limit(False)
    upper_p, lower_p = _tail(n, b, c, 0.0, True), _tail(n, b, c, 0.0, False)
    if alternative == "greater":
        p_value = upper_p
    elif alternative == "less":
        p_value = lower_p
    else:
        p_value = min(1.0, 2.0 * min(upper_p, lower_p))
    return RateDifference((b - c) / n, low, high, p_value, n, b, c, alternative, confidence)


def _asymptotic(b: int, c: int, n: int, tail: float, confidence: float, alternative: str) -> RateDifference:
    """Tango's score interval and McNemar's normal test, for more than :data:`EXACT_MAX_PAIRS` pairs."""
    from scipy.stats import norm

    critical = float(norm.isf(tail))
    low = -1.0 if alternative == "less" else _score_limit(b, c, n, critical, upper_limit=False)
    high = 1.0 if alternative == "greater" else _score_limit(b, c, n, critical, upper_limit=True)
    z = (b - c) / math.sqrt(b + c) if b + c else 0.0
    if alternative == "greater":
        p_value = float(norm.sf(z))
    elif alternative == "less":
        p_value = float(norm.cdf(z))
    else:
        p_value = float(min(1.0, 2.0 * norm.sf(abs(z))))
    return RateDifference((b - c) / n, low, high, p_value, n, b, c, alternative, confidence)
