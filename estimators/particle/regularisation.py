"""Kernel regularisation of a resampled particle set.

Reference: C. Musso, N. Oudjane and F. Le Gland, "Improving regularised
particle filters", in A. Doucet, N. de Freitas and N. Gordon (eds.),
*Sequential Monte Carlo Methods in Practice*, Springer 2001, chapter 12;
B. W. Silverman, *Density Estimation for Statistics and Data Analysis*, 1986.

Resampling copies particles, so after a few sharp scans a particle set holds
a handful of distinct poses: sample impoverishment, which leaves a particle
filter over-confident (its covariance shrinks faster than its error). The
regularised particle filter instead resamples from a kernel density
estimate of the weighted set: each resampled particle is moved by

    x_i <- x_i + h D eps_i,     D D^T = S,   eps_i ~ K,

with ``S`` the weighted covariance of the set *before* resampling (heading
residuals wrapped), ``K`` a unit kernel and ``h`` its bandwidth. For a
Gaussian underlying density the bandwidth that minimises the mean integrated
squared error of the estimate is (Musso et al.; Silverman, section 4.2) with
``N`` particles in ``n`` dimensions:

* Epanechnikov kernel ``K(x) = (n + 2) / (2 c_n) (1 - |x|^2)`` on the unit
  ball (``c_n`` its volume), the optimal kernel:
  ``h_opt = A N^(-1 / (n + 4))``, ``A = (8 (n + 4) (2 sqrt(pi))^n / c_n)^(1 / (n + 4))``;
* Gaussian kernel: ``h_opt = (4 / (N (n + 2)))^(1 / (n + 4))``.

A draw from the Epanechnikov kernel is a direction uniform on the sphere
times a radius ``sqrt(B)``, ``B ~ Beta(n / 2, 2)`` (the radius density
``r^(n-1) (1 - r^2)``).

:func:`optimal_bandwidth`, :func:`kernel_draws` and :func:`regularise` are
written for any particle filter here; ``rpf``
(:mod:`filter_zoo.estimators.particle.rpf`) applies them after each
resampling.
"""

from __future__ import annotations

import math

import numpy as np

from filter_zoo.world.kinematics import wrap_angle

#: The kernels :func:`kernel_draws` draws from.
KERNELS = ("epanechnikov", "gaussian")


def unit_ball_volume(dimension: int) -> float:
    """Volume ``c_n = pi^(n/2) / Gamma(n/2 + 1)`` of the unit ball in ``dimension`` dimensions."""
    return math.pi ** (dimension / 2) / math.gamma(dimension / 2 + 1)


def _require_kernel(kernel: str) -> None:
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be one of {list(KERNELS)}, got {kernel!r}")


def optimal_bandwidth(count: int, dimension: int = 3, kernel: str = "epanechnikov") -> float:
    """Musso, Oudjane and Le Gland's optimal bandwidth ``h_opt`` for ``count`` particles (module docstring).

    Raises
    ------
    ValueError
        ``count`` or ``dimension`` below 1, or an unknown kernel.
    """
    _require_kernel(kernel)
    if isinstance(count, bool) or int(count) != count or count < 1:
        raise ValueError(f"count must be an integer >= 1, got {count!r}")
    if isinstance(dimension, bool) or int(dimension) != dimension or dimension < 1:
        raise ValueError(f"dimension must be an integer >= 1, got {dimension!r}")
    n = int(dimension)
    if kernel == "gaussian":
        return (4.0 / (count * (n + 2))) ** (1.0 / (n + 4))
    constant = (8.0 * (n + 4) * (2.0 * math.sqrt(math.pi)) ** n / unit_ball_volume(n)) ** (1.0 / (n + 4))
    return constant * count ** (-1.0 / (n + 4))


def kernel_draws(count: int, dimension: int, kernel: str, rng: np.random.Generator) -> np.ndarray:
    """``count`` independent draws (count, dimension) from the unit ``kernel``.

    Gaussian: standard normals. Epanechnikov: a uniform direction (normalised
    standard normals) times ``sqrt(Beta(n / 2, 2))``.
    """
    _require_kernel(kernel)
    normals = rng.standard_normal((count, dimension))
    if kernel == "gaussian":
        return normals
    radii = np.sqrt(rng.beta(dimension / 2.0, 2.0, size=count))
    lengths = np.linalg.norm(normals, axis=1)
    # A zero-length normal vector has probability zero; guard the division all the same.
    lengths[lengths == 0.0] = 1.0
    return normals * (radii / lengths)[:, None]


def covariance_factor(cov: np.ndarray) -> np.ndarray:
    """A square root ``D`` (3, 3) with ``D D^T = cov``: Cholesky, or the eigenvalue root of a singular ``cov``."""
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
        return vectors * np.sqrt(np.clip(values, 0.0, None))


def regularise(
    poses: np.ndarray, cov: np.ndarray, bandwidth: float, rng: np.random.Generator, kernel: str = "epanechnikov"
) -> np.ndarray:
    """Resampled poses (N, 3) moved by ``bandwidth D eps_i`` (``D D^T = cov``, ``eps_i`` from ``kernel``); new array.

    Parameters
    ----------
    poses : numpy.ndarray, shape (N, 3)
        The resampled set (equal weights).
    cov : numpy.ndarray, shape (3, 3)
        The weighted covariance of the set before resampling.
    bandwidth : float
        ``h``, e.g. :func:`optimal_bandwidth` of ``N``.
    rng : numpy.random.Generator
    kernel : {"epanechnikov", "gaussian"}

    Returns
    -------
    numpy.ndarray, shape (N, 3)
        Headings wrapped to (-pi, pi].
    """
    draws = kernel_draws(len(poses), poses.shape[1], kernel, rng)
    moved = poses + bandwidth * draws @ covariance_factor(np.asarray(cov, dtype=float)).T
    moved[:, 2] = wrap_angle(moved[:, 2])
    return moved
