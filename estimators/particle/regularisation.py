"""Keeping a particle set diverse: kernel regularisation and tempered (progressive) weighting.

Two things make a particle filter's reported covariance too small, and both
are measured in the README (``tracking``, "Consistent particle filters"):

* **Impoverishment after resampling.** Resampling copies particles; only
  the motion noise of the next steps spreads the copies again, and where it
  is small against the posterior (the heading, here) the set keeps fewer
  distinct values than it has particles. The regularised particle filter
  (Musso, Oudjane and Le Gland, "Improving regularised particle filters",
  in Doucet, de Freitas and Gordon (eds.), *Sequential Monte Carlo Methods in
  Practice*, 2001, ch. 12) draws the resampled set from a kernel density of
  the weighted set instead of from its atoms: each copy moves by a Gaussian
  kernel of covariance ``h^2 S`` with ``S`` the weighted set's covariance
  and the bandwidth optimal for a Gaussian density,
  ``h = (4 / (N (d + 2)))^(1 / (d + 4))`` (:func:`kernel_bandwidth`; 0.33 for
  2000 particles in 3 dimensions). Each copy is first pulled towards the
  mean by ``a = sqrt(1 - h^2)`` (Liu and West 2001, "Combined parameter and
  state estimation in simulation-based filtering"), so the kernel keeps the
  set's mean and covariance instead of inflating the covariance by ``1 + h^2``
  (:func:`regularise`). One Gaussian kernel for the whole set suits a
  unimodal belief; the filters regularise only while the belief is narrow.
* **Collapse on one sharp scan.** When a scan is much sharper than the
  predicted belief in some direction (a beam grazing a cylinder's edge
  reads the cylinder, and only the particles on that side of the edge
  explain it), a handful of particles take all the weight and resampling
  copies them. Progressive correction (Oudjane and Musso 2000; Musso et al.
  2001, section 12.4) applies the likelihood in stages ``p(z | x)^beta_i``
  with ``sum beta_i = 1``, each ``beta_i`` the largest that keeps the
  effective sample size at a target (:func:`tempering_exponent`, as in
  adaptive tempering of SMC samplers), resampling and regularising between
  stages so that particles move into the region the scan allows. The last
  stage applies what is left, so the whole likelihood is applied, as in one
  step.

:func:`kernel_bandwidth`, :func:`weighted_moments`, :func:`regularise` and
:func:`tempering_exponent` are plain functions of arrays, for any particle filter;
:class:`~filter_zoo.estimators.particle.base.RegularisedParticleEstimator`
is the base class that applies them.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba
import numpy as np


def kernel_bandwidth(count: int, dimension: int = 3) -> float:
    """The Gaussian kernel's optimal bandwidth ``(4 / (N (d + 2)))^(1 / (d + 4))`` for ``N`` particles.

    Optimal (least mean integrated square error) when the density is
    Gaussian with the kernel's covariance (Musso et al. 2001, eq. 12.6);
    multiplies the square root of the set's covariance.
    """
    if count < 1 or dimension < 1:
        raise ValueError(f"count and dimension must be >= 1, got {count!r} and {dimension!r}")
    return float((4.0 / (count * (dimension + 2))) ** (1.0 / (dimension + 4)))


@numba.njit(cache=True, nogil=True, inline="always")
def _wrap(angle: float) -> float:
    # wrap_angle's formula, pi - ((pi - a) mod 2 pi), for one angle.
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


@numba.njit(cache=True, nogil=True)
def weighted_moments(poses: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean (3,) and covariance (3, 3) of weighted poses (N, 3), the heading circular; compiled, two passes.

    The moments of :func:`~filter_zoo.estimators.statistics.weighted_pose_moments`
    (the same formulas, equal to rounding), without its temporaries: the
    kernel needs them at every resampling.
    """
    total = 0.0
    sine = cosine = 0.0
    mean = np.zeros(3)
    for i in range(poses.shape[0]):
        w = weights[i]
        total += w
        mean[0] += w * poses[i, 0]
        mean[1] += w * poses[i, 1]
        sine += w * math.sin(poses[i, 2])
        cosine += w * math.cos(poses[i, 2])
    mean[0] /= total
    mean[1] /= total
    mean[2] = _wrap(math.atan2(sine, cosine))
    cov = np.zeros((3, 3))
    residual = np.empty(3)
    for i in range(poses.shape[0]):
        w = weights[i] / total
        residual[0] = poses[i, 0] - mean[0]
        residual[1] = poses[i, 1] - mean[1]
        residual[2] = _wrap(poses[i, 2] - mean[2])
        for j in range(3):
            for k in range(j + 1):
                cov[j, k] += w * residual[j] * residual[k]
    for j in range(3):
        for k in range(j):
            cov[k, j] = cov[j, k]
    return mean, cov


@numba.njit(cache=True, nogil=True)
def _cholesky3(cov: np.ndarray) -> np.ndarray:
    # Lower Cholesky factor of a 3x3 covariance; a tiny diagonal (1e-18) keeps a degenerate one (copies of
    # one pose) factorisable, and a direction with no spread left gets none.
    factor = np.zeros((3, 3))
    for j in range(3):
        diagonal = cov[j, j] + 1e-18
        for k in range(j):
            diagonal -= factor[j, k] * factor[j, k]
        factor[j, j] = math.sqrt(max(diagonal, 0.0))
        for i in range(j + 1, 3):
            value = cov[i, j]
            for k in range(j):
                value -= factor[i, k] * factor[j, k]
            factor[i, j] = value / factor[j, j] if factor[j, j] > 0.0 else 0.0
    return factor


@numba.njit(cache=True, nogil=True)
def _move(poses: np.ndarray, mean: np.ndarray, cov: np.ndarray, normals: np.ndarray, bandwidth: float) -> np.ndarray:
    # m + a wrap(x - m) + h L e, headings wrapped, one pass.
    factor = _cholesky3(cov)
    shrink = math.sqrt(1.0 - bandwidth * bandwidth)
    moved = np.empty_like(poses)
    residual = np.empty(3)
    for i in range(poses.shape[0]):
        residual[0] = poses[i, 0] - mean[0]
        residual[1] = poses[i, 1] - mean[1]
        residual[2] = _wrap(poses[i, 2] - mean[2])
        for j in range(3):
            kick = 0.0
            for k in range(j + 1):
                kick += factor[j, k] * normals[i, k]
            moved[i, j] = mean[j] + shrink * residual[j] + bandwidth * kick
        moved[i, 2] = _wrap(moved[i, 2])
    return moved


def regularise(
    poses: np.ndarray,
    mean: np.ndarray,
    cov: np.ndarray,
    rng: np.random.Generator,
    bandwidth: float,
    is_valid: Callable[[np.ndarray], np.ndarray] | None = None,
) -> np.ndarray:
    """Move equally weighted ``poses`` by a shrunk Gaussian kernel that keeps their mean and covariance.

    ``x <- m + a (x - m) + h L e`` with ``a = sqrt(1 - h^2)``, ``L L^T = cov``
    and ``e`` standard normal (one ``rng.standard_normal((N, 3))`` draw): if
    ``poses`` have mean ``m`` and covariance ``cov`` (a resampled set, in
    expectation), so do the moved ones. Compiled, one pass.

    Parameters
    ----------
    poses : numpy.ndarray, shape (N, 3)
        The resampled set (not modified).
    mean, cov : numpy.ndarray, shapes (3,), (3, 3)
        Mean and covariance of the weighted set it was drawn from (heading
        circular; :func:`weighted_moments`).
    rng : numpy.random.Generator
    bandwidth : float
        ``h`` in [0, 1) (:func:`kernel_bandwidth`).
    is_valid : callable, optional
        ``is_valid(poses) -> bool (N,)``: a particle whose moved pose is not
        valid keeps its pose (the kernel must not put particles inside
        obstacles).

    Returns
    -------
    numpy.ndarray, shape (N, 3)
        New poses, headings wrapped to (-pi, pi].
    """
    if not 0.0 <= bandwidth < 1.0:
        raise ValueError(f"bandwidth must be in [0, 1), got {bandwidth!r}")
    poses = np.ascontiguousarray(poses, dtype=float)
    normals = rng.standard_normal(poses.shape)
    moved = _move(poses, np.asarray(mean, dtype=float), np.asarray(cov, dtype=float), normals, float(bandwidth))
    if is_valid is not None:
        keep = ~is_valid(moved)
        moved[keep] = poses[keep]
    return moved


@numba.njit(cache=True, nogil=True)
def position_spread(poses: np.ndarray, weights: np.ndarray) -> float:
    """``sqrt(var x + var y)`` (m) of weighted poses (N, 3) with normalised weights (N,).

    The position block of :func:`~filter_zoo.estimators.statistics.weighted_pose_moments`
    without the circular heading moments; compiled, two passes over the
    particles and no temporaries (it runs up to twice per update).
    """
    mean_x = mean_y = 0.0
    for i in range(poses.shape[0]):
        mean_x += weights[i] * poses[i, 0]
        mean_y += weights[i] * poses[i, 1]
    spread = 0.0
    for i in range(poses.shape[0]):
        dx, dy = poses[i, 0] - mean_x, poses[i, 1] - mean_y
        spread += weights[i] * (dx * dx + dy * dy)
    return math.sqrt(max(spread, 0.0))


def effective_size(log_weights: np.ndarray, log_likelihood: np.ndarray, beta: float = 1.0) -> float:
    """Kish's effective sample size of the weights ``w * L**beta`` from log-weights and log-likelihoods (N,).

    0 when no particle keeps a positive weight; ``-inf`` log-likelihoods
    (poses off the map) stay ``-inf`` at every ``beta``.
    """
    with np.errstate(invalid="ignore"):
        combined = log_weights + beta * log_likelihood
    combined = np.where(np.isnan(combined), -np.inf, combined)
    peak = combined.max()
    if not math.isfinite(peak):
        return 0.0
    weights = np.exp(combined - peak)
    return float(weights.sum() ** 2 / np.einsum("i,i->", weights, weights))


def tempering_exponent(
    log_weights: np.ndarray, log_likelihood: np.ndarray, target_ess: float, halvings: int = 40
) -> float:
    """Largest ``beta`` in (0, 1] whose weights ``w * L**beta`` keep an effective sample size >= ``target_ess``.

    Bisection (``halvings`` halvings, so to within ``2**-halvings``, from
    below) on ``beta``; 1 when the full likelihood already keeps the target.
    ``-inf`` log-likelihoods (poses off the map) stay ``-inf`` at every ``beta``.
    """
    if effective_size(log_weights, log_likelihood, 1.0) >= target_ess:
        return 1.0
    low, high = 0.0, 1.0
    for _ in range(halvings):
        middle = 0.5 * (low + high)
        if effective_size(log_weights, log_likelihood, middle) >= target_ess:
            low = middle
        else:
            high = middle
    return max(low, np.finfo(float).tiny)
