"""The closed-loop simulator that produces every :class:`~filter_zoo.world.recording.Recording`.

One control period ``dt`` (default 0.1 s, 10 Hz) at time ``t_k``:

1. scan: true ranges from the pose ``poses[k]`` (PyBullet ``rayTestBatch`` or
   the analytic caster), made noisy by ``rangefinder.measure`` -> ``ranges[k]``;
2. the controller maps ``ranges[k]`` to the executed command ``(u, w)``;
3. the unicycle ODE under that command is integrated over ``dt`` with the
   chosen integrator;
4. collision handling: if the new position is not valid (robot disc inside a
   wall or cylinder), the step is bisected to the last valid fraction of its
   translation, so the robot stops against the obstacle; its heading still
   turns by the full amount (a differential drive can spin in place), and
   ``collisions[k]`` is set;
5. odometry reports the executed ``(u, w)`` plus noise from ``odometry_noise``
   (the executed motion, not the odometry, moves the truth);
6. a kidnap, if due, replaces ``poses[k + 1]`` without telling the odometry.

A final scan at ``t_K`` gives ``ranges[K]``. All randomness comes from one
``numpy.random.Generator``, drawn in a fixed order, so one seed gives a
bit-identical recording.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from filter_zoo.world.controllers import Braitenberg
from filter_zoo.world.integrators import RK4, Integrator, integrator_by_name
from filter_zoo.world.kinematics import controlled, wrap_angle
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.maps.protocol import Map, require_map
from filter_zoo.world.recording import Recording
from filter_zoo.world.sensors.noise import OdometryNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder
from filter_zoo.world.validation import require_finite, require_positive

if TYPE_CHECKING:
    from filter_zoo.world.scenes.bullet import Scene
    from filter_zoo.world.scenes.slicing import FileScene, MapScene

#: Sensor back ends :func:`simulate` accepts.
RAY_CASTERS = ("pybullet", "analytic")
# Bisection of a blocked step stops when the bracket is below this fraction of
# the step: for a 2 cm step that is about 1e-8 m, far below any sensor noise.
_COLLISION_FRACTION_TOLERANCE = 1e-6
#: Most control steps one run may have (``floor(duration / dt)``): 100 000 is 2.8 h at the default
#: 10 Hz. Files grow linearly with the steps (a 600-step recording or trial file is tens to a few
#: hundred kB), so 100 000 steps is tens of MB of recording and per estimator.
#: Longer runs are refused before any work rather than failing out of memory part way through a sweep.
MAX_STEPS = 100_000


@dataclass(frozen=True)
class Kidnap:
    """Teleport the robot at a given time without telling its odometry.

    Parameters
    ----------
    time : float
        The robot is moved at the first control time at or after this (s);
        must lie in ``(0, duration]``.
    pose : tuple of float or None
        Where to put it ``(x, y, theta)``; ``None`` draws a uniform valid pose
        from the run's generator.
    """

    time: float
    pose: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        require_finite("kidnap.time", self.time)
        if self.pose is not None:
            if np.shape(self.pose) != (3,):
                raise ValueError(f"kidnap.pose must be (x, y, theta), got {self.pose!r}")
            require_finite("kidnap.pose", self.pose)
            object.__setattr__(self, "pose", tuple(float(v) for v in self.pose))


def _validate(
    arena: Any,
    rangefinder: Any,
    odometry_noise: Any,
    controller: Any,
    duration: Any,
    dt: Any,
    start: Any,
    integrator: Any,
    kidnap: Any,
    seed: Any,
    rng: Any,
    ray_caster: Any,
) -> tuple[Integrator, np.ndarray, int]:
    """Every check :func:`simulate` makes, before any work. Returns (integrator, start pose, steps)."""
    # Any map with free space and ray casting serves (the arena, a polygon map, an occupancy grid).
    require_map("arena", arena)
    for name, value, kind in (
        ("rangefinder", rangefinder, Rangefinder),
        ("odometry_noise", odometry_noise, OdometryNoise),
    ):
        if not isinstance(value, kind):
            raise ValueError(f"{name} must be a {kind.__name__}, got {value!r}")
    if not callable(controller):
        raise ValueError(f"controller must be a callable ranges -> (u, w), got {controller!r}")
    require_positive("dt", dt)
    require_positive("duration", duration)
    steps = int(math.floor(duration / dt + 1e-9))
    if steps < 1:
        raise ValueError(f"duration must be at least one control period dt={dt!r}, got {duration!r}")
    if steps > MAX_STEPS:
        raise ValueError(
            f"duration must be at most MAX_STEPS={MAX_STEPS} control periods ({MAX_STEPS * dt:g} s at dt={dt!r}), "
            f"got {duration!r}"
        )
    if np.shape(start) != (3,):
        raise ValueError(f"start must be a pose (x, y, theta), got {start!r}")
    require_finite("start", start)
    start_pose = np.array(start, dtype=float)
    if not arena.is_valid(start_pose):
        raise ValueError(f"start {tuple(start_pose)} is outside the walls or inside an obstacle of the arena")
    if isinstance(integrator, str):
        integrator = integrator_by_name(integrator)
    if not isinstance(integrator, Integrator):
        raise ValueError(f"integrator must provide step(f, t, state, dt) or be a name, got {integrator!r}")
    if kidnap is not None:
        if not isinstance(kidnap, Kidnap):
            raise ValueError(f"kidnap must be a Kidnap or None, got {kidnap!r}")
        end = steps * dt
        if not 0 < kidnap.time <= end + 1e-9:
            raise ValueError(f"kidnap.time must be in (0, {end}], got {kidnap.time!r}")
        if kidnap.pose is not None and not arena.is_valid(np.array(kidnap.pose)):
            raise ValueError(f"kidnap.pose {kidnap.pose} is outside the walls or inside an obstacle of the arena")
    if seed is not None and rng is not None:
        raise ValueError(f"give seed or rng, not both (seed={seed!r}, rng={rng!r})")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if ray_caster not in RAY_CASTERS:
        raise ValueError(f"ray_caster must be one of {RAY_CASTERS}, got {ray_caster!r}")
    return integrator, start_pose, steps


def _kidnap_step(kidnap: Kidnap | None, times: np.ndarray) -> int:
    """Index ``k`` of the interval after which the robot is moved (-1 for none)."""
    if kidnap is None:
        return -1
    # The first control time t_j >= kidnap.time, j >= 1; the teleport lands in poses[j].
    j = int(np.searchsorted(times, kidnap.time - 1e-9, side="left"))
    return max(j, 1) - 1


def _advance(
    arena: Map, integrator: Integrator, pose: np.ndarray, t: float, u: float, w: float, dt: float
) -> tuple[np.ndarray, bool]:
    """Integrate one control period and stop the robot against any obstacle it would enter.

    Returns the new pose (heading wrapped) and whether it was blocked.
    """
    derivative = controlled(u, w)
    moved, _ = integrator.step(derivative, t, pose, dt)
    if arena.is_valid(moved):
        moved[2] = wrap_angle(moved[2])
        return moved, False
    # Bisect on the fraction of the period: valid at 0 (the current pose), invalid at 1.
    valid, blocked = 0.0, 1.0
    stopped = pose.copy()
    # A robot already pressed against the obstacle cannot move at all: skip the bisection.
    nudge, _ = integrator.step(derivative, t, pose, _COLLISION_FRACTION_TOLERANCE * dt)
    if not arena.is_valid(nudge):
        blocked = 0.0
    while blocked - valid > _COLLISION_FRACTION_TOLERANCE:
        middle = 0.5 * (valid + blocked)
        trial, _ = integrator.step(derivative, t, pose, middle * dt)
        if arena.is_valid(trial):
            valid, stopped = middle, trial
        else:
            blocked = middle
    stopped = stopped.copy()
    stopped[2] = wrap_angle(moved[2])
    return stopped, True


def simulate(
    *,
    arena: Map = Arena(),
    rangefinder: Rangefinder = Rangefinder(),
    odometry_noise: OdometryNoise = OdometryNoise(),
    controller: Callable[[np.ndarray], tuple[float, float]] = Braitenberg(),
    duration: float = 60.0,
    dt: float = 0.1,
    start: tuple[float, float, float] = (0.0, 0.0, 0.0),
    integrator: Integrator | str = RK4(),
    kidnap: Kidnap | None = None,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
    ray_caster: str = "pybullet",
    sensor: str | None = None,
) -> Recording:
    """Run the robot in closed loop and record everything (see the module docstring).

    Parameters
    ----------
    arena : Arena or Map
        Default ``Arena()``: 4 m square, one cylinder. Any
        :class:`~filter_zoo.world.maps.protocol.Map` (a polygon map, an
        occupancy grid) runs too, its PyBullet scene from
        :class:`~filter_zoo.world.scenes.slicing.MapScene`; a
        :class:`~filter_zoo.world.scenes.scene_map.SceneMap` casts against its
        own scene file.
    rangefinder : Rangefinder
        Beams, max range and the true range noise. Default ``Rangefinder()``.
    odometry_noise : OdometryNoise
        The true odometry noise. Default ``OdometryNoise()``.
    controller : callable ``ranges (B,) -> (u, w)``
        Default ``Braitenberg()``.
    duration : float
        Length of the run (s), > 0; ``K = floor(duration / dt)`` steps, at most :data:`MAX_STEPS`.
    dt : float
        Control period (s), > 0. Default 0.1.
    start : (x, y, theta)
        Start pose, which must be valid in the arena.
    integrator : Integrator or str
        Integrates the unicycle ODE over each period. Default ``RK4()``; a
        name from :data:`filter_zoo.world.integrators.INTEGRATORS` is accepted.
    kidnap : Kidnap or None
        Teleport the robot once, unknown to its odometry.
    seed : int or None
        Builds ``numpy.random.default_rng(seed)`` and is stored in the recording.
    rng : numpy.random.Generator or None
        Use this generator instead of a seed (not both).
    ray_caster : {"pybullet", "analytic"}
        Where true ranges come from: a PyBullet :class:`~filter_zoo.world.scenes.bullet.Scene`
        (``rayTestBatch``), or :meth:`Arena.cast` (fast, for tests of other layers).
    sensor : str, optional
        The 0.2 name of ``ray_caster`` (deprecated; a ``DeprecationWarning`` says so).

    Returns
    -------
    Recording
        With ``K + 1`` times, poses and scans and ``K`` commands.

    Raises
    ------
    ValueError
        On any invalid argument, naming it and its value, before any work.
    """
    if sensor is not None:
        warnings.warn("simulate(sensor=...) is now simulate(ray_caster=...)", DeprecationWarning, stacklevel=2)
        ray_caster = sensor
    integrator, pose, steps = _validate(
        arena, rangefinder, odometry_noise, controller, duration, dt, start, integrator, kidnap, seed, rng, ray_caster
    )
    generator = np.random.default_rng(seed) if rng is None else rng
    times = dt * np.arange(steps + 1, dtype=float)
    kidnap_step = _kidnap_step(kidnap, times)

    poses = np.empty((steps + 1, 3))
    executed = np.empty((steps, 2))
    odometry = np.empty((steps, 2))
    ranges = np.empty((steps + 1, rangefinder.beam_count))
    collisions = np.zeros(steps, dtype=bool)
    pose[2] = wrap_angle(pose[2])
    poses[0] = pose

    scene: Scene | MapScene | FileScene | None = None
    if ray_caster == "pybullet":
        # Imported here so runs on the analytic caster never load PyBullet.
        from filter_zoo.world.scenes.bullet import Scene

        if isinstance(arena, Arena):
            scene = Scene(arena, rangefinder)
        elif hasattr(arena, "open_scene"):
            # A scene file as the true world (SceneMap): its own rays, not those of its sliced grid.
            scene = arena.open_scene()
        else:
            from filter_zoo.world.scenes.slicing import MapScene

            scene = MapScene(arena)

    def scan(current: np.ndarray) -> np.ndarray:
        if scene is not None:
            # The body is visual only (rays pass through it); moving it keeps the scene a faithful picture.
            scene.set_robot_pose(current)
            true_ranges = scene.scan(current, rangefinder.angles, rangefinder.max_range)[0]
        else:
            true_ranges = arena.cast(current, rangefinder.angles, rangefinder.max_range)
        return rangefinder.measure(true_ranges, generator)

    try:
        for k in range(steps):
            ranges[k] = scan(poses[k])
            command = controller(ranges[k])
            if np.shape(command) != (2,) or not np.all(np.isfinite(np.asarray(command, dtype=float))):
                raise ValueError(f"controller must return finite (u, w), got {command!r} at step {k}")
            u, w = float(command[0]), float(command[1])
            executed[k] = u, w
            poses[k + 1], collisions[k] = _advance(arena, integrator, poses[k], times[k], u, w, dt)
            odometry[k] = odometry_noise.sample(u, w, generator)
            if k == kidnap_step and kidnap is not None:
                target = arena.sample_valid(1, generator)[0] if kidnap.pose is None else np.array(kidnap.pose)
                target[2] = wrap_angle(target[2])
                poses[k + 1] = target
        ranges[steps] = scan(poses[steps])
    finally:
        if scene is not None:
            scene.close()

    return Recording(
        times=times,
        poses=poses,
        executed=executed,
        odometry=odometry,
        ranges=ranges,
        collisions=collisions,
        arena=arena,
        rangefinder=rangefinder,
        odometry_noise=odometry_noise,
        kidnap_step=kidnap_step,
        seed=None if seed is None else int(seed),
    )
