"""What a scenario tells the estimators about their motion: the ``[motion]`` table, in amcl's language.

One table for simulated and replayed scenarios::

    [motion]
    model = "diff-corrected"      # nav2's DifferentialMotionModel
    odom_alpha1 = 0.2             # rotation noise from rotation
    odom_alpha3 = 0.1             # translation noise from translation

``model`` is one of amcl's odometry models (:class:`~filter_zoo.estimators.models.OdometryMotionModel`):
``"diff"`` (ROS 1's default; ``"odometry"`` is the same model, and the default
when a ``[motion]`` table names none), ``"diff-corrected"``, ``"omni"`` or
``"omni-corrected"``, with ``odom_alpha1..4`` (``odom_alpha5`` for the omni
models; nav2's ``alpha1..5`` are read as the same keys), each 0.2 unless
given, ROS's defaults. Or ``"unicycle"``: the exact arc driven by the
reported ``(u, w)``, with :class:`~filter_zoo.world.sensors.noise.OdometryNoise`'s
fields (``speed_fraction``, ``turn_fraction``, ``speed_floor``,
``turn_floor``) as the noise the estimators assume. Without a ``[motion]``
table the estimators assume the unicycle with the scenario's odometry noise.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from filter_zoo.estimators.models.motion import ODOMETRY_MODEL_TYPES, OdometryMotionModel
from filter_zoo.world.sensors.noise import OdometryNoise

MOTION_KINDS = ("unicycle", *ODOMETRY_MODEL_TYPES)
#: amcl's alphas.
ALPHAS = tuple(f"odom_alpha{i}" for i in range(1, 6))
#: What the unicycle takes: its odometry noise's fields.
UNICYCLE_NOISE = tuple(field.name for field in dataclasses.fields(OdometryNoise))
#: ``model`` names read as another: the log scenarios' name for ROS 1's model.
SYNONYMS = {"odometry": "diff"}


def _allowed(kind: str) -> tuple[str, ...]:
    if kind == "unicycle":
        return UNICYCLE_NOISE
    return ALPHAS if kind.startswith("omni") else ALPHAS[:4]


@dataclass(frozen=True)
class MotionSpec:
    """Which motion model the estimators assume, with its parameters.

    Parameters
    ----------
    kind : {"unicycle", "diff", "diff-corrected", "omni", "omni-corrected"}
    parameters : tuple of (name, value) pairs
        amcl's models: ``odom_alpha1..4`` (``..5`` for omni), unset ones 0.2;
        the unicycle: the assumed odometry noise's fields, unset ones the
        scenario's.

    Raises
    ------
    ValueError
        Naming ``motion.<key>`` and the value.
    """

    kind: str = "unicycle"
    parameters: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in MOTION_KINDS:
            raise ValueError(f"motion.model must be one of {[*MOTION_KINDS, *SYNONYMS]}, got {self.kind!r}")
        parameters = tuple(sorted((str(key), value) for key, value in dict(self.parameters).items()))
        allowed = _allowed(self.kind)
        for key, value in parameters:
            if key not in allowed:
                raise ValueError(f"motion.{key} is not a parameter of model {self.kind!r}; allowed: {list(allowed)}")
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not (math.isfinite(value) and value >= 0)
            ):
                raise ValueError(f"motion.{key} must be a finite number >= 0, got {value!r}")
        object.__setattr__(self, "parameters", tuple((key, float(value)) for key, value in parameters))

    def build(self) -> OdometryMotionModel | None:
        """amcl's odometry model, or ``None`` for the estimators' default (the unicycle with the odometry noise)."""
        if self.kind == "unicycle":
            return None
        given = dict(self.parameters)
        alpha1, alpha2, alpha3, alpha4, alpha5 = (given.get(name, 0.2) for name in ALPHAS)
        return OdometryMotionModel(alpha1, alpha2, alpha3, alpha4, alpha5, model_type=self.kind)

    def odometry_noise(self, base: OdometryNoise) -> OdometryNoise | None:
        """The unicycle's assumed noise: ``base`` with the fields given here (``None`` when none are)."""
        if self.kind != "unicycle" or not self.parameters:
            return None
        return dataclasses.replace(base, **dict(self.parameters))

    def to_table(self) -> dict[str, Any]:
        """The ``[motion]`` table that gives this spec back."""
        return {"model": self.kind, **dict(self.parameters)}


def motion_from_table(table: Any, where: str) -> MotionSpec:
    """A :class:`MotionSpec` from a ``[motion]`` table (see the module docstring)."""
    if not isinstance(table, Mapping):
        raise ValueError(f"{where} must be a table, got {table!r}")
    table = dict(table)
    kind = table.pop("model", "odometry")
    kind = SYNONYMS.get(kind, kind) if isinstance(kind, str) else kind
    parameters: dict[str, Any] = {}
    for key, value in table.items():
        name = f"odom_{key}" if key in {f"alpha{i}" for i in range(1, 6)} else key
        if name in parameters:
            raise ValueError(f"{where}.{key} and {where}.{name} are the same parameter; give one")
        parameters[name] = value
    try:
        return MotionSpec(kind, tuple(parameters.items()))
    except ValueError as error:
        raise ValueError(f"{where}.{str(error).removeprefix('motion.')}") from None
