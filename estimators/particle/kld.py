"""KLD-sampling (Fox 2003) as ROS amcl's ``pf_resample_limit`` computes it, and the bin counts it needs.

:func:`kld_bound` is amcl's bound on the particle count for ``k`` occupied
histogram bins, :func:`occupied_bins` counts the bins of every prefix of a
candidate set in one pass, and :func:`kld_count` is amcl's stopping rule over
candidates drawn one at a time.
"""

from __future__ import annotations

import math

import numba
import numpy as np


def kld_bound(occupied_bins: np.ndarray, kld_err: float, z: float) -> np.ndarray:
    """Fox's KLD-sampling bound on the particle count for ``k`` occupied bins (unclamped).

    Parameters
    ----------
    occupied_bins : numpy.ndarray of int, any shape
        ``k``; values <= 1 give ``inf``, as in ROS amcl's ``pf_resample_limit``
        (so a cloud that has converged into a single bin is redrawn at
        ``max_particles``). Fox's formula gives 0 there; with that choice the
        relocalisation rate after a kidnap was lower, because a collapsed
        cloud then keeps only ``min_particles`` to inject into.
    kld_err : float
        Bound on the Kullback-Leibler error (epsilon).
    z : float
        The standard normal quantile ``z_{1 - delta}`` (amcl's ``kld_z`` / ``pf_z``, used as z itself).

    Returns
    -------
    numpy.ndarray of float, same shape: ``ceil`` of the bound, or ``inf``.
    """
    k = np.asarray(occupied_bins, dtype=float)
    degrees = np.maximum(k - 1, 1.0)
    b = 2.0 / (9.0 * degrees)
    bound = np.ceil(degrees / (2.0 * kld_err) * (1.0 - b + np.sqrt(b) * z) ** 3)
    return np.where(k > 1, bound, np.inf)


#: Largest histogram (bins in the box the candidates span) counted in a dense table; larger ones are sorted.
DENSE_HISTOGRAM_BINS = 1 << 22


@numba.njit(cache=True, nogil=True)
def _dense_occupied_bins(poses: np.ndarray, bin_size: np.ndarray, max_bins: int, occupied: np.ndarray) -> bool:
    # occupied[i] = distinct bins among poses[:i + 1], marking bins in a table over the candidates' box;
    # False (occupied untouched) when that box has more than max_bins bins.
    count = poses.shape[0]
    keys = np.empty((count, 3), dtype=np.int64)
    low = np.empty(3, dtype=np.int64)
    high = np.empty(3, dtype=np.int64)
    for d in range(3):
        for i in range(count):
            key = np.int64(math.floor(poses[i, d] / bin_size[d]))
            keys[i, d] = key
            if i == 0 or key < low[d]:
                low[d] = key
            if i == 0 or key > high[d]:
                high[d] = key
    span_y, span_heading = high[1] - low[1] + 1, high[2] - low[2] + 1
    if (high[0] - low[0] + 1) * span_y * span_heading > max_bins:
        return False
    seen = np.zeros((high[0] - low[0] + 1) * span_y * span_heading, dtype=np.bool_)
    distinct = 0
    for i in range(count):
        flat = ((keys[i, 0] - low[0]) * span_y + keys[i, 1] - low[1]) * span_heading + keys[i, 2] - low[2]
        if not seen[flat]:
            seen[flat] = True
            distinct += 1
        occupied[i] = distinct
    return True


def occupied_bins(poses: np.ndarray, bin_size: np.ndarray, max_bins: int = DENSE_HISTOGRAM_BINS) -> np.ndarray:
    """Occupied histogram bins among each prefix of ``poses`` (N, 3): ``k`` (N,) int64, non-decreasing.

    A dense table over the box the poses span when it has at most
    ``max_bins`` bins, one pass; otherwise the first occurrence of each bin
    key from a sort (``numpy.unique``). Both give the same counts.
    """
    poses = np.ascontiguousarray(poses, dtype=float)
    occupied = np.empty(poses.shape[0], dtype=np.int64)
    if _dense_occupied_bins(poses, np.asarray(bin_size, dtype=float), int(max_bins), occupied):
        return occupied
    keys = np.floor(poses / bin_size).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, first = np.unique(flat, return_index=True)
    is_new_bin = np.zeros(len(flat), dtype=bool)
    is_new_bin[first] = True
    return np.cumsum(is_new_bin)


def kld_count(
    poses: np.ndarray, bin_size: np.ndarray, kld_err: float, z: float, min_particles: int, max_particles: int
) -> int:
    """How many of the candidate ``poses`` (N, 3), in draw order, amcl's resampling keeps.

    amcl adds a particle, then stops once the count exceeds the limit
    ``clip(kld_bound(k), min_particles, max_particles)`` for the ``k`` bins the
    kept particles occupy; without such a prefix it keeps all ``N``
    (``max_particles`` candidates are drawn).
    """
    occupied = occupied_bins(poses, bin_size)
    limit = np.clip(kld_bound(occupied, kld_err, z), min_particles, max_particles)
    drawn = np.arange(1, len(occupied) + 1)
    over = np.flatnonzero(drawn > limit)
    return int(drawn[over[0]]) if over.size else len(occupied)
