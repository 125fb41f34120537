"""Time-stamped streams read from a log, before they become a recording."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_BEAMS = 10_000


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
    """

    scans: ScanStream
    odometry: PoseStream
    truth: PoseStream | None
    laser_offset: np.ndarray
    source: str
    time_origin: float = 0.0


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
    beams = scans.ranges.shape[1]
    if not 1 <= beams <= MAX_BEAMS:
        raise LogError(f"{source}: scans have {beams} beams; between 1 and {MAX_BEAMS} are supported")
    if not (np.isfinite(scans.angle_increment) and scans.angle_increment > 0 or beams == 1):
        raise LogError(f"{source}: angle_increment must be positive, got {scans.angle_increment}")
    if not (np.isfinite(scans.range_max) and scans.range_max > max(scans.range_min, 0.0)):
        raise LogError(f"{source}: range_max must be finite and above range_min, got {scans.range_max}")
