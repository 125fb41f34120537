"""A lookup-table caster for occupancy grids (range_libc's "LUT"): one memory read per ray.

The table holds, for every free cell's centre and each of ``bins`` headings,
the exact range from :mod:`filter_zoo.world.maps.gridcast`, as uint16 in
units of ``max_range / 65534`` (65535 means no return). A query reads the
entry of the pose's cell and of the nearest heading bin, so it is
approximate: the pose is moved to its cell's centre (up to half a cell
diagonal) and the direction to the bin's centre (up to ``pi / bins``). The
table is laid out ``(row, column, heading)``, so the beams of one pose read
consecutive memory: this is what makes it fast in the particle-filter
pattern (many beams per pose, poses close together).

Memory is ``H * W * bins * 2`` bytes: 115 MB for the 400 x 400 office at
360 bins. Poses outside the grid fall back to the exact caster.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from filter_zoo.world.maps.grid import OccupancyGrid
from filter_zoo.world.maps.gridcast import _cast_one

_NO_RETURN = 65535
_SCALE_STEPS = 65534.0
#: Tables larger than this are refused unless asked for (bytes).
DEFAULT_MAX_BYTES = 512 * 2**20


@numba.njit(cache=True, nogil=True)
def _build_table(safe: np.ndarray, bins: int, max_t: float, table: np.ndarray) -> None:
    height, width, _ = table.shape
    for j in range(height):
        for i in range(width):
            # The caster's field is framed by one cell: grid cell (j, i) is its entry (j + 1, i + 1).
            if safe[j + 1, i + 1] < 0.0:
                for k in range(bins):
                    table[j, i, k] = 0
                continue
            for k in range(bins):
                angle = 2.0 * math.pi * k / bins
                t = _cast_one(i + 1.5, j + 1.5, math.cos(angle), math.sin(angle), safe, max_t)
                if t <= max_t:
                    table[j, i, k] = int(t / max_t * _SCALE_STEPS + 0.5)
                else:
                    table[j, i, k] = _NO_RETURN


@numba.njit(cache=True, nogil=True)
def _query_table(
    poses: np.ndarray,
    beam_angles: np.ndarray,
    table: np.ndarray,
    safe: np.ndarray,
    x0: float,
    y0: float,
    resolution: float,
    max_range: float,
    ranges: np.ndarray,
) -> None:
    height, width, bins = table.shape
    inv_res = 1.0 / resolution
    max_t = max_range * inv_res
    per_bin = bins / (2.0 * math.pi)
    unit = max_range / _SCALE_STEPS
    for n in range(poses.shape[0]):
        gx = (poses[n, 0] - x0) * inv_res
        gy = (poses[n, 1] - y0) * inv_res
        if gx < 0.0 or gy < 0.0 or gx >= width or gy >= height:
            for b in range(beam_angles.shape[0]):
                phi = poses[n, 2] + beam_angles[b]
                t = _cast_one(gx + 1.0, gy + 1.0, math.cos(phi), math.sin(phi), safe, max_t)
                ranges[n, b] = t * resolution if t <= max_t else math.inf
            continue
        i = int(gx)
        j = int(gy)
        # Bin of the heading, then each beam's offset in bins added as an integer: no trigonometry per ray.
        base = poses[n, 2] * per_bin
        for b in range(beam_angles.shape[0]):
            k = int(math.floor(base + beam_angles[b] * per_bin + 0.5)) % bins
            value = table[j, i, k]
            ranges[n, b] = math.inf if value == _NO_RETURN else value * unit


@dataclass(frozen=True, eq=False)
class GridLookupTable:
    """A lookup-table caster for one grid and range limit (see the module docstring).

    Parameters
    ----------
    grid : OccupancyGrid
    max_range : float
        Range limit (m) the table is built for.
    bins : int
        Heading bins over the full circle. Default 360 (1 degree).
    max_bytes : int
        Refuse to build a larger table.

    Raises
    ------
    ValueError
        For ``bins < 8``, a non-positive ``max_range``, or a table above ``max_bytes``.
    """

    grid: OccupancyGrid
    max_range: float
    bins: int = 360
    max_bytes: int = DEFAULT_MAX_BYTES
    table: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.grid, OccupancyGrid):
            raise ValueError(f"grid must be an OccupancyGrid, got {self.grid!r}")
        if not (isinstance(self.max_range, (int, float)) and math.isfinite(self.max_range) and self.max_range > 0):
            raise ValueError(f"max_range must be a finite number > 0, got {self.max_range!r}")
        if isinstance(self.bins, bool) or not isinstance(self.bins, (int, np.integer)) or self.bins < 8:
            raise ValueError(f"bins must be an integer >= 8, got {self.bins!r}")
        height, width = self.grid.shape
        size = height * width * int(self.bins) * 2
        if size > self.max_bytes:
            raise ValueError(
                f"a lookup table of {height} x {width} cells x {self.bins} bins needs {size / 2**20:.0f} MiB, "
                f"above max_bytes={self.max_bytes}; use fewer bins or the exact caster"
            )
        table = np.empty((height, width, int(self.bins)), dtype=np.uint16)
        _build_table(self.grid.safe_field, int(self.bins), self.max_range / self.grid.resolution, table)
        table.setflags(write=False)
        object.__setattr__(self, "table", table)

    @property
    def nbytes(self) -> int:
        """Memory held by the table (bytes)."""
        return int(self.table.nbytes)

    def cast(self, poses: np.ndarray, beam_angles: np.ndarray) -> np.ndarray:
        """Approximate ranges (N, B) from poses (N, 3) along beams (B,); ``inf`` for no return."""
        poses = np.ascontiguousarray(np.atleast_2d(np.asarray(poses, dtype=float)))
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"poses must have shape (N, 3) or (3,), got {np.shape(poses)}")
        angles = np.ascontiguousarray(np.asarray(beam_angles, dtype=float).reshape(-1))
        ranges = np.empty((poses.shape[0], angles.size))
        grid = self.grid
        _query_table(
            poses,
            angles,
            self.table,
            grid.safe_field,
            grid.origin[0],
            grid.origin[1],
            grid.resolution,
            float(self.max_range),
            ranges,
        )
        return ranges
