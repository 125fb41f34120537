"""Resampling schemes for particle filters, drawing only from an explicit generator.

Every scheme has one contract::

    scheme(weights (N,), rng, count=None) -> indices (count,)   # count defaults to N

``weights`` are non-negative with a positive finite sum (they are normalised
here, so unnormalised weights are fine too); ``indices`` say which particle
each new particle copies. A particle of zero weight is never selected.

The four schemes are the ones filterpy's ``monte_carlo`` module implements
(Douc, Cappe & Moulines 2005 compare them); filterpy's versions draw from
numpy's global random state and take no generator, so runs could not be
reproduced from a seed. These are the same algorithms, vectorised with
``cumsum`` and a sorted search: the test suite feeds both the same uniforms
and requires identical indices. Locating the positions in the cumulative
weights is one compiled search (:func:`_select`, numba) that resumes where
the previous position's ended: systematic and stratified positions come out
sorted, so each costs O(1) instead of the full binary search
``numpy.searchsorted`` makes (about 20 ns a position here, which was half the
cost of systematic resampling); multinomial positions, in no order, are
located through buckets of equal width in ``[0, 1)``, each bisected over the
few particles it holds.

:class:`EffectiveSampleSizeTrigger` wraps any scheme so that it only resamples
when the effective sample size falls below a fraction of the particle count,
as Stone Soup's ``ESSResampler`` does.
"""

from __future__ import annotations

from collections.abc import Callable

import numba
import numpy as np

from filter_zoo.world.validation import require_generator, require_probability

Resampler = Callable[..., np.ndarray]


def _normalised_cumulative(weights: np.ndarray) -> np.ndarray:
    """Cumulative sum of the weights, scaled so that its last entry is exactly 1.

    Dividing by the total (rather than overwriting the last entry with 1, as
    filterpy does) keeps trailing zero-weight particles unreachable. The sum
    runs in order as ``numpy.cumsum``'s does (same bits), compiled with the
    checks in one pass and no temporaries.
    """
    weights = np.asarray(weights, dtype=float)
    if weights.ndim != 1 or weights.size == 0:
        raise ValueError(f"weights must be a non-empty 1-D array, got shape {weights.shape}")
    cumulative = np.empty(weights.shape[0])
    total, negative = _cumulative_kernel(weights, cumulative)
    if not np.isfinite(total) or total <= 0 or negative:
        raise ValueError(f"weights must be non-negative with a positive finite sum, got sum {total!r}")
    return _divide_kernel(cumulative, total)


@numba.njit(cache=True, nogil=True)
def _cumulative_kernel(weights: np.ndarray, cumulative: np.ndarray) -> tuple[float, bool]:
    # cumulative = numpy.cumsum(weights) (sequential, as numpy's add.accumulate); also the total and
    # whether any weight is negative.
    total = 0.0
    negative = False
    for i in range(weights.shape[0]):
        total = weights[i] if i == 0 else total + weights[i]
        cumulative[i] = total
        negative = negative or weights[i] < 0
    return total, negative


@numba.njit(cache=True, nogil=True)
def _divide_kernel(values: np.ndarray, divisor: float) -> np.ndarray:
    # values / divisor in place (elementwise, the same bits as numpy's division).
    for i in range(values.shape[0]):
        values[i] = values[i] / divisor
    return values


def _count(weights: np.ndarray, count: int | None) -> int:
    if count is None:
        return len(weights)
    if int(count) != count or count < 1:
        raise ValueError(f"count must be a positive integer, got {count!r}")
    return int(count)


@numba.njit(cache=True, nogil=True, inline="always")
def _locate(cumulative: np.ndarray, position: float, particle: int) -> int:
    # The first j with cumulative[j] > position (len(cumulative) if none), searched
    # from the previous answer ``particle``: galloping forward (steps 1, 2, 4, ...)
    # then bisecting the last step when the position did not decrease, bisecting
    # [0, particle) when it did. Sorted positions cost O(1) amortised each,
    # arbitrary ones O(log N).
    total = cumulative.shape[0]
    if particle > 0 and cumulative[particle - 1] > position:
        low = 0
        high = particle
    else:
        low = particle
        bound = particle
        step = 1
        while bound < total and cumulative[bound] <= position:
            low = bound + 1
            bound = low + step
            step *= 2
        high = bound if bound < total else total
    return _bisect(cumulative, position, low, high)


@numba.njit(cache=True, nogil=True, inline="always")
def _bisect(cumulative: np.ndarray, position: float, low: int, high: int) -> int:
    # The first j in [low, high] with cumulative[j] > position, given that every j < low has
    # cumulative[j] <= position and high is len(cumulative) or has cumulative[high] > position.
    while low < high:
        middle = (low + high) >> 1
        if cumulative[middle] <= position:
            low = middle + 1
        else:
            high = middle
    return low


@numba.njit(cache=True, nogil=True)
def _select_kernel(cumulative: np.ndarray, positions: np.ndarray, indices: np.ndarray) -> None:
    # indices[i] = first j with cumulative[j] > positions[i], each search resuming from the last.
    particle = 0
    for i in range(positions.shape[0]):
        particle = _locate(cumulative, positions[i], particle)
        indices[i] = particle


@numba.njit(cache=True, nogil=True)
def _select_even_kernel(cumulative: np.ndarray, offset: float, indices: np.ndarray) -> None:
    # _select_kernel at the positions (offset + i) / m, i < m = len(indices), computed as numpy
    # computes (offset + numpy.arange(m)) / m (same bits) without that array.
    count = indices.shape[0]
    particle = 0
    for i in range(count):
        particle = _locate(cumulative, (offset + i) / count, particle)
        indices[i] = particle


def _select(cumulative: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Index of the particle each position falls on: ``numpy.searchsorted(cumulative, positions, side="right")``.

    side="right" means the first particle whose cumulative weight exceeds the
    position, which is filterpy's ``positions[i] < cumulative_sum[j]`` test and
    can never land on a zero-weight particle. Same indices as numpy's, from
    one compiled search that resumes where the previous position's ended.
    """
    indices = np.empty(positions.shape[0], dtype=np.intp)
    _select_kernel(cumulative, np.ascontiguousarray(positions, dtype=float), indices)
    return indices


@numba.njit(cache=True, nogil=True)
def _select_unsorted_kernel(cumulative: np.ndarray, positions: np.ndarray, indices: np.ndarray) -> None:
    # indices[i] = first j with cumulative[j] > positions[i], for positions in any order. Bucket b of
    # [0, 1) starts at first[b], the first j with cumulative[j] > b / B (one merge pass), so each position
    # is bisected within its bucket's few particles instead of all of them.
    total = cumulative.shape[0]
    buckets = total
    first = np.empty(buckets + 1, dtype=np.intp)
    j = 0
    for b in range(buckets):
        edge = b / buckets
        while j < total and cumulative[j] <= edge:
            j += 1
        first[b] = j
    first[buckets] = total
    for i in range(positions.shape[0]):
        position = positions[i]
        b = min(max(int(position * buckets), 0), buckets - 1)
        # Rounding of position * B may name a neighbour: step to the bucket whose edges hold the position.
        if b > 0 and position < b / buckets:
            b -= 1
        elif b < buckets - 1 and position >= (b + 1) / buckets:
            b += 1
        indices[i] = _bisect(cumulative, position, first[b], first[b + 1])


def _select_unsorted(cumulative: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """:func:`_select` for positions in no particular order (multinomial's): the same indices, bucketed."""
    indices = np.empty(positions.shape[0], dtype=np.intp)
    _select_unsorted_kernel(cumulative, np.ascontiguousarray(positions, dtype=float), indices)
    return indices


def multinomial(weights: np.ndarray, rng: np.random.Generator, count: int | None = None) -> np.ndarray:
    """Independent draws in proportion to weight (roulette wheel).

    Highest variance of the four; the only one whose first ``m`` draws are
    themselves an i.i.d. sample, which KLD-sampling relies on.

    Parameters
    ----------
    weights : numpy.ndarray, shape (N,)
    rng : numpy.random.Generator
    count : int, optional
        Number of indices to draw (default N).

    Returns
    -------
    numpy.ndarray of int, shape (count,)
    """
    require_generator("rng", rng)
    cumulative = _normalised_cumulative(weights)
    return _select_unsorted(cumulative, rng.random(_count(cumulative, count)))


def stratified(weights: np.ndarray, rng: np.random.Generator, count: int | None = None) -> np.ndarray:
    """One uniform draw in each of ``count`` equal strata of the cumulative weight.

    Parameters and returns as :func:`multinomial`; indices come out sorted.
    """
    require_generator("rng", rng)
    cumulative = _normalised_cumulative(weights)
    m = _count(cumulative, count)
    return _select(cumulative, (rng.random(m) + np.arange(m)) / m)


def systematic(weights: np.ndarray, rng: np.random.Generator, count: int | None = None) -> np.ndarray:
    """A single uniform offset shared by ``count`` evenly spaced positions.

    Lowest variance in practice and O(N); the default of the SIR filter.
    Parameters and returns as :func:`multinomial`; indices come out sorted.
    """
    require_generator("rng", rng)
    cumulative = _normalised_cumulative(weights)
    indices = np.empty(_count(cumulative, count), dtype=np.intp)
    _select_even_kernel(cumulative, float(rng.random()), indices)
    return indices


def residual(weights: np.ndarray, rng: np.random.Generator, count: int | None = None) -> np.ndarray:
    """``floor(count * w_i)`` deterministic copies of each particle, the rest multinomial on the remainders.

    Parameters and returns as :func:`multinomial`; the deterministic copies
    come first, in particle order (as in filterpy and Liu & Chen 1998).
    """
    require_generator("rng", rng)
    cumulative = _normalised_cumulative(weights)
    m = _count(cumulative, count)
    normalised = np.diff(cumulative, prepend=0.0)
    scaled = m * normalised
    copies = np.floor(scaled).astype(np.int64)
    deterministic = np.repeat(np.arange(len(normalised)), copies)
    remaining = m - deterministic.size
    if remaining == 0:
        return deterministic
    fractional = np.maximum(scaled - copies, 0.0)
    drawn = _select_unsorted(_normalised_cumulative(fractional), rng.random(remaining))
    return np.concatenate((deterministic, drawn))


#: The schemes by name.
RESAMPLERS: dict[str, Resampler] = {
    "systematic": systematic,
    "stratified": stratified,
    "residual": residual,
    "multinomial": multinomial,
}


def get_resampler(name: str | Resampler) -> Resampler:
    """The scheme called ``name`` (a callable with the shared contract is returned as is).

    Raises
    ------
    ValueError
        For an unknown name; the message lists the known ones.
    """
    if callable(name):
        return name
    try:
        return RESAMPLERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"resampler must be one of {sorted(RESAMPLERS)} or a callable, got {name!r}") from None


def effective_sample_size(weights: np.ndarray) -> float:
    """Kish's effective sample size ``1 / sum(w_i^2)`` of normalised weights (between 1 and N).

    Parameters
    ----------
    weights : numpy.ndarray, shape (N,)
        Non-negative; normalised here.
    """
    weights = np.asarray(weights, dtype=float)
    total = weights.sum()
    if not np.isfinite(total) or total <= 0:
        raise ValueError(f"weights must have a positive finite sum, got {total!r}")
    normalised = weights / total
    # einsum, not dot: numpy hands dot to multi-threaded OpenBLAS, whose threads
    # cost 100-1000 times the sum itself at 100,000 particles on a busy 2-core machine.
    return float(1.0 / np.einsum("i,i->", normalised, normalised))


class EffectiveSampleSizeTrigger:
    """Resample with ``scheme`` only when the effective sample size drops below ``threshold * N``.

    Parameters
    ----------
    scheme : str or callable
        A name in :data:`RESAMPLERS` or a function with the shared contract.
    threshold : float
        Fraction of the particle count in [0, 1]; 0.5 (the usual N/2) by
        default. 1 resamples at every step with unequal weights, 0 never.

    Calling the trigger returns the scheme's indices, or ``None`` when the
    weights are still healthy and the particles should be left alone.
    """

    def __init__(self, scheme: str | Resampler = "systematic", threshold: float = 0.5) -> None:
        require_probability("resample_threshold", threshold)
        self.scheme = get_resampler(scheme)
        self.threshold = float(threshold)

    def should_resample(self, weights: np.ndarray) -> bool:
        """Whether ``ESS(weights) < threshold * N``."""
        return effective_sample_size(weights) < self.threshold * len(weights)

    def __call__(self, weights: np.ndarray, rng: np.random.Generator, count: int | None = None) -> np.ndarray | None:
        """Indices drawn by ``scheme`` when the trigger fires, else None (no resampling this step)."""
        if not self.should_resample(weights):
            return None
        return self.scheme(weights, rng, count)

    def __repr__(self) -> str:
        return f"EffectiveSampleSizeTrigger(scheme={getattr(self.scheme, '__name__', self.scheme)!r}, threshold={self.threshold})"
