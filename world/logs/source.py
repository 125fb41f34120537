"""One entry point for every log format: a ROS bag, a ROS 2 bag folder, or a folder in the CSV layout."""

from __future__ import annotations

import os
from pathlib import Path

from filter_zoo.world.logs.csv_log import read_csv_log
from filter_zoo.world.logs.rosbag import read_bag
from filter_zoo.world.logs.streams import LogStreams


def read_log(
    path: str | os.PathLike,
    *,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
    truth_topic: str | None = None,
    laser_offset: tuple[float, float, float] | None = None,
) -> LogStreams:
    """Read ``path``: a folder holding ``scans.csv`` is the CSV layout (with ``truth.csv`` if present),
    anything else a ROS 1 or ROS 2 bag (topics as given; see :func:`~filter_zoo.world.logs.read_bag`)."""
    path = Path(path)
    if path.is_dir() and (path / "scans.csv").exists():
        truth = path / "truth.csv"
        return read_csv_log(
            path / "scans.csv",
            path / "odometry.csv",
            truth if truth.exists() else None,
            laser_offset=laser_offset or (0.0, 0.0, 0.0),
        )
    return read_bag(
        path, scan_topic=scan_topic, odom_topic=odom_topic, truth_topic=truth_topic, laser_offset=laser_offset
    )
