"""Scenarios: everything one comparison trial needs except the estimator.

A :class:`Scenario` fixes the true world (arena, rangefinder with its true
noise, odometry noise, controller, integrator, sensor back end), the run
(duration, period, start-pose distribution, a kidnap), what the estimators are
told (their prior and the :class:`~filter_zoo.estimators.model.Model` they assume, which
defaults to the truth), and draws one :class:`~filter_zoo.world.recording.Recording` per
seed.

Randomness: :meth:`Scenario.simulate` splits its seed into three independent
streams (start pose, simulation, prior offset), so a scenario's recordings
depend only on the seed. A Gaussian prior is centred on the true start pose
plus a draw from the prior itself, so the truth is a sample from the prior
the estimators are given (a consistent filter then has NEES ~ chi-square(3)
from the first step); that draw is stored in ``recording.extra["prior_mean"]``
so every estimator gets the same prior.

Built-ins (:data:`SCENARIOS`) use the PyBullet sensor: the data then come
from a physics engine's ray tests rather than from the analytic caster every
estimator uses as its map, so an error in that map cannot cancel out between
truth and estimate. Tests of other layers override ``sensor="analytic"``
(``dataclasses.replace``), which is several times faster.

The ``heavy-tailed`` built-in is the reference assignment's part (i) case: the
true range noise is Student-t (3 degrees of freedom), and *every* estimator is
told that true model. That is the fair comparison of the claim: with the same
knowledge, a particle filter can weight particles by the exact heavy-tailed
density, while a Kalman filter can only use its first two moments (a Gaussian
of the same variance, ``3 sigma^2``). Giving the filters different knowledge
would measure the knowledge, not the filters.

Scenario files (TOML) hold the same fields; see
``comparisons/examples/tracking-rule-based.toml`` and :func:`load_scenario`.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.estimators.model import Model
from filter_zoo.estimators.priors import GaussianPrior, Prior, UniformPrior
from filter_zoo.world.arena import Arena
from filter_zoo.world.config import from_dict, to_dict
from filter_zoo.world.controllers import Braitenberg, Constant, RuleBased
from filter_zoo.world.integrators import integrator_by_name
from filter_zoo.world.kinematics import wrap_angle
from filter_zoo.world.noise import GaussianRangeNoise, OdometryNoise, StudentTRangeNoise
from filter_zoo.world.rangefinder import Rangefinder
from filter_zoo.world.recording import Recording
from filter_zoo.world.simulation import SENSORS, Kidnap
from filter_zoo.world.simulation import simulate as simulate_world
from filter_zoo.world.validation import require_finite, require_non_negative, require_positive

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

#: Controller classes by the ``type`` a scenario file uses.
CONTROLLERS: dict[str, type] = {"braitenberg": Braitenberg, "rule-based": RuleBased, "constant": Constant}
_CONTROLLER_TAGS = {cls: tag for tag, cls in CONTROLLERS.items()}
START_KINDS = ("fixed", "uniform", "gaussian")
PRIOR_KINDS = ("gaussian", "uniform")


def _pose(name: str, value: Any) -> tuple[float, float, float]:
    if np.shape(value) != (3,):
        raise ValueError(f"{name} must be (x, y, theta), got {value!r}")
    require_finite(name, value)
    return tuple(float(v) for v in value)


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

    def __post_init__(self) -> None:
        if self.kind not in START_KINDS:
            raise ValueError(f"start.kind must be one of {list(START_KINDS)}, got {self.kind!r}")
        object.__setattr__(self, "pose", _pose("start.pose", self.pose))
        object.__setattr__(self, "std", _pose("start.std", self.std))
        require_non_negative("start.std", self.std)

    def draw(self, arena: Arena, rng: np.random.Generator) -> np.ndarray:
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


@dataclass(frozen=True)
class PriorSpec:
    """What the estimators are told about the start.

    Parameters
    ----------
    kind : {"gaussian", "uniform"}
        ``gaussian``: covariance ``diag(std^2)`` around the true start plus a
        draw from that Gaussian (see the module docstring); ``uniform``: no idea.
    std : (sx, sy, stheta)
        Prior standard deviations (m, m, rad) for ``gaussian``.
    """

    kind: str = "gaussian"
    std: tuple[float, float, float] = (0.1, 0.1, 0.1)

    def __post_init__(self) -> None:
        if self.kind not in PRIOR_KINDS:
            raise ValueError(f"prior.kind must be one of {list(PRIOR_KINDS)}, got {self.kind!r}")
        object.__setattr__(self, "std", _pose("prior.std", self.std))
        require_positive("prior.std", self.std)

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
    arena : Arena
    rangefinder : Rangefinder
        The true sensor, with its true noise.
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
    sensor : {"pybullet", "analytic"}
    integrator : str
        A name from :data:`filter_zoo.world.integrators.INTEGRATORS`.
    world : str
        Whose world streams a sweep simulates this scenario with (default: its
        own name). Two scenarios with the same truth that differ only in what
        the estimators are told (their model or prior) and share ``world``
        get identical recordings run for run: a paired comparison.
    """

    name: str
    description: str = ""
    arena: Arena = field(default_factory=Arena)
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
    sensor: str = "pybullet"
    integrator: str = "rk4"
    world: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or any(c in self.name for c in '/\\:*?"<>|'):
            raise ValueError(f"scenario.name must be a non-empty string usable as a folder name, got {self.name!r}")
        for key, kind in (
            ("arena", Arena),
            ("rangefinder", Rangefinder),
            ("odometry_noise", OdometryNoise),
            ("start", StartDistribution),
            ("prior_spec", PriorSpec),
        ):
            if not isinstance(getattr(self, key), kind):
                raise ValueError(f"scenario.{key} must be a {kind.__name__}, got {getattr(self, key)!r}")
        if type(self.controller) not in _CONTROLLER_TAGS:
            raise ValueError(
                f"scenario.controller must be one of {sorted(CONTROLLERS)} (filter_zoo.world.controllers), got {self.controller!r}"
            )
        require_positive("scenario.duration", self.duration)
        require_positive("scenario.dt", self.dt)
        if self.dt > self.duration:
            raise ValueError(f"scenario.dt must be <= duration ({self.duration}), got {self.dt!r}")
        if self.assumed_rangefinder is not None and not isinstance(self.assumed_rangefinder, Rangefinder):
            raise ValueError(f"scenario.assumed_rangefinder must be a Rangefinder, got {self.assumed_rangefinder!r}")
        if self.assumed_odometry is not None and not isinstance(self.assumed_odometry, OdometryNoise):
            raise ValueError(f"scenario.assumed_odometry must be an OdometryNoise, got {self.assumed_odometry!r}")
        if self.kidnap_time is not None:
            require_finite("scenario.kidnap_time", self.kidnap_time)
            if not 0 < self.kidnap_time <= self.duration:
                raise ValueError(f"scenario.kidnap_time must be in (0, {self.duration}], got {self.kidnap_time!r}")
        if self.kidnap_pose is not None:
            object.__setattr__(self, "kidnap_pose", _pose("scenario.kidnap_pose", self.kidnap_pose))
        if self.sensor not in SENSORS:
            raise ValueError(f"scenario.sensor must be one of {list(SENSORS)}, got {self.sensor!r}")
        integrator_by_name(self.integrator)
        if not isinstance(self.world, str):
            raise ValueError(f"scenario.world must be a scenario name (a string), got {self.world!r}")

    def with_duration(self, duration: float) -> Scenario:
        """The same scenario over ``duration`` seconds, a kidnap moved to the same fraction of the run."""
        require_positive("duration", duration)
        kidnap_time = None
        if self.kidnap_time is not None:
            # Kept on the control grid so the teleport lands on a step.
            kidnap_time = max(self.dt, round(self.kidnap_time / self.duration * duration / self.dt) * self.dt)
        return dataclasses.replace(self, duration=float(duration), kidnap_time=kidnap_time)

    @property
    def world_name(self) -> str:
        """The name a sweep keys this scenario's world streams on (``world`` or, by default, ``name``)."""
        return self.world or self.name

    # ------------------------------------------------------------ what estimators know
    def model(self) -> Model:
        """The :class:`~filter_zoo.estimators.model.Model` the estimators assume (the truth unless overridden)."""
        return Model(
            arena=self.arena,
            rangefinder=self.assumed_rangefinder or self.rangefinder,
            odometry=self.assumed_odometry or self.odometry_noise,
        )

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
            sensor=self.sensor,
        )
        extra = {"scenario": self.name}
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
            "sensor": self.sensor,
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
        if self.world:
            out["world"] = self.world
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


# ---------------------------------------------------------------- built-ins
def _builtins() -> dict[str, Scenario]:
    arena = Arena()
    # A circle of radius 0.45 m around the cylinder (radius 0.3 m): the robot's
    # edge passes about 0.1 m from its surface all the way round.
    cylinder = arena.cylinders[0]
    orbit = cylinder.radius + 0.15
    speed = 0.2
    tracking = Scenario(
        name="tracking",
        description="Gaussian noise, known start (prior 0.1 m / 0.1 rad), Braitenberg drive from a random valid pose",
        start=StartDistribution("uniform"),
    )
    scenarios = [
        tracking,
        dataclasses.replace(
            tracking,
            name="global",
            description="Global localisation: uniform prior over the arena, random valid start",
            prior_spec=PriorSpec("uniform"),
        ),
        dataclasses.replace(
            tracking,
            name="kidnapped",
            description="Known start, then teleported to a random valid pose half way (t = 30 s) without odometry",
            kidnap_time=30.0,
        ),
        dataclasses.replace(
            tracking,
            name="heavy-tailed",
            description="Student-t (3 dof) range noise, told to every estimator: part (i), shape vs moments",
            rangefinder=Rangefinder(noise=StudentTRangeNoise(sigma=0.05, dof=3.0)),
        ),
        Scenario(
            name="near-cylinder",
            description="Orbit the cylinder 0.1 m from its surface (where the assignment's filter lost accuracy)",
            arena=arena,
            controller=Constant(u=speed, w=speed / orbit),
            duration=30.0,
            start=StartDistribution("fixed", (cylinder.x, cylinder.y - orbit, 0.0)),
        ),
        Scenario(
            name="offset-arena",
            description="Arena and cylinder centred at (1, 1); global localisation from the arena centre",
            arena=arena.translated(1.0, 1.0),
            start=StartDistribution("fixed", (1.0, 1.0, 0.0)),
            prior_spec=PriorSpec("uniform"),
        ),
        _wide_belief(arena),
    ]
    return {scenario.name: scenario for scenario in scenarios}


def _wide_belief(arena: Arena) -> Scenario:
    """Truncation where it acts: a wide belief on a circle that grazes two walls and the cylinder.

    The circle (centre (0.9, 0.9), radius 0.95 m) is the one that passes 0.15 m
    (the robot's edge 0.1 m) from the top wall, the right wall and the
    cylinder's surface; one lap takes the 30 s run. A loose prior (0.3 m,
    0.3 rad) and 0.3 m range noise keep the belief wider than the clearance,
    so the Gaussian filters' belief spills through an obstacle on most steps.
    """
    radius, speed, centre = 0.95, 0.2, (0.9, 0.9)
    return Scenario(
        name="wide-belief",
        description="Wide belief (prior 0.3 m, range noise 0.3 m) on a lap grazing two walls and the cylinder",
        arena=arena,
        rangefinder=Rangefinder(noise=GaussianRangeNoise(sigma=0.3)),
        controller=Constant(u=speed, w=speed / radius),
        duration=30.0,
        start=StartDistribution("fixed", (centre[0], centre[1] + radius, np.pi)),
        prior_spec=PriorSpec("gaussian", (0.3, 0.3, 0.3)),
    )


#: The built-in scenarios by name.
SCENARIOS: dict[str, Scenario] = _builtins()


def list_scenarios() -> dict[str, str]:
    """Built-in scenario names with their one-line descriptions."""
    return {name: scenario.description for name, scenario in SCENARIOS.items()}


def get_scenario(name: str | os.PathLike) -> Scenario:
    """A built-in scenario by name, or a scenario file (a path ending in ``.toml``).

    Raises
    ------
    ValueError
        Unknown name; the message lists the built-ins.
    """
    text = os.fspath(name)
    if text in SCENARIOS:
        return SCENARIOS[text]
    if text.endswith(".toml") or Path(text).is_file():
        return load_scenario(text)
    raise ValueError(f"unknown scenario {text!r}; built-ins: {', '.join(SCENARIOS)} (or a path to a .toml file)")


# ---------------------------------------------------------------- scenario files
_TOP_LEVEL = {
    "name": "a string",
    "description": "a string",
    "base": f"a built-in scenario name ({', '.join(SCENARIOS)})",
    "duration": "seconds > 0",
    "dt": "seconds > 0",
    "sensor": f"one of {list(SENSORS)}",
    "integrator": "an integrator name",
    "arena": "a table",
    "rangefinder": "a table",
    "odometry": "a table",
    "controller": f"a table with type one of {sorted(CONTROLLERS)}",
    "start": f"a table with kind one of {list(START_KINDS)}, pose, std",
    "prior": f"a table with kind one of {list(PRIOR_KINDS)}, std",
    "model": "a table with optional rangefinder and odometry tables",
    "kidnap": "a table with time and optional pose",
    "world": "the name of a scenario whose recordings to share",
}


def _table(data: Mapping[str, Any], key: str, allowed: Mapping[str, Any] | set[str], where: str) -> dict[str, Any]:
    value = data[key]
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}{key} must be a table, got {value!r}")
    for inner in value:
        if inner not in allowed:
            raise ValueError(f"{where}{key}.{inner} is not allowed; allowed keys: {sorted(allowed)}")
    return dict(value)


def scenario_from_dict(data: Mapping[str, Any], where: str = "scenario") -> Scenario:
    """Build a scenario from the tables of a scenario file (see :meth:`Scenario.to_dict`).

    ``base = "<built-in>"`` starts from a built-in and overrides only the keys given.
    The ``model.rangefinder`` and ``model.odometry`` tables (what the estimators
    assume) override the true rangefinder's and odometry's fields, so
    ``[model.rangefinder] noise = {...}`` changes the assumed noise only.

    Raises
    ------
    ValueError
        A key not allowed, a wrong type or value; the message names the key
        (``scenario.start.kind``) and the allowed keys or values.
    """
    prefix = f"{where}."
    for key in data:
        if key not in _TOP_LEVEL:
            raise ValueError(f"{prefix}{key} is not allowed; allowed keys: {sorted(_TOP_LEVEL)}")
    if "name" not in data:
        raise ValueError(f"{prefix}name is missing; every scenario needs a name (a string)")
    kwargs: dict[str, Any] = {}
    base: Scenario | None = None
    if "base" in data:
        if data["base"] not in SCENARIOS:
            raise ValueError(f"{prefix}base = {data['base']!r} is not one of {list(SCENARIOS)}")
        base = SCENARIOS[data["base"]]
    for key in ("name", "description", "sensor", "integrator", "world"):
        if key in data:
            if not isinstance(data[key], str):
                raise ValueError(f"{prefix}{key} must be a string, got {data[key]!r}")
            kwargs[key] = data[key]
    if "sensor" in kwargs and kwargs["sensor"] not in SENSORS:
        raise ValueError(f"{prefix}sensor = {kwargs['sensor']!r} is not one of {list(SENSORS)}")
    if "integrator" in kwargs:
        try:
            integrator_by_name(kwargs["integrator"])
        except ValueError as error:
            raise ValueError(f"{prefix}integrator: {error}") from None
    for key in ("duration", "dt"):
        if key in data:
            if isinstance(data[key], bool) or not isinstance(data[key], (int, float)):
                raise ValueError(f"{prefix}{key} must be a number of seconds, got {data[key]!r}")
            kwargs[key] = float(data[key])
    if "arena" in data:
        kwargs["arena"] = from_dict(data["arena"], Arena, f"{prefix}arena")
    if "rangefinder" in data:
        kwargs["rangefinder"] = from_dict(data["rangefinder"], Rangefinder, f"{prefix}rangefinder")
    if "odometry" in data:
        kwargs["odometry_noise"] = from_dict(data["odometry"], OdometryNoise, f"{prefix}odometry")
    if "controller" in data:
        table = data["controller"]
        if not isinstance(table, Mapping):
            raise ValueError(f"{prefix}controller must be a table, got {table!r}")
        tag = table.get("type")
        if tag not in CONTROLLERS:
            raise ValueError(f"{prefix}controller.type = {tag!r} is not one of {sorted(CONTROLLERS)}")
        cls = CONTROLLERS[tag]
        names = {f.name for f in dataclasses.fields(cls)}
        params = {k: v for k, v in table.items() if k != "type"}
        for key, value in params.items():
            if key not in names:
                raise ValueError(f"{prefix}controller.{key} is not a parameter of {tag}; allowed: {sorted(names)}")
            if isinstance(value, list):
                params[key] = tuple(value)
        kwargs["controller"] = cls(**params)
    if "start" in data:
        table = _table(data, "start", {"kind", "pose", "std"}, prefix)
        if table.get("kind", "fixed") not in START_KINDS:
            raise ValueError(f"{prefix}start.kind = {table['kind']!r} is not one of {list(START_KINDS)}")
        kwargs["start"] = StartDistribution(**{k: tuple(v) if isinstance(v, list) else v for k, v in table.items()})
    if "prior" in data:
        table = _table(data, "prior", {"kind", "std"}, prefix)
        if table.get("kind", "gaussian") not in PRIOR_KINDS:
            raise ValueError(f"{prefix}prior.kind = {table['kind']!r} is not one of {list(PRIOR_KINDS)}")
        kwargs["prior_spec"] = PriorSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in table.items()})
    if "model" in data:
        table = _table(data, "model", {"rangefinder", "odometry"}, prefix)
        # Fields not given are the truth's: a model usually differs in its noise only.
        truth = Scenario("truth") if base is None else base
        for key, field_name, kind in (
            ("rangefinder", "rangefinder", Rangefinder),
            ("odometry", "odometry_noise", OdometryNoise),
        ):
            if key in table:
                if not isinstance(table[key], Mapping):
                    raise ValueError(f"{prefix}model.{key} must be a table, got {table[key]!r}")
                true_value = kwargs.get(field_name, getattr(truth, field_name))
                merged = {**to_dict(true_value), **table[key]}
                kwargs[f"assumed_{key}"] = from_dict(merged, kind, f"{prefix}model.{key}")
    if "kidnap" in data:
        table = _table(data, "kidnap", {"time", "pose"}, prefix)
        if "time" not in table:
            raise ValueError(f"{prefix}kidnap.time is missing (seconds in (0, duration])")
        kwargs["kidnap_time"] = float(table["time"])
        kwargs["kidnap_pose"] = tuple(table["pose"]) if "pose" in table else None
    try:
        return Scenario(**kwargs) if base is None else dataclasses.replace(base, **kwargs)
    except TypeError as error:
        raise ValueError(f"{where}: {error}") from None
    except ValueError as error:
        message = str(error)
        raise ValueError(message if message.startswith(where) else f"{where}: {message}") from None


def load_scenario(path: str | os.PathLike) -> Scenario:
    """Read a scenario file (TOML).

    The file holds the keys of :meth:`Scenario.to_dict` at top level, or under a
    ``[scenario]`` table. Errors (``ValueError``) name the file, the key and
    the allowed keys or values.
    """
    path = Path(path)
    try:
        with path.open("rb") as stream:
            data = tomllib.load(stream)
    except FileNotFoundError:
        raise ValueError(f"scenario file {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"scenario file {str(path)!r} is not valid TOML: {error}") from None
    if set(data) == {"scenario"} and isinstance(data["scenario"], Mapping):
        data = data["scenario"]
    try:
        return scenario_from_dict(data)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
