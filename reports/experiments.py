"""Section 7 of the report: the reference assignment's experiments, regenerated from code.

* **Exercise 1** (integration): Euler and RK4 on ``x' = u cos(theta), y' = u
  sin(theta), theta' = cos(t)`` for ``dt = 1, 0.5, 0.1, 0.01`` (the
  assignment's figures 1-2); the 1 Hz perception-action loop ``theta' =
  cos(floor(t))`` for ``dt = 2, 1.5`` (figures 3-4); recursive step doubling
  on top of both (figures 5-6); and a table of the final-position error
  against a tight ``scipy.integrate.solve_ivp`` reference with the number of
  derivative evaluations each run used.
* **Exercise 2** (control): Braitenberg and rule-based paths in the arena
  (figures 7-8) and their robustness measured over several seeds and sensor
  noise levels: collisions, time stuck, path smoothness.
* **Exercise 3** (localisation): the seed particle filter's trajectory and
  error over time (figures 12-13) and its convergence over repeated runs,
  read from a results store (see :func:`exercise_three`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from filter_zoo.reports.figures import TRUTH_COLOUR, FigureWriter, SavedFigure, draw_arena, legend_outside, new_figure
from filter_zoo.world.integrators import RK4, Adaptive, Euler, Integrator, integrate
from filter_zoo.world.kinematics import exercise_one_system

#: The step sizes of the assignment's figures 1-2 (continuous command).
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


def exercise_one(
    duration: float = 10.0,
    u: float = 1.0,
    continuous_steps: Sequence[float] = CONTINUOUS_STEPS,
    loop_steps: Sequence[float] = LOOP_STEPS,
    tolerance: float = ADAPTIVE_TOLERANCE,
) -> ExerciseOne:
    """Run every Exercise 1 integration.

    Euler and RK4 run on the continuous system at ``continuous_steps`` and on
    the 1 Hz loop at ``loop_steps``; adaptive Euler and adaptive RK4 run on the
    1 Hz loop at ``loop_steps`` (where fixed steps under-sample the command,
    the case part (g) addresses) and on the continuous system at the largest
    continuous step.
    """
    methods: dict[str, Integrator] = {
        "Euler": Euler(),
        "RK4": RK4(),
        "adaptive Euler": Adaptive(Euler(), tolerance=tolerance),
        "adaptive RK4": Adaptive(RK4(), tolerance=tolerance),
    }
    plan = [("continuous", name, dt) for name in ("Euler", "RK4") for dt in continuous_steps]
    plan += [("1 Hz loop", name, dt) for name in ("Euler", "RK4") for dt in loop_steps]
    plan += [("1 Hz loop", name, dt) for name in ("adaptive Euler", "adaptive RK4") for dt in loop_steps]
    plan += [("continuous", name, max(continuous_steps)) for name in ("adaptive Euler", "adaptive RK4")]
    solutions = {system: reference_solution(system, duration, u) for system in ("continuous", "1 Hz loop")}
    runs = []
    for system, name, dt in plan:
        derivative = exercise_one_system(u, None if system == "continuous" else 1.0)
        times, states, evaluations = integrate(derivative, np.zeros(3), 0.0, duration, dt, methods[name])
        exact_end = solutions[system](times[-1:])[0]
        error = float(np.hypot(*(states[-1, :2] - exact_end[:2])))
        runs.append(IntegrationRun(system, name, float(dt), times, states, int(evaluations), error))
    dense = np.linspace(0.0, duration, 2001)
    references = {system: (dense, solution(dense)) for system, solution in solutions.items()}
    return ExerciseOne(runs, references, float(duration))


def observed_order(runs: Sequence[IntegrationRun]) -> float:
    """Least-squares slope of log(final error) against log(dt): the observed order of convergence."""
    steps = np.log([run.dt for run in runs])
    errors = np.log([run.final_error for run in runs])
    return float(np.polyfit(steps, errors, 1)[0])


_STEP_STYLES = ("o-", "s-", "^-", ".-")


def exercise_one_figures(result: ExerciseOne, writer: FigureWriter) -> list[SavedFigure]:
    """Figures 1-6 of the assignment, each with the reference path for comparison."""
    panels = [
        ("continuous", "Euler", "exercise1-euler", "Figure 1: Euler integration of theta' = cos(t) for several steps."),
        ("continuous", "RK4", "exercise1-rk4", "Figure 2: RK4 integration of theta' = cos(t) for several steps."),
        (
            "1 Hz loop",
            "Euler",
            "exercise1-loop-euler",
            "Figure 3: Euler with a 1 Hz perception-action loop, w = cos(floor t).",
        ),
        (
            "1 Hz loop",
            "RK4",
            "exercise1-loop-rk4",
            "Figure 4: RK4 with a 1 Hz perception-action loop, w = cos(floor t).",
        ),
        (
            "1 Hz loop",
            "adaptive Euler",
            "exercise1-adaptive-euler",
            "Figure 5: adaptive step doubling on Euler, 1 Hz loop.",
        ),
        ("1 Hz loop", "adaptive RK4", "exercise1-adaptive-rk4", "Figure 6: adaptive step doubling on RK4, 1 Hz loop."),
    ]
    saved = []
    for system, method, name, caption in panels:
        figure, ax = new_figure(5.5, 4.0)
        reference_times, reference_states = result.references[system]
        ax.plot(
            reference_states[:, 0],
            reference_states[:, 1],
            color=TRUTH_COLOUR,
            linewidth=2.5,
            alpha=0.35,
            label="solve_ivp reference",
        )
        for style, run in zip(_STEP_STYLES, result.select(system, method)):
            ax.plot(
                run.states[:, 0],
                run.states[:, 1],
                style,
                markersize=3,
                linewidth=1,
                label=f"dt = {run.dt:g} s ({run.evaluations} evaluations)",
            )
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{method}, {system}, {result.duration:g} s")
        legend_outside(ax)
        saved.append(writer.save(figure, name, caption + " The thick grey line is the solve_ivp reference."))
    figure, ax = new_figure(5.5, 4.0)
    for method, marker in (("Euler", "o"), ("RK4", "s")):
        runs = result.select("continuous", method)
        ax.loglog(
            [run.dt for run in runs],
            [max(run.final_error, 1e-16) for run in runs],
            marker + "-",
            label=f"{method} (observed order {observed_order(runs[-2:] if method == 'Euler' else runs[1:3]):.2f})",
        )
    ax.set_xlabel("step dt (s)")
    ax.set_ylabel("final position error (m)")
    ax.set_title("Convergence, continuous system")
    ax.grid(True, which="both", alpha=0.3)
    legend_outside(ax)
    saved.append(
        writer.save(
            figure,
            "exercise1-convergence",
            "Final-position error against step size (log-log); the slope is the observed order.",
        )
    )
    return saved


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


def exercise_two(
    seeds: int = 6,
    duration: float = 60.0,
    noise_levels: Sequence[float] = NOISE_LEVELS,
    root_seed: int = 2,
    sensor: str = "analytic",
    arena=None,
) -> ExerciseTwo:
    """Drive both controllers and measure their robustness.

    Each (controller, noise level, seed) run starts from a uniformly drawn
    valid pose (so the robustness figures are not about one lucky start) with
    its own stream from ``numpy.random.SeedSequence(root_seed)``; the same
    seed gives the same start and noise for both controllers, so they are
    compared on equal terms.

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
    arena : filter_zoo.world.arena.Arena or None
        Default ``Arena()``.
    """
    from filter_zoo.world.arena import Arena
    from filter_zoo.world.noise import GaussianRangeNoise
    from filter_zoo.world.rangefinder import Rangefinder
    from filter_zoo.world.simulation import simulate

    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)) or seeds < 1:
        raise ValueError(f"seeds must be a positive integer, got {seeds!r}")
    arena = Arena() if arena is None else arena
    controllers = _controllers()
    paths = {
        name: simulate(arena=arena, controller=controller, duration=duration, seed=root_seed, sensor=sensor)
        for name, controller in controllers.items()
    }
    rows = []
    streams = np.random.SeedSequence(root_seed).spawn(len(noise_levels) * seeds)
    for level_index, sigma in enumerate(noise_levels):
        rangefinder = Rangefinder(noise=GaussianRangeNoise(sigma=float(sigma)))
        for seed in range(seeds):
            stream = streams[level_index * seeds + seed]
            start_stream, run_stream = stream.spawn(2)
            start = arena.sample_valid(1, np.random.default_rng(start_stream))[0]
            for name, controller in controllers.items():
                recording = simulate(
                    arena=arena,
                    rangefinder=rangefinder,
                    controller=controller,
                    duration=duration,
                    start=tuple(start),
                    rng=np.random.default_rng(run_stream),
                    sensor=sensor,
                )
                metrics = robustness_metrics(recording.times, recording.poses, recording.executed, recording.collisions)
                rows.append(
                    {
                        "controller": name,
                        "range noise sigma (m)": float(sigma),
                        "seed": seed,
                        "start": tuple(np.round(start, 3)),
                        **metrics,
                    }
                )
    return ExerciseTwo(paths, pd.DataFrame(rows), float(duration))


def exercise_two_figures(result: ExerciseTwo, writer: FigureWriter) -> list[SavedFigure]:
    """Figures 7-8 (paths) and the robustness-vs-noise figure."""
    saved = []
    for index, (name, recording) in enumerate(result.paths.items()):
        figure, ax = new_figure(4.8, 4.4)
        draw_arena(ax, recording.arena)
        ax.plot(recording.poses[:, 0], recording.poses[:, 1], color="#1f77b4", linewidth=1.2, label="path")
        ax.plot(*recording.poses[0, :2], "go", label="start")
        ax.plot(*recording.poses[-1, :2], "rs", label="end")
        hits = np.flatnonzero(recording.collisions)
        if hits.size:
            ax.plot(recording.poses[hits + 1, 0], recording.poses[hits + 1, 1], "kx", markersize=5, label="collision")
        ax.set_title(f"{name} controller, {result.duration:g} s from (0, 0, 0)")
        legend_outside(ax)
        number = 7 + index
        saved.append(
            writer.save(
                figure,
                f"exercise2-{name.lower()}-path",
                f"Figure {number}: path of the robot with the {name} controller.",
            )
        )
    table = result.table()
    metrics = [
        ("time stuck (s)", "time stuck (s)"),
        ("collisions", "collision episodes per run"),
        ("mean |dtheta/dt| (rad/s)", "heading-change rate (rad/s)"),
        ("mean |dw/dt| (rad/s^2)", "command change rate (rad/s²)"),
    ]
    figure, axes = new_figure(3.6, 3.0, ncols=len(metrics))
    for ax, (column, label) in zip(axes, metrics):
        for name, group in table.groupby("controller", sort=False):
            ax.plot(group["range noise sigma (m)"], group[column], "o-", label=name)
        ax.set_xscale("log")
        ax.set_xlabel("range noise sigma (m)")
        ax.set_ylabel(label)
    axes[-1].legend(fontsize="small")
    figure.tight_layout()
    saved.append(
        writer.save(
            figure,
            "exercise2-robustness",
            f"Robustness against sensor noise: means over {int(table['seeds'].iloc[0])} random valid starts per point, "
            f"{result.duration:g} s each. Stuck = moved less than {STUCK_DISTANCE} m in {STUCK_WINDOW:g} s.",
        )
    )
    return saved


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


def exercise_three_figures(
    result: ExerciseThree, representative: int, arena, writer: FigureWriter, palette
) -> list[SavedFigure]:
    """Figure 12 (trajectory with the localisation output), figure 13 (error) and convergence over runs.

    ``representative`` is the run drawn in figure 12 (the first stored run if absent);
    ``arena`` the scenario's :class:`filter_zoo.world.arena.Arena`; ``palette`` a :class:`filter_zoo.reports.figures.Palette`.
    """
    from filter_zoo.reports.figures import trajectory_figure

    colour = palette.colour(result.label)
    by_run = {int(trial.run): trial for trial in result.trials}
    trial = by_run.get(representative, result.trials[0])
    saved = []
    track = {
        result.label: {
            "means": trial.means,
            "covs": trial.covs,
            "snapshot_steps": trial.snapshot_steps,
            "snapshot_poses": trial.snapshot_poses,
            "particles": True,
        }
    }
    figure = trajectory_figure(
        arena, trial.true_poses, track, palette, f"{result.label} in {result.scenario}, run {trial.run}"
    )
    saved.append(
        writer.save(
            figure,
            "exercise3-trajectory",
            "Figure 12: trajectory of the robot with the seed particle filter's localisation output "
            "and its particle cloud at a few instants.",
        )
    )
    figure, ax = new_figure(6.4, 3.8)
    for other in result.trials:
        ax.plot(other.times, other.position_errors, color=colour, alpha=0.25, linewidth=0.7)
    ax.plot(trial.times, trial.position_errors, color=colour, linewidth=1.6, label=f"run {trial.run}")
    ax.axhline(result.threshold, color="#999999", linestyle=":", label=f"threshold {result.threshold:g} m")
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    ax.set_title(f"Localisation error, {len(result.trials)} runs (thin lines)")
    legend_outside(ax)
    saved.append(writer.save(figure, "exercise3-error", "Figure 13: localisation error of the seed particle filter."))
    figure, ax = new_figure(6.4, 3.6)
    times = result.trials[0].times
    converged = np.asarray(result.runs["convergence time (s)"], dtype=float)
    share = (converged[None, :] <= (times - times[0])[:, None]).mean(axis=1)
    ax.step(times, share * 100, where="post", color=colour, label=result.label)
    ax.set_ylim(-2, 102)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("runs converged (%)")
    ax.set_title(f"Convergence over {len(result.trials)} repeated runs ({result.scenario})")
    legend_outside(ax)
    saved.append(
        writer.save(
            figure,
            "exercise3-convergence",
            "Share of runs whose error has dropped below the threshold for good, by time.",
        )
    )
    return saved
