"""Exercise 2 (control): Braitenberg and rule-based driving, and their robustness over seeds and noise levels.

The paths of the assignment's figures 7-8 and, per controller, noise level and
seed, a run from a random valid start scored by :func:`robustness_metrics`
(collisions, time stuck, path smoothness). Seeded by :func:`exercise_two_seeds`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from filter_zoo.comparisons.exercises.store import ExerciseStore
from filter_zoo.comparisons.sweeps.workers import stable_key
from filter_zoo.world.maps.protocol import Map

#: The columns :func:`robustness_metrics` returns, in order.
ROBUSTNESS_COLUMNS = (
    "collisions",
    "collision time (s)",
    "time stuck (s)",
    "distance (m)",
    "mean |dw/dt| (rad/s^2)",
    "mean |dtheta/dt| (rad/s)",
    "steering jumps (1/min)",
)
#: A robot is "stuck" when it covers less than this distance (m) ...
STUCK_DISTANCE = 0.05
#: ... over this long a window (s).
STUCK_WINDOW = 2.0
#: A change of the turn command by more than this within one control step is a steering jump (rad/s):
#: about half of both controllers' default ``w_max = pi/4``, far above what range noise makes the Braitenberg command move.
STEERING_JUMP = 0.4
#: Version of the robustness metrics, part of every stored run's key (a new metric recomputes the runs).
METRICS_VERSION = 2


def robustness_metrics(
    times: np.ndarray,
    poses: np.ndarray,
    executed: np.ndarray,
    collisions: np.ndarray,
    stuck_distance: float = STUCK_DISTANCE,
    stuck_window: float = STUCK_WINDOW,
    steering_jump: float = STEERING_JUMP,
) -> dict[str, float]:
    """How well a controller drove one run.

    Parameters
    ----------
    times, poses, executed, collisions : numpy.ndarray
        A :class:`~filter_zoo.world.recording.Recording`'s arrays of those names:
        shapes (K+1,), (K+1, 3) true poses, (K, 2) commanded ``(u, w)`` per
        interval, and (K,) bool, the intervals in which an obstacle stopped the robot.
    stuck_distance, stuck_window : float
        The robot counts as stuck at ``t_k`` when the straight-line distance
        between its positions at ``t_k`` and ``t_k + stuck_window`` is below
        ``stuck_distance`` (so dithering in place counts as stuck).
    steering_jump : float
        A step whose turn command differs from the previous one by more than
        this (rad/s) is a steering jump (an abrupt switch, as a rule-based
        controller makes; continuous steering changes little per step).

    Returns
    -------
    dict
        ``collisions`` (number of separate collision episodes), ``collision time (s)``,
        ``time stuck (s)``, ``distance (m)`` travelled, ``mean |dw/dt| (rad/s^2)``
        (command smoothness), ``mean |dtheta/dt| (rad/s)`` (heading-change rate).
    """
    times = np.asarray(times, dtype=float)
    poses = np.asarray(poses, dtype=float)
    executed = np.asarray(executed, dtype=float)
    collisions = np.asarray(collisions, dtype=bool)
    steps = len(times) - 1
    if poses.shape != (steps + 1, 3) or executed.shape != (steps, 2) or collisions.shape != (steps,):
        raise ValueError(
            f"poses, executed and collisions must have shapes ({steps + 1}, 3), ({steps}, 2), ({steps},); "
            f"got {poses.shape}, {executed.shape}, {collisions.shape}"
        )
    intervals = np.diff(times)
    # Episodes, not steps: a robot pinned to a wall for 3 s collided once.
    episodes = int(np.count_nonzero(collisions[1:] & ~collisions[:-1]) + (collisions[0] if steps else 0))
    window_steps = max(1, int(round(stuck_window / np.median(intervals)))) if steps else 1
    if steps >= window_steps:
        displacement = np.hypot(*(poses[window_steps:, :2] - poses[:-window_steps, :2]).T)
        time_stuck = float(np.sum(intervals[: len(displacement)][displacement < stuck_distance]))
    else:
        time_stuck = 0.0
    heading_rate = np.abs(np.diff(np.unwrap(poses[:, 2]))) / intervals
    command_change = np.abs(np.diff(executed[:, 1])) if steps > 1 else np.zeros(1)
    command_rate = command_change / intervals[1:] if steps > 1 else np.zeros(1)
    duration = float(times[-1] - times[0]) if steps else 0.0
    values = (
        float(episodes),
        float(np.sum(intervals[collisions])),
        time_stuck,
        float(np.sum(np.hypot(*np.diff(poses[:, :2], axis=0).T))),
        float(np.mean(command_rate)),
        float(np.mean(heading_rate)),
        float(np.count_nonzero(command_change > steering_jump) * 60.0 / duration) if duration > 0 else 0.0,
    )
    return dict(zip(ROBUSTNESS_COLUMNS, values))


#: Range-noise standard deviations (m) the robustness study sweeps; 0.05 m is the default sensor.
NOISE_LEVELS = (0.01, 0.05, 0.2)


@dataclass(frozen=True)
class ExerciseTwo:
    """Exercise 2: one path per controller from the assignment's start, and robustness over seeds.

    Attributes
    ----------
    paths : dict
        ``controller name -> Recording`` from the start pose ``(0, 0, 0)`` with the default sensor.
    runs : pandas.DataFrame
        One row per (controller, noise level, seed) with the :func:`robustness_metrics` columns,
        ``controller``, ``range noise sigma (m)``, ``seed`` and the random ``start`` pose.
    duration : float
        Length of every run (s).
    """

    paths: dict
    runs: pd.DataFrame
    duration: float

    def table(self) -> pd.DataFrame:
        """Mean of every metric per controller and noise level (over seeds), with the seed count."""
        metrics = list(ROBUSTNESS_COLUMNS)
        grouped = self.runs.groupby(["controller", "range noise sigma (m)"], sort=False)
        table = grouped[metrics].mean()
        table.insert(0, "seeds", grouped.size())
        return table.reset_index()


def _controllers() -> dict:
    from filter_zoo.world.controllers import Braitenberg, RuleBased

    return {"Braitenberg": Braitenberg(), "rule-based": RuleBased()}


#: First word of every Exercise 2 spawn key (the sweep's streams use 0 and 1).
EXERCISE_TWO_STREAM = 2


def exercise_two_seeds(
    root_seed: int, seed: int, sigma: float
) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """The start and noise streams of robustness run ``seed`` at range noise ``sigma``.

    The start, ``SeedSequence(root_seed, spawn_key=(2, seed, 0))``, is shared
    by every noise level and both controllers, so the robustness figures
    compare like with like; the noise, ``(2, seed, 1, key(sigma))`` with
    ``key`` the runner's :func:`~filter_zoo.comparisons.sweeps.workers.stable_key` of
    ``f"{sigma:g}"``, is shared by both controllers. Adding seeds or noise
    levels changes no other run's streams.
    """
    start = np.random.SeedSequence(root_seed, spawn_key=(EXERCISE_TWO_STREAM, int(seed), 0))
    noise = np.random.SeedSequence(root_seed, spawn_key=(EXERCISE_TWO_STREAM, int(seed), 1, stable_key(f"{sigma:g}")))
    return start, noise


def exercise_two(
    seeds: int = 6,
    duration: float = 60.0,
    noise_levels: Sequence[float] = NOISE_LEVELS,
    root_seed: int = 2,
    sensor: str = "analytic",
    *,
    store: ExerciseStore | None = None,
    compute: bool = True,
) -> ExerciseTwo:
    """Drive both controllers and measure their robustness (read from ``store`` where stored).

    Each (controller, noise level, seed) run starts from a uniformly drawn
    valid pose of the default arena (so the robustness figures are not about
    one lucky start) with the streams of :func:`exercise_two_seeds`, so the
    controllers are compared on equal terms. The two paths of figures 7-8
    start at ``(0, 0, 0)`` with seed ``root_seed`` and the default sensor.

    Parameters
    ----------
    seeds : int
        Runs per controller and noise level.
    duration : float
        Seconds per run.
    noise_levels : sequence of float
        Range-noise standard deviations (m), Gaussian.
    root_seed : int
    sensor : str
        ``"analytic"`` (default: the exact caster, whose agreement with
        PyBullet's rays ``tests/test_world_scene.py`` bounds, and which is
        faster; ``filter-zoo bench`` times both) or ``"pybullet"``.
    store : ExerciseStore, optional
        Where runs are read from and written to.
    compute : bool
        ``False``: read only (a missing run raises
        :class:`~filter_zoo.comparisons.exercises.store.MissingExercise`).
    """
    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)) or seeds < 1:
        raise ValueError(f"seeds must be a positive integer, got {seeds!r}")
    from filter_zoo.world.maps.arena import Arena

    arena = Arena()
    controllers = _controllers()
    common = f"T={duration:g}_{sensor}_seed={root_seed}"
    paths = {}
    for name, controller in controllers.items():
        key = f"control/path_{name}_{common}"
        stored = None if store is None else store.stored(key, ".npz", _path_reader(store, key, root_seed), compute)
        if stored is not None:
            paths[name] = stored
            continue
        paths[name] = _simulate(
            arena=arena, controller=controller, duration=duration, seed=root_seed, ray_caster=sensor
        )
        if store is not None:
            store.write_recording(key, paths[name])
    rows = []
    for sigma in noise_levels:
        for seed in range(seeds):
            for name, controller in controllers.items():
                key = f"control/runs/{name}_sigma={sigma:g}_{common}_metrics={METRICS_VERSION}-{seed}"
                identity = {"controller": name, "range noise sigma (m)": float(sigma), "seed": seed}
                row = None
                if store is not None:
                    row = store.stored(key, ".json", _run_reader(store, key, identity, root_seed), compute)
                if row is None:
                    row = _robustness_run(arena, controller, float(sigma), seed, duration, root_seed, sensor)
                    row = {"controller": name, **row}
                    if store is not None:
                        store.write_json(key, row)
                rows.append({**row, "start": tuple(row["start"])})
    # Stored JSON has sorted keys: fix the column order (the spawn keys stay in the files).
    frame = pd.DataFrame(rows, columns=["controller", "range noise sigma (m)", "seed", "start", *ROBUSTNESS_COLUMNS])
    return ExerciseTwo(paths, frame, float(duration))


#: The keys of a stored robustness run.
RUN_KEYS = ("controller", "range noise sigma (m)", "seed", "start", *ROBUSTNESS_COLUMNS, "spawn_keys")


def _path_reader(store: ExerciseStore, key: str, root_seed: int) -> Any:
    """Reads a stored path and checks it is the one of ``root_seed``."""

    def read() -> Any:
        recording = store.read_recording(key)
        store.check(key, ".npz", "" if recording.seed == root_seed else f"holds the path of seed {recording.seed!r}")
        return recording

    return read


def _run_reader(store: ExerciseStore, key: str, identity: dict[str, Any], root_seed: int) -> Any:
    """Reads a stored robustness run and checks its keys, its values and that it is the run its name says."""

    def read() -> dict[str, Any]:
        row = store.read_json(key, RUN_KEYS)
        start, spawn = row["start"], row["spawn_keys"]
        numbers = [row[column] for column in ("range noise sigma (m)", *ROBUSTNESS_COLUMNS)]
        problem = ""
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in numbers):
            problem = "its metrics must be numbers"
        elif not (isinstance(start, list) and len(start) == 3 and all(isinstance(v, (int, float)) for v in start)):
            problem = f"start must be three numbers, got {start!r}"[:120]
        elif any(row[name] != value for name, value in identity.items()) or (
            not isinstance(spawn, dict) or spawn.get("root_seed") != root_seed
        ):
            seed = spawn.get("root_seed") if isinstance(spawn, dict) else None
            problem = (
                f"holds {row['controller']!r} seed {row['seed']!r} at sigma {row['range noise sigma (m)']!r} "
                f"of root seed {seed!r}, not what its name says"
            )[:200]
        store.check(key, ".json", problem)
        return row

    return read


def _simulate(**kwargs: Any) -> Any:
    from filter_zoo.world.simulation import simulate

    return simulate(**kwargs)


def _robustness_run(
    arena: Map, controller: Any, sigma: float, seed: int, duration: float, root_seed: int, sensor: str
) -> dict[str, Any]:
    """One robustness run: its metrics, start pose and spawn keys (without the controller's name)."""
    from filter_zoo.world.sensors.noise import GaussianRangeNoise
    from filter_zoo.world.sensors.rangefinder import Rangefinder

    start_stream, noise_stream = exercise_two_seeds(root_seed, seed, sigma)
    start = arena.sample_valid(1, np.random.default_rng(start_stream))[0]
    recording = _simulate(
        arena=arena,
        rangefinder=Rangefinder(noise=GaussianRangeNoise(sigma=sigma)),
        controller=controller,
        duration=duration,
        start=tuple(start),
        rng=np.random.default_rng(noise_stream),
        ray_caster=sensor,
    )
    metrics = robustness_metrics(recording.times, recording.poses, recording.executed, recording.collisions)
    return {
        "range noise sigma (m)": sigma,
        "seed": seed,
        "start": [round(float(value), 3) for value in start],
        **metrics,
        "spawn_keys": {"root_seed": root_seed, "start": start_stream.spawn_key, "noise": noise_stream.spawn_key},
    }
