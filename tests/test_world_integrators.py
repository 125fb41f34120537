"""Integrators of Exercise 1: orders of convergence, evaluation counts, adaptive step doubling."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from filter_zoo.world.integrators import INTEGRATORS, RK4, Adaptive, Euler, integrate, integrator_by_name
from filter_zoo.world.kinematics import exercise_one_system, unicycle_derivative

DURATION = 10.0
SPEED = 1.0


def _reference_continuous() -> np.ndarray:
    """Exercise 1 (w = cos t) at t = 10 by an 8th-order Dormand-Prince at tight tolerances."""
    solution = solve_ivp(
        exercise_one_system(SPEED), (0.0, DURATION), [0.0, 0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-12
    )
    return solution.y[:, -1]


def _reference_one_hertz() -> np.ndarray:
    """The 1 Hz variant (w = cos(floor t)): solve_ivp on each second, where w is constant."""
    state = np.zeros(3)
    for second in range(int(DURATION)):
        turn = np.cos(second)
        solution = solve_ivp(
            lambda t, x: unicycle_derivative(x, SPEED, turn),
            (second, second + 1.0),
            state,
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
        )
        state = solution.y[:, -1]
    return state


class _Counted:
    """Wraps a derivative and counts its calls."""

    def __init__(self, f):
        self.f = f
        self.calls = 0

    def __call__(self, t, state):
        self.calls += 1
        return self.f(t, state)


def _observed_order(integrator, steps: list[float]) -> float:
    reference = _reference_continuous()
    errors = []
    for dt in steps:
        _, states, _ = integrate(exercise_one_system(SPEED), [0.0, 0.0, 0.0], 0.0, DURATION, dt, integrator)
        errors.append(np.max(np.abs(states[-1] - reference)))
    # Slope of log(error) against log(dt): error ~ C dt^p.
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0])


def test_euler_is_first_order():
    assert _observed_order(Euler(), [0.1, 0.05, 0.025, 0.0125]) == pytest.approx(1.0, abs=0.1)


def test_rk4_is_fourth_order():
    assert _observed_order(RK4(), [0.4, 0.2, 0.1, 0.05]) == pytest.approx(4.0, abs=0.15)


@pytest.mark.parametrize("integrator, per_step", [(Euler(), 1), (RK4(), 4)])
def test_fixed_step_evaluation_counts_are_exact(integrator, per_step):
    counted = _Counted(exercise_one_system(SPEED))
    times, states, evaluations = integrate(counted, [0.0, 0.0, 0.0], 0.0, 1.0, 0.3, integrator)
    # Steps 0.3, 0.3, 0.3 and a last 0.1 that lands on t1.
    np.testing.assert_allclose(times, [0.0, 0.3, 0.6, 0.9, 1.0])
    assert states.shape == (5, 3)
    assert evaluations == counted.calls == 4 * per_step


def test_euler_step_by_hand():
    # x' = u cos(theta), y' = u sin(theta), theta' = w from (1, 2, pi/2) with u = 2, w = 0.5 over 0.1 s.
    new_state, evaluations = Euler().step(
        lambda t, x: unicycle_derivative(x, 2.0, 0.5), 0.0, [1.0, 2.0, np.pi / 2], 0.1
    )
    np.testing.assert_allclose(new_state, [1.0, 2.2, np.pi / 2 + 0.05], atol=1e-15)
    assert evaluations == 1


def test_rk4_integrates_a_cubic_exactly():
    # RK4 is exact for x' = 3 t^2 (Simpson's rule is exact for quadratics).
    new_state, evaluations = RK4().step(lambda t, x: np.array([3 * t * t]), 1.0, np.array([1.0]), 0.5)
    assert new_state[0] == pytest.approx(1.5**3, rel=1e-15)
    assert evaluations == 4


@pytest.mark.parametrize("base, tolerance", [(RK4(), 1e-6), (RK4(), 1e-8), (Euler(), 1e-3)])
def test_adaptive_meets_its_tolerance_across_perception_jumps(base, tolerance):
    reference = _reference_one_hertz()
    counted = _Counted(exercise_one_system(SPEED, perception_rate=1.0))
    # A nominal step of 0.3 s never lands on the integer-second jumps.
    _, states, evaluations = integrate(counted, [0.0, 0.0, 0.0], 0.0, DURATION, 0.3, Adaptive(base, tolerance))
    assert evaluations == counted.calls
    error = np.abs(states[-1] - reference)
    # theta' = w(t) does not depend on the state, so heading errors simply add:
    # at most tolerance per unit time over the run.
    assert error[2] <= tolerance * DURATION
    # A heading error made at time s moves the position by up to u (T - s) times it.
    assert np.max(error[:2]) <= tolerance * DURATION * (1 + SPEED * DURATION / 2)


def test_adaptive_rk4_beats_uniform_rk4_of_equal_cost():
    reference = _reference_one_hertz()
    system = exercise_one_system(SPEED, perception_rate=1.0)
    _, states, adaptive_evaluations = integrate(system, [0.0, 0.0, 0.0], 0.0, DURATION, 0.3, Adaptive(RK4(), 1e-6))
    adaptive_error = np.max(np.abs(states[-1] - reference))
    # Uniform RK4 with up to four times the adaptive budget (steps 0.3 / 2^j never land on a jump).
    uniform_evaluations = 0
    step = 0.3
    while uniform_evaluations <= 4 * adaptive_evaluations:
        _, uniform_states, uniform_evaluations = integrate(system, [0.0, 0.0, 0.0], 0.0, DURATION, step, RK4())
        assert np.max(np.abs(uniform_states[-1] - reference)) > adaptive_error, step
        step /= 2
    assert uniform_evaluations > 4 * adaptive_evaluations


def test_adaptive_does_not_refine_a_straight_line():
    # Constant velocity: RK4 is exact, the halves agree, nothing is refined: 4 + 2 * 4 evaluations.
    counted = _Counted(lambda t, x: np.array([1.0, -2.0]))
    new_state, evaluations = Adaptive(RK4(), 1e-12).step(counted, 0.0, np.zeros(2), 0.5)
    np.testing.assert_allclose(new_state, [0.5, -1.0], rtol=1e-15)
    assert evaluations == counted.calls == 12


def test_adaptive_max_depth_bounds_the_work():
    # A derivative that never settles (sign flips with every call) refines to max_depth and stops.
    flips = iter(np.tile([1.0, -1.0], 10**6))
    adaptive = Adaptive(Euler(), tolerance=1e-12, max_depth=3)
    _, evaluations = adaptive.step(lambda t, x: np.array([next(flips)]), 0.0, np.zeros(1), 1.0)

    # Depth d node: 2 half steps, then (if refining) its first half's refinement,
    # one whole step for its second half, and that half's refinement.
    def cost(depth):
        return 2 if depth == 3 else 2 + cost(depth + 1) + 1 + cost(depth + 1)

    assert evaluations == 1 + cost(0)


def test_registry_names():
    assert set(INTEGRATORS) == {"euler", "rk4", "adaptive-euler", "adaptive-rk4"}
    assert isinstance(integrator_by_name("adaptive-euler").base, Euler)
    assert isinstance(integrator_by_name("rk4"), RK4)
    with pytest.raises(ValueError, match="integrator.*'midpoint'"):
        integrator_by_name("midpoint")


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"tolerance": 0.0}, "adaptive.tolerance"),
        ({"tolerance": float("nan")}, "adaptive.tolerance"),
        ({"max_depth": -1}, "adaptive.max_depth"),
        ({"max_depth": 2.5}, "adaptive.max_depth"),
        ({"base": "rk4"}, "adaptive.base"),
        ({"base": Adaptive()}, "adaptive.base"),
    ],
)
def test_adaptive_rejects_bad_parameters(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Adaptive(**kwargs)


@pytest.mark.parametrize(
    "args, field",
    [
        (([0.0], 0.0, 1.0, 0.0), "dt"),
        (([0.0], 0.0, 1.0, -0.1), "dt"),
        (([0.0], 1.0, 1.0, 0.1), "t1"),
        (([np.nan], 0.0, 1.0, 0.1), "state0"),
        (([0.0], 0.0, np.inf, 0.1), "t1"),
    ],
)
def test_integrate_rejects_bad_input(args, field):
    with pytest.raises(ValueError, match=field):
        integrate(lambda t, x: x, *args, RK4())
