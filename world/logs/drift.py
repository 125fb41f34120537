"""Simulated wheel-odometry drift for logs whose odometry is the reference trajectory itself.

The small public 2-D laser logs are nearly all *corrected* logs (GMapping's
``gfs`` output, a pose graph's vertices): their ``ODOM`` lines are the
scan-matched trajectory, not the robot's wheel odometry, and the reference
poses are that same trajectory. Replayed as they are, every filter would get
odometry as good as the reference, and its error against the reference would
say nothing about a real robot.

:class:`OdometryDrift` gives such a replay odometry with the two errors wheel
odometry has: a systematic scale error drawn once per run (a wheel radius or
track width off by a few per cent) and a random error on every step. For step
``k`` with reference input ``(u_k, w_k)`` held over ``dt_k``::

    u'_k = u_k (1 + s_u) (1 + n_u z1_k)
    w'_k = w_k (1 + s_w) (1 + n_w z2_k) + h |u_k| z3_k

with ``s_u ~ N(0, speed_scale^2)``, ``s_w ~ N(0, turn_scale^2)`` per run and
``z ~ N(0, 1)`` per step, so a step's heading error has a part proportional to
its turn and a part ``h`` (rad per metre) proportional to its length. The
defaults (2 % and 3 % scale, 5 % per step, 0.02 rad per metre) are a stated
assumption of the size of a differential-drive robot's odometry error, not a
model fitted to the robots that recorded the logs: a filter's error on such a
replay measures how it copes with odometry of that quality on real scans in a
real building.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from filter_zoo.world.recording import Recording
from filter_zoo.world.validation import require_generator, require_non_negative


@dataclass(frozen=True)
class OdometryDrift:
    """Wheel-odometry-like errors on reference inputs (see the module docstring).

    Parameters
    ----------
    speed_scale, turn_scale : float
        Standard deviations of the per-run scale errors of speed and turn rate.
    speed_noise, turn_noise : float
        Standard deviations of the per-step relative errors.
    heading_per_metre : float
        Standard deviation of the per-step heading error per metre driven (rad/m).
    """

    speed_scale: float = 0.02
    turn_scale: float = 0.03
    speed_noise: float = 0.05
    turn_noise: float = 0.05
    heading_per_metre: float = 0.02

    def __post_init__(self) -> None:
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            require_non_negative(f"drift.{item.name}", value)
            if value > 1.0:
                raise ValueError(f"drift.{item.name} must be at most 1, got {value!r}")

    def apply(self, inputs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Drifted copies of reference inputs ``(u, w)`` (K, 2) -> (K, 2); all randomness from ``rng``."""
        require_generator("rng", rng)
        inputs = np.asarray(inputs, dtype=float)
        scale = rng.standard_normal(2) * (self.speed_scale, self.turn_scale)
        z = rng.standard_normal((3, len(inputs)))
        u, w = inputs[:, 0], inputs[:, 1]
        drifted = np.empty_like(inputs)
        drifted[:, 0] = u * (1 + scale[0]) * (1 + self.speed_noise * z[0])
        drifted[:, 1] = w * (1 + scale[1]) * (1 + self.turn_noise * z[1]) + self.heading_per_metre * np.abs(u) * z[2]
        return drifted

    def to_dict(self) -> dict[str, float]:
        """The parameters as plain data."""
        return {item.name: float(getattr(self, item.name)) for item in dataclasses.fields(self)}

    @classmethod
    def from_mapping(cls, table: Any, where: str = "drift") -> OdometryDrift:
        """Build from a table of the parameters; unknown keys are an error naming ``where``."""
        if not isinstance(table, dict):
            raise ValueError(f"{where} must be a table of {[f.name for f in dataclasses.fields(cls)]}, got {table!r}")
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(table) - set(names))
        if unknown:
            raise ValueError(f"{where}.{unknown[0]} is not a drift parameter; allowed: {names}")
        for key, value in table.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{where}.{key} must be a number, got {value!r}")
        try:
            return cls(**{key: float(value) for key, value in table.items()})
        except ValueError as error:
            raise ValueError(str(error).replace("drift.", f"{where}.", 1)) from None

    def describe(self) -> str:
        """One line for reports."""
        return (
            f"simulated odometry drift: per-run scale errors {self.speed_scale:.0%} (speed) and "
            f"{self.turn_scale:.0%} (turn), per-step {self.speed_noise:.0%} / {self.turn_noise:.0%} "
            f"and {self.heading_per_metre:g} rad per metre"
        )


def with_drift(recording: Recording, drift: OdometryDrift, rng: np.random.Generator) -> Recording:
    """``recording`` with drifted odometry (``executed`` keeps the reference inputs), recorded in ``extra``."""
    odometry = drift.apply(recording.executed, rng)
    extra = {**recording.extra, "odometry_drift": drift.to_dict(), "odometry_drift_text": drift.describe()}
    return dataclasses.replace(recording, odometry=odometry, extra=extra)
