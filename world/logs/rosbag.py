"""Reading ROS 1 and ROS 2 bags (sqlite3 and MCAP storage) through the pure-Python ``rosbags`` library.

Writing is :mod:`~filter_zoo.world.logs.bag_export`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.world.logs.repair import RawLog, RawStream, RepairLimits, repair_log
from filter_zoo.world.logs.streams import LogError, LogStreams, check_laser_offset, check_scan_layout

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
TF_TYPE = "tf2_msgs/msg/TFMessage"


def _stamp(header, fallback_ns: int) -> int:
    """Header stamp in integer nanoseconds; the bag's receive time where the header carries none.

    Kept as integers until an origin is subtracted: a float of seconds since 1970 has
    a resolution of about 0.24 us, which would leak into every step's ``dt``.
    """
    stamp = header.stamp
    if stamp.sec == 0 and stamp.nanosec == 0:
        return int(fallback_ns)
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)


def _yaw(orientation) -> float:
    """Heading of a quaternion about the vertical axis."""
    return math.atan2(
        2.0 * (orientation.w * orientation.z + orientation.x * orientation.y),
        1.0 - 2.0 * (orientation.y * orientation.y + orientation.z * orientation.z),
    )


def _pose_of(message, msgtype: str):
    pose = message.pose.pose if msgtype == ODOMETRY_TYPE else message.pose
    return pose.position.x, pose.position.y, _yaw(pose.orientation)


class _Bag:
    """One reading interface over ROS 2 bag folders and ROS 1 ``.bag`` files.

    ``rosbags``' AnyReader tells the two apart by the ``.bag`` suffix, but ROS 2 bag
    folders are often named ``*.bag`` too, so a folder is always read as ROS 2.
    """

    def __init__(self, path: Path) -> None:
        from rosbags.typesys import Stores, get_typestore

        self._reader: Any
        self._deserialize: Callable[[Any, str], Any] | None

        if not path.exists():
            raise LogError(f"{path}: no such bag")
        if path.is_dir():
            from rosbags.rosbag2 import Reader

            self._reader = Reader(path)
            self._typestore = get_typestore(Stores.ROS2_HUMBLE)
            self._deserialize = self._typestore.deserialize_cdr
        else:
            from rosbags.highlevel import AnyReader

            self._reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS1_NOETIC))
            self._deserialize = None

    def __enter__(self) -> _Bag:
        self._reader.__enter__()
        if self._deserialize is None:
            self._deserialize = self._reader.deserialize
        return self

    def __exit__(self, *exc_info) -> None:
        self._reader.__exit__(*exc_info)

    def topics(self) -> dict[str, str]:
        """Topic name -> message type."""
        return {connection.topic: connection.msgtype for connection in self._reader.connections}

    def messages(self, topics: list[str]):
        """``(topic, msgtype, bag timestamp in ns, message)`` in time order."""
        connections = [connection for connection in self._reader.connections if connection.topic in topics]
        deserialize = self._deserialize
        assert deserialize is not None, "messages() is only called inside the bag's with-block"
        for connection, timestamp, raw in self._reader.messages(connections=connections):
            yield connection.topic, connection.msgtype, timestamp, deserialize(raw, connection.msgtype)


def _open_bag(path: Path) -> _Bag:
    try:
        return _Bag(path)
    except LogError:
        raise
    except Exception as error:
        raise LogError(f"{path}: not a readable ROS bag ({type(error).__name__}: {error})") from None


def read_bag(
    path: str | os.PathLike,
    *,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
    truth_topic: str | None = None,
    laser_offset: tuple[float, float, float] | None = None,
    laser_frame: str | None = None,
    strict: bool = False,
    limits: RepairLimits | None = None,
) -> LogStreams:
    """Read scans, odometry and (optionally) ground truth from a ROS 1 or ROS 2 bag, then repair them.

    Parameters
    ----------
    path
        A ROS 1 ``.bag`` file or a ROS 2 bag folder (sqlite3 or MCAP storage).
    scan_topic, odom_topic
        ``sensor_msgs/LaserScan`` and ``nav_msgs/Odometry`` topics.
    truth_topic
        Optional ground truth, ``nav_msgs/Odometry`` or ``geometry_msgs/PoseStamped``.
    laser_offset
        The laser's ``(x, y, yaw)`` in the base frame. When ``None`` it is read from
        ``/tf_static`` (the transform whose child is the scans' frame), or taken as zero.
    laser_frame
        Child frame to look up in ``/tf_static``; defaults to the scans' ``frame_id``.
    strict, limits
        As :func:`~filter_zoo.world.logs.repair.repair_log` (messages are named by
        their index in their topic).

    Raises
    ------
    LogError
        A missing topic, an empty stream, a beam layout that is implausible or
        changes mid-log, an implausible laser offset, what the repair refuses, or
        a file ``rosbags`` cannot read; the message names the bag.
    """
    path = Path(path)
    source = str(path)
    wanted = {scan_topic: "scan", odom_topic: "odometry"}
    if truth_topic:
        wanted[truth_topic] = "ground truth"
    expected = {scan_topic: (SCAN_TYPE,), odom_topic: (ODOMETRY_TYPE,), truth_topic: (ODOMETRY_TYPE, POSE_TYPE)}
    try:
        with _open_bag(path) as bag:
            topics = bag.topics()
            for topic, role in wanted.items():
                if topic not in topics:
                    present = ", ".join(sorted(topics)) or "none"
                    raise LogError(f"{source}: no {role} topic {topic!r} (topics in the bag: {present})")
                if topics[topic] not in expected[topic]:
                    raise LogError(
                        f"{source}: topic {topic!r} holds {topics[topic]}, expected {' or '.join(expected[topic])}"
                    )
            chosen = list(wanted)
            if "/tf_static" in topics and laser_offset is None:
                chosen.append("/tf_static")
            scans: list[np.ndarray] = []
            scan_stamps: list[int] = []
            scan_meta: tuple[float, float, float, float] | None = None
            scan_frame = ""
            streams: dict[str, tuple[list[int], list[tuple[float, float, float]]]] = {
                odom_topic: ([], []),
                **({truth_topic: ([], [])} if truth_topic else {}),
            }
            static: dict[str, tuple[float, float, float]] = {}
            for topic, msgtype, timestamp, message in bag.messages(chosen):
                if topic == scan_topic:
                    meta = (
                        float(message.angle_min),
                        float(message.angle_increment),
                        float(message.range_min),
                        float(message.range_max),
                    )
                    ranges = np.asarray(message.ranges, dtype=np.float64)
                    if scan_meta is None:
                        scan_meta, scan_frame = meta, message.header.frame_id
                        check_scan_layout(*meta, len(ranges), f"{source}: scan 0")
                    elif len(ranges) != scans[0].shape[0]:
                        raise LogError(
                            f"{source}: scan {len(scans)} has {len(ranges)} beams where the first had "
                            f"{scans[0].shape[0]}; a log must keep one beam layout"
                        )
                    elif meta[:2] != scan_meta[:2]:
                        index = 0 if meta[0] != scan_meta[0] else 1
                        raise LogError(
                            f"{source}: scan {len(scans)} has {('angle_min', 'angle_increment')[index]} "
                            f"{meta[index]} where the first had {scan_meta[index]}; a log must keep one beam layout"
                        )
                    scans.append(ranges)
                    scan_stamps.append(_stamp(message.header, timestamp))
                elif topic == "/tf_static":
                    for transform in message.transforms:
                        t = transform.transform
                        static[transform.child_frame_id] = (t.translation.x, t.translation.y, _yaw(t.rotation))
                else:
                    stamps, poses = streams[topic]
                    stamps.append(_stamp(message.header, timestamp))
                    poses.append(_pose_of(message, msgtype))
    except LogError:
        raise
    except Exception as error:  # rosbags raises many types on damaged files; all mean "unreadable"
        raise LogError(f"{source}: not a readable ROS bag ({type(error).__name__}: {error})") from None
    if not scans or scan_meta is None:
        raise LogError(f"{source}: the scan topic {scan_topic!r} holds no messages")
    if not streams[odom_topic][0]:
        raise LogError(f"{source}: the odometry topic {odom_topic!r} holds no messages")
    origin = min(min(scan_stamps), *(min(stamps) for stamps, _ in streams.values() if stamps))

    def seconds(stamps: list[int]) -> np.ndarray:
        return (np.asarray(stamps, dtype=np.int64) - origin) * 1e-9

    def raw(stamps: list[int], values: Any, what: str) -> RawStream:
        return RawStream(seconds(stamps), np.arange(len(stamps)), np.asarray(values, dtype=float), what)

    truth = None
    if truth_topic:
        truth = raw(*streams[truth_topic], "ground-truth")
    offset = laser_offset
    if offset is None:
        frame = laser_frame or scan_frame
        try:
            offset = tuple(check_laser_offset(static.get(frame, (0.0, 0.0, 0.0)), f"/tf_static {frame!r}").tolist())
        except ValueError as error:
            raise LogError(f"{source}: {error}") from None
    log = RawLog(
        scans=raw(scan_stamps, np.vstack(scans), "scan"),
        scan_layout=scan_meta,
        odometry=raw(*streams[odom_topic], "odometry"),
        truth=truth,
        laser_offset=np.asarray(offset, dtype=float),
        source=source,
        time_origin=origin * 1e-9,
    )
    return repair_log(log, strict=strict, limits=limits)
