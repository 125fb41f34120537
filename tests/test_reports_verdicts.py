"""The registered claims and the estimator to trust, on constructed trial tables with known answers.

Each table has 20 paired runs of every estimator with 5 % log-normal
run-to-run noise. With 20 pairs all of one sign the exact signed-rank
p-value is 2 / 2^20 ~ 2e-6, far below the report's per-test level
(0.05 / (14 tests x 2 looks) = 0.0018), so the effects built in below (RMSE
factors of 1.6 or more, 100-point differences in success) are decided with
probability 1, and equal estimators (the same values up to independent noise)
stay inside any equivalence margin of 10 %.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from filter_zoo.comparisons.judging import claims as registry
from filter_zoo.comparisons.judging.findings import cost_verdict, findings
from filter_zoo.comparisons.judging.rank_tests import shift_interval
from filter_zoo.comparisons.judging.trust import trusted
from filter_zoo.comparisons.judging.verdicts import judge
from filter_zoo.comparisons.store.catalogue import catalogue, spec_params

RUNS = 20
FAMILY = {"ekf": "gaussian", "ekf[truncate=False]": "gaussian", "gsf": "gaussian"}


def _rows(scenario, label, rng, *, rmse, cost=1e-3, lost=False, runs=RUNS):
    noise = np.exp(rng.normal(0.0, 0.05, runs))
    for run in range(runs):
        yield {
            "scenario": scenario,
            "estimator": label,
            "estimator_name": label.split("[")[0],
            "estimator_family": FAMILY.get(label, "particle"),
            "run": run,
            "status": "ok",
            "lost": bool(lost[run] if isinstance(lost, np.ndarray) else lost),
            "position_rmse": rmse * noise[run],
            "step_cpu_mean": cost * np.exp(rng.normal(0.0, 0.02)),
        }


def _table(*, kalman_rmse=0.02, seed=0):
    """Every registered reading's scenario; the arguments set the answers."""
    rng = np.random.default_rng(seed)
    rows = []
    rows += _rows("tracking", "ekf", rng, rmse=kalman_rmse)
    rows += _rows("tracking", "pf", rng, rmse=0.01)
    rows += _rows("tracking", "pf-seed", rng, rmse=0.05)
    rows += _rows("wide-belief", "ekf", rng, rmse=0.03)
    rows += _rows("wide-belief", "ekf[truncate=False]", rng, rmse=0.08)
    rows += _rows("wide-belief", "pf", rng, rmse=0.03)
    rows += _rows("wide-belief", "pf-seed", rng, rmse=0.10)
    # The particle filter gains 30 % on the Kalman filter from the noise's shape alone; pf-seed gains nothing.
    for scenario, gain in (("heavy-tailed", 0.7), ("gaussian-twin", 1.0)):
        rows += _rows(scenario, "ekf", rng, rmse=0.05)
        rows += _rows(scenario, "pf", rng, rmse=0.04 * gain)
        rows += _rows(scenario, "pf-seed", rng, rmse=0.08)
    rows += _rows("global", "ekf", rng, rmse=1.0, lost=True)
    rows += _rows("global", "pf", rng, rmse=0.1, lost=False)
    rows += _rows("global", "pf-seed", rng, rmse=0.1, lost=False)
    rows += _rows("global", "gsf", rng, rmse=0.1, lost=False)
    return pd.DataFrame(rows)


def _verdicts(table) -> dict[str, str]:
    return {finding.key: finding.verdict for finding in findings(table)}


def test_every_registered_reading_is_judged_with_the_test_it_declares():
    verdicts = _verdicts(_table())
    assert verdicts == {
        # No timing pass outside the report's sweep: the cost part cannot be judged; no frontier either.
        "cost/as-stated": "undecided",
        "cost/best-practice": "not tested",
        "accuracy/as-stated": "agrees",  # ekf 0.02 against pf-seed 0.05
        "accuracy/best-practice": "contradicts",  # ekf 0.02 against pf 0.01: twice as far as the margin allows
        "truncation/what-it-buys": "agrees",
        "truncation/as-stated": "agrees",
        "truncation/best-practice": "agrees",  # equal: within the 10 % margin
        "non-gaussian/as-stated": "undecided",  # no interaction: pf-seed's ratio is the same under both noises
        "non-gaussian/best-practice": "agrees",
        "uniform-prior/as-stated": "agrees",
        "uniform-prior/best-practice": "agrees",
        "uniform-prior/gaussian-sum": "undecided",  # the sum localises as often as pf: no difference to find
    }


def test_the_level_is_bonferroni_over_every_test_of_the_family():
    found = {f.key: f for f in findings(_table())}
    level = registry.ALPHA / registry.family_size()  # one look outside a designed sweep
    accuracy = found["accuracy/as-stated"].accuracy
    assert accuracy.level == pytest.approx(level)
    assert accuracy.result.confidence == pytest.approx(1 - 2 * level)  # one-sided
    assert found["truncation/what-it-buys"].accuracy.result.confidence == pytest.approx(1 - level)


def test_a_reading_without_its_estimators_says_what_is_missing():
    table = _table()
    found = {f.key: f for f in findings(table[table["scenario"] != "gaussian-twin"])}
    assert found["non-gaussian/best-practice"].verdict == "not tested"
    assert "gaussian-twin" in found["non-gaussian/best-practice"].reason


def test_the_cost_claim_needs_equal_accuracy_and_a_cost_difference_together():
    table = _table(kalman_rmse=0.05)  # the EKF as accurate as pf-seed
    (accuracy,) = judge(table, [registry.readings()[0].claim], tests=registry.family_size())
    dearer = shift_interval(np.log(np.full(10, 1.2)) + np.linspace(-0.01, 0.01, 10))  # pf-seed 20 % dearer
    cheaper = shift_interval(np.log(np.full(10, 0.8)) + np.linspace(-0.01, 0.01, 10))
    level = shift_interval(np.linspace(-0.3, 0.3, 10))
    assert cost_verdict(accuracy, dearer)[0] == "agrees"
    assert cost_verdict(accuracy, cheaper)[0] == "contradicts"
    assert cost_verdict(accuracy, level) == ("undecided", "the cost ratio's interval includes 1")
    # When the particle filter is clearly less accurate, being cheaper says nothing at equal accuracy.
    (worse,) = judge(_table(kalman_rmse=0.02), [registry.readings()[0].claim], tests=registry.family_size())
    assert cost_verdict(worse, cheaper)[0] == "undecided"
    assert cost_verdict(worse, dearer)[0] == "agrees"


def test_the_registry_fixes_pairs_and_plans_runs_from_power():
    keys = [reading.key for reading in registry.readings()]
    assert len(keys) == len(set(keys)) and registry.family_size() == len(keys) + 2  # two cost parts
    for reading in registry.readings():
        schedule = registry.look_schedule(reading)
        assert schedule[0] >= registry.MIN_FIRST_LOOK and schedule[-1] == registry.planned_runs(reading)
        assert schedule[-1] <= registry.MAX_RUNS
    # Non-inferiority at 10 %, spread 0.15: ((z_{1-l} + z_0.8) 0.15 / log 1.1)^2 / (3 / pi) runs.
    from scipy import stats

    accuracy = next(r for r in registry.readings() if r.key == "accuracy/as-stated")
    z = stats.norm.ppf(1 - registry.level()) + stats.norm.ppf(0.8)
    assert registry.planned_runs(accuracy) == math.ceil((z * 0.15 / math.log(1.1)) ** 2 / (3 / math.pi))


# ---------------------------------------------------------------- the estimator to trust
def test_trust_selects_on_even_runs_measures_on_odd_runs_and_ties_by_equivalence():
    rng = np.random.default_rng(1)
    rows = []
    rows += _rows("tracking", "pf", rng, rmse=0.010, cost=2e-3)
    rows += _rows("tracking", "pf[particle_count=1000]", rng, rmse=0.010, cost=1e-3)  # equivalent, cheaper
    rows += _rows("tracking", "pf[particle_count=200]", rng, rmse=0.040, cost=2e-4)  # cheapest, clearly worse
    table = pd.DataFrame(rows)
    choice = trusted(table, "tracking", "whole run")
    assert choice.metric == "position_rmse" and choice.label == "pf[particle_count=1000]"
    assert "pf[particle_count=200]" not in choice.tied
    assert choice.selection_runs == tuple(range(0, RUNS, 2)) and choice.evaluation_runs == tuple(range(1, RUNS, 2))
    held = table[(table["estimator"] == choice.label) & (table["run"] % 2 == 1)]["position_rmse"]
    assert choice.value == pytest.approx(held.mean())
    # A timing pass's costs replace the trials' own.
    timed = trusted(table, "tracking", "whole run", costs={"pf": 1e-4, "pf[particle_count=1000]": 5e-4})
    assert timed.label == "pf" and timed.cost_source == "timing pass"


def test_trust_compares_every_candidate_on_the_same_runs():
    rng = np.random.default_rng(3)
    rows = list(_rows("tracking", "pf", rng, rmse=0.010, runs=40)) + list(_rows("tracking", "ekf", rng, rmse=0.012))
    choice = trusted(pd.DataFrame(rows), "tracking", "whole run")
    assert max(choice.evaluation_runs) < RUNS  # pf's extra runs are left out


def test_where_the_prior_is_uniform_the_primary_metric_is_success():
    rng = np.random.default_rng(4)
    rows = list(_rows("global", "ekf", rng, rmse=0.01, cost=1e-4, lost=True))
    rows += _rows("global", "pf", rng, rmse=0.05, cost=2e-3, lost=False)
    choice = trusted(pd.DataFrame(rows), "global", "converged part")
    assert (choice.metric, choice.label, choice.tied) == ("success", "pf", ("pf",))
    assert choice.low < choice.value == 1.0  # Wilson: never of zero width


def test_spec_params_reads_canonical_specs():
    assert spec_params("ekf[gate_probability=0.99,truncate=False,truncate_after_predict=False]") == {
        "gate_probability": 0.99,
        "truncate": False,
        "truncate_after_predict": False,
    }
    assert spec_params("pf[noise=(0.1, 0.2),resampler=systematic]") == {"noise": (0.1, 0.2), "resampler": "systematic"}
    assert spec_params("amcl") == {}


def test_catalogue_reads_families_from_the_trial_table():
    stored = catalogue({"estimators": {}}, _table())
    assert stored["ekf[truncate=False]"].family == "gaussian" and stored["pf"].family == "particle"


def _with_global(table: pd.DataFrame, *, pf_lost, gsf_lost) -> pd.DataFrame:
    rng = np.random.default_rng(7)
    kept = table[~((table["scenario"] == "global") & table["estimator"].isin(["pf", "gsf"]))]
    rows = list(_rows("global", "pf", rng, rmse=0.1, lost=pf_lost)) + list(
        _rows("global", "gsf", rng, rmse=0.1, lost=gsf_lost)
    )
    return pd.concat([kept, pd.DataFrame(rows)], ignore_index=True)


@pytest.mark.parametrize(
    ("pf_lost", "gsf_lost", "verdict", "words"),
    [
        (False, False, "undecided", "is not shown to localise less often than the particle filter"),
        (False, True, "agrees", "The claim stands for a Gaussian sum too"),
        (np.arange(RUNS) % 2 == 0, False, "contradicts", "hurts a single Kalman filter, not Kalman filters"),
    ],
    ids=["as-often", "sum-always-lost", "sum-better"],
)
def test_the_gaussian_sum_reading_says_what_the_uniform_prior_claim_becomes(pf_lost, gsf_lost, verdict, words):
    from filter_zoo.reports.claim_wording import claim_becomes

    found = findings(_with_global(_table(), pf_lost=pf_lost, gsf_lost=gsf_lost))
    by_key = {finding.key: finding for finding in found}
    assert by_key["uniform-prior/best-practice"].verdict == "agrees"  # pf against a single EKF, always lost
    assert by_key["uniform-prior/gaussian-sum"].verdict == verdict
    assert words in claim_becomes("uniform-prior", [f for f in found if f.topic == "uniform-prior"])
    assert claim_becomes("accuracy", [f for f in found if f.topic == "accuracy"]) == ""


def test_the_catalogue_reads_which_beliefs_hold_several_modes_from_the_stored_representation():
    table = _table()
    config = {
        "estimators": {
            "gsf": {"name": "gsf", "tags": {"family": "gaussian", "representation": "mixture"}},
            "ekf": {"name": "ekf", "tags": {"family": "gaussian", "representation": "gaussian"}},
            "pf": {"name": "pf", "tags": {"family": "particle", "representation": "particles"}},
        }
    }
    stored = catalogue(config, table)
    assert stored["gsf"].multimodal and stored["pf"].multimodal and not stored["ekf"].multimodal
    # A store from before the tag: the particle family draws as a cloud, the others do not.
    old = catalogue({"estimators": {}}, table)
    assert old["pf"].multimodal and not old["gsf"].multimodal
