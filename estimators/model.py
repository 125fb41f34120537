"""What an estimator may know about the world: the map, its sensor and its motion noise."""

from __future__ import annotations

from dataclasses import dataclass, field

from filter_zoo.world.arena import Arena
from filter_zoo.world.noise import OdometryNoise
from filter_zoo.world.rangefinder import Rangefinder


@dataclass(frozen=True)
class Model:
    """The knowledge an estimator is built from. It never includes ground truth.

    The model an estimator assumes may differ from the one that produced the
    data (a Gaussian sensor assumed while the truth is heavy-tailed, say); that
    mismatch is one of the things comparisons study.

    Parameters
    ----------
    arena : Arena
        The map.
    rangefinder : Rangefinder
        Beam angles, max range and the *assumed* range noise.
    odometry : OdometryNoise
        The *assumed* noise on reported odometry.
    """

    arena: Arena = field(default_factory=Arena)
    rangefinder: Rangefinder = field(default_factory=Rangefinder)
    odometry: OdometryNoise = field(default_factory=OdometryNoise)

    def __post_init__(self) -> None:
        for name, kind in (("arena", Arena), ("rangefinder", Rangefinder), ("odometry", OdometryNoise)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"model.{name} must be a {kind.__name__}, got {getattr(self, name)!r}")

    def expected_ranges(self, poses):
        """Noise-free readings from ``poses`` (N, 3) -> (N, B), by the arena's analytic caster."""
        return self.rangefinder.expected(self.arena, poses)
