"""Recorded logs: ROS bags and CSV files in, :class:`~filter_zoo.world.recording.Recording` out.

A log is read into :class:`LogStreams` (time-stamped scans, odometry poses and,
when there is one, a ground-truth pose stream), then
:func:`~filter_zoo.world.logs.convert.recording_from_log` turns it into a
recording: odometry interpolated at each scan's stamp and turned into the
motion model's input, beams at or beyond ``range_max`` (or NaN / inf) into "no
return", the scan's angles into the rangefinder. :func:`write_bag`
(:mod:`~filter_zoo.world.logs.bag_export`) goes the other way, a ROS 1 bag file
or a ROS 2 bag folder that ROS tools play, so a simulated recording can be
replayed in ROS.
"""

from __future__ import annotations

from filter_zoo.world.logs.bag_export import write_bag
from filter_zoo.world.logs.convert import recording_from_log
from filter_zoo.world.logs.csv_log import read_csv_log, write_csv_log
from filter_zoo.world.logs.rosbag import read_bag
from filter_zoo.world.logs.source import read_log
from filter_zoo.world.logs.streams import LogError, LogStreams, PoseStream, ScanStream

__all__ = [
    "LogError",
    "LogStreams",
    "PoseStream",
    "ScanStream",
    "read_bag",
    "read_csv_log",
    "read_log",
    "recording_from_log",
    "write_bag",
    "write_csv_log",
]
