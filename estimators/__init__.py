"""Estimators: one interface, a registry, a conformance kit, and the built-in filters."""

from __future__ import annotations

from estimators.interface import Estimate, Estimator, Particles
from estimators.model import Model
from estimators.priors import GaussianPrior, Prior, UniformPrior
from estimators.registry import available, load, make, register, spec, unregister

__all__ = [
    "Estimate",
    "Estimator",
    "GaussianPrior",
    "Model",
    "Particles",
    "Prior",
    "UniformPrior",
    "available",
    "load",
    "make",
    "register",
    "spec",
    "unregister",
]
