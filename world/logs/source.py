"""One entry point for every log format: a CARMEN log, a ROS bag, a ROS 2 bag folder, or a folder in the CSV layout."""

from __future__ import annotations

import os
from pathlib import Path

from filter_zoo.world.logs.carmen import is_carmen, read_carmen
from filter_zoo.world.logs.csv_log import read_csv_log
from filter_zoo.world.logs.repair import RepairLimits
from filter_zoo.world.logs.rosbag import read_bag
from filter_zoo.world.logs.streams import LogError, LogStreams, check_laser_offset


def read_log(
    path: str | os.PathLike,
    *,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
    truth_topic: str | None = None,
    laser_offset: tuple[float, float, float] | None = None,
    strict: bool = False,
    limits: RepairLimits | None = None,
) -> LogStreams:
    """Read and repair ``path`` (:mod:`filter_zoo.world.logs.repair`; ``strict`` refuses any repair).

    A ``.log`` / ``.clf`` file (gzip or not) is a CARMEN log
    (:func:`~filter_zoo.world.logs.carmen.read_carmen`: ``scan_topic`` other than
    ``/scan`` names the laser kind, ``truth_topic`` is ``laser-pose`` or
    ``truepos``); a folder holding ``scans.csv`` is the CSV layout (with
    ``truth.csv`` if present); anything else a ROS 1 or ROS 2 bag (topics as
    given; see :func:`~filter_zoo.world.logs.read_bag`).

    Raises
    ------
    LogError
        Naming the file: an implausible ``laser_offset`` or anything its reader refuses.
    """
    path = Path(path)
    if laser_offset is not None:
        try:
            laser_offset = tuple(check_laser_offset(laser_offset, f"{path}: laser_offset").tolist())
        except ValueError as error:
            raise LogError(str(error)) from None
    if is_carmen(path):
        return read_carmen(
            path,
            scan=None if scan_topic == "/scan" else scan_topic,
            truth=truth_topic,
            laser_offset=laser_offset,
            strict=strict,
            limits=limits,
        )
    if path.is_dir() and (path / "scans.csv").exists():
        truth = path / "truth.csv"
        return read_csv_log(
            path / "scans.csv",
            path / "odometry.csv",
            truth if truth.exists() else None,
            laser_offset=laser_offset or (0.0, 0.0, 0.0),
            strict=strict,
            limits=limits,
        )
    return read_bag(
        path,
        scan_topic=scan_topic,
        odom_topic=odom_topic,
        truth_topic=truth_topic,
        laser_offset=laser_offset,
        strict=strict,
        limits=limits,
    )
