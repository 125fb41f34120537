"""The conformance kit run over every registered estimator, the kit's own power to catch broken ones,
and the pytest plugin's fixtures and assertion helpers."""

from __future__ import annotations

import dataclasses
import inspect
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from filter_zoo import estimators
from filter_zoo.estimators import Estimate, Model, Particles, UniformPrior
from filter_zoo.estimators import checks as kit
from filter_zoo.estimators.checks import (
    QUICK_STEPS,
    CheckSkipped,
    ConformanceError,
    all_checks,
    check_estimator,
    parametrize_with_checks,
    replay,
    small_recording,
    straight_recording,
    tight_prior,
    tracking_tolerance,
)
from filter_zoo.estimators.checks.accuracy import TOLERANCE_FACTOR, _reference_errors
from filter_zoo.estimators.checks.recordings import TIGHT_POSITION_STD
from filter_zoo.estimators.parameters import Interval
from filter_zoo.estimators.pytest_plugin import DEFAULT_SEED, assert_nees_consistent, assert_success_rate, assert_tracks
from filter_zoo.estimators.tags import EstimatorTags
from filter_zoo.world.maps.arena import Arena

# plugin_example is a plain module beside this file (tests/ is not a package); pytest's default
# import mode already puts this directory on sys.path, other import modes do not.
if str(Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
from plugin_example import DeadReckoning
from textbook_ekf import TextbookEKF

pytest_plugins = ["pytester"]


# =========================================================================== every registered estimator
@parametrize_with_checks(sorted(estimators.available()))
def test_registered_estimators_conform(estimator, check):
    check(estimator)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(estimators.available()))
def test_registered_estimators_conform_on_the_whole_small_recording(name):
    # quick=False replays the whole small recording, not just its first QUICK_STEPS steps.
    assert check_estimator(name, quick=False).passed


class SampledDeadReckoning(DeadReckoning):
    """Dead reckoning that propagates one sampled odometry draw: a small, honest stochastic estimator."""

    description = "Dead reckoning with sampled odometry noise (test estimator)"

    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        return dataclasses.replace(super().estimator_tags(), stochastic=True)

    def _predict(self, u: float, w: float, dt: float) -> None:
        noisy_u, noisy_w = self.model.odometry.sample(u, w, self.rng)
        super()._predict(float(noisy_u), float(noisy_w), dt)


@pytest.mark.parametrize(
    "estimator",
    [
        DeadReckoning,
        DeadReckoning(Model(), noise_scale=3.0),
        SampledDeadReckoning,
        lambda: SampledDeadReckoning(Model()),
    ],
    ids=["class", "instance", "stochastic-class", "factory"],
)
def test_well_behaved_third_party_estimators_pass_every_check(estimator):
    report = check_estimator(estimator)
    assert report.passed
    assert [result.check for result in report.results] == [check.__name__ for check in all_checks()]


def test_check_estimator_never_touches_the_instance_it_is_given():
    instance = DeadReckoning(Model(), noise_scale=2.0)
    check_estimator(instance)
    assert not hasattr(instance, "_mean")
    with pytest.raises(RuntimeError):
        instance.estimate()


# =========================================================================== broken estimators are caught
class AsymmetricCovariance(DeadReckoning):
    def _estimate(self) -> Estimate:
        estimate = super()._estimate()
        cov = estimate.cov.copy()
        cov[0, 1] += 1e-3
        return Estimate(estimate.mean, cov)


class IndefiniteCovariance(DeadReckoning):
    def _estimate(self) -> Estimate:
        estimate = super()._estimate()
        return Estimate(estimate.mean, estimate.cov - np.diag([0.0, 0.0, 1.0]))


class UnwrappedHeading(DeadReckoning):
    def _reset(self, prior) -> None:
        super()._reset(prior)
        self._heading = float(self._mean[2])

    def _predict(self, u: float, w: float, dt: float) -> None:
        super()._predict(u, w, dt)
        self._heading += w * dt

    def _estimate(self) -> Estimate:
        estimate = super()._estimate()
        mean = estimate.mean.copy()
        mean[2] = self._heading
        return Estimate(mean, estimate.cov)


class MutatesRanges(DeadReckoning):
    def update(self, ranges) -> None:
        np.minimum(ranges, self.model.rangefinder.max_range, out=ranges)
        super().update(ranges)


class KeepsCallersRanges(DeadReckoning):
    def update(self, ranges) -> None:
        self._last_scan = ranges
        super().update(ranges)

    def _estimate(self) -> Estimate:
        estimate = super()._estimate()
        scan = getattr(self, "_last_scan", np.zeros(1))
        mean = estimate.mean.copy()
        mean[0] += 1e-6 * float(np.minimum(scan, 10.0).sum())
        return Estimate(mean, estimate.cov)


class IgnoresSeed(SampledDeadReckoning):
    def _reset(self, prior) -> None:
        super()._reset(prior)
        self._own_generator = np.random.default_rng(0)

    def _predict(self, u: float, w: float, dt: float) -> None:
        noisy_u, noisy_w = self.model.odometry.sample(u, w, self._own_generator)
        DeadReckoning._predict(self, float(noisy_u), float(noisy_w), dt)


class UsesGlobalRandom(SampledDeadReckoning):
    def _predict(self, u: float, w: float, dt: float) -> None:
        DeadReckoning._predict(self, u + 0.01 * np.random.standard_normal(), w, dt)


class ClaimsDeterministic(SampledDeadReckoning):
    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        return dataclasses.replace(super().estimator_tags(), stochastic=False)


class NaNOnInfiniteReadings(DeadReckoning):
    def _update(self, ranges: np.ndarray) -> None:
        # A "correction" that never clips: 0 * inf is NaN.
        with np.errstate(invalid="ignore"):
            self._mean = self._mean + 0.0 * ranges.mean()


class ConstructorDoesWork(DeadReckoning):
    def __init__(self, model: Model, *, noise_scale: float = 1.0) -> None:
        super().__init__(model, noise_scale=noise_scale)
        self._mean = np.zeros(3)


class ConvertsParameter(DeadReckoning):
    def __init__(self, model: Model, *, noise_scale: float = 1.0) -> None:
        super().__init__(model, noise_scale=noise_scale * 1.0)


class ParameterWithoutDefault(DeadReckoning):
    def __init__(self, model: Model, *, noise_scale: float) -> None:
        super().__init__(model, noise_scale=noise_scale)


class StochasticNotABool(DeadReckoning):
    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        return dataclasses.replace(super().estimator_tags(), stochastic="sometimes")


class AliasedEstimate(DeadReckoning):
    def _estimate(self) -> Estimate:
        return Estimate(self._mean, self._cov)


class LeaksStateAcrossRuns(DeadReckoning):
    def _reset(self, prior) -> None:
        super()._reset(prior)
        self._runs = getattr(self, "_runs", 0) + 1

    def _estimate(self) -> Estimate:
        estimate = super()._estimate()
        mean = estimate.mean.copy()
        mean[0] += 1e-3 * self._runs
        return Estimate(mean, estimate.cov)


class RetunesItselfOnReset(DeadReckoning):
    def _reset(self, prior) -> None:
        # Adapting a parameter in place means a clone of a used filter starts from the adapted value.
        self.noise_scale = 2.0 * self.noise_scale
        super()._reset(prior)


class SkipsValidation(DeadReckoning):
    def update(self, ranges) -> None:
        self._require_reset()
        self._update(np.asarray(ranges, dtype=float))


class CountsBeforeValidating(DeadReckoning):
    def update(self, ranges) -> None:
        self._calls = getattr(self, "_calls", 0) + 1
        super().update(ranges)

    def _estimate(self) -> Estimate:
        estimate = super()._estimate()
        mean = estimate.mean.copy()
        mean[1] += 1e-6 * self._calls
        return Estimate(mean, estimate.cov)


class VagueErrors(DeadReckoning):
    def update(self, ranges) -> None:
        if (
            np.shape(ranges) != (self.model.rangefinder.beam_count,)
            or np.isnan(ranges).any()
            or (np.asarray(ranges) < 0).any()
        ):
            raise ValueError("bad input")
        super().update(ranges)


class IgnoresPrior(DeadReckoning):
    def _reset(self, prior) -> None:
        self._mean, self._cov = np.zeros(3), 0.01 * np.eye(3)


class OverconfidentUniform(DeadReckoning):
    def _reset(self, prior) -> None:
        super()._reset(prior)
        if isinstance(prior, UniformPrior):
            self._cov = self._cov * 1e-3


class IgnoresOdometry(DeadReckoning):
    def _predict(self, u: float, w: float, dt: float) -> None:
        mean = self._mean.copy()
        super()._predict(u, w, dt)
        self._mean = mean


class TurnsTheWrongWay(DeadReckoning):
    def _predict(self, u: float, w: float, dt: float) -> None:
        super()._predict(u, -w, dt)


class ShrinksWhenPredicting(DeadReckoning):
    def _predict(self, u: float, w: float, dt: float) -> None:
        super()._predict(u, w, dt)
        self._cov = 0.5 * self._cov


class RowVectorMean(DeadReckoning):
    def _estimate(self) -> Estimate:
        estimate = super()._estimate()
        return Estimate(estimate.mean[None, :], estimate.cov)


class UnnormalisedParticles(DeadReckoning):
    @property
    def particles(self) -> Particles:
        return Particles(np.tile(self._mean, (4, 1)), np.ones(4))


class TextDiagnostics(DeadReckoning):
    def diagnostics(self) -> dict:
        return {"mode": "dead reckoning"}


class CloneReturnsSelf(DeadReckoning):
    def clone(self, **overrides):
        return self


BROKEN = [
    (AsymmetricCovariance, kit.check_covariance_symmetric_psd, ["is not symmetric", "symmetrise"]),
    (
        IndefiniteCovariance,
        kit.check_covariance_symmetric_psd,
        ["not positive semi-definite", "nearest_positive_definite"],
    ),
    (UnwrappedHeading, kit.check_heading_wrapped, ["outside (-pi, pi]", "wrap_angle"]),
    (MutatesRanges, kit.check_inputs_not_mutated, ["update() changed the ranges it was given", "copy"]),
    (
        KeepsCallersRanges,
        kit.check_inputs_not_mutated,
        ["overwriting a ranges array after update() changed later estimates"],
    ),
    (
        IgnoresSeed,
        kit.check_seed_dependence,
        ["tagged stochastic=True but two different seeds gave identical", "self.rng"],
    ),
    (UsesGlobalRandom, kit.check_no_global_random_state, ["global numpy.random state changed", "self.rng"]),
    (UsesGlobalRandom, kit.check_same_seed_reproducible, ["two runs with the same seed differ", "never np.random"]),
    (
        ClaimsDeterministic,
        kit.check_seed_dependence,
        ["tagged stochastic=False but different seeds gave different estimates"],
    ),
    (NaNOnInfiniteReadings, kit.check_inf_and_max_range_readings, ["is not finite", "all inf", "recover"]),
    (ConstructorDoesWork, kit.check_constructor_stores_params, ["set attributes ['_mean']", "_reset(prior)"]),
    (ConvertsParameter, kit.check_constructor_stores_params, ["not the object passed", "store the argument unchanged"]),
    (ParameterWithoutDefault, kit.check_class_attributes, ["'noise_scale' has no default", "make(name, model)"]),
    (
        StochasticNotABool,
        kit.check_class_attributes,
        ["tags are invalid", "stochastic must be True, False or None, got 'sometimes'"],
    ),
    (AliasedEstimate, kit.check_estimate_not_aliased, ["writing into a returned Estimate changed", "copies"]),
    (LeaksStateAcrossRuns, kit.check_reset_restarts, ["differs from the same run on a fresh instance", "_reset"]),
    (
        RetunesItselfOnReset,
        kit.check_clone_behaves_like_original,
        ["a clone of a used estimator behaves differently", "keep state in _reset"],
    ),
    (SkipsValidation, kit.check_bad_input_rejected, ["update with one reading too many was accepted", "ValueError"]),
    (
        CountsBeforeValidating,
        kit.check_bad_input_rejected,
        ["no longer matches an identical twin", "before touching state"],
    ),
    (VagueErrors, kit.check_bad_input_rejected, ["does not name 'ranges'"]),
    (IgnoresPrior, kit.check_gaussian_prior, ["prior standard deviations from the prior mean", "prior.sample"]),
    (OverconfidentUniform, kit.check_uniform_prior, ["claims knowledge it does not have", "moment-matched"]),
    (
        IgnoresOdometry,
        kit.check_tracks_straight_run,
        ["mean position error is", "x the larger of the reference EKF's", "Detected cause: the estimate barely moves"],
    ),
    (
        TurnsTheWrongWay,
        kit.check_tracks_small_run,
        ["turning both ways", "Detected cause: the turn direction is reversed"],
    ),
    (ShrinksWhenPredicting, kit.check_predict_grows_uncertainty, ["shrank the position covariance", "model.odometry"]),
    (RowVectorMean, kit.check_estimate_shapes_and_types, ["has shape (1, 3), not (3,)"]),
    (UnnormalisedParticles, kit.check_particles, ["not a normalised distribution (sum 4", "logsumexp"]),
    (TextDiagnostics, kit.check_diagnostics, ["'mode': 'dead reckoning' is not a string mapped to a finite number"]),
    (CloneReturnsSelf, kit.check_clone_is_fresh, ["not a new CloneReturnsSelf", "do not override clone"]),
]


@pytest.mark.parametrize(
    ("broken", "check", "fragments"), BROKEN, ids=[f"{cls.__name__}-{check.__name__}" for cls, check, _ in BROKEN]
)
def test_the_kit_catches_a_broken_estimator_with_a_helpful_message(broken, check, fragments):
    with pytest.raises(ConformanceError) as failure:
        check(broken)
    message = str(failure.value)
    assert message.startswith(f"[{broken.__name__}] {check.__name__}: ")
    assert "How to fix: " in message
    for fragment in fragments:
        assert fragment in message
    # The same check passes on the estimator the broken one was derived from, so the break is what it caught.
    check(SampledDeadReckoning if issubclass(broken, SampledDeadReckoning) else DeadReckoning)


def test_check_estimator_reports_every_failure_not_only_the_first():
    report = check_estimator(UsesGlobalRandom, raise_on_failure=False)
    failed = {result.check for result in report.failures}
    assert {"check_no_global_random_state", "check_same_seed_reproducible"} <= failed
    assert not report.passed
    assert f"{len(report.results) - len(failed)}/{len(report.results)} checks passed" in str(report)
    with pytest.raises(ConformanceError, match="FAILED   check_no_global_random_state"):
        check_estimator(UsesGlobalRandom)
    # Checks that compare with a twin blame the irreproducibility, not something unrelated.
    for result in report.failures:
        if result.check in {
            "check_inputs_not_mutated",
            "check_bad_input_rejected",
            "check_reset_restarts",
            "check_clone_behaves_like_original",
        }:
            assert "two fresh instances with the same seed already differ" in result.message


def test_an_estimator_that_raises_is_reported_with_the_check_and_the_exception():
    class CrashesOnUpdate(DeadReckoning):
        def _update(self, ranges: np.ndarray) -> None:
            raise KeyError("beam table")

    with pytest.raises(
        ConformanceError, match=r"\[CrashesOnUpdate\] check_gaussian_prior: the estimator raised KeyError: 'beam table'"
    ):
        kit.check_gaussian_prior(CrashesOnUpdate)


def test_things_that_are_not_estimators_are_refused_with_advice():
    with pytest.raises(ConformanceError, match="is not a subclass of filter_zoo.estimators.Estimator.*How to fix"):
        kit.check_heading_wrapped(dict)
    with pytest.raises(ConformanceError, match="the factory returned 42"):
        kit.check_heading_wrapped(lambda: 42)
    with pytest.raises(ValueError, match="unknown estimator 'no-such-filter'"):
        kit.check_heading_wrapped("no-such-filter")


def test_parametrize_with_checks_builds_one_readable_case_per_estimator_and_check():
    marker = parametrize_with_checks(["pf", DeadReckoning]).mark
    argnames, cases = marker.args
    assert argnames == ("estimator", "check")
    assert len(cases) == 2 * len(all_checks())
    ids = [case.id for case in cases]
    assert ids[0] == "pf-check_class_attributes"
    assert ids[-1] == "DeadReckoning-check_measurements_matter"
    assert len(set(ids)) == len(ids)
    assert cases[0].values[0] == "pf"  # names stay unresolved until the case runs
    assert not any(case.marks for case in cases)


def test_all_checks_are_distinct_documented_check_functions():
    checks = all_checks()
    names = [check.__name__ for check in checks]
    assert len(set(names)) == len(names) >= 20
    for check in checks:
        assert check.__name__.startswith("check_")
        assert check.__doc__ and check.__doc__.strip()


# =========================================================================== the scenarios
def test_scenarios_are_cached_and_match_their_stated_design():
    assert small_recording() is small_recording(Model())
    straight = straight_recording()
    assert straight is straight_recording()
    np.testing.assert_array_equal(straight.executed, np.tile([0.1, 0.0], (straight.steps, 1)))
    np.testing.assert_array_equal(straight.odometry, straight.executed)  # noise-free odometry
    assert not straight.collisions.any()
    travelled = np.linalg.norm(straight.poses[-1, :2] - straight.poses[0, :2])
    assert travelled == pytest.approx(0.1 * straight.steps * straight.dt, rel=1e-9)
    small = small_recording()
    assert small.steps >= 150 and small.steps > QUICK_STEPS
    assert np.ptp(small.poses[:, 2]) > 1.0  # the Braitenberg run turns


def test_scenarios_follow_the_estimators_arena():
    model = Model(arena=Arena().translated(1.0, 1.0))
    straight = straight_recording(model)
    assert straight.arena == model.arena
    assert model.arena.is_valid(straight.poses).all()
    assert not straight.collisions.any()


# =========================================================================== the pytest plugin
def test_rng_fixture_defaults_to_the_documented_seed(rng):
    np.testing.assert_array_equal(rng.random(4), np.random.default_rng(DEFAULT_SEED).random(4))


@pytest.mark.filter_zoo_seed(5)
def test_rng_fixture_seed_set_by_marker(rng):
    np.testing.assert_array_equal(rng.random(4), np.random.default_rng(5).random(4))


def test_rng_seed_option_and_marker_precedence(pytester):
    pytester.makepyfile(
        """
        import numpy as np
        import pytest

        def test_option(rng):
            np.testing.assert_array_equal(rng.random(3), np.random.default_rng(9).random(3))

        @pytest.mark.filter_zoo_seed(3)
        def test_marker_wins(rng):
            np.testing.assert_array_equal(rng.random(3), np.random.default_rng(3).random(3))

        @pytest.mark.filter_zoo_seed(-1)
        def test_bad_seed(rng):
            pass
        """
    )
    result = pytester.runpytest("--filter-zoo-seed=9", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=2, errors=1)
    result.stdout.fnmatch_lines(["*filter-zoo seed must be an int >= 0, got -1*"])


def test_default_model_and_recording_fixtures(default_model, small_recording, straight_recording):
    assert default_model == Model()
    assert small_recording is estimators.checks.small_recording()
    assert straight_recording is estimators.checks.straight_recording()


def test_plugin_import_is_light():
    code = (
        "import sys, filter_zoo.estimators.pytest_plugin; "
        "print(sorted(m for m in sys.modules if m in ('pybullet', 'filter_zoo.world.scenes.bullet', 'filter_zoo.estimators.checks', 'filterpy')))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


def test_assert_nees_consistent_accepts_chi_square_and_flags_both_kinds_of_inconsistency(rng):
    nees = stats.chi2.rvs(df=3, size=(30, 200), random_state=rng)
    low, high = assert_nees_consistent(nees)
    assert low == pytest.approx(stats.chi2.ppf(0.025, 90) / 30) and high == pytest.approx(
        stats.chi2.ppf(0.975, 90) / 30
    )
    with pytest.raises(AssertionError, match="over-confident"):
        assert_nees_consistent(2.0 * nees)
    with pytest.raises(AssertionError, match="under-confident"):
        assert_nees_consistent(0.5 * nees)
    with pytest.raises(ValueError, match="nees must have shape"):
        assert_nees_consistent(nees[0])
    with pytest.raises(ValueError, match="nees must hold non-negative"):
        assert_nees_consistent(np.full((2, 2), np.nan))


def test_assert_success_rate_is_a_one_sided_binomial_test():
    # P(X <= 40 | n = 50, p = 0.9) = 0.0245 < 0.05: significantly below 90 %.
    with pytest.raises(AssertionError, match="40/50 = 80.0% is below the required 90.0%"):
        assert_success_rate(40, 50, at_least=0.9)
    # P(X <= 42 | 50, 0.9) = 0.122: a shortfall this small is not evidence against 90 %.
    result = assert_success_rate(42, 50, at_least=0.9)
    assert result.pvalue == pytest.approx(stats.binom.cdf(42, 50, 0.9))
    with pytest.raises(AssertionError):
        assert_success_rate(44, 50, at_least=0.9, alpha=1.0)  # the literal reading: 88 % < 90 %
    assert_success_rate(np.array([True] * 45 + [False] * 5), at_least=0.9, alpha=1.0)
    with pytest.raises(ValueError, match="successes must be an integer in"):
        assert_success_rate(51, 50)
    with pytest.raises(ValueError, match="runs must be given"):
        assert_success_rate(3)


def test_assert_tracks_passes_a_tracker_and_fails_a_static_one():
    recording = straight_recording()
    rmse = assert_tracks(DeadReckoning(Model()), recording, max_rmse=1e-9)  # perfect odometry: exact
    assert rmse < 1e-9
    with pytest.raises(AssertionError, match="IgnoresOdometry position RMSE"):
        assert_tracks(IgnoresOdometry(Model()), recording, max_rmse=0.2)


def test_replay_follows_the_recording_timeline():
    recording = straight_recording()
    means, covs = replay(
        DeadReckoning(Model()), recording, tight_prior(recording.poses[0]), np.random.default_rng(0), steps=10
    )
    assert means.shape == (11, 3) and covs.shape == (11, 3, 3)
    np.testing.assert_allclose(means, recording.poses[:11], atol=1e-12)
    assert np.all(np.diff(np.trace(covs, axis1=1, axis2=2)) > 0)


# =========================================================================== the kit sees measurements
class UntaggedDeadReckoning(DeadReckoning):
    """The README's dead reckoning without its uses_measurements=False tag."""

    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        return EstimatorTags()


def test_dead_reckoning_without_its_tag_is_told_it_does_not_use_its_measurements():
    with pytest.raises(ConformanceError) as failure:
        kit.check_measurements_matter(UntaggedDeadReckoning)
    message = str(failure.value)
    assert "dead reckoning ends" in message
    assert "Detected cause: the filter does not use its measurements" in message
    assert "uses_measurements=False" in message


def test_tagged_dead_reckoning_skips_the_measurement_check_and_the_report_says_so():
    with pytest.raises(CheckSkipped, match="tagged uses_measurements=False"):
        kit.check_measurements_matter(DeadReckoning)
    report = check_estimator(DeadReckoning)
    outcomes = {result.check: result.outcome for result in report.results}
    assert outcomes["check_measurements_matter"] == "skipped"
    assert "1 skipped" in str(report)


@pytest.mark.parametrize("name", ["ekf", "pf"])
def test_built_in_filters_pull_an_offset_prior_back(name):
    kit.check_measurements_matter(name)


def test_a_textbook_ungated_ekf_from_the_readme_is_told_about_outlier_beams():
    """The straight run passes; the turning run fails, and the message names grazing beams and the gate."""
    kit.check_tracks_straight_run(TextbookEKF)
    with pytest.raises(ConformanceError) as failure:
        kit.check_tracks_small_run(TextbookEKF)
    message = str(failure.value)
    assert "Detected cause: outlier beams" in message
    assert "chi2.ppf(0.99, 1)" in message
    assert "sign" not in message  # the turn direction is not blamed
    # The suggested fix, a per-beam chi-square(1) gate at 0.99, makes it pass.
    kit.check_tracks_small_run(lambda: TextbookEKF(Model(), gate=float(stats.chi2.ppf(0.99, 1))))


def test_tracking_tolerances_come_from_the_references_on_the_same_recording():
    model = Model()
    reference, reckoned = _reference_errors(model, "small")
    assert 0 < reference < reckoned  # the EKF beats dead reckoning on the turning run
    assert tracking_tolerance(model, "small") == pytest.approx(TOLERANCE_FACTOR * reckoned)
    # Noise-free odometry: dead reckoning is exact, so the prior's own spread sets the floor.
    assert tracking_tolerance(model, "straight") == TIGHT_POSITION_STD
    with pytest.raises(ValueError, match="kind must be 'small' or 'straight', got 'long'"):
        tracking_tolerance(model, "long")


class CrashesInPredict(DeadReckoning):
    def _predict(self, u: float, w: float, dt: float) -> None:
        table = [0.0, 1.0]
        self._mean = self._mean + table[5]


def test_a_crash_shows_its_type_message_and_the_estimators_own_line_without_an_unrelated_hint():
    with pytest.raises(ConformanceError) as failure:
        kit.check_clone_is_fresh(CrashesInPredict)
    message = str(failure.value)
    assert "the estimator raised IndexError: list index out of range" in message
    line = inspect.getsourcelines(CrashesInPredict._predict)[1] + 2
    assert f"at {__file__}:{line} in _predict: self._mean = self._mean + table[5]" in message
    assert "How to fix" not in message


# =========================================================================== expected failures
def test_expected_failures_become_strict_xfail_cases_with_their_reason():
    reason = "dead reckoning by design"
    marker = parametrize_with_checks([UntaggedDeadReckoning], expected_failures={"check_measurements_matter": reason})
    cases = {case.id: case for case in marker.mark.args[1]}
    (xfail,) = cases["UntaggedDeadReckoning-check_measurements_matter"].marks
    assert xfail.name == "xfail"
    assert xfail.kwargs == {"reason": reason, "raises": ConformanceError, "strict": True}
    assert not cases["UntaggedDeadReckoning-check_heading_wrapped"].marks
    with pytest.raises(ValueError, match="expected_failures names no check 'check_flies'"):
        parametrize_with_checks(["pf"], expected_failures={"check_flies": "no"})
    with pytest.raises(ValueError, match="must be a non-empty reason"):
        parametrize_with_checks(["pf"], expected_failures={"check_heading_wrapped": ""})


def test_check_estimator_reports_expected_failures_and_unexpected_passes():
    reason = "dead reckoning by design"
    report = check_estimator(UntaggedDeadReckoning, expected_failures={"check_measurements_matter": reason})
    result = {r.check: r for r in report.results}["check_measurements_matter"]
    assert report.passed and result.outcome == "xfailed" and reason in result.message
    with pytest.raises(ConformanceError, match="passed although expected to fail"):
        check_estimator(DeadReckoning, expected_failures={"check_heading_wrapped": "thought it was broken"})


@parametrize_with_checks([UntaggedDeadReckoning], expected_failures={"check_measurements_matter": "by design"})
def test_expected_failures_run_through_pytest(estimator, check):
    check(estimator)


# =========================================================================== tags in the kit
class DefaultFailsItsConstraint(DeadReckoning):
    _parameter_constraints = {"noise_scale": [Interval(float, 2.0, None)]}


class ClaimsParticles(DeadReckoning):
    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        return dataclasses.replace(super().estimator_tags(), holds_particles=True)


def test_the_kit_reads_declared_constraints_and_tags():
    with pytest.raises(ConformanceError, match="default parameters fail their own declared constraints.*noise_scale"):
        kit.check_class_attributes(DefaultFailsItsConstraint)
    with pytest.raises(ConformanceError, match="tagged holds_particles=True but particles is None"):
        kit.check_particles(ClaimsParticles)
