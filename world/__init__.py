"""The simulated world: arena, PyBullet scene, sensors, noise, kinematics, integrators, controllers, recordings."""

from __future__ import annotations

from world.arena import Arena, Cylinder
from world.kinematics import unicycle_step, wrap_angle
from world.noise import BeamMixtureNoise, GaussianRangeNoise, OdometryNoise, StudentTRangeNoise
from world.rangefinder import BEAM_NAMES, DEFAULT_BEAM_ANGLES, Rangefinder

__all__ = [
    "Arena",
    "BEAM_NAMES",
    "BeamMixtureNoise",
    "Cylinder",
    "DEFAULT_BEAM_ANGLES",
    "GaussianRangeNoise",
    "OdometryNoise",
    "Rangefinder",
    "StudentTRangeNoise",
    "unicycle_step",
    "wrap_angle",
]
