"""amcl's parameters against ROS amcl's published equations, with values worked out by hand.

Each test pins one parameter's rule as ``pf.c``, ``amcl_node.cpp``,
``amcl_odom.cpp`` and ``amcl_laser.cpp`` (ROS 1 noetic, nav2 jazzy) write it:
the KLD sample count, the recovery averages and injection probability, the
update thresholds, the resample interval, beam skipping, the laser models'
scores and subsampling, and the odometry models' noise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from filter_zoo.estimators import GaussianPrior, Model, make
from filter_zoo.estimators.models import OdometryMotionModel
from filter_zoo.estimators.particle.kld import kld_bound
from filter_zoo.world.kinematics import wrap_angle
from filter_zoo.world.maps import OCCUPIED, OccupancyGrid
from filter_zoo.world.sensors.amcl_laser import AmclLaserModel, effective_range_limits, subsampled_beams
from filter_zoo.world.sensors.lidar import Lidar
from filter_zoo.world.sensors.likelihood import LikelihoodFieldModel

TIGHT = np.diag([1e-4, 1e-4, 1e-4])


def _amcl(model: Model | None = None, prior_mean=(-1.0, -1.0, 0.0), seed: int = 0, **params):
    estimator = make("amcl", model or Model(), **params)
    estimator.reset(GaussianPrior(np.array(prior_mean), TIGHT), np.random.default_rng(seed))
    return estimator


# --------------------------------------------------------------------- KLD sample count (pf_resample_limit)
#: ceil((k - 1) / (2 err) (1 - 2 / (9 (k - 1)) + sqrt(2 / (9 (k - 1))) z)^3), worked out for each k, err, z.
KLD_BY_HAND = [
    (2, 0.01, 0.99, 97),
    (5, 0.01, 0.99, 327),
    (10, 0.01, 0.99, 651),
    (100, 0.01, 0.99, 5644),
    (2, 0.05, 0.99, 20),
    (20, 0.05, 0.99, 250),
    (100, 0.05, 0.99, 1129),
    (2, 0.05, 2.33, 67),
    (50, 0.05, 2.33, 750),
]


@pytest.mark.parametrize(("k", "err", "z", "expected"), KLD_BY_HAND)
def test_kld_bound_is_amcls_pf_resample_limit(k, err, z, expected):
    assert kld_bound(np.array([k]), err, z)[0] == expected
    # k = 1 (one bin, a collapsed cloud) asks for max_particles in amcl.
    assert np.isinf(kld_bound(np.array([1]), err, z)[0])


def _candidates_filling(bins: int, count: int) -> np.ndarray:
    """``count`` candidates whose first ``bins`` fill one new 0.5 m bin each, the rest repeating them."""
    x = 0.25 + 0.5 * (np.arange(count) % bins)
    return np.column_stack((x, np.full(count, 0.25), np.full(count, 0.05)))


@pytest.mark.parametrize(("bins", "expected"), [(2, 501), (100, 1130), (1000, 2000)])
def test_kld_z_is_used_as_z_and_the_count_exceeds_the_clamped_limit(bins, expected):
    """nav2's defaults (500-2000 particles, err 0.05, z = 0.99 itself): two bins ask for 20, clamped to 500,
    and amcl stops at the first count above the limit, 501; 100 bins ask for 1129 (count 1130); 1000 bins for
    more than 2000, so all 2000 candidates are kept."""
    estimator = _amcl(update_min_d=-1.0, update_min_a=-1.0)
    assert estimator._z == 0.99
    assert estimator._kld_count(_candidates_filling(bins, 2000)) == expected
    confident = _amcl(kld_confidence=0.99)
    assert confident._z == pytest.approx(2.3263478740, rel=1e-9)


# --------------------------------------------------------------------- recovery (pf_update_sensor, pf_update_resample)
def test_recovery_averages_follow_amcls_recursion_and_injection_probability():
    """w_slow, w_fast start at the first w_avg; then w += alpha (w_avg - w); w_diff = max(0, 1 - w_fast / w_slow)."""
    estimator = _amcl(recovery_alpha_slow=0.05, recovery_alpha_fast=0.5)
    slow = fast = None
    for w_avg in (4.0, 4.0, 1.0, 0.5):
        estimator._track_likelihood(math.log(w_avg))
        slow = w_avg if slow is None else slow + 0.05 * (w_avg - slow)
        fast = w_avg if fast is None else fast + 0.5 * (w_avg - fast)
    # By hand: slow 4, 4, 3.85, 3.6825; fast 4, 4, 2.5, 1.5.
    assert (slow, fast) == pytest.approx((3.6825, 1.5))
    assert math.exp(estimator._log_slow) == pytest.approx(3.6825, rel=1e-12)
    assert math.exp(estimator._log_fast) == pytest.approx(1.5, rel=1e-12)
    assert estimator.injection_probability == pytest.approx(1 - 1.5 / 3.6825, rel=1e-12)
    estimator._track_likelihood(math.log(100.0))  # w_fast above w_slow: nothing injected
    assert estimator.injection_probability == 0.0


def test_recovery_is_off_with_ros_default_alphas():
    """Both alphas 0 (nav2's and ROS 1's documented default): the averages keep their first value, so
    w_fast / w_slow = 1 and no random particle is ever drawn, however the likelihood falls."""
    estimator = _amcl()
    for w_avg in (1.0, 1e-3, 1e-30, 1e-300):
        estimator._track_likelihood(math.log(w_avg))
        assert estimator.injection_probability == 0.0
    assert estimator._log_slow == estimator._log_fast == 0.0


@pytest.mark.parametrize(("mean", "divide"), [("amcl", True), ("evidence", False)])
def test_w_avg_is_the_mean_over_particles_of_weight_times_likelihood(mean, divide):
    """amcl: w_avg = sum_i w_i p_i / N with the prior normalised weights (``recovery_mean="evidence"``: the sum)."""
    estimator = _amcl(laser_model_type="model", odom_model_type="model", recovery_mean=mean)
    poses = np.array([[-1.0, -1.0, 0.0], [-1.02, -1.0, 0.0], [-0.95, -1.05, 0.1], [-1.1, -0.9, -0.1]])
    weights = np.array([0.4, 0.3, 0.2, 0.1])
    estimator.poses, estimator.log_weights = poses, np.log(weights)
    scan = Model().expected_ranges(np.array([-1.0, -1.0, 0.0]))
    log_likelihood = estimator._scan_log_likelihood(scan)
    estimator._sense(scan)
    expected = np.log(np.sum(weights * np.exp(log_likelihood))) - (math.log(4) if divide else 0.0)
    assert estimator._log_slow == pytest.approx(expected, rel=1e-12)


# --------------------------------------------------------------------- update_min_d / update_min_a (laserReceived)
def test_update_thresholds_are_per_axis_strict_and_accumulate_until_passed():
    """d = 0.2: a diagonal move of 0.27 m (0.19 m per axis) does not update, though its length is over 0.2;
    0.02 m more (0.205 m per axis) does, and the motion update moves the particles by the whole increment
    since the last update. Skipped scans leave the particles alone; the estimate meanwhile follows the
    odometry as amcl's map -> odom transform does."""
    noise_free = {f"odom_alpha{i}": 0.0 for i in range(1, 6)}
    estimator = _amcl(update_min_d=0.2, update_min_a=10.0, resample_interval=1000, **noise_free)
    scan = Model().expected_ranges(np.array([-1.0, -1.0, 0.0]))
    estimator.update(scan)  # the first scan after reset: a sensor update without motion
    assert "skipped_updates" not in estimator.counters
    start = estimator.poses.copy()
    estimator.predict(0.0, math.pi / 4, 1.0)
    estimator.update(scan)
    estimator.predict(0.27, 0.0, 1.0)
    estimator.update(scan)
    assert estimator.counters["skipped_updates"] == 2
    np.testing.assert_array_equal(estimator.poses, start)
    # The belief is carried on by the odometry (0.27 m at 45 degrees), the particles composed with it.
    pending = np.array([0.27 * math.cos(math.pi / 4), 0.27 * math.sin(math.pi / 4), math.pi / 4])
    carried = OdometryMotionModel(0, 0, 0, 0, 0, "diff-corrected").propagate_increment(start, pending)
    np.testing.assert_allclose(estimator.particles.poses, carried, atol=1e-12)
    np.testing.assert_allclose(estimator.estimate().mean[:2], carried[:, :2].T @ estimator.particles.weights)
    estimator.predict(0.02, 0.0, 1.0)
    estimator.update(scan)
    assert estimator.counters["skipped_updates"] == 2
    increment = np.full(2, 0.29 * math.cos(math.pi / 4))
    expected = OdometryMotionModel(0, 0, 0, 0, 0, "diff-corrected").propagate_increment(
        start, np.array([*increment, math.pi / 4])
    )
    np.testing.assert_allclose(estimator.poses, expected, atol=1e-12)


def test_a_robot_at_rest_updates_only_on_the_first_scan_and_negative_thresholds_update_every_scan():
    at_rest = _amcl()
    scan = Model().expected_ranges(np.array([-1.0, -1.0, 0.0]))
    for _ in range(5):
        at_rest.update(scan)
        at_rest.predict(0.0, 0.0, 0.1)
    assert at_rest.counters["resamples"] == 1 and at_rest.counters["skipped_updates"] == 4
    always = _amcl(update_min_d=-1.0, update_min_a=-1.0)
    for _ in range(5):
        always.update(scan)
        always.predict(0.0, 0.0, 0.1)
    assert always.counters["resamples"] == 5 and "skipped_updates" not in always.counters


# --------------------------------------------------------------------- resample_interval
def test_resample_interval_counts_filter_updates_and_weights_multiply_in_between():
    """ROS 1's default 2: the first update after reset is update 1 (no resample), updates 2 and 4 resample;
    skipped scans do not count. Between resamples the weights carry over."""
    estimator = _amcl(resample_interval=2, update_min_d=0.05, update_min_a=10.0)
    scan = Model().expected_ranges(np.array([-1.0, -1.0, 0.0]))
    resamples = []
    for step in range(10):
        estimator.update(scan)
        resamples.append(estimator.counters["resamples"])
        # A move of 0.06 m every other step: steps 0, 2, 4, 6, 8 are filter updates 1..5.
        estimator.predict(0.06 if step % 2 == 1 else 0.0, 0.0, 1.0)
    assert resamples == [0, 0, 1, 1, 1, 1, 2, 2, 2, 2]
    assert estimator.counters["skipped_updates"] == 5
    weighted = _amcl(resample_interval=2)
    weighted.update(scan)
    assert np.ptp(weighted.particles.weights) > 0  # update 1 weighed and kept its weights


# --------------------------------------------------------------------- laser models (amcl_laser.cpp)
def _wall_grid() -> OccupancyGrid:
    """20 x 20 cells of 0.1 m; column 15 occupied, so a cell's distance is |column - 15| x 0.1 m."""
    cells = np.zeros((20, 20), dtype=np.int8)
    cells[:, 15] = OCCUPIED
    return OccupancyGrid(cells, 0.1, (0.0, 0.0), robot_radius=0.0)


def _laser(model_type: str, readings: int = 3, **params) -> AmclLaserModel:
    return AmclLaserModel(_wall_grid(), (0.0,) * readings, 0.0, 3.5, model_type=model_type, **params)


def test_likelihood_field_scores_one_plus_the_sum_of_cubes():
    """Readings 0.7 and 0.4 from (0.55, 1.05, 0): end points in columns 12 and 9, 0.3 m and 0.6 m from the wall;
    pz = 0.5 exp(-d^2 / 0.08) + 0.5 / 3.5 (nav2's z_hit, z_rand; sigma 0.2), p = 1 + pz1^3 + pz2^3; the
    max-range reading adds nothing."""
    laser = _laser("likelihood_field")
    pz = [0.5 * math.exp(-(d**2) / (2 * 0.2**2)) + 0.5 / 3.5 for d in (0.3, 0.6)]
    expected = math.log(1 + pz[0] ** 3 + pz[1] ** 3)
    pose = np.array([[0.55, 1.05, 0.0]])
    assert laser.log_likelihood(pose, np.array([0.7, 0.4, 3.5]))[0] == pytest.approx(expected, rel=1e-12)
    prob = _laser("likelihood_field_prob")
    assert prob.log_likelihood(pose, np.array([0.7, 0.4, np.inf]))[0] == pytest.approx(
        math.log(pz[0]) + math.log(pz[1]), rel=1e-12
    )


def test_beam_model_adds_amcls_four_terms_and_sums_cubes():
    """From (0.55, 1.05, 0) the wall's face is 0.95 m ahead. Reading 0.8 (short: z = -0.15), 0.96 (a hit, z > 0),
    3.5 = range_max (z_max, no z_rand), inf (nothing); ROS 1's defaults z_hit 0.95, z_short 0.1, z_max 0.05,
    z_rand 0.05, sigma 0.2, lambda 0.1."""
    laser = _laser("beam", readings=4, z_hit=0.95, z_short=0.1, z_max=0.05, z_rand=0.05)
    expected_range = 0.95  # the face of column 15 at x = 1.5

    def gaussian(z: float) -> float:
        return 0.95 * math.exp(-(z**2) / (2 * 0.2**2))

    short = gaussian(0.8 - expected_range) + 0.1 * 0.1 * math.exp(-0.1 * 0.8) + 0.05 / 3.5
    hit = gaussian(0.96 - expected_range) + 0.05 / 3.5
    at_max = gaussian(3.5 - expected_range) + 0.05
    expected = math.log(1 + short**3 + hit**3 + at_max**3)
    score = laser.log_likelihood(np.array([[0.55, 1.05, 0.0]]), np.array([0.8, 0.96, 3.5, np.inf]))[0]
    assert score == pytest.approx(expected, rel=1e-9)


def test_readings_at_or_below_range_min_become_range_max():
    """amcl has no minimum range: such a reading is range_max, which the beam model scores as z_max."""
    laser = AmclLaserModel(_wall_grid(), (0.0,), 0.2, 3.5, model_type="beam", max_beams=2)
    pose = np.array([[0.55, 1.05, 0.0]])
    assert laser.log_likelihood(pose, np.array([0.1]))[0] == laser.log_likelihood(pose, np.array([3.5]))[0]
    assert effective_range_limits(0.12, 3.5, -1.0, 100.0) == (0.12, 3.5)  # nav2's defaults keep the scan's
    assert effective_range_limits(0.12, 3.5, 0.3, 2.0) == (0.3, 2.0)
    assert effective_range_limits(0.12, 3.5, 0.05, 8.0) == (0.12, 3.5)


@pytest.mark.parametrize(
    ("count", "max_beams", "model_type", "step", "beams"),
    [
        (1081, 60, "likelihood_field", 18, 61),  # (1081 - 1) // 59 = 18 visits 0..1080: max_beams + 1
        (360, 30, "likelihood_field", 12, 30),
        (360, 60, "beam", 6, 60),
        (30, 60, "beam", 1, 30),  # fewer readings than max_beams: every one (amcl's beam model would loop)
        (1081, 60, "likelihood_field_prob", 19, 57),  # ceil(1081 / 60) = 19
        (360, 60, "likelihood_field_prob", 6, 60),
    ],
)
def test_max_beams_subsampling_follows_each_models_step(count, max_beams, model_type, step, beams):
    visited = subsampled_beams(count, max_beams, model_type)
    assert visited.size == beams and visited[0] == 0 and np.all(np.diff(visited) == step)


def test_fewer_than_two_beams_make_no_sensor_update():
    grid = _wall_grid()
    lidar = Lidar(0.0, 0.0, 1.0, range_max=3.5)
    model = Model(arena=grid, rangefinder=lidar.rangefinder(), measurement=LikelihoodFieldModel(grid, lidar))
    estimator = _amcl(model, prior_mean=(0.55, 1.05, 0.0), laser_max_beams=1, resample_interval=5)
    before = estimator.log_weights.copy()
    estimator.update(np.array([0.7]))
    np.testing.assert_array_equal(estimator.log_weights, before)
    assert estimator._log_slow is None  # no w_avg either


# --------------------------------------------------------------------- beam skipping (LikelihoodFieldModelProb)
def test_beam_skipping_keeps_beams_more_than_the_threshold_of_particles_agree_on():
    """Three beams, ten particles. Beam 0's end point is within 0.5 m of the wall for all ten particles,
    beam 1's for three (0.3 = beam_skip_threshold: not more, skipped), beam 2's for none. Two of the three
    slots are skipped, fewer than 0.9 x 3: only beam 0 is scored. With beam_skip_error_threshold 0.5 (two
    skipped >= 1.5) every beam is scored."""
    poses = np.column_stack((np.full(10, 0.55), np.full(10, 1.05), np.zeros(10)))
    poses[:3, 0] = 0.85  # these three see beam 1 end within 0.4 m of the wall
    readings = np.array([0.9, 0.3, 0.1])
    laser = _laser("likelihood_field_prob", max_beams=3, do_beamskip=True)
    log_pz, agree = laser.beam_agreement(poses, readings)
    np.testing.assert_array_equal(agree.sum(axis=0), [10, 3, 0])
    np.testing.assert_allclose(laser.skipping_log_likelihood(poses, readings), log_pz[:, 0], rtol=1e-12)
    lenient = _laser("likelihood_field_prob", max_beams=3, do_beamskip=True, beam_skip_error_threshold=0.5)
    np.testing.assert_allclose(lenient.skipping_log_likelihood(poses, readings), log_pz.sum(axis=1), rtol=1e-12)
    # Without skipping, the product over all the beams (what amcl does before the filter converges).
    np.testing.assert_allclose(laser.log_likelihood(poses, readings), log_pz.sum(axis=1), rtol=1e-12)


def test_amcl_skips_beams_only_once_converged():
    """amcl's pf_update_converged: every particle within 0.5 m of the mean in x and in y after a resample."""
    grid = _wall_grid()
    lidar = Lidar(0.0, 0.0, 1.0, range_max=3.5)
    model = Model(arena=grid, rangefinder=lidar.rangefinder(), measurement=LikelihoodFieldModel(grid, lidar))
    params = {"laser_model_type": "likelihood_field_prob", "do_beamskip": True, "update_min_d": -1.0}
    estimator = _amcl(model, prior_mean=(0.55, 1.05, 0.0), **params)
    assert not estimator._converged
    estimator.update(np.array([0.7]))
    assert estimator._converged
    laser = estimator._laser
    expected = laser.skipping_log_likelihood(estimator.poses, np.array([0.4]))
    np.testing.assert_allclose(estimator._scan_log_likelihood(np.array([0.4])), expected)
    spread = _amcl(model, prior_mean=(0.55, 1.05, 0.0), **params)
    spread.poses = spread.poses + np.column_stack(
        (np.linspace(-0.6, 0.6, spread.particle_total), np.zeros((spread.particle_total, 2)))
    )
    spread._resample()
    assert not spread._converged


# --------------------------------------------------------------------- odometry models (amcl_odom.cpp)
ALPHAS = (0.3, 0.1, 0.02, 0.05, 0.7)
DELTA = np.array([1.0, 0.2, 0.3])  # long enough that a noisy translation never turns negative


def _by_hand(model_type: str) -> list[float]:
    a1, a2, a3, a4, a5 = ALPHAS
    dx, dy, dtheta = DELTA
    trans = math.hypot(dx, dy)
    if model_type.startswith("omni"):
        rot = dtheta
        if model_type == "omni":  # no square root; alpha1 and alpha4 swapped
            return [a3 * trans**2 + a1 * rot**2, a4 * rot**2 + a2 * trans**2, a1 * rot**2 + a5 * trans**2]
        return [
            math.sqrt(a3 * trans**2 + a4 * rot**2),
            math.sqrt(a1 * rot**2 + a2 * trans**2),
            math.sqrt(a4 * rot**2 + a5 * trans**2),
        ]
    rot1 = math.atan2(dy, dx)
    rot2 = dtheta - rot1
    parts = [
        a1 * rot1**2 + a2 * trans**2,
        a3 * trans**2 + a4 * (rot1**2 + rot2**2),
        a1 * rot2**2 + a2 * trans**2,
    ]
    return parts if model_type == "diff" else [math.sqrt(part) for part in parts]


@pytest.mark.parametrize("model_type", ["diff", "diff-corrected", "omni", "omni-corrected"])
def test_odometry_models_sample_with_amcls_deviations(model_type):
    """Each part's noise has amcl's standard deviation: the sum of squared standardised errors of n = 4000
    draws is chi-square(n), inside its two-sided 99.9 % band (a deviation 10 % off moves it about 9 of
    its standard deviations)."""
    motion = OdometryMotionModel(*ALPHAS, model_type=model_type)
    deviations = motion.deviations(DELTA)
    np.testing.assert_allclose(deviations, _by_hand(model_type), rtol=1e-12)
    n = 4000
    samples = motion.sample_increment(np.zeros((n, 3)), DELTA, np.random.default_rng(17))
    if motion.omni:
        bearing = math.atan2(DELTA[1], DELTA[0])
        c, s = math.cos(bearing), math.sin(bearing)
        parts = (
            samples[:, 0] * c + samples[:, 1] * s,  # along the motion
            samples[:, 2],
            samples[:, 0] * s - samples[:, 1] * c,  # strafe
        )
        nominal = (math.hypot(DELTA[0], DELTA[1]), DELTA[2], 0.0)
    else:
        rot1 = np.arctan2(samples[:, 1], samples[:, 0])
        parts = (rot1, np.hypot(samples[:, 0], samples[:, 1]), wrap_angle(samples[:, 2] - rot1))
        nominal = motion.decompose(DELTA)
    low, high = stats.chi2.ppf([0.0005, 0.9995], n)
    for sampled, centre, deviation in zip(parts, nominal, deviations, strict=True):
        assert low < float(np.sum(((sampled - centre) / deviation) ** 2)) < high


def test_differential_models_fold_reversing_onto_driving_forwards():
    """Driving 0.2 m backwards (rot1 = pi) has the noise of driving forwards (rot1 = 0) in both diff models."""
    for model_type in ("diff", "diff-corrected"):
        motion = OdometryMotionModel(*ALPHAS, model_type=model_type)
        np.testing.assert_allclose(
            motion.deviations(np.array([-0.2, 0.0, 0.0])), motion.deviations(np.array([0.2, 0.0, 0.0]))
        )
