"""The Gaussian filters' per-step safety rules, compiled: beam selection, linearisation checks, belief checks.

Each rule is a handful of comparisons on 5 beams or a 3x3 matrix; written as
numpy calls they cost more interpreter time than filterpy's algebra. Here each
group is one numba call (compiled once, cached on disk):

* :func:`select_beams`: usable, censored near max range and chi-square-gated
  beams, and the counts of each reason to leave a beam out;
* :func:`linearised_moments`: the EKF's per-beam innovation variance
  ``H_b P H_b^T + R_b`` and which beams hit another surface at some probe;
* :func:`select_linearised_beams`: the EKF's whole beam selection, that is
  :func:`linearised_moments`, :func:`select_beams` and :func:`kept_beams`
  (the readings, predictions, Jacobian rows and noise ``R`` of the beams its
  update uses, compacted) in one call;
* :func:`probe_points`: the EKF's probes, the mean and +-sqrt(3) standard
  deviations along each Cholesky direction;
* :func:`check_belief`: after every step, whether the belief is finite, its
  symmetrised covariance, whether that factorises, and whether no arena
  constraint can touch it (so truncation would leave it unchanged).

The rules themselves are documented where they are applied, in
:mod:`filter_zoo.estimators.gaussian.base` and
:mod:`filter_zoo.estimators.gaussian.ekf`; the ray casting stays outside
(one call per filter family, through the measurement model). The same
arithmetic as the numpy formulation, in the same order, so results agree with
it to rounding (``tests/test_perf_equivalence.py``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Index of each count in :func:`select_beams`' result.
COUNT_NAMES = ("beams_unusable", "beams_near_max_range", "beams_discontinuous", "gating_rejections", "beams_used")


@numba.njit(cache=True, nogil=True)
def select_beams(
    predicted: np.ndarray,
    variance: np.ndarray,
    discontinuous: np.ndarray,
    readings: np.ndarray,
    max_range: float,
    censoring_sigmas: float,
    gate: float,
    passed: np.ndarray,
) -> tuple[int, int, int, int, int]:
    """Fill ``passed`` (B,) with the beams an update uses; return the counts in :data:`COUNT_NAMES` order.

    A beam is usable if its reading and prediction are finite and it is not
    ``discontinuous``; a usable beam is censored if ``predicted + k sqrt(S_bb)``
    exceeds max range; the rest pass if ``(z_b - h_b)^2 <= gate S_bb``. The
    three reasons are disjoint; the rest of the beams were unusable.

    Parameters
    ----------
    predicted, variance : float arrays, shape (B,)
        Predicted reading and innovation variance ``S_bb`` per beam.
    discontinuous : bool array, shape (B,)
    readings : float array, shape (B,)
    max_range, censoring_sigmas, gate : float
    passed : bool array, shape (B,), output
    """
    kept = near_max_range = straddling = used = 0
    for b in range(readings.shape[0]):
        passed[b] = False
        straddling += discontinuous[b]
        if not (math.isfinite(readings[b]) and math.isfinite(predicted[b])) or discontinuous[b]:
            continue
        if predicted[b] + censoring_sigmas * math.sqrt(variance[b]) > max_range:
            near_max_range += 1
            continue
        kept += 1
        innovation = readings[b] - predicted[b]
        if innovation * innovation <= gate * variance[b]:
            passed[b] = True
            used += 1
    unusable = readings.shape[0] - kept - near_max_range - straddling
    return unusable, near_max_range, straddling, kept - used, used


@numba.njit(cache=True, nogil=True)
def linearised_moments(
    expected: np.ndarray, H: np.ndarray, P: np.ndarray, noise: np.ndarray, surface: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per-beam innovation variance ``H_b P H_b^T + R_b`` (B,) and beams seeing another surface at a probe (B,).

    Parameters
    ----------
    expected : float array, shape (B,)
        Expected ranges at the mean (``inf`` beyond max range: never discontinuous).
    H : float array, shape (B, n)
    P : float array, shape (n, n)
    noise : float array, shape (B,)
    surface : int array, shape (M, B)
        Surface each beam hits at each probe, the mean first.
    """
    beams, n = H.shape
    variance = np.empty(beams)
    discontinuous = np.zeros(beams, dtype=np.bool_)
    for b in range(beams):
        total = 0.0
        for i in range(n):
            row = 0.0
            for j in range(n):
                row += P[i, j] * H[b, j]
            total += H[b, i] * row
        variance[b] = total + noise[b]
        if math.isfinite(expected[b]):
            for m in range(1, surface.shape[0]):
                if surface[m, b] != surface[0, b]:
                    discontinuous[b] = True
                    break
    return variance, discontinuous


@numba.njit(cache=True, nogil=True)
def kept_beams(
    passed: np.ndarray, readings: np.ndarray, expected: np.ndarray, H: np.ndarray, noise: np.ndarray
) -> np.ndarray:
    """``readings[passed]``, ``expected[passed]``, ``H[passed]`` and ``diag(noise[passed])``, packed in one array.

    One array, not four: numba boxes each array it returns for about as long
    as the rest of this call takes. :func:`unpack_kept_beams` takes them apart.

    Parameters
    ----------
    passed : bool array, shape (B,)
    readings, expected, noise : float arrays, shape (B,)
    H : float array, shape (B, n)

    Returns
    -------
    float array, shape (K (2 + n + K),)
        ``z`` (K,), ``h`` (K,), ``H_kept`` (K, n) and ``R`` (K, K), each C-ordered,
        one after the other; ``K`` is the number of beams passed.
    """
    beams, n = H.shape
    count = 0
    for b in range(beams):
        count += passed[b]
    packed = np.zeros(count * (2 + n + count))
    start_H, start_R = 2 * count, (2 + n) * count
    k = 0
    for b in range(beams):
        if passed[b]:
            packed[k] = readings[b]
            packed[count + k] = expected[b]
            for i in range(n):
                packed[start_H + k * n + i] = H[b, i]
            packed[start_R + k * count + k] = noise[b]
            k += 1
    return packed


def unpack_kept_beams(packed: np.ndarray, count: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``z`` (K,), ``h`` (K,), ``H`` (K, n) and ``R`` (K, K) from :func:`kept_beams`' packed array, as views.

    Parameters
    ----------
    packed : float array, shape (K (2 + n + K),)
    count : int
        ``K``, the number of beams kept.
    n : int
        The state dimension.
    """
    start_H, start_R = 2 * count, (2 + n) * count
    return (
        packed[:count],
        packed[count:start_H],
        packed[start_H:start_R].reshape(count, n),
        packed[start_R:].reshape(count, count),
    )


@numba.njit(cache=True, nogil=True)
def select_linearised_beams(
    expected: np.ndarray,
    H: np.ndarray,
    P: np.ndarray,
    noise: np.ndarray,
    surface: np.ndarray,
    readings: np.ndarray,
    max_range: float,
    censoring_sigmas: float,
    gate: float,
    passed: np.ndarray,
) -> tuple[tuple[int, int, int, int, int], np.ndarray]:
    """The EKF's beam selection: :func:`linearised_moments`, then :func:`select_beams`, then :func:`kept_beams`.

    Parameters are those of the three (``expected`` is the prediction);
    ``passed`` (B,), bool, receives the beams the update uses (an output
    buffer, as in :func:`select_beams`: the iterated and invariant EKFs read
    which beams were kept).

    Returns
    -------
    counts : tuple of int
        In :data:`COUNT_NAMES` order (the last, ``K``, is the number of beams used).
    packed : float array
        Readings, predictions, Jacobian rows and noise covariance of the ``K``
        beams the update uses (:func:`unpack_kept_beams`).
    """
    variance, discontinuous = linearised_moments(expected, H, P, noise, surface)
    counts = select_beams(expected, variance, discontinuous, readings, max_range, censoring_sigmas, gate, passed)
    return counts, kept_beams(passed, readings, expected, H, noise)


@numba.njit(cache=True, nogil=True)
def lower_cholesky(A: np.ndarray) -> tuple[np.ndarray, bool]:
    """Lower ``L`` with ``L L^T = A`` (only the lower triangle is read) and whether ``A`` factorised.

    The textbook column-by-column factorisation LAPACK's unblocked ``potf2``
    performs; it fails on a pivot that is not positive or not finite, as
    LAPACK does.
    """
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        pivot = A[j, j]
        for k in range(j):
            pivot -= L[j, k] * L[j, k]
        if not pivot > 0.0 or not math.isfinite(pivot):
            return L, False
        L[j, j] = math.sqrt(pivot)
        for i in range(j + 1, n):
            value = A[i, j]
            for k in range(j):
                value -= L[i, k] * L[j, k]
            L[i, j] = value / L[j, j]
    return L, True


@numba.njit(cache=True, nogil=True)
def probe_points(
    mean: np.ndarray, P: np.ndarray, scale: float, out: np.ndarray | None = None
) -> tuple[np.ndarray, bool]:
    """``mean``, then ``mean + scale L_k`` and ``mean - scale L_k`` for each column ``L_k`` of ``P``'s Cholesky factor.

    Returns the (2n + 1, n) points (written into ``out`` if given: a new array
    costs numba's boxing, about as much as the rest of the call) and whether ``P`` factorised
    (if not, the points are not filled).
    """
    n = mean.shape[0]
    points = np.empty((2 * n + 1, n)) if out is None else out
    L, ok = lower_cholesky(P)
    if not ok:
        return points, False
    for i in range(n):
        points[0, i] = mean[i] + 0.0
        for k in range(n):
            points[1 + k, i] = mean[i] + L[i, k] * scale
            points[1 + n + k, i] = mean[i] + -(L[i, k] * scale)
    return points, True


@numba.njit(cache=True, nogil=True)
def check_belief(
    mean: np.ndarray,
    cov: np.ndarray,
    wall_bounds: np.ndarray,
    cylinders: np.ndarray,
    inactive_distance: float,
    cylinder_reach: float,
    out: np.ndarray | None = None,
) -> tuple[bool, np.ndarray, bool, bool]:
    """What the end of every step needs to know about ``N(mean, cov)``.

    Parameters
    ----------
    mean : float array, shape (n,), n >= 2 (position first)
    cov : float array, shape (n, n)
    wall_bounds : float array, shape (4,)
        Bounds of the east, west, north and south half-planes ``x <= b0``,
        ``-x <= b1``, ``y <= b2``, ``-y <= b3`` (robot radius included).
    cylinders : float array, shape (C, 3)
        ``x, y, clearance`` (radius plus robot radius) per cylinder.
    inactive_distance, cylinder_reach : float
        Standard deviations beyond which a wall, and within which a cylinder,
        counts (see :mod:`filter_zoo.estimators.gaussian.truncation`).
    out : float array, shape (n, n), optional
        Where to write the symmetrised covariance (``cov`` itself is allowed:
        each pair is read before it is written); a new array if not given.
        A new array costs numba's boxing, about as much as the check itself.

    Returns
    -------
    finite : bool
        Every entry of ``mean`` and ``cov`` is finite (if not, nothing else is
        computed and nothing is written).
    symmetric : float array, shape (n, n)
        ``(cov + cov^T) / 2`` (``out`` if given).
    factorisable : bool
        Whether ``symmetric`` has a Cholesky factor.
    inactive : bool
        Whether no wall or cylinder constraint would change the belief (the
        mean strictly inside, every boundary far in standard deviations);
        ``False`` also when unsure (the mean exactly on a cylinder's centre).
    """
    n = mean.shape[0]
    symmetric = np.empty((n, n)) if out is None else out
    for i in range(n):
        if not math.isfinite(mean[i]):
            return False, symmetric, False, False
        for j in range(n):
            if not math.isfinite(cov[i, j]):
                return False, symmetric, False, False
    for i in range(n):
        for j in range(i, n):
            # Both entries from one sum (addition commutes), so out may be cov.
            value = 0.5 * (cov[i, j] + cov[j, i])
            symmetric[i, j] = value
            symmetric[j, i] = value
    _, factorisable = lower_cholesky(symmetric)
    inactive = True
    for wall in range(4):
        axis = wall // 2
        position = mean[axis] if wall % 2 == 0 else -mean[axis]
        gap = wall_bounds[wall] - position
        spread_squared = symmetric[axis, axis]
        if spread_squared <= 0.0:
            inactive = inactive and gap >= 0.0
        else:
            inactive = inactive and gap / math.sqrt(spread_squared) > inactive_distance
    for c in range(cylinders.shape[0]):
        offset_x, offset_y = mean[0] - cylinders[c, 0], mean[1] - cylinders[c, 1]
        gap = math.hypot(offset_x, offset_y)
        if not gap > 0.0:
            return True, symmetric, factorisable, False
        outward_x, outward_y = offset_x / gap, offset_y / gap
        spread_squared = (
            outward_x * outward_x * symmetric[0, 0]
            + 2.0 * outward_x * outward_y * symmetric[0, 1]
            + outward_y * outward_y * symmetric[1, 1]
        )
        spread = math.sqrt(max(spread_squared, 0.0))
        clearance = cylinders[c, 2]
        if gap < clearance or gap - cylinder_reach * spread < clearance:
            inactive = False
    return True, symmetric, factorisable, inactive


#: Tail probability below which an update's move of the mean is implausible under the filter's own
#: prediction: for a 2-D Gaussian the squared Mahalanobis distance exceeds ``-2 ln p`` with probability ``p``.
JUMP_TAIL = 1e-6
JUMP_GATE = -2.0 * math.log(JUMP_TAIL)


class BeliefWatch:
    """Says when a Gaussian belief leaves the map or jumps further than its own motion model allows.

    A Kalman filter on real data can lose the robot: a wrong association pulls
    its mean through a wall, and nothing in its algebra notices. After every
    step, predict or update (:meth:`accept`), the watch counts, in the
    filter's ``counters``:

    * ``off_free_space``: the mean is inside the map's extent but not in its
      free space (in a wall, in unknown space);
    * ``left_map``: the mean is outside the map's extent. Beyond one map size
      outside it (:meth:`accept` returns ``False``) the step is undone, so a
      lost filter stays at its last belief near the map instead of running
      off to 1e21 m;
    * ``implausible_jumps``: an update moved the mean by more than the
      prediction allows: the squared Mahalanobis distance of the position's move
      under the predicted position covariance exceeds :data:`JUMP_GATE` (a
      Kalman correction has covariance ``P- - P+ <= P-``, so this happens with
      probability below :data:`JUMP_TAIL` when the filter's model holds).

    Parameters
    ----------
    world_map
        Any map with ``bounds`` and ``is_valid``.
    """

    COUNTERS = ("off_free_space", "left_map", "implausible_jumps")

    def __init__(self, world_map: object) -> None:
        self._map = world_map
        x_min, x_max, y_min, y_max = (float(v) for v in world_map.bounds)  # type: ignore[attr-defined]
        self._bounds = (x_min, x_max, y_min, y_max)
        self._reach = max(x_max - x_min, y_max - y_min)
        self._before: tuple[np.ndarray, np.ndarray] | None = None

    def before_update(self, mean: np.ndarray, cov: np.ndarray) -> None:
        """Remember the predicted belief an update starts from."""
        self._before = (np.array(mean[:2], dtype=float), np.array(cov[:2, :2], dtype=float))

    def accept(self, mean: np.ndarray, cov: np.ndarray, counters: dict) -> bool:
        """Count what the belief after a step shows; ``False``: the step must be undone (far outside the map)."""
        before, self._before = self._before, None
        x, y = float(mean[0]), float(mean[1])
        if before is not None and math.isfinite(x) and math.isfinite(y):
            move = np.array([x, y]) - before[0]
            try:
                distance = float(move @ np.linalg.solve(before[1], move))
            except np.linalg.LinAlgError:
                distance = math.inf
            if distance > JUMP_GATE:
                counters["implausible_jumps"] += 1
        x_min, x_max, y_min, y_max = self._bounds
        if not (x_min <= x <= x_max and y_min <= y <= y_max):
            counters["left_map"] += 1
            reach = self._reach
            return x_min - reach <= x <= x_max + reach and y_min - reach <= y <= y_max + reach
        if not self._map.is_valid(np.array([[x, y, float(mean[2])]]))[0]:  # type: ignore[attr-defined]
            counters["off_free_space"] += 1
        return True
