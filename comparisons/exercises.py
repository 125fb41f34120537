"""The reference assignment's exercises as seeded, stored runs (the report only reads them).

* **Exercise 1** (integration): Euler and RK4 on ``x' = u cos(theta), y' = u
  sin(theta), theta' = cos(t)`` for ``dt = 1, 0.5, 0.1, 0.01`` (the
  assignment's figures 1-2); the 1 Hz perception-action loop ``theta' =
  cos(floor(t))`` for ``dt = 2, 1.5`` (figures 3-4); recursive step doubling
  on top of both (figures 5-6); and the final-position error against a tight
  ``scipy.integrate.solve_ivp`` reference with the number of derivative
  evaluations each run used. Deterministic.
* **Exercise 2** (control): Braitenberg and rule-based paths in the arena
  (figures 7-8) and their robustness over several seeds and sensor noise
  levels: collisions, time stuck, path smoothness. Seeded (see :func:`exercise_two`).
* **Exercise 3** (localisation): per-run convergence of the seed particle
  filter, computed from a sweep's stored trials (:func:`exercise_three`).

:func:`run_exercises` computes every missing run of Exercises 1-2 into a
results directory (layout in :mod:`filter_zoo.comparisons.exercise_store`);
:func:`load_exercises` reads them back without computing anything.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from filter_zoo.comparisons.exercise_store import ExerciseStore
from filter_zoo.comparisons.runner import stable_key
from filter_zoo.world.integrators import RK4, Adaptive, Euler, Integrator, integrate
from filter_zoo.world.kinematics import exercise_one_system

CONTINUOUS_STEPS = (1.0, 0.5, 0.1, 0.01)
#: The step sizes of figures 3-6 (1 Hz perception-action loop).
LOOP_STEPS = (2.0, 1.5)
#: Tolerance of the adaptive runs (allowed disagreement per second, m/s).
ADAPTIVE_TOLERANCE = 1e-3


# --------------------------------------------------------------------------- Exercise 1


@dataclass(frozen=True)
class IntegrationRun:
    """One integration of an Exercise 1 system.

    Attributes
    ----------
    system : str
        ``"continuous"`` (``w = cos t``) or ``"1 Hz loop"`` (``w = cos floor t``).
    method : str
        ``"Euler"``, ``"RK4"``, ``"adaptive Euler"`` or ``"adaptive RK4"``.
    dt : float
        Nominal step (s).
    times : numpy.ndarray, shape (K+1,)
    states : numpy.ndarray, shape (K+1, 3)
    evaluations : int
        Derivative evaluations used.
    final_error : float
        Distance (m) between the final position and the reference's at ``times[-1]``.
    """

    system: str
    method: str
    dt: float
    times: np.ndarray
    states: np.ndarray
    evaluations: int
    final_error: float


@dataclass(frozen=True)
class ExerciseOne:
    """All Exercise 1 runs plus the dense references they are measured against.

    Attributes
    ----------
    runs : list of IntegrationRun
    references : dict
        ``system -> (times (M,), states (M, 3))``, sampled densely for plotting.
    duration : float
        Integration horizon (s).
    """

    runs: list[IntegrationRun]
    references: dict[str, tuple[np.ndarray, np.ndarray]]
    duration: float

    def select(self, system: str, method: str) -> list[IntegrationRun]:
        """The runs of one system and method, in step order."""
        return [run for run in self.runs if run.system == system and run.method == method]

    def table(self) -> pd.DataFrame:
        """Final-position error and derivative evaluations per run, one row each."""
        return pd.DataFrame(
            {
                "system": [run.system for run in self.runs],
                "method": [run.method for run in self.runs],
                "dt (s)": [run.dt for run in self.runs],
                "final position error (m)": [run.final_error for run in self.runs],
                "derivative evaluations": [run.evaluations for run in self.runs],
            }
        )


def reference_solution(
    system: str, duration: float, u: float = 1.0, start: Sequence[float] = (0.0, 0.0, 0.0), samples: int = 2001
) -> Callable[[np.ndarray], np.ndarray]:
    """A tight ``solve_ivp`` (DOP853, rtol = atol = 1e-12) solution, as a function of time.

    For the 1 Hz loop the command jumps at every whole second, so the reference
    is integrated piecewise between the jumps (an integrator stepping across a
    discontinuity loses its order).

    Returns
    -------
    callable
        ``solution(times (M,)) -> states (M, 3)``.
    """
    derivative = exercise_one_system(u, None if system == "continuous" else 1.0)
    breaks = [0.0, duration] if system == "continuous" else sorted({*np.arange(0.0, duration, 1.0), duration})
    pieces = []
    state = np.asarray(start, dtype=float)
    for t0, t1 in zip(breaks[:-1], breaks[1:]):
        # Hold the loop's command at its value on [t0, t1) even at the right end.
        held = derivative if system == "continuous" else _held(derivative, t0)
        solution = solve_ivp(held, (t0, t1), state, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
        pieces.append((t0, t1, solution.sol))
        state = solution.y[:, -1]

    def evaluate(times: np.ndarray) -> np.ndarray:
        times = np.atleast_1d(np.asarray(times, dtype=float))
        out = np.empty((times.size, 3))
        for index, (t0, t1, dense) in enumerate(pieces):
            last = index == len(pieces) - 1
            inside = (times >= t0) & ((times <= t1) if last else (times < t1))
            if inside.any():
                out[inside] = dense(times[inside]).T
        return out

    return evaluate


def _held(
    derivative: Callable[[float, np.ndarray], np.ndarray], t0: float
) -> Callable[[float, np.ndarray], np.ndarray]:
    return lambda t, state: derivative(t0, state)


def _integration_plan(continuous_steps: Sequence[float], loop_steps: Sequence[float]) -> list[tuple[str, str, float]]:
    plan = [("continuous", name, float(dt)) for name in ("Euler", "RK4") for dt in continuous_steps]
    plan += [("1 Hz loop", name, float(dt)) for name in ("Euler", "RK4") for dt in loop_steps]
    plan += [("1 Hz loop", name, float(dt)) for name in ("adaptive Euler", "adaptive RK4") for dt in loop_steps]
    plan += [("continuous", name, float(max(continuous_steps))) for name in ("adaptive Euler", "adaptive RK4")]
    return plan


def exercise_one(
    duration: float = 10.0,
    u: float = 1.0,
    continuous_steps: Sequence[float] = CONTINUOUS_STEPS,
    loop_steps: Sequence[float] = LOOP_STEPS,
    tolerance: float = ADAPTIVE_TOLERANCE,
    *,
    store: ExerciseStore | None = None,
    compute: bool = True,
) -> ExerciseOne:
    """Every Exercise 1 integration, read from ``store`` where stored, else computed (and stored).

    Euler and RK4 run on the continuous system at ``continuous_steps`` and on
    the 1 Hz loop at ``loop_steps``; adaptive Euler and adaptive RK4 run on the
    1 Hz loop at ``loop_steps`` (where fixed steps under-sample the command,
    the case part (g) addresses) and on the continuous system at the largest
    continuous step. With ``compute=False`` nothing is computed: a run missing
    from ``store`` raises :class:`~filter_zoo.comparisons.exercise_store.MissingExercise`.
    """
    methods: dict[str, Callable[[], Integrator]] = {
        "Euler": Euler,
        "RK4": RK4,
        "adaptive Euler": lambda: Adaptive(Euler(), tolerance=tolerance),
        "adaptive RK4": lambda: Adaptive(RK4(), tolerance=tolerance),
    }
    common = f"T={duration:g}_u={u:g}"
    solutions: dict[str, Callable[[np.ndarray], np.ndarray]] = {}

    def solution(system: str) -> Callable[[np.ndarray], np.ndarray]:
        if system not in solutions:
            solutions[system] = reference_solution(system, duration, u)
        return solutions[system]

    def integrated(system: str, name: str, dt: float) -> dict[str, Any]:
        derivative = exercise_one_system(u, None if system == "continuous" else 1.0)
        times, states, evaluations = integrate(derivative, np.zeros(3), 0.0, duration, dt, methods[name]())
        exact_end = solution(system)(times[-1:])[0]
        error = float(np.hypot(*(states[-1, :2] - exact_end[:2])))
        return {"times": times, "states": states, "evaluations": int(evaluations), "final_error": error}

    runs = []
    for system, name, dt in _integration_plan(continuous_steps, loop_steps):
        tol = f"_tol={tolerance:g}" if name.startswith("adaptive") else ""
        key = f"integration/{system}_{name}_dt={dt:g}_{common}{tol}"
        data = _stored_or_computed(store, key, compute, lambda: integrated(system, name, dt))
        runs.append(
            IntegrationRun(
                system, name, dt, data["times"], data["states"], int(data["evaluations"]), float(data["final_error"])
            )
        )
    dense = np.linspace(0.0, duration, 2001)
    references = {}
    for system in ("continuous", "1 Hz loop"):
        data = _stored_or_computed(
            store,
            f"integration/reference_{system}_{common}",
            compute,
            lambda: {"times": dense, "states": solution(system)(dense)},
        )
        references[system] = (data["times"], data["states"])
    return ExerciseOne(runs, references, float(duration))


def _stored_or_computed(
    store: ExerciseStore | None, key: str, compute: bool, make: Callable[[], dict[str, Any]]
) -> dict[str, Any]:
    """The arrays of ``key`` from ``store``, else ``make()`` (written to ``store``) when ``compute``."""
    if store is not None and (not compute or store.file(key, ".npz").is_file()):
        return store.read_arrays(key)
    data = make()
    if store is not None:
        store.write_arrays(key, {name: np.asarray(value) for name, value in data.items()})
    return data


def observed_order(runs: Sequence[IntegrationRun]) -> float:
    """Least-squares slope of log(final error) against log(dt): the observed order of convergence."""
    steps = np.log([run.dt for run in runs])
    errors = np.log([run.final_error for run in runs])
    return float(np.polyfit(steps, errors, 1)[0])


# --------------------------------------------------------------------------- Exercise 2


#: The columns :func:`robustness_metrics` returns, in order.
ROBUSTNESS_COLUMNS = (
    "collisions",
    "collision time (s)",
    "time stuck (s)",
    "distance (m)",
    "mean |dw/dt| (rad/s^2)",
    "mean |dtheta/dt| (rad/s)",
)
#: A robot is "stuck" when it covers less than this distance (m) ...
STUCK_DISTANCE = 0.05
#: ... over this long a window (s).
STUCK_WINDOW = 2.0


def robustness_metrics(
    times: np.ndarray,
    poses: np.ndarray,
    executed: np.ndarray,
    collisions: np.ndarray,
    stuck_distance: float = STUCK_DISTANCE,
    stuck_window: float = STUCK_WINDOW,
) -> dict[str, float]:
    """How well a controller drove one run.

    Parameters
    ----------
    times : numpy.ndarray, shape (K+1,)
    poses : numpy.ndarray, shape (K+1, 3)
        True poses.
    executed : numpy.ndarray, shape (K, 2)
        Commanded ``(u, w)`` per interval.
    collisions : numpy.ndarray of bool, shape (K,)
        Intervals in which the robot was stopped by an obstacle.
    stuck_distance, stuck_window : float
        The robot counts as stuck at ``t_k`` when the straight-line distance
        between its positions at ``t_k`` and ``t_k + stuck_window`` is below
        ``stuck_distance`` (so dithering in place counts as stuck).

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
    command_rate = np.abs(np.diff(executed[:, 1])) / intervals[1:] if steps > 1 else np.zeros(1)
    values = (
        float(episodes),
        float(np.sum(intervals[collisions])),
        time_stuck,
        float(np.sum(np.hypot(*np.diff(poses[:, :2], axis=0).T))),
        float(np.mean(command_rate)),
        float(np.mean(heading_rate)),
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
    ``key`` the runner's :func:`~filter_zoo.comparisons.runner.stable_key` of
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
        ``"analytic"`` (default: the exact caster, which agrees with PyBullet's
        rays to well under 2 cm, and is several times faster) or ``"pybullet"``.
    store : ExerciseStore, optional
        Where runs are read from and written to.
    compute : bool
        ``False``: read only (a missing run raises
        :class:`~filter_zoo.comparisons.exercise_store.MissingExercise`).
    """
    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)) or seeds < 1:
        raise ValueError(f"seeds must be a positive integer, got {seeds!r}")
    from filter_zoo.world.arena import Arena

    arena = Arena()
    controllers = _controllers()
    common = f"T={duration:g}_{sensor}_seed={root_seed}"
    paths = {}
    for name, controller in controllers.items():
        key = f"control/path_{name}_{common}"
        if store is not None and (not compute or store.file(key, ".npz").is_file()):
            paths[name] = store.read_recording(key)
            continue
        paths[name] = _simulate(arena=arena, controller=controller, duration=duration, seed=root_seed, sensor=sensor)
        if store is not None:
            store.write_recording(key, paths[name])
    rows = []
    for sigma in noise_levels:
        for seed in range(seeds):
            for name, controller in controllers.items():
                key = f"control/runs/{name}_sigma={sigma:g}_{common}-{seed}"
                if store is not None and (not compute or store.file(key, ".json").is_file()):
                    row = store.read_json(key)
                else:
                    row = _robustness_run(arena, controller, float(sigma), seed, duration, root_seed, sensor)
                    row = {"controller": name, **row}
                    if store is not None:
                        store.write_json(key, row)
                rows.append({**row, "start": tuple(row["start"])})
    # Stored JSON has sorted keys: fix the column order (the spawn keys stay in the files).
    frame = pd.DataFrame(rows, columns=["controller", "range noise sigma (m)", "seed", "start", *ROBUSTNESS_COLUMNS])
    return ExerciseTwo(paths, frame, float(duration))


def _simulate(**kwargs: Any) -> Any:
    from filter_zoo.world.simulation import simulate

    return simulate(**kwargs)


def _robustness_run(
    arena: Any, controller: Any, sigma: float, seed: int, duration: float, root_seed: int, sensor: str
) -> dict[str, Any]:
    """One robustness run: its metrics, start pose and spawn keys (without the controller's name)."""
    from filter_zoo.world.noise import GaussianRangeNoise
    from filter_zoo.world.rangefinder import Rangefinder

    start_stream, noise_stream = exercise_two_seeds(root_seed, seed, sigma)
    start = arena.sample_valid(1, np.random.default_rng(start_stream))[0]
    recording = _simulate(
        arena=arena,
        rangefinder=Rangefinder(noise=GaussianRangeNoise(sigma=sigma)),
        controller=controller,
        duration=duration,
        start=tuple(start),
        rng=np.random.default_rng(noise_stream),
        sensor=sensor,
    )
    metrics = robustness_metrics(recording.times, recording.poses, recording.executed, recording.collisions)
    return {
        "range noise sigma (m)": sigma,
        "seed": seed,
        "start": [round(float(value), 3) for value in start],
        **metrics,
        "spawn_keys": {"root_seed": root_seed, "start": start_stream.spawn_key, "noise": noise_stream.spawn_key},
    }


# --------------------------------------------------------------------------- Exercise 3


@dataclass(frozen=True)
class ExerciseThree:
    """Exercise 3: the seed particle filter over repeated runs of one scenario.

    Attributes
    ----------
    scenario, label : str
        Where the trials come from.
    trials : list
        :class:`filter_zoo.comparisons.trials.TrialResult` of every successful run, in run order.
    runs : pandas.DataFrame
        One row per run: ``run``, ``convergence time (s)``, ``final error (m)``,
        ``RMSE after convergence (m)``, ``localised``.
    threshold : float
        Convergence threshold on the position error (m).
    """

    scenario: str
    label: str
    trials: list
    runs: pd.DataFrame
    threshold: float


def exercise_three(scenario: str, label: str, trials: Sequence, threshold: float | None = None) -> ExerciseThree:
    """Per-run convergence figures of ``label``'s trials (from a results store)."""
    from filter_zoo.comparisons.metrics import DEFAULT_THRESHOLD

    threshold = DEFAULT_THRESHOLD if threshold is None else float(threshold)
    if not trials:
        raise ValueError(f"trials must hold at least one {label} trial of {scenario}, got none")
    rows = []
    for trial in trials:
        metrics = trial.metrics(threshold=threshold)
        rows.append(
            {
                "run": int(trial.run),
                "convergence time (s)": metrics.convergence_time,
                "final error (m)": metrics.final_error,
                "RMSE after convergence (m)": metrics.position_rmse_converged,
                "localised": not metrics.lost,
            }
        )
    return ExerciseThree(scenario, label, list(trials), pd.DataFrame(rows), threshold)


# --------------------------------------------------------------------------- stored runs
def exercise_settings(quick: bool = False) -> dict[str, dict[str, Any]]:
    """The keyword arguments of :func:`exercise_one` and :func:`exercise_two` the report uses.

    ``quick`` shortens Exercise 2 (2 seeds of 30 s instead of 6 of 60 s);
    Exercise 1 always runs in full (it takes about two seconds).
    """
    return {
        "exercise1": {"duration": 10.0, "u": 1.0},
        "exercise2": {"seeds": 2 if quick else 6, "duration": 30.0 if quick else 60.0, "root_seed": 2},
    }


def run_exercises(results: str | Path, settings: dict[str, dict[str, Any]] | None = None) -> ExerciseStore:
    """Compute every missing Exercise 1-2 run of ``settings`` into ``results/exercises`` (resumable).

    The settings are recorded last, as the ones the report shows; runs of
    other settings already stored are kept.
    """
    settings = exercise_settings() if settings is None else settings
    store = ExerciseStore(results)
    exercise_one(**settings["exercise1"], store=store)
    exercise_two(**settings["exercise2"], store=store)
    store.write_settings(settings)
    return store


def load_exercises(results: str | Path) -> tuple[ExerciseOne, ExerciseTwo] | None:
    """Exercises 1-2 as stored in ``results`` (``None`` if they were never run there); computes nothing."""
    store = ExerciseStore(results)
    settings = store.settings()
    if settings is None:
        return None
    return (
        exercise_one(**settings["exercise1"], store=store, compute=False),
        exercise_two(**settings["exercise2"], store=store, compute=False),
    )
