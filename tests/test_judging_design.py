"""The design's statistical properties, by simulation: selection kept apart from testing, the interaction test's size and power.

Each simulation is seeded; rejection rates are compared with their target
using the binomial standard error of the simulated rate.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from filter_zoo.comparisons.judging import claims as registry
from filter_zoo.comparisons.judging.rank_tests import shift_interval
from filter_zoo.comparisons.judging.verdicts import judge

ALPHA = 0.05


def _chosen_beats_the_other_family(rmse: np.ndarray, select: np.ndarray, test: np.ndarray) -> bool:
    """Pick the best of one family (columns 1-4) on the ``select`` runs; does it beat column 0 on ``test``?"""
    best = 1 + int(np.argmin(rmse[select, 1:].mean(axis=0)))
    effects = np.log(rmse[test, best] / rmse[test, 0])
    return shift_interval(effects, confidence=1 - ALPHA).rejects


def test_choosing_on_one_half_and_testing_on_the_other_keeps_the_false_verdict_rate_at_alpha() -> None:
    # One estimator against the best of a family of four, all five equally accurate (the null): any verdict
    # is false. Choosing the family's best on the runs the test then uses inflates the rate (the issue's
    # data-chosen pairs); choosing on the even runs and testing on the odd ones (the estimator-to-trust
    # rule's split) keeps it at most the test's level.
    rng = np.random.default_rng(20261222)
    simulations, runs = 2000, 20
    held_out = reused = 0
    for _ in range(simulations):
        difficulty = rng.lognormal(-4.5, 0.3, size=(runs, 1))
        rmse = difficulty * np.exp(rng.normal(0.0, 0.15, size=(runs, 5)))
        even, odd = np.arange(0, runs, 2), np.arange(1, runs, 2)
        held_out += _chosen_beats_the_other_family(rmse, even, odd)
        reused += _chosen_beats_the_other_family(rmse, np.arange(runs), np.arange(runs))
    two_se = 2 * math.sqrt(ALPHA * (1 - ALPHA) / simulations)
    assert held_out / simulations <= ALPHA + two_se
    assert reused / simulations > ALPHA + two_se  # the winner's curse the split avoids


def _interaction_table(rng: np.random.Generator, runs: int, interaction: float, spread: float) -> pd.DataFrame:
    """Per run: Kalman and particle RMSE under heavy-tailed noise and on the Gaussian twin (same runs)."""
    rows = []
    difficulty = rng.lognormal(-4.5, 0.3, size=runs)
    advantage = math.log(0.85)  # the particle filter's general advantage, in both noises
    for scenario, extra in (("heavy-tailed", interaction), ("gaussian-twin", 0.0)):
        kalman = difficulty * np.exp(rng.normal(0.0, spread / 2, runs))
        particle = kalman * np.exp(advantage + extra + rng.normal(0.0, spread / 2, runs))
        for label, values in (("ekf", kalman), ("pf", particle)):
            rows += [
                {"scenario": scenario, "estimator": label, "run": run, "status": "ok", "position_rmse": value}
                for run, value in enumerate(values)
            ]
    return pd.DataFrame(rows)


@pytest.mark.slow
def test_the_interaction_test_has_power_at_its_planning_effect_and_size_under_relabelled_noise() -> None:
    reading = next(r for r in registry.readings() if r.key == "non-gaussian/best-practice")
    planned = registry.planned_runs(reading)
    rng = np.random.default_rng(29)
    claim, tests = reading.claim, registry.family_size()
    # Power: the planning effect (the ratio falls by 10 % under the heavy-tailed noise) with the planning
    # spread of the per-run interaction, at the report's level, with the runs planned for it.
    simulations = 300
    agrees = sum(
        judge(
            _interaction_table(rng, planned, reading.planning.effect, reading.planning.spread),
            [claim],
            looks=2,
            tests=tests,
        )[0].verdict
        == "agrees"
        for _ in range(simulations)
    )
    assert agrees / simulations >= 0.8 - 2 * math.sqrt(0.8 * 0.2 / simulations)
    # Size: with no interaction, swapping the noise labels of each run at random leaves the effect's
    # distribution unchanged; the test (at level 0.05 here, to resolve its size) rejects at most that often.
    simulations, rejections = 2000, 0
    for _ in range(simulations):
        table = _interaction_table(rng, 20, 0.0, reading.planning.spread)
        swap = rng.random(20) < 0.5
        scenario = table["scenario"].to_numpy().copy()
        flip = swap[table["run"].to_numpy()]
        scenario[flip] = np.where(scenario[flip] == "heavy-tailed", "gaussian-twin", "heavy-tailed")
        table["scenario"] = scenario
        rejections += judge(table, [claim], alpha=ALPHA, tests=1)[0].verdict != "undecided"
    assert rejections / simulations <= ALPHA + 2 * math.sqrt(ALPHA * (1 - ALPHA) / simulations)
