"""Small-matrix linear algebra for the Gaussian filters: a direct LAPACK Cholesky and covariance repair."""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from filter_zoo.estimators.statistics import nearest_positive_definite, symmetrise

#: Smallest eigenvalue (relative to the mean variance) a repaired covariance keeps.
RELATIVE_JITTER = 1e-9
#: Absolute floor of the repair jitter (m^2 / rad^2).
ABSOLUTE_JITTER = 1e-12


def cholesky_factor(cov: np.ndarray, lower: bool = True) -> np.ndarray:
    """Cholesky factor of a small positive definite matrix: ``L`` with ``L L^T = cov`` (or upper ``U^T U``).

    Calls LAPACK's ``potrf`` directly: on a 3x3 covariance,
    ``numpy.linalg.cholesky`` and ``scipy.linalg.cholesky`` spend about 3 us
    validating and dispatching around a 0.2 us factorisation, and the filters
    factorise several times per step. Like numpy, only the ``lower`` (or
    upper) triangle is read.

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``cov`` is not positive definite or that triangle is not finite.
    """
    factor, info = lapack.dpotrf(np.asarray(cov, dtype=float), lower=lower, clean=True)
    # OpenBLAS's potrf reports success on NaN input; a non-finite entry of the
    # triangle always reaches the factor's (positive) diagonal, so its sum tells.
    if info != 0 or not math.isfinite(factor.trace()):
        raise np.linalg.LinAlgError(f"matrix is not finite and positive definite (LAPACK potrf info = {info})")
    return factor


def upper_cholesky(A: np.ndarray) -> np.ndarray:
    """Upper triangular ``U`` with ``U^T U = A``: what ``scipy.linalg.cholesky(A)``, filterpy's choice, returns.

    :func:`cholesky_factor` with ``lower=False``, for filterpy's sigma-point
    functions that take a square-root function or call scipy's by name.
    """
    return cholesky_factor(A, lower=False)


def repair_covariance(cov: np.ndarray) -> tuple[np.ndarray, bool]:
    """Symmetrise ``cov``; if Cholesky fails, lift it to positive definite.

    Returns
    -------
    cov : numpy.ndarray, shape (n, n)
    repaired : bool
        Whether the jitter fallback was needed.
    """
    cov = symmetrise(cov)
    try:
        cholesky_factor(cov)
        return cov, False
    except np.linalg.LinAlgError:
        floor = max(ABSOLUTE_JITTER, RELATIVE_JITTER * float(np.abs(np.trace(cov))) / len(cov))
        return nearest_positive_definite(cov, floor=floor), True
