"""Success rates of the particle filters on the built-in scenarios, run exactly as ``filter-zoo run`` runs them.

Run ``r`` of root seed ``S`` is simulated from
:func:`~filter_zoo.comparisons.sweeps.workers.world_seed` and each filter gets its
:func:`~filter_zoo.comparisons.sweeps.workers.trial_task` stream, so these are the
recordings and results of ``filter-zoo run SCENARIO --estimators NAME --runs N
--seed S`` (random valid starts drawn by the scenario, PyBullet ray casts), and
"localised" is that command's ``success``: not ``lost`` in
:mod:`filter_zoo.comparisons.measures.metrics` (within 0.2 m over the last 10 % of the
run).

Seed sets (root seeds; runs ``0 .. n-1`` of each):

* 101, 102 (40 runs each) and 303 (120 runs): used to tune ``pf``'s
  wide-belief defaults (303 chose ``wide_ess=0.5`` over 0.3); never used for ``pf`` here.
* 606 (120 runs): the confirmation set; the slow tests and the README's rates.
* 505: the quick smoke tests.

Every slow test is sized with :func:`filter_zoo.estimators.power.required_runs`
(one-sided exact binomial test of H0 "rate >= claim" at alpha = 0.05, the
:func:`~filter_zoo.estimators.pytest_plugin.assert_success_rate` test) to have
power >= 0.8 against a true rate 10 points below the claim; the docstrings
give n, the critical count and the power. The quick tests are smoke tests:
too few runs to test a rate (each says its power), they catch a filter that
no longer localises at all. The two slow tests took 9 min 46 s wall together
on the shared 2-core machine (120 PyBullet recordings, each filter once on
each) and reproduce the ``filter-zoo run`` figures run for run.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from amcl_configs import AMCL_AS_WRITTEN

from filter_zoo.comparisons.scenarios import get_scenario
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
from filter_zoo.comparisons.sweeps.workers import trial_task, world_seed
from filter_zoo.estimators.power import binomial_power, critical_count, required_runs
from filter_zoo.estimators.pytest_plugin import assert_success_rate
from filter_zoo.world.recording import Recording

CONFIRMATION_SEED = 606
#: amcl in the configuration its global-localisation claim was made for (see the slow test).
AMCL_FORMER = "amcl:" + ":".join(f"{key}={value}" for key, value in AMCL_AS_WRITTEN.items())
SMOKE_SEED = 505
ALPHA = 0.05


@functools.cache
def _recording(scenario: str, root_seed: int, run: int) -> Recording:
    built_in = get_scenario(scenario)
    return built_in.simulate(world_seed(root_seed, built_in.recordings_key, run))


def localised(spec: str, scenario: str, root_seed: int, runs: int) -> np.ndarray:
    """One flag per run ``0 .. runs-1``: whether ``spec`` ends localised, as ``filter-zoo run`` judges it."""
    built_in = get_scenario(scenario)
    config = EstimatorConfig.parse(spec)
    flags = []
    for run in range(runs):
        result = trial_task(built_in, config, _recording(scenario, root_seed, run), run, root_seed)
        assert result.ok, result.error
        flags.append(not result.metrics().lost)
    return np.array(flags)


def _report(label: str, flags: np.ndarray) -> None:
    print(f"{label}: {int(flags.sum())}/{flags.size} = {flags.mean():.0%} localised")


def _sized(claim: float, runs: int) -> None:
    """The run count is at least the power calculation's, and so has power >= 0.8 at claim - 0.1."""
    assert runs >= required_runs(claim, 0.1, ALPHA, 0.8).runs
    assert binomial_power(runs, claim, claim - 0.1, ALPHA) >= 0.8


# ---------------------------------------------------------------- quick smoke tests
def test_kidnapped_recording_really_teleports():
    recording = _recording("kidnapped", SMOKE_SEED, 0)
    step = recording.kidnap_step
    assert step == int(round(get_scenario("kidnapped").kidnap_time / recording.dt)) - 1
    jump = np.hypot(*(recording.poses[step + 1, :2] - recording.poses[step, :2]))
    assert jump > 0.1  # far more than one control step's 2 cm


def test_smoke_pf_and_amcl_localise_globally():
    """Smoke test: ``pf`` and ``amcl`` on 4 runs of ``global`` (seed 505) each localise in at least 2.

    Not a rate test: failing needs 1 or fewer of 4, which a filter at 70 %
    does with probability 0.08 (and at 90 %, 0.004); it catches a filter that
    no longer localises at all.
    """
    for spec in ("pf", "amcl"):
        flags = localised(spec, "global", SMOKE_SEED, 4)
        _report(f"{spec} global (smoke)", flags)
        assert flags.sum() >= 2, flags


def test_smoke_pf_tracks_from_a_known_start():
    """Smoke test: ``pf`` on 3 runs of ``tracking`` (prior 0.1 m / 0.1 rad, seed 505) ends localised in all 3."""
    flags = localised("pf", "tracking", SMOKE_SEED, 3)
    assert flags.all(), flags


def test_smoke_pf_seed_runs_with_the_true_heading_on_global():
    """Smoke test: pf-seed's default (true heading) run of ``global`` gets the heading every step and stays finite."""
    built_in = get_scenario("global")
    result = trial_task(built_in, EstimatorConfig("pf-seed"), _recording("global", SMOKE_SEED, 0), 0, SMOKE_SEED)
    assert result.ok, result.error
    assert np.isfinite(result.means).all()
    assert "missing_truth_headings" not in result.diagnostics


# ---------------------------------------------------------------- slow rate tests
@pytest.mark.slow
@pytest.mark.parametrize(
    ("spec", "claim", "critical"), [("pf", 0.9, 101), (AMCL_FORMER, 0.95, 109)], ids=["pf", "amcl"]
)
def test_localises_globally_at_its_claimed_rate(spec: str, claim: float, critical: int) -> None:
    """``pf`` (``amcl``) ends localised in >= 90 % (95 %) of ``global`` runs: 120 runs of the confirmation set (seed 606).

    The claim for amcl was made for its former defaults, spelled out here
    (:data:`amcl_configs.AMCL_AS_WRITTEN`: recovery on); with nav2's defaults,
    recovery off, the README gives its measured rate instead.

    One-sided exact binomial test of H0 "rate >= claim", alpha = 0.05: fails
    at ``critical`` successes or fewer, 101 for ``pf`` and 109 for ``amcl``;
    power 0.90 against a true rate of 0.8 for ``pf`` (``required_runs(0.9,
    0.1)`` asks for 78 runs) and 0.98 against 0.85 for ``amcl``
    (``required_runs(0.95, 0.1)`` asks for 52 runs).
    """
    runs = 120
    _sized(claim, runs)
    assert critical_count(runs, claim, ALPHA) == critical
    flags = localised(spec, "global", CONFIRMATION_SEED, runs)
    _report(f"{spec} global", flags)
    assert_success_rate(flags, at_least=claim, alpha=ALPHA)
