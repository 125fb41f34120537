"""The rangefinder: beam geometry, range limit and the noise on its readings."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from filter_zoo.world.maps.protocol import Map
from filter_zoo.world.sensors.noise import GaussianRangeNoise, RangeNoise
from filter_zoo.world.validation import require_extent, require_finite

#: Beam order used throughout, as in the assignment's controllers.
BEAM_NAMES = ("front", "front_right", "front_left", "right", "left")
#: Beam angles relative to the heading, in that order (rad).
DEFAULT_BEAM_ANGLES = tuple(math.radians(a) for a in (0.0, -45.0, 45.0, -90.0, 90.0))
#: Upper limit on the beams of one scan: far above any real planar lidar, low
#: enough that a typo in ``angle_increment`` fails instead of allocating gigabytes.
MAX_BEAMS = 10_000


def _default_noise() -> RangeNoise:
    return GaussianRangeNoise(0.05)


@dataclass(frozen=True)
class Rangefinder:
    """A fan of range beams from the robot's centre.

    Parameters
    ----------
    beam_angles : tuple of float
        Directions relative to the heading (rad), at most :data:`MAX_BEAMS`. Default: front,
        front-right, front-left, right, left at 0, -45, +45, -90, +90 degrees.
    max_range : float
        Readings with no surface within this distance (m) are ``inf``; in (0, 1e6]. Default 3.5.
    noise : RangeNoise
        Noise on each reading; for an estimator's model, the noise it assumes.
    """

    beam_angles: tuple[float, ...] = DEFAULT_BEAM_ANGLES
    max_range: float = 3.5
    noise: RangeNoise = field(default_factory=_default_noise)

    def __post_init__(self) -> None:
        count = np.size(self.beam_angles)
        if count > MAX_BEAMS:
            raise ValueError(f"rangefinder.beam_angles has {count} beams, more than MAX_BEAMS={MAX_BEAMS}")
        require_finite("rangefinder.beam_angles", self.beam_angles)
        object.__setattr__(self, "beam_angles", tuple(float(a) for a in np.atleast_1d(self.beam_angles)))
        if not self.beam_angles:
            raise ValueError("rangefinder.beam_angles must hold at least one beam, got ()")
        require_extent("rangefinder.max_range", self.max_range)
        if not isinstance(self.noise, RangeNoise):
            raise ValueError(f"rangefinder.noise must provide sample() and logpdf(), got {self.noise!r}")

    @property
    def beam_count(self) -> int:
        """Number of beams ``B``."""
        return len(self.beam_angles)

    @property
    def angles(self) -> np.ndarray:
        """Beam angles as an array of shape (B,)."""
        return np.asarray(self.beam_angles)

    def expected(self, arena: Map, poses: np.ndarray) -> np.ndarray:
        """Noise-free readings from ``poses`` (shape (N, 3) -> (N, B); (3,) -> (B,))."""
        return arena.cast(poses, self.angles, self.max_range)

    def measure(self, true_ranges: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy readings: noise applied, negatives clipped to 0, beyond ``max_range`` -> ``inf``."""
        readings = self.noise.sample(np.asarray(true_ranges, dtype=float), rng)
        readings = np.maximum(readings, 0.0)
        return np.where(readings > self.max_range, np.inf, readings)

    def logpdf(self, readings: np.ndarray, expected: np.ndarray) -> np.ndarray:
        """Log-likelihood of a scan given expected ranges, summed over beams (independent beams).

        ``inf`` on either side is scored as a max-range value.

        Parameters
        ----------
        readings : numpy.ndarray, shape (B,) or broadcasting to ``expected``
        expected : numpy.ndarray, shape (N, B) or (B,)

        Returns
        -------
        numpy.ndarray, shape (N,) (or scalar for a single pose)
        """
        readings = np.minimum(np.asarray(readings, dtype=float), self.max_range)
        expected = np.minimum(np.asarray(expected, dtype=float), self.max_range)
        return self.noise.logpdf(readings, expected).sum(axis=-1)
