"""What ``filter-zoo report`` runs when it is not given a results directory: the default (or quick) sweep.

The scenarios, estimators, particle counts of the cost-accuracy frontier and
run counts, and :func:`sweep_plan`, which turns the ``report`` options into
the passes of one sweep.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from filter_zoo import estimators

#: Output directory of ``filter-zoo report`` (not ``reports/``, the package's name).
DEFAULT_OUT = "filter-zoo-report"
#: Root seed of the default sweep.
DEFAULT_SEED = 2026
#: Scenarios of the default sweep: every part (i) question needs one of them.
DEFAULT_SCENARIOS = ("tracking", "global", "kidnapped", "heavy-tailed", "near-cylinder", "wide-belief")
#: Estimators of the default sweep (``ekf:truncate=False`` answers the truncation question): the particle
#: filters (``rpf`` regularised), the EKF and its iterated and invariant forms, the sigma-point and ensemble filters.
DEFAULT_ESTIMATORS = (
    "pf-seed",
    "pf",
    "rpf",
    "amcl",
    "ekf",
    "ekf:truncate=False",
    "iekf",
    "inekf",
    "ukf",
    "ckf",
    "enkf",
)
#: The estimators whose belief holds several modes by construction (a grid, a Gaussian sum), run where
#: multimodality matters: a uniform prior and a kidnap. Elsewhere the Gaussian sum is the EKF and the grid's
#: window costs three times a pf step for the EKF's question.
MULTIMODAL_SCENARIOS = ("global", "kidnapped")
MULTIMODAL_ESTIMATORS = ("grid", "gsf")
#: Extra particle counts run on :data:`FRONTIER_SCENARIO` only, for the cost-accuracy frontier
#: (``pf``'s default of 2000 particles is in the main pass). 200-2000 were measured to bracket the Kalman
#: filters' accuracy on ``tracking``; 50 extends the frontier below, where a faster particle filter may
#: already match them.
FRONTIER_COUNTS = (50, 200, 500, 1000)
FRONTIER_SCENARIO = "tracking"
#: The control of the non-Gaussian claim: the heavy-tailed runs with Gaussian noise of equal variance,
#: with the estimators its registered readings compare.
TWIN_SCENARIO = "gaussian-twin"
TWIN_BASE = "heavy-tailed"
TWIN_ESTIMATORS = ("pf-seed", "pf", "ekf")
#: A world of the user's kind in the default report: the generated office grid (map_server format,
#: 360-beam lidar, likelihood field), with the estimators a ROS user would compare there.
WORLD_SCENARIO = "office"
WORLD_ESTIMATORS = ("amcl", "ekf")
#: The real-data case of the default report: the shipped ACES log (comparisons/scenarios/logs.py), with the
#: estimators an amcl user would compare there.
REAL_DATA_SCENARIO = "aces"
REAL_DATA_ESTIMATORS = ("amcl", "pf", "ekf", "ukf")
#: Runs per scenario with ``--runs`` unset in a plan (the report's designed sweep sets its own table runs).
DEFAULT_RUNS = 5
#: The smoke-sized ``--quick`` sweep: 10 s scenarios, 2 runs.
QUICK_SCENARIOS = ("tracking", "global", "heavy-tailed")
QUICK_ESTIMATORS = ("pf-seed", "pf:particle_count=300", "ekf", "ekf:truncate=False")
QUICK_FRONTIER_COUNTS = (100,)
QUICK_RUNS = 2
QUICK_DURATION = 10.0


class SweepPlan:
    """What ``filter-zoo report`` runs: one or more ``(scenarios, estimator specs)`` passes into one store.

    Attributes
    ----------
    passes : list of (tuple of str, str)
        Scenario names and a comma-separated estimator list per pass.
    runs : int
    duration : float or None
        Scenario duration override (``--quick`` only).
    """

    def __init__(self, passes: list[tuple[tuple[str, ...], str]], runs: int, duration: float | None) -> None:
        self.passes = passes
        self.runs = runs
        self.duration = duration


def available_estimators(specs: Sequence[str]) -> list[str]:
    """The specs whose estimator class can be imported (a built-in still being written is left out)."""
    chosen = []
    for spec in specs:
        try:
            estimators.load(spec.split(":", 1)[0])
        except (ImportError, ValueError):
            print(f"filter-zoo: estimator {spec.split(':', 1)[0]!r} is not available; leaving it out", file=sys.stderr)
            continue
        chosen.append(spec)
    return chosen


def sweep_plan(scenarios: str | None, estimators_text: str | None, runs: int | None, quick: bool) -> SweepPlan:
    """The passes of the sweep for the given ``--scenarios``, ``--estimators``, ``--runs`` and ``--quick``.

    Without ``--estimators`` the default (or quick) estimator set runs on every
    scenario, plus (not with ``--quick``) :data:`MULTIMODAL_ESTIMATORS` on those
    of :data:`MULTIMODAL_SCENARIOS` among them, particle filters at
    :data:`FRONTIER_COUNTS` particles on the
    frontier scenario when it is among the scenarios, the non-Gaussian claim's
    control :data:`TWIN_SCENARIO` beside :data:`TWIN_BASE`, and (the default
    report only) :data:`WORLD_ESTIMATORS` on :data:`WORLD_SCENARIO` and
    :data:`REAL_DATA_ESTIMATORS` on :data:`REAL_DATA_SCENARIO`. With
    ``--estimators`` exactly those run, everywhere.
    """
    names = (
        tuple(name.strip() for name in scenarios.split(","))
        if scenarios
        else (QUICK_SCENARIOS if quick else DEFAULT_SCENARIOS)
    )
    if any(not name for name in names):
        raise ValueError(f"--scenarios has an empty name: {scenarios!r}")
    runs = runs or (QUICK_RUNS if quick else DEFAULT_RUNS)
    duration = QUICK_DURATION if quick else None
    if estimators_text:
        return SweepPlan([(names, estimators_text)], runs, duration)
    passes = [(names, ",".join(available_estimators(QUICK_ESTIMATORS if quick else DEFAULT_ESTIMATORS)))]
    multimodal = tuple(name for name in MULTIMODAL_SCENARIOS if name in names)
    if multimodal and not quick:
        passes.append((multimodal, ",".join(available_estimators(MULTIMODAL_ESTIMATORS))))
    frontier = QUICK_FRONTIER_COUNTS if quick else FRONTIER_COUNTS
    if FRONTIER_SCENARIO in names and frontier:
        passes.append(((FRONTIER_SCENARIO,), ",".join(f"pf:particle_count={count}" for count in frontier)))
    if TWIN_BASE in names and TWIN_SCENARIO not in names and not quick:
        passes.append(((TWIN_SCENARIO,), ",".join(available_estimators(TWIN_ESTIMATORS))))
    if not scenarios and not quick:
        passes.append(((WORLD_SCENARIO,), ",".join(available_estimators(WORLD_ESTIMATORS))))
        passes.append(((REAL_DATA_SCENARIO,), ",".join(available_estimators(REAL_DATA_ESTIMATORS))))
    return SweepPlan(passes, runs, duration)
