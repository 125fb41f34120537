"""The simulated world: arena, PyBullet scene, sensors, noise, kinematics, integrators, controllers, recordings."""

from __future__ import annotations

from world.arena import Arena, Cylinder
from world.controllers import Braitenberg, Constant, RuleBased
from world.integrators import RK4, Adaptive, Euler, integrate, integrator_by_name
from world.kinematics import unicycle_step, wrap_angle
from world.noise import BeamMixtureNoise, GaussianRangeNoise, OdometryNoise, StudentTRangeNoise
from world.rangefinder import BEAM_NAMES, DEFAULT_BEAM_ANGLES, Rangefinder
from world.recording import Recording
from world.simulation import Kidnap, simulate

__all__ = [
    "Adaptive",
    "Arena",
    "BEAM_NAMES",
    "BeamMixtureNoise",
    "Braitenberg",
    "Constant",
    "Cylinder",
    "DEFAULT_BEAM_ANGLES",
    "Euler",
    "GaussianRangeNoise",
    "Kidnap",
    "OdometryNoise",
    "RK4",
    "Rangefinder",
    "Recording",
    "RuleBased",
    "StudentTRangeNoise",
    "integrate",
    "integrator_by_name",
    "simulate",
    "unicycle_step",
    "wrap_angle",
]
