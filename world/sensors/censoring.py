"""Fisher information of a range reading as a rangefinder reports it: censored at 0 and at max range.

A rangefinder does not report the noisy range ``z = r + noise`` itself: a
reading below 0 is reported as 0 and one beyond ``max_range`` as no return
(``inf``, :meth:`~filter_zoo.world.sensors.rangefinder.Rangefinder.measure`).
Each of the three outcomes says something about the true range ``r``: a
reading ``z`` in ``[0, max_range]`` through its density, "no return" through
its probability ``P_hi(r) = P(z > max_range)`` and "0" through ``P_lo(r) =
P(z < 0)``. By the chain rule of Fisher information the reading's information
about ``r`` is::

    i(r) = integral_0^max_range (d/dr log p(z | r))^2 p(z | r) dz + P_hi'(r)^2 / P_hi(r) + P_lo'(r)^2 / P_lo(r)

(the censored terms are the Bernoulli information ``P'^2 / (P (1 - P))`` of
"returned or not" plus the share ``1 - P`` of the returned reading's own,
written as one sum). Far inside the range it is the noise's plain
information; it falls to 0 as ``r`` passes beyond ``max_range``, where almost
every reading is "no return" whatever ``r`` is.

For a location family ``p(z | r) = f((z - r) / s) / s`` with
``a = (max_range - r) / s`` and ``b = -r / s``:

* Gaussian: ``s^2 i = Phi(a) - a phi(a) - Phi(b) + b phi(b) + phi(a)^2 / Q(a) + phi(b)^2 / Phi(b)``
  (the Tobit model's information, ``Q = 1 - Phi``), :func:`gaussian_censored_information`;
* Student-t with ``nu`` degrees of freedom: the score is ``psi(t) / s`` with
  ``psi(t) = (nu + 1) t / (nu + t^2)``, and ``psi^2 f`` is a difference of two
  Student-t kernels (``nu + 2`` and ``nu + 4`` degrees of freedom), so the
  integral is a difference of their distribution functions,
  :func:`student_t_censored_information`;
* any other density: :func:`numerical_censored_information`, quadrature of
  the score's square from the noise's ``logpdf`` alone (:func:`information_table`),
  tabulated once per noise and range and interpolated.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy import special, stats

#: Spacing of the numerical table in ``r``, in units of the noise's scale.
TABLE_STEP = 0.1
#: How far past ``max_range`` the numerical table reaches (in scales); beyond it the information is taken as 0.
TABLE_REACH = 100.0

LogDensity = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _standardised(expected: np.ndarray, max_range: float, scale: float) -> tuple[np.ndarray, np.ndarray]:
    r = np.asarray(expected, dtype=float)
    return (max_range - r) / scale, -r / scale


def _ratio_of_square(log_numerator: np.ndarray, log_denominator: np.ndarray) -> np.ndarray:
    """``exp(2 log_numerator - log_denominator)``, 0 where both vanish (no mass and no slope)."""
    with np.errstate(invalid="ignore", over="ignore"):
        value = np.exp(2.0 * log_numerator - log_denominator)
    return np.where(np.isneginf(log_numerator), 0.0, value)


def gaussian_censored_information(expected: np.ndarray, max_range: float, sigma: float) -> np.ndarray:
    """``i(r)`` (1/m^2) of a Gaussian reading censored at 0 and ``max_range``; shape of ``expected``.

    An ``inf`` expected range (nothing within any range) gives 0.
    """
    a, b = _standardised(expected, max_range, sigma)
    with np.errstate(invalid="ignore"):
        inner = special.ndtr(a) - a * stats.norm.pdf(a) - special.ndtr(b) + b * stats.norm.pdf(b)
    log_density_a, log_density_b = stats.norm.logpdf(a), stats.norm.logpdf(b)
    censored = _ratio_of_square(log_density_a, special.log_ndtr(-a)) + _ratio_of_square(
        log_density_b, special.log_ndtr(b)
    )
    return np.where(np.isfinite(a), np.nan_to_num(inner) + censored, 0.0) / sigma**2


def _t_kernel_integral(upper: np.ndarray, lower: np.ndarray, dof: float, kernel_dof: float) -> np.ndarray:
    # integral_lower^upper (1 + t^2 / dof)^(-(kernel_dof + 1) / 2) dt: t = u sqrt(dof / kernel_dof) turns the
    # integrand into the Student-t kernel of kernel_dof degrees of freedom.
    stretch = math.sqrt(kernel_dof / dof)
    normaliser = math.exp(
        special.gammaln((kernel_dof + 1) / 2) - special.gammaln(kernel_dof / 2) - 0.5 * math.log(kernel_dof * math.pi)
    )
    mass = stats.t.cdf(upper * stretch, kernel_dof) - stats.t.cdf(lower * stretch, kernel_dof)
    return mass / (stretch * normaliser)


def student_t_censored_information(expected: np.ndarray, max_range: float, sigma: float, dof: float) -> np.ndarray:
    """``i(r)`` (1/m^2) of a scaled Student-t reading censored at 0 and ``max_range``; shape of ``expected``.

    ``psi(t)^2 f(t) = c (nu + 1)^2 / nu * [(1 + t^2/nu)^(-(nu + 3)/2) - (1 + t^2/nu)^(-(nu + 5)/2)]`` with
    ``c`` the density's normaliser, integrated as two Student-t distribution functions.
    """
    a, b = _standardised(expected, max_range, sigma)
    a_finite = np.where(np.isfinite(a), a, 0.0)
    log_c = special.gammaln((dof + 1) / 2) - special.gammaln(dof / 2) - 0.5 * math.log(dof * math.pi)
    inner = (
        math.exp(log_c)
        * (dof + 1) ** 2
        / dof
        * (_t_kernel_integral(a_finite, b, dof, dof + 2) - _t_kernel_integral(a_finite, b, dof, dof + 4))
    )
    censored = _ratio_of_square(stats.t.logpdf(a_finite, dof), stats.t.logsf(a_finite, dof)) + _ratio_of_square(
        stats.t.logpdf(b, dof), stats.t.logcdf(b, dof)
    )
    return np.where(np.isfinite(a), inner + censored, 0.0) / sigma**2


def _gauss_legendre(edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the two-point Gauss-Legendre rule on each cell between sorted ``edges``.

    No node falls on an edge or, but by chance, on an expected range of the
    table, so a kink of the density at ``z = r`` (a Laplace noise's) is never
    sampled where its score is undefined.
    """
    centres, halves = (edges[1:] + edges[:-1]) / 2, np.diff(edges) / 2
    offset = halves / math.sqrt(3.0)
    return np.concatenate((centres - offset, centres + offset)), np.concatenate((halves, halves))


def _reading_cells(max_range: float, scale: float, reach: float) -> list[np.ndarray]:
    """Cell edges below 0, in ``[0, max_range]`` and beyond it: fine where densities peak, geometric in the far tails."""
    fine = scale / 16
    margin = 20 * scale
    tail = np.geomspace(margin, 1e4 * scale, 64)
    below = np.concatenate((-tail[::-1], np.arange(-margin + fine, 0.0, fine), [0.0]))
    inside = np.linspace(0.0, max_range, max(int(math.ceil(max_range / fine)), 1) + 1)
    end = max_range + reach + margin
    beyond = np.concatenate((np.arange(max_range, end, fine), end - margin + tail))
    return [below, inside, beyond]


def information_table(
    logpdf: LogDensity, max_range: float, scale: float, *, block: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """``(r, i(r))`` on a grid from 0 to ``max_range + TABLE_REACH * scale``, by quadrature of the score's square.

    The readings are integrated by the two-point Gauss-Legendre rule on fixed
    cells (``scale / 16`` wide wherever a density of the table peaks,
    geometric out to ``1e4 * scale`` in the tails), the score ``d/dr log p``
    by central differences of ``logpdf``.

    Parameters
    ----------
    logpdf : callable
        ``logpdf(readings, expected)`` elementwise and broadcasting, for finite
        arguments of any sign.
    max_range : float
        Where readings become "no return" (m).
    scale : float
        The noise's length scale (m), which sets the grid spacing and reach.
    block : int
        Expected ranges per evaluation (bounds the temporaries).

    Returns
    -------
    grid, information : numpy.ndarray, shape (M,)
    """
    reach = TABLE_REACH * scale
    grid = np.arange(0.0, max_range + reach + TABLE_STEP * scale, TABLE_STEP * scale)
    step = 1e-6 * scale
    regions = [_gauss_legendre(edges) for edges in _reading_cells(max_range, scale, reach)]
    information = np.empty_like(grid)
    for start in range(0, grid.size, block):
        r = grid[None, start : start + block]
        terms = []
        for nodes, weights in regions:
            readings = nodes[:, None]
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                density = np.exp(logpdf(readings, r))
                score = (logpdf(readings, r + step) - logpdf(readings, r - step)) / (2.0 * step)
            # Where the density vanishes its score contributes nothing (and may be -inf - -inf).
            score = np.where(density > 0, np.nan_to_num(score, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
            terms.append((weights @ density, weights @ (density * score), weights @ (density * score * score)))
        (low_mass, low_slope, _), (_, _, returned), (high_mass, high_slope, _) = terms
        with np.errstate(invalid="ignore", divide="ignore"):
            censored = np.where(low_mass > 0, low_slope**2 / low_mass, 0.0) + np.where(
                high_mass > 0, high_slope**2 / high_mass, 0.0
            )
        information[start : start + block] = returned + censored
    return grid, information


def numerical_censored_information(table: tuple[np.ndarray, np.ndarray], expected: np.ndarray) -> np.ndarray:
    """``i(r)`` read from an :func:`information_table` by linear interpolation; 0 beyond its reach or at ``inf``."""
    grid, information = table
    r = np.asarray(expected, dtype=float)
    values = np.interp(np.where(np.isfinite(r), r, grid[-1]), grid, information, right=0.0)
    return np.where(np.isfinite(r) & (r <= grid[-1]), values, 0.0)
