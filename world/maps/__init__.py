"""Maps beyond the assignment's arena: polygon maps, occupancy grids (ROS map_server format), the office example."""

from __future__ import annotations

from filter_zoo.world.maps.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from filter_zoo.world.maps.map_server import read_map_server, write_map_server
from filter_zoo.world.maps.office import office_grid
from filter_zoo.world.maps.polygon import PolygonMap
from filter_zoo.world.maps.protocol import DifferentiableMap, Map, require_map

__all__ = [
    "DifferentiableMap",
    "FREE",
    "Map",
    "OCCUPIED",
    "OccupancyGrid",
    "PolygonMap",
    "UNKNOWN",
    "office_grid",
    "read_map_server",
    "require_map",
    "write_map_server",
]
