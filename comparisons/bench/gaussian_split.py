"""Where a Gaussian filter's step goes: filterpy's algebra, the motion noise, the measurement model, the rest.

Each part is timed from inside one estimator's step by wrapping, on that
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
from collections.abc import Callable
from typing import Any

import numpy as np

from filter_zoo.comparisons.bench.harness import SEED, BenchInputs, Timing, elapsed, median, now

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


def split_steps(estimator: Any, inputs: BenchInputs, steps: int, warmup: int = 2) -> dict[str, Timing]:
    """Median time per step (predict + update) of each of :data:`PARTS` and of the whole step.

    ``estimator`` is a :class:`~filter_zoo.estimators.gaussian.base.GaussianEstimator`
    (its ``filter`` and ``measurement`` exist from reset on).

    ``safety`` is, step by step, the step's time minus the other parts'; each
    part's median is taken over the steps, so the parts add up to the step
    only roughly (a median of sums is not a sum of medians).
    """
    recording = inputs.recording
    estimator.reset(inputs.prior(), np.random.default_rng(SEED))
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
