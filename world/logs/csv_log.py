"""A documented CSV layout for logs that are not bags.

``scans.csv``
    Header ``stamp,angle_min,angle_increment,range_min,range_max,r0,r1,...``; one
    row per scan; ``stamp`` in seconds, angles in radians, ranges in metres
    (``inf``, ``nan`` or empty for no return). The beam layout (the four
    description columns) is taken from the first row; every row must repeat it.
``odometry.csv``
    Header ``stamp,x,y,yaw``: the base's pose in the odometry frame.
``truth.csv`` (optional)
    Header ``stamp,x,y,yaw``: the base's true pose in the map frame.

The laser offset is a parameter (there is no ``/tf_static`` in CSV).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import IO

import numpy as np

from filter_zoo.world.files import atomic_write
from filter_zoo.world.logs.repair import RawLog, RawStream, RepairLimits, repair_log
from filter_zoo.world.logs.streams import LogError, LogStreams, PoseStream, check_scan_layout

SCAN_COLUMNS = ("stamp", "angle_min", "angle_increment", "range_min", "range_max")
POSE_COLUMNS = ("stamp", "x", "y", "yaw")


def _read_table(path: Path, what: str):
    import pandas as pd

    try:
        table = pd.read_csv(path, skipinitialspace=True)
    except FileNotFoundError:
        raise LogError(f"{path}: no such {what} file") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise LogError(f"{path}: not a readable {what} CSV ({error})") from None
    return table


def _read_poses(path: Path, what: str) -> RawStream:
    table = _read_table(path, what)
    missing = [column for column in POSE_COLUMNS if column not in table.columns]
    if missing:
        raise LogError(
            f"{path}: the {what} CSV lacks column(s) {', '.join(missing)}; expected {','.join(POSE_COLUMNS)}"
        )
    try:
        values = table[list(POSE_COLUMNS)].to_numpy(dtype=float)
    except ValueError as error:
        raise LogError(f"{path}: the {what} CSV holds a non-numeric value ({error})") from None
    if len(values) == 0:
        raise LogError(f"{path}: the {what} CSV has a header but no rows")
    return RawStream(values[:, 0], np.arange(1, len(values) + 1), values[:, 1:], what, "row")


def read_csv_log(
    scans: str | os.PathLike,
    odometry: str | os.PathLike,
    truth: str | os.PathLike | None = None,
    *,
    laser_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    strict: bool = False,
    limits: RepairLimits | None = None,
) -> LogStreams:
    """Read the CSV layout described in this module's docstring, then repair it
    (:func:`~filter_zoo.world.logs.repair.repair_log`; rows name the messages)."""
    scans = Path(scans)
    table = _read_table(scans, "scan")
    missing = [column for column in SCAN_COLUMNS if column not in table.columns]
    beam_columns = [column for column in table.columns if column not in SCAN_COLUMNS]
    if missing or not beam_columns:
        raise LogError(
            f"{scans}: the scan CSV needs columns {','.join(SCAN_COLUMNS)},r0,r1,... (missing: {missing or 'r0'})"
        )
    try:
        description = table[list(SCAN_COLUMNS)].to_numpy(dtype=float)
        ranges = table[beam_columns].to_numpy(dtype=float)
    except ValueError as error:
        raise LogError(f"{scans}: the scan CSV holds a non-numeric value ({error})") from None
    if len(description) == 0:
        raise LogError(f"{scans}: the scan CSV has a header but no rows")
    layout = tuple(float(value) for value in description[0, 1:])
    check_scan_layout(layout[0], layout[1], layout[2], layout[3], ranges.shape[1], f"{scans} row 1")
    changed = np.flatnonzero(np.any(description[:, 1:] != description[0, 1:], axis=1))
    if changed.size:
        row = int(changed[0])
        column = SCAN_COLUMNS[1 + int(np.argmax(description[row, 1:] != description[0, 1:]))]
        raise LogError(
            f"{scans}: row {row + 1} changes the beam layout of the first row "
            f"({column} {description[row, SCAN_COLUMNS.index(column)]} where row 1 has {description[0, SCAN_COLUMNS.index(column)]})"
        )
    raw = RawLog(
        scans=RawStream(description[:, 0], np.arange(1, len(description) + 1), ranges, "scan", "row"),
        scan_layout=(layout[0], layout[1], layout[2], layout[3]),
        odometry=_read_poses(Path(odometry), "odometry"),
        truth=_read_poses(Path(truth), "ground-truth") if truth is not None else None,
        laser_offset=np.asarray(laser_offset, dtype=float),
        source=str(scans),
    )
    return repair_log(raw, strict=strict, limits=limits)


def write_csv_log(streams: LogStreams, folder: str | os.PathLike) -> Path:
    """Write ``scans.csv``, ``odometry.csv`` and (with ground truth) ``truth.csv`` into ``folder``."""
    import pandas as pd

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    scans = streams.scans
    table = pd.DataFrame(scans.ranges, columns=[f"r{index}" for index in range(scans.ranges.shape[1])])
    for position, (name, value) in enumerate(
        zip(SCAN_COLUMNS, (scans.stamps, scans.angle_min, scans.angle_increment, scans.range_min, scans.range_max))
    ):
        table.insert(position, name, value)
    pieces = {"scans.csv": table, "odometry.csv": streams.odometry}
    if streams.truth is not None:
        pieces["truth.csv"] = streams.truth
    for name, piece in pieces.items():
        if isinstance(piece, PoseStream):
            piece = pd.DataFrame(np.column_stack([piece.stamps, piece.poses]), columns=list(POSE_COLUMNS))
        data = piece.to_csv(index=False, float_format="%.17g").encode()

        def write(stream: IO[bytes], data: bytes = data) -> None:
            stream.write(data)

        atomic_write(folder / name, write)
    return folder
