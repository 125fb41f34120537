"""pf reports covariances that can be believed on ``tracking``, as ``filter-zoo run tracking`` runs them.

The goal (README, "Consistent particle filters"): over ``R`` runs, the **mean
NEES over runs and steps** (the run-averaged NEES at each step, averaged over
the steps: :mod:`filter_zoo.comparisons.judging.consistency`) lies inside the
95 % chi-square band of the run-averaged NEES of ``R`` runs
(:func:`~filter_zoo.estimators.statistics.nees_band`), at most 10 % of the
``R x 601`` steps have a NEES above the chi-square(3) 97.5 % quantile (9.35;
2.5 % for a consistent filter), and the position RMSE is not worse than the
plain filter's (``progressive_ess=0, regularise=False``, the filters before
regularisation) by more than 10 % (paired non-inferiority,
:class:`~filter_zoo.comparisons.judging.verdicts.Claim`, at 5 %).

Sized by power: the per-run mean NEES of these filters has a standard
deviation of about 0.9 (amcl) and 0.6 (pf) across runs (measured on root
seeds 11 and 2024, 20 runs each), so with ``R = 40`` the band's upper end,
3.77, is crossed with probability ``Phi((4.5 - 3.77) sqrt(40) / 0.9) = 0.9999``
by a filter whose covariance is 1.5 times too small (mean NEES 4.5) and
``Phi((4.2 - 3.77) sqrt(40) / 0.9) = 0.999`` at 1.4 times, while a
consistent filter stays inside with probability 0.95 or more (the one-step
band is wider than the time average's). Root seed 77 was not used to choose
anything.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from filter_zoo.comparisons.judging.verdicts import Claim, judge
from filter_zoo.comparisons.store import ResultsStore
from filter_zoo.reports.cli import main

# The consistency verdict arrives with branch measure after 56d34eb (the commit merged here); until then, skip.
consistency = pytest.importorskip("filter_zoo.comparisons.judging.consistency").consistency

RUNS = 40
SEED = 77
#: The filters as they were before regularisation: the accuracy baseline.
PLAIN = ":progressive_ess=0.0:regularise=False"
#: Above this NEES a step counts as far out: the chi-square(3) 97.5 % quantile.
QUANTILE = float(stats.chi2.ppf(0.975, 3))
#: Largest share of steps allowed above it.
MAX_SHARE_ABOVE = 0.10


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> ResultsStore:
    out = tmp_path_factory.mktemp("consistency")
    # amcl is ROS amcl with amcl's parameters (not regularised): pf only.
    estimators = ",".join(["pf", f"pf{PLAIN}"])
    arguments = ["run", "tracking", "--estimators", estimators, "--runs", str(RUNS), "--seed", str(SEED)]
    assert main([*arguments, "--out", str(out)]) == 0
    return ResultsStore(out)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pf"])
def test_the_particle_filter_is_consistent_on_tracking(store: ResultsStore, name: str) -> None:
    runs = store.runs("tracking", name)
    assert len(runs) == RUNS
    nees = np.array([store.trial("tracking", name, run).nees for run in runs])
    verdict = consistency(nees.mean(axis=1))
    share_above = float((nees > QUANTILE).mean())
    assert verdict.word == "consistent", (
        f"{name}: {verdict.text}, mean NEES {verdict.mean:.3f} in [{verdict.low:.3f}, {verdict.high:.3f}]"
    )
    assert share_above <= MAX_SHARE_ABOVE, f"{name}: {share_above:.1%} of steps above {QUANTILE:.2f}"
    # Not vacuous: the plain filter, on the same recordings, is not.
    plain = np.array(
        [store.trial("tracking", f"{name}[progressive_ess=0.0,regularise=False]", run).nees for run in runs]
    )
    assert consistency(plain.mean(axis=1)).word == "overconfident"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pf"])
def test_it_is_as_accurate_as_the_plain_filter(store: ResultsStore, name: str) -> None:
    claim = Claim(
        f"{name} accuracy",
        "tracking",
        baseline=f"{name}[progressive_ess=0.0,regularise=False]",
        other=name,
        metric="position_rmse",
        test="non-inferiority",
        margin=math.log(1.1),
    )
    (verdict,) = judge(store.summary(), [claim])
    assert verdict.result.n == RUNS
    assert verdict.verdict == "agrees", verdict.as_row()
