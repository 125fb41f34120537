"""The motion and measurement model objects every built-in estimator is driven by."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from amcl_configs import AMCL_AS_WRITTEN
from office_world import office_model
from pinned_references import needs_pinned_arithmetic, pinned_runs_fixture
from scipy import stats

from filter_zoo.estimators import registry
from filter_zoo.estimators.checks import replay, small_recording, tight_prior
from filter_zoo.estimators.gaussian.field import FieldMeasurement
from filter_zoo.estimators.models import (
    FieldMeasurementModel,
    MeasurementModel,
    MotionModel,
    OdometryMotionModel,
    RangeMeasurementModel,
    UnicycleMotionModel,
    odometry_increment,
)
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.priors import GaussianPrior, UniformPrior
from filter_zoo.world.kinematics import unicycle_step, wrap_angle
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.maps.office import office_grid
from filter_zoo.world.sensors.beam_model import BeamModel
from filter_zoo.world.sensors.lidar import lds_360
from filter_zoo.world.sensors.likelihood import LikelihoodFieldModel
from filter_zoo.world.sensors.noise import GaussianRangeNoise, OdometryNoise, StudentTRangeNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder

REFERENCE = Path(__file__).parent / "data" / "model_reference_estimates.npz"
BUILT_INS = ("pf-seed", "pf", "amcl", "ekf", "ukf", "ckf", "enkf")


# --------------------------------------------------------------------- the defaults are today's maths
def test_the_default_model_objects_are_the_beam_model_and_the_unicycle() -> None:
    noise = GaussianRangeNoise(0.07)
    odometry = OdometryNoise(0.2, 0.1, 0.01, 0.02)
    model = Model(rangefinder=Rangefinder(noise=noise), odometry=odometry)
    beam = model.measurement_model
    assert isinstance(beam, BeamModel) and beam.world_map is model.arena and beam.noise is noise
    assert isinstance(beam, RangeMeasurementModel) and not isinstance(beam, FieldMeasurementModel)
    np.testing.assert_array_equal(beam.beam_angles, model.rangefinder.angles)
    assert beam.range_max == 3.5
    assert model.motion_model == UnicycleMotionModel(odometry)
    assert isinstance(model.motion_model, MotionModel)


#: The parameters the references were recorded with: amcl's former defaults, and pf without its regularisation.
AS_RECORDED = {"amcl": AMCL_AS_WRITTEN, "pf": {"progressive_ess": 0.0, "regularise": False}}
#: The replays the pre-refactor code recorded: estimator -> priors.
_REFERENCE_PRIORS = {name: ("tight", "uniform") if name in ("pf", "amcl") else ("tight",) for name in BUILT_INS}


def reference_runs() -> dict[str, np.ndarray]:
    """Means and covariances of every built-in over 40 steps of the kit's small run (seed 7), per prior."""
    recording = small_recording()
    priors = {"tight": tight_prior(recording.poses[0]), "uniform": UniformPrior()}
    out = {}
    for name, prior_names in _REFERENCE_PRIORS.items():
        for prior_name in prior_names:
            means, covs = replay(
                registry.make(name, Model(), **AS_RECORDED.get(name, {})),
                recording,
                priors[prior_name],
                np.random.default_rng(7),
                steps=40,
            )
            out[f"{name}/{prior_name}/means"], out[f"{name}/{prior_name}/covs"] = means, covs
    return out


model_runs = pinned_runs_fixture("test_models")


@needs_pinned_arithmetic
@pytest.mark.parametrize("name", BUILT_INS)
def test_estimates_on_the_arena_are_those_recorded_before_the_model_objects(
    name: str, model_runs: dict[str, np.ndarray]
) -> None:
    """Bit-identical to the estimates of the code before the refactor (40 steps of the kit's small run, seed 7).

    The reference file holds what the pre-refactor code gave with this same
    replay, in the pinned arithmetic of :mod:`pinned_references` (rewritten
    there when the platform pin changed, from code that still reproduced it);
    1e-12 leaves room only for last-bit rounding.
    """
    reference = np.load(REFERENCE)
    for prior_name in _REFERENCE_PRIORS[name]:
        key = f"{name}/{prior_name}"
        np.testing.assert_allclose(model_runs[f"{key}/means"], reference[f"{key}/means"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(model_runs[f"{key}/covs"], reference[f"{key}/covs"], rtol=0, atol=1e-12)


def test_the_unicycle_motion_model_samples_as_the_particle_filters_did() -> None:
    odometry = OdometryNoise()
    poses = np.random.default_rng(1).normal(size=(500, 3))
    moved = UnicycleMotionModel(odometry).sample(poses, 0.2, 0.5, 0.1, np.random.default_rng(3))
    noisy_u, noisy_w = odometry.sample(0.2, 0.5, np.random.default_rng(3), size=500)
    np.testing.assert_array_equal(moved, unicycle_step(poses, noisy_u, noisy_w, 0.1))


# --------------------------------------------------------------------- amcl's odometry model
def test_odometry_model_decomposes_and_recomposes_an_increment() -> None:
    motion = OdometryMotionModel()
    delta = np.array([0.3, 0.1, 0.4])
    rot1, trans, rot2 = motion.decompose(delta)
    assert rot1 == pytest.approx(math.atan2(0.1, 0.3)) and trans == pytest.approx(math.hypot(0.3, 0.1))
    assert rot1 + rot2 == pytest.approx(0.4)
    np.testing.assert_allclose(motion.propagate_increment(np.zeros((1, 3)), delta)[0], delta, atol=1e-15)
    # From a turned pose the increment is applied in that pose's frame.
    start = np.array([[1.0, 2.0, math.pi / 2]])
    np.testing.assert_allclose(motion.propagate_increment(start, delta)[0], [0.9, 2.3, math.pi / 2 + 0.4], atol=1e-12)
    # Below 1 cm of translation amcl takes rot1 = 0: a turn in place is all rot2.
    assert motion.decompose(np.array([0.001, 0.004, 0.3]))[0] == 0.0
    # (u, w, dt) enter as the unicycle arc's increment.
    np.testing.assert_allclose(motion.propagate(start, 0.2, 0.5, 0.1), unicycle_step(start, 0.2, 0.5, 0.1), atol=1e-12)
    np.testing.assert_allclose(odometry_increment(0.2, 0.0, 1.0), [0.2, 0.0, 0.0])


def test_odometry_model_samples_with_amcls_standard_deviations() -> None:
    """The sampled rot1, trans, rot2 are Gaussian with amcl's deviations (sigma = alpha-weighted squares).

    From the origin (heading 0) each sample's increment is decomposed back
    into its three parts; their standardised errors must be N(0, 1). With
    n = 4000 per part, the sum of squares is chi-square(n): two-sided 99.9 %
    bounds, so a deviation wrong by 10 % (sum off by 21 %, about 9 standard
    deviations of the statistic) is caught with near certainty.
    """
    motion = OdometryMotionModel(alpha1=0.3, alpha2=0.1, alpha3=0.4, alpha4=0.05)
    delta = np.array([0.25, 0.05, 0.3])
    rot1, trans, rot2 = motion.decompose(delta)
    deviations = motion.deviations(delta)
    rot1_noise, rot2_noise = abs(rot1), abs(rot2)
    expected = [
        0.3 * rot1_noise**2 + 0.1 * trans**2,
        0.4 * trans**2 + 0.05 * (rot1_noise**2 + rot2_noise**2),
        0.3 * rot2_noise**2 + 0.1 * trans**2,
    ]
    np.testing.assert_allclose(deviations, expected)
    n = 4000
    samples = motion.sample_increment(np.zeros((n, 3)), delta, np.random.default_rng(11))
    sampled_rot1 = np.arctan2(samples[:, 1], samples[:, 0])
    sampled_trans = np.hypot(samples[:, 0], samples[:, 1])
    sampled_rot2 = wrap_angle(samples[:, 2] - sampled_rot1)
    low, high = stats.chi2.ppf([0.0005, 0.9995], n)
    for sampled, nominal, deviation in zip(
        (sampled_rot1, sampled_trans, sampled_rot2), (rot1, trans, rot2), deviations
    ):
        statistic = float(np.sum(((sampled - nominal) / deviation) ** 2))
        assert low < statistic < high


def test_odometry_model_jacobians_match_finite_differences() -> None:
    motion = OdometryMotionModel()
    mean, delta = np.array([0.4, -0.2, 0.7]), np.array([0.2, 0.05, -0.3])
    F, G = motion.increment_jacobians(mean, delta)
    step = 1e-6
    for k in range(3):
        offset = np.zeros(3)
        offset[k] = step
        numeric = (
            motion.propagate_increment(mean + offset, delta) - motion.propagate_increment(mean - offset, delta)
        ) / (2 * step)
        np.testing.assert_allclose(F[:, k], numeric, atol=1e-8)
    parts = np.array(motion.decompose(delta))
    for k in range(3):
        offset = np.zeros(3)
        offset[k] = step
        ahead, behind = (
            OdometryMotionModel._apply(mean, *(parts + offset)),
            OdometryMotionModel._apply(mean, *(parts - offset)),
        )
        np.testing.assert_allclose(G[:, k], (ahead - behind) / (2 * step), atol=1e-8)
    M = motion.input_covariance(0.2, 0.3, 0.1)
    np.testing.assert_allclose(np.diag(M), motion.deviations(odometry_increment(0.2, 0.3, 0.1)) ** 2)


@pytest.mark.parametrize("name", ["pf", "ekf", "ukf", "enkf"])
def test_estimators_track_with_amcls_odometry_model(name: str) -> None:
    """With the odometry model in place of the unicycle the filters still track the kit's small run."""
    model = Model(motion=OdometryMotionModel(alpha1=0.05, alpha2=0.05, alpha3=0.05, alpha4=0.05))
    recording = small_recording()
    means, _ = replay(registry.make(name, model), recording, tight_prior(recording.poses[0]), np.random.default_rng(3))
    errors = np.linalg.norm(means[:, :2] - recording.poses[:, :2], axis=1)
    # The default-model EKF stays within a few centimetres here; 10 cm is the kit's own order of tolerance.
    assert errors.mean() < 0.1


# --------------------------------------------------------------------- users' own model objects
class FrontBeamsOnly:
    """A user's measurement model: the front three beams only, Student-t noise, through the arena's caster."""

    def __init__(self, arena: Arena) -> None:
        self.arena = arena
        self.noise = StudentTRangeNoise(0.05, 4.0)
        self.beams = np.array([0, 1, 2])
        self.beam_angles = Rangefinder().angles[self.beams]
        self.range_max = 3.5
        self.calls = 0

    def expected(self, poses: np.ndarray) -> np.ndarray:
        self.calls += 1
        return self.arena.cast(np.atleast_2d(poses), self.beam_angles, self.range_max)

    def jacobian(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.calls += 1
        ranges, derivatives, _ = self.arena.cast_jacobian(np.atleast_2d(poses), self.beam_angles, self.range_max)
        return ranges, derivatives

    def log_likelihood(self, poses: np.ndarray, readings: np.ndarray) -> np.ndarray:
        expected = np.minimum(self.expected(poses), self.range_max)
        return self.noise.logpdf(np.minimum(readings[self.beams], self.range_max), expected).sum(axis=1)


def test_a_particle_filter_weighs_by_a_users_measurement_model() -> None:
    custom = FrontBeamsOnly(Arena())
    model = Model(measurement=custom)
    estimator = registry.make("pf", model, particle_count=300, wide_particle_count=300, resample_threshold=0.0)
    prior = GaussianPrior([-1.0, -1.0, 0.3], np.diag([0.05**2, 0.05**2, 0.05**2]))
    estimator.reset(prior, np.random.default_rng(5))
    poses = estimator.particles.poses
    scan = model.expected_ranges(np.array([-1.0, -1.0, 0.3]))
    scan[3:] = 0.1  # the side beams would be absurd; the custom model does not read them
    estimator.update(scan)
    log_likelihood = custom.log_likelihood(poses, scan)
    log_likelihood = np.where(Arena().is_valid(poses), log_likelihood, -np.inf)
    expected = np.exp(log_likelihood - log_likelihood.max())
    expected /= expected.sum()
    weights = estimator.particles.weights
    np.testing.assert_allclose(weights, expected, rtol=1e-9, atol=1e-15)
    assert custom.calls > 0


def test_a_gaussian_filter_linearises_a_users_measurement_model() -> None:
    custom = FrontBeamsOnly(Arena())
    model = Model(measurement=custom)
    estimator = registry.make("ekf", model)
    recording = small_recording()
    means, _ = replay(estimator, recording, tight_prior(recording.poses[0]), np.random.default_rng(1), steps=40)
    info = estimator.diagnostics()
    # Three components per update at most: the custom model's beams, not the scan's five.
    assert info["beams_used"] + info["gating_rejections"] + info["beams_unusable"] <= 3 * info["updates"]
    assert info["beams_used"] > 0 and custom.calls >= info["updates"]
    assert np.linalg.norm(means[:, :2] - recording.poses[:41, :2], axis=1).mean() < 0.1


def test_the_model_refuses_objects_that_are_not_models() -> None:
    with pytest.raises(ValueError, match="model.measurement must be a measurement model"):
        Model(measurement=object())
    with pytest.raises(ValueError, match="model.motion must be a motion model"):
        Model(motion="unicycle")
    with pytest.raises(ValueError, match="model.arena must be a map"):
        Model(arena="arena")
    grid, lidar = office_grid(), lds_360()
    # A 360-beam likelihood field cannot score the default five-beam scan.
    with pytest.raises(ValueError, match="do not index the rangefinder's 5 beams"):
        Model(arena=grid, measurement=LikelihoodFieldModel(grid, lidar))


class LikelihoodOnly:
    """Only a likelihood: enough for a particle filter, not for a Gaussian filter."""

    beams = np.arange(5)
    beam_angles = Rangefinder().angles

    def log_likelihood(self, poses: np.ndarray, readings: np.ndarray) -> np.ndarray:
        return np.zeros(len(poses))


def test_a_gaussian_filter_refuses_a_model_without_a_gaussian_form() -> None:
    model = Model(measurement=LikelihoodOnly())
    assert isinstance(model.measurement_model, MeasurementModel)
    with pytest.raises(ValueError, match="neither expected readings and their jacobian nor end-point distances"):
        registry.make("ekf", model).reset(UniformPrior(), np.random.default_rng(0))
    registry.make("pf", model, particle_count=50, wide_particle_count=50).reset(
        UniformPrior(), np.random.default_rng(0)
    )


# --------------------------------------------------------------------- the likelihood field and grids
def test_the_likelihood_field_residual_form_has_the_distance_fields_gradient() -> None:
    model = office_model()
    assert isinstance(model.measurement_model, FieldMeasurementModel)
    assert not isinstance(model.measurement_model, RangeMeasurementModel)
    field = FieldMeasurement(model.measurement_model)
    assert field.source.interpolation == "bilinear" and model.measurement_model.interpolation == "nearest"
    np.testing.assert_allclose(field.variance, 0.2**2)
    pose = model.arena.sample_valid(1, np.random.default_rng(2))[0]
    scan = model.expected_ranges(pose)
    targets = field.targets(scan)
    np.testing.assert_array_equal(targets, np.zeros(len(model.measurement_model.beams)))
    pose = pose + np.array([0.013, -0.021, 0.017])
    distances, H = field.expected_and_jacobian(pose)
    step = 1e-6
    usable = np.isfinite(distances)
    assert usable.sum() > 10
    for k in range(3):
        offset = np.zeros(3)
        offset[k] = step
        numeric = (field.expected(pose + offset) - field.expected(pose - offset))[0] / (2 * step)
        # Bilinear cells: the derivative is exact away from cell edges; compare where both sides agree.
        agree = usable & np.isfinite(numeric)
        close = np.isclose(H[agree, k], numeric[agree], atol=1e-5)
        assert close.mean() > 0.9


def test_gaussian_filters_on_a_grid_say_that_they_do_not_truncate() -> None:
    for model, unavailable in ((Model(), 0), (office_model(), 1)):
        estimator = registry.make("ekf", model)
        estimator.reset(UniformPrior(), np.random.default_rng(0))
        assert estimator.diagnostics()["truncation_unavailable"] == unavailable


def test_pf_seed_sets_its_width_on_the_likelihood_field() -> None:
    estimator = registry.make("pf-seed", office_model(), sigma=0.3)
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    assert estimator._scorer.sigma_hit == 0.3
    assert "sigma_not_applied" not in estimator.diagnostics()
    custom = registry.make("pf-seed", Model(measurement=LikelihoodOnly()))
    custom.reset(UniformPrior(), np.random.default_rng(0))
    assert custom.diagnostics()["sigma_not_applied"] == 1
