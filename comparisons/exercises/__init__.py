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
* **Exercise 3** (localisation): the seed particle filter as the assignment
  ran it (start at the odometry origin, the true heading, 50 particles), a
  particle-count sweep, part (g)'s kidnapping and part (h)'s soft validity,
  paired on the same recordings (:func:`exercise_three`).

:func:`run_exercises` computes every missing run of the three exercises into a
results directory (layout in :mod:`filter_zoo.comparisons.exercises.store`);
:func:`load_exercises` reads them back without computing anything.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

from filter_zoo.comparisons.exercises.control import (
    NOISE_LEVELS,
    ROBUSTNESS_COLUMNS,
    STEERING_JUMP,
    STUCK_DISTANCE,
    STUCK_WINDOW,
    ExerciseTwo,
    exercise_two,
    exercise_two_seeds,
    robustness_metrics,
)
from filter_zoo.comparisons.exercises.integration import (
    ADAPTIVE_TOLERANCE,
    CONTINUOUS_STEPS,
    LOOP_STEPS,
    ExerciseOne,
    IntegrationRun,
    exercise_one,
    observed_order,
    reference_solution,
)
from filter_zoo.comparisons.exercises.localisation import (
    ASSIGNMENT_THRESHOLD,
    NEAR_CYLINDER,
    PARTICLE_COUNTS,
    SEPARATED_RATES,
    SOFT_VALIDITY,
    THRESHOLDS,
    Arm,
    ExerciseThree,
    LocalisationTrial,
    exercise_three,
    exercise_three_arms,
    exercise_three_scenarios,
    localised,
    runs_to_separate,
)
from filter_zoo.comparisons.exercises.store import DamagedExercise, ExerciseStore, MissingExercise
from filter_zoo.comparisons.store import ResultsStore

__all__ = [
    "ADAPTIVE_TOLERANCE",
    "ASSIGNMENT_THRESHOLD",
    "NEAR_CYLINDER",
    "PARTICLE_COUNTS",
    "SEPARATED_RATES",
    "SOFT_VALIDITY",
    "THRESHOLDS",
    "Arm",
    "Exercises",
    "LocalisationTrial",
    "exercise_three_arms",
    "exercise_three_scenarios",
    "localised",
    "runs_to_separate",
    "CONTINUOUS_STEPS",
    "LOOP_STEPS",
    "NOISE_LEVELS",
    "ROBUSTNESS_COLUMNS",
    "STEERING_JUMP",
    "STUCK_DISTANCE",
    "STUCK_WINDOW",
    "ExerciseOne",
    "ExerciseStore",
    "EXERCISE_THREE_RUNS",
    "ExerciseThree",
    "ExerciseTwo",
    "IntegrationRun",
    "DamagedExercise",
    "MissingExercise",
    "exercise_one",
    "exercise_settings",
    "exercise_three",
    "exercise_two",
    "exercise_two_seeds",
    "load_exercises",
    "read_exercises",
    "observed_order",
    "reference_solution",
    "robustness_metrics",
    "run_exercises",
]


#: Runs per Exercise 3 arm: at least :func:`runs_to_separate` (21 for 50 % against 90 %), rounded up to 30.
EXERCISE_THREE_RUNS = 30


class Exercises(NamedTuple):
    """The stored exercises (``three`` is ``None`` in a directory from before Exercise 3 was stored).

    Any of them is ``None`` when its files are missing or damaged (:func:`read_exercises` says which).
    """

    one: ExerciseOne | None
    two: ExerciseTwo | None
    three: ExerciseThree | None


def exercise_settings(quick: bool = False) -> dict[str, dict[str, Any]]:
    """The keyword arguments of the three exercise functions the report uses.

    ``quick`` shortens Exercise 2 (2 seeds of 30 s instead of 6 of 60 s) and
    Exercise 3 (2 runs of 10 s, 1 of the heading extras, instead of
    :data:`EXERCISE_THREE_RUNS` runs of 60 s and 10); Exercise 1 always runs
    in full (it takes about two seconds).
    """
    return {
        "exercise1": {"duration": 10.0, "u": 1.0},
        "exercise2": {"seeds": 2 if quick else 6, "duration": 30.0 if quick else 60.0, "root_seed": 2},
        "exercise3": {
            "runs": 2 if quick else EXERCISE_THREE_RUNS,
            "extra_runs": 1 if quick else 10,
            "duration": 10.0 if quick else 60.0,
            "root_seed": 3,
        },
    }


def run_exercises(
    results: str | Path, settings: dict[str, dict[str, Any]] | None = None, workers: int | None = None
) -> ExerciseStore:
    """Compute every missing exercise run of ``settings`` into ``results/exercises`` (resumable).

    The settings are recorded last, as the ones the report shows; runs of
    other settings already stored are kept. Exercise 3 runs on ``workers``
    processes (default: one per core). The results directory's write lock
    is held throughout (a sweep writing there refuses this, and the other way
    round), and damaged files are quarantined and computed again.

    Raises
    ------
    ValueError
        Another process holds the directory's lock; the message names it.
    """
    settings = exercise_settings() if settings is None else settings
    store = ExerciseStore(results)
    with ResultsStore(results).lock():
        store.stored("settings", ".json", store.settings, compute=True)  # a damaged one goes to quarantine/
        exercise_one(**settings["exercise1"], store=store)
        exercise_two(**settings["exercise2"], store=store)
        if "exercise3" in settings:
            exercise_three(**settings["exercise3"], store=store, workers=workers)
        store.write_settings(settings)
    return store


def read_exercises(results: str | Path) -> tuple[Exercises | None, list[str]]:
    """The exercises as stored in ``results`` and one line per exercise left out; computes nothing.

    ``(None, [])`` if they were never run there. An exercise with a missing or
    damaged file (or settings it does not take) is ``None`` in the result,
    and its line names the file and what is wrong.
    """
    store = ExerciseStore(results)
    try:
        settings = store.settings()
    except DamagedExercise as error:
        return Exercises(None, None, None), [f"the exercises were skipped: {error}"]
    if settings is None:
        return None, []
    parts: list[Any] = []
    skipped = []
    readers: tuple[Callable[..., Any], ...] = (exercise_one, exercise_two, exercise_three)
    for number, read in enumerate(readers, start=1):
        chosen = settings.get(f"exercise{number}")
        if chosen is None:
            parts.append(None)
            continue
        try:
            parts.append(read(**chosen, store=store, compute=False))
        except (MissingExercise, DamagedExercise) as error:
            parts.append(None)
            skipped.append(f"Exercise {number} was skipped: {error}")
        except (TypeError, ValueError) as error:  # settings.json names settings the exercise does not take
            parts.append(None)
            settings_file = str(store.file("settings", ".json"))
            skipped.append(f"Exercise {number} was skipped: {settings_file!r} is damaged ({error})")
    return Exercises(*parts), skipped


def load_exercises(results: str | Path) -> Exercises | None:
    """The exercises as stored in ``results`` (``None`` if they were never run there); computes nothing.

    An exercise that cannot be read is ``None`` (:func:`read_exercises` says why).
    """
    return read_exercises(results)[0]
