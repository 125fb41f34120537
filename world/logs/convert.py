"""Logs to recordings and back: time sync, odometry to motion inputs, scans to a rangefinder."""

from __future__ import annotations

import numpy as np

from filter_zoo.world.kinematics import unicycle_inputs, unicycle_step, wrap_angle
from filter_zoo.world.logs.streams import LogError, LogStreams, PoseStream, ScanStream
from filter_zoo.world.recording import Recording
from filter_zoo.world.sensors.noise import OdometryNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder


def interpolate_poses(stream: PoseStream, stamps: np.ndarray) -> np.ndarray:
    """Poses at ``stamps`` (inside the stream's span), linear in position and in the unwrapped heading.

    Returns
    -------
    numpy.ndarray, shape (len(stamps), 3), heading wrapped to (-pi, pi].
    """
    heading = np.unwrap(stream.poses[:, 2])
    out = np.column_stack(
        [np.interp(stamps, stream.stamps, stream.poses[:, 0]), np.interp(stamps, stream.stamps, stream.poses[:, 1])]
        + [np.interp(stamps, stream.stamps, heading)]
    )
    out[:, 2] = wrap_angle(out[:, 2])
    return out


def compose(poses: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """``poses (+) offset``: the pose of a frame mounted at ``offset`` on each pose, shape (N, 3)."""
    cos, sin = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack(
        [
            poses[:, 0] + cos * offset[0] - sin * offset[1],
            poses[:, 1] + sin * offset[0] + cos * offset[1],
            wrap_angle(poses[:, 2] + offset[2]),
        ]
    )


def recording_from_log(
    streams: LogStreams,
    world_map,
    *,
    odometry_noise: OdometryNoise | None = None,
) -> Recording:
    """Turn a log into a :class:`~filter_zoo.world.recording.Recording` estimators can replay.

    - Scans outside the odometry's (and the ground truth's) time span are dropped; their
      count is kept in ``extra["dropped_scans"]``.
    - Odometry (and ground truth) poses are interpolated at each scan's stamp; the
      odometry between two scans becomes the unicycle input ``(u, w)`` of an exact arc
      (:func:`~filter_zoo.world.kinematics.unicycle_inputs`); the sideways slip no arc can
      explain is kept per step in ``extra["odometry_lateral"]``.
    - Readings that are NaN, inf, below ``range_min`` or at/after ``range_max`` become
      ``inf`` ("no return"); the beam angles become the rangefinder.
    - The laser's yaw offset is added to the beam angles. A translation offset cannot be
      expressed by a rangefinder at the robot's centre, so the recording then follows
      the laser's frame (odometry and truth are composed with the offset): estimates are
      laser poses.
    - Without ground truth, ``poses`` is NaN and ``extra["has_truth"]`` is ``False``.
    - What the readers repaired is kept in ``extra["repairs"]``
      (:meth:`~filter_zoo.world.logs.repair.RepairReport.to_dict`, with its one-line
      ``summary``), and ``extra["odometry_is_reference"]`` says whether the odometry is the
      reference trajectory itself (a corrected log; see :mod:`filter_zoo.world.logs.drift`).

    ``times`` are the scan stamps less the first one (kept in ``extra["time_origin"]``), so
    steps may differ in length; ``np.diff(recording.times)`` gives each step's ``dt``.
    """
    scans, source = streams.scans, streams.source
    start, stop = streams.odometry.stamps[0], streams.odometry.stamps[-1]
    if streams.truth is not None:
        start, stop = max(start, streams.truth.stamps[0]), min(stop, streams.truth.stamps[-1])
    keep = (scans.stamps >= start) & (scans.stamps <= stop)
    if np.count_nonzero(keep) < 2:
        raise LogError(
            f"{source}: fewer than 2 scans fall inside the odometry"
            f"{' and ground-truth' if streams.truth is not None else ''} time span [{start:.3f}, {stop:.3f}] s"
        )
    stamps = scans.stamps[keep]
    offset = np.asarray(streams.laser_offset, dtype=float)
    mount = np.array([offset[0], offset[1], 0.0])
    odometry_poses = compose(interpolate_poses(streams.odometry, stamps), mount)
    inputs, lateral = unicycle_inputs(odometry_poses, np.diff(stamps))
    if streams.truth is not None:
        poses = compose(interpolate_poses(streams.truth, stamps), mount)
    else:
        poses = np.full((len(stamps), 3), np.nan)
    ranges = np.array(scans.ranges[keep], dtype=float)
    with np.errstate(invalid="ignore"):
        ranges[~np.isfinite(ranges) | (ranges < scans.range_min) | (ranges >= scans.range_max)] = np.inf
    angles = wrap_angle(scans.angles + offset[2])
    rangefinder = Rangefinder(beam_angles=tuple(float(a) for a in angles), max_range=scans.range_max)
    steps = len(stamps) - 1
    return Recording(
        times=stamps - stamps[0],
        poses=poses,
        executed=inputs,
        odometry=inputs,
        ranges=ranges,
        collisions=np.zeros(steps, dtype=bool),
        arena=world_map,
        rangefinder=rangefinder,
        odometry_noise=odometry_noise if odometry_noise is not None else OdometryNoise(),
        extra={
            "source": source,
            "has_truth": streams.truth is not None,
            "time_origin": float(streams.time_origin + stamps[0]),
            "laser_offset": [float(v) for v in offset],
            "dropped_scans": int(np.count_nonzero(~keep)),
            "odometry_lateral": [float(v) for v in lateral],
            "repairs": streams.repairs.to_dict() if streams.repairs is not None else None,
            "odometry_is_reference": bool(streams.odometry_is_reference),
        },
    )


def log_from_recording(recording: Recording, *, time_origin: float = 0.0) -> tuple[LogStreams, np.ndarray]:
    """The streams a robot would have logged for a recording (for :func:`~filter_zoo.world.logs.write_bag`).

    Scans are stamped at ``recording.times`` after ``time_origin`` with their beams sorted by angle
    (a ``LaserScan`` needs evenly spaced, increasing angles); odometry is the reported
    ``(u, w)`` integrated along exact arcs from the true start pose, stamped at the same
    times; the ground truth is ``recording.poses``.

    Returns
    -------
    streams : LogStreams
    velocities : numpy.ndarray, shape (K+1, 2)
        The odometry's ``(u, w)`` for each odometry message's twist (the last one repeated).

    Raises
    ------
    LogError
        If the beams are not evenly spaced once sorted.
    """
    angles = recording.rangefinder.angles
    order = np.argsort(angles)
    sorted_angles = angles[order]
    increments = np.diff(sorted_angles)
    if len(angles) > 1 and not np.allclose(increments, increments[0], rtol=0, atol=1e-9):
        raise LogError("a LaserScan needs evenly spaced beams; this recording's beam angles are not")
    increment = float(increments[0]) if len(angles) > 1 else 0.0
    ranges = recording.ranges[:, order]
    stamps = recording.times.copy()
    scans = ScanStream(stamps, ranges, float(sorted_angles[0]), increment, 0.0, recording.rangefinder.max_range)
    dt = np.diff(recording.times)
    odometry = np.empty((recording.steps + 1, 3))
    odometry[0] = recording.poses[0] if np.all(np.isfinite(recording.poses[0])) else 0.0
    for k in range(recording.steps):  # a cumulative chain: each pose depends on the one before
        u, w = recording.odometry[k]
        odometry[k + 1] = unicycle_step(odometry[k], u, w, dt[k])
    has_truth = bool(recording.extra.get("has_truth", True))
    truth = PoseStream(stamps, recording.poses.copy()) if has_truth else None
    velocities = np.vstack([recording.odometry, recording.odometry[-1:]]) if recording.steps else np.zeros((1, 2))
    streams = LogStreams(scans, PoseStream(stamps, odometry), truth, np.zeros(3), "recording", time_origin)
    return streams, velocities
