"""One repair step for every log format: messy stamps and odometry glitches fixed, counted and reported.

Real logs are messy. Every reader (CARMEN, ROS bags, the CSV layout) hands its
messages to :func:`repair_log` as :class:`RawStream` objects, each message with
its stamp and its position in the file, and gets back checked
:class:`~filter_zoo.world.logs.streams.LogStreams` plus a :class:`RepairReport`
that counts what was changed. Nothing is repaired without being counted, and
``strict=True`` refuses the first repair instead, naming the message.

What is repaired, per stream, in this order:

``bad stamp``
    A non-finite stamp: the message is dropped.
``zero stamp``
    A stamp of exactly 0 after a message with a later stamp, or a denormal one
    (``0 < |t| < 1e-6``; uninitialised fields print as ``3.44e-86``): dropped.
    A 0 at the head of a log whose clock starts at 0 is a real stamp and is kept.
``early stamp``
    A stamp more than :data:`EARLY_TOLERANCE` before the stream's first kept
    stamp in file order (a clock that wrapped or was not yet set): dropped.
``re-ordered``
    A message whose stamp is earlier than one before it in the file: moved to
    its place in time (messages with equal stamps keep their file order).
``duplicate``
    A message with the stamp of the one before it (after re-ordering): dropped
    (an exact copy, or a second reading for one instant, which no
    interpolation can use).
``glitch``
    An odometry or ground-truth pose that is not finite, or that the robot
    could only have reached from the last plausible pose at more than
    ``max_speed`` (m/s) or ``max_turn_rate`` (rad/s), plus a slack of
    :data:`SPEED_SLACK` m and :data:`TURN_SLACK` rad for rounding in the log:
    its pose is interpolated in time between its plausible neighbours. A
    stream with more than :data:`MAX_GLITCH_FRACTION` glitches is refused: its
    odometry is broken, not glitchy.

Stamps that carry no usable time (every scan 0, or printed with six digits so
that all of them read ``1.13486e+09``: fewer distinct scan stamps than
:data:`MIN_DISTINCT_FRACTION` of the scans, or more than half of them
dropped) are replaced, when all streams come from one file (a CARMEN log), by
the messages' file order: scan ``k`` at ``k * scan_period`` seconds and each
other message spaced evenly between the scans around it; the summary states
the assumed period. Logs whose streams are separate files or topics are
refused instead.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from filter_zoo.world.kinematics import wrap_angle
from filter_zoo.world.logs.streams import LogError, LogStreams, PoseStream, ScanStream

#: Seconds a stamp may lie before the stream's first stamp (in file order) and still be kept.
EARLY_TOLERANCE = 1.0
#: Stamps below this magnitude (and not 0) are uninitialised memory, not time (s).
DENORMAL_STAMP = 1e-6
#: Distance (m) and turn (rad) a pose may move beyond the speed limits between two messages (rounding in logs).
SPEED_SLACK = 0.05
TURN_SLACK = 0.05
#: Above this fraction of glitches a pose stream is refused, not repaired.
MAX_GLITCH_FRACTION = 0.25
#: A scan stream with fewer distinct stamps than this fraction of its scans has no usable clock.
MIN_DISTINCT_FRACTION = 0.9

#: The kinds of repair, in the order they are applied and reported.
KINDS = ("bad stamp", "zero stamp", "early stamp", "re-ordered", "duplicate", "glitch")


@dataclass(frozen=True)
class RepairLimits:
    """What a robot can physically do, and how to time a log whose stamps are unusable.

    Parameters
    ----------
    max_speed : float
        Fastest plausible speed (m/s); default 5 m/s, above any indoor robot
        of the public datasets (they drive below 1 m/s).
    max_turn_rate : float
        Fastest plausible turn rate (rad/s); default 6 rad/s (about one turn per second).
    scan_period : float
        Seconds assumed between scans when the log's stamps are unusable (default 1 s).
    """

    max_speed: float = 5.0
    max_turn_rate: float = 6.0
    scan_period: float = 1.0

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_turn_rate", "scan_period"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1e6:
                raise ValueError(f"repair.{name} must be a number in (0, 1e6), got {value!r}")


@dataclass(frozen=True)
class RawStream:
    """Messages of one kind as read, before any repair.

    Attributes
    ----------
    stamps : numpy.ndarray, shape (N,)
        Stamps (s) as logged, any order, possibly 0, denormal or non-finite.
    positions : numpy.ndarray of int, shape (N,)
        Each message's place in the file (line number, message or row index),
        increasing; they name messages in reports and order them when the
        stamps cannot.
    values : numpy.ndarray, shape (N, ...)
        Poses ``(x, y, yaw)`` (N, 3) or scan readings (N, B).
    what : str
        The stream's name in messages (``odometry``, ``scan``, ``ground-truth``).
    unit : str
        What a position counts (``line``, ``message``, ``row``).
    """

    stamps: np.ndarray
    positions: np.ndarray
    values: np.ndarray
    what: str
    unit: str = "message"

    def __post_init__(self) -> None:
        object.__setattr__(self, "stamps", np.asarray(self.stamps, dtype=float).reshape(-1))
        object.__setattr__(self, "positions", np.asarray(self.positions, dtype=np.int64).reshape(-1))
        object.__setattr__(self, "values", np.asarray(self.values, dtype=float))
        if not len(self.stamps) == len(self.positions) == len(self.values):
            raise ValueError(f"{self.what}: stamps, positions and values must have one entry per message")

    def label(self, index: int) -> str:
        """``odometry line 12``: message ``index`` of this stream as the file names it."""
        return f"{self.what} {self.unit} {int(self.positions[index])}"

    def take(self, keep: np.ndarray) -> RawStream:
        """The messages selected by the boolean mask or index array ``keep``."""
        return RawStream(self.stamps[keep], self.positions[keep], self.values[keep], self.what, self.unit)


@dataclass
class RepairReport:
    """What :func:`repair_log` changed: counts per ``(stream, kind)``, the first message of each, and notes."""

    counts: dict[str, int] = field(default_factory=dict)
    first: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def add(self, stream: RawStream, kind: str, indices: np.ndarray, strict: bool, detail: str = "") -> None:
        """Count ``indices`` (into ``stream``) as repairs of ``kind``; under ``strict`` refuse the first one."""
        indices = np.asarray(indices, dtype=np.int64).reshape(-1)
        if indices.size == 0:
            return
        first = stream.label(int(indices.min()))
        if strict:
            raise LogError(f"{first}: {kind}{f' ({detail})' if detail else ''}; --strict refuses to repair a log")
        key = f"{stream.what} {kind}"
        self.counts[key] = self.counts.get(key, 0) + int(indices.size)
        self.first.setdefault(key, first)

    @property
    def total(self) -> int:
        """Messages repaired in all."""
        return sum(self.counts.values())

    def summary(self) -> str:
        """One line: ``repaired 440 odometry zero stamp (first: odometry line 147), ...`` or ``no repairs``."""
        parts = [f"{count} {key} (first: {self.first[key]})" for key, count in self.counts.items()]
        text = "repaired " + ", ".join(parts) if parts else "no repairs"
        return "; ".join([text, *self.notes])

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``recording.extra["repairs"]``."""
        return {
            "counts": dict(self.counts),
            "first": dict(self.first),
            "notes": list(self.notes),
            "summary": self.summary(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RepairReport:
        """The inverse of :meth:`to_dict`."""
        return cls(dict(data.get("counts", {})), dict(data.get("first", {})), list(data.get("notes", [])))


@dataclass(frozen=True)
class RawLog:
    """Everything a reader found, before repair.

    Attributes
    ----------
    scans : RawStream
        Readings (N, B).
    scan_layout : (angle_min, angle_increment, range_min, range_max)
        The beam layout shared by every scan (checked by the reader).
    odometry : RawStream
        Odometry-frame poses of the base (N, 3).
    truth : RawStream or None
        Map-frame reference poses of the base (N, 3).
    laser_offset : numpy.ndarray, shape (3,)
    source : str
    one_file : bool
        Whether all streams share the file's order (their positions compare), so
        that file order can time a log whose stamps are unusable.
    notes : tuple of str
        What the reader wants said about the log (``the odometry is the corrected path``).
    odometry_is_reference : bool
        The odometry is the reference trajectory itself (a corrected log), not wheel odometry.
    time_origin : float
        The absolute time the stamps are relative to (a reader subtracts a large epoch before
        making floats, so that they keep their resolution).
    """

    scans: RawStream
    scan_layout: tuple[float, float, float, float]
    odometry: RawStream
    truth: RawStream | None
    laser_offset: np.ndarray
    source: str
    one_file: bool = False
    notes: tuple[str, ...] = ()
    odometry_is_reference: bool = False
    time_origin: float = 0.0


def _drop_bad_stamps(stream: RawStream, report: RepairReport, strict: bool) -> RawStream:
    stamps = stream.stamps
    bad = ~np.isfinite(stamps)
    report.add(stream, "bad stamp", np.flatnonzero(bad), strict, "not a number")
    later_seen = np.maximum.accumulate(np.where(bad, -np.inf, stamps)) > 0
    earlier_later = np.concatenate([[False], later_seen[:-1]])
    zero = ~bad & (((stamps == 0) & earlier_later) | ((stamps != 0) & (np.abs(stamps) < DENORMAL_STAMP)))
    report.add(stream, "zero stamp", np.flatnonzero(zero), strict, "a stamp of 0 or a denormal one")
    kept = ~bad & ~zero
    if kept.any():
        start = stamps[np.argmax(kept)]
        early = kept & (stamps < start - EARLY_TOLERANCE)
        report.add(stream, "early stamp", np.flatnonzero(early), strict, f"before the first stamp {start:.6g} s")
        kept &= ~early
    return stream.take(kept)


def _order(stream: RawStream, report: RepairReport, strict: bool) -> RawStream:
    stamps = stream.stamps
    if stamps.size == 0:
        return stream
    # A message is out of order when an earlier message in the file carries a later stamp.
    late = np.flatnonzero(stamps < np.maximum.accumulate(stamps))
    report.add(stream, "re-ordered", late, strict, "its stamp is earlier than a message before it")
    stream = stream.take(np.argsort(stamps, kind="stable"))
    repeated = np.flatnonzero(np.diff(stream.stamps) == 0) + 1
    report.add(stream, "duplicate", repeated, strict, "the stamp of the message before it")
    return stream.take(np.setdiff1d(np.arange(stream.stamps.size), repeated))


@numba.njit(cache=True, nogil=True)
def _implausible(stamps: np.ndarray, poses: np.ndarray, max_speed: float, max_turn: float) -> np.ndarray:
    """Which poses no plausible motion from the last plausible pose reaches (sequential: each depends on the last)."""
    count = stamps.shape[0]
    glitch = np.zeros(count, dtype=np.bool_)
    start = 0
    while start < count and not (
        np.isfinite(poses[start, 0]) and np.isfinite(poses[start, 1]) and np.isfinite(poses[start, 2])
    ):
        glitch[start] = True
        start += 1
    # The first pose counts as plausible only if the next one is reachable from it.
    while start + 1 < count:
        dt = stamps[start + 1] - stamps[start]
        step = np.hypot(poses[start + 1, 0] - poses[start, 0], poses[start + 1, 1] - poses[start, 1])
        turn = abs((poses[start + 1, 2] - poses[start, 2] + np.pi) % (2 * np.pi) - np.pi)
        if step <= max_speed * dt + SPEED_SLACK and turn <= max_turn * dt + TURN_SLACK:
            break
        glitch[start] = True
        start += 1
    last = start
    for i in range(start + 1, count):
        finite = np.isfinite(poses[i, 0]) and np.isfinite(poses[i, 1]) and np.isfinite(poses[i, 2])
        dt = stamps[i] - stamps[last]
        step = np.hypot(poses[i, 0] - poses[last, 0], poses[i, 1] - poses[last, 1]) if finite else np.inf
        turn = abs((poses[i, 2] - poses[last, 2] + np.pi) % (2 * np.pi) - np.pi) if finite else np.inf
        if finite and step <= max_speed * dt + SPEED_SLACK and turn <= max_turn * dt + TURN_SLACK:
            last = i
        else:
            glitch[i] = True
    return glitch


def _deglitch(stream: RawStream, limits: RepairLimits, report: RepairReport, strict: bool) -> RawStream:
    poses = stream.values
    glitch = _implausible(stream.stamps, poses, float(limits.max_speed), float(limits.max_turn_rate))
    if not glitch.any():
        return stream
    if glitch.sum() > MAX_GLITCH_FRACTION * glitch.size or glitch.all():
        index = int(np.argmax(glitch))
        raise LogError(
            f"{stream.label(index)}: {int(glitch.sum())} of {glitch.size} {stream.what} poses imply a speed above "
            f"{limits.max_speed} m/s or a turn rate above {limits.max_turn_rate} rad/s (pose {poses[index].tolist()}); "
            "the stream is broken, not glitchy"
        )
    index = int(np.argmax(glitch))
    report.add(
        stream, "glitch", np.flatnonzero(glitch), strict, f"pose {poses[index].tolist()} implies an impossible speed"
    )
    good = ~glitch
    stamps = stream.stamps
    heading = np.unwrap(poses[good, 2])
    fixed = poses.copy()
    for column, values in ((0, poses[good, 0]), (1, poses[good, 1]), (2, heading)):
        fixed[glitch, column] = np.interp(stamps[glitch], stamps[good], values)
    fixed[:, 2] = wrap_angle(fixed[:, 2])
    return RawStream(stamps, stream.positions, fixed, stream.what, stream.unit)


def _usable(stream: RawStream, kept: RawStream) -> bool:
    """Whether a scan stream's stamps can time the log (see the module docstring)."""
    if kept.stamps.size < 2 or kept.stamps.size < 0.5 * stream.stamps.size:
        return False
    return np.unique(kept.stamps).size >= MIN_DISTINCT_FRACTION * kept.stamps.size


def _by_file_order(streams: list[RawStream], scan_period: float) -> list[RawStream]:
    """Each stream with stamps from file order: scan ``k`` at ``k * scan_period``, other messages evenly between."""
    scans = streams[0]
    scan_positions = scans.positions
    scan_times = np.arange(scan_positions.size) * scan_period
    out = [RawStream(scan_times, scans.positions, scans.values, scans.what, scans.unit)]
    for stream in streams[1:]:
        # Messages between scans k-1 and k (file order) share that gap evenly; before the first or after
        # the last scan they are spaced at the gap those surroundings imply.
        gap = np.searchsorted(scan_positions, stream.positions)
        stamps = np.empty(stream.positions.size)
        for_gap = np.bincount(gap, minlength=scan_positions.size + 1)
        rank = np.arange(gap.size) - np.concatenate([[0], np.cumsum(for_gap)])[gap]
        share = scan_period / (for_gap[gap] + 1)
        stamps[:] = np.where(gap > 0, scan_times[np.maximum(gap - 1, 0)], -scan_period) + (rank + 1) * share
        out.append(RawStream(stamps, stream.positions, stream.values, stream.what, stream.unit))
    return out


def repair_log(raw: RawLog, *, strict: bool = False, limits: RepairLimits | None = None) -> LogStreams:
    """Repair and check a log (see the module docstring); the report is ``LogStreams.repairs``.

    Raises
    ------
    LogError
        Under ``strict``, the first repair, naming the message; a stream with
        more than :data:`MAX_GLITCH_FRACTION` glitches; unusable stamps in a log
        whose streams are not one file; whatever :func:`check_scan_stream` refuses.
    """
    limits = limits or RepairLimits()
    report = RepairReport(notes=list(raw.notes))
    raw_streams = [raw.scans, raw.odometry, *([raw.truth] if raw.truth is not None else [])]
    probe = RepairReport()
    scan_kept = _drop_bad_stamps(raw.scans, probe, strict=False)
    if not _usable(raw.scans, scan_kept):
        if not raw.one_file:
            raise LogError(
                f"{raw.source}: the scan stamps carry no usable time ({raw.scans.stamps.size} scans, "
                f"{np.unique(scan_kept.stamps).size} distinct valid stamps)"
            )
        if strict:
            raise LogError(
                f"{raw.scans.label(0)}: the scan stamps carry no usable time; --strict refuses to re-time a log"
            )
        raw_streams = _by_file_order(raw_streams, limits.scan_period)
        report.notes.append(
            f"stamps unusable ({np.unique(scan_kept.stamps).size} distinct valid stamps on {raw.scans.stamps.size} "
            f"scans): ordered by file position, one scan every {limits.scan_period:g} s assumed"
        )
    repaired: list[RawStream] = []
    for stream in raw_streams:
        stream = _order(_drop_bad_stamps(stream, report, strict), report, strict)
        if stream.what != "scan" and stream.stamps.size:
            stream = _deglitch(stream, limits, report, strict)
        repaired.append(stream)
    scans_raw, odometry_raw = repaired[0], repaired[1]
    truth_raw = repaired[2] if raw.truth is not None else None
    if odometry_raw.stamps.size == 0:
        raise LogError(f"{raw.source}: no odometry message has a usable stamp")
    origin = min(float(stream.stamps[0]) for stream in repaired if stream.stamps.size)
    scans = ScanStream(scans_raw.stamps - origin, scans_raw.values, *raw.scan_layout).checked(raw.source)
    odometry = PoseStream(odometry_raw.stamps - origin, odometry_raw.values).checked("odometry", raw.source)
    truth = None
    if truth_raw is not None:
        truth = PoseStream(truth_raw.stamps - origin, truth_raw.values).checked("ground-truth", raw.source)
    return LogStreams(
        scans,
        odometry,
        truth,
        np.asarray(raw.laser_offset, dtype=float),
        raw.source,
        raw.time_origin + origin,
        repairs=report,
        odometry_is_reference=raw.odometry_is_reference,
    )
