"""Lidars described as ``sensor_msgs/LaserScan`` describes a scan, plus amcl's beam subsampling.

A :class:`Lidar` is the geometry of a planar scan: beams from ``angle_min`` to
``angle_max`` (inclusive, up to rounding) every ``angle_increment`` radians
relative to the heading, valid readings in ``[range_min, range_max]``. The
estimators may use only every ``step``-th beam, with amcl's rule (see
:meth:`Lidar.estimator_indices`). :meth:`Lidar.rangefinder` turns it into the
:class:`~filter_zoo.world.sensors.rangefinder.Rangefinder` the simulator uses, with a
noise model.

Presets: :func:`assignment_lidar` is the assignment's five beams (the exact
angles and order of ``Rangefinder()``) and :func:`lds_360` a 360-beam, 3.5 m
scan as on common small research robots; :func:`register_lidar_preset` adds
one by name (scenario files then name it as ``[lidar] preset = "..."``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from filter_zoo.world.sensors.noise import GaussianRangeNoise, RangeNoise
from filter_zoo.world.sensors.rangefinder import MAX_BEAMS, Rangefinder
from filter_zoo.world.validation import require_finite, require_tag


@dataclass(frozen=True)
class Lidar:
    """A planar scan in ``sensor_msgs/LaserScan`` terms.

    Parameters
    ----------
    angle_min, angle_max : float
        First and last beam directions relative to the heading (rad).
    angle_increment : float
        Angle between consecutive beams (rad); its sign must be that of
        ``angle_max - angle_min`` (non-zero unless there is a single beam,
        ``angle_min == angle_max``).
    range_min, range_max : float
        Readings outside ``[range_min, range_max]`` carry no return (m).
    max_beams : int or None
        amcl's ``laser_max_beams``: how many beams the estimators use at most
        (``None``: all of them).
    order : tuple of int or None
        Beam order of the readings as indices into the scan order (``None``:
        scan order). The assignment's controllers read the beams front first.

    Raises
    ------
    ValueError
        Naming the field and its value, for non-finite values, an increment
        of the wrong sign, more than :data:`MAX_BEAMS` beams, a span above
        2 pi, ``range_min`` not in ``[0, range_max)``, ``max_beams < 1`` or an
        ``order`` that is not a permutation of the beams.
    """

    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float = 0.0
    range_max: float = 3.5
    max_beams: int | None = None
    order: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("angle_min", "angle_max", "angle_increment", "range_min", "range_max"):
            require_finite(f"lidar.{name}", getattr(self, name))
        span = self.angle_max - self.angle_min
        if abs(span) > 2 * math.pi + 1e-9:
            raise ValueError(f"lidar.angle_max - angle_min must be at most 2 pi, got {span!r}")
        if span != 0 and (
            self.angle_increment == 0 or math.copysign(1.0, self.angle_increment) != math.copysign(1.0, span)
        ):
            raise ValueError(
                f"lidar.angle_increment must have the sign of angle_max - angle_min = {span!r}, "
                f"got {self.angle_increment!r}"
            )
        if span != 0 and abs(span / self.angle_increment) + 1 > MAX_BEAMS:
            raise ValueError(
                f"lidar.angle_increment={self.angle_increment!r} gives "
                f"{int(abs(span / self.angle_increment)) + 1} beams, more than {MAX_BEAMS}"
            )
        if not 0 <= self.range_min < self.range_max:
            raise ValueError(f"lidar.range_min must be in [0, range_max={self.range_max!r}), got {self.range_min!r}")
        if self.max_beams is not None and (
            isinstance(self.max_beams, bool) or not isinstance(self.max_beams, (int, np.integer)) or self.max_beams < 1
        ):
            raise ValueError(f"lidar.max_beams must be a positive integer or None, got {self.max_beams!r}")
        if self.order is not None:
            order = tuple(int(i) for i in self.order)
            if sorted(order) != list(range(self.beam_count)):
                raise ValueError(f"lidar.order must be a permutation of range({self.beam_count}), got {self.order!r}")
            object.__setattr__(self, "order", order)

    @property
    def beam_count(self) -> int:
        """Number of beams ``B`` in one scan."""
        if self.angle_max == self.angle_min:
            return 1
        # LaserScan rounds: a span meant as an integer number of increments may miss it by rounding.
        return int(math.floor((self.angle_max - self.angle_min) / self.angle_increment + 1e-9)) + 1

    @property
    def angles(self) -> np.ndarray:
        """Beam directions relative to the heading, in reading order, shape (B,) (rad)."""
        scan = self.angle_min + self.angle_increment * np.arange(self.beam_count)
        return scan if self.order is None else scan[list(self.order)]

    def estimator_indices(self) -> np.ndarray:
        """Which beams the estimators use: amcl's subsampling to at most ``max_beams``.

        amcl keeps beams ``0, step, 2 step, ...`` with the integer step
        ``(B - 1) // (max_beams - 1)`` (at least 1), so it may keep a few more
        than ``max_beams``; this keeps the same beams.

        Returns
        -------
        numpy.ndarray of int, shape (B',)
            Indices into :attr:`angles`.
        """
        count = self.beam_count
        if self.max_beams is None or self.max_beams >= count:
            return np.arange(count)
        step = max((count - 1) // max(self.max_beams - 1, 1), 1)
        return np.arange(0, count, step)

    def rangefinder(self, noise: RangeNoise | None = None) -> Rangefinder:
        """The simulator's rangefinder with these beams and ``range_max`` (default noise: Gaussian, 5 cm)."""
        return Rangefinder(
            beam_angles=tuple(self.angles.tolist()),
            max_range=self.range_max,
            noise=GaussianRangeNoise(0.05) if noise is None else noise,
        )

    @classmethod
    def from_mapping(cls, description: dict, source: str = "lidar") -> Lidar:
        """Build from a mapping (e.g. a TOML table); unknown keys are an error naming ``source``."""
        if not isinstance(description, dict):
            raise ValueError(f"{source} must be a table of LaserScan fields, got {description!r}")
        known = {"angle_min", "angle_max", "angle_increment", "range_min", "range_max", "max_beams", "order"}
        unknown = sorted(set(description) - known)
        if unknown:
            raise ValueError(f"{source} has unknown field(s) {unknown}; expected some of {sorted(known)}")
        missing = sorted({"angle_min", "angle_max", "angle_increment"} - set(description))
        if missing:
            raise ValueError(f"{source} is missing field(s) {missing}")
        return cls(**description)


def assignment_lidar(max_beams: int | None = None) -> Lidar:
    """The assignment's five beams at 0, -45, +45, -90, +90 degrees (front first), 3.5 m.

    The angles are bit-identical to ``Rangefinder().beam_angles``.
    """
    return Lidar(
        angle_min=-math.pi / 2,
        angle_max=math.pi / 2,
        angle_increment=math.pi / 4,
        range_min=0.0,
        range_max=3.5,
        max_beams=max_beams,
        order=(2, 1, 3, 0, 4),
    )


def lds_360(max_beams: int | None = 60) -> Lidar:
    """A 360-beam, 1-degree, 3.5 m scan (the class of lidar on small research robots).

    Range limits 0.12 m to 3.5 m; the estimators use ``max_beams`` of them
    (default 60, nav2's default ``max_beams``).
    """
    return Lidar(
        angle_min=0.0,
        angle_max=2 * math.pi * 359 / 360,
        angle_increment=2 * math.pi / 360,
        range_min=0.12,
        range_max=3.5,
        max_beams=max_beams,
    )


#: Presets by name, as a scenario file names them: functions of no arguments returning the :class:`Lidar`.
LIDAR_PRESETS: dict[str, Callable[[], Lidar]] = {"assignment": assignment_lidar, "lds-360": lds_360}


def register_lidar_preset(name: str, preset: Lidar | Callable[[], Lidar], *, overwrite: bool = False) -> None:
    """Add a preset to :data:`LIDAR_PRESETS`: a :class:`Lidar`, or a function of no arguments returning one.

    Raises
    ------
    ValueError
        A name that is not lower-case letters, digits and '-', one already
        taken (``overwrite=True`` replaces it), or a preset that is not (or
        does not return) a :class:`Lidar`; nothing is registered then.
    """
    require_tag("lidar preset name", name)
    if name in LIDAR_PRESETS and not overwrite:
        raise ValueError(f"lidar preset {name!r} is already registered; pass overwrite=True to replace it")
    if isinstance(preset, Lidar):
        LIDAR_PRESETS[name] = functools.partial(_same, preset)
        return
    if not callable(preset) or not isinstance(preset(), Lidar):
        raise ValueError(f"lidar preset {name!r} must be a Lidar or a function returning one, got {preset!r}")
    LIDAR_PRESETS[name] = preset


def _same(lidar: Lidar) -> Lidar:
    return lidar


def lidar_by_name(name: str) -> Lidar:
    """A preset from :data:`LIDAR_PRESETS`."""
    if not isinstance(name, str) or name not in LIDAR_PRESETS:
        raise ValueError(f"lidar preset must be one of {sorted(LIDAR_PRESETS)}, got {name!r}")
    return LIDAR_PRESETS[name]()
