"""Scenarios that replay a recorded log instead of simulating.

A scenario file with a ``[log]`` table names a recording (``filter-zoo import``'s
``.npz``) or a log to import on the fly (a CARMEN log, a ROS bag, a ROS 2 bag
folder or a folder in the CSV layout), and takes the tables a simulated
scenario takes for what the estimators are told::

    name = "my-robot"
    [log]
    file = "run.npz"            # relative to this file
    # scan = "/scan"; odom = "/odom"; truth = "/ground_truth"   (CARMEN: truth = "laser-pose")
    # laser_offset = [0.1, 0.0, 0.0]  # the laser in the base frame (a log imported on the fly)
    # strict = false            # refuse a log that needs repairs
    # drift = true              # simulated odometry drift: "auto" (default), false, or a table
    [map]                       # the estimators' map, as in a simulated scenario
    file = "map.yaml"           # default: the recording's map ([log] map = "..." names one too)
    [lidar]                     # the beams come from the log; only these may be set
    max_beams = 60              # amcl's laser_max_beams
    # range_min = 0.1; range_max = 30.0
    [measurement]
    model = "likelihood-field"  # or "beam"; amcl's z_hit, sigma_hit, ...
    [motion]
    model = "odometry"          # amcl's model: odom_alpha1 .. odom_alpha4; or "unicycle"
    odom_alpha1 = 0.2
    [prior]
    kind = "gaussian"           # or "uniform" (over the map's free space)
    pose = [0.0, 0.0, 0.0]      # where the robot starts; needed without ground truth
    std = [0.1, 0.1, 0.1]

A replay needs no controller and checks none. Every run replays the same scans;
runs differ in the estimators' random streams and, when the log's odometry is
its reference trajectory (a corrected log), in the simulated odometry drift
drawn from the run's seed (:mod:`filter_zoo.world.logs.drift`; ``drift =
false`` replays the reference as odometry). Without ground truth the
Cramer-Rao bound and every error metric are undefined: trials record
truth-free scores instead (:mod:`filter_zoo.comparisons.measures.truth_free`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.comparisons.scenarios.builtins import SCENARIOS
from filter_zoo.comparisons.scenarios.example_maps import EXAMPLES
from filter_zoo.comparisons.scenarios.file_tables import (
    lidar_from_table,
    map_from_table,
    measurement_from_table,
    read_map_file,
)
from filter_zoo.comparisons.scenarios.model import PriorSpec, Scenario, StartDistribution, _pose
from filter_zoo.comparisons.scenarios.motion import MotionSpec, motion_from_table
from filter_zoo.comparisons.scenarios.sensors import MeasurementSpec
from filter_zoo.world.logs import read_log, recording_from_log
from filter_zoo.world.logs.drift import OdometryDrift, with_drift
from filter_zoo.world.logs.streams import check_laser_offset
from filter_zoo.world.maps.protocol import Map
from filter_zoo.world.recording import Recording
from filter_zoo.world.sensors.lidar import Lidar
from filter_zoo.world.sensors.noise import OdometryNoise

LOG_KEYS = frozenset({"file", "scan", "odom", "truth", "map", "laser_offset", "strict", "drift"})
DOCUMENT_KEYS = frozenset({"name", "description", "log", "prior", "map", "lidar", "measurement", "motion"})
PRIOR_KEYS = frozenset({"kind", "pose", "std", "initial_cov_xx", "initial_cov_yy", "initial_cov_aa"})
#: What a ``[lidar]`` table of a log scenario may set: the beams themselves are the log's.
LOG_LIDAR_KEYS = ("max_beams", "range_min", "range_max")


def log_map(name: str) -> Map:
    """The map a log was driven in: a map file (map_server ``.yaml`` or polygon-map ``.toml``) or a built-in scenario's.

    Raises
    ------
    ValueError
        Naming the value: neither a map file nor a built-in scenario.
    """
    if name.endswith((".yaml", ".yml", ".toml")):
        return read_map_file(Path(name))
    if name in SCENARIOS.simulated():
        return SCENARIOS[name].arena
    raise ValueError(
        f"scenario.log.map must be a map file (.yaml, .toml) or a built-in scenario "
        f"({sorted(SCENARIOS.simulated())}), got {name!r}"
    )


@functools.lru_cache(maxsize=8)
def _load(
    path: str,
    scan: str,
    odom: str,
    truth: str | None,
    map_name: str,
    laser_offset: tuple[float, float, float] | None,
    strict: bool,
    stamp: float,
) -> Recording:
    """The log's recording, read once per process (``stamp``, the file's mtime, keys the cache)."""
    if path.endswith(".npz"):
        return Recording.load(path)
    streams = read_log(
        path, scan_topic=scan, odom_topic=odom, truth_topic=truth, laser_offset=laser_offset, strict=strict
    )
    return recording_from_log(streams, log_map(map_name))


def log_lidar(recording: Recording, settings: Mapping[str, Any], where: str = "scenario.lidar") -> Lidar | None:
    """The log's beams as a :class:`~filter_zoo.world.sensors.lidar.Lidar` with ``settings`` applied.

    ``None`` when the log's beams are not evenly spaced (a lidar cannot describe
    them) and nothing is asked of one.

    Raises
    ------
    ValueError
        Naming the key: a setting other than :data:`LOG_LIDAR_KEYS`, a bad
        value, or settings for beams a lidar cannot describe.
    """
    unknown = sorted(set(settings) - set(LOG_LIDAR_KEYS))
    if unknown:
        raise ValueError(
            f"{where}.{unknown[0]} comes from the log; a log scenario's lidar sets only {list(LOG_LIDAR_KEYS)}"
        )
    angles = recording.rangefinder.angles
    ordered = np.sort(angles)
    steps = np.diff(ordered)
    if len(angles) > 1 and not np.allclose(steps, steps[0], rtol=0, atol=1e-6):
        if settings:
            raise ValueError(f"{where}: the log's beams are not evenly spaced, so no lidar describes them")
        return None
    table: dict[str, Any] = {
        "angle_min": float(ordered[0]),
        "angle_max": float(ordered[-1]),
        "angle_increment": float(steps[0]) if len(angles) > 1 else 1.0,
        "range_max": recording.rangefinder.max_range,
        "order": [int(v) for v in np.argsort(np.argsort(angles, kind="stable"), kind="stable")],
        **settings,
    }
    return lidar_from_table(table, where)


@dataclass(frozen=True)
class LogScenario(Scenario):
    """A scenario whose every run is the same recorded log.

    Parameters
    ----------
    log : str
        Path of the recording (``.npz``) or of the log to import.
    scan_topic, odom_topic, truth_topic, map_name, laser_offset, strict
        How to import a log that is not yet a recording (as ``filter-zoo import``).
    prior_pose : (x, y, theta) or None
        Centre of a Gaussian prior; without it the log's first true pose is used,
        and a log without ground truth needs it.
    replay_map : map or None
        The estimators' map (``[map]``); ``None``: the recording's, or ``map_name``'s.
    lidar_settings : tuple of (key, value)
        ``[lidar]`` settings (:data:`LOG_LIDAR_KEYS`) on the log's beams.
    drift : "auto", "off" or OdometryDrift
        Simulated odometry drift: ``auto`` applies the default
        :class:`~filter_zoo.world.logs.drift.OdometryDrift` when the log's odometry is
        its reference trajectory.
    replay_until : float or None
        Replay only the first this many seconds (:meth:`with_duration`).
    """

    log: str = ""
    scan_topic: str = "/scan"
    odom_topic: str = "/odom"
    truth_topic: str | None = None
    map_name: str = "tracking"
    laser_offset: tuple[float, float, float] | None = None
    strict: bool = False
    prior_pose: tuple[float, float, float] | None = None
    replay_map: Any = None
    lidar_settings: tuple[tuple[str, Any], ...] = ()
    drift: Any = "auto"
    replay_until: float | None = None

    def __post_init__(self) -> None:
        if self.laser_offset is not None:
            offset = check_laser_offset(self.laser_offset, "scenario.log.laser_offset")
            object.__setattr__(self, "laser_offset", tuple(float(v) for v in offset))
        if not (self.drift in ("auto", "off") or isinstance(self.drift, OdometryDrift)):
            raise ValueError(f"scenario.log.drift must be 'auto', 'off' or an OdometryDrift, got {self.drift!r}")
        recording = self.recording()
        world_map = self.replay_map if self.replay_map is not None else recording.arena
        lidar = log_lidar(recording, dict(self.lidar_settings))
        rangefinder = recording.rangefinder if lidar is None else lidar.rangefinder(recording.rangefinder.noise)
        full = float(recording.times[-1])
        duration = full if self.replay_until is None else min(self.replay_until, full)
        dt = np.diff(recording.times)
        # The replayed log fixes the world: its map, sensor, length and pace. The start is the log's, so
        # a uniform start keeps the simulated scenario's start-pose check off the log's map.
        for name, value in (
            ("arena", world_map),
            ("rangefinder", rangefinder),
            ("lidar", lidar),
            ("odometry_noise", recording.odometry_noise if self.assumed_odometry is None else self.assumed_odometry),
            ("duration", duration),
            ("dt", min(float(np.median(dt)) if len(dt) else 0.1, duration)),
            ("start", StartDistribution("uniform")),
        ):
            object.__setattr__(self, name, value)
        super().__post_init__()
        if self.prior_pose is not None:
            object.__setattr__(self, "prior_pose", _pose("scenario.prior.pose", self.prior_pose))
            if not self.arena.is_valid(np.array([self.prior_pose]))[0]:
                raise ValueError(f"scenario.prior.pose {list(self.prior_pose)} is outside the map's free space")
        if self.prior_spec.kind == "gaussian" and self.prior_pose is None and not recording.has_truth:
            raise ValueError(
                f"scenario.prior.pose is needed: the log {self.log!r} has no ground truth to centre a Gaussian prior on"
            )

    def _check_controller(self) -> None:
        """A replay has no controller: the log's robot drove itself."""

    def recording(self) -> Recording:
        """The log as a recording (read once per process)."""
        path = os.fspath(self.log)
        try:
            stamp = Path(path).stat().st_mtime
        except OSError:
            raise ValueError(f"scenario.log.file {path!r} does not exist") from None
        if path.endswith(".npz") and (self.laser_offset is not None or self.strict):
            raise ValueError(
                "scenario.log.laser_offset and strict apply to a log imported on the fly, not to a recording (.npz)"
            )
        return _load(
            path,
            self.scan_topic,
            self.odom_topic,
            self.truth_topic,
            self.map_name,
            self.laser_offset,
            self.strict,
            stamp,
        )

    @property
    def odometry_drift(self) -> OdometryDrift | None:
        """The drift each run's odometry gets, or ``None`` (the log's odometry as it is)."""
        if isinstance(self.drift, OdometryDrift):
            return self.drift
        if self.drift == "auto" and self.recording().extra.get("odometry_is_reference", False):
            return OdometryDrift()
        return None

    def with_duration(self, duration: float) -> Scenario:
        """The same replay over its first ``duration`` seconds (at most the log's; at least two scans)."""
        if not duration > 0:
            raise ValueError(f"duration must be > 0, got {duration!r}")
        return dataclasses.replace(self, replay_until=float(duration))

    def simulate(
        self, seed: int | np.random.SeedSequence | None = None, rng: np.random.Generator | None = None
    ) -> Recording:
        """The log on this scenario's map and beams; the seed draws only the odometry drift (if any)."""
        recording = self.recording()
        keep = int(np.searchsorted(recording.times, self.duration, side="right"))
        keep = max(keep, 2)
        ranges = np.array(recording.ranges[:keep])
        ranges[ranges >= self.rangefinder.max_range] = np.inf
        if self.lidar is not None:
            ranges[ranges < self.lidar.range_min] = np.inf
        extra = {**recording.extra, "scenario": self.name}
        if self.lidar is not None:
            extra["lidar"] = {"max_beams": self.lidar.max_beams, "beams": self.rangefinder.beam_count}
        if self.prior_spec.kind == "gaussian":
            mean = self.prior_pose if self.prior_pose is not None else recording.poses[0]
            extra["prior_mean"] = [float(value) for value in mean]
        replay = dataclasses.replace(
            recording,
            times=recording.times[:keep],
            poses=recording.poses[:keep],
            executed=recording.executed[: keep - 1],
            odometry=recording.odometry[: keep - 1],
            ranges=ranges,
            collisions=recording.collisions[: keep - 1],
            arena=self.arena,
            rangefinder=self.rangefinder,
            kidnap_step=-1,
            extra=extra,
        )
        drift = self.odometry_drift
        if drift is None:
            return replay
        if seed is not None and rng is not None:
            raise ValueError("give seed or rng, not both")
        generator = rng if rng is not None else np.random.default_rng(seed)
        return with_drift(replay, drift, generator)

    def to_dict(self) -> dict[str, Any]:
        log: dict[str, Any] = {
            "file": os.fspath(self.log),
            "scan": self.scan_topic,
            "odom": self.odom_topic,
            "map": self.map_name,
        }
        if self.truth_topic:
            log["truth"] = self.truth_topic
        if self.laser_offset is not None:
            log["laser_offset"] = list(self.laser_offset)
        if self.strict:
            log["strict"] = True
        if isinstance(self.drift, OdometryDrift):
            log["drift"] = self.drift.to_dict()
        elif self.drift == "off":
            log["drift"] = False
        prior: dict[str, Any] = {"kind": self.prior_spec.kind, "std": list(self.prior_spec.std)}
        if self.prior_pose is not None:
            prior["pose"] = list(self.prior_pose)
        out: dict[str, Any] = {"name": self.name, "description": self.description, "log": log, "prior": prior}
        if self.lidar_settings:
            out["lidar"] = dict(self.lidar_settings)
        if self.measurement.kind != "beam":
            out["measurement"] = {"model": self.measurement.kind, **dict(self.measurement.parameters)}
        if self.motion.kind != "unicycle":
            out["motion"] = self.motion.to_table()
        return out


def _relative_map(name: str, folder: Path) -> str:
    """A map file named in a scenario file is relative to that file's folder; a scenario name is kept."""
    if name.endswith((".yaml", ".yml", ".toml")) and not Path(name).is_absolute():
        return os.fspath(folder / name)
    return name


def _drift(value: Any) -> Any:
    if value is True or value == "auto":
        return "auto"
    if value is False:
        return "off"
    if isinstance(value, Mapping):
        return OdometryDrift.from_mapping(dict(value), "scenario.log.drift")
    raise ValueError(f'scenario.log.drift must be true, false, "auto" or a table of drift parameters, got {value!r}')


def log_scenario_from_dict(data: Mapping[str, Any], folder: Path) -> LogScenario:
    """Build a :class:`LogScenario` from a scenario file's tables (paths relative to ``folder``).

    Raises
    ------
    ValueError
        Naming the key and value: unknown keys, a missing ``log.file``, a bad
        table, a prior without the pose a log without ground truth needs.
    """
    unknown = sorted(set(data) - DOCUMENT_KEYS)
    if unknown:
        raise ValueError(f"scenario.{unknown[0]} is not allowed with a [log] table; allowed: {sorted(DOCUMENT_KEYS)}")
    log = data["log"]
    if not isinstance(log, Mapping):
        raise ValueError(f"scenario.log must be a table, got {log!r}")
    unknown = sorted(set(log) - LOG_KEYS)
    if unknown:
        raise ValueError(f"scenario.log.{unknown[0]} is not a log key; allowed: {sorted(LOG_KEYS)}")
    if not isinstance(log.get("file"), str) or not log["file"]:
        raise ValueError(f"scenario.log.file must name the recording or log file, got {log.get('file')!r}")
    for key in ("scan", "odom", "truth", "map"):
        if key in log and not isinstance(log[key], str):
            raise ValueError(f"scenario.log.{key} must be a string, got {log[key]!r}")
    if "strict" in log and not isinstance(log["strict"], bool):
        raise ValueError(f"scenario.log.strict must be true or false, got {log['strict']!r}")
    if "map" in log and "map" in data:
        raise ValueError("scenario.log.map and scenario.map both name the map; give one")
    offset = None if "laser_offset" not in log else check_laser_offset(log["laser_offset"], "scenario.log.laser_offset")
    prior = data.get("prior", {})
    if not isinstance(prior, Mapping) or set(prior) - PRIOR_KEYS:
        raise ValueError(f"scenario.prior must be a table with keys {sorted(PRIOR_KEYS)}, got {prior!r}")
    spec = PriorSpec(**{key: prior[key] for key in PRIOR_KEYS - {"pose"} if key in prior})
    replay_map = map_from_table(data["map"], "scenario.map", folder)[0] if "map" in data else None
    lidar = data.get("lidar", {})
    if not isinstance(lidar, Mapping):
        raise ValueError(f"scenario.lidar must be a table, got {lidar!r}")
    kwargs: dict[str, Any] = {}
    if "measurement" in data:
        kwargs["measurement"] = measurement_from_table(data["measurement"], "scenario.measurement")
    if "motion" in data:
        motion = motion_from_table(data["motion"], "scenario.motion")
        kwargs["motion"] = motion
        noise = motion.odometry_noise(OdometryNoise())
        if noise is not None:
            kwargs["assumed_odometry"] = noise
    path = Path(log["file"])
    return LogScenario(
        name=data.get("name", path.stem),
        description=data.get("description", f"replay of the log {path.name}"),
        prior_spec=spec,
        log=os.fspath(path if path.is_absolute() else folder / path),
        scan_topic=log.get("scan", "/scan"),
        odom_topic=log.get("odom", "/odom"),
        truth_topic=log.get("truth"),
        map_name=_relative_map(log.get("map", "tracking"), folder),
        laser_offset=None if offset is None else (float(offset[0]), float(offset[1]), float(offset[2])),
        strict=bool(log.get("strict", False)),
        prior_pose=None if "pose" not in prior else prior["pose"],
        replay_map=replay_map,
        lidar_settings=tuple(sorted(lidar.items())),
        drift=_drift(log.get("drift", "auto")),
        **kwargs,
    )


#: The shipped real-data scenario (see ``comparisons/scenarios/examples/aces-corrected.md``).
REAL_DATA_SCENARIO = "aces"
_ACES_DESCRIPTION = (
    "Real data: ACES3 building (UT Austin), 440 scans over 22 min against GMapping's scan-matched reference; "
    "likelihood field on 60 of 180 beams, amcl's odometry model, simulated odometry drift"
)


def aces_scenario() -> LogScenario:
    """The shipped ACES log on its map from ``map-from-log``, set up as an amcl user would (60 beams, likelihood field)."""
    return LogScenario(
        name=REAL_DATA_SCENARIO,
        description=_ACES_DESCRIPTION,
        log=os.fspath(EXAMPLES / "aces-corrected.log"),
        truth_topic="laser-pose",
        replay_map=read_map_file(EXAMPLES / "aces.yaml"),
        lidar_settings=(("max_beams", 60),),
        measurement=MeasurementSpec("likelihood-field"),
        motion=MotionSpec("diff"),
        prior_spec=PriorSpec("gaussian", (0.1, 0.1, 0.05)),
    )


SCENARIOS.add_lazy(REAL_DATA_SCENARIO, _ACES_DESCRIPTION, aces_scenario)
