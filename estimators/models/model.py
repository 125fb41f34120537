"""What an estimator may know about the world: the map, its sensor, its motion, and the models built on them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from filter_zoo.estimators.models.measurement import MeasurementModel, require_measurement_model
from filter_zoo.estimators.models.motion import MotionModel, UnicycleMotionModel, require_motion_model
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.maps.protocol import Map, require_map
from filter_zoo.world.sensors.beam_model import BeamModel
from filter_zoo.world.sensors.noise import OdometryNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder


@dataclass(frozen=True)
class Model:
    """The knowledge an estimator is built from. It never includes ground truth.

    The model an estimator assumes may differ from the one that produced the
    data (a Gaussian sensor assumed while the truth is heavy-tailed, say); that
    mismatch is one of the things comparisons study.

    Every built-in estimator reads the world only through
    :attr:`motion_model` and :attr:`measurement_model` (the interfaces of
    :mod:`filter_zoo.estimators.models`) and the map (``arena``: free space,
    the prior's support, truncation constraints).

    Parameters
    ----------
    arena : Map
        The estimators' map: the assignment's :class:`~filter_zoo.world.maps.arena.Arena`
        (default), a :class:`~filter_zoo.world.maps.polygon.PolygonMap`, an
        :class:`~filter_zoo.world.maps.grid.OccupancyGrid`, or any object with
        the :class:`~filter_zoo.world.maps.protocol.Map` members.
    rangefinder : Rangefinder
        The full scan the estimators receive (beam angles, max range) and, for
        the default measurement model, the *assumed* range noise.
    odometry : OdometryNoise
        The *assumed* noise on reported odometry, for the default motion model.
    measurement : MeasurementModel or None
        ``None``: :class:`~filter_zoo.world.sensors.beam_model.BeamModel` on
        ``(arena, rangefinder)`` with the rangefinder's noise. Otherwise any
        object with the measurement members, e.g. a
        :class:`~filter_zoo.world.sensors.likelihood.LikelihoodFieldModel`; it scores
        scans of ``rangefinder.beam_count`` readings.
    motion : MotionModel or None
        ``None``: :class:`~filter_zoo.estimators.models.UnicycleMotionModel`
        with ``odometry``. Otherwise any object with the motion members, e.g.
        :class:`~filter_zoo.estimators.models.OdometryMotionModel`.

    Raises
    ------
    ValueError
        Naming the field, for a member of the wrong kind or a measurement
        model whose beams do not index the rangefinder's scan.
    """

    arena: Map = field(default_factory=Arena)
    rangefinder: Rangefinder = field(default_factory=Rangefinder)
    odometry: OdometryNoise = field(default_factory=OdometryNoise)
    measurement: MeasurementModel | None = None
    motion: MotionModel | None = None

    def __post_init__(self) -> None:
        require_map("model.arena", self.arena)
        for name, kind in (("rangefinder", Rangefinder), ("odometry", OdometryNoise)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"model.{name} must be a {kind.__name__}, got {getattr(self, name)!r}")
        if self.measurement is not None:
            require_measurement_model("model.measurement", self.measurement)
            beams = np.asarray(self.measurement.beams)
            if beams.size == 0 or beams.min() < 0 or beams.max() >= self.rangefinder.beam_count:
                raise ValueError(
                    f"model.measurement scores beams {beams.tolist()[:8]}..., which do not index the "
                    f"rangefinder's {self.rangefinder.beam_count} beams"
                )
        if self.motion is not None:
            require_motion_model("model.motion", self.motion)

    @cached_property
    def measurement_model(self) -> MeasurementModel:
        """The effective measurement model (``measurement``, or the beam model on arena and rangefinder)."""
        if self.measurement is not None:
            return self.measurement
        return BeamModel(self.arena, self.rangefinder, self.rangefinder.noise)

    @cached_property
    def motion_model(self) -> MotionModel:
        """The effective motion model (``motion``, or the unicycle with ``odometry``)."""
        if self.motion is not None:
            return self.motion
        return UnicycleMotionModel(self.odometry)

    def expected_ranges(self, poses: np.ndarray) -> np.ndarray:
        """Noise-free full scans on the map from ``poses``: (N, 3) -> (N, B), (3,) -> (B,).

        The map's own caster along every beam of ``rangefinder`` (what a
        noise-free sensor would read), whatever the measurement model scores.
        """
        return self.rangefinder.expected(self.arena, poses)


def noise_variance(model: Model) -> float:
    """The range variance a Gaussian filter (or a grid filter's resolution rule) assumes for the model's range noise (m^2).

    The noise model's ``gaussian_variance``
    (:class:`~filter_zoo.world.sensors.noise.RangeNoise`: its variance, or
    for a Student-t with ``dof <= 2``, which has none, the t's scale squared),
    else, for a noise object that does not subclass it, its ``variance``.

    Raises
    ------
    ValueError
        If that variance is missing, infinite or not positive.
    """
    noise = getattr(model.measurement_model, "noise", model.rangefinder.noise)
    variance = getattr(noise, "gaussian_variance", getattr(noise, "variance", None))
    if variance is None or not math.isfinite(variance) or variance <= 0:
        raise ValueError(
            f"model.rangefinder.noise must have a finite positive variance for a Gaussian filter, got {noise!r}"
        )
    return float(variance)
