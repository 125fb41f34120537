"""Reactive controllers of Exercise 2: plain callables ``ranges (B,) -> (u, w)``.

Readings arrive in the rangefinder's beam order (by default
:data:`filter_zoo.world.sensors.rangefinder.BEAM_NAMES`: front, front_right, front_left, right,
left). Any callable with this signature can drive :func:`filter_zoo.world.simulation.simulate`.
``inf`` (no return within range) is read as the sensor's max range, as the
assignment's Webots sensors saturate there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from filter_zoo.world.validation import require_finite, require_non_negative, require_positive


def _readings(ranges: np.ndarray, max_range: float, beams: int) -> np.ndarray:
    ranges = np.asarray(ranges, dtype=float)
    if ranges.shape != (beams,):
        raise ValueError(f"ranges must have shape ({beams},), got {ranges.shape}")
    if np.isnan(ranges).any():
        raise ValueError(f"ranges must not contain NaN, got {ranges!r}")
    return np.minimum(ranges, max_range)


@dataclass(frozen=True)
class Constant:
    """Ignore the sensors and hold ``(u, w)``: a straight run or a circle, for tests."""

    u: float = 0.1
    w: float = 0.0

    def __post_init__(self) -> None:
        require_finite("controller.u", self.u)
        require_finite("controller.w", self.w)

    def __call__(self, ranges: np.ndarray) -> tuple[float, float]:
        """The constant command ``(u, w)``, whatever the ranges."""
        return float(self.u), float(self.w)


@dataclass(frozen=True)
class Braitenberg:
    """A two-neuron Braitenberg vehicle: ``u = u_max tanh(a1 . s + c1)``, ``w = -w_max tanh(a2 . s + c2)``.

    ``s`` is the scan in beam order with ``inf`` clipped to ``max_range``; the
    sign of ``w`` is explained under ``clockwise_turn``.

    Parameters
    ----------
    speed_weights, turn_weights : tuple of float, length B
        ``a1`` and ``a2``, one weight per beam in beam order. Defaults are the
        assignment's ``a1 = [2, 0.5, 0.5, 0, 0]`` and ``a2 = [0, 0.5, -0.5, 0.4, -0.4]``.
    speed_bias, turn_bias : float
        ``c1 = -2`` (backs away when very close) and ``c2 = 0``.
    u_max : float
        Speed scale (m/s), default 0.2.
    w_max : float
        Turn-rate scale (rad/s), default pi/4.
    max_range : float
        Value ``inf`` readings are clipped to before use (m), default 3.5.
    clockwise_turn : bool
        Whether the turn neuron's output is read as clockwise-positive. The
        assignment's frame is: its Exercise 3 motion model moves a robot of
        heading ``theta`` by ``(d sin theta, d cos theta)``, a heading measured
        clockwise from the y axis, and in that frame its weights do what its
        text says ("closer to an obstacle on the right, it turns left") and its
        Figure 7 shows. This package's ``w`` (like
        :func:`filter_zoo.world.kinematics.unicycle_derivative`) is
        counter-clockwise positive, so by default ``w = -w_max tanh(a2 . s + c2)``
        carries the assignment's weights over unchanged in meaning. ``False``
        reads the formula in this package's frame literally, which steers the
        robot towards the nearer obstacle; the report's claims table measures
        both readings.
    """

    speed_weights: tuple[float, ...] = (2.0, 0.5, 0.5, 0.0, 0.0)
    speed_bias: float = -2.0
    turn_weights: tuple[float, ...] = (0.0, 0.5, -0.5, 0.4, -0.4)
    turn_bias: float = 0.0
    u_max: float = 0.2
    w_max: float = math.pi / 4
    max_range: float = 3.5
    clockwise_turn: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed_weights", tuple(float(a) for a in self.speed_weights))
        object.__setattr__(self, "turn_weights", tuple(float(a) for a in self.turn_weights))
        require_finite("controller.speed_weights", self.speed_weights)
        require_finite("controller.turn_weights", self.turn_weights)
        if len(self.speed_weights) != len(self.turn_weights) or not self.speed_weights:
            raise ValueError(
                f"controller.turn_weights must have as many (>= 1) entries as speed_weights "
                f"({len(self.speed_weights)}), got {len(self.turn_weights)}"
            )
        require_finite("controller.speed_bias", self.speed_bias)
        require_finite("controller.turn_bias", self.turn_bias)
        require_non_negative("controller.u_max", self.u_max)
        require_non_negative("controller.w_max", self.w_max)
        require_positive("controller.max_range", self.max_range)

    def __call__(self, ranges: np.ndarray) -> tuple[float, float]:
        """``ranges`` (B,) in beam order -> ``(u (m/s), w (rad/s))``."""
        s = _readings(ranges, self.max_range, len(self.speed_weights))
        u = self.u_max * math.tanh(float(np.dot(self.speed_weights, s)) + self.speed_bias)
        w = self.w_max * math.tanh(float(np.dot(self.turn_weights, s)) + self.turn_bias)
        return u, (-w if self.clockwise_turn else w)


@dataclass(frozen=True)
class RuleBased:
    """The assignment's three-state rule-based controller (its Figure 9).

    1. Obstacle ahead (``front < threshold``): slow to ``u_max / 3`` and turn
       toward the freer side, right (``w = -w_max``) if ``right >= left``,
       else left.
    2. Otherwise, obstacle ahead-left or ahead-right (``front_left`` or
       ``front_right < threshold``): slow to ``u_max / 3`` and veer toward the
       freer diagonal, right if ``front_right >= front_left``, else left.
    3. Otherwise full speed ``u_max`` straight ahead.

    Needs the default five-beam order (front, front_right, front_left, right, left).

    Parameters
    ----------
    u_max : float
        Full speed (m/s), default 0.2.
    w_max : float
        Turn rate when turning (rad/s), default pi/4.
    threshold : float
        Distance that counts as an obstacle (m), default 0.5.
    max_range : float
        Value ``inf`` readings are clipped to (m), default 3.5.
    """

    u_max: float = 0.2
    w_max: float = math.pi / 4
    threshold: float = 0.5
    max_range: float = 3.5

    def __post_init__(self) -> None:
        require_non_negative("controller.u_max", self.u_max)
        require_non_negative("controller.w_max", self.w_max)
        require_positive("controller.threshold", self.threshold)
        require_positive("controller.max_range", self.max_range)

    def __call__(self, ranges: np.ndarray) -> tuple[float, float]:
        """``ranges`` (5,) in beam order -> ``(u (m/s), w (rad/s))``."""
        front, front_right, front_left, right, left = _readings(ranges, self.max_range, 5)
        if front < self.threshold:
            return self.u_max / 3, (-self.w_max if right >= left else self.w_max)
        if front_left < self.threshold or front_right < self.threshold:
            return self.u_max / 3, (-self.w_max if front_right >= front_left else self.w_max)
        return self.u_max, 0.0
