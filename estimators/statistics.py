"""Moments of pose distributions, with the heading treated as an angle."""

from __future__ import annotations

import numpy as np

from filter_zoo.world.kinematics import wrap_angle


def circular_mean(angles: np.ndarray, weights: np.ndarray | None = None, axis: int = 0) -> np.ndarray:
    """Weighted circular mean ``atan2(sum w sin, sum w cos)`` in (-pi, pi]."""
    angles = np.asarray(angles, dtype=float)
    if weights is None:
        s = np.sin(angles).sum(axis=axis)
        c = np.cos(angles).sum(axis=axis)
    else:
        s = np.tensordot(weights, np.sin(angles), axes=([0], [axis]))
        c = np.tensordot(weights, np.cos(angles), axes=([0], [axis]))
    return wrap_angle(np.arctan2(s, c))


def weighted_pose_moments(poses: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean and covariance of poses with a circular heading.

    Parameters
    ----------
    poses : numpy.ndarray, shape (N, 3)
    weights : numpy.ndarray, shape (N,)
        Non-negative, normalised to sum to one.

    Returns
    -------
    mean : numpy.ndarray, shape (3,)
        Heading is the circular mean.
    cov : numpy.ndarray, shape (3, 3)
        Weighted covariance with heading residuals wrapped to (-pi, pi];
        symmetric by construction.
    """
    mean = np.empty(3)
    mean[:2] = weights @ poses[:, :2]
    mean[2] = circular_mean(poses[:, 2], weights)
    residual = poses - mean
    residual[:, 2] = wrap_angle(residual[:, 2])
    cov = (residual * weights[:, None]).T @ residual
    return mean, symmetrise(cov)


def symmetrise(cov: np.ndarray) -> np.ndarray:
    """``(P + P^T) / 2``: removes the asymmetry round-off leaves behind."""
    return 0.5 * (cov + cov.T)


def nearest_positive_definite(cov: np.ndarray, floor: float = 1e-12) -> np.ndarray:
    """Symmetrise and lift eigenvalues to at least ``floor`` (Higham-style repair of a covariance)."""
    cov = symmetrise(np.asarray(cov, dtype=float))
    values, vectors = np.linalg.eigh(cov)
    if values.min() >= floor:
        return cov
    values = np.maximum(values, floor)
    return symmetrise((vectors * values) @ vectors.T)


def nees_band(runs: int, dof: int = 3, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided ``confidence`` band of the run-averaged NEES of a consistent filter.

    Over ``runs`` independent runs, ``runs`` times the run-averaged NEES is
    chi-square with ``runs * dof`` degrees of freedom (Bar-Shalom, Li and
    Kirubarajan, 5.4.2), so the band is
    ``chi2.ppf((1 -+ confidence) / 2, runs * dof) / runs``.

    Returns
    -------
    (low, high) : tuple of float
    """
    from scipy import stats

    low, high = stats.chi2.ppf([(1 - confidence) / 2, (1 + confidence) / 2], df=runs * dof) / runs
    return float(low), float(high)
