"""The scenario data model: start distribution, prior, and the :class:`Scenario` itself.

A :class:`Scenario` fixes the true world (arena, rangefinder with its true
noise, odometry noise, controller, integrator, ray caster), the run
(duration, period, start-pose distribution, a kidnap), what the estimators are
told (their prior and the :class:`~filter_zoo.estimators.models.model.Model` they assume, which
defaults to the truth), and draws one :class:`~filter_zoo.world.recording.Recording` per
seed.

Randomness: :meth:`Scenario.simulate` splits its seed into three independent
streams (start pose, simulation, prior offset), so a scenario's recordings
depend only on the seed. A Gaussian prior is centred on the true start pose
plus a draw from the prior itself, so the truth is a sample from the prior
the estimators are given (a consistent filter then has NEES ~ chi-square(3)
from the first step); that draw is stored in ``recording.extra["prior_mean"]``
so every estimator gets the same prior.

The true world may be any map (:data:`~filter_zoo.world.config.MAP_TYPES`:
the arena, a polygon map, an occupancy grid, or a PyBullet scene file with its
sliced grid, :class:`~filter_zoo.world.scenes.scene_map.SceneMap`), the sensor a
``sensor_msgs/LaserScan``-style :class:`~filter_zoo.world.sensors.lidar.Lidar`, and
the estimators may be told another map (``assumed_map``; a scene's sliced
grid by default) and a measurement model (:class:`MeasurementSpec`: the beam
model or amcl's likelihood field).

Documented limits, checked when a scenario is made (from Python or a file):
``duration`` in (0, :data:`MAX_DURATION`] s, at most :data:`MAX_STEPS`
control steps, and ``name`` / ``recordings_from`` safe as folder names
(:class:`~filter_zoo.estimators.parameters.SafeName`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from filter_zoo.comparisons.scenarios.motion import MotionSpec
from filter_zoo.comparisons.scenarios.sensors import (
    MeasurementSpec,
)
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.parameters import Constraint, Interval, Options, SafeName, check_value
from filter_zoo.estimators.priors import GaussianPrior, Prior, UniformPrior
from filter_zoo.world.config import MAP_TYPES, to_dict
from filter_zoo.world.controllers import Braitenberg, Constant, RuleBased
from filter_zoo.world.integrators import integrator_by_name
from filter_zoo.world.kinematics import wrap_angle
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.maps.protocol import Map
from filter_zoo.world.recording import Recording
from filter_zoo.world.scenes.scene_map import SceneMap
from filter_zoo.world.sensors.lidar import Lidar
from filter_zoo.world.sensors.noise import OdometryNoise, RangeNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder
from filter_zoo.world.simulation import MAX_STEPS, RAY_CASTERS, Kidnap
from filter_zoo.world.simulation import simulate as simulate_world
from filter_zoo.world.validation import require_finite, require_in_range, require_non_negative, require_positive

#: Longest run a scenario may ask for (s): an hour of robot time.
MAX_DURATION = 3600.0
#: Range of a Gaussian prior's standard deviations (m, m, rad): below a micrometre the covariance's
#: square and inverse leave float64's range in a filter's update; above a kilometre the prior says nothing
#: a uniform prior would not.
PRIOR_STD_RANGE = (1e-6, 1e3)
#: Constraints of the scenario's plain fields, shared with scenario files.
SCENARIO_CONSTRAINTS: dict[str, list[Any]] = {
    "name": [SafeName()],
    "duration": [Interval(float, 0.0, MAX_DURATION, closed="right")],
    "dt": [Interval(float, 0.0, None, closed="neither")],
}

CONTROLLERS: dict[str, type] = {"braitenberg": Braitenberg, "rule-based": RuleBased, "constant": Constant}
_CONTROLLER_TAGS = {cls: tag for tag, cls in CONTROLLERS.items()}
START_KINDS = ("fixed", "uniform", "gaussian")
PRIOR_KINDS = ("gaussian", "uniform")


def _pose(name: str, value: Any) -> tuple[float, float, float]:
    if np.shape(value) != (3,):
        raise ValueError(f"{name} must be (x, y, theta), got {value!r}")
    require_finite(name, value)
    x, y, theta = (float(v) for v in value)
    return x, y, theta


@dataclass(frozen=True)
class StartDistribution:
    """Where the robot starts each run.

    Parameters
    ----------
    kind : {"fixed", "uniform", "gaussian"}
        ``fixed``: always ``pose``; ``uniform``: a uniform valid pose;
        ``gaussian``: ``pose`` plus zero-mean Gaussian noise of standard
        deviations ``std``, redrawn until valid.
    pose : (x, y, theta)
    std : (sx, sy, stheta)
        For ``gaussian`` (m, m, rad).
    """

    kind: str = "fixed"
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    std: tuple[float, float, float] = (0.0, 0.0, 0.0)

    #: Declared once, for this constructor and for scenario files.
    _field_constraints: ClassVar[dict[str, list[Any]]] = {"kind": [Options(START_KINDS)]}

    def __post_init__(self) -> None:
        check_value("start", "kind", self.kind, self._field_constraints["kind"], ".")
        object.__setattr__(self, "pose", _pose("start.pose", self.pose))
        object.__setattr__(self, "std", _pose("start.std", self.std))
        require_non_negative("start.std", self.std)

    def draw(self, arena: Map, rng: np.random.Generator) -> np.ndarray:
        """One start pose, shape (3,), valid in ``arena``."""
        if self.kind == "uniform":
            return arena.sample_valid(1, rng)[0]
        if self.kind == "fixed":
            pose = np.array(self.pose)
            if not arena.is_valid(pose[None])[0]:
                raise ValueError(f"start.pose {self.pose} is outside the walls or inside an obstacle")
            return pose
        for _ in range(100):
            # Batches of candidates keep the rejection loop short and vectorised.
            candidates = rng.normal(self.pose, self.std, size=(64, 3))
            valid = np.flatnonzero(arena.is_valid(candidates))
            if valid.size:
                pose = candidates[valid[0]]
                pose[2] = wrap_angle(pose[2])
                return pose
        raise ValueError(f"start: no valid pose found near {self.pose} with std {self.std}")


#: amcl's ``initial_cov_*`` defaults (ROS 1): variances of x, y (m^2) and heading (rad^2).
INITIAL_COV_DEFAULTS = {"initial_cov_xx": 0.25, "initial_cov_yy": 0.25, "initial_cov_aa": (math.pi / 12) ** 2}
_VARIANCE: list[Constraint] = [Options((None,)), Interval(float, 0.0, None, closed="neither")]


@dataclass(frozen=True)
class PriorSpec:
    """What the estimators are told about the start.

    Parameters
    ----------
    kind : {"gaussian", "uniform"}
        ``gaussian``: covariance ``diag(std^2)`` around the true start plus a
        draw from that Gaussian (see the module docstring); ``uniform``: no idea.
    std : (sx, sy, stheta)
        Prior standard deviations (m, m, rad) for ``gaussian``, each in
        :data:`PRIOR_STD_RANGE` (1e-6 to 1e3).
    initial_cov_xx, initial_cov_yy, initial_cov_aa : float or None
        amcl's way to say it: *variances* (m^2, m^2, rad^2) instead of ``std``;
        given one, the others not given take amcl's defaults (0.25, 0.25,
        (pi/12)^2). They are stored as ``std`` (the square roots).
    """

    kind: str = "gaussian"
    std: tuple[float, float, float] = (0.1, 0.1, 0.1)
    initial_cov_xx: float | None = None
    initial_cov_yy: float | None = None
    initial_cov_aa: float | None = None

    #: Declared once, for this constructor and for scenario files.
    _field_constraints: ClassVar[dict[str, list[Any]]] = {
        "kind": [Options(PRIOR_KINDS)],
        **{name: _VARIANCE for name in INITIAL_COV_DEFAULTS},
    }

    def __post_init__(self) -> None:
        check_value("prior", "kind", self.kind, self._field_constraints["kind"], ".")
        object.__setattr__(self, "std", _pose("prior.std", self.std))
        require_positive("prior.std", self.std)
        variances = {name: getattr(self, name) for name in INITIAL_COV_DEFAULTS}
        if any(value is not None for value in variances.values()):
            for name, value in variances.items():
                check_value("prior", name, value, _VARIANCE, ".")
            if self.std != PriorSpec.std:
                raise ValueError("prior: give std or initial_cov_xx/yy/aa (variances), not both")
            chosen = [INITIAL_COV_DEFAULTS[name] if value is None else value for name, value in variances.items()]
            object.__setattr__(self, "std", tuple(math.sqrt(value) for value in chosen))
            for name in INITIAL_COV_DEFAULTS:
                object.__setattr__(self, name, None)
        require_in_range("prior.std", self.std, *PRIOR_STD_RANGE, unit="(m, m, rad)")

    @property
    def cov(self) -> np.ndarray:
        """The Gaussian prior's covariance (3, 3)."""
        return np.diag(np.square(self.std))


@dataclass(frozen=True)
class Scenario:
    """One comparison setting (see the module docstring).

    Parameters
    ----------
    name : str
        Identifier, used in result paths and seed derivation.
    description : str
        One line for listings.
    arena : Arena or any map of :data:`~filter_zoo.world.config.MAP_TYPES`
        The true world (a :class:`~filter_zoo.world.scenes.scene_map.SceneMap`
        for a PyBullet scene file).
    rangefinder : Rangefinder
        The true sensor, with its true noise (its beams those of ``lidar`` when one is given).
    odometry_noise : OdometryNoise
        The true odometry noise.
    controller : callable ``ranges -> (u, w)``
        One of :data:`CONTROLLERS` (needed for scenario files and sweep records).
    duration, dt : float
        Run length and control period (s).
    start : StartDistribution
    prior_spec : PriorSpec
        The estimators' prior (:meth:`prior` builds it for a recording).
    assumed_rangefinder, assumed_odometry : optional
        What the estimators assume instead of the truth (``None``: the truth).
    kidnap_time : float or None
        Teleport the robot at this time (s) to ``kidnap_pose`` or, if that is
        ``None``, to a uniform valid pose.
    kidnap_pose : (x, y, theta) or None
    ray_caster : {"pybullet", "analytic"}
        Where the simulator's true ranges come from: PyBullet's ``rayTestBatch``
        or the map's own analytic caster.
    integrator : str
        A name from :data:`filter_zoo.world.integrators.INTEGRATORS`.
    lidar : Lidar or None
        The scan's geometry (``range_min``, ``max_beams`` for the estimators);
        ``None``: the rangefinder's beams as they are.
    measurement : MeasurementSpec
        The estimators' measurement model (default the beam model).
    motion : MotionSpec
        The estimators' motion model (default the unicycle with the assumed
        odometry noise; or one of amcl's odometry models).
    assumed_map : map or None
        The estimators' map instead of the truth's (``None``: the true map,
        or a scene's sliced grid).
    readings_noise : range noise or None
        Redraw every reading from the exact ranges along the simulated
        trajectory with this noise instead (``None``: keep the simulated
        readings). With ``recordings_from`` naming another scenario, the two
        share trajectories, odometry and starts run for run and differ only in
        the noise of the readings the estimators get: the design that
        isolates what a noise *shape* does. The estimators are told this noise
        (unless ``assumed_rangefinder`` says otherwise).
    recordings_from : str
        The scenario whose random streams a sweep simulates this one with
        (default: its own name). Two scenarios with the same truth that differ
        only in what the estimators are told (their model or prior) and name
        the same ``recordings_from`` get identical recordings run for run: a
        paired comparison.
    """

    name: str
    description: str = ""
    arena: Map = field(default_factory=Arena)
    rangefinder: Rangefinder = field(default_factory=Rangefinder)
    odometry_noise: OdometryNoise = field(default_factory=OdometryNoise)
    controller: Any = field(default_factory=Braitenberg)
    duration: float = 60.0
    dt: float = 0.1
    start: StartDistribution = field(default_factory=StartDistribution)
    prior_spec: PriorSpec = field(default_factory=PriorSpec)
    assumed_rangefinder: Rangefinder | None = None
    assumed_odometry: OdometryNoise | None = None
    kidnap_time: float | None = None
    kidnap_pose: tuple[float, float, float] | None = None
    ray_caster: str = "pybullet"
    integrator: str = "rk4"
    recordings_from: str = ""
    lidar: Lidar | None = None
    measurement: MeasurementSpec = field(default_factory=MeasurementSpec)
    assumed_map: Map | None = None
    readings_noise: Any = None
    motion: MotionSpec = field(default_factory=MotionSpec)

    def __post_init__(self) -> None:
        for key in ("name", "duration", "dt"):
            check_value("scenario", key, getattr(self, key), SCENARIO_CONSTRAINTS[key], ".")
        for key, value in (("arena", self.arena), ("assumed_map", self.assumed_map)):
            if not isinstance(value, MAP_TYPES) and not (key == "assumed_map" and value is None):
                names = ", ".join(kind.__name__ for kind in MAP_TYPES)
                raise ValueError(f"scenario.{key} must be a map ({names}), got {type(value).__name__}")
        if isinstance(self.assumed_map, SceneMap):
            raise ValueError("scenario.assumed_map must be a map the estimators can cast on, not a SceneMap")
        for key, kind in (
            ("rangefinder", Rangefinder),
            ("odometry_noise", OdometryNoise),
            ("start", StartDistribution),
            ("prior_spec", PriorSpec),
            ("measurement", MeasurementSpec),
            ("motion", MotionSpec),
        ):
            if not isinstance(getattr(self, key), kind):
                raise ValueError(f"scenario.{key} must be a {kind.__name__}, got {getattr(self, key)!r}")
        if type(self.controller) not in _CONTROLLER_TAGS:
            raise ValueError(
                f"scenario.controller must be one of {sorted(CONTROLLERS)} (filter_zoo.world.controllers), got {self.controller!r}"
            )
        if self.dt > self.duration:
            raise ValueError(f"scenario.dt must be <= duration ({self.duration}), got {self.dt!r}")
        if self.duration / self.dt > MAX_STEPS:
            raise ValueError(
                f"scenario.duration / dt must be at most {MAX_STEPS} steps, got {self.duration!r} / {self.dt!r}"
            )
        if self.assumed_rangefinder is not None and not isinstance(self.assumed_rangefinder, Rangefinder):
            raise ValueError(f"scenario.assumed_rangefinder must be a Rangefinder, got {self.assumed_rangefinder!r}")
        if self.readings_noise is not None and not isinstance(self.readings_noise, RangeNoise):
            raise ValueError(f"scenario.readings_noise must be a range noise model, got {self.readings_noise!r}")
        if self.assumed_odometry is not None and not isinstance(self.assumed_odometry, OdometryNoise):
            raise ValueError(f"scenario.assumed_odometry must be an OdometryNoise, got {self.assumed_odometry!r}")
        if self.kidnap_time is not None:
            require_finite("scenario.kidnap_time", self.kidnap_time)
            if not 0 < self.kidnap_time <= self.duration:
                raise ValueError(f"scenario.kidnap_time must be in (0, {self.duration}], got {self.kidnap_time!r}")
        if self.kidnap_pose is not None:
            object.__setattr__(self, "kidnap_pose", _pose("scenario.kidnap_pose", self.kidnap_pose))
        if self.ray_caster not in RAY_CASTERS:
            raise ValueError(f"scenario.ray_caster must be one of {list(RAY_CASTERS)}, got {self.ray_caster!r}")
        integrator_by_name(self.integrator)
        self._check_sensor()
        # Fixed poses are checked now, not when the first trial simulates (a sweep would record failed trials).
        for key, pose in (
            ("start.pose", self.start.pose if self.start.kind == "fixed" else None),
            ("kidnap_pose", self.kidnap_pose),
        ):
            if pose is not None and not self.arena.is_valid(np.array([pose]))[0]:
                raise ValueError(f"scenario.{key} {list(pose)} is outside the walls or inside an obstacle of the arena")
        if self.recordings_from != "":
            check_value("scenario", "recordings_from", self.recordings_from, SCENARIO_CONSTRAINTS["name"], ".")

    def _check_sensor(self) -> None:
        """The lidar, the rangefinder, the controller and the measurement model must fit together."""
        if self.lidar is not None:
            if not isinstance(self.lidar, Lidar):
                raise ValueError(f"scenario.lidar must be a Lidar, got {self.lidar!r}")
            if not np.array_equal(self.lidar.angles, self.rangefinder.angles) or (
                self.lidar.range_max != self.rangefinder.max_range
            ):
                raise ValueError(
                    "scenario.rangefinder must have the lidar's beams and range_max (build it with lidar.rangefinder())"
                )
        self._check_controller()
        self.measurement.build(self.estimator_map, self.lidar, self.rangefinder.noise)

    def _check_controller(self) -> None:
        """The controller must drive on the rangefinder's beams (a replayed log has none to check)."""
        beams = self.rangefinder.beam_count
        weights = getattr(self.controller, "speed_weights", None)
        if weights is not None and len(weights) != beams:
            raise ValueError(
                f"scenario.controller has {len(weights)} weights for a {beams}-beam rangefinder "
                "(braitenberg_for(lidar) places the assignment's weights on any lidar)"
            )
        if isinstance(self.controller, RuleBased) and beams != 5:
            raise ValueError(f"scenario.controller 'rule-based' needs the assignment's five beams, got {beams}")

    @property
    def estimator_map(self) -> Map:
        """The map the estimators are told: ``assumed_map``, a scene's sliced grid, or the true map."""
        if self.assumed_map is not None:
            return self.assumed_map
        return self.arena.grid if isinstance(self.arena, SceneMap) else self.arena

    def with_duration(self, duration: float) -> Scenario:
        """The same scenario over ``duration`` seconds, a kidnap moved to the same fraction of the run."""
        require_positive("duration", duration)
        kidnap_time = None
        if self.kidnap_time is not None:
            # Kept on the control grid so the teleport lands on a step.
            kidnap_time = max(self.dt, round(self.kidnap_time / self.duration * duration / self.dt) * self.dt)
        return dataclasses.replace(self, duration=float(duration), kidnap_time=kidnap_time)

    @property
    def recordings_key(self) -> str:
        """The name a sweep keys this scenario's world streams on (``recordings_from`` or, by default, ``name``)."""
        return self.recordings_from or self.name

    @property
    def readings_rangefinder(self) -> Rangefinder:
        """The rangefinder whose noise the estimators' readings carry: the true one, or it with ``readings_noise``."""
        if self.readings_noise is None:
            return self.rangefinder
        return dataclasses.replace(self.rangefinder, noise=self.readings_noise)

    # ------------------------------------------------------------ what estimators know
    def model(self) -> Model:
        """The :class:`~filter_zoo.estimators.models.model.Model` the estimators assume (the truth unless overridden)."""
        kwargs: dict[str, Any] = {
            "arena": self.estimator_map,
            "rangefinder": self.assumed_rangefinder or self.readings_rangefinder,
            "odometry": self.assumed_odometry or self.odometry_noise,
        }
        measurement = self.measurement.build(self.estimator_map, self.lidar, kwargs["rangefinder"].noise)
        # Only non-default models are passed: the beam model on every beam and the unicycle are the Model's own.
        if measurement is not None:
            kwargs["measurement"] = measurement
        motion = self.motion.build()
        if motion is not None:
            kwargs["motion"] = motion
        return Model(**kwargs)

    def prior(self, recording: Recording) -> Prior:
        """The estimators' prior for ``recording`` (every estimator gets this same one)."""
        if self.prior_spec.kind == "uniform":
            return UniformPrior()
        mean = recording.extra.get("prior_mean", recording.poses[0].tolist())
        return GaussianPrior(np.array(mean, dtype=float), self.prior_spec.cov)

    # ------------------------------------------------------------ the world
    def simulate(
        self, seed: int | np.random.SeedSequence | None = None, rng: np.random.Generator | None = None
    ) -> Recording:
        """Draw one recording.

        Parameters
        ----------
        seed : int or numpy.random.SeedSequence, optional
            Root of the run's three streams (start, simulation, prior offset).
        rng : numpy.random.Generator, optional
            Used instead of ``seed`` (its next draws seed the three streams).
        """
        if seed is not None and rng is not None:
            raise ValueError("give seed or rng, not both")
        if rng is not None:
            sequence = np.random.SeedSequence(rng.integers(0, 2**63, size=4).tolist())
            seed_record: Any = None
        elif isinstance(seed, np.random.SeedSequence):
            sequence = seed
            seed_record = {"entropy": _jsonable(sequence.entropy), "spawn_key": list(sequence.spawn_key)}
        else:
            if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
                raise ValueError(f"seed must be a non-negative integer or a SeedSequence, got {seed!r}")
            sequence = np.random.SeedSequence(None if seed is None else int(seed))
            seed_record = None if seed is None else int(seed)
        start_stream, world_stream, prior_stream = (np.random.default_rng(s) for s in sequence.spawn(3))
        start = self.start.draw(self.arena, start_stream)
        kidnap = None if self.kidnap_time is None else Kidnap(self.kidnap_time, self.kidnap_pose)
        recording = simulate_world(
            arena=self.arena,
            rangefinder=self.rangefinder,
            odometry_noise=self.odometry_noise,
            controller=self.controller,
            duration=self.duration,
            dt=self.dt,
            start=tuple(start),
            integrator=self.integrator,
            kidnap=kidnap,
            rng=world_stream,
            ray_caster=self.ray_caster,
        )
        if self.readings_noise is not None:
            # A fourth stream of the same seed: the first three (and so the trajectory) are untouched.
            (redraw_stream,) = (np.random.default_rng(s) for s in sequence.spawn(1))
            exact = self.rangefinder.expected(self.arena, recording.poses)
            recording = dataclasses.replace(recording, ranges=self.readings_rangefinder.measure(exact, redraw_stream))
        extra: dict[str, Any] = {"scenario": self.name}
        if self.lidar is not None:
            extra["lidar"] = to_dict(self.lidar)
        if self.prior_spec.kind == "gaussian":
            offset = prior_stream.multivariate_normal(np.zeros(3), self.prior_spec.cov)
            mean = recording.poses[0] + offset
            mean[2] = wrap_angle(mean[2])
            extra["prior_mean"] = [float(v) for v in mean]
        return dataclasses.replace(recording, seed=seed_record, extra=extra)

    # ------------------------------------------------------------ plain data
    def to_dict(self) -> dict[str, Any]:
        """The scenario as the nested tables of a scenario file (round-trips through :func:`scenario_from_dict`)."""
        controller = {"type": _CONTROLLER_TAGS[type(self.controller)], **to_dict_fields(self.controller)}
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "duration": self.duration,
            "dt": self.dt,
            "ray_caster": self.ray_caster,
            "integrator": self.integrator,
            "arena": to_dict(self.arena),
            "rangefinder": to_dict(self.rangefinder),
            "odometry": to_dict(self.odometry_noise),
            "controller": controller,
            "start": {"kind": self.start.kind, "pose": list(self.start.pose), "std": list(self.start.std)},
            "prior": {"kind": self.prior_spec.kind, "std": list(self.prior_spec.std)},
        }
        model: dict[str, Any] = {}
        if self.assumed_rangefinder is not None:
            model["rangefinder"] = to_dict(self.assumed_rangefinder)
        if self.assumed_odometry is not None:
            model["odometry"] = to_dict(self.assumed_odometry)
        if model:
            out["model"] = model
        if self.assumed_map is not None:
            model["map"] = to_dict(self.assumed_map)
            out["model"] = model
        if self.recordings_from:
            out["recordings_from"] = self.recordings_from
        if self.lidar is not None:
            out["lidar"] = to_dict(self.lidar)
        if self.measurement.kind != "beam":
            out["measurement"] = {"model": self.measurement.kind, **dict(self.measurement.parameters)}
        if self.motion.kind != "unicycle":
            out["motion"] = self.motion.to_table()
        if self.readings_noise is not None:
            out["readings"] = {"noise": to_dict(self.readings_noise)}
        if self.kidnap_time is not None:
            out["kidnap"] = {"time": self.kidnap_time}
            if self.kidnap_pose is not None:
                out["kidnap"]["pose"] = list(self.kidnap_pose)
        return out


def to_dict_fields(obj: Any) -> dict[str, Any]:
    """A dataclass's fields as plain values (tuples become lists)."""
    return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}


def _jsonable(value: Any) -> Any:
    if isinstance(value, (list, tuple, np.ndarray)):
        return [int(v) for v in value]
    return None if value is None else int(value)
