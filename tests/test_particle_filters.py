"""The particle-filter family on hand-made inputs: rules, moments, estimates, recovery, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from amcl_configs import AMCL_AS_WRITTEN
from scipy import stats

from filter_zoo.estimators import GaussianPrior, Model, UniformPrior, make
from filter_zoo.estimators.particle.amcl import AdaptiveMonteCarloLocalization, kld_bound, occupied_bins
from filter_zoo.estimators.particle.assignment import AssignmentParticleFilter, replace_unlikely, replacement_threshold
from filter_zoo.estimators.particle.resampling import effective_sample_size
from filter_zoo.estimators.particle.sir import ParticleFilter, tempering_exponent
from filter_zoo.world.kinematics import wrap_angle
from filter_zoo.world.sensors.noise import BeamMixtureNoise, GaussianRangeNoise, OdometryNoise, StudentTRangeNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder

NAMES = ("pf-seed", "pf", "amcl")
MODEL = Model()
# Inside the default arena's only cylinder (centre (0.5, 0.6), radius 0.3): never a valid pose.
INSIDE_CYLINDER = np.array([0.5, 0.6, 0.0])
TIGHT = np.diag([1e-4, 1e-4, 1e-4])


#: amcl updates on every scan in the family's tests, as the others do (its ROS thresholds skip small moves).
EVERY_SCAN = {"amcl": {"update_min_d": -1.0, "update_min_a": -1.0}}


def _reset(name: str, prior=None, seed: int = 0, **params):
    estimator = make(name, MODEL, **{**EVERY_SCAN.get(name, {}), **params})
    estimator.reset(prior if prior is not None else UniformPrior(), np.random.default_rng(seed))
    return estimator


def _place(estimator, poses: np.ndarray, weights: np.ndarray | None = None) -> None:
    """Put hand-made particles into a reset filter."""
    estimator.poses = np.array(poses, dtype=float)
    if weights is None:
        weights = np.full(len(poses), 1.0 / len(poses))
    with np.errstate(divide="ignore"):
        estimator.log_weights = np.log(np.asarray(weights, dtype=float))


def _interval_check(sample: np.ndarray, mean: float, std: float) -> None:
    """Sample mean within 4 standard errors; sample variance inside the 99.9 % chi-square band."""
    n = len(sample)
    assert abs(sample.mean() - mean) < 4 * std / math.sqrt(n), (sample.mean(), mean)
    statistic = (n - 1) * sample.var(ddof=1) / std**2
    assert stats.chi2.ppf(0.0005, n - 1) < statistic < stats.chi2.ppf(0.9995, n - 1), (sample.std(ddof=1), std)


# ---------------------------------------------------------------- pf-seed resampling rule
def test_seed_rule_replaces_exactly_the_particles_below_mean_minus_eta_std():
    weights = np.array([0.4, 0.3, 0.2, 0.06, 0.04, 0.0])
    # mean 1/6, population std 0.14636 -> threshold 0.16667 - 0.07318 = 0.09349
    assert replacement_threshold(weights, 0.5) == pytest.approx(1 / 6 - 0.5 * np.sqrt(np.mean(weights**2) - 1 / 36))
    poses = np.arange(18, dtype=float).reshape(6, 3)
    new_poses, new_weights, replaced = replace_unlikely(poses, weights, 0.5, np.random.default_rng(0))
    np.testing.assert_array_equal(replaced, [False, False, False, True, True, True])
    np.testing.assert_array_equal(new_poses[:3], poses[:3])
    for row in new_poses[3:]:
        assert any((row == poses[i]).all() for i in range(3))  # a copy of a survivor
    np.testing.assert_allclose(new_weights, [0.4, 0.3, 0.2, 0.1 / 3, 0.1 / 3, 0.1 / 3])
    np.testing.assert_array_equal(poses, np.arange(18, dtype=float).reshape(6, 3))  # input untouched


def test_seed_rule_draws_sources_in_proportion_to_weight():
    weights = np.array([0.4, 0.3, 0.2, 0.06, 0.04, 0.0])
    poses = np.arange(6, dtype=float)[:, None].repeat(3, axis=1)
    rng = np.random.default_rng(5)
    counts = np.zeros(3)
    for _ in range(2000):
        new_poses, _, _ = replace_unlikely(poses, weights, 0.5, rng)
        counts += np.bincount(new_poses[3:, 0].astype(int), minlength=3)[:3]
    assert counts.sum() == 6000
    assert stats.chisquare(counts, 6000 * np.array([0.4, 0.3, 0.2]) / 0.9).pvalue > 1e-3


def test_seed_rule_below_zero_threshold_replaces_only_the_invalid_particles():
    # One-hot weights over 10 particles: mean 0.1, std 0.3, threshold 0.1 - 0.15 < 0. No positive
    # weight is below it, but the nine zero-weight (invalid) particles are still removed, as the
    # assignment's part (e) says, each re-drawn as a copy of the only survivor.
    weights = np.zeros(10)
    weights[4] = 1.0
    assert replacement_threshold(weights, 0.5) == pytest.approx(-0.05)
    poses = np.random.default_rng(0).normal(size=(10, 3))
    new_poses, new_weights, replaced = replace_unlikely(poses, weights, 0.5, np.random.default_rng(1))
    np.testing.assert_array_equal(replaced, weights == 0)
    np.testing.assert_array_equal(new_poses, np.repeat(poses[4:5], 10, axis=0))
    # The copies share the weight the replaced particles held (none): the estimate is unchanged.
    np.testing.assert_array_equal(new_weights, weights)

    # Uneven but all positive: the threshold is negative and nothing at all is replaced.
    positive = np.array([0.91] + [0.01] * 9)
    assert replacement_threshold(positive, 0.5) < 0
    same_poses, same_weights, none = replace_unlikely(poses, positive, 0.5, np.random.default_rng(1))
    assert not none.any()
    np.testing.assert_array_equal(same_poses, poses)
    np.testing.assert_array_equal(same_weights, positive)


def test_seed_threshold_is_non_positive_exactly_when_ess_at_most_n_eta2_over_1_plus_eta2():
    rng = np.random.default_rng(2)
    agreements = 0
    for _ in range(500):
        weights = rng.gamma(rng.uniform(0.05, 3.0), size=40)
        weights /= weights.sum()
        eta = rng.uniform(0.2, 2.0)
        predicted = effective_sample_size(weights) <= 40 * eta**2 / (1 + eta**2)
        assert (replacement_threshold(weights, eta) <= 1e-15) == predicted
        agreements += predicted
    assert 0 < agreements < 500  # both regimes were exercised


def test_seed_filter_replaces_invalid_particle_by_a_valid_copy():
    estimator = _reset("pf-seed", seed=3)
    truth = np.array([-1.0, -1.0, 0.3])
    poses = np.vstack([truth + [0.01 * i, 0.0, 0.0] for i in range(9)] + [INSIDE_CYLINDER])
    _place(estimator, poses)
    estimator.update(MODEL.expected_ranges(truth))
    assert estimator.counters["replaced"] == 1
    assert MODEL.arena.is_valid(estimator.particles.poses).all()
    assert any(np.allclose(estimator.particles.poses[9], poses[i]) for i in range(9))


@pytest.mark.parametrize("eta", [0.5, 50.0])
def test_seed_filter_always_removes_every_invalid_particle(eta):
    # eta = 50 puts the mean - eta*std threshold far below zero (the rule is off): the invalid
    # particles must go all the same, and nothing else may.
    estimator = _reset("pf-seed", seed=4, eta=eta)
    truth = np.array([-1.0, -1.0, 0.3])
    rng = np.random.default_rng(9)
    valid = truth + rng.normal(0.0, 0.05, size=(30, 3))
    outside = np.array([[3.0, 0.0, 0.0], [0.0, -2.5, 1.0], [1.9, 1.95, 0.0]])
    poses = np.vstack([valid, [INSIDE_CYLINDER] * 7, outside])
    _place(estimator, poses)
    invalid = ~MODEL.arena.is_valid(poses)
    assert invalid.sum() == 10
    estimator.update(MODEL.expected_ranges(truth))
    after = estimator.particles
    assert MODEL.arena.is_valid(after.poses).all()
    for row in after.poses[invalid]:
        assert any(np.array_equal(row, pose) for pose in valid)  # re-drawn as a copy of a valid particle
    if eta == 50.0:
        assert estimator.counters["replaced"] == 10
        np.testing.assert_array_equal(after.poses[~invalid], poses[~invalid])


def test_soft_validity_penalises_instead_of_removing():
    valid = np.array([-1.0, -1.0, 0.3])
    poses = np.vstack([valid, INSIDE_CYLINDER])
    scan = MODEL.expected_ranges(np.array([-1.0, -0.9, 0.3]))
    # eta large enough that the threshold is negative: the weights stay as assigned.
    estimator = _reset("pf-seed", soft_validity=1.0, invalid_penalty=0.1, eta=50.0)
    _place(estimator, poses)
    estimator.update(scan)
    expected = MODEL.expected_ranges(poses)
    log_likelihood = -0.5 * (((np.minimum(scan, 3.5) - np.minimum(expected, 3.5)) / 0.8) ** 2).sum(axis=1)
    weights = estimator.particles.weights
    assert weights[1] / weights[0] == pytest.approx(0.1 * math.exp(log_likelihood[1] - log_likelihood[0]), rel=1e-9)

    hard = _reset("pf-seed", soft_validity=0.0, eta=50.0)
    _place(hard, poses)
    hard.update(scan)
    np.testing.assert_array_equal(hard.particles.weights, [1.0, 0.0])


def test_soft_validity_keeps_each_invalid_particle_with_its_probability():
    estimator = _reset("pf-seed", soft_validity=0.3, eta=50.0, seed=8)
    poses = np.vstack([[-1.0, -1.0, 0.0]] + [INSIDE_CYLINDER] * 2000)
    _place(estimator, poses)
    estimator.update(MODEL.expected_ranges(poses[0]))
    kept = int((estimator.particles.weights[1:] > 0).sum())
    assert stats.binomtest(kept, 2000, 0.3).pvalue > 1e-3


# ---------------------------------------------------------------- motion model moments
def test_sir_motion_moments_match_the_odometry_noise():
    u, dt, count = 0.2, 0.1, 20000
    estimator = _reset("pf", GaussianPrior([0, 0, 0], TIGHT), particle_count=count, seed=4)
    _place(estimator, np.zeros((count, 3)))
    estimator.predict(u, 0.0, dt)
    moved = estimator.particles.poses
    std_u, std_w = MODEL.odometry.std(u, 0.0)
    # Straight ahead: x = u_i dt cos-ish to second order; theta = w_i dt exactly.
    _interval_check(moved[:, 0], u * dt, float(std_u) * dt)
    _interval_check(moved[:, 2], 0.0, float(std_w) * dt)

    turning = _reset("pf", GaussianPrior([0, 0, 0], TIGHT), particle_count=count, seed=5)
    _place(turning, np.zeros((count, 3)))
    turning.predict(u, 0.8, dt)
    _, std_w = MODEL.odometry.std(u, 0.8)
    _interval_check(turning.particles.poses[:, 2], 0.8 * dt, float(std_w) * dt)


def _noiseless_seed(heading_source: str, count: int = 4, seed: int = 0):
    """pf-seed with no motion noise at all (zero fraction and zero floors), so a step is exact."""
    model = Model(odometry=OdometryNoise(0.1, 0.1, 0.0, 0.0))
    estimator = make("pf-seed", model, heading_source=heading_source, motion_noise=0.0, particle_count=count)
    estimator.reset(UniformPrior(), np.random.default_rng(seed))
    return estimator


def test_seed_truth_heading_step_is_the_assignments_update_in_its_own_frame():
    # The assignment (Exercise 3 (c)): x += dx sin(theta_a), y += dx cos(theta_a), theta += dtheta,
    # with theta_a measured from +y, clockwise (Webots). This package's theta is from +x,
    # anticlockwise, so theta_a = pi/2 - theta and the assignment's dtheta = -w dt.
    estimator = _noiseless_seed("truth")
    start = np.array([[0.2, -0.4, 2.0], [-1.0, 1.0, -0.5], [1.2, 0.3, 3.0], [0.0, -1.5, 0.0]])
    _place(estimator, start)
    true_heading, u, w, dt = 0.9, 0.3, 0.4, 0.1
    estimator.predict(u, w, dt, truth_heading=true_heading)
    moved = estimator.particles.poses

    dx = u * dt  # 0.03 m
    theta_a = math.pi / 2 - true_heading  # 0.6708 rad from +y, clockwise
    # By hand: sin(0.6708) = 0.62161, cos(0.6708) = 0.78333 -> (+0.018648, +0.023500) for every particle.
    assert dx * math.sin(theta_a) == pytest.approx(0.018648, abs=1e-6)
    assert dx * math.cos(theta_a) == pytest.approx(0.023500, abs=1e-6)
    np.testing.assert_allclose(moved[:, 0], start[:, 0] + dx * math.sin(theta_a), atol=1e-15)
    np.testing.assert_allclose(moved[:, 1], start[:, 1] + dx * math.cos(theta_a), atol=1e-15)
    # Each particle's own heading turns by dtheta; in the assignment's frame by -w dt.
    own_a = math.pi / 2 - start[:, 2]
    np.testing.assert_allclose(wrap_angle(math.pi / 2 - moved[:, 2]), wrap_angle(own_a - w * dt), atol=1e-12)
    assert estimator.diagnostics().get("missing_truth_headings", 0) == 0


def test_seed_truth_heading_source_uses_the_heading_given_at_each_step():
    estimator = _noiseless_seed("truth")
    _place(estimator, np.zeros((4, 3)))
    for heading in (0.0, math.pi / 2, -2.0):
        before = estimator.particles.poses
        estimator.predict(0.2, 0.0, 0.5, truth_heading=heading)
        step = estimator.particles.poses - before
        np.testing.assert_allclose(
            step[:, :2], np.tile([0.1 * math.cos(heading), 0.1 * math.sin(heading)], (4, 1)), atol=1e-15
        )
    # A plain predict (no true heading) dead-reckons from the last one given, and is counted.
    before = estimator.particles.poses
    estimator.predict(0.2, 1.0, 0.5)
    np.testing.assert_allclose(
        (estimator.particles.poses - before)[0, :2], [0.1 * math.cos(-2.0), 0.1 * math.sin(-2.0)]
    )
    assert estimator.shared_heading == pytest.approx(-1.5)
    assert estimator.diagnostics()["missing_truth_headings"] == 1


def test_seed_odometry_heading_source_starts_at_the_true_start_heading_then_dead_reckons():
    estimator = _noiseless_seed("odometry")
    _place(estimator, np.zeros((4, 3)))
    estimator.predict(0.2, 0.4, 0.5, truth_heading=1.1)  # the odometry frame's start heading
    np.testing.assert_allclose(
        estimator.particles.poses[:, :2], np.tile([0.1 * math.cos(1.1), 0.1 * math.sin(1.1)], (4, 1))
    )
    assert estimator.shared_heading == pytest.approx(1.3)
    before = estimator.particles.poses
    estimator.predict(0.2, 0.0, 0.5, truth_heading=-3.0)  # later true headings are not used
    np.testing.assert_allclose(
        (estimator.particles.poses - before)[:, :2], np.tile([0.1 * math.cos(1.3), 0.1 * math.sin(1.3)], (4, 1))
    )
    assert estimator.diagnostics().get("missing_truth_headings", 0) == 0


@pytest.mark.parametrize("prior_heading", [0.7, -2.5])
def test_seed_odometry_heading_without_truth_starts_at_the_prior_heading_with_the_stated_noise(prior_heading):
    u, dt, count = 0.2, 0.1, 20000
    estimator = _reset(
        "pf-seed", GaussianPrior([0, 0, prior_heading], TIGHT), particle_count=count, seed=6, heading_source="odometry"
    )
    headings = np.random.default_rng(0).uniform(-np.pi, np.pi, count)
    start = np.column_stack((np.zeros(count), np.zeros(count), headings))
    _place(estimator, start)
    estimator.predict(u, 0.0, dt)
    moved = estimator.particles.poses
    position_std = (0.3 * u + MODEL.odometry.speed_floor) * dt
    # Every particle moves along the odometry's heading, whatever its own heading.
    _interval_check(moved[:, 0], u * dt * math.cos(prior_heading), position_std)
    _interval_check(moved[:, 1], u * dt * math.sin(prior_heading), position_std)
    _interval_check(wrap_angle(moved[:, 2] - headings), 0.0, MODEL.odometry.turn_floor * dt)
    assert estimator.shared_heading == pytest.approx(prior_heading)


def test_seed_motion_with_particle_heading_moves_along_each_heading():
    estimator = _noiseless_seed("particle")
    start = np.array([[0.0, 0.0, 2.0], [0.5, 0.5, -1.0], [0.0, 0.0, 0.0], [1.0, -1.0, 3.0]])
    _place(estimator, start)
    estimator.predict(0.2, 0.0, 0.5, truth_heading=0.3)  # ignored by this source
    step = estimator.particles.poses - start
    np.testing.assert_allclose(step[:, 0], 0.1 * np.cos(start[:, 2]), atol=1e-15)
    np.testing.assert_allclose(step[:, 1], 0.1 * np.sin(start[:, 2]), atol=1e-15)


def test_seed_uniform_prior_starts_odometry_heading_at_zero_and_integrates_it():
    estimator = _reset("pf-seed", heading_source="odometry")
    assert estimator.shared_heading == 0.0
    for _ in range(5):
        estimator.predict(0.1, 0.4, 0.5)
    assert estimator.shared_heading == pytest.approx(1.0)


@pytest.mark.parametrize(("source", "wants"), [("truth", True), ("odometry", True), ("particle", False)])
def test_trial_runner_passes_the_true_heading_only_to_sources_that_want_it(source, wants):
    from filter_zoo.comparisons.scenarios import get_scenario
    from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, run_trial

    scenario = get_scenario("global").with_duration(2.0)
    recording = scenario.simulate(seed=3)
    estimator = make("pf-seed", scenario.model(), heading_source=source)
    assert estimator.wants_truth_heading is wants
    result = run_trial(scenario, EstimatorConfig("pf-seed", {"heading_source": source}), recording, seed=1)
    assert result.ok, result.error
    missing = result.diagnostics.get("missing_truth_headings", np.zeros(1))
    assert np.nan_to_num(missing).max() == 0


@pytest.mark.parametrize("value", [math.nan, math.inf, "north", np.array([0.1, 0.2]), True])
def test_seed_rejects_a_bad_truth_heading_and_changes_nothing(value):
    estimator = _reset("pf-seed", seed=2)
    before = estimator.particles.poses
    with pytest.raises(ValueError, match="truth_heading"):
        estimator.predict(0.1, 0.0, 0.1, truth_heading=value)
    np.testing.assert_array_equal(estimator.particles.poses, before)


# ---------------------------------------------------------------- estimate
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(
    ("u", "w", "dt"), [(0.0, 5.0, 1e308), (1e308, 0.0, 10.0), (1e200, 0.0, 1.0), (0.2, 1e308, 2.0)]
)
def test_an_absurd_predict_is_undone_and_counted_never_nan(name, u, w, dt):
    # Finite but absurd odometry overflows the motion (inf or NaN poses, or moments that would
    # overflow): the step is undone, counted in failed_steps, and the estimate stays finite.
    estimator = _reset(name, GaussianPrior([-1.0, -1.0, 0.3], TIGHT), seed=1)
    estimator.update(MODEL.expected_ranges(np.array([-1.0, -1.0, 0.3])))
    before = estimator.particles
    estimate = estimator.estimate()
    estimator.predict(u, w, dt)
    after = estimator.estimate()
    assert np.isfinite(after.mean).all() and np.isfinite(after.cov).all()
    np.testing.assert_array_equal(after.mean, estimate.mean)
    np.testing.assert_array_equal(estimator.particles.poses, before.poses)
    assert estimator.diagnostics()["failed_steps"] == 1
    # The filter goes on normally afterwards.
    estimator.predict(0.1, 0.0, 0.1)
    estimator.update(MODEL.expected_ranges(np.array([-0.99, -1.0, 0.3])))
    assert np.isfinite(estimator.estimate().mean).all()
    assert estimator.diagnostics()["failed_steps"] == 1


@pytest.mark.parametrize("name", NAMES)
def test_estimate_is_weighted_mean_with_circular_heading(name):
    estimator = _reset(name)
    poses = np.array([[1.0, 0.0, np.pi - 0.1], [3.0, 1.0, -np.pi + 0.1]])
    _place(estimator, poses, [0.25, 0.75])
    estimate = estimator.estimate()
    heading = math.atan2(-0.5 * math.sin(0.1), -math.cos(0.1))
    np.testing.assert_allclose(estimate.mean, [2.5, 0.75, heading], atol=1e-12)
    residual_heading = np.array([wrap_angle(np.pi - 0.1 - heading), wrap_angle(-np.pi + 0.1 - heading)])
    residuals = np.column_stack(([-1.5, 0.5], [-0.75, 0.25], residual_heading))
    expected_cov = (residuals * np.array([0.25, 0.75])[:, None]).T @ residuals
    np.testing.assert_allclose(estimate.cov, expected_cov, atol=1e-12)
    assert estimate.cov[0, 0] == pytest.approx(0.75)


@pytest.mark.parametrize("name", NAMES)
def test_particles_are_copies_with_normalised_weights(name):
    estimator = _reset(name)
    particles = estimator.particles
    assert particles.weights.sum() == pytest.approx(1.0)
    particles.poses[:] = 99.0
    particles.weights[:] = 0.0
    assert not (estimator.particles.poses == 99.0).any()
    assert estimator.particles.weights.sum() == pytest.approx(1.0)
    assert estimator.diagnostics()["particles"] == len(particles.poses)


# ---------------------------------------------------------------- degeneracy
@pytest.mark.parametrize("name", NAMES)
def test_all_invalid_particles_recover_from_the_prior(name):
    estimator = _reset(name, seed=11)
    count = estimator.particles.poses.shape[0]
    _place(estimator, np.tile(INSIDE_CYLINDER, (count, 1)))
    truth = np.array([-1.2, 0.8, 1.0])
    estimator.update(MODEL.expected_ranges(truth))
    assert estimator.counters["recoveries"] == 1
    assert MODEL.arena.is_valid(estimator.particles.poses).all()
    estimate = estimator.estimate()
    assert np.isfinite(estimate.mean).all() and np.isfinite(estimate.cov).all()


@pytest.mark.parametrize("name", NAMES)
def test_impossible_prior_falls_back_to_equal_weights_without_nan(name):
    # Every draw of this prior lies inside the cylinder: even re-drawn particles are impossible.
    estimator = _reset(name, GaussianPrior(INSIDE_CYLINDER, TIGHT * 1e-2), seed=12)
    for _ in range(3):
        estimator.update(MODEL.expected_ranges(np.array([-1.0, -1.0, 0.0])))
        estimator.predict(0.1, 0.0, 0.1)
    assert estimator.counters["recoveries"] == 3
    assert estimator.counters["uniform_weight_resets"] == 3
    estimate = estimator.estimate()
    assert np.isfinite(estimate.mean).all() and np.isfinite(estimate.cov).all()
    np.testing.assert_allclose(estimator.particles.weights, 1.0 / len(estimator.particles.weights))


# ---------------------------------------------------------------- bad input
def _snapshot(estimator):
    particles = estimator.particles
    return particles.poses, particles.weights, estimator.rng.bit_generator.state, dict(estimator.counters)


BAD_CALLS = [
    ("update", (np.ones(4),), "ranges"),
    ("update", (np.array([1.0, np.nan, 1.0, 1.0, 1.0]),), "ranges"),
    ("update", (np.array([1.0, -0.1, 1.0, 1.0, 1.0]),), "ranges"),
    ("predict", (0.1, 0.0, 0.0), "dt"),
    ("predict", (0.1, 0.0, -0.1), "dt"),
    ("predict", (np.nan, 0.0, 0.1), "u"),
    ("predict", (0.1, np.inf, 0.1), "w"),
    ("predict", (0.1, 0.0, np.nan), "dt"),
]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(("verb", "arguments", "argument"), BAD_CALLS)
def test_bad_input_raises_naming_the_argument_and_changes_nothing(name, verb, arguments, argument):
    estimator = _reset(name, seed=13)
    estimator.update(MODEL.expected_ranges(np.array([-1.0, -1.0, 0.0])))
    before = _snapshot(estimator)
    with pytest.raises(ValueError, match=argument):
        getattr(estimator, verb)(*arguments)
    after = _snapshot(estimator)
    np.testing.assert_array_equal(after[0], before[0])
    np.testing.assert_array_equal(after[1], before[1])
    assert after[2] == before[2]
    assert after[3] == before[3]


@pytest.mark.parametrize(
    ("name", "params", "field"),
    [
        ("pf", {"particle_count": 0}, "particle_count"),
        ("pf", {"resampler": "fancy"}, "resampler"),
        ("pf", {"resample_threshold": 2.0}, "resample_threshold"),
        ("pf-seed", {"sigma": 0.0}, "sigma"),
        ("pf-seed", {"heading_source": "compass"}, "heading_source"),
        ("pf-seed", {"soft_validity": 1.5}, "soft_validity"),
        ("pf-seed", {"invalid_penalty": 0.0}, "invalid_penalty"),
        ("pf-seed", {"motion_noise": -0.1}, "motion_noise"),
        ("amcl", {"min_particles": 10, "max_particles": 5}, "max_particles"),
        ("amcl", {"recovery_alpha_slow": 1.5}, "recovery_alpha_slow"),
        ("amcl", {"kld_confidence": 1.0}, "kld_confidence"),
        ("amcl", {"kld_z": -0.5}, "kld_z"),
        ("amcl", {"resample_interval": 0}, "resample_interval"),
        ("amcl", {"odom_model_type": "tank"}, "odom_model_type"),
        ("amcl", {"laser_model_type": "sonar"}, "laser_model_type"),
        ("amcl", {"bin_size": (0.5, 0.5)}, "bin_size"),
    ],
)
def test_bad_parameters_raise_at_reset_naming_them(name, params, field):
    estimator = make(name, MODEL, **params)
    with pytest.raises(ValueError, match=field):
        estimator.reset(UniformPrior(), np.random.default_rng(0))


def test_constructors_store_parameters_and_clone():
    for cls in (AssignmentParticleFilter, ParticleFilter, AdaptiveMonteCarloLocalization):
        estimator = cls(MODEL)
        assert estimator.get_params() == cls(MODEL).get_params()
        assert not hasattr(estimator, "poses")
    assert ParticleFilter(MODEL, particle_count=50).clone().get_params()["particle_count"] == 50


# ---------------------------------------------------------------- amcl
@pytest.mark.parametrize("spread", [0.05, 0.6, 5.0])
def test_occupied_bins_counts_distinct_bins_of_each_prefix_either_way(spread):
    """The dense table and the sort give the same counts, and both equal a brute-force set of bin keys."""
    rng = np.random.default_rng(int(spread * 100))
    poses = rng.normal([0.3, -0.2, 3.0], [spread, spread, 3 * spread], (3000, 3))
    bin_size = np.array([0.5, 0.5, np.radians(10.0)])
    dense = occupied_bins(poses, bin_size)
    sorted_keys = occupied_bins(poses, bin_size, max_bins=1)  # forces the numpy.unique path
    keys = [tuple(key) for key in np.floor(poses / bin_size).astype(np.int64)]
    brute = np.array([len(set(keys[: i + 1])) for i in range(0, len(keys), 97)])
    np.testing.assert_array_equal(dense, sorted_keys)
    np.testing.assert_array_equal(dense[::97], brute)
    assert dense[0] == 1 and np.all(np.diff(dense) >= 0)


@pytest.mark.parametrize("k", [2, 3, 5, 10, 50, 500, 3000])
def test_kld_bound_is_the_chi_square_quantile_over_two_epsilon(k):
    # Wilson-Hilferty approximates chi2.ppf(0.99, k - 1) to well under 1 % for every k >= 2.
    exact = stats.chi2.ppf(0.99, k - 1) / (2 * 0.01)
    assert kld_bound(np.array([k]), 0.01, stats.norm.ppf(0.99))[0] == pytest.approx(exact, rel=0.01, abs=1.0)
    assert np.isinf(kld_bound(np.array([1]), 0.01, 2.0)[0])


def _sequential_kld_count(poses, bin_size, kld_err, z, low, high):
    """amcl's pf_update_resample loop, one particle at a time, as reference."""
    occupied = set()
    count = 0
    for pose in poses:
        count += 1
        occupied.add(tuple(np.floor(pose / bin_size).astype(int)))
        k = len(occupied)
        if k <= 1:
            limit = high
        else:
            b = 2 / (9 * (k - 1))
            limit = math.ceil((k - 1) / (2 * kld_err) * (1 - b + math.sqrt(b) * z) ** 3)
            limit = min(max(limit, low), high)
        if count > limit:
            break
    return count


@pytest.mark.parametrize("spread", [0.05, 0.3, 1.0, 3.0])
def test_kld_count_equals_amcls_sequential_loop(spread):
    estimator = _reset("amcl", seed=14, min_particles=100, max_particles=5000, kld_err=0.01, kld_confidence=0.99)
    rng = np.random.default_rng(int(spread * 100))
    candidates = np.column_stack(
        (rng.normal(0.2, spread, 5000), rng.normal(-0.3, spread, 5000), rng.normal(0, spread, 5000))
    )
    expected = _sequential_kld_count(
        candidates, np.array([0.5, 0.5, math.radians(10)]), 0.01, stats.norm.ppf(0.99), 100, 5000
    )
    assert estimator._kld_count(candidates) == expected


def test_likelihood_averages_follow_the_linear_recursion():
    estimator = _reset("amcl", recovery_alpha_slow=0.001, recovery_alpha_fast=0.1)
    log_means = np.log(np.random.default_rng(0).uniform(0.1, 10.0, 30))
    slow = fast = None
    for value in log_means:
        estimator._track_likelihood(float(value))
        mean = math.exp(value)
        slow = mean if slow is None else slow + 0.001 * (mean - slow)
        fast = mean if fast is None else fast + 0.1 * (mean - fast)
    assert math.exp(estimator._log_slow) == pytest.approx(slow, rel=1e-12)
    assert math.exp(estimator._log_fast) == pytest.approx(fast, rel=1e-12)
    assert estimator.injection_probability == pytest.approx(max(0.0, 1 - fast / slow))


def test_injection_draws_random_poses_with_probability_one_minus_fast_over_slow():
    estimator = _reset("amcl", seed=15, min_particles=5000, max_particles=5000)
    _place(estimator, np.tile([-1.0, -1.0, 0.0], (5000, 1)))
    estimator._log_slow, estimator._log_fast = 0.0, math.log(0.25)
    estimator._resample()
    injected = estimator.counters["injected"]
    assert stats.binomtest(injected, 5000, 0.75).pvalue > 1e-3
    moved = ~np.all(estimator.particles.poses == [-1.0, -1.0, 0.0], axis=1)
    assert moved.sum() == injected
    assert estimator._log_slow is None and estimator._log_fast is None  # restart after injecting
    assert estimator.injection_probability == 0.0


# ---------------------------------------------------------------- pf specifics
@pytest.mark.parametrize(
    "noise",
    [StudentTRangeNoise(0.05, 3.0), BeamMixtureNoise(), GaussianRangeNoise(0.2)],
    ids=["student-t", "beam-mixture", "gaussian"],
)
def test_sir_weights_use_the_models_own_range_noise(noise):
    model = Model(rangefinder=Rangefinder(noise=noise))
    estimator = ParticleFilter(model, particle_count=3, resample_threshold=0.0, wide_ess=0.0)  # exact likelihood
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    poses = np.array([[-1.0, -1.0, 0.3], [-1.05, -0.95, 0.35], [1.2, -1.3, 2.0]])
    _place(estimator, poses)
    scan = model.expected_ranges(np.array([-1.02, -1.0, 0.31]))
    estimator.update(scan)
    readings = np.minimum(scan, 3.5)
    log_likelihood = noise.logpdf(readings, np.minimum(model.expected_ranges(poses), 3.5)).sum(axis=1)
    expected = np.exp(log_likelihood - log_likelihood.max())
    np.testing.assert_allclose(estimator.particles.weights, expected / expected.sum(), rtol=1e-9)


def test_sir_weights_accumulate_between_resamples():
    estimator = _reset("pf", particle_count=2, resample_threshold=0.0)
    poses = np.array([[-1.0, -1.0, 0.3], [-1.03, -1.0, 0.3]])
    _place(estimator, poses)
    scan = MODEL.expected_ranges(poses[0])
    estimator.update(scan)
    once = estimator.particles.weights
    estimator.update(scan)
    twice = estimator.particles.weights
    # Two identical scans: the weight ratio squares.
    assert twice[1] / twice[0] == pytest.approx((once[1] / once[0]) ** 2, rel=1e-9)
    assert estimator.counters["resamples"] == 0


def test_sir_resamples_only_when_ess_below_threshold():
    scan = MODEL.expected_ranges(np.array([-1.0, -1.0, 0.3]))
    # A wide count no larger than particle_count keeps the count fixed at 500.
    never = _reset("pf", particle_count=500, wide_particle_count=500, resample_threshold=0.0)
    always = _reset("pf", particle_count=500, wide_particle_count=500, resample_threshold=1.0)
    for estimator in (never, always):
        estimator.update(scan)
    assert never.counters["resamples"] == 0
    assert always.counters["resamples"] == 1
    # After resampling the weights are equal and the set is drawn from the weighted particles.
    np.testing.assert_allclose(always.particles.weights, 1 / 500)
    default = _reset("pf", particle_count=500, wide_particle_count=500, wide_ess=0.0)
    default.update(scan)
    assert default.counters["resamples"] == 1  # a uniform prior against a sharp scan: ESS far below N/2


@pytest.mark.parametrize("resampler", ["stratified", "residual", "multinomial"])
def test_sir_accepts_every_scheme_and_a_callable(resampler):
    scan = MODEL.expected_ranges(np.array([-1.0, -1.0, 0.3]))
    estimator = _reset("pf", particle_count=300, wide_particle_count=300, wide_ess=0.0, resampler=resampler)
    estimator.update(scan)
    assert estimator.counters["resamples"] == 1
    calls = []

    def keep_heaviest(weights, rng, count=None):
        calls.append(len(weights))
        return np.full(len(weights) if count is None else count, int(np.argmax(weights)))

    custom = _reset("pf", particle_count=300, wide_particle_count=300, wide_ess=0.0, resampler=keep_heaviest)
    custom.update(scan)
    assert calls == [300]
    assert len(np.unique(custom.particles.poses, axis=0)) == 1


def test_tempering_exponent_keeps_the_target_effective_sample_size():
    rng = np.random.default_rng(11)
    log_weights = np.full(1000, -math.log(1000))
    log_likelihood = -0.5 * (rng.normal(size=1000) / 0.05) ** 2
    log_likelihood[:10] = -np.inf  # off the map: stays impossible at any beta
    beta = tempering_exponent(log_weights, log_likelihood, 300.0)
    assert 0 < beta < 1

    def ess(b):
        with np.errstate(invalid="ignore"):
            combined = np.where(np.isinf(log_likelihood), -np.inf, b * log_likelihood)
        return effective_sample_size(np.exp(combined - combined.max()))

    assert ess(beta) == pytest.approx(300.0, rel=1e-6)
    assert ess(min(1.0, beta * 1.01)) < 300.0
    # A likelihood that already keeps the target is used whole.
    assert tempering_exponent(log_weights, 0.01 * rng.normal(size=1000), 300.0) == 1.0


def test_pf_is_wide_and_tempered_from_a_uniform_prior_and_sheds_particles_once_narrow():
    truth = np.array([-1.0, -1.0, 0.3])
    scan = MODEL.expected_ranges(truth)
    estimator = _reset("pf", seed=12)
    assert estimator.particle_total == 10000
    estimator.update(scan)
    info = estimator.diagnostics()
    assert info["tempered_updates"] == 1
    # The tempered scan keeps an effective sample size of at least 0.5 N (it may then resample).
    assert info["particles"] == 10000
    # A narrow set (spread 0.02 m) is neither tempered nor kept wide: it drops to 2000 at once.
    _place(estimator, truth + np.random.default_rng(1).normal(0.0, 0.01, size=(10000, 3)))
    estimator.update(scan)
    info = estimator.diagnostics()
    assert info["tempered_updates"] == 1
    assert info["particles"] == 2000


def test_pf_tempered_update_weights_are_the_likelihood_to_the_power_beta():
    truth = np.array([-1.0, -1.0, 0.3])
    scan = MODEL.expected_ranges(truth)
    estimator = _reset("pf", seed=13, particle_count=400, wide_particle_count=400, resample_threshold=0.0)
    poses = estimator.particles.poses
    log_likelihood = estimator._scan_log_likelihood(scan)
    beta = tempering_exponent(estimator.log_weights, log_likelihood, 0.5 * 400)
    assert beta < 1
    estimator.update(scan)
    np.testing.assert_array_equal(estimator.particles.poses, poses)
    with np.errstate(invalid="ignore"):
        expected = np.exp(
            np.where(np.isinf(log_likelihood), -np.inf, beta * log_likelihood)
            - (beta * log_likelihood[np.isfinite(log_likelihood)]).max()
        )
    np.testing.assert_allclose(estimator.particles.weights, expected / expected.sum(), rtol=1e-9, atol=1e-300)
    assert effective_sample_size(estimator.particles.weights) == pytest.approx(200.0, rel=1e-6)


def test_amcl_particle_count_adapts_to_the_spread():
    from filter_zoo.world.simulation import simulate

    recording = simulate(seed=3, ray_caster="analytic", duration=8.0)
    estimator = AdaptiveMonteCarloLocalization(MODEL, **AMCL_AS_WRITTEN)
    estimator.reset(UniformPrior(), np.random.default_rng(3))
    estimator.update(recording.ranges[0])
    # Spread over the whole arena the candidates occupy well over a thousand bins, whose bound
    # (about 6e4 for k = 1000) is far above max_particles.
    assert kld_bound(np.array([1000]), 0.01, stats.norm.ppf(0.99))[0] > 5000
    counts = [estimator.diagnostics()["particles"]]
    for k in range(recording.steps):
        estimator.predict(*recording.odometry[k], recording.dt)
        estimator.update(recording.ranges[k + 1])
        counts.append(estimator.diagnostics()["particles"])
    assert counts[0] == 5000
    # Once converged the cloud fits in a few bins: k = 2 asks for 330, so the count falls below 1000.
    assert min(counts[-40:]) < 1000
    assert np.hypot(*(estimator.estimate().mean[:2] - recording.poses[-1, :2])) < 0.2
