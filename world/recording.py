"""Recordings: everything one simulated run produced, so every estimator sees the same data.

Timeline (``K`` control steps of ``dt``)::

    t_0 ------- t_1 ------- ... ------- t_K
    poses[0]    poses[1]                poses[K]      true pose at t_k
    ranges[0]   ranges[1]               ranges[K]     scan taken at t_k
       executed[0], odometry[0]  ...                  (u, w) held over [t_k, t_k+1)

An estimator is reset, updated with ``ranges[0]``, then for each ``k``
predicted with ``odometry[k]`` and updated with ``ranges[k + 1]``; its estimate
after step ``k`` is compared with ``poses[k + 1]``.

File layout (``.npz``, written by :meth:`Recording.save`): arrays ``times``
(K+1,), ``poses`` (K+1, 3), ``executed`` (K, 2), ``odometry`` (K, 2),
``ranges`` (K+1, B), ``collisions`` (K,) bool, ``kidnap_step`` () int (-1 for
none), and ``config`` (), a JSON string with ``arena``, ``rangefinder``,
``odometry_noise`` (tagged dicts from :mod:`filter_zoo.world.config`), ``seed`` and
``format`` (the layout version).

The arena may be any map of :data:`~filter_zoo.world.config.MAP_TYPES`: the
assignment's arena, a polygon map (its tagged dict), an occupancy grid or a
scene file with its sliced grid. A grid's cells are stored as the ``int8``
array ``arena_cells`` (H, W) beside the others, under the same size cap, and
its dict names that array (``"cells_array": "arena_cells"``). Format 2 added
maps; files of format 1 (arena only) still load.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.world.config import from_dict, join_cells, split_cells, to_dict
from filter_zoo.world.files import MAX_NPZ_BYTES, NPZ_ERRORS, atomic_write, describe_error, open_npz
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.maps.protocol import Map
from filter_zoo.world.sensors.noise import OdometryNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder

FORMAT_VERSION = 2
#: Layouts :meth:`Recording.load` reads (1: the arena only; 2: any map).
READABLE_FORMATS = (1, 2)
_ARRAYS = ("times", "poses", "executed", "odometry", "ranges", "collisions")


@dataclass(frozen=True, eq=False)
class Recording:
    """One simulated run: ground truth, what the robot did, and what it sensed.

    Attributes
    ----------
    times : numpy.ndarray, shape (K+1,)
    poses : numpy.ndarray, shape (K+1, 3)
        True poses; all NaN for a log without ground truth (``has_truth`` False).
    executed : numpy.ndarray, shape (K, 2)
        The ``(u, w)`` the robot executed over each interval (before any
        collision stopped it).
    odometry : numpy.ndarray, shape (K, 2)
        The ``(u, w)`` its odometry reported: what estimators receive.
    ranges : numpy.ndarray, shape (K+1, B)
        Rangefinder readings, ``inf`` where nothing was within max range.
    collisions : numpy.ndarray of bool, shape (K,)
        Whether the robot was stopped by an obstacle during the interval.
    arena, rangefinder, odometry_noise
        The true world that produced the data (``arena``: any map of
        :data:`~filter_zoo.world.config.MAP_TYPES`).
    kidnap_step : int
        Index ``k`` such that the robot was teleported between ``poses[k]``
        and ``poses[k + 1]`` (-1 for none).
    seed : int or None
        The seed the run was generated from, if known.
    """

    times: np.ndarray
    poses: np.ndarray
    executed: np.ndarray
    odometry: np.ndarray
    ranges: np.ndarray
    collisions: np.ndarray
    arena: Map
    rangefinder: Rangefinder
    odometry_noise: OdometryNoise
    kidnap_step: int = -1
    seed: Any = None
    extra: dict = field(default_factory=dict)

    def __setstate__(self, state: dict) -> None:
        """Unpickled (a sweep's worker receives its recording so), the arrays stay read-only as built.

        pickle restores arrays writable; numba compiles its kernels separately for
        writable and read-only inputs, so a worker would compile again what its parent had.
        """
        self.__dict__.update(state)
        for name in _ARRAYS:
            array = state.get(name)
            if isinstance(array, np.ndarray):
                array.setflags(write=False)

    def __post_init__(self) -> None:
        if np.ndim(self.times) != 1:
            raise ValueError(f"recording.times must have shape (K+1,), got {np.shape(self.times)}")
        steps = len(self.times) - 1
        shapes = {
            "poses": (steps + 1, 3),
            "executed": (steps, 2),
            "odometry": (steps, 2),
            "ranges": (steps + 1, self.rangefinder.beam_count),
            "collisions": (steps,),
        }
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"recording.{name} must have shape {shape}, got {np.shape(getattr(self, name))}")
        for name in _ARRAYS:
            array = np.array(getattr(self, name), dtype=bool if name == "collisions" else float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        for name in ("times", "executed", "odometry"):
            if not np.isfinite(getattr(self, name)).all():
                raise ValueError(f"recording.{name} must be finite")
        if self.has_truth and not np.isfinite(self.poses).all():
            raise ValueError(
                "recording.poses must be finite (a log without ground truth sets extra['has_truth'] = False)"
            )
        if not self.has_truth and not np.isnan(self.poses).all():
            raise ValueError("recording.poses must be all NaN when extra['has_truth'] is False")
        if steps < 0:
            raise ValueError("recording.times must hold at least one time")
        if steps and not (np.diff(self.times) > 0).all():
            raise ValueError("recording.times must be strictly increasing (dt > 0)")
        if np.isnan(self.ranges).any() or (self.ranges < 0).any():
            raise ValueError("recording.ranges must be >= 0 or inf (no NaN)")
        if isinstance(self.kidnap_step, bool) or not isinstance(self.kidnap_step, (int, np.integer)):
            raise ValueError(f"recording.kidnap_step must be an integer, got {self.kidnap_step!r}")
        if not -1 <= self.kidnap_step < max(steps, 0):
            raise ValueError(f"recording.kidnap_step must be -1 or in [0, {steps}), got {self.kidnap_step!r}")
        object.__setattr__(self, "kidnap_step", int(self.kidnap_step))

    @property
    def has_truth(self) -> bool:
        """Whether ``poses`` is ground truth (a simulation, a log with a truth topic) or all NaN (a log without)."""
        return bool(self.extra.get("has_truth", True))

    @property
    def steps(self) -> int:
        """Number of control steps ``K``."""
        return len(self.times) - 1

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return float(self.times[1] - self.times[0]) if self.steps else 0.0

    def save(self, path: str | os.PathLike) -> Path:
        """Write the documented ``.npz`` layout atomically (temp file, then rename)."""
        path = Path(path)
        map_arrays: dict[str, np.ndarray] = {}
        config = {
            "format": FORMAT_VERSION,
            "arena": split_cells(to_dict(self.arena), map_arrays),
            "rangefinder": to_dict(self.rangefinder),
            "odometry_noise": to_dict(self.odometry_noise),
            "seed": self.seed,
            "extra": self.extra,
        }
        # Typed Any: numpy >= 2.3 types savez's keywords so that a dict of arrays could collide with allow_pickle.
        arrays: dict[str, Any] = {name: getattr(self, name) for name in _ARRAYS} | map_arrays
        return atomic_write(
            path,
            lambda stream: np.savez(
                stream, config=np.array(json.dumps(config)), kidnap_step=np.array(self.kidnap_step), **arrays
            ),
        )

    @classmethod
    def load(cls, path: str | os.PathLike, max_bytes: int = MAX_NPZ_BYTES) -> Recording:
        """Read a file written by :meth:`save`; the result equals the original exactly.

        Parameters
        ----------
        path : path-like
        max_bytes : int
            Refuse a file whose ``.npy`` headers announce more than this many
            bytes of arrays, before reading any (default
            :data:`filter_zoo.world.files.MAX_NPZ_BYTES`, 1 GiB).

        Raises
        ------
        ValueError
            One error, naming the file, for anything wrong: not a readable
            ``.npz``, too large, a missing or pickled array, a bad ``config``,
            or contents that break the recording's invariants (non-finite
            poses, times or odometry, negative or NaN ranges, times not
            strictly increasing, ``kidnap_step`` out of range).
        """
        try:
            return cls._load(Path(path), max_bytes)
        except NPZ_ERRORS as error:
            raise ValueError(f"recording {str(path)!r} is unreadable: {describe_error(error)}") from None

    @classmethod
    def _load(cls, path: Path, max_bytes: int) -> Recording:
        with open_npz(path, max_bytes) as data:
            config = json.loads(str(data["config"]))
            if not isinstance(config, dict):
                raise ValueError(f"config must be a JSON object, got {type(config).__name__}")
            if config.get("format") not in READABLE_FORMATS:
                raise ValueError(f"recording format {config.get('format')!r} is not one of {READABLE_FORMATS}")
            arena = config.get("arena")
            if config["format"] == 1 or not isinstance(arena, dict):
                arena = from_dict(arena, Arena, "recording.arena")
            else:
                if "cells_array" in arena and arena["cells_array"] != "arena_cells":
                    raise ValueError(f"arena.cells_array must name 'arena_cells', got {arena['cells_array']!r}")
                arena = from_dict(join_cells(arena, data), Arena, "recording.arena")
            kidnap = data["kidnap_step"]
            if kidnap.shape != () or kidnap.dtype.kind not in "iu":
                raise ValueError(f"kidnap_step must be one integer, got {kidnap!r}")
            return cls(
                **{name: data[name] for name in _ARRAYS},
                arena=arena,
                rangefinder=from_dict(config["rangefinder"], Rangefinder, "recording.rangefinder"),
                odometry_noise=from_dict(config["odometry_noise"], OdometryNoise, "recording.odometry_noise"),
                kidnap_step=int(kidnap),
                seed=config.get("seed"),
                extra=config.get("extra", {}),
            )

    def equals(self, other: Recording) -> bool:
        """Bit-for-bit equality of every array and configuration (NaN equals NaN: poses of a log without truth)."""
        return (
            all(np.array_equal(getattr(self, n), getattr(other, n), equal_nan=n != "collisions") for n in _ARRAYS)
            and to_dict(self.arena) == to_dict(other.arena)
            and to_dict(self.rangefinder) == to_dict(other.rangefinder)
            and to_dict(self.odometry_noise) == to_dict(other.odometry_noise)
            and self.kidnap_step == other.kidnap_step
            and self.seed == other.seed
        )
