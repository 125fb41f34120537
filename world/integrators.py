"""Fixed-step and adaptive ODE integrators for Exercise 1 and the simulator.

Every integrator has one method, ``step(f, t, state, dt) -> (new_state,
evaluations)``, where ``f(t, state)`` returns the time derivative of ``state``
and ``evaluations`` is the number of calls to ``f`` the step made. Counting
evaluations is how the assignment's part (g) claim (adaptive step doubling is
cheaper than a uniformly small step of the same accuracy) is measured.

:func:`integrate` drives any of them over ``[t0, t1]`` with a nominal step
``dt``; :func:`integrator_by_name` looks them up by the names scenario files
use (``"euler"``, ``"rk4"``, ``"adaptive-euler"``, ``"adaptive-rk4"``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from filter_zoo.world.validation import require_finite, require_positive

Derivative = Callable[[float, np.ndarray], np.ndarray]


@runtime_checkable
class Integrator(Protocol):
    """What every integrator provides."""

    @property
    def order(self) -> int:
        """Global order of accuracy."""
        ...

    def step(self, f: Derivative, t: float, state: np.ndarray, dt: float) -> tuple[np.ndarray, int]:
        """One step of ``dt`` from ``(t, state)``: the new state and the derivative evaluations it took."""


@dataclass(frozen=True)
class Euler:
    """Explicit (forward) Euler: ``x_{k+1} = x_k + dt f(t_k, x_k)``; first order, one evaluation per step."""

    order = 1

    def step(self, f: Derivative, t: float, state: np.ndarray, dt: float) -> tuple[np.ndarray, int]:
        """Advance ``state`` (shape (D,)) by ``dt``; returns ``(new_state (D,), 1)``."""
        state = np.asarray(state, dtype=float)
        return state + dt * np.asarray(f(t, state)), 1


@dataclass(frozen=True)
class RK4:
    """The classical fourth-order Runge-Kutta method; four evaluations per step."""

    order = 4

    def step(self, f: Derivative, t: float, state: np.ndarray, dt: float) -> tuple[np.ndarray, int]:
        """Advance ``state`` (shape (D,)) by ``dt``; returns ``(new_state (D,), 4)``."""
        state = np.asarray(state, dtype=float)
        half = dt / 2
        k1 = np.asarray(f(t, state))
        k2 = np.asarray(f(t + half, state + half * k1))
        k3 = np.asarray(f(t + half, state + half * k2))
        k4 = np.asarray(f(t + dt, state + dt * k3))
        return state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), 4


@dataclass(frozen=True)
class Adaptive:
    """Recursive step doubling (the assignment's Exercise 1 part (g)).

    One step of ``dt`` is compared with two steps of ``dt / 2``. If they agree
    to within ``tolerance * dt`` (max-norm), the two-half-step result is kept;
    otherwise each half is integrated the same way, recursively, down to
    ``max_depth`` halvings. Scaling the tolerance by the step length makes it a
    bound on local error per unit time, so the accumulated error over an
    interval of length ``T`` stays near ``tolerance * T`` whatever the nominal
    step (amplified at most by how the system propagates errors; for the
    unicycle a heading error grows a position error linearly in time).

    Where the derivative jumps (the 1 Hz perception-action loop of part (f)),
    the disagreement of a step straddling the jump shrinks only like the step
    itself, so no step there meets a per-unit-time tolerance: the straddling
    step is halved down to ``dt / 2**max_depth`` and accepted, leaving an error
    of about ``|jump| * dt / 2**max_depth`` for a few dozen extra evaluations
    per jump. Smooth stretches are not refined at all.

    How this trades evaluations for accuracy against a uniformly small step, on
    the 1 Hz loop, is measured by the stored Exercise 1 runs and shown with the
    assignment's claims in the report (figures go stale in a docstring).

    Parameters
    ----------
    base : Euler or RK4
        The fixed step being refined.
    tolerance : float
        Allowed disagreement per unit time (state units per second), > 0.
    max_depth : int
        Most halvings of one nominal step (so at most ``2**max_depth``
        sub-steps), >= 0. Past it the step is accepted as is.
    """

    base: Integrator = field(default_factory=RK4)
    tolerance: float = 1e-6
    max_depth: int = 24

    def __post_init__(self) -> None:
        if not isinstance(self.base, Integrator) or isinstance(self.base, Adaptive):
            raise ValueError(
                f"adaptive.base must be a fixed-step integrator such as Euler() or RK4(), got {self.base!r}"
            )
        require_positive("adaptive.tolerance", self.tolerance)
        if isinstance(self.max_depth, bool) or not isinstance(self.max_depth, (int, np.integer)) or self.max_depth < 0:
            raise ValueError(f"adaptive.max_depth must be an integer >= 0, got {self.max_depth!r}")

    @property
    def order(self) -> int:
        """Order of the base method."""
        return self.base.order

    def step(self, f: Derivative, t: float, state: np.ndarray, dt: float) -> tuple[np.ndarray, int]:
        """Advance ``state`` (shape (D,)) by ``dt``, refining where needed; returns ``(new_state, evaluations)``."""
        state = np.asarray(state, dtype=float)
        whole, evaluations = self.base.step(f, t, state, dt)
        new_state, more = self._refine(f, t, state, dt, whole, 0)
        return new_state, evaluations + more

    def _refine(
        self, f: Derivative, t: float, state: np.ndarray, dt: float, whole: np.ndarray, depth: int
    ) -> tuple[np.ndarray, int]:
        # ``whole`` is the one-step estimate over [t, t + dt], already paid for by the caller.
        half = dt / 2
        first, evaluations = self.base.step(f, t, state, half)
        both, more = self.base.step(f, t + half, first, half)
        evaluations += more
        disagreement = float(np.max(np.abs(both - whole)))
        if disagreement <= self.tolerance * abs(dt) or depth >= self.max_depth:
            return both, evaluations
        # The first half's one-step estimate is ``first``; the second half starts
        # from a refined state, so its one-step estimate must be recomputed.
        refined_first, more = self._refine(f, t, state, half, first, depth + 1)
        evaluations += more
        second_whole, more = self.base.step(f, t + half, refined_first, half)
        evaluations += more
        refined_second, more = self._refine(f, t + half, refined_first, half, second_whole, depth + 1)
        return refined_second, evaluations + more


#: Integrators by the names scenario files use.
INTEGRATORS: dict[str, Integrator] = {
    "euler": Euler(),
    "rk4": RK4(),
    "adaptive-euler": Adaptive(Euler()),
    "adaptive-rk4": Adaptive(RK4()),
}


def integrator_by_name(name: str) -> Integrator:
    """The integrator registered under ``name`` (see :data:`INTEGRATORS`)."""
    try:
        return INTEGRATORS[name]
    except (KeyError, TypeError):
        raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}, got {name!r}") from None


def integrate(
    f: Derivative, state0: np.ndarray, t0: float, t1: float, dt: float, integrator: Integrator
) -> tuple[np.ndarray, np.ndarray, int]:
    """Integrate ``state' = f(t, state)`` from ``t0`` to ``t1`` with nominal step ``dt``.

    Step times are ``t0 + k dt`` (computed by multiplication, so they do not
    drift); the last step is shortened to end exactly at ``t1``.

    Parameters
    ----------
    f : callable ``f(t, state) -> derivative``
    state0 : array_like, shape (D,)
    t0, t1 : float
        Start and end times, ``t1 > t0``.
    dt : float
        Nominal step, > 0.
    integrator : Integrator

    Returns
    -------
    times : numpy.ndarray, shape (K+1,)
    states : numpy.ndarray, shape (K+1, D)
    evaluations : int
        Total calls to ``f``.
    """
    require_finite("state0", state0)
    require_finite("t0", t0)
    require_finite("t1", t1)
    require_positive("dt", dt)
    if not t1 > t0:
        raise ValueError(f"t1 must be > t0={t0!r}, got {t1!r}")
    if not isinstance(integrator, Integrator):
        raise ValueError(f"integrator must provide step(f, t, state, dt), got {integrator!r}")
    # A step within rounding of t1 is not worth taking separately.
    count = max(1, math.ceil((t1 - t0) / dt - 1e-9))
    times = t0 + dt * np.arange(count + 1, dtype=float)
    times[-1] = t1
    states = np.empty((count + 1, np.size(state0)))
    states[0] = np.asarray(state0, dtype=float).ravel()
    evaluations = 0
    for k in range(count):
        states[k + 1], used = integrator.step(f, times[k], states[k], times[k + 1] - times[k])
        evaluations += used
    return times, states, evaluations
