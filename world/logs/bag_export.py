"""Bags ROS tools play as they expect: ROS 1 ``.bag`` files and ROS 2 bag folders, through ``rosbags``.

:func:`write_bag` writes a log's streams as

* a **ROS 1 bag file** when the name ends in ``.bag`` (``rosbags``' ``AnyReader``
  and ROS 1's tools read ``*.bag`` as ROS 1), with ``/tf_static`` latched;
* a **ROS 2 bag folder** otherwise, MCAP storage by default (``sqlite3`` on
  request), whose ``metadata.yaml`` is rosbag2's version 8: QoS profiles as a
  YAML string with integer enums, which ``ros2 bag info`` and ``ros2 bag play``
  read on Humble and on Jazzy alike (Humble cannot read version 9's sequence);
  ``/tf_static`` is offered reliable and transient-local, as tf2's static
  broadcaster offers it, so late subscribers (RViz, amcl) get the laser's
  transform; every other topic reliable and volatile. ``ros_distro`` is
  :data:`ROS_DISTRO`, the distro whose message definitions the bag uses.

Topics: ``/scan`` (``sensor_msgs/LaserScan``, frame ``laser``), ``/odom``
(``nav_msgs/Odometry``, ``odom`` -> ``base_link``, with the twist's covariance
from the odometry noise model and the pose's propagated along the dead
reckoning), ``/tf`` (the same ``odom`` -> ``base_link`` transforms),
``/tf_static`` (``base_link`` -> ``laser``) and, when there is one, the ground
truth (``geometry_msgs/PoseStamped`` in ``map``). Stamps are the streams' own
times after ``start_ns`` (integer nanoseconds since the epoch). The bag is
written in a temporary folder beside its name and renamed into place, so a
failure leaves nothing.
"""

from __future__ import annotations

import calendar
import datetime
import math
import os
import shutil
import tempfile
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.world.kinematics import unicycle_jacobians
from filter_zoo.world.logs.rosbag import ODOMETRY_TYPE, POSE_TYPE, SCAN_TYPE, TF_TYPE
from filter_zoo.world.logs.streams import LogError, LogStreams
from filter_zoo.world.sensors.noise import OdometryNoise

STORAGES = ("mcap", "sqlite3", "ros1")
#: The distro whose message definitions (``rosbags``' Humble type store) the ROS 2 bags use.
ROS_DISTRO = "humble"
#: Where a recording without a clock of its own (a simulation) starts: 2025-01-01T00:00:00Z (ns).
DEFAULT_START_NS = calendar.timegm((2025, 1, 1, 0, 0, 0)) * 10**9
#: ROS 1's tf2_msgs/TFMessage.
TF1_DEFINITION = "geometry_msgs/TransformStamped[] transforms"
#: rmw's "infinite" duration, as ``ros2 bag record`` stores it for deadline, lifespan and lease.
_INFINITE = (9223372036, 854775807)
#: Rows and columns of (x, y, yaw) in a ROS 6 x 6 covariance (x, y, z, roll, pitch, yaw).
_PLANAR = np.array([0, 1, 5])


def parse_start_time(text: str) -> int:
    """``--start-time``: seconds since the epoch (``1700000000.5``) or ISO 8601 (``2024-05-01T12:00:00Z``), in ns.

    An ISO time without a zone is UTC.

    Raises
    ------
    ValueError
        Naming the text.
    """
    try:
        seconds = Decimal(text)
        if not seconds.is_finite() or seconds < 0:
            raise ValueError
        return int(seconds * 10**9)
    except (InvalidOperation, ValueError):
        pass
    try:
        moment = datetime.datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        raise ValueError(
            f"start time must be seconds since the epoch or an ISO 8601 time (2025-01-01T00:00:00Z), got {text!r}"
        ) from None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=datetime.timezone.utc)
    delta = moment - datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc)
    if delta.total_seconds() < 0:
        raise ValueError(f"start time must not be before 1970, got {text!r}")
    return (delta.days * 86_400 + delta.seconds) * 10**9 + delta.microseconds * 1000


def storage_for(path: Path, storage: str | None) -> str:
    """The storage a bag at ``path`` gets: ``ros1`` for ``*.bag``, else ``storage`` or ``mcap``.

    Raises
    ------
    LogError
        A ROS 2 storage asked for a ``*.bag`` name or ``ros1`` for another name (readers tell
        the two apart by that suffix), or an unknown storage.
    """
    if storage is not None and storage not in STORAGES:
        raise LogError(f"storage must be one of {list(STORAGES)}, got {storage!r}")
    is_bag = path.suffix == ".bag"
    if storage == "ros1" and not is_bag:
        raise LogError(f"{path}: a ROS 1 bag's name must end in .bag")
    if storage in ("mcap", "sqlite3") and is_bag:
        raise LogError(
            f"{path}: a name ending in .bag is read as a ROS 1 bag file; name the ROS 2 bag folder without it"
        )
    return "ros1" if is_bag else storage or "mcap"


def odometry_covariances(
    streams: LogStreams, velocities: np.ndarray, noise: OdometryNoise
) -> tuple[np.ndarray, np.ndarray]:
    """Pose covariances (N, 3, 3) of the dead reckoning and twist covariances (N, 2, 2), from ``noise``.

    The twist's is ``noise.covariance(u, w)``; the pose's starts at zero and
    grows as ``F P F^T + G M G^T`` along the odometry poses, each step's
    ``(u, w)`` held over the time to the next message.
    """
    poses, stamps = streams.odometry.poses, streams.odometry.stamps
    twist = np.array([noise.covariance(float(u), float(w)) for u, w in velocities[: len(poses)]])
    pose = np.zeros((len(poses), 3, 3))
    for k in range(len(poses) - 1):  # a recursion: each covariance depends on the one before
        u, w = velocities[k]
        F, G = unicycle_jacobians(poses[k], float(u), float(w), float(stamps[k + 1] - stamps[k]))
        pose[k + 1] = F @ pose[k] @ F.T + G @ twist[k] @ G.T
    return pose, twist


def _ros_covariance(planar: np.ndarray) -> np.ndarray:
    """A (3, 3) covariance of (x, y, yaw) as ROS's 36 row-major entries; z, roll, pitch exactly known (0)."""
    full = np.zeros((6, 6))
    full[np.ix_(_PLANAR, _PLANAR)] = planar
    return full.ravel()


def _qos(depth: int, transient_local: bool) -> Any:
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    infinite = QosTime(*_INFINITE)
    durability = QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE,
        durability,
        infinite,
        infinite,
        QosLiveliness.AUTOMATIC,
        infinite,
        False,
    )


class _Messages:
    """The bag's messages, built with one type store (ROS 1's or ROS 2's)."""

    def __init__(self, ros1: bool, start_ns: int) -> None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.ros1 = ros1
        self.typestore = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        if ros1 and TF_TYPE not in self.typestore.types:
            # rosbags' noetic store lacks tf2_msgs; this definition has ROS 1's md5 (94810edd...).
            self.typestore.register(get_types_from_msg(TF1_DEFINITION, TF_TYPE))
        self.types = self.typestore.types
        self.start_ns = start_ns
        self.items: list[tuple[int, str, str, Any]] = []  # (stamp ns, topic, type, message)

    def stamp(self, seconds: float) -> int:
        return self.start_ns + round(float(seconds) * 1e9)

    def header(self, seconds: float, frame: str, sequence: int) -> Any:
        nanoseconds = self.stamp(seconds)
        time = self.types["builtin_interfaces/msg/Time"](sec=nanoseconds // 10**9, nanosec=nanoseconds % 10**9)
        return self.types["std_msgs/msg/Header"](**({"seq": sequence} if self.ros1 else {}), stamp=time, frame_id=frame)

    def quaternion(self, yaw: float) -> Any:
        return self.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))

    def vector(self, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
        return self.types["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))

    def pose(self, x: float, y: float, yaw: float) -> Any:
        point = self.types["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0)
        return self.types["geometry_msgs/msg/Pose"](position=point, orientation=self.quaternion(yaw))

    def transform(self, seconds: float, parent: str, child: str, pose: np.ndarray, sequence: int) -> Any:
        return self.types["geometry_msgs/msg/TransformStamped"](
            header=self.header(seconds, parent, sequence),
            child_frame_id=child,
            transform=self.types["geometry_msgs/msg/Transform"](
                translation=self.vector(pose[0], pose[1]), rotation=self.quaternion(float(pose[2]))
            ),
        )

    def add(self, seconds: float, topic: str, msgtype: str, message: Any) -> None:
        self.items.append((self.stamp(seconds), topic, msgtype, message))


def _build(
    streams: LogStreams,
    ros1: bool,
    start_ns: int,
    topics: tuple[str, str, str],
    velocities: np.ndarray | None,
    odometry_noise: OdometryNoise | None,
) -> _Messages:
    scan_topic, odom_topic, truth_topic = topics
    out = _Messages(ros1, start_ns)
    types = out.types
    scans = streams.scans
    for index, (stamp, ranges) in enumerate(zip(scans.stamps, scans.ranges, strict=True)):
        scan = types[SCAN_TYPE](
            header=out.header(stamp, "laser", index),
            angle_min=scans.angle_min,
            angle_max=scans.angle_min + scans.angle_increment * (len(ranges) - 1),
            angle_increment=scans.angle_increment,
            time_increment=0.0,
            scan_time=0.0,
            range_min=scans.range_min,
            range_max=scans.range_max,
            ranges=np.asarray(ranges, dtype=np.float32),
            intensities=np.zeros(0, dtype=np.float32),
        )
        out.add(stamp, scan_topic, SCAN_TYPE, scan)
    count = len(streams.odometry.stamps)
    inputs = np.zeros((count, 2)) if velocities is None else np.asarray(velocities, dtype=float)
    inputs = inputs[np.minimum(np.arange(count), len(inputs) - 1)]
    if odometry_noise is not None:
        pose_covariances, twist_covariances = odometry_covariances(streams, inputs, odometry_noise)
    else:
        pose_covariances, twist_covariances = np.zeros((count, 3, 3)), np.zeros((count, 2, 2))
    for index, (stamp, pose) in enumerate(zip(streams.odometry.stamps, streams.odometry.poses, strict=True)):
        u, w = inputs[index]
        twist = np.zeros((3, 3))
        twist[np.ix_([0, 2], [0, 2])] = twist_covariances[index]  # (u, w) are x and yaw of the twist
        odometry = types[ODOMETRY_TYPE](
            header=out.header(stamp, "odom", index),
            child_frame_id="base_link",
            pose=types["geometry_msgs/msg/PoseWithCovariance"](
                pose=out.pose(*pose), covariance=_ros_covariance(pose_covariances[index])
            ),
            twist=types["geometry_msgs/msg/TwistWithCovariance"](
                twist=types["geometry_msgs/msg/Twist"](linear=out.vector(u), angular=out.vector(z=w)),
                covariance=_ros_covariance(twist),
            ),
        )
        out.add(stamp, odom_topic, ODOMETRY_TYPE, odometry)
        transform = out.transform(stamp, "odom", "base_link", pose, index)
        out.add(stamp, "/tf", TF_TYPE, types[TF_TYPE](transforms=[transform]))
    if streams.truth is not None:
        for index, (stamp, pose) in enumerate(zip(streams.truth.stamps, streams.truth.poses, strict=True)):
            message = types[POSE_TYPE](header=out.header(stamp, "map", index), pose=out.pose(*pose))
            out.add(stamp, truth_topic, POSE_TYPE, message)
    first = min(scans.stamps[0], streams.odometry.stamps[0])
    laser = out.transform(first, "base_link", "laser", np.asarray(streams.laser_offset, dtype=float), 0)
    out.items.insert(0, (out.stamp(first), "/tf_static", TF_TYPE, types[TF_TYPE](transforms=[laser])))
    out.items.sort(key=lambda item: item[0])  # stable: /tf_static stays ahead of messages with its stamp
    return out


def _set_ros_distro(folder: Path) -> None:
    """``metadata.yaml``'s ``ros_distro``: :data:`ROS_DISTRO` instead of the writer's name."""
    import yaml

    path = folder / "metadata.yaml"
    metadata = yaml.safe_load(path.read_text(encoding="utf-8"))
    metadata["rosbag2_bagfile_information"]["ros_distro"] = ROS_DISTRO
    path.write_text(yaml.safe_dump(metadata, sort_keys=False), encoding="utf-8")


def write_bag(
    streams: LogStreams,
    path: str | os.PathLike,
    *,
    storage: str | None = None,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
    truth_topic: str = "/ground_truth",
    velocities: np.ndarray | None = None,
    odometry_noise: OdometryNoise | None = None,
    start_ns: int | None = None,
) -> Path:
    """Write ``streams`` as a bag (see the module docstring).

    Parameters
    ----------
    streams : LogStreams
    path : path
        ``*.bag``: a ROS 1 bag file; any other name: a ROS 2 bag folder. Must not exist.
    storage : {"mcap", "sqlite3", "ros1"} or None
        ``None``: by the name (:func:`storage_for`).
    scan_topic, odom_topic, truth_topic : str
    velocities : numpy.ndarray, shape (N, 2), optional
        Each odometry message's ``(u, w)`` (the last one repeated if short).
    odometry_noise : OdometryNoise, optional
        The noise model the odometry's covariances come from (zeros without it).
    start_ns : int, optional
        Absolute time of stamp 0 (ns since the epoch); default ``streams.time_origin``.

    Raises
    ------
    LogError
        If ``path`` exists already, or the storage does not fit the name.
    """
    path = Path(path)
    if path.exists():
        raise LogError(f"{path}: exists already; a bag is never overwritten")
    chosen = storage_for(path, storage)
    ros1 = chosen == "ros1"
    start = round(streams.time_origin * 1e9) if start_ns is None else int(start_ns)
    built = _build(streams, ros1, start, (scan_topic, odom_topic, truth_topic), velocities, odometry_noise)
    serialize = built.typestore.serialize_ros1 if ros1 else built.typestore.serialize_cdr
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    target = staging / path.name
    try:
        if ros1:
            from rosbags.rosbag1 import Writer as Ros1Writer

            writer: Any = Ros1Writer(target)
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer

            plugin = StoragePlugin.MCAP if chosen == "mcap" else StoragePlugin.SQLITE3
            writer = Writer(target, version=8, storage_plugin=plugin)
        with writer:
            connections = {}
            for _, topic, msgtype, _ in built.items:
                if topic in connections:
                    continue
                static = topic == "/tf_static"
                if ros1:
                    connections[topic] = writer.add_connection(
                        topic, msgtype, typestore=built.typestore, callerid="/filter_zoo", latching=int(static)
                    )
                else:
                    profile = _qos(1 if static else 100 if topic == "/tf" else 10, static)
                    connections[topic] = writer.add_connection(
                        topic, msgtype, typestore=built.typestore, offered_qos_profiles=[profile]
                    )
            for stamp, topic, msgtype, message in built.items:
                writer.write(connections[topic], stamp, serialize(message, msgtype))
        if not ros1:
            _set_ros_distro(target)
        os.replace(target, path)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return path
