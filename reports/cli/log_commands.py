"""``filter-zoo import``, ``export`` and ``map-from-log``: recorded logs in and out of the toolkit.

``import LOG --out run.npz`` reads a CARMEN log (:mod:`filter_zoo.world.logs.carmen`),
a ROS 1 bag, a ROS 2 bag folder (MCAP or sqlite3) or a folder holding the CSV
layout of :mod:`filter_zoo.world.logs.csv_log`, repairs what a real log needs
repaired (:mod:`filter_zoo.world.logs.repair`; one summary line, kept in the
recording; ``--strict`` refuses instead) and writes a recording that every
estimator can replay (``filter-zoo run`` on a scenario naming it).
``export run.npz --out run.bag`` writes a recording as a ROS 1 bag file (any
other name: a ROS 2 bag folder, MCAP or sqlite3) with the true pose on a
ground-truth topic, to replay in ROS tools or to import again.
``map-from-log LOG --resolution R --out map.yaml`` builds a map_server
occupancy grid from the log's scans at its reference poses
(:mod:`filter_zoo.world.logs.mapping`). All write their output atomically: a
failure leaves no partial file.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

from filter_zoo.comparisons.scenarios.logs import log_map
from filter_zoo.reports.cli.arguments import add_subcommand, argument_type
from filter_zoo.world.logs import read_log, recording_from_log, write_bag
from filter_zoo.world.logs.bag_export import DEFAULT_START_NS, STORAGES, parse_start_time
from filter_zoo.world.logs.convert import log_from_recording
from filter_zoo.world.logs.mapping import map_from_recording
from filter_zoo.world.logs.repair import RepairLimits
from filter_zoo.world.logs.streams import check_laser_offset
from filter_zoo.world.maps import write_map_server
from filter_zoo.world.recording import Recording


def _laser_offset(text: str) -> tuple[float, float, float]:
    """``x,y,yaw`` as three plausible numbers (the one place the option's text is parsed)."""
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be three numbers x,y,yaw, got {text!r}") from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"must be three numbers x,y,yaw, got {text!r}")
    try:
        checked = check_laser_offset(values, "the laser offset")
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("the laser offset ")) from None
    return float(checked[0]), float(checked[1]), float(checked[2])


_positive = argument_type(float, lambda value: math.isfinite(value) and value > 0, "a finite number > 0")
_non_negative = argument_type(float, lambda value: math.isfinite(value) and value >= 0, "a finite number >= 0")
_share = argument_type(float, lambda value: 0 < value <= 1, "a number in (0, 1]")


#: The one-line help (in ``filter-zoo --help``) and the description (in its own ``--help``) of each subcommand here.
_TEXTS = {
    "import": (
        "turn a CARMEN log, ROS bag or CSV log into a recording",
        "Read LOG (a CARMEN .log/.clf file, gzip or not; a ROS 1 .bag file; a ROS 2 bag folder with MCAP or "
        "sqlite3 storage; or a folder with scans.csv, odometry.csv and optionally truth.csv), repair what a "
        "real log needs (stamps out of order, duplicate, zero or unusable; odometry glitches faster than "
        "--max-speed / --max-turn-rate), print one line of what was repaired, and write a recording estimators "
        "can replay. Odometry is interpolated at each scan's stamp, however many messages lie between scans; "
        "readings outside [range_min, range_max) become 'no return'; the laser offset comes from "
        "--laser-offset, else the log (/tf_static, CARMEN's PARAMs), else zero.",
    ),
    "map-from-log": (
        "build a map_server occupancy grid from a log's scans at its reference poses",
        "Trace every beam of LOG (a log with reference poses, e.g. a corrected CARMEN log, or a recording "
        "with ground truth) from its reference pose: the cell a reading ends in gets a hit, the cells it "
        "crosses a pass. A cell is occupied when hits / (hits + passes) >= --occupied-share, free when passed "
        "(or on the robot's path), unknown otherwise; readings at or beyond --max-range clear --clear-no-return "
        "metres. Writes OUT (YAML) and an image beside it, and with --figure the map with the reference path.",
    ),
    "export": (
        "write a recording as a ROS 1 bag (NAME.bag) or a ROS 2 bag folder (MCAP or sqlite3)",
        "Write RECORDING as a ROS 1 bag file when --out ends in .bag, else as a ROS 2 bag folder (MCAP, or "
        "sqlite3 with --storage sqlite3): /scan (LaserScan), /odom (Odometry dead-reckoned from the reported "
        "odometry, with covariances from the recording's odometry noise), /tf, /tf_static (latched in ROS 1, "
        "transient-local in ROS 2) and /ground_truth (PoseStamped). Stamps start at the recording's own clock "
        "(a log's), or --start-time; a simulation, which has none, starts at 2025-01-01T00:00:00Z.",
    ),
}


def add_log_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``import``, ``map-from-log`` and ``export`` to the ``filter-zoo`` parser."""
    importer = add_subcommand(subparsers, "import", *_TEXTS["import"], handle_import)
    importer.add_argument("log", metavar="LOG", help="CARMEN log, bag file or folder, or a folder with the CSV layout")
    _add_reading_options(importer)
    importer.add_argument("--out", required=True, help="recording file to write (.npz)")
    mapper = add_subcommand(subparsers, "map-from-log", *_TEXTS["map-from-log"], handle_map_from_log)
    mapper.add_argument("log", metavar="LOG", help="a log (as for import) or a recording (.npz) with ground truth")
    _add_reading_options(mapper, truth_default="laser-pose")
    mapper.add_argument("--resolution", type=_positive, required=True, help="cell side (m), > 0")
    mapper.add_argument("--out", required=True, help="map YAML to write (.yaml); the image goes beside it")
    mapper.add_argument(
        "--max-range", type=_positive, default=30.0, help="readings at or beyond this are no return (m; default 30)"
    )
    mapper.add_argument(
        "--clear-no-return", type=_non_negative, default=0.0, help="how far a no-return beam clears (m; default 0)"
    )
    mapper.add_argument(
        "--occupied-share",
        type=_share,
        default=0.25,
        help="hits / (hits + passes) from which a cell is occupied (default 0.25)",
    )
    mapper.add_argument("--robot-radius", type=_non_negative, default=0.0525, help="the map's robot radius (m)")
    mapper.add_argument("--image", choices=("png", "pgm"), default="pgm", help="image format (default: pgm)")
    mapper.add_argument("--figure", help="also draw the map with the reference path into this PNG")
    exporter = add_subcommand(subparsers, "export", *_TEXTS["export"], handle_export)
    exporter.add_argument("recording", metavar="RECORDING", help="a recording file (.npz)")
    exporter.add_argument(
        "--out", required=True, help="NAME.bag: a ROS 1 bag file; any other name: a ROS 2 bag folder (must not exist)"
    )
    exporter.add_argument(
        "--storage",
        choices=STORAGES,
        help="ROS 2 storage, mcap (the default) or sqlite3; ros1 needs a .bag name (default: by the name)",
    )
    exporter.add_argument(
        "--start-time",
        type=_start_time,
        help="absolute time of the first stamp: seconds since 1970 or ISO 8601 (2025-01-01T00:00:00Z)",
    )


def _add_reading_options(parser: argparse.ArgumentParser, truth_default: str | None = None) -> None:
    """The options that say how to read a log (shared by ``import`` and ``map-from-log``)."""
    parser.add_argument(
        "--map",
        default="tracking",
        help="where the robot drove: a map_server .yaml map, or a built-in scenario name or scenario .toml whose map "
        "to use (default: tracking, the assignment's arena)",
    )
    parser.add_argument(
        "--scan",
        default="/scan",
        help="LaserScan topic (default: /scan); CARMEN: FLASER, ROBOTLASER1, RAWLASER1 or RLASER",
    )
    parser.add_argument("--odom", default="/odom", help="Odometry topic (default: /odom)")
    parser.add_argument(
        "--truth",
        default=truth_default,
        help="ground truth: a topic (nav_msgs/Odometry or geometry_msgs/PoseStamped); CARMEN: laser-pose (the "
        "laser lines' poses, a corrected log's scan-matched trajectory) or truepos"
        + (f" (default: {truth_default})" if truth_default else ""),
    )
    parser.add_argument("--laser-offset", type=_laser_offset, help="laser pose in the base frame, 'x,y,yaw'")
    parser.add_argument("--strict", action="store_true", help="refuse a log that needs any repair")
    limits = RepairLimits()
    parser.add_argument(
        "--max-speed",
        type=_positive,
        default=limits.max_speed,
        help=f"fastest plausible odometry (m/s; default {limits.max_speed:g})",
    )
    parser.add_argument(
        "--max-turn-rate",
        type=_positive,
        default=limits.max_turn_rate,
        help=f"fastest plausible turn (rad/s; default {limits.max_turn_rate:g})",
    )
    parser.add_argument(
        "--scan-period",
        type=_positive,
        default=limits.scan_period,
        help=f"seconds assumed between scans when a log's stamps are unusable (default {limits.scan_period:g})",
    )


def _read(args: argparse.Namespace) -> Recording:
    """The log named on the command line, read, repaired and turned into a recording."""
    world_map = log_map(args.map)
    limits = RepairLimits(args.max_speed, args.max_turn_rate, args.scan_period)
    streams = read_log(
        args.log,
        scan_topic=args.scan,
        odom_topic=args.odom,
        truth_topic=args.truth,
        laser_offset=args.laser_offset,
        strict=args.strict,
        limits=limits,
    )
    return recording_from_log(streams, world_map)


def handle_import(args: argparse.Namespace) -> int:
    """Read a log, repair and check it, and write it as a recording."""
    recording = _read(args)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    recording.save(out)
    truth_text = "with ground truth" if recording.has_truth else "no ground truth"
    dropped = recording.extra["dropped_scans"]
    print(
        f"wrote {out} ({recording.steps} steps, {recording.rangefinder.beam_count} beams, {truth_text}"
        f"{f', {dropped} scans outside the odometry span dropped' if dropped else ''})"
    )
    print(f"repairs: {recording.extra['repairs']['summary']}")
    if recording.extra.get("odometry_is_reference"):
        print(
            "note: this log's odometry is its reference trajectory, not wheel odometry; a [log] scenario replays "
            "it with simulated drift (filter_zoo.world.logs.drift) unless told drift = false"
        )
    return 0


def handle_map_from_log(args: argparse.Namespace) -> int:
    """Build the occupancy grid of a log and write it (nothing is written on any error)."""
    out = Path(args.out)
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise ValueError(f"--out {str(out)!r} must end in .yaml (the map_server YAML)")
    if not out.parent.is_dir():
        raise ValueError(f"--out {str(out)!r}: directory {str(out.parent)!r} does not exist")
    recording = Recording.load(args.log) if str(args.log).endswith(".npz") else _read(args)
    grid, counts = map_from_recording(
        recording,
        args.resolution,
        max_range=args.max_range,
        clear_no_return=args.clear_no_return,
        occupied_share=args.occupied_share,
        robot_radius=args.robot_radius,
    )
    image_name = f"{out.stem}.{args.image}"
    # Both files are made in a private folder beside OUT, then moved: a failure leaves neither.
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.name}.") as staging:
        staged = write_map_server(grid, Path(staging) / out.name, image_name)
        os.replace(staged.parent / image_name, out.parent / image_name)
        os.replace(staged, out)
    height, width = grid.shape
    print(
        f"wrote {out} and {out.parent / image_name}: {height} x {width} cells at {grid.resolution:g} m, "
        f"origin ({grid.origin[0]:g}, {grid.origin[1]:g}); {int(counts.hits.sum())} hits and "
        f"{int(counts.passes.sum())} passes from {recording.steps + 1} scans"
    )
    if args.figure:
        from filter_zoo.reports.figures import map_figure

        figure = map_figure(grid, recording.poses, f"{Path(str(args.log)).name}: map and reference path")
        figure.savefig(args.figure, dpi=150, bbox_inches="tight")
        print(f"wrote {args.figure}")
    return 0


def _start_time(text: str) -> int:
    try:
        return parse_start_time(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def handle_export(args: argparse.Namespace) -> int:
    """Write a recording as a bag."""
    recording = Recording.load(args.recording)
    own_clock = "time_origin" in recording.extra
    origin = float(recording.extra.get("time_origin", 0.0))
    streams, velocities = log_from_recording(recording, time_origin=origin)
    if args.start_time is not None:
        start_ns = args.start_time
    else:
        start_ns = round(origin * 1e9) if own_clock else DEFAULT_START_NS
    out = write_bag(
        streams,
        args.out,
        storage=args.storage,
        velocities=velocities,
        odometry_noise=recording.odometry_noise,
        start_ns=start_ns,
    )
    kind = "ROS 1 bag" if out.suffix == ".bag" else "ROS 2 bag"
    truth = "with" if recording.has_truth else "no"
    print(f"wrote {out} ({kind}, {recording.steps + 1} scans, {truth} ground truth)")
    return 0
