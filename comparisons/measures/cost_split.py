"""Where each Gaussian filter's step goes, measured once and stored beside a sweep for its report.

The part (i) cost claim compares particle and Kalman filters; a reader has to
tell the algorithm from this implementation's overhead. :func:`measure_cost_split`
times each Gaussian filter's step split into filterpy's algebra, the process
noise, the measurement model and the safety layer (the ``gaussian_split`` case of
``filter-zoo bench``, on the same inputs) and writes ``DIR/cost_split.json``;
:func:`load_cost_split` reads it back, so ``filter-zoo report DIR`` re-renders it
without measuring. The figures are CPU time of this implementation on the
machine that ran the sweep, with that machine's description stored alongside.

How the step is split. Each part is timed from inside one estimator's step by wrapping, on that
instance only, the calls that make it up:

* ``filterpy``: the filterpy filter's ``predict`` and ``update`` (their
  motion function and, for the sigma-point filters, the per-point table
  look-ups included; the EnKF's are filterpy's equations on the whole
  ensemble at once, :class:`~filter_zoo.estimators.gaussian.enkf.GeneratorEnsembleKalmanFilter`);
* ``process_noise``: ``F`` and ``Q = G M G^T`` at the mean (the bare filterpy
  baseline pays this too);
* ``measurement``: every call of the measurement model outside filterpy (the
  ray casting: the EKF's mean and probes, the sigma points or members);
* ``safety``: the step minus those: argument checks, the sigma points or
  ensemble moments drawn for the gate, beam selection and gating, the
  belief checks, repair and truncation, undo bookkeeping.

Figures are medians per step over the same recording as the step case, with
each wrapper's own cost (two readings of each clock, about a microsecond)
inside the part it wraps.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.comparisons.environment import machine_info
from filter_zoo.comparisons.measures.clocks import Timing, elapsed, median, now
from filter_zoo.estimators import Model, Prior
from filter_zoo.world.files import atomic_write
from filter_zoo.world.recording import Recording

FILE_NAME = "cost_split.json"
#: Seed of the split's estimator streams and of its tracking recording.
SPLIT_SEED = 2026

#: The parts, in printed order (the last is what the others leave).
PARTS = ("filterpy", "process_noise", "measurement", "safety")
#: Measurement-model methods a filter may call outside filterpy.
_MEASUREMENT_CALLS = ("expected", "expected_and_jacobian", "expected_and_continuity", "expected_jacobian_and_surfaces")


class _Stopwatch:
    """Sums the time spent in the calls it wraps, on both clocks."""

    def __init__(self) -> None:
        self.wall = self.cpu = 0.0

    def wrap(self, function: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(function)
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = now()
            try:
                return function(*args, **kwargs)
            finally:
                spent = elapsed(start, now())
                self.wall += spent.wall
                self.cpu += spent.cpu

        return timed


def split_steps(
    estimator: Any, recording: Recording, prior: Prior, steps: int, warmup: int = 2, seed: int = SPLIT_SEED
) -> dict[str, Timing]:
    """Median time per step (predict + update) of each of :data:`PARTS` and of the whole step.

    ``estimator`` is a :class:`~filter_zoo.estimators.gaussian.base.GaussianEstimator`
    (its ``filter`` and ``measurement`` exist from reset on).

    ``safety`` is, step by step, the step's time minus the other parts'; each
    part's median is taken over the steps, so the parts add up to the step
    only roughly (a median of sums is not a sum of medians).
    """
    estimator.reset(prior, np.random.default_rng(seed))
    watches = {part: _Stopwatch() for part in PARTS[:-1]}
    estimator.filter.predict = watches["filterpy"].wrap(estimator.filter.predict)
    estimator.filter.update = watches["filterpy"].wrap(estimator.filter.update)
    estimator._process_noise = watches["process_noise"].wrap(estimator._process_noise)
    for name in _MEASUREMENT_CALLS:
        if hasattr(estimator.measurement, name):
            setattr(estimator.measurement, name, watches["measurement"].wrap(getattr(estimator.measurement, name)))
    estimator.update(recording.ranges[0])
    samples: dict[str, list[Timing]] = {part: [] for part in (*PARTS, "step")}
    for index in range(warmup + steps):
        for watch in watches.values():
            watch.wall = watch.cpu = 0.0
        k = index % recording.steps
        start = now()
        u, w = recording.odometry[k]
        estimator.predict(u, w, recording.dt)
        estimator.update(recording.ranges[k + 1])
        step = elapsed(start, now())
        if index < warmup:
            continue
        for part, watch in watches.items():
            samples[part].append(Timing(watch.wall, watch.cpu))
        rest = Timing(
            step.wall - sum(w.wall for w in watches.values()), step.cpu - sum(w.cpu for w in watches.values())
        )
        samples["safety"].append(rest)
        samples["step"].append(step)
    return {part: median(values) for part, values in samples.items()}


def split_rows(model: Model, recording: Recording, prior: Prior, steps: int) -> list[dict[str, Any]]:
    """One row per Gaussian filter (ekf, ukf, ckf, enkf): step and parts in microseconds, and the safety share."""
    from filter_zoo import estimators

    rows = []
    for kind in ("ekf", "ukf", "ckf", "enkf"):
        parts = split_steps(estimators.make(kind, model), recording, prior, steps)
        step = parts["step"]
        row: dict[str, Any] = {"filter": kind, "step_us": 1e6 * step.wall, "step_cpu_us": 1e6 * step.cpu}
        for part in PARTS:
            row[f"{part}_cpu_us"] = 1e6 * parts[part].cpu
        rows.append({**row, "safety_share_cpu": parts["safety"].cpu / step.cpu})
    return rows


def measure_cost_split(directory: str | Path, quick: bool = False) -> Path:
    """Measure the split (150 steps per filter, 10 with ``quick``) and store it in ``directory``; kept if present."""
    from filter_zoo.estimators import GaussianPrior, Model
    from filter_zoo.world.simulation import simulate

    path = Path(directory) / FILE_NAME
    if path.exists():
        return path
    steps = 10 if quick else 150
    recording = simulate(duration=20.0, seed=SPLIT_SEED, ray_caster="analytic")
    prior = GaussianPrior(recording.poses[0], np.diag([0.1, 0.1, 0.1]) ** 2)
    data = {"rows": split_rows(Model(), recording, prior, steps), "steps": steps, "machine": machine_info()}
    text = json.dumps(data, indent=2, default=str).encode()
    return atomic_write(path, lambda stream: stream.write(text))


def load_cost_split(directory: str | Path) -> dict[str, Any] | None:
    """The stored split, or ``None`` if the directory has none (or an unreadable one)."""
    path = Path(directory) / FILE_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("rows"), list) else None
