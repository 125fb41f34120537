"""PyBullet worlds beyond the arena: any map as a scene, a user's URDF/SDF scene, and grids sliced from scenes.

* :class:`MapScene` builds a scene from an
  :class:`~filter_zoo.world.maps.grid.OccupancyGrid` (every occupied or
  unknown cell becomes box volume, merged into rectangles so a room's wall is
  one body, not hundreds) or a :class:`~filter_zoo.world.maps.polygon.PolygonMap`
  (each edge a box :data:`SEGMENT_THICKNESS` thick centred on it, each circle
  a cylinder), so ``rayTestBatch`` stays the simulator's ground truth on
  every map. :func:`scene_for` picks :class:`~filter_zoo.world.scenes.bullet.Scene`
  for the assignment's arena.
* :class:`FileScene` loads a URDF or SDF file (a path, or a name in
  ``pybullet_data`` such as ``samurai.urdf`` or ``stadium.sdf``).
* :func:`grid_from_scene` makes the estimators' occupancy grid from any
  scene by slicing it with ``rayTestBatch`` at the sensor's height.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from scipy import ndimage

from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.maps.grid import FREE, MAX_GRID_CELLS, OCCUPIED, UNKNOWN, OccupancyGrid
from filter_zoo.world.maps.polygon import PolygonMap
from filter_zoo.world.maps.protocol import Map
from filter_zoo.world.scenes.bullet import (
    OBSTACLE_HEIGHT,
    SENSOR_HEIGHT,
    BulletScene,
    Scene,
    _silenced_c_output,
    below_obstacles,
    pybullet,
)
from filter_zoo.world.validation import quoted, require_coordinate, require_positive, require_resolution

#: Thickness (m) of the box that stands for a zero-thickness wall segment: rays hit it half of this early.
SEGMENT_THICKNESS = 1e-3
#: Lines of cells :func:`grid_from_scene` casts along at once (its arrays grow with this, not with the grid).
LINE_BLOCK = 65_536


def merge_rectangles(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of ``mask`` (H, W) with disjoint rectangles ``(row0, row1, column0, column1)``, ends exclusive.

    Greedy: runs along each row, each extended over the following rows while
    the same run continues. Exact (covers the True cells and nothing else).
    """
    mask = np.asarray(mask, dtype=bool)
    rectangles: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}
    for row in range(mask.shape[0] + 1):
        runs: set[tuple[int, int]] = set()
        if row < mask.shape[0]:
            edges = np.flatnonzero(np.diff(np.concatenate(([0], mask[row].astype(np.int8), [0]))))
            runs = set(zip(edges[::2].tolist(), edges[1::2].tolist()))
        for run in list(open_runs):
            if run not in runs:
                rectangles.append((open_runs.pop(run), row, run[0], run[1]))
        for run in runs:
            open_runs.setdefault(run, row)
    return rectangles


class MapScene(BulletScene):
    """A headless PyBullet world built from an occupancy grid or a polygon map.

    Parameters
    ----------
    world_map : OccupancyGrid or PolygonMap
        Any other map is refused (``ValueError``).
    sensor_height : float
        Height of the rays above the floor (m), below :data:`OBSTACLE_HEIGHT`.

    Attributes
    ----------
    obstacle_ids : list of int
        Bullet body ids of the obstacles.
    """

    def __init__(self, world_map: Map, sensor_height: float = SENSOR_HEIGHT):
        if not isinstance(world_map, (OccupancyGrid, PolygonMap)):
            raise ValueError(f"world_map must be an OccupancyGrid or a PolygonMap, got {type(world_map).__name__}")
        sensor_height = below_obstacles(sensor_height)
        self.map = world_map
        self.sensor_height = sensor_height
        self._client = self._connect()
        boxes, cylinders = self._obstacles()
        client = self._require_client()
        self.obstacle_ids: list[int] = []
        for (x, y, yaw), (half_x, half_y) in boxes:
            shape = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[half_x, half_y, OBSTACLE_HEIGHT / 2])
            self.obstacle_ids.append(
                client.createMultiBody(
                    baseMass=0,
                    baseCollisionShapeIndex=shape,
                    basePosition=[x, y, OBSTACLE_HEIGHT / 2],
                    baseOrientation=client.getQuaternionFromEuler([0.0, 0.0, yaw]),
                )
            )
        for x, y, radius in cylinders:
            shape = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=radius, height=OBSTACLE_HEIGHT)
            self.obstacle_ids.append(
                client.createMultiBody(
                    baseMass=0, baseCollisionShapeIndex=shape, basePosition=[x, y, OBSTACLE_HEIGHT / 2]
                )
            )
        x_min, x_max, y_min, y_max = world_map.bounds
        self.robot_id = self._build_robot(world_map.robot_radius, (0.5 * (x_min + x_max), 0.5 * (y_min + y_max)))

    def _obstacles(self) -> tuple[list, list]:
        """Boxes ``((x, y, yaw), (half_x, half_y))`` and cylinders ``(x, y, radius)`` standing for the map."""
        world_map = self.map
        if isinstance(world_map, OccupancyGrid):
            r = world_map.resolution
            x0, y0 = world_map.origin
            boxes = [
                ((x0 + 0.5 * (c0 + c1) * r, y0 + 0.5 * (r0 + r1) * r, 0.0), (0.5 * (c1 - c0) * r, 0.5 * (r1 - r0) * r))
                for r0, r1, c0, c1 in merge_rectangles(world_map.blocking)
            ]
            return boxes, []
        boxes = []
        for x1, y1, x2, y2 in world_map.segments:
            length = math.hypot(x2 - x1, y2 - y1)
            boxes.append(
                (
                    (0.5 * (x1 + x2), 0.5 * (y1 + y2), math.atan2(y2 - y1, x2 - x1)),
                    # Half a thickness longer at each end, so joined edges leave no gap at a corner.
                    (0.5 * (length + SEGMENT_THICKNESS), 0.5 * SEGMENT_THICKNESS),
                )
            )
        return boxes, [tuple(row) for row in world_map.circle_array]

    def scan(self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float) -> np.ndarray:
        """Noise-free ranges (N, B) by ``rayTestBatch``; ``inf`` where nothing lies within ``max_range``."""
        return self.scan_bodies(poses, beam_angles, max_range)[0]

    def __repr__(self) -> str:
        state = "closed" if self.closed else f"client {self.client_id}"
        return f"MapScene({self.map!r}, {len(self.obstacle_ids)} bodies, {state})"


def scene_for(world_map: Arena | OccupancyGrid | PolygonMap, sensor_height: float = SENSOR_HEIGHT) -> BulletScene:
    """The PyBullet scene of any map: :class:`Scene` for an :class:`Arena`, :class:`MapScene` otherwise."""
    if isinstance(world_map, Arena):
        return Scene(world_map, sensor_height=sensor_height)
    return MapScene(world_map, sensor_height=sensor_height)


def resolve_scene_file(name: str | os.PathLike) -> Path:
    """A URDF/SDF path as given, or else the file of that name in ``pybullet_data``."""
    import pybullet_data

    path = Path(name)
    if path.is_file():
        return path
    shipped = Path(pybullet_data.getDataPath()) / path
    if shipped.is_file():
        return shipped
    raise ValueError(f"scene {str(name)!r}: no such file (looked in the working directory and in pybullet_data)")


class FileScene(BulletScene):
    """A user's URDF or SDF scene, loaded into a headless PyBullet world.

    Parameters
    ----------
    path : path or str
        A ``.urdf`` or ``.sdf`` file, or the name of one in ``pybullet_data``.
    sensor_height : float
        Height of the rays above the floor (m).
    robot_radius : float
        Radius of the robot's (visual-only) body (m).

    Raises
    ------
    ValueError
        One message naming the file if it is missing, not URDF/SDF, or fails to load.
    """

    def __init__(self, path: str | os.PathLike, sensor_height: float = SENSOR_HEIGHT, robot_radius: float = 0.0525):
        require_positive("sensor_height", sensor_height)
        self.path = resolve_scene_file(path)
        suffix = self.path.suffix.lower()
        if suffix not in (".urdf", ".sdf"):
            raise ValueError(f"scene {str(self.path)!r}: expected a .urdf or .sdf file, got {suffix or 'no suffix'!r}")
        self.sensor_height = float(sensor_height)
        self._client = self._connect()
        client = self._require_client()
        try:
            with _silenced_c_output():
                if suffix == ".urdf":
                    ids = [client.loadURDF(str(self.path), useFixedBase=True)]
                else:
                    ids = list(client.loadSDF(str(self.path)))
        except pybullet.error as error:
            self.close()
            raise ValueError(f"scene {str(self.path)!r} failed to load ({error})") from None
        if not ids:
            self.close()
            raise ValueError(f"scene {str(self.path)!r} failed to load (no bodies)")
        self.obstacle_ids = ids
        self.robot_id = self._build_robot(robot_radius, (0.0, 0.0))

    def scan(self, poses: np.ndarray, beam_angles: np.ndarray, max_range: float) -> np.ndarray:
        """Noise-free ranges (N, B) by ``rayTestBatch``; ``inf`` where nothing lies within ``max_range``."""
        return self.scan_bodies(poses, beam_angles, max_range)[0]

    def __repr__(self) -> str:
        return f"FileScene({str(self.path)!r})"


#: Bounding boxes beyond this (m) count as unbounded; then the slice's extent is probed with
#: this many rays of this length from the origin at the sensor height.
_UNBOUNDED = 1e6
_PROBES = 720
_PROBE_LENGTH = 1000.0


def _scene_bounds(scene: BulletScene) -> tuple[float, float, float, float]:
    client = scene._require_client()
    lows, highs = [], []
    for body in getattr(scene, "obstacle_ids", []):
        for link in range(-1, client.getNumJoints(body)):
            low, high = client.getAABB(body, link)
            # Only what the horizontal slice can meet: a floor plane below the sensor (infinite in
            # x and y) would otherwise make the bounds unbounded.
            if low[2] <= scene.sensor_height <= high[2]:
                lows.append(low)
                highs.append(high)
    unbounded = [k for k, (low, high) in enumerate(zip(lows, highs)) if max(map(abs, (*low, *high))) > _UNBOUNDED]
    if unbounded:
        # Bullet gives static triangle meshes an infinite box: probe the slice with long rays from the origin instead.
        lows = [low for k, low in enumerate(lows) if k not in unbounded]
        highs = [high for k, high in enumerate(highs) if k not in unbounded]
        angles = np.linspace(-math.pi, math.pi, _PROBES, endpoint=False)
        starts = np.column_stack((np.zeros(_PROBES), np.zeros(_PROBES), np.full(_PROBES, scene.sensor_height)))
        ends = starts + np.column_stack((np.cos(angles), np.sin(angles), np.zeros(_PROBES))) * _PROBE_LENGTH
        bodies, fractions = scene.ray_test(starts, ends)
        points = starts + fractions[:, None] * (ends - starts)
        hits = points[bodies >= 0]
        if len(hits):
            lows.append(hits.min(axis=0))
            highs.append(hits.max(axis=0))
    if not lows:
        raise ValueError(f"the scene has no obstacle at the sensor height {scene.sensor_height} m to slice")
    low, high = np.min(lows, axis=0), np.max(highs, axis=0)
    return float(low[0]), float(high[0]), float(low[1]), float(high[1])


def _slice_lines(
    origin: tuple[float, float], shape: tuple[int, int], resolution: float
) -> Iterator[tuple[np.ndarray, np.ndarray, tuple[float, float]]]:
    """Blocks of at most :data:`LINE_BLOCK` lines ``(starts (L, 2), stops (L, 2), direction)`` through cell centres.

    Rows are cast along ``+x`` and ``-x``, columns along ``+y`` and ``-y``;
    each block is made when it is needed, so memory does not grow with the grid.
    """
    (x_min, y_min), (width, height) = origin, shape
    x_end, y_end = x_min + width * resolution, y_min + height * resolution
    for sign in (1.0, -1.0):
        ends = ((x_min, x_end), (y_min, y_end)) if sign > 0 else ((x_end, x_min), (y_end, y_min))
        for axis, count, low in ((0, height, y_min), (1, width, x_min)):
            start, stop = ends[axis]
            for first in range(0, count, LINE_BLOCK):
                centres = low + (np.arange(first, min(first + LINE_BLOCK, count)) + 0.5) * resolution
                fixed_start, fixed_stop = np.full(len(centres), start), np.full(len(centres), stop)
                if axis == 0:  # rows: x runs, y is the row's centre
                    yield np.column_stack((fixed_start, centres)), np.column_stack((fixed_stop, centres)), (sign, 0.0)
                else:
                    yield np.column_stack((centres, fixed_start)), np.column_stack((centres, fixed_stop)), (0.0, sign)


def slice_shape(
    resolution: float, bounds: tuple[float, float, float, float]
) -> tuple[tuple[float, float, float, float], tuple[int, int]]:
    """The checked bounds and the ``(width, height)`` in cells of the grid :func:`grid_from_scene` would slice.

    Needs no scene, so a command can refuse a bad request before loading one.

    Raises
    ------
    ValueError
        A resolution outside the grid's documented range, bounds that are not
        ordered coordinates within the map range, or more than
        :data:`~filter_zoo.world.maps.grid.MAX_GRID_CELLS` cells.
    """
    require_resolution("resolution", resolution)
    if np.shape(bounds) != (4,) or not np.all(np.isfinite(bounds)) or bounds[0] >= bounds[1] or bounds[2] >= bounds[3]:
        raise ValueError(f"bounds must be finite (x_min, x_max, y_min, y_max) with min < max, got {quoted(bounds)}")
    x_min, x_max, y_min, y_max = (float(b) for b in bounds)
    require_coordinate("bounds", (x_min, x_max, y_min, y_max))
    # Counted exactly (math.ceil of a float is an int) before anything of that size is made.
    width, height = math.ceil((x_max - x_min) / resolution), math.ceil((y_max - y_min) / resolution)
    if width * height > MAX_GRID_CELLS:
        raise ValueError(
            f"a {height} x {width} grid at resolution {resolution:g} m has more than MAX_GRID_CELLS={MAX_GRID_CELLS} "
            "cells; use a coarser resolution or smaller bounds"
        )
    return (x_min, x_max, y_min, y_max), (width, height)


def check_slice(resolution: float, bounds: tuple[float, float, float, float] | None = None) -> None:
    """What :func:`grid_from_scene` refuses without looking at the scene (all of it when ``bounds`` are given).

    Raises
    ------
    ValueError
        As :func:`slice_shape`; without ``bounds``, only a resolution outside the grid's range.
    """
    if bounds is None:
        require_resolution("resolution", resolution)
    else:
        slice_shape(resolution, bounds)


def grid_from_scene(
    scene: BulletScene,
    resolution: float,
    bounds: tuple[float, float, float, float] | None = None,
    free_seed: tuple[float, float] | None = None,
    robot_radius: float = 0.0525,
    max_hits_per_line: int = 100_000,
) -> OccupancyGrid:
    """The occupancy grid of a scene's horizontal slice at its sensor height.

    Rays run along every row of cell centres in ``+x`` and ``-x`` and every
    column in ``+y`` and ``-y``; after each hit a ray restarts just past it,
    so it finds every surface on its line. The cell just behind each hit
    point is occupied. Bullet ignores a convex shape a ray starts inside, so
    this marks the surfaces, not solid interiors; where two occupied cells
    touch only at a corner, one of the two cells between them is also marked,
    so no ray on the grid slips through a diagonal wall.

    Parameters
    ----------
    scene : Scene, MapScene or FileScene
    resolution : float
        Cell side (m), > 0.
    bounds : (x_min, x_max, y_min, y_max) or None
        Region to map; default the bounding boxes of the bodies that reach the
        sensor's height, plus one cell (for a static mesh, whose box Bullet
        makes infinite, the extent of 720 rays of 1 km from the origin).
    free_seed : (x, y) or None
        If given, only the free cells connected to this point's cell are
        free and the other unoccupied cells unknown (what the robot can reach).
    robot_radius : float
        For the grid's validity.
    max_hits_per_line : int
        Guard against a scene with unbounded hits along one line.

    Returns
    -------
    OccupancyGrid

    Raises
    ------
    ValueError
        Before any ray is cast: what :func:`slice_shape` refuses.
    """
    if bounds is None:
        require_resolution("resolution", resolution)
        x_min, x_max, y_min, y_max = _scene_bounds(scene)
        bounds = (x_min - resolution, x_max + resolution, y_min - resolution, y_max + resolution)
    (x_min, x_max, y_min, y_max), (width, height) = slice_shape(resolution, bounds)
    occupied = np.zeros((height, width), dtype=bool)
    nudge = 1e-3 * resolution
    z = scene.sensor_height
    for starts, stops, heading in _slice_lines((x_min, y_min), (width, height), resolution):
        direction = np.array(heading)
        current = starts.copy()
        active = np.arange(len(starts))
        for _ in range(max_hits_per_line):
            if active.size == 0:
                break
            ray_starts = np.column_stack((current[active], np.full(active.size, z)))
            ray_ends = np.column_stack((stops[active], np.full(active.size, z)))
            bodies, fractions = scene.ray_test(ray_starts, ray_ends)
            hit = bodies >= 0
            hit &= bodies != getattr(scene, "robot_id", -2)
            points = current[active] + fractions[:, None] * (stops[active] - current[active])
            inside = points[hit] + nudge * direction
            columns = np.floor((inside[:, 0] - x_min) / resolution).astype(int)
            rows = np.floor((inside[:, 1] - y_min) / resolution).astype(int)
            keep = (columns >= 0) & (columns < width) & (rows >= 0) & (rows < height)
            occupied[rows[keep], columns[keep]] = True
            current[active[hit]] = points[hit] + nudge * direction
            active = active[hit]
    # Close diagonal gaps: cells touching only at a corner get one of the two cells between them.
    diagonal = occupied[:-1, :-1] & occupied[1:, 1:] & ~occupied[1:, :-1] & ~occupied[:-1, 1:]
    anti = occupied[1:, :-1] & occupied[:-1, 1:] & ~occupied[:-1, :-1] & ~occupied[1:, 1:]
    occupied[1:, :-1] |= diagonal
    occupied[:-1, :-1] |= anti
    cells = np.where(occupied, OCCUPIED, FREE).astype(np.int8)
    if free_seed is not None:
        column = int(math.floor((free_seed[0] - x_min) / resolution))
        row = int(math.floor((free_seed[1] - y_min) / resolution))
        if not (0 <= column < width and 0 <= row < height) or occupied[row, column]:
            raise ValueError(f"free_seed {tuple(free_seed)} is not in a free cell of the sliced grid")
        labels, _ = ndimage.label(~occupied)
        cells[(labels != labels[row, column]) & ~occupied] = UNKNOWN
    return OccupancyGrid(cells, resolution, (x_min, y_min), robot_radius)
