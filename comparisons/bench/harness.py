"""The bench's harness: sizes, the two-clock timer, shared inputs and the registry of benchmark cases.

A benchmark case is one function ``case(inputs: BenchInputs) -> dict`` with
keys ``title``, ``rows`` (list of flat dicts, one per printed row) and
``summary`` (flat dict of floats), registered with :func:`bench_case`; cases
run and print in registration order. Adding a benchmark is writing one such
function (and, if it has a target, one :class:`~filter_zoo.comparisons.bench.targets.Target`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from filter_zoo.comparisons.measures.clocks import Timing, elapsed, median, now
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.priors import GaussianPrior
from filter_zoo.world.recording import Recording
from filter_zoo.world.simulation import simulate

#: Root seed of every input the bench draws.
SEED = 2026
#: Initial belief of the tracking runs: the true start with this standard deviation (m, m, rad).
TRACKING_SPREAD = np.array([0.1, 0.1, 0.1])


# --------------------------------------------------------------------- sizes
def bench_sizes(quick: bool, repeats: int | None) -> dict[str, int | float]:
    """How much work each case does. ``--quick`` shrinks repeats, rays and durations, never the row labels."""
    sizes: dict[str, int | float] = (
        {
            "repeats": 3,
            "large_repeats": 1,
            "ray_poses": 2_000,
            "pf_steps": 5,
            "gaussian_steps": 10,
            "simulated_seconds": 2.0,
        }
        if quick
        else {
            "repeats": 15,
            "large_repeats": 5,
            "ray_poses": 20_000,
            "pf_steps": 40,
            "gaussian_steps": 150,
            "simulated_seconds": 20.0,
        }
    )
    if repeats is not None:
        if isinstance(repeats, bool) or int(repeats) != repeats or repeats < 1:
            raise ValueError(f"repeats must be a positive integer, got {repeats!r}")
        sizes["repeats"] = int(repeats)
        sizes["large_repeats"] = max(1, int(repeats) // 3)
        sizes["pf_steps"] = max(int(repeats), 2)
        sizes["gaussian_steps"] = max(int(repeats), 2)
    return sizes


# --------------------------------------------------------------------- timing
def clock_columns(timing: Timing, scale: float, wall: str, cpu: str) -> dict[str, float]:
    """``{wall: scale * timing.wall, cpu: scale * timing.cpu}``: a figure's two columns in a case's rows."""
    return {wall: scale * timing.wall, cpu: scale * timing.cpu}


def median_seconds(function: Callable[[], object], repeats: int, warmup: bool = True, budget: float = 2e-3) -> Timing:
    """Median time of one call of ``function`` (s) on both clocks.

    A first call, timed, sizes the batches: calls are timed ``number`` at a
    time so that a batch lasts about ``budget`` seconds (well above the
    clocks' resolution), and ``repeats`` batches are timed. With ``warmup`` the
    first call is discarded (compilation, caches, first allocations); without
    it, it is one of the samples and only ``repeats - 1`` more are taken (for
    calls too slow to repeat in ``--quick``).
    """
    start = now()
    function()
    once = elapsed(start, now())
    number = max(1, min(1000, int(budget / max(once.wall, 1e-7))))
    samples = [] if warmup else [once]
    calls = range(number)
    while len(samples) < repeats:
        start = now()
        for _ in calls:
            function()
        batch = elapsed(start, now())
        samples.append(Timing(batch.wall / number, batch.cpu / number))
    return median(samples)


def time_filter_steps(estimator: Any, recording: Recording, prior: Any, steps: int, warmup: int = 2) -> dict[str, Any]:
    """Median predict, update and step (predict + update) :class:`Timing` of ``estimator`` over ``recording``.

    Also returns ``"updates"``, the number of ``update`` calls made since reset.
    The estimator follows the recording's timeline (reset, first update, then
    predict/update per interval); the first ``warmup`` intervals are not timed.
    The recording is cycled if it is shorter than ``warmup + steps`` intervals
    (the belief then jumps back, which costs the same).
    """
    estimator.reset(prior, np.random.default_rng(SEED))
    estimator.update(recording.ranges[0])
    predicts, updates, totals = [], [], []
    for index in range(warmup + steps):
        k = index % recording.steps
        u, w = recording.odometry[k]
        start = now()
        estimator.predict(u, w, recording.dt)
        middle = now()
        estimator.update(recording.ranges[k + 1])
        end = now()
        if index >= warmup:
            predicts.append(elapsed(start, middle))
            updates.append(elapsed(middle, end))
            totals.append(elapsed(start, end))
    return {
        "predict": median(predicts),
        "update": median(updates),
        "step": median(totals),
        "updates": 1 + warmup + steps,
    }


# --------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class BenchInputs:
    """What every case may use: the sizes, the default model and one closed-loop tracking run.

    Attributes
    ----------
    sizes : dict
        See :func:`bench_sizes`.
    model : filter_zoo.estimators.models.model.Model
        The default arena's estimator model.
    recording : filter_zoo.world.recording.Recording
        A run on the analytic sensor (the inputs the filters are timed on).
    """

    sizes: dict[str, int | float]
    model: Model
    recording: Recording

    def prior(self) -> GaussianPrior:
        """The tracking belief: the true start with :data:`TRACKING_SPREAD`."""
        return GaussianPrior(self.recording.poses[0], np.diag(TRACKING_SPREAD**2))


def tracking_recording(seconds: float, seed: int = SEED) -> Recording:
    """A closed-loop run on the analytic sensor (the inputs the filters are timed on)."""
    return simulate(duration=seconds, seed=seed, ray_caster="analytic")


# --------------------------------------------------------------------- registry
#: Registered cases, in the order they run and print: name -> function.
CASES: dict[str, Callable[[BenchInputs], dict[str, Any]]] = {}
#: Cases ``--quick`` leaves out unless asked for by name (``--case``): their point is their size.
NOT_QUICK: set[str] = set()


def bench_case(
    name: str, quick: bool = True
) -> Callable[[Callable[[BenchInputs], dict[str, Any]]], Callable[[BenchInputs], dict[str, Any]]]:
    """Register ``function`` as the benchmark case ``name`` (a decorator); ``quick=False``: not in ``--quick``."""

    def register(function: Callable[[BenchInputs], dict[str, Any]]) -> Callable[[BenchInputs], dict[str, Any]]:
        if name in CASES:
            raise ValueError(f"benchmark case {name!r} is already registered")
        CASES[name] = function
        if not quick:
            NOT_QUICK.add(name)
        return function

    return register
