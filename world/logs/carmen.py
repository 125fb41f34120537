"""CARMEN logs (``.log``, ``.clf``, gzip or not): the Radish / Freiburg 2-D laser datasets.

A CARMEN log is text, one message per line, every message ending in
``ipc_timestamp ipc_hostname logger_timestamp``; ``#`` starts a comment
anywhere. The lines read here, with their fields in the order CARMEN's own
writer (``logger/writelog.c``) and reader (``readlog.c``) use:

``ODOM x y theta tv rv accel ipc host logger``
    Wheel odometry of the base (m, rad) in the odometry frame.
``TRUEPOS true_x true_y true_theta odom_x odom_y odom_theta ipc host logger``
    A simulator's true pose (``--truth truepos``).
``FLASER n r_1 .. r_n x y theta odom_x odom_y odom_theta ipc host logger``
    The front laser (``RLASER``: the rear one), old format: ``x y theta`` is the
    laser's pose, ``odom_*`` the base's. The beam layout is not in the line; as
    CARMEN guesses it, beams start at -pi/2 and step 1 degree for 180 or 181
    beams, 0.5 degree for 360 or 361, 0.25 degree for 400 or 401, pi / (n - 1)
    otherwise. (GMapping instead skips the 0-degree beam of an even count: a
    difference of at most one step.)
``ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r_1 .. r_n m rem_1 .. rem_m laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv forward_safety side_safety turn_axis ipc host logger``
    New format with its own layout: beam ``i`` at ``start_angle + i * resolution``
    (``fov`` is not always ``(n - 1) * resolution`` in real files and is not used).
``RAWLASER1`` .. ``RAWLASER4``
    As ``ROBOTLASER1`` up to the remissions, with no poses.
``PARAM name value ...``
    ``robot_front_laser_max`` (the range limit) and ``robot_frontlaser_offset``
    (the laser's distance ahead of the base).

Every other line (``NEFF``, ``WEIGHT``, ``SYNC``, ``VERTEX2``, ``EDGE2``, ``GLOBALPOS`` ...)
is skipped. Stamps are the logger's (seconds since it started), or the ipc
stamps when the logger's cannot time the scans.

What the readings become:

* the scans are the first laser kind present of ``FLASER``, ``ROBOTLASER1``,
  ``RAWLASER1``, ``RLASER`` (or the one named by ``scan``);
* the odometry is the ``ODOM`` lines, or the laser lines' base poses when there are none;
* the truth (only when asked) is the laser lines' base poses (``truth="laser-pose"``;
  in a corrected log these are the scan-matched poses) or ``TRUEPOS``;
* the range limit is ``ROBOTLASER1``'s ``max_range``, else ``PARAM
  robot_front_laser_max``, else 80 m (CARMEN's); a log whose largest reading
  repeats on many beams (a clip value: 50.0 m on ACES, 32.767 m on Orebro) treats readings
  within :data:`CLIP_BAND` of it as "no return", and says so;
* a corrected log (GMapping's ``gfs`` output: ``NEFF``/``WEIGHT`` lines, host
  ``pippo``; or a pose graph's ``VERTEX2`` lines beside laser lines) has no wheel
  odometry: its odometry *is* its reference trajectory. The streams are marked
  ``odometry_is_reference`` and the repair report says so
  (:mod:`filter_zoo.world.logs.drift` is how a replay gives it wheel-like drift).

The messages then go through :func:`~filter_zoo.world.logs.repair.repair_log`,
positions being line numbers, so a repair names its line.
"""

from __future__ import annotations

import gzip
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.world.logs.repair import RawLog, RawStream, RepairLimits, repair_log
from filter_zoo.world.logs.streams import LogError, LogStreams, check_scan_layout

#: Suffixes read as CARMEN logs (``.gz`` after any of them too).
SUFFIXES = (".log", ".clf", ".carmen")
#: Laser kinds in the order the scans are chosen from.
LASER_KINDS = ("FLASER", "ROBOTLASER1", "RAWLASER1", "RLASER")
#: Truth sources a CARMEN log can give.
TRUTH_SOURCES = ("laser-pose", "truepos")
#: CARMEN's range limit when the log states none (m).
DEFAULT_MAX_RANGE = 80.0
#: Readings within this distance (m) of a clip value (the largest reading, repeated exactly on many beams)
#: are the sensor's "no return".
CLIP_BAND = 0.1
#: Share of all readings at the largest value above which it is a clip value, not a wall.
CLIP_SHARE = 1e-3
#: Beams a repeated largest reading must turn up on to be a clip value.
CLIP_BEAMS = 3
#: Largest log read (bytes, uncompressed).
MAX_LOG_BYTES = 1 << 30
_CORRECTED_TAGS = ("NEFF", "WEIGHT")


def is_carmen(path: Path) -> bool:
    """Whether ``path`` names a CARMEN log by its suffix (``.log``, ``.clf``, optionally ``.gz``)."""
    name = path.name.lower().removesuffix(".gz")
    return path.is_file() and name.endswith(SUFFIXES)


def _text(path: Path) -> str:
    try:
        with open(path, "rb") as stream:
            gzipped = stream.read(2) == b"\x1f\x8b"
        opener: Any = gzip.open if gzipped else open
        with opener(path, "rb") as stream:
            data = stream.read(MAX_LOG_BYTES + 1)
    except FileNotFoundError:
        raise LogError(f"{path}: no such CARMEN log") from None
    except (OSError, EOFError, gzip.BadGzipFile) as error:
        raise LogError(f"{path}: not a readable CARMEN log ({error})") from None
    if len(data) > MAX_LOG_BYTES:
        raise LogError(f"{path}: more than {MAX_LOG_BYTES} bytes; a CARMEN log this large is not read")
    return data.decode("latin-1")


def fov_guess(beams: int) -> tuple[float, float]:
    """CARMEN's ``(start_angle, angle_increment)`` (rad) of an old-format laser line with ``beams`` readings."""
    steps = {180: 1.0, 181: 1.0, 360: 0.5, 361: 0.5, 400: 0.25, 401: 0.25}
    step = math.radians(steps[beams]) if beams in steps else math.pi / max(beams - 1, 1)
    return -math.pi / 2, step


class _Lines:
    """The log's messages by tag: each a list of ``(line number, tokens)``."""

    def __init__(self, text: str) -> None:
        self.by_tag: dict[str, list[tuple[int, list[str]]]] = {}
        self.params: dict[str, str] = {}
        self.hosts: set[str] = set()
        self.last_line = 0
        for number, line in enumerate(text.splitlines(), start=1):
            tokens = line.split()
            if not tokens or tokens[0].startswith("#"):
                continue
            self.last_line = number
            tag = tokens[0]
            if tag == "PARAM" and len(tokens) >= 3:
                # PARAM name value [ipc] host logger: the value is what lies between name and that tail.
                tail = 3 if len(tokens) >= 6 else 2 if len(tokens) >= 5 else 0
                self.params[tokens[1]] = " ".join(tokens[2 : len(tokens) - tail])
                continue
            self.by_tag.setdefault(tag, []).append((number, tokens))


def _numbers(tokens: list[str], number: int, source: str, what: str) -> np.ndarray:
    try:
        return np.asarray(tokens, dtype=float)
    except ValueError:
        raise LogError(f"{source} line {number}: {what} holds a value that is not a number") from None


def _stamps(lines: list[tuple[int, list[str]]]) -> tuple[np.ndarray, np.ndarray]:
    """``(ipc, logger)`` stamps of messages ending ``ipc host logger``; NaN where unreadable."""
    ipc = np.full(len(lines), np.nan)
    logger = np.full(len(lines), np.nan)
    for index, (_, tokens) in enumerate(lines):
        try:
            ipc[index] = float(tokens[-3])
            logger[index] = float(tokens[-1])
        except (ValueError, IndexError):
            pass
    return ipc, logger


class _Scans:
    """One laser kind's lines parsed: readings, poses, layout, stamps."""

    def __init__(self, kind: str, lines: list[tuple[int, list[str]]], source: str) -> None:
        self.kind = kind
        self.numbers = np.array([number for number, _ in lines], dtype=np.int64)
        old = kind in ("FLASER", "RLASER")
        count = int(lines[0][1][1] if old else lines[0][1][8]) if lines else 0
        ranges: list[str] = []
        poses: list[str] = []
        config: list[str] = []
        for number, tokens in lines:
            try:
                beams = int(tokens[1] if old else tokens[8])
            except (ValueError, IndexError):
                raise LogError(f"{source} line {number}: {kind} has no readable beam count") from None
            if beams != count:
                raise LogError(
                    f"{source} line {number}: {kind} has {beams} beams where the first had {count}; "
                    "a log must keep one beam layout"
                )
            if old:
                expected = 2 + beams + 6 + 3
                start = 2
            else:
                start = 9
                try:
                    remissions = int(tokens[start + beams])
                except (ValueError, IndexError):
                    raise LogError(f"{source} line {number}: {kind} has no readable remission count") from None
                expected = start + beams + 1 + remissions + (11 if kind.startswith("ROBOT") else 0) + 3
            if len(tokens) != expected:
                raise LogError(
                    f"{source} line {number}: {kind} with {beams} beams needs {expected} fields, has {len(tokens)}"
                )
            ranges.extend(tokens[start : start + beams])
            if old:
                poses.extend(tokens[start + beams : start + beams + 6])
            elif kind.startswith("ROBOT"):
                base = start + beams + 1 + remissions
                poses.extend(tokens[base : base + 6])
            if not old:
                config.extend(tokens[2:6])
        self.count = count
        first = lines[0][0] if lines else 0
        try:
            self.ranges = _numbers(ranges, first, source, kind).reshape(len(lines), count)
        except LogError:
            # Only on the error path: find the line to name.
            for number, tokens in lines:
                _numbers(tokens[2 if old else 9 :][:count], number, source, kind)
            raise
        self.poses = _numbers(poses, first, source, kind).reshape(len(lines), 6) if poses else None
        if old:
            self.start, self.increment = fov_guess(count)
            self.declared_max: float | None = None
        else:
            settings = _numbers(config, first, source, kind).reshape(len(lines), 4)
            changed = np.flatnonzero(np.any(settings[:, [0, 2, 3]] != settings[0, [0, 2, 3]], axis=1))
            if changed.size:
                raise LogError(f"{source} line {self.numbers[changed[0]]}: {kind} changes the first line's beam layout")
            self.start, self.increment, self.declared_max = (float(v) for v in settings[0, [0, 2, 3]])
        self.ipc, self.logger = _stamps(lines)


def _clip(ranges: np.ndarray, limit: float) -> tuple[float, str | None]:
    """The range limit to use, lowered to just below a repeated largest reading (a clip value)."""
    finite = ranges[np.isfinite(ranges) & (ranges < limit)]
    if finite.size == 0:
        return limit, None
    top = float(finite.max())
    at_top = ranges == top
    # A clip value is one exact number on many beams; a far wall seen by one beam of every scan is no clip.
    if np.count_nonzero(at_top) < max(CLIP_SHARE * ranges.size, 2) or np.count_nonzero(at_top.any(axis=0)) < CLIP_BEAMS:
        return limit, None
    at_top = int(np.count_nonzero(np.isfinite(ranges) & (ranges >= top - CLIP_BAND) & (ranges < limit)))
    lowered = top - CLIP_BAND
    return lowered, f"readings from {lowered:.3f} m up ({at_top} at the log's clip value {top:g} m) are no return"


def _clock(scans: _Scans) -> int:
    """-1 for the logger stamps, -3 for the ipc ones: the logger's unless only ipc times the scans."""

    def usable(stamps: np.ndarray) -> bool:
        valid = stamps[np.isfinite(stamps) & (np.abs(stamps) > 1e-6)]
        return valid.size >= 0.5 * stamps.size and np.unique(valid).size >= 0.9 * max(valid.size, 1)

    return -3 if not usable(scans.logger) and usable(scans.ipc) else -1


def read_carmen(
    path: str | os.PathLike,
    *,
    scan: str | None = None,
    truth: str | None = None,
    laser_offset: tuple[float, float, float] | None = None,
    strict: bool = False,
    limits: RepairLimits | None = None,
) -> LogStreams:
    """Read a CARMEN log (see the module docstring) and repair it.

    Parameters
    ----------
    path
        A ``.log`` / ``.clf`` file, gzip-compressed or not.
    scan
        The laser kind to read (one of :data:`LASER_KINDS`); default the first present.
    truth
        ``None`` (no ground truth), ``"laser-pose"`` or ``"truepos"``.
    laser_offset
        The laser's ``(x, y, yaw)`` in the base frame; default from the log
        (``PARAM robot_frontlaser_offset``, or the constant offset between a
        ``ROBOTLASER1`` line's laser and robot poses), else zero.
    strict, limits
        As :func:`~filter_zoo.world.logs.repair.repair_log`.

    Raises
    ------
    LogError
        Naming the file and line: no laser lines, a malformed line, a beam
        layout that changes, a truth source the log lacks, whatever the repair refuses.
    """
    path = Path(path)
    source = str(path)
    lines = _Lines(_text(path))
    if truth is not None and truth not in TRUTH_SOURCES:
        raise LogError(f"{source}: a CARMEN log's truth must be one of {list(TRUTH_SOURCES)}, got {truth!r}")
    present = [kind for kind in LASER_KINDS if lines.by_tag.get(kind)]
    if scan is not None and scan not in LASER_KINDS:
        raise LogError(f"{source}: a CARMEN log's scans are one of {list(LASER_KINDS)}, got {scan!r}")
    kind = scan or (present[0] if present else None)
    if kind is None or not lines.by_tag.get(kind):
        raise LogError(f"{source}: no {kind or 'laser'} lines (laser lines present: {present or 'none'})")
    notes: list[str] = []
    laser_lines = lines.by_tag[kind]
    # A log cut off mid-write ends in a partial line: that one is dropped (and said), any other is an error.
    if laser_lines[-1][0] == lines.last_line:
        try:
            _Scans(kind, laser_lines[-1:], source)
        except LogError:
            notes.append(f"dropped the truncated last line {lines.last_line}")
            laser_lines = laser_lines[:-1]
    scans = _Scans(kind, laser_lines, source)
    odom_lines = _complete(lines, "ODOM", 8, source, notes)
    odom_ipc, odom_logger = _stamps(odom_lines)
    column = _clock(scans)
    scan_stamps = scans.logger if column == -1 else scans.ipc
    if column == -3:
        notes.append("logger stamps unusable: ipc stamps used")
    limit = DEFAULT_MAX_RANGE
    if scans.declared_max is not None and math.isfinite(scans.declared_max) and scans.declared_max > 0:
        limit = scans.declared_max
    elif "robot_front_laser_max" in lines.params:
        try:
            limit = float(lines.params["robot_front_laser_max"])
        except ValueError:
            raise LogError(f"{source}: PARAM robot_front_laser_max is not a number") from None
    limit, clip_note = _clip(scans.ranges, limit)
    if clip_note:
        notes.append(clip_note)
    check_scan_layout(scans.start, scans.increment, 0.0, limit, scans.count, f"{source}: {kind}")
    if laser_offset is None:
        laser_offset = _offset(lines, scans, source)
    base_poses = None if scans.poses is None else scans.poses[:, 3:]
    if odom_lines:
        odometry = RawStream(
            odom_logger if column == -1 else odom_ipc,
            np.array([number for number, _ in odom_lines], dtype=np.int64),
            _numbers([t for _, tokens in odom_lines for t in tokens[1:4]], odom_lines[0][0], source, "ODOM").reshape(
                -1, 3
            ),
            "odometry",
            "line",
        )
    elif base_poses is not None:
        odometry = RawStream(scan_stamps, scans.numbers, base_poses, "odometry", "line")
        notes.append(f"no ODOM lines: odometry from the {kind} lines' base poses")
    else:
        raise LogError(f"{source}: no ODOM lines and {kind} lines carry no pose; the log has no odometry")
    truth_stream = None
    if truth == "laser-pose":
        if base_poses is None:
            raise LogError(f"{source}: {kind} lines carry no pose to use as the truth")
        truth_stream = RawStream(scan_stamps, scans.numbers, base_poses, "ground-truth", "line")
    elif truth == "truepos":
        true_lines = _complete(lines, "TRUEPOS", 8, source, notes)
        if not true_lines:
            raise LogError(f"{source}: no TRUEPOS lines for --truth truepos")
        ipc, logger = _stamps(true_lines)
        values = _numbers([t for _, tokens in true_lines for t in tokens[1:4]], true_lines[0][0], source, "TRUEPOS")
        truth_stream = RawStream(
            logger if column == -1 else ipc,
            np.array([n for n, _ in true_lines], dtype=np.int64),
            values.reshape(-1, 3),
            "ground-truth",
            "line",
        )
    reference = bool(any(lines.by_tag.get(tag) for tag in _CORRECTED_TAGS)) or "pippo" in {
        tokens[-2] for _, tokens in (odom_lines[:50] + laser_lines[:50]) if len(tokens) >= 3
    }
    reference = reference or (not odom_lines and bool(lines.by_tag.get("VERTEX2")))
    if reference:
        notes.append("a corrected log: its odometry is the scan-matched trajectory, not wheel odometry")
    raw = RawLog(
        scans=RawStream(scan_stamps, scans.numbers, scans.ranges, "scan", "line"),
        scan_layout=(scans.start, scans.increment, 0.0, limit),
        odometry=odometry,
        truth=truth_stream,
        laser_offset=np.asarray(laser_offset, dtype=float),
        source=source,
        one_file=True,
        notes=tuple(notes),
        odometry_is_reference=reference,
    )
    return repair_log(raw, strict=strict, limits=limits)


def _complete(lines: _Lines, tag: str, least: int, source: str, notes: list[str]) -> list[tuple[int, list[str]]]:
    """The ``tag`` lines, each with at least ``least`` fields; a short last line of the file is dropped and said."""
    found = lines.by_tag.get(tag, [])
    for number, tokens in found:
        if len(tokens) < least:
            if number == lines.last_line:
                notes.append(f"dropped the truncated last line {number}")
                return found[:-1]
            raise LogError(f"{source} line {number}: {tag} needs at least {least} fields, has {len(tokens)}")
    return found


def _offset(lines: _Lines, scans: _Scans, source: str) -> tuple[float, float, float]:
    """The laser offset the log states: the laser-minus-robot pose of ROBOTLASER lines, or PARAM."""
    if scans.kind.startswith("ROBOT") and scans.poses is not None and len(scans.poses):
        laser, robot = scans.poses[:, :3], scans.poses[:, 3:]
        cos, sin = np.cos(robot[:, 2]), np.sin(robot[:, 2])
        dx, dy = laser[:, 0] - robot[:, 0], laser[:, 1] - robot[:, 1]
        local = np.column_stack([cos * dx + sin * dy, -sin * dx + cos * dy])
        median = np.median(local, axis=0)
        # Millimetre rounding in the log: an offset is only taken when the lines agree on it.
        if np.all(np.abs(local - median) < 0.005):
            return round(float(median[0]), 3), round(float(median[1]), 3), 0.0
    text = lines.params.get("robot_frontlaser_offset")
    if text is not None:
        try:
            return float(text), 0.0, 0.0
        except ValueError:
            raise LogError(f"{source}: PARAM robot_frontlaser_offset is not a number, got {text!r}") from None
    return 0.0, 0.0, 0.0
