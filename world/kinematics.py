"""Unicycle kinematics: ``x' = u cos(theta), y' = u sin(theta), theta' = w``.

Two views of the same model live here:

* the continuous-time derivative, for the integrators of Exercise 1, and
* the exact discrete step for a constant ``(u, w)`` held over ``dt`` (the arc
  of a circle), vectorised over poses, with its Jacobians, for the estimators.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import overload

import numpy as np

Derivative = Callable[[float, np.ndarray], np.ndarray]


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: np.ndarray) -> np.ndarray: ...


def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to (-pi, pi].

    Parameters
    ----------
    angle : float or numpy.ndarray
        Any shape.
    """
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)
    if np.ndim(wrapped) == 0:
        return float(wrapped)
    return wrapped


def position_errors(true_poses: np.ndarray, means: np.ndarray) -> np.ndarray:
    """Euclidean position errors (m), shape (T,), of estimate means against true poses, both (T, 3)."""
    true_poses = np.asarray(true_poses, dtype=float)
    means = np.asarray(means, dtype=float)
    return np.hypot(means[:, 0] - true_poses[:, 0], means[:, 1] - true_poses[:, 1])


def unicycle_derivative(state: np.ndarray, u: float | np.ndarray, w: float | np.ndarray) -> np.ndarray:
    """Time derivative of ``(x, y, theta)`` for speed ``u`` and turn rate ``w``.

    ``state`` has shape (..., 3); ``u`` and ``w`` broadcast against ``state[..., 0]``.
    """
    state = np.asarray(state, dtype=float)
    theta = state[..., 2]
    u = np.broadcast_to(u, theta.shape)
    return np.stack((u * np.cos(theta), u * np.sin(theta), np.broadcast_to(w, theta.shape)), axis=-1)


def controlled(u: float, w: float) -> Derivative:
    """The derivative ``f(t, state)`` for constant commands, in the integrators' signature."""

    def derivative(t: float, state: np.ndarray) -> np.ndarray:
        return unicycle_derivative(state, u, w)

    return derivative


def exercise_one_system(u: float = 1.0, perception_rate: float | None = None) -> Derivative:
    """The test system of Exercise 1: constant speed ``u`` and ``w = cos(t)``.

    Parameters
    ----------
    u : float
        Forward speed (m/s).
    perception_rate : float or None
        ``None`` for the continuous command ``w = cos(t)``; a rate in Hz for the
        perception-action variant where the command is sampled and held,
        ``w = cos(floor(t * rate) / rate)`` (1 Hz gives the assignment's
        ``cos(floor(t))``).
    """

    def derivative(t: float, state: np.ndarray) -> np.ndarray:
        w = math.cos(t) if perception_rate is None else math.cos(math.floor(t * perception_rate) / perception_rate)
        return unicycle_derivative(state, u, w)

    return derivative


def exercise_one_exact(t: np.ndarray, u: float = 1.0, start: np.ndarray | None = None) -> np.ndarray:
    """Closed-form heading of the continuous Exercise 1 system: ``theta(t) = theta0 + sin(t)``.

    Only the heading has a closed form (position needs a Bessel-type integral),
    so this returns shape (len(t),) headings; positions come from ``solve_ivp``.
    """
    theta0 = 0.0 if start is None else float(start[2])
    return theta0 + np.sin(np.asarray(t, dtype=float))


def _sinc(a: np.ndarray) -> np.ndarray:
    """``sin(a) / a`` with the removable singularity filled in."""
    return np.sinc(a / np.pi)


def _dsinc(a: np.ndarray) -> np.ndarray:
    """Derivative of ``sin(a) / a``; its Taylor series near 0 avoids cancellation."""
    a = np.asarray(a, dtype=float)
    small = np.abs(a) < 1e-4
    safe = np.where(small, 1.0, a)
    exact = (safe * np.cos(safe) - np.sin(safe)) / safe**2
    return np.where(small, -a / 3 + a**3 / 30, exact)


def unicycle_step(poses: np.ndarray, u: float | np.ndarray, w: float | np.ndarray, dt: float) -> np.ndarray:
    """Exact pose after holding ``(u, w)`` for ``dt``.

    Uses the chord form of the circular arc, ``d = u dt sinc(w dt / 2)`` along
    ``theta + w dt / 2``, which is exact for every ``w`` including 0.

    Parameters
    ----------
    poses : numpy.ndarray, shape (..., 3)
    u, w : float or numpy.ndarray broadcasting to ``poses[..., 0]``
        Speed (m/s) and turn rate (rad/s), per pose if arrays.
    dt : float

    Returns
    -------
    numpy.ndarray, shape (..., 3), heading wrapped to (-pi, pi].
    """
    poses = np.asarray(poses, dtype=float)
    half_turn = np.asarray(w, dtype=float) * dt / 2
    chord = np.asarray(u, dtype=float) * dt * _sinc(half_turn)
    direction = poses[..., 2] + half_turn
    out = np.empty(np.broadcast_shapes(poses.shape, np.shape(chord) + (3,)))
    out[..., 0] = poses[..., 0] + chord * np.cos(direction)
    out[..., 1] = poses[..., 1] + chord * np.sin(direction)
    out[..., 2] = wrap_angle(poses[..., 2] + 2 * half_turn)
    return out


def unicycle_jacobians(pose: np.ndarray, u: float, w: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of :func:`unicycle_step` for one pose.

    Returns
    -------
    F : numpy.ndarray, shape (3, 3)
        d(next pose) / d(pose).
    G : numpy.ndarray, shape (3, 2)
        d(next pose) / d(u, w), used to map odometry noise into process noise
        (``Q = G M G^T``).
    """
    theta = float(pose[2])
    half_turn = w * dt / 2
    sinc = float(_sinc(np.asarray(half_turn)))
    dsinc = float(_dsinc(np.asarray(half_turn)))
    chord = u * dt * sinc
    direction = theta + half_turn
    cos_d, sin_d = math.cos(direction), math.sin(direction)
    F = np.array([[1.0, 0.0, -chord * sin_d], [0.0, 1.0, chord * cos_d], [0.0, 0.0, 1.0]])
    # d chord / d w = u dt * dsinc * dt/2 ; d direction / d w = dt/2
    dchord_dw = u * dt * dsinc * dt / 2
    G = np.array(
        [
            [dt * sinc * cos_d, dchord_dw * cos_d - chord * sin_d * dt / 2],
            [dt * sinc * sin_d, dchord_dw * sin_d + chord * cos_d * dt / 2],
            [0.0, dt],
        ]
    )
    return F, G


def unicycle_inputs(poses: np.ndarray, dt: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """The ``(u, w)`` that carry each pose to the next along an exact arc: the inverse of :func:`unicycle_step`.

    Recovers, for consecutive poses ``p_k -> p_k+1`` held over ``dt_k``, the turn rate
    ``w = wrap(theta_k+1 - theta_k) / dt`` and the speed whose chord ``u dt sinc(w dt / 2)``,
    laid along ``theta_k + w dt / 2``, best matches the displacement. A unicycle cannot
    move sideways, so the displacement's component across that direction is returned
    as the residual (zero for poses that a unicycle produced).

    Parameters
    ----------
    poses : numpy.ndarray, shape (K+1, 3)
    dt : float or numpy.ndarray, shape (K,)
        Positive durations.

    Returns
    -------
    inputs : numpy.ndarray, shape (K, 2)
        ``(u, w)`` per interval.
    lateral : numpy.ndarray, shape (K,)
        Sideways displacement (m) the arc could not explain.
    """
    poses = np.asarray(poses, dtype=float)
    dt = np.broadcast_to(np.asarray(dt, dtype=float), (len(poses) - 1,))
    half_turn = np.asarray(wrap_angle(np.diff(poses[:, 2]))) / 2
    direction = poses[:-1, 2] + half_turn
    step = np.diff(poses[:, :2], axis=0)
    along = step[:, 0] * np.cos(direction) + step[:, 1] * np.sin(direction)
    lateral = -step[:, 0] * np.sin(direction) + step[:, 1] * np.cos(direction)
    inputs = np.column_stack([along / (dt * _sinc(half_turn)), 2 * half_turn / dt])
    return inputs, lateral
