"""The assignment's part (i) claims, registered before any data: pairs, scenarios, metrics, tests and margins.

The reference assignment (Exercise 3 part (i)) asks whether a Kalman filter
with truncation is a good replacement for its particle filter, and argues,
without measuring, that

1. a Kalman filter is cheaper than a particle filter (at equal accuracy);
2. it tracks at least as accurately;
3. truncating the Gaussian to the valid region avoids the particle filter's
   problems near obstacles;
4. a particle filter can exploit a known non-Gaussian noise that a Kalman
   filter cannot;
5. a uniform prior ("no idea where I am") hurts a Kalman filter.

Each is a :class:`RegisteredClaim` in :data:`REGISTRY`, fixed in this module:
the question in the assignment's words and one or more :class:`Reading` s,
each naming its estimator pair, scenario(s), metric, test and margin. Nothing
is chosen from the data: the pairs are

* **as the assignment states it**: its own filter, ``pf-seed`` at its
  defaults (the course skeleton's 50 particles, sigma 0.8 m), against the
  EKF with truncation (``ekf``);
* **best practice**: the package's SIR filter ``pf`` (at its defaults), the
  particle family's declared representative, against the same ``ekf``.

The uniform-prior claim has a third reading, *does a Gaussian sum fix it?*:
the Gaussian-sum filter ``gsf`` (a bank of EKFs started over the free space,
the standard answer to "a Kalman filter cannot represent a uniform prior")
against ``pf`` on ``global``, superiority of ``pf``'s success rate. It
**agrees** with the claim if ``pf`` still localises more often (a uniform
prior hurts even a sum of Kalman filters), **contradicts** it if the sum
localises more often, and is undecided when the runs cannot tell them apart
(the page then says what difference they could have detected).

The one estimator fixed after data is the cost claim's best-practice particle
filter: ``pf`` at the particle count where it is as accurate as the EKF,
interpolated on the frontier of the first runs and then *checked* by an
equivalence test on later runs that did not choose it
(:mod:`filter_zoo.comparisons.judging.frontier`,
:mod:`filter_zoo.comparisons.judging.report_sweep`).

The tests (:mod:`filter_zoo.comparisons.judging.verdicts`):

* accuracy: non-inferiority of the EKF's position RMSE, margin
  :data:`RMSE_MARGIN` (ratio at most 1.10), one-sided;
* truncation: two readings of its own. *What truncation buys*: ``ekf``
  against ``ekf:truncate=False`` (superiority). *The assignment's claim*: the
  truncated EKF against the particle filter where truncation acts,
  non-inferiority of its RMSE;
* non-Gaussian noise: an **interaction**. ``heavy-tailed`` and
  ``gaussian-twin`` share every run's trajectory and odometry and differ only
  in the shape of the range noise (equal variance); the per-run change of the
  log RMSE ratio particle / Kalman from the Gaussian to the heavy-tailed runs
  is tested (superiority: the ratio falls). A particle filter that is simply
  better everywhere does not pass it;
* uniform prior: paired success on ``global``, the exact unconditional test
  and interval of the difference of success rates (superiority; for the
  Gaussian sum planned on a 15-point difference with per-run spread 0.35,
  which the cap of :data:`MAX_RUNS` runs limits);
* cost: at equal accuracy. Both parts must hold (an intersection-union
  test): the accuracy part decides whether the two are equally accurate
  (equivalence within the margin), and the cost part is the ratio of
  per-step CPU from the interleaved timing pass
  (:mod:`filter_zoo.comparisons.sweeps.timing`).

Every test of the report is one of :func:`family_size` tests at level
``alpha / (tests x looks)``. Run counts come from power, not the clock: each
reading declares a planning effect and spread, and :func:`planned_runs` gives
the runs for 80 % power at its level (capped at :data:`MAX_RUNS`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from scipy import stats

from filter_zoo.comparisons.judging.verdicts import Claim

#: Non-inferiority / equivalence margin on the RMSE ratio (the claimed filter at most 10 % worse).
RMSE_MARGIN = 1.10
#: Family-wise error rate across the report's tests and looks.
ALPHA = 0.05
#: Looks of the sequential design (each reading at its planned runs / 2, then its planned runs).
LOOKS = 2
#: Power the run counts are planned for.
POWER = 0.8
#: Most runs any reading is planned for.
MAX_RUNS = 40
#: Fewest runs of a reading's first look.
MIN_FIRST_LOOK = 10
#: Wilcoxon's asymptotic relative efficiency against the t test for normal data (3 / pi).
_ARE = 3.0 / math.pi

#: The estimators the registered claims compare, by role (labels as a sweep files them).
KALMAN = "ekf"
UNTRUNCATED = "ekf[truncate=False]"
AS_STATED = "pf-seed"
BEST_PRACTICE = "pf"
GAUSSIAN_SUM = "gsf"


@dataclass(frozen=True)
class Planning:
    """What a reading's run count is planned on (stated on the page).

    Attributes
    ----------
    effect : float
        The effect to detect with :data:`POWER` (on the claim's scale): for
        non-inferiority the distance from the margin to "equal" (the margin
        itself); for superiority the smallest effect worth a verdict.
    spread : float
        The assumed standard deviation of the per-run effects (for rates, of
        the per-run difference of flags).
    """

    effect: float
    spread: float


@dataclass(frozen=True)
class Reading:
    """One reading of a claim: which pair, where, and how it is tested.

    Attributes
    ----------
    key : str
        Unique identifier, e.g. ``"accuracy/as-stated"``.
    reading : str
        ``"as stated"`` (the assignment's filter), ``"best practice"`` or a
        sub-question (``"what truncation buys"``).
    claim : Claim
        The paired test on the trial table (for a cost reading: its accuracy part).
    planning : Planning
    cost : bool
        Whether a cost part (ratio of timing-pass CPU, other over baseline) joins the accuracy part.
    frontier : bool
        Whether ``claim.other`` is the particle filter at the count of equal
        accuracy, fixed after the first runs (best-practice cost).
    """

    key: str
    reading: str
    claim: Claim
    planning: Planning
    cost: bool = False
    frontier: bool = False

    @property
    def level_tail(self) -> str:
        """``"two-sided"`` for superiority, ``"one-sided"`` for the others."""
        return "two-sided" if self.claim.test == "superiority" else "one-sided"


@dataclass(frozen=True)
class RegisteredClaim:
    """One of the assignment's part (i) claims, with its readings.

    Attributes
    ----------
    topic : str
    question : str
        The claim in the assignment's words (paraphrased where it argues rather than states).
    readings : tuple of Reading
    """

    topic: str
    question: str
    readings: tuple[Reading, ...] = field(default_factory=tuple)


_LOG_MARGIN = math.log(RMSE_MARGIN)


def _accuracy(key: str, reading: str, particle: str) -> Reading:
    return Reading(
        key,
        reading,
        Claim(key, "tracking", particle, KALMAN, "position_rmse", "less", "non-inferiority", _LOG_MARGIN, "log_ratio"),
        Planning(effect=_LOG_MARGIN, spread=0.15),
    )


def _cost(key: str, reading: str, particle: str, frontier: bool) -> Reading:
    # The accuracy part: log(particle / Kalman) RMSE, equal within the margin; the cost part joins it.
    return Reading(
        key,
        reading,
        Claim(key, "tracking", KALMAN, particle, "position_rmse", "less", "equivalence", _LOG_MARGIN, "log_ratio"),
        Planning(effect=_LOG_MARGIN, spread=0.15),
        cost=True,
        frontier=frontier,
    )


def _truncation_vs_particle(key: str, reading: str, particle: str) -> Reading:
    return Reading(
        key,
        reading,
        Claim(
            key, "wide-belief", particle, KALMAN, "position_rmse", "less", "non-inferiority", _LOG_MARGIN, "log_ratio"
        ),
        Planning(effect=_LOG_MARGIN, spread=0.3),
    )


def _non_gaussian(key: str, reading: str, particle: str) -> Reading:
    claim = Claim(
        key, "heavy-tailed", KALMAN, particle, "position_rmse", "less", scale="log_ratio", versus="gaussian-twin"
    )
    return Reading(key, reading, claim, Planning(effect=math.log(0.9), spread=0.15))


def _uniform_prior(key: str, reading: str, particle: str) -> Reading:
    return Reading(key, reading, Claim(key, "global", KALMAN, particle, "success", "greater"), Planning(0.5, 0.6))


def _gaussian_sum(key: str, reading: str) -> Reading:
    # Does the particle filter still localise more often than a bank of EKFs started over the free space?
    claim = Claim(key, "global", GAUSSIAN_SUM, BEST_PRACTICE, "success", "greater")
    return Reading(key, reading, claim, Planning(0.15, 0.35))


#: The frontier's particle filter: its label carries the count chosen after the first runs.
FRONTIER_PLACEHOLDER = "pf[particle_count=?]"

REGISTRY: tuple[RegisteredClaim, ...] = (
    RegisteredClaim(
        "cost",
        "A Kalman filter is cheaper than a particle filter (matrix algebra instead of many particles), "
        "at equal accuracy",
        (
            _cost("cost/as-stated", "as stated", AS_STATED, frontier=False),
            _cost("cost/best-practice", "best practice", FRONTIER_PLACEHOLDER, frontier=True),
        ),
    ),
    RegisteredClaim(
        "accuracy",
        "A Kalman filter (with truncation) tracks at least as accurately as the particle filter",
        (
            _accuracy("accuracy/as-stated", "as stated", AS_STATED),
            _accuracy("accuracy/best-practice", "best practice", BEST_PRACTICE),
        ),
    ),
    RegisteredClaim(
        "truncation",
        "Truncating the Gaussian to the valid region and renormalising avoids the particle filter's problems "
        "near obstacles",
        (
            Reading(
                "truncation/what-it-buys",
                "what truncation buys",
                Claim(
                    "truncation/what-it-buys",
                    "wide-belief",
                    UNTRUNCATED,
                    KALMAN,
                    "position_rmse",
                    "less",
                    scale="log_ratio",
                ),
                Planning(effect=math.log(0.8), spread=0.3),
            ),
            _truncation_vs_particle("truncation/as-stated", "as stated", AS_STATED),
            _truncation_vs_particle("truncation/best-practice", "best practice", BEST_PRACTICE),
        ),
    ),
    RegisteredClaim(
        "non-gaussian",
        "A particle filter can exploit a known non-Gaussian sensor noise; a Kalman filter cannot",
        (
            _non_gaussian("non-gaussian/as-stated", "as stated", AS_STATED),
            _non_gaussian("non-gaussian/best-practice", "best practice", BEST_PRACTICE),
        ),
    ),
    RegisteredClaim(
        "uniform-prior",
        "A Kalman filter cannot represent 'no idea where I am': a uniform prior hurts it",
        (
            _uniform_prior("uniform-prior/as-stated", "as stated", AS_STATED),
            _uniform_prior("uniform-prior/best-practice", "best practice", BEST_PRACTICE),
            _gaussian_sum("uniform-prior/gaussian-sum", "does a Gaussian sum fix it?"),
        ),
    ),
)
#: Topics in page order.
TOPICS = tuple(claim.topic for claim in REGISTRY)


def readings() -> list[Reading]:
    """Every registered reading, in page order."""
    return [reading for claim in REGISTRY for reading in claim.readings]


def family_size() -> int:
    """Tests in the report's family: one per reading, plus one per cost part."""
    return sum(1 + int(reading.cost) for reading in readings())


def level(alpha: float = ALPHA, looks: int = LOOKS) -> float:
    """The level of every test: ``alpha / (tests x looks)`` (Bonferroni)."""
    return alpha / (family_size() * looks)


def planned_runs(reading: Reading, alpha: float = ALPHA, looks: int = LOOKS, power: float = POWER) -> int:
    """Runs for ``power`` at the reading's level, from its planning effect and spread (capped at :data:`MAX_RUNS`).

    ``((z_{1 - a} + z_power) spread / |effect|)^2 / ARE`` with ``a`` the level
    (halved for a two-sided test) and ARE = 3 / pi, Wilcoxon's efficiency
    against the t test for normal effects; at least twice :data:`MIN_FIRST_LOOK`.
    """
    tail = level(alpha, looks) / (2.0 if reading.level_tail == "two-sided" else 1.0)
    z = stats.norm.ppf(1.0 - tail) + stats.norm.ppf(power)
    runs = (z * reading.planning.spread / abs(reading.planning.effect)) ** 2
    if reading.claim.metric != "success":
        runs /= _ARE
    return int(min(MAX_RUNS, max(2 * MIN_FIRST_LOOK, math.ceil(runs))))


def look_schedule(reading: Reading, alpha: float = ALPHA, looks: int = LOOKS) -> tuple[int, ...]:
    """Runs at each look: equal steps up to :func:`planned_runs`, the first at least :data:`MIN_FIRST_LOOK`."""
    final = planned_runs(reading, alpha, looks)
    steps = [max(MIN_FIRST_LOOK, math.ceil(final * (index + 1) / looks)) for index in range(looks)]
    return tuple(sorted(set(steps)))


def with_frontier_label(reading: Reading, label: str) -> Reading:
    """The reading with the frontier's particle filter named (its count chosen after the first runs)."""
    if not reading.frontier:
        return reading
    claim = reading.claim
    replaced = Claim(
        claim.name,
        claim.scenario,
        claim.baseline,
        label,
        claim.metric,
        claim.direction,
        claim.test,
        claim.margin,
        claim.scale,
        claim.versus,
    )
    return Reading(reading.key, reading.reading, replaced, reading.planning, reading.cost, reading.frontier)


def needs(reading: Reading) -> dict[str, set[str]]:
    """``{scenario: labels}`` the reading's trials need."""
    claim = reading.claim
    return {scenario: {claim.baseline, claim.other} for scenario in claim.scenarios}


def testable(reading: Reading, present: Mapping[str, Sequence[str]]) -> str:
    """``""`` if ``present`` (``{scenario: labels}`` of a trial table) holds what the reading needs, else why not."""
    if FRONTIER_PLACEHOLDER in (reading.claim.baseline, reading.claim.other):
        return "no particle count was matched to the Kalman filter's accuracy (the frontier needs the report's sweep)"
    for scenario, labels in needs(reading).items():
        if scenario not in present:
            return f"the sweep has no {scenario!r} scenario"
        missing = sorted(set(labels) - set(present[scenario]))
        if missing:
            return f"the sweep ran no {', '.join(repr(label) for label in missing)} in {scenario!r}"
    return ""
