"""The consistency verdict: the mean NEES over runs against the chi-square band, as a word and a factor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from filter_zoo.comparisons.judging.consistency import consistency
from filter_zoo.estimators.statistics import nees_band


def test_the_word_and_the_factor_follow_the_band() -> None:
    low, high = nees_band(10)
    inside = consistency(np.full(10, 3.1))
    assert (inside.word, inside.factor, inside.text) == ("consistent", 1.0, "consistent")
    assert (inside.low, inside.high, inside.runs) == (low, high, 10)
    over = consistency(np.full(10, 12.9))
    assert over.word == "overconfident" and over.factor == pytest.approx(4.3) and over.text == "overconfident by 4.3x"
    under = consistency(np.full(10, 1.5))
    assert (
        under.word == "underconfident" and under.factor == pytest.approx(2.0) and under.text == "underconfident by 2x"
    )
    # Just either side of the band's ends.
    assert consistency(np.full(10, high * 1.001)).word == "overconfident"
    assert consistency(np.full(10, low * 0.999)).word == "underconfident"


def test_the_mean_is_over_runs_and_nan_runs_are_left_out() -> None:
    values = [2.0, 4.0, math.nan, 3.0]
    verdict = consistency(values)
    assert verdict.runs == 3 and verdict.mean == pytest.approx(3.0)
    assert (verdict.low, verdict.high) == nees_band(3)
    assert consistency([math.inf, 3.0]).word == "overconfident"
    unknown = consistency([math.nan])
    assert unknown.word == "unknown" and unknown.text == "unknown" and unknown.runs == 0


def test_a_consistent_filter_is_called_consistent_at_the_bands_confidence() -> None:
    """Simulated: R runs of one step each, NEES chi-square(3): the band holds the mean 95 % of the time.

    2000 trials of 10 runs: the share called consistent is within 4 binomial standard errors (0.0049) of 0.95.
    """
    rng = np.random.default_rng(0)
    calls = [consistency(rng.chisquare(3, 10)).word == "consistent" for _ in range(2000)]
    assert abs(np.mean(calls) - 0.95) < 4 * math.sqrt(0.95 * 0.05 / 2000)
