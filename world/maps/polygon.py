"""Polygon maps: an outer boundary, polygonal obstacles, free-standing wall segments and circles.

Ray casting is exact (closed-form ray/segment and ray/circle intersections,
compiled with numba, one pass over every surface per ray) and so are its
derivatives with respect to the pose, by the formula of
:func:`filter_zoo.world.maps.raycast.cast_kernel`: for a surface with normal ``n``
at the hit point, ``dr/dp = -n / (n . d)`` and
``dr/dtheta = -r (n . d') / (n . d)``. A ray that starts inside a circle
ignores it (as Bullet does); segments are two-sided.

Free space is inside the boundary, outside every obstacle polygon and
circle, with the robot's disc clear of every edge and circle. Written in
Python or in TOML::

    robot_radius = 0.0525
    boundary = [[-3, -2], [3, -2], [3, 2], [-3, 2]]

    [[obstacle]]
    vertices = [[0, 0], [1, 0], [1, 0.5]]

    [[wall]]
    start = [-1, -2]
    end = [-1, 0.5]

    [[circle]]
    x = 2.0
    y = 1.0
    radius = 0.3
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numba
import numpy as np

from filter_zoo.world.maps.arena import Cylinder
from filter_zoo.world.maps.raycast import NO_SURFACE, range_gradient, ray_circle_distance
from filter_zoo.world.validation import quoted, require_coordinate, require_finite, require_generator

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

#: Most edges and wall segments a polygon map may have (all polygons together), and most circles. A ray
#: and a validity test visit every one: at this size a particle filter's step of 2,000 particles and 60
#: beams tests 1.2e9 ray-segment pairs.
MAX_SEGMENTS = 10_000
MAX_CIRCLES = 1_000


@numba.njit(cache=True, nogil=True)
def polygon_cast_kernel(
    poses: np.ndarray,
    cos_beam: np.ndarray,
    sin_beam: np.ndarray,
    segments: np.ndarray,
    circles: np.ndarray,
    max_range: float,
    ranges: np.ndarray,
    surface: np.ndarray,
    jacobian: np.ndarray,
) -> None:
    """Fill ``ranges`` and ``surface`` (N, B), and ``jacobian`` (N, B, 3) unless it has no rows.

    ``segments`` (S, 4) are ``x1, y1, x2, y2``; ``circles`` (C, 3) ``x, y, radius``.
    Surfaces are numbered segments first (``0..S-1``), then circles (``S + c``).
    """
    want_jacobian = jacobian.shape[0] > 0
    count = segments.shape[0]
    for n in range(poses.shape[0]):
        x = poses[n, 0]
        y = poses[n, 1]
        cos_heading = math.cos(poses[n, 2])
        sin_heading = math.sin(poses[n, 2])
        for b in range(cos_beam.shape[0]):
            dx = cos_heading * cos_beam[b] - sin_heading * sin_beam[b]
            dy = sin_heading * cos_beam[b] + cos_heading * sin_beam[b]
            best = math.inf
            hit = NO_SURFACE
            for s in range(count):
                ex = segments[s, 2] - segments[s, 0]
                ey = segments[s, 3] - segments[s, 1]
                denominator = dx * ey - dy * ex
                if denominator == 0.0:
                    continue
                ax = segments[s, 0] - x
                ay = segments[s, 1] - y
                t = (ax * ey - ay * ex) / denominator
                u = (ax * dy - ay * dx) / denominator
                if t >= 0.0 and 0.0 <= u <= 1.0 and t < best:
                    best = t
                    hit = s
            for c in range(circles.shape[0]):
                t = ray_circle_distance(x, y, dx, dy, circles[c, 0], circles[c, 1], circles[c, 2])
                if t < best:
                    best = t
                    hit = count + c
            inside = best <= max_range
            ranges[n, b] = best if inside else math.inf
            surface[n, b] = hit if inside else NO_SURFACE
            if want_jacobian:
                d_x = 0.0
                d_y = 0.0
                d_theta = 0.0
                if inside:
                    if hit < count:
                        normal_x = -(segments[hit, 3] - segments[hit, 1])
                        normal_y = segments[hit, 2] - segments[hit, 0]
                    else:
                        normal_x = x + best * dx - circles[hit - count, 0]
                        normal_y = y + best * dy - circles[hit - count, 1]
                    d_x, d_y, d_theta = range_gradient(normal_x, normal_y, dx, dy, best)
                jacobian[n, b, 0] = d_x
                jacobian[n, b, 1] = d_y
                jacobian[n, b, 2] = d_theta


def _as_vertices(name: str, vertices: object) -> np.ndarray:
    array = None
    if isinstance(vertices, (list, tuple, np.ndarray)):
        if len(vertices) > MAX_SEGMENTS:
            raise ValueError(f"{name} has {len(vertices)} vertices, more than MAX_SEGMENTS={MAX_SEGMENTS}")
        try:
            array = np.asarray(vertices, dtype=float)
        except (TypeError, ValueError, OverflowError):
            array = None
    if array is None or array.ndim != 2 or array.shape[1] != 2 or array.shape[0] < 3:
        raise ValueError(f"{name} must be a list of at least three [x, y] vertices, got {quoted(vertices)}")
    require_coordinate(name, array)
    return array


def _edges(vertices: np.ndarray) -> np.ndarray:
    return np.hstack((vertices, np.roll(vertices, -1, axis=0)))


@numba.njit(cache=True, nogil=True, inline="always")
def _inside_polygon(x: float, y: float, vertices: np.ndarray, first: int, stop: int) -> bool:
    """Even-odd rule: whether ``(x, y)`` is inside the polygon ``vertices[first:stop]``."""
    crossings = 0
    for i in range(first, stop):
        j = i + 1 if i + 1 < stop else first
        x1, y1, x2, y2 = vertices[i, 0], vertices[i, 1], vertices[j, 0], vertices[j, 1]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            crossings += 1
    return crossings % 2 == 1


@numba.njit(cache=True, nogil=True)
def _inside_kernel(points: np.ndarray, vertices: np.ndarray, inside: np.ndarray) -> None:
    for p in range(points.shape[0]):
        inside[p] = _inside_polygon(points[p, 0], points[p, 1], vertices, 0, vertices.shape[0])


def _inside(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Even-odd rule: points (P, 2) inside the polygon (K, 2), bool (P,) (the truncation's test too)."""
    points = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
    inside = np.empty(points.shape[0], dtype=bool)
    _inside_kernel(points, np.ascontiguousarray(vertices, dtype=float), inside)
    return inside


@numba.njit(cache=True, nogil=True)
def polygon_valid_kernel(
    points: np.ndarray,
    vertices: np.ndarray,
    starts: np.ndarray,
    segments: np.ndarray,
    circles: np.ndarray,
    robot_radius: float,
    valid: np.ndarray,
) -> None:
    """Fill ``valid`` (P,): each point (P, 2) inside the boundary, outside every obstacle, its disc clear.

    ``vertices`` holds the boundary then each obstacle, polygon ``k`` being
    ``vertices[starts[k]:starts[k + 1]]`` (the boundary is ``k = 0``);
    ``segments`` (S, 4) and ``circles`` (C, 3) as in :func:`polygon_cast_kernel`.
    One pass per point over the surfaces, so memory stays O(P) whatever the map's size.
    """
    for p in range(points.shape[0]):
        x = points[p, 0]
        y = points[p, 1]
        ok = math.isfinite(x) and math.isfinite(y) and _inside_polygon(x, y, vertices, starts[0], starts[1])
        for k in range(1, starts.shape[0] - 1):
            if not ok:
                break
            ok = not _inside_polygon(x, y, vertices, starts[k], starts[k + 1])
        if ok:
            nearest = math.inf
            for s in range(segments.shape[0]):
                ex = segments[s, 2] - segments[s, 0]
                ey = segments[s, 3] - segments[s, 1]
                ox = x - segments[s, 0]
                oy = y - segments[s, 1]
                along = min(max((ox * ex + oy * ey) / max(ex * ex + ey * ey, 1e-300), 0.0), 1.0)
                gx = ox - along * ex
                gy = oy - along * ey
                nearest = min(nearest, gx * gx + gy * gy)
            ok = math.sqrt(nearest) >= robot_radius
        for c in range(circles.shape[0]):
            if not ok:
                break
            ok = math.hypot(x - circles[c, 0], y - circles[c, 1]) >= circles[c, 2] + robot_radius
        valid[p] = ok


@dataclass(frozen=True, eq=False)
class PolygonMap:
    """A polygon map (see the module docstring).

    Parameters
    ----------
    boundary : sequence of (x, y)
        The outer walls as a simple polygon (at least three vertices).
    obstacles : sequence of sequences of (x, y)
        Solid polygonal obstacles inside the boundary.
    walls : sequence of ((x1, y1), (x2, y2))
        Free-standing wall segments (zero thickness).
    circles : sequence of Cylinder
        Round obstacles ``(x, y, radius)``.
    robot_radius : float
        Radius of the robot's disc (m), >= 0.

    Raises
    ------
    ValueError
        Naming the field: malformed vertices, segments or circles, or no free space.
    """

    boundary: tuple
    obstacles: tuple = ()
    walls: tuple = ()
    circles: tuple = ()
    robot_radius: float = 0.0525
    segments: np.ndarray = field(init=False, repr=False)
    circle_array: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("obstacles", "walls", "circles"):
            count = len(getattr(self, name))
            if count > (MAX_CIRCLES if name == "circles" else MAX_SEGMENTS):
                cap = "MAX_CIRCLES" if name == "circles" else "MAX_SEGMENTS"
                raise ValueError(f"polygon_map.{name} has {count} entries, more than {cap}={globals()[cap]}")
        boundary = _as_vertices("polygon_map.boundary", self.boundary)
        obstacles = tuple(
            _as_vertices(f"polygon_map.obstacles[{k}]", vertices) for k, vertices in enumerate(self.obstacles)
        )
        try:
            walls = np.asarray(self.walls, dtype=float).reshape(-1, 4) if len(self.walls) else np.zeros((0, 4))
        except (TypeError, ValueError, OverflowError):
            walls = None
        if walls is None or (len(self.walls) and np.shape(self.walls)[1:] != (2, 2)):
            raise ValueError(f"polygon_map.walls must be [[x1, y1], [x2, y2]] pairs, got {quoted(self.walls)}")
        require_coordinate("polygon_map.walls", walls)
        circles = tuple(self.circles)
        for k, circle in enumerate(circles):
            if not isinstance(circle, Cylinder):
                raise ValueError(f"polygon_map.circles[{k}] must be a Cylinder(x, y, radius), got {quoted(circle)}")
        require_finite("polygon_map.robot_radius", self.robot_radius)
        if self.robot_radius < 0:
            raise ValueError(f"polygon_map.robot_radius must be >= 0, got {self.robot_radius!r}")
        segments = np.vstack([_edges(boundary), *(_edges(o) for o in obstacles), walls])
        if len(segments) > MAX_SEGMENTS:
            raise ValueError(
                f"polygon_map has {len(segments)} edges and walls, more than MAX_SEGMENTS={MAX_SEGMENTS}; "
                "simplify the polygons or use an occupancy grid"
            )
        object.__setattr__(self, "boundary", tuple(map(tuple, boundary.tolist())))
        object.__setattr__(self, "obstacles", tuple(tuple(map(tuple, o.tolist())) for o in obstacles))
        object.__setattr__(self, "walls", tuple(tuple(map(tuple, w.reshape(2, 2).tolist())) for w in walls))
        object.__setattr__(self, "circles", circles)
        object.__setattr__(self, "robot_radius", float(self.robot_radius))
        object.__setattr__(self, "segments", np.ascontiguousarray(segments))
        object.__setattr__(
            self,
            "circle_array",
            np.array([(c.x, c.y, c.radius) for c in circles], dtype=float).reshape(-1, 3),
        )
        if self.valid_area() <= 0:
            raise ValueError(f"polygon_map has no free space for a robot of radius {self.robot_radius}")

    # ------------------------------------------------------------------ files
    @classmethod
    def from_mapping(cls, description: dict, source: str = "polygon map") -> PolygonMap:
        """Build from a mapping with keys ``boundary``, ``obstacle``, ``wall``, ``circle``, ``robot_radius``."""
        if not isinstance(description, dict):
            raise ValueError(f"{source}: a polygon map must be a table, got {description!r}")
        known = {"boundary", "obstacle", "wall", "circle", "robot_radius"}
        unknown = sorted(set(description) - known)
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {unknown}; expected some of {sorted(known)}")
        if "boundary" not in description:
            raise ValueError(f"{source}: missing key 'boundary'")
        try:
            obstacles = tuple(table["vertices"] for table in description.get("obstacle", []))
            walls = tuple((table["start"], table["end"]) for table in description.get("wall", []))
            circles = tuple(
                Cylinder(table["x"], table["y"], table["radius"]) for table in description.get("circle", [])
            )
            return cls(
                boundary=description["boundary"],
                obstacles=obstacles,
                walls=walls,
                circles=circles,
                robot_radius=description.get("robot_radius", 0.0525),
            )
        except (KeyError, TypeError) as error:
            raise ValueError(f"{source}: malformed entry ({type(error).__name__}: {error})") from None
        except ValueError as error:
            raise ValueError(f"{source}: {error}") from None

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> PolygonMap:
        """Read a polygon map from a TOML file (format in the module docstring)."""
        path = Path(path)
        try:
            description = tomllib.loads(path.read_text())
        except OSError as error:
            raise ValueError(f"{path}: cannot read map file ({error.strerror or error})") from None
        except tomllib.TOMLDecodeError as error:
            raise ValueError(f"{path}: malformed TOML ({error})") from None
        return cls.from_mapping(description, source=str(path))

    # ------------------------------------------------------------------ the Map protocol
    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Bounding box of the boundary ``(x_min, x_max, y_min, y_max)`` (m)."""
        vertices = np.asarray(self.boundary)
        return (
            float(vertices[:, 0].min()),
            float(vertices[:, 0].max()),
            float(vertices[:, 1].min()),
            float(vertices[:, 1].max()),
        )

    def is_valid(self, poses: np.ndarray) -> np.ndarray:
        """Whether the robot's disc at each pose (..., 2 or 3) lies in free space, shape (...)."""
        poses = np.asarray(poses, dtype=float)
        points = np.ascontiguousarray(poses[..., :2].reshape(-1, 2))
        valid = np.empty(points.shape[0], dtype=bool)
        polygon_valid_kernel(points, *self._polygons, self.segments, self.circle_array, self.robot_radius, valid)
        return valid.reshape(poses.shape[:-1])

    @cached_property
    def _polygons(self) -> tuple[np.ndarray, np.ndarray]:
        """The boundary's and obstacles' vertices stacked (V, 2), and where each polygon starts (K + 1,)."""
        polygons = [np.asarray(self.boundary, dtype=float), *(np.asarray(o, dtype=float) for o in self.obstacles)]
        starts = np.cumsum([0, *(len(polygon) for polygon in polygons)]).astype(np.int64)
        return np.ascontiguousarray(np.vstack(polygons)), starts

    def _lattice(self, cells: int = 400) -> tuple[np.ndarray, float]:
        x_min, x_max, y_min, y_max = self.bounds
        xs = x_min + (np.arange(cells) + 0.5) * (x_max - x_min) / cells
        ys = y_min + (np.arange(cells) + 0.5) * (y_max - y_min) / cells
        grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
        return grid[self.is_valid(grid)], (x_max - x_min) * (y_max - y_min) / cells**2

    def valid_area(self) -> float:
        """Area of the valid region (m^2), from a deterministic 400 x 400 midpoint lattice over the bounds."""
        inside, cell_area = self._lattice()
        return float(len(inside) * cell_area)

    def uniform_moments(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean (3,) and covariance (3, 3) of uniform valid poses, position moments from the same lattice."""
        inside, _ = self._lattice()
        cov = np.zeros((3, 3))
        cov[:2, :2] = np.cov(inside.T, bias=True)
        cov[2, 2] = math.pi**2 / 3
        return np.array([*inside.mean(axis=0), 0.0]), cov

    def sample_valid(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` poses uniform over the valid region by rejection from the bounds, shape (n, 3)."""
        require_generator("rng", rng)
        n = int(n)
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        x_min, x_max, y_min, y_max = self.bounds
        acceptance = max(self.valid_area() / ((x_max - x_min) * (y_max - y_min)), 1e-3)
        chunks, found = [], 0
        while found < n:
            batch = int(math.ceil((n - found) / acceptance * 1.1)) + 16
            xy = np.column_stack((rng.uniform(x_min, x_max, batch), rng.uniform(y_min, y_max, batch)))
            xy = xy[self.is_valid(xy)]
            chunks.append(xy)
            found += len(xy)
        positions = np.concatenate(chunks)[:n] if chunks else np.zeros((0, 2))
        return np.column_stack((positions, rng.uniform(-math.pi, math.pi, n)))

    def _run_kernel(self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float, jacobian: bool):
        poses = np.ascontiguousarray(np.atleast_2d(np.asarray(poses, dtype=float)))
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"poses must have shape (N, 3) or (3,), got {np.shape(poses)}")
        angles = np.asarray(beam_angles, dtype=float).reshape(-1)
        shape = (poses.shape[0], angles.size)
        ranges = np.empty(shape)
        surface = np.empty(shape, dtype=np.int64)
        derivatives = np.empty((*shape, 3) if jacobian else (0, 0, 3))
        polygon_cast_kernel(
            poses,
            np.cos(angles),
            np.sin(angles),
            self.segments,
            self.circle_array,
            float(max_range),
            ranges,
            surface,
            derivatives,
        )
        return ranges, surface, derivatives

    def cast(self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float) -> np.ndarray:
        """Exact ranges (N, B) (or (B,) for one pose) to the first edge or circle; ``inf`` beyond ``max_range``."""
        ranges, _, _ = self._run_kernel(poses, beam_angles, max_range, jacobian=False)
        return ranges[0] if np.ndim(poses) == 1 else ranges

    def cast_jacobian(
        self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ranges (N, B), exact ``d range / d (x, y, theta)`` (N, B, 3; zero for no hit) and surfaces (N, B)."""
        ranges, surface, derivatives = self._run_kernel(poses, beam_angles, max_range, jacobian=True)
        return ranges, derivatives, surface

    def __repr__(self) -> str:
        return (
            f"PolygonMap({len(self.boundary)}-gon boundary, {len(self.obstacles)} obstacles, "
            f"{len(self.walls)} walls, {len(self.circles)} circles, robot_radius={self.robot_radius})"
        )
