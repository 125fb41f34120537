"""The Cramer-Rao bound says where it is not one, and where it says it is, no estimator beats it.

A scenario built so that the regularity conditions hold (a 20 m arena with no
cylinder, a 30 m range so that no beam is censored, the robot on a 1 m circle
about its centre, so that the free space is 8 m away, and a tight prior) has no
reasons; the built-in arena's cylinder, its walls, a uniform prior, a kidnap and
the beam mixture each give theirs. The slow test runs the EKF and the particle
filter on the clean scenario and checks, one-sided, that neither beats the
bound beyond Monte Carlo error.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from filter_zoo.comparisons.measures import bound, regularity
from filter_zoo.comparisons.scenarios import SCENARIOS, Scenario, StartDistribution
from filter_zoo.comparisons.scenarios.model import PriorSpec
from filter_zoo.comparisons.store.files import read_bound, write_bound
from filter_zoo.comparisons.store.tables import aggregate_table
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, run_trial
from filter_zoo.estimators.priors import GaussianPrior, UniformPrior
from filter_zoo.world.controllers import Constant
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.sensors.noise import BeamMixtureNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder


def clean_scenario(duration: float = 20.0) -> Scenario:
    """Regular by construction: no cylinder, walls 8 m beyond the belief, no beam near its 30 m range."""
    return Scenario(
        name="clean",
        arena=Arena(half_size=10.0, cylinders=()),
        rangefinder=Rangefinder(max_range=30.0),
        controller=Constant(u=0.2, w=0.2),
        duration=duration,
        start=StartDistribution("fixed", (0.0, -1.0, 0.3)),
        prior_spec=PriorSpec("gaussian", (0.02, 0.02, 0.02)),
        ray_caster="analytic",
    )


def _bound(scenario: Scenario, seeds: range) -> bound.Bound:
    recordings = [scenario.simulate(seed=seed) for seed in seeds]
    return bound.scenario_bound(recordings, [scenario.prior(recording) for recording in recordings])


def test_the_clean_scenario_is_regular_and_the_built_in_arena_is_not() -> None:
    clean = _bound(clean_scenario(10.0), range(2))
    assert clean.reasons == () and clean.is_bound and clean.kind == "bound"
    tracking = dataclasses.replace(SCENARIOS["tracking"].with_duration(10.0), ray_caster="analytic")
    flagged = _bound(tracking, range(2))
    assert flagged.kind == "reference"
    assert any("range jumps" in reason for reason in flagged.reasons), flagged.reasons


def test_each_reason_is_found_where_it_holds() -> None:
    scenario = clean_scenario(3.0)
    recording = scenario.simulate(seed=1)
    prior = scenario.prior(recording)
    inverse = bound.inverse_information(recording, prior)
    assert regularity.trajectory_regularity(recording, prior, inverse).reasons() == ()
    # The same steps with a belief a thousand times wider (3 sigma: tens of metres) reach the walls 8 m away.
    wide = regularity.trajectory_regularity(recording, prior, inverse * 1e6)
    assert wide.constrained_steps == wide.steps and "free-space constraint" in wide.reasons()[0]
    caveats = regularity.static_caveats(recording, UniformPrior())
    assert len(caveats) == 1 and "uniform" in caveats[0]
    mixture = dataclasses.replace(
        recording, rangefinder=Rangefinder(noise=BeamMixtureNoise(max_range=30.0), max_range=30.0)
    )
    assert "beam-mixture" in regularity.static_caveats(mixture, prior)[0]
    kidnapped = dataclasses.replace(recording, kidnap_step=10)
    assert "kidnapped" in regularity.static_caveats(kidnapped, prior)[0]


def test_a_silhouette_is_a_jump_and_an_inner_corner_a_kink() -> None:
    arena = Arena()  # cylinder of radius 0.3 m at (0.5, 0.6)
    angles = np.array([0.0])
    # A beam along y = 0.3 from x = -1.5 grazes the cylinder's lower edge at x = 0.5: 1 cm up it hits the cylinder.
    below, above = np.array([[-1.5, 0.29, 0.0]]), np.array([[-1.5, 0.31, 0.0]])
    assert regularity._jumps(arena, angles, below, above, np.array([0]))[0]
    # Sweeping a beam across the top-right inner corner (2, 2) changes the wall it hits but not its range's continuity.
    left, right = np.array([[0.0, 0.0, math.pi / 4 - 0.01]]), np.array([[0.0, 0.0, math.pi / 4 + 0.01]])
    assert arena.cast(left, angles, math.inf)[0, 0] == pytest.approx(
        arena.cast(right, angles, math.inf)[0, 0], rel=0.03
    )
    assert not regularity._jumps(arena, angles, left, right, np.array([0]))[0]


def test_a_bound_file_keeps_its_reasons(tmp_path) -> None:
    times, covariance = np.arange(3.0), np.tile(np.eye(3), (3, 1, 1))
    for reasons in ((), ("a reason", "another")):
        path = write_bound(tmp_path / "bound.npz", bound.Bound(times, covariance, 2, reasons))
        assert read_bound(path).reasons == reasons
    # A file written before the check has no reasons stored: it is not called a bound.
    np.savez(tmp_path / "old.npz", times=times, covariance=covariance, runs=np.array(2))
    old = read_bound(tmp_path / "old.npz")
    assert old.reasons == (bound.UNCHECKED,) and old.kind == "reference"


def test_a_bound_beaten_beyond_monte_carlo_error_is_reported_as_a_reference() -> None:
    rows = []
    for estimator, ratios in (("good", [1.05, 1.1, 0.98, 1.02]), ("lucky", [0.8, 0.82, 0.79, 0.81])):
        for run, ratio in enumerate(ratios):
            rows.append(
                {
                    "scenario": "s",
                    "estimator": estimator,
                    "run": run,
                    "status": "ok",
                    "lost": False,
                    "position_rmse": ratio,
                    "rmse_to_bound": ratio,
                    "bound_position_rms": 1.0,
                    "ratio_basis": "whole run",
                    "bound_kind": "bound",
                    "bound_reasons": "",
                }
            )
    table = aggregate_table(pd.DataFrame(rows), 0.95)
    assert (table["bound_kind"] == "reference").all()
    assert table["bound_reasons"].iloc[0].startswith("lucky beats it beyond Monte Carlo error")
    honest = aggregate_table(pd.DataFrame([row for row in rows if row["estimator"] == "good"]), 0.95)
    assert (honest["bound_kind"] == "bound").all() and (honest["bound_reasons"] == "").all()


#: Runs of the slow test, and the one-sided level at which an estimator "beats the bound".
RUNS = 40
ALPHA = 0.01


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ekf", "pf"])
def test_no_estimator_beats_the_bound_where_it_holds(name: str) -> None:
    """One-sided t-test on the per-run mean squared position error over the bound's, ``H0: mean >= 1``.

    Fails when the mean ratio is below ``1 - t_{0.99, 39} s / sqrt(40)``: an estimator beating the bound beyond
    Monte Carlo error (probability 0.01 for one at the bound). Power: the per-run ratio's standard deviation on
    this scenario is about 0.4 (measured on seeds 1000-1029 for ekf and pf, 0.32-0.42), so a bound 20 % above
    what is achievable (a true mean ratio of 0.8, an RMSE ratio of 0.89) is caught with probability
    ``Phi(0.2 sqrt(40) / 0.4 - 2.43) = 0.78``.
    """
    scenario = clean_scenario()
    recordings = [scenario.simulate(seed=2000 + run) for run in range(RUNS)]
    priors = [scenario.prior(recording) for recording in recordings]
    assert all(isinstance(prior, GaussianPrior) for prior in priors)
    result = bound.scenario_bound(recordings, priors)
    assert result.is_bound, result.reasons
    bound_mse = float(np.mean(result.position**2))
    config = EstimatorConfig(name)
    ratios = np.array(
        [
            np.mean(run_trial(scenario, config, recording, seed=run).position_errors ** 2) / bound_mse
            for run, recording in enumerate(recordings)
        ]
    )
    mean, spread = float(ratios.mean()), float(ratios.std(ddof=1))
    threshold = 1.0 - stats.t.ppf(1 - ALPHA, RUNS - 1) * spread / math.sqrt(RUNS)
    assert mean >= threshold, f"{name} beats the bound: mean ratio {mean:.3f} < {threshold:.3f} (sd {spread:.3f})"
    # Not vacuous: the estimators are near the bound here (within 30 %), so it is tight enough to be beaten.
    assert mean < 1.3
