"""The ``timing_pass`` case of ``filter-zoo bench``: what the report's timing pass costs, and how it repeats.

The report takes every cost it decides on from the timing pass
(:func:`~filter_zoo.comparisons.sweeps.timing.timing_pass`: the estimators
replayed interleaved in one process, after a warm-up, on one thread). This
case runs that pass **twice in a row on the same recordings** (``tracking``
runs on the analytic sensor) for the cost claim's pair, ``ekf`` and
``pf[particle_count=200]``, and prints per pass each estimator's median step
CPU (``baseline_step_us``, ``other_step_us``) and the pair's ratio with its
interval, then:

* **run-to-run spread**: the second pass's ratio over the first's (1 if the
  pass gave the same answer twice), and whether each pass's ratio lies in the
  other's interval;
* **overhead**: the pass's mean wall time over that of a bare replay of the
  same work (each estimator built, reset and replayed over each recording the
  same number of times, no warm-up, no interleaving, no per-replay clock; run
  after the passes, so nothing is compiled in it), as a ratio of wall times
  and of process CPU times (1.3 is a 30 % overhead; on a loaded machine read
  the CPU ratio).

Nothing is asserted: the figures are printed for the README, as every bench case's.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from filter_zoo.comparisons.bench.harness import SEED, BenchInputs, bench_case, elapsed, now
from filter_zoo.comparisons.scenarios import SCENARIOS
from filter_zoo.comparisons.sweeps.timing import TimingPass, timing_pass
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, replay_calls
from filter_zoo.comparisons.sweeps.workers import estimator_seed, world_seed

#: The pair the report's cost claim compares (baseline first).
PAIR = ("ekf", "pf:particle_count=200")
#: Recordings and repeats per pass, full and ``--quick``: at least 6 replays, the fewest whose exact 95 %
#: ratio interval is finite (the signed-rank interval of 5 pairs is the whole line).
PASS_SIZES = {"full": (6, 2), "quick": (3, 2)}


def _bare_replays(scenario: Any, configs: list[EstimatorConfig], recordings: dict[int, Any], repeats: int) -> None:
    """The pass's replays without its machinery: build, reset and replay each, in plain order."""
    model = scenario.model()
    for run, recording in recordings.items():
        prior = scenario.prior(recording)
        for config in configs:
            for _ in range(repeats):
                instance = config.build(model)
                instance.reset(prior, np.random.default_rng(estimator_seed(SEED, scenario.name, run, config.label)))
                for _, _, function, args, kwargs in replay_calls(instance, recording):
                    function(*args, **kwargs)


@bench_case("timing_pass")
def timing_pass_case(inputs: BenchInputs) -> dict[str, Any]:
    """Two timing passes on the same recordings: costs, the pair's ratio and its spread, and the pass's overhead."""
    quick = inputs.sizes["repeats"] < 15
    count, repeats = PASS_SIZES["quick" if quick else "full"]
    scenario = dataclasses.replace(
        SCENARIOS["tracking"].with_duration(float(inputs.sizes["simulated_seconds"])), ray_caster="analytic"
    )
    recordings = {run: scenario.simulate(world_seed(SEED, scenario.recordings_key, run)) for run in range(count)}
    configs = [EstimatorConfig.parse(spec) for spec in PAIR]
    baseline, other = (config.label for config in configs)
    passes: list[TimingPass] = []
    clocks = []
    for _ in range(2):
        start = now()
        passes.append(timing_pass(scenario, configs, recordings, SEED, repeats=repeats))
        clocks.append(elapsed(start, now()))
    start = now()
    _bare_replays(scenario, configs, recordings, repeats)
    bare = elapsed(start, now())
    walls = [clock.wall for clock in clocks]
    rows: list[dict[str, Any]] = []
    ratios = []
    for index, result in enumerate(passes, start=1):
        ratio = result.ratio(baseline, other)
        ratios.append(ratio)
        rows.append(
            {
                "pass": index,
                "replays": len(result.runs) * result.repeats,
                "baseline_step_us": 1e6 * result.cost(baseline)[0],
                "other_step_us": 1e6 * result.cost(other)[0],
                "ratio": math.exp(ratio.estimate),
                "ratio_low": math.exp(ratio.low),
                "ratio_high": math.exp(ratio.high),
                "wall_s": walls[index - 1],
            }
        )
    first, second = ratios
    summary = {
        "second_over_first_ratio": math.exp(second.estimate - first.estimate),
        "first_in_second_interval": float(second.low <= first.estimate <= second.high),
        "second_in_first_interval": float(first.low <= second.estimate <= first.high),
        "bare_replay_wall_s": bare.wall,
        # Ratios, not ratio - 1: the pass's warm-up and clocks make them > 1, but a loaded machine may not
        # (the CPU clock, which waiting for a core does not advance, is the one to read there).
        "pass_wall_over_bare_replay": float(np.mean(walls)) / bare.wall,
        "pass_cpu_over_bare_replay": float(np.mean([clock.cpu for clock in clocks])) / bare.cpu,
    }
    return {
        "title": f"Timing pass: two passes on the same {count} tracking recordings (other {other} over baseline {baseline})",
        "rows": rows,
        "summary": summary,
    }
