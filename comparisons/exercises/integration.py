"""Exercise 1 (integration): Euler, RK4 and step doubling against a tight solve_ivp reference.

Euler and RK4 on ``x' = u cos(theta), y' = u sin(theta), theta' = cos(t)`` for
``dt = 1, 0.5, 0.1, 0.01`` (the assignment's figures 1-2); the 1 Hz
perception-action loop ``theta' = cos(floor(t))`` for ``dt = 2, 1.5`` (figures
3-4), and at the continuous steps too, so that the step doubling of figures 5-6
can be compared with uniform steps of the same accuracy; the final-position
error of each run and the derivative evaluations it used. Deterministic.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from filter_zoo.comparisons.exercises.store import ExerciseStore
from filter_zoo.world.integrators import RK4, Adaptive, Euler, Integrator, integrate
from filter_zoo.world.kinematics import exercise_one_system

#: The step sizes of the assignment's figures 1-2 (continuous command).
CONTINUOUS_STEPS = (1.0, 0.5, 0.1, 0.01)
#: The step sizes of figures 3-6 (1 Hz perception-action loop).
LOOP_STEPS = (2.0, 1.5)
#: A finer uniform step on the loop, so some uniform run is as accurate as the adaptive Euler runs.
LOOP_FINE_STEP = 0.001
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

    def select(self, system: str, method: str, steps: Sequence[float] | None = None) -> list[IntegrationRun]:
        """The runs of one system and method (at ``steps`` only, if given), in step order."""
        return [
            run
            for run in self.runs
            if run.system == system and run.method == method and (steps is None or run.dt in steps)
        ]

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
    # Uniform steps on the loop at the continuous steps too: what step doubling must beat at equal accuracy.
    uniform = [*loop_steps, *(dt for dt in (*continuous_steps, LOOP_FINE_STEP) if dt not in loop_steps)]
    plan += [("1 Hz loop", name, float(dt)) for name in ("Euler", "RK4") for dt in uniform]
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
    the 1 Hz loop at ``loop_steps``, ``continuous_steps`` and :data:`LOOP_FINE_STEP`; adaptive Euler and adaptive RK4 run on the
    1 Hz loop at ``loop_steps`` (where fixed steps under-sample the command,
    the case part (g) addresses) and on the continuous system at the largest
    continuous step. With ``compute=False`` nothing is computed: a run missing
    from ``store`` raises :class:`~filter_zoo.comparisons.exercises.store.MissingExercise`.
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
            REFERENCE_ARRAYS,
        )
        references[system] = (data["times"], data["states"])
    return ExerciseOne(runs, references, float(duration))


#: What an integration file holds (``K`` the steps' times) and what a reference file holds.
RUN_ARRAYS = {"times": ("K",), "states": ("K", 3), "evaluations": (), "final_error": ()}
REFERENCE_ARRAYS = {"times": ("K",), "states": ("K", 3)}


def _stored_or_computed(
    store: ExerciseStore | None,
    key: str,
    compute: bool,
    make: Callable[[], dict[str, Any]],
    shapes: dict[str, tuple[int | str, ...]] = RUN_ARRAYS,
) -> dict[str, Any]:
    """The arrays of ``key`` from ``store``, else ``make()`` (written to ``store``) when ``compute``.

    A damaged stored file raises :class:`~filter_zoo.comparisons.exercises.store.DamagedExercise`
    when reading only, and is quarantined and computed again otherwise (:meth:`ExerciseStore.stored`).
    """
    if store is not None:
        stored = store.stored(key, ".npz", lambda: store.read_arrays(key, shapes), compute)
        if stored is not None:
            return stored
    data = make()
    if store is not None:
        store.write_arrays(key, {name: np.asarray(value) for name, value in data.items()})
    return data


def observed_order(runs: Sequence[IntegrationRun]) -> float:
    """Least-squares slope of log(final error) against log(dt): the observed order of convergence."""
    steps = np.log([run.dt for run in runs])
    errors = np.log([run.final_error for run in runs])
    return float(np.polyfit(steps, errors, 1)[0])
