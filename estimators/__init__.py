"""Estimators: one interface, a registry, a conformance kit, and the built-in filters."""

from __future__ import annotations

from filter_zoo.estimators.interface import Estimate, Estimator, Particles
from filter_zoo.estimators.model import Model
from filter_zoo.estimators.priors import GaussianPrior, Prior, UniformPrior
from filter_zoo.estimators.registry import available, load, make, register, spec, unregister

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
