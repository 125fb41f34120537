"""Time-stamped streams read from a log, before they become a recording."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

MAX_BEAMS = 10_000
#: Largest laser offset (m) from the base accepted on either axis: far above any robot's, low enough to catch a typo.
MAX_LASER_OFFSET = 5.0
#: Largest ``range_max`` (m) a log may declare; planar lidars reach about 100 m.
MAX_RANGE = 1000.0


class LogError(ValueError):
    """A log that cannot be turned into a recording; the message names the log and the problem."""


@dataclass(frozen=True)
class ScanStream:
    """Laser scans as ``sensor_msgs/LaserScan`` describes them.

    Attributes
    ----------
    stamps : numpy.ndarray, shape (T,)
        Scan times (s), strictly increasing.
    ranges : numpy.ndarray, shape (T, B)
        Readings (m) as logged; :func:`~filter_zoo.world.logs.convert.recording_from_log`
        turns values outside ``[range_min, range_max)`` and non-finite values into "no return".
    angle_min, angle_increment : float
        Beam ``i`` points at ``angle_min + i * angle_increment`` (rad) in the laser frame.
    range_min, range_max : float
        The sensor's valid interval (m).
    """

    stamps: np.ndarray
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float

    @property
    def angles(self) -> np.ndarray:
        """Beam angles (rad), shape (B,)."""
        return self.angle_min + self.angle_increment * np.arange(self.ranges.shape[1])

    def checked(self, source: str) -> ScanStream:
        """This stream, once :func:`check_scan_stream` accepts it (``LogError`` naming ``source`` otherwise)."""
        check_scan_stream(self, source)
        return self


@dataclass(frozen=True)
class PoseStream:
    """Planar poses with their stamps: ``stamps`` (N,), ``poses`` (N, 3) as ``(x, y, yaw)``."""

    stamps: np.ndarray
    poses: np.ndarray

    def checked(self, what: str, source: str) -> PoseStream:
        """This stream, once :func:`check_pose_stream` accepts it (``LogError`` naming ``what`` and ``source``)."""
        check_pose_stream(self, what, source)
        return self


@dataclass(frozen=True)
class LogStreams:
    """Everything read from one log.

    Attributes
    ----------
    scans : ScanStream
    odometry : PoseStream
        The odometry frame's poses of the robot base (``nav_msgs/Odometry``).
    truth : PoseStream or None
        Ground-truth poses of the base in the map frame, if the log has them.
    laser_offset : numpy.ndarray, shape (3,)
        The laser's pose ``(x, y, yaw)`` in the base frame.
    source : str
        Where the log came from (for messages).
    time_origin : float
        The absolute time (s since the epoch, or the log's own clock) that every
        stream's ``stamps`` are relative to. Stamps are kept relative so that float
        seconds keep nanosecond resolution.
    repairs : RepairReport or None
        What :func:`~filter_zoo.world.logs.repair.repair_log` changed (``None``: not read from a file).
    odometry_is_reference : bool
        The odometry is the reference trajectory itself (a scan-matched "corrected"
        log), not wheel odometry; see :mod:`filter_zoo.world.logs.drift`.
    """

    scans: ScanStream
    odometry: PoseStream
    truth: PoseStream | None
    laser_offset: np.ndarray
    source: str
    time_origin: float = 0.0
    # A RepairReport (world.logs.repair, which reads these streams: typed loosely to keep the import one way).
    repairs: Any = None
    odometry_is_reference: bool = False


def check_pose_stream(stream: PoseStream, what: str, source: str) -> None:
    """Refuse empty, non-finite or non-increasing pose streams, naming the stream."""
    if len(stream.stamps) == 0:
        raise LogError(f"{source}: the {what} stream is empty")
    if not np.all(np.isfinite(stream.poses)) or not np.all(np.isfinite(stream.stamps)):
        raise LogError(f"{source}: the {what} stream holds non-finite poses or stamps")
    steps = np.diff(stream.stamps)
    if np.any(steps <= 0):
        index = int(np.argmax(steps <= 0)) + 1
        raise LogError(
            f"{source}: {what} stamps are not increasing at message {index} "
            f"({stream.stamps[index - 1]:.9f} s then {stream.stamps[index]:.9f} s)"
        )


def check_scan_stream(scans: ScanStream, source: str) -> None:
    """Refuse scans that no rangefinder can describe, naming the problem."""
    if len(scans.stamps) < 2:
        raise LogError(f"{source}: the scan stream holds {len(scans.stamps)} scans; at least 2 are needed")
    check_pose_stream(PoseStream(scans.stamps, np.zeros((len(scans.stamps), 3))), "scan", source)
    check_scan_layout(
        scans.angle_min, scans.angle_increment, scans.range_min, scans.range_max, scans.ranges.shape[1], source
    )


def check_scan_layout(
    angle_min: Any, angle_increment: Any, range_min: Any, range_max: Any, beams: int, source: str
) -> None:
    """Refuse a beam layout no planar lidar has, naming ``source`` and the field.

    Every value finite; ``angle_min`` in [-2 pi, 2 pi]; ``angle_increment`` > 0
    (unless there is one beam) with the beams spanning at most 2 pi;
    ``range_min`` >= 0; ``range_max`` above it and at most :data:`MAX_RANGE`.
    """
    if not 1 <= beams <= MAX_BEAMS:
        raise LogError(f"{source}: scans have {beams} beams; between 1 and {MAX_BEAMS} are supported")
    for name, value in (
        ("angle_min", angle_min),
        ("angle_increment", angle_increment),
        ("range_min", range_min),
        ("range_max", range_max),
    ):
        if not math.isfinite(value):
            raise LogError(f"{source}: {name} must be finite, got {value}")
    if abs(angle_min) > 2 * math.pi:
        raise LogError(f"{source}: angle_min must be in [-2 pi, 2 pi] rad, got {angle_min}")
    if not (angle_increment > 0 or beams == 1):
        raise LogError(f"{source}: angle_increment must be positive, got {angle_increment}")
    if angle_increment * (beams - 1) > 2 * math.pi + 1e-6:
        raise LogError(f"{source}: {beams} beams of angle_increment {angle_increment} span more than 2 pi rad")
    if range_min < 0:
        raise LogError(f"{source}: range_min must be >= 0, got {range_min}")
    if not range_min < range_max <= MAX_RANGE:
        raise LogError(f"{source}: range_max must be above range_min and at most {MAX_RANGE:g} m, got {range_max}")


def check_laser_offset(value: Any, where: str) -> np.ndarray:
    """The laser's pose ``(x, y, yaw)`` in the base frame, shape (3,), once it is plausible.

    Raises
    ------
    ValueError
        Naming ``where`` and the value: not three finite numbers, ``|x|`` or
        ``|y|`` above :data:`MAX_LASER_OFFSET` m, or ``|yaw|`` above 2 pi.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be three numbers (x, y, yaw), got {value!r}") from None
    if array.shape != (3,) or (isinstance(value, (list, tuple)) and any(isinstance(v, bool) for v in value)):
        raise ValueError(f"{where} must be three numbers (x, y, yaw), got {value!r}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{where} must be finite, got {[float(v) for v in array]}")
    if np.any(np.abs(array[:2]) > MAX_LASER_OFFSET) or abs(array[2]) > 2 * math.pi:
        raise ValueError(
            f"{where} must be within {MAX_LASER_OFFSET:g} m of the base (x, y) with |yaw| <= 2 pi, "
            f"got {[float(v) for v in array]}"
        )
    return array
