"""The pose lattice of the grid filter: axes, cell centres, support boxes, and moving mass between lattices.

A :class:`Lattice` is a box of ``nx x ny x nt`` equal cells in ``(x, y,
theta)``. Its heading axis either covers the whole circle (``wraps``: the
last cell neighbours the first) or a window of it; headings inside a window
are kept as real numbers (a window may straddle +-pi) and wrapped only where
a pose is handed out.

The hot loops are compiled (numba, cached): :func:`shift_slices` moves every
heading slice by its own sub-cell displacement (bilinear, mass-preserving
inside the box), :func:`blur_slices` adds each slice's own motion noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage

from filter_zoo.world.kinematics import wrap_angle

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Lattice:
    """A box of equal cells: ``n*`` cells of width ``d*`` from the lower edges ``*0`` on each axis.

    Attributes
    ----------
    x0, y0, t0 : float
        Lower edges (m, m, rad).
    dx, dy, dt : float
        Cell widths.
    nx, ny, nt : int
        Cell counts.
    wraps : bool
        Whether the heading axis covers the whole circle (``nt * dt == 2 pi``).
    """

    x0: float
    dx: float
    nx: int
    y0: float
    dy: float
    ny: int
    t0: float
    dt: float
    nt: int
    wraps: bool

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(nx, ny, nt)``."""
        return self.nx, self.ny, self.nt

    @property
    def size(self) -> int:
        """Number of cells."""
        return self.nx * self.ny * self.nt

    def xs(self) -> np.ndarray:
        """Cell centres along x, shape (nx,)."""
        return self.x0 + self.dx * (np.arange(self.nx) + 0.5)

    def ys(self) -> np.ndarray:
        """Cell centres along y, shape (ny,)."""
        return self.y0 + self.dy * (np.arange(self.ny) + 0.5)

    def thetas(self) -> np.ndarray:
        """Cell centres along the heading, unwrapped, shape (nt,)."""
        return self.t0 + self.dt * (np.arange(self.nt) + 0.5)

    def centres(self) -> np.ndarray:
        """Every cell's centre pose (nx * ny * nt, 3) in C order of ``shape``, headings wrapped to (-pi, pi]."""
        grid = np.stack(np.meshgrid(self.xs(), self.ys(), self.thetas(), indexing="ij"), axis=-1).reshape(-1, 3)
        grid[:, 2] = wrap_angle(grid[:, 2])
        return grid

    def moved(self, dx: float, dy: float, dtheta: float) -> Lattice:
        """The same cells translated by ``(dx, dy)`` and rotated by ``dtheta`` in heading."""
        return Lattice(
            self.x0 + dx,
            self.dx,
            self.nx,
            self.y0 + dy,
            self.dy,
            self.ny,
            self.t0 + dtheta,
            self.dt,
            self.nt,
            self.wraps,
        )


def axis_cells(low: float, high: float, width: float) -> tuple[float, int]:
    """Lower edge and count of cells of ``width`` centred on ``[low, high]`` and covering it."""
    count = max(1, math.ceil((high - low) / width - 1e-9))
    return 0.5 * (low + high) - 0.5 * count * width, count


def support(marginal: np.ndarray, tail: float) -> tuple[int, int]:
    """First and last cell (inclusive) of the central ``1 - tail`` of a marginal mass (n,) summing to 1."""
    cumulative = np.cumsum(marginal)
    first = int(np.searchsorted(cumulative, 0.5 * tail, side="right"))
    last = int(np.searchsorted(cumulative, cumulative[-1] - 0.5 * tail, side="left"))
    return min(first, len(marginal) - 1), min(max(last, first), len(marginal) - 1)


def heading_support(lattice: Lattice, marginal: np.ndarray, tail: float) -> tuple[float, float]:
    """The heading interval (rad, unwrapped, ``low < high``) holding the central ``1 - tail`` of the heading mass.

    On a wrapping axis the cells are ordered by their residual from the
    circular mean before the tails are cut, so a belief across +-pi gives one
    short interval, not the whole circle.
    """
    centres = lattice.thetas()
    if not lattice.wraps:
        first, last = support(marginal, tail)
        return float(centres[first] - 0.5 * lattice.dt), float(centres[last] + 0.5 * lattice.dt)
    mean = math.atan2(float(marginal @ np.sin(centres)), float(marginal @ np.cos(centres)))
    residuals = wrap_angle(centres - mean)
    order = np.argsort(residuals, kind="stable")
    first, last = support(marginal[order], tail)
    return float(mean + residuals[order][first] - 0.5 * lattice.dt), float(
        mean + residuals[order][last] + 0.5 * lattice.dt
    )


def resample_mass(mass: np.ndarray, old: Lattice, new: Lattice) -> np.ndarray:
    """``mass`` on ``old`` (old.shape) carried to ``new`` (new.shape) by trilinear interpolation, 0 outside ``old``.

    Cells of one lattice have equal volumes, so masses interpolate as
    densities; the result is not normalised (the caller applies the map and
    normalises). A wrapping old heading axis is padded by one wrapped slice
    on each side, so interpolation crosses the seam.
    """
    padded = np.concatenate([mass[:, :, -1:], mass, mass[:, :, :1]], axis=2) if old.wraps else mass
    ix = (new.xs() - old.x0) / old.dx - 0.5
    iy = (new.ys() - old.y0) / old.dy - 0.5
    offset = new.thetas() - old.t0
    if old.wraps:
        it = np.mod(offset, TWO_PI) / old.dt - 0.5 + 1.0
    else:
        # The heading nearest the old window's centre among the 2 pi copies of each new heading.
        centre = 0.5 * old.nt * old.dt
        it = (centre + wrap_angle(offset - centre)) / old.dt - 0.5
    coordinates = np.stack(np.meshgrid(ix, iy, it, indexing="ij"), axis=0).reshape(3, -1)
    values = ndimage.map_coordinates(padded, coordinates, order=1, mode="constant", cval=0.0, prefilter=False)
    return np.maximum(values, 0.0).reshape(new.shape)


@numba.njit(cache=True, nogil=True)
def shift_slices(mass: np.ndarray, shift_x: np.ndarray, shift_y: np.ndarray) -> np.ndarray:
    """Each heading slice ``k`` of ``mass`` (nx, ny, nt) moved by ``(shift_x[k], shift_y[k])`` cells; new array.

    Bilinear push: a cell's mass goes to the four cells around its
    destination in proportion to the overlap (the standard fractional shift
    of a histogram; it keeps the mean and adds ``f (1 - f)`` cells^2 of
    variance along an axis shifted by a fraction ``f``). Mass pushed outside
    the box is lost.
    """
    nx, ny, nt = mass.shape
    out = np.zeros_like(mass)
    for k in range(nt):
        whole_x = math.floor(shift_x[k])
        whole_y = math.floor(shift_y[k])
        fx = shift_x[k] - whole_x
        fy = shift_y[k] - whole_y
        weights = ((1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy)
        for i in range(nx):
            for j in range(ny):
                value = mass[i, j, k]
                if value == 0.0:
                    continue
                for corner in range(4):
                    ti = i + whole_x + (corner & 1)
                    tj = j + whole_y + (corner >> 1)
                    if 0 <= ti < nx and 0 <= tj < ny:
                        out[ti, tj, k] += value * weights[corner]
    return out


@numba.njit(cache=True, nogil=True)
def _blur_axis(line: np.ndarray, kernel: np.ndarray, radius: int, out: np.ndarray) -> None:
    n = line.shape[0]
    for i in range(n):
        total = 0.0
        for offset in range(-radius, radius + 1):
            j = i + offset
            if 0 <= j < n:
                total += kernel[offset + radius] * line[j]
        out[i] = total


@numba.njit(cache=True, nogil=True)
def variance_kernel(variance: float) -> np.ndarray:
    """A symmetric, non-negative discrete kernel of unit mass and exactly the given variance (cells^2).

    ``(v / 2, 1 - v, v / 2)`` for ``v <= 0.5``; above, the convolution of
    ``n = ceil(2 v)`` such kernels of variance ``v / n`` each (variances add;
    it tends to the sampled Gaussian).
    """
    steps = max(1, int(math.ceil(2.0 * variance)))
    part = variance / steps
    kernel = np.ones(1)
    for _ in range(steps):
        wider = np.zeros(kernel.shape[0] + 2)
        for i in range(kernel.shape[0]):
            wider[i] += 0.5 * part * kernel[i]
            wider[i + 1] += (1.0 - part) * kernel[i]
            wider[i + 2] += 0.5 * part * kernel[i]
        kernel = wider
    return kernel


@numba.njit(cache=True, nogil=True)
def blur_slices(mass: np.ndarray, variance_x: np.ndarray, variance_y: np.ndarray) -> np.ndarray:
    """Each heading slice ``k`` of ``mass`` (nx, ny, nt) blurred along x and y by its own variance (cells^2); new array.

    Separable: x, then y, each with :func:`variance_kernel`; a slice with
    zero variance on an axis is copied. Mass blurred outside the box is lost.
    """
    nx, ny, nt = mass.shape
    out = mass.copy()
    for k in range(nt):
        if variance_x[k] > 0.0:
            _blur_lines(out, k, 0, variance_kernel(variance_x[k]))
        if variance_y[k] > 0.0:
            _blur_lines(out, k, 1, variance_kernel(variance_y[k]))
    return out


@numba.njit(cache=True, nogil=True)
def _blur_lines(mass: np.ndarray, k: int, axis: int, kernel: np.ndarray) -> None:
    """Blur every line of heading slice ``k`` of ``mass`` along ``axis`` (0: x, 1: y) by ``kernel``, in place."""
    # Lines copied in and out by scalar loops: numba compiles strided 3-D slicing and its assignment
    # into much more code (seconds of compile time) than these loops, which run as fast.
    length, count = mass.shape[axis], mass.shape[1 - axis]
    radius = (kernel.shape[0] - 1) // 2
    line, blurred = np.empty(length), np.empty(length)
    for other in range(count):
        for t in range(length):
            line[t] = mass[t, other, k] if axis == 0 else mass[other, t, k]
        _blur_axis(line, kernel, radius, blurred)
        for t in range(length):
            if axis == 0:
                mass[t, other, k] = blurred[t]
            else:
                mass[other, t, k] = blurred[t]


def blur_headings(mass: np.ndarray, variance: float, wraps: bool) -> np.ndarray:
    """``mass`` (nx, ny, nt) blurred along the heading axis by ``variance`` (cells^2); wrapping on a full circle."""
    if variance <= 0.0:
        return mass
    kernel = variance_kernel(variance)
    return ndimage.convolve1d(mass, kernel, axis=2, mode="wrap" if wraps else "constant", cval=0.0)
