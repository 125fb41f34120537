"""The default report's registered claims decided on three seeds nobody tuned on: never one way here and the other there.

A claim's verdict may be undecided on one seed and decided on another (the
runs of a seed may or may not be enough); it must never be "agrees" on one
and "contradicts" on another. With every test at level
alpha / (tests x looks), the chance that some claim is decided the wrong way
on one of the three seeds is at most 3 alpha = 0.15 if every claim were on
its boundary, and far less for the effects the default report measures.
This runs the claims' part of the default report's sweep (its scenarios and
estimators, timing passes included) three times: about a quarter of an hour
on two cores.
"""

from __future__ import annotations

import pytest

from filter_zoo.comparisons.judging import report_sweep
from filter_zoo.comparisons.judging.findings import findings
from filter_zoo.comparisons.store import ResultsStore
from filter_zoo.comparisons.sweeps.executors import make_executor
from filter_zoo.comparisons.sweeps.plan import FRONTIER_COUNTS, TWIN_ESTIMATORS
from filter_zoo.comparisons.sweeps.trials import split_estimators
from filter_zoo.reports.cli.arguments import chosen_scenarios
from filter_zoo.reports.cli.sweep_commands import run_passes

#: Seeds none of the claims' estimators or settings was tuned on.
SEEDS = (101, 7777, 31337)
CLAIM_SCENARIOS = ("tracking", "global", "heavy-tailed", "wide-belief")
CLAIM_ESTIMATORS = "pf-seed,pf,ekf,ekf:truncate=False"


def _passes():
    frontier = ",".join(f"pf:particle_count={count}" for count in FRONTIER_COUNTS)
    return [
        (chosen_scenarios(CLAIM_SCENARIOS, None), split_estimators(CLAIM_ESTIMATORS)),
        (chosen_scenarios(("tracking",), None), split_estimators(frontier)),
        (chosen_scenarios(("gaussian-twin",), None), split_estimators(",".join(TWIN_ESTIMATORS))),
    ]


def _verdicts(seed: int, results) -> dict[str, str]:
    passes = _passes()
    executor, close = make_executor(2)
    try:
        report_sweep.run_report_sweep(
            passes,
            seed,
            results,
            run_table=lambda runs: run_passes(passes, runs, seed, results, workers=2),
            executor=executor,
        )
    finally:
        close()
    return {f.key: f.verdict for f in findings(ResultsStore(results).summary(), report_sweep.load_design(results))}


@pytest.mark.slow
def test_no_claim_is_decided_in_opposite_directions_on_three_new_seeds(tmp_path) -> None:
    by_seed = {seed: _verdicts(seed, tmp_path / str(seed)) for seed in SEEDS}
    for key in by_seed[SEEDS[0]]:
        words = {seed: verdicts[key] for seed, verdicts in by_seed.items()}
        assert not {"agrees", "contradicts"} <= set(words.values()), f"{key}: {words}"
