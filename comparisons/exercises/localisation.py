"""Exercise 3 (localisation): the seed particle filter as the assignment ran it, seeded and stored.

The assignment's set-up (its Exercise 3 parts (a)-(h)):

* the robot starts at the origin of its odometry frame, ``(0, 0, 0)``, and
  drives with the Exercise 2 Braitenberg controller; the particles start
  uniformly over the valid poses (:func:`exercise_three_scenarios`,
  ``"origin"``);
* ``pf-seed`` moves its particles by the robot's true heading (its
  ``heading_source="truth"``, as the assignment read ``theta_true`` from
  odometry) with the course skeleton's 50 particles and ``sigma = 0.8`` m;
* success is "localised" as :mod:`filter_zoo.comparisons.measures.metrics` defines it
  (the position error below the threshold throughout the last 10 % of the
  run), at the assignment's 0.5 m and at this package's 0.2 m.

The arms (:func:`exercise_three_arms`), all paired run for run on the same
recordings: the particle-count sweep ``N = 50 .. 1000``; part (h)'s soft
validity against the hard rule at 50 particles; part (g)'s kidnapping
(``"origin-kidnapped"``: the robot is teleported half way, without odometry),
with the assignment's part (g) motion noise (30 %) and its part (c) one (10 %);
and, as a smaller extra on the first ``extra_runs`` runs, the dead-reckoned
and the particle's own heading.

Seeds follow the sweep runner's scheme (:func:`~filter_zoo.comparisons.sweeps.workers.world_seed`,
:func:`~filter_zoo.comparisons.sweeps.workers.estimator_seed`) under the exercise's own
root seed and scenario names, so adding runs or arms changes no other run.
Every trial is one ``.npz`` under ``DIR/exercises/localisation/`` (its
estimates and the true poses); the figures of the table are computed when read.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from filter_zoo.comparisons.exercises.store import ExerciseStore, MissingExerciseError
from filter_zoo.comparisons.judging.intervals import wilson_interval
from filter_zoo.comparisons.judging.paired import PairedResult, compare_continuous, compare_flags
from filter_zoo.comparisons.measures.metrics import DEFAULT_HOLD_FRACTION, convergence_time, position_errors
from filter_zoo.world.maps.arena import Arena

#: Particle counts of the sweep (the course skeleton's 50 first).
PARTICLE_COUNTS = (50, 100, 200, 500, 1000)
#: Success thresholds on the position error (m): the assignment's "generally less than 0.5 m", and 0.2 m.
THRESHOLDS = (0.5, 0.2)
#: The assignment's own threshold, the one its claims are judged at.
ASSIGNMENT_THRESHOLD = 0.5
#: Probability with which part (h)'s soft rule keeps an invalid particle (penalised) instead of removing it.
SOFT_VALIDITY = 0.5
#: A step is "near the cylinder" when the robot's centre is within this distance of a cylinder's surface (m).
NEAR_CYLINDER = 0.3
#: Share of the run after which the kidnapped robot is teleported.
KIDNAP_FRACTION = 0.5
#: Success rates a sweep of this size must tell apart (Wilson intervals that do not overlap).
SEPARATED_RATES = (0.5, 0.9)
#: The estimator every arm runs.
ESTIMATOR = "pf-seed"


def runs_to_separate(
    low: float = SEPARATED_RATES[0], high: float = SEPARATED_RATES[1], confidence: float = 0.95, limit: int = 500
) -> int:
    """Fewest runs ``n`` from which on the Wilson intervals of rates ``low`` and ``high`` never overlap.

    The counts are ``round(low m)`` and ``round(high m)`` successes of ``m``
    runs, for every ``m`` from ``n`` to ``limit`` (one lucky ``m`` below a
    failing one does not count).
    """
    if not 0 <= low < high <= 1:
        raise ValueError(f"need 0 <= low < high <= 1, got low={low!r}, high={high!r}")
    separated = [
        wilson_interval(round(low * m), m, confidence)[2] < wilson_interval(round(high * m), m, confidence)[1]
        for m in range(1, limit + 1)
    ]
    if not separated[-1]:
        raise ValueError(f"rates {low} and {high} are not told apart by {limit} runs")
    failing = [m for m, ok in zip(range(1, limit + 1), separated) if not ok]
    return (failing[-1] + 1) if failing else 1


def exercise_three_scenarios(duration: float = 60.0) -> dict[str, Any]:
    """The two scenarios: ``"origin"`` (the assignment's start) and ``"origin-kidnapped"``.

    Both are the ``global`` built-in (uniform prior, Braitenberg drive, the
    PyBullet sensor) with the start fixed at ``(0, 0, 0)``; the second
    teleports the robot to a uniform valid pose at :data:`KIDNAP_FRACTION`
    of the run, without odometry.
    """
    from filter_zoo.comparisons.scenarios.builtins import SCENARIOS
    from filter_zoo.comparisons.scenarios.model import StartDistribution

    origin = dataclasses.replace(
        SCENARIOS["global"],
        name="origin",
        description="The assignment's Exercise 3: start at the odometry origin (0, 0, 0), uniform prior",
        start=StartDistribution("fixed", (0.0, 0.0, 0.0)),
        duration=float(duration),
    )
    kidnapped = dataclasses.replace(
        origin,
        name="origin-kidnapped",
        description="As origin, teleported to a random valid pose half way, without odometry (part (g))",
        kidnap_time=max(origin.dt, round(KIDNAP_FRACTION * duration / origin.dt) * origin.dt),
    )
    return {scenario.name: scenario for scenario in (origin, kidnapped)}


@dataclass(frozen=True)
class Arm:
    """One setting of Exercise 3: ``pf-seed`` with ``params`` on ``runs`` runs of ``scenario``."""

    name: str
    scenario: str
    params: dict
    runs: int

    @property
    def label(self) -> str:
        """The estimator label (as the sweep runner spells it; defaults left out)."""
        from filter_zoo.comparisons.sweeps.trials import EstimatorConfig

        return EstimatorConfig(ESTIMATOR, self.params).label


def exercise_three_arms(
    runs: int, extra_runs: int, counts: Sequence[int] = PARTICLE_COUNTS, soft_validity: float = SOFT_VALIDITY
) -> list[Arm]:
    """Every arm of Exercise 3 (see the module docstring); the first is the assignment's own filter."""
    arms = [Arm(f"N = {count}", "origin", {"particle_count": int(count)}, runs) for count in counts]
    arms += [
        Arm("soft validity", "origin", {"soft_validity": float(soft_validity)}, runs),
        Arm("kidnapped", "origin-kidnapped", {}, runs),
        Arm("kidnapped, 10 % motion noise", "origin-kidnapped", {"motion_noise": 0.1}, runs),
        Arm("dead-reckoned heading", "origin", {"heading_source": "odometry"}, min(extra_runs, runs)),
        Arm("particle's own heading", "origin", {"heading_source": "particle"}, min(extra_runs, runs)),
    ]
    return arms


@dataclass(frozen=True)
class LocalisationTrial:
    """One stored Exercise 3 trial.

    Attributes
    ----------
    arm : str
    run : int
    times : numpy.ndarray, shape (T,)
    true_poses, means : numpy.ndarray, shape (T, 3)
    kidnap_step : int
        Step of the teleport (-1 for none).
    cpu_seconds : float
        CPU time of the trial's predicts and updates.
    extra : dict
        Covariances and particle snapshots, kept for the trial drawn in figure 12 only.
    """

    arm: str
    run: int
    times: np.ndarray
    true_poses: np.ndarray
    means: np.ndarray
    kidnap_step: int
    cpu_seconds: float
    extra: dict

    @property
    def position_errors(self) -> np.ndarray:
        """Position error per step (m), shape (T,)."""
        return position_errors(self.true_poses, self.means)


def localised(
    times: np.ndarray, errors: np.ndarray, threshold: float, hold_fraction: float = DEFAULT_HOLD_FRACTION
) -> bool:
    """Whether the error stays below ``threshold`` over the last ``hold_fraction`` of the span (metrics' rule)."""
    duration = float(times[-1] - times[0])
    return bool(convergence_time(times, errors, threshold) <= (1.0 - hold_fraction) * duration)


def cylinder_distance(arena: Arena, positions: np.ndarray) -> np.ndarray:
    """Distance (m) from each position, shape (T, 2), to the nearest cylinder surface, shape (T,)."""
    cylinders = arena.cylinder_array
    if len(cylinders) == 0:
        return np.full(len(positions), np.inf)
    gaps = np.hypot(positions[:, None, 0] - cylinders[:, 0], positions[:, None, 1] - cylinders[:, 1]) - cylinders[:, 2]
    return gaps.min(axis=1)


def trial_row(trial: LocalisationTrial, arena: Arena) -> dict[str, Any]:
    """The per-trial figures of the Exercise 3 table."""
    errors = trial.position_errors
    row: dict[str, Any] = {"arm": trial.arm, "run": trial.run}
    for threshold in THRESHOLDS:
        row[f"localised {threshold:g} m"] = localised(trial.times, errors, threshold)
        row[f"convergence time {threshold:g} m (s)"] = convergence_time(trial.times, errors, threshold)
    row["final error (m)"] = float(errors[-1])
    near = cylinder_distance(arena, trial.true_poses[:, :2]) < NEAR_CYLINDER
    row["median error near cylinder (m)"] = float(np.median(errors[near])) if near.any() else math.nan
    # Tracking phase: from the first step within the assignment's 0.5 m on (figure 13 of the assignment).
    first = np.flatnonzero(errors < ASSIGNMENT_THRESHOLD)
    tracking = np.zeros(len(errors), dtype=bool)
    if first.size:
        tracking[first[0] :] = True
    below = errors < ASSIGNMENT_THRESHOLD
    for name, steps in (("near", tracking & near), ("away", tracking & ~near)):
        row[f"share below 0.5 m {name} cylinder"] = float(below[steps].mean()) if steps.any() else math.nan
    if trial.kidnap_step >= 0:
        before = slice(0, trial.kidnap_step + 1)
        row["localised 0.5 m before kidnap"] = localised(trial.times[before], errors[before], ASSIGNMENT_THRESHOLD)
    row["CPU (s)"] = trial.cpu_seconds
    return row


@dataclass(frozen=True)
class ExerciseThree:
    """Exercise 3: every arm's stored trials and the table computed from them.

    Attributes
    ----------
    arms : list of Arm
    trials : dict
        ``(arm name, run) -> LocalisationTrial``.
    scenarios : dict
        The two scenarios (their arena gives the cylinder).
    settings : dict
        The keyword arguments it was run with.
    """

    arms: list[Arm]
    trials: dict[tuple[str, int], LocalisationTrial]
    scenarios: dict[str, Any]
    settings: dict[str, Any]

    def table(self) -> pd.DataFrame:
        """One row per trial (:func:`trial_row`), arms in order."""
        arena = self.scenarios["origin"].arena
        return pd.DataFrame(
            [trial_row(self.trials[arm.name, run], arena) for arm in self.arms for run in range(arm.runs)]
        )

    def rates(self) -> pd.DataFrame:
        """Per arm: runs, and per threshold the localised count, rate and 95 % Wilson interval; CPU seconds."""
        table = self.table()
        rows = []
        for arm in self.arms:
            group = table[table["arm"] == arm.name]
            row: dict[str, Any] = {"arm": arm.name, "estimator": arm.label, "runs": len(group)}
            for threshold in THRESHOLDS:
                successes = int(group[f"localised {threshold:g} m"].sum())
                rate, low, high = wilson_interval(successes, len(group))
                row[f"localised {threshold:g} m"] = successes
                row[f"rate {threshold:g} m"] = rate
                row[f"Wilson low {threshold:g} m"] = low
                row[f"Wilson high {threshold:g} m"] = high
            converged = group["convergence time 0.5 m (s)"].astype(float)
            converged = converged[np.isfinite(converged)]
            row["median convergence 0.5 m (s)"] = float(np.median(converged)) if len(converged) else math.nan
            row["CPU (s)"] = float(group["CPU (s)"].sum())
            rows.append(row)
        return pd.DataFrame(rows)

    def column(self, arm: str, column: str) -> pd.Series:
        """``column`` of ``arm``'s trials, indexed by run."""
        table = self.table()
        return table[table["arm"] == arm].set_index("run")[column]

    def paired_flags(self, baseline: str, other: str, column: str) -> PairedResult:
        """Exact McNemar comparison of a success flag between two arms on their common runs.

        ``baseline`` or ``other`` may also name a column of the same arm
        (``"kidnapped:localised 0.5 m before kidnap"``), for before/after pairs.
        """
        a, b = self._paired(baseline, other, column)
        return compare_flags(a.astype(bool).to_numpy(), b.astype(bool).to_numpy(), metric=column)

    def paired_values(self, baseline: str, other: str, column: str, scale: str = "difference") -> PairedResult:
        """Wilcoxon comparison of a continuous column between two arms on the runs where both are finite."""
        a, b = self._paired(baseline, other, column)
        both = np.isfinite(a.to_numpy(float)) & np.isfinite(b.to_numpy(float))
        return compare_continuous(a.to_numpy(float)[both], b.to_numpy(float)[both], scale=scale, metric=column)

    def _paired(self, baseline: str, other: str, column: str) -> tuple[pd.Series, pd.Series]:
        def values(spec: str) -> pd.Series:
            arm, _, own = spec.partition(":")
            return self.column(arm, own or column)

        joined = pd.concat([values(baseline).rename("a"), values(other).rename("b")], axis=1, join="inner")
        return joined["a"], joined["b"]

    @property
    def cpu_seconds(self) -> float:
        """CPU seconds of every stored trial's predicts and updates (simulation not included)."""
        return float(sum(trial.cpu_seconds for trial in self.trials.values()))


def _key(arm: Arm, duration: float, root_seed: int, run: int) -> str:
    params = ",".join(f"{key}={value}" for key, value in sorted(arm.params.items())) or "default"
    return f"localisation/{arm.scenario}/{ESTIMATOR}[{params}]_T={duration:g}_seed={root_seed}-{run}"


#: The arm whose trials keep covariances and particle snapshots (figure 12).
FIGURE_ARM = f"N = {PARTICLE_COUNTS[0]}"


def _run_trials(scenario: Any, arms: Sequence[Arm], run: int, root_seed: int) -> list[dict[str, np.ndarray]]:
    """Simulate run ``run`` of ``scenario`` once and run every arm on it (a worker task)."""
    from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, run_trial
    from filter_zoo.comparisons.sweeps.workers import estimator_seed, world_seed

    recording = scenario.simulate(world_seed(root_seed, scenario.name, run))
    out = []
    for arm in arms:
        config = EstimatorConfig(ESTIMATOR, arm.params)
        trial = run_trial(scenario, config, recording, estimator_seed(root_seed, scenario.name, run, config.label), run)
        cpu = float(np.nansum(trial.predict_cpu) + np.nansum(trial.update_cpu))
        arrays: dict[str, np.ndarray] = {
            "times": trial.times,
            "true_poses": trial.true_poses,
            "means": trial.means,
            "kidnap_step": np.array(trial.kidnap_step),
            "cpu_seconds": np.array(cpu),
            # Who this trial is, checked when it is read back (a file copied over another run's is damaged).
            "root_seed": np.array(int(root_seed)),
            "run": np.array(int(run)),
        }
        if arm.name == FIGURE_ARM:
            arrays.update(
                covs=trial.covs,
                snapshot_steps=trial.snapshot_steps,
                snapshot_poses=trial.snapshot_poses,
                snapshot_weights=trial.snapshot_weights,
            )
        out.append(arrays)
    return out


def exercise_three(
    runs: int = 30,
    extra_runs: int = 10,
    duration: float = 60.0,
    root_seed: int = 3,
    counts: Sequence[int] = PARTICLE_COUNTS,
    soft_validity: float = SOFT_VALIDITY,
    *,
    store: ExerciseStore | None = None,
    compute: bool = True,
    workers: int | None = 1,
    progress: Callable[[str], None] | None = None,
) -> ExerciseThree:
    """Every Exercise 3 trial, read from ``store`` where stored, else computed (and stored).

    Parameters
    ----------
    runs : int
        Runs per arm (recordings shared by every arm of a scenario).
    extra_runs : int
        Runs of the heading-source extras (the first ones of the same recordings).
    duration : float
        Seconds per run.
    root_seed : int
    counts : sequence of int
        Particle counts of the sweep.
    soft_validity : float
        Part (h)'s probability of keeping an invalid particle.
    store : ExerciseStore, optional
    compute : bool
        ``False``: read only (a missing trial raises
        :class:`~filter_zoo.comparisons.exercises.store.MissingExerciseError`).
    workers : int or None
        Processes for the missing runs (1: in this process; ``None``: one per core).
    progress : callable, optional
        Called with a line of text after each computed run.
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"runs must be a positive integer, got {runs!r}")
    if isinstance(extra_runs, bool) or not isinstance(extra_runs, (int, np.integer)) or extra_runs < 0:
        raise ValueError(f"extra_runs must be a non-negative integer, got {extra_runs!r}")
    settings = {
        "runs": int(runs),
        "extra_runs": int(extra_runs),
        "duration": float(duration),
        "root_seed": int(root_seed),
        "counts": [int(c) for c in counts],
        "soft_validity": float(soft_validity),
    }
    scenarios = exercise_three_scenarios(duration)
    arms = exercise_three_arms(int(runs), int(extra_runs), counts, soft_validity)
    keys = {(arm.name, run): _key(arm, duration, root_seed, run) for arm in arms for run in range(arm.runs)}

    # Read every stored trial once (a damaged one is quarantined when computing, an error when only reading).
    loaded: dict[str, dict[str, np.ndarray]] = {}
    if store is not None:
        for (_, run), key in keys.items():
            data = store.stored(key, ".npz", _trial_reader(store, key, root_seed, run), compute)
            if data is not None:
                loaded[key] = data
    if compute:
        missing = [
            (
                name,
                run,
                [arm for arm in arms if arm.scenario == name and run < arm.runs and keys[arm.name, run] not in loaded],
            )
            for name in scenarios
            for run in range(int(runs))
        ]
        loaded.update(
            _compute(
                [(name, run, todo) for name, run, todo in missing if todo],
                scenarios,
                keys,
                root_seed,
                store,
                workers,
                progress,
            )
        )
    trials = {}
    for arm in arms:
        for run in range(arm.runs):
            key = keys[arm.name, run]
            if key not in loaded:
                raise MissingExerciseError(f"exercise result {key!r} is not computed and there is no store")
            trials[arm.name, run] = _trial(arm.name, run, loaded[key])
    return ExerciseThree(arms, trials, scenarios, settings)


def _compute(
    tasks: list[tuple[str, int, list[Arm]]],
    scenarios: dict[str, Any],
    keys: dict[tuple[str, int], str],
    root_seed: int,
    store: ExerciseStore | None,
    workers: int | None,
    progress: Callable[[str], None] | None,
) -> dict[str, dict[str, np.ndarray]]:
    """Run the missing ``(scenario, run, arms)`` tasks, writing each result to ``store`` as it arrives.

    Returns the computed arrays by key (read back from them, not from the files, in the same call).
    """
    computed: dict[str, dict[str, np.ndarray]] = {}
    if not tasks:
        return computed
    from concurrent.futures import Future, as_completed

    from filter_zoo.comparisons.sweeps.executors import SerialExecutor, make_executor, worker_count
    from filter_zoo.world.compiling import COMPILE_CLOCK, measured_call

    started = time.perf_counter()
    first: dict[Future, tuple[str, int, list[Arm]]] = {}
    if worker_count(workers, len(tasks)) > 1:
        # The first task runs here, before the pool forks, so its workers inherit its compiled kernels
        # instead of each compiling them.
        name, run, todo = tasks[0]
        first[SerialExecutor().submit(measured_call, _run_trials, scenarios[name], todo, run, root_seed)] = tasks[0]
        tasks = tasks[1:]
    executor, close = make_executor(workers, tasks=max(len(tasks), 1))
    try:
        futures = {
            executor.submit(measured_call, _run_trials, scenarios[name], todo, run, root_seed): (name, run, todo)
            for name, run, todo in tasks
        }
        futures.update(first)
        for done, future in enumerate(as_completed(futures), 1):
            name, run, todo = futures[future]
            results, seconds, kernels, pid = future.result()
            COMPILE_CLOCK.add_remote(seconds, kernels, pid)  # the workers' compilations, for the CLI's line
            for arm, arrays in zip(todo, results):
                key = keys[arm.name, run]
                computed[key] = arrays
                if store is not None:
                    store.write_arrays(key, arrays)
            if progress is not None:
                progress(f"Exercise 3: {done}/{len(tasks)} runs ({time.perf_counter() - started:.0f} s)")
    finally:
        close()
    return computed


#: What an Exercise 3 trial file holds (``K`` the steps, ``S`` the snapshots, ``N`` their particles).
TRIAL_ARRAYS = {"times": ("K",), "true_poses": ("K", 3), "means": ("K", 3), "kidnap_step": (), "cpu_seconds": ()}
OPTIONAL_ARRAYS = {
    "covs": ("K", 3, 3),
    "snapshot_steps": ("S",),
    "snapshot_poses": ("S", "N", 3),
    "snapshot_weights": ("S", "N"),
    "root_seed": (),
    "run": (),
}


def _trial_reader(store: ExerciseStore, key: str, root_seed: int, run: int) -> Any:
    """Reads a stored trial and checks its arrays, and its seed and run where it records them."""

    def read() -> dict[str, np.ndarray]:
        data = store.read_arrays(key, TRIAL_ARRAYS, OPTIONAL_ARRAYS)
        stored = (int(data["root_seed"]), int(data["run"])) if "root_seed" in data and "run" in data else None
        problem = (
            ""
            if stored in (None, (root_seed, run))
            else f"holds run {stored[1]} of seed {stored[0]}, not what its name says"
        )
        store.check(key, ".npz", problem)
        return data

    return read


def _trial(arm: str, run: int, data: dict[str, np.ndarray]) -> LocalisationTrial:
    extra = {
        name: data[name] for name in ("covs", "snapshot_steps", "snapshot_poses", "snapshot_weights") if name in data
    }
    return LocalisationTrial(
        arm=arm,
        run=int(run),
        times=data["times"],
        true_poses=data["true_poses"],
        means=data["means"],
        kidnap_step=int(data["kidnap_step"]),
        cpu_seconds=float(data["cpu_seconds"]),
        extra=extra,
    )
