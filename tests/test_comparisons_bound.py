"""The posterior Cramer-Rao bound: recursion vs the Kalman filter, beam information, Fisher information."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy import integrate, stats

from filter_zoo.comparisons.measures import bound
from filter_zoo.comparisons.scenarios import SCENARIOS
from filter_zoo.estimators.priors import GaussianPrior, UniformPrior
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.sensors.noise import BeamMixtureNoise, GaussianRangeNoise, StudentTRangeNoise
from filter_zoo.world.sensors.rangefinder import DEFAULT_BEAM_ANGLES, Rangefinder


def test_recursion_equals_kalman_covariance_on_a_linear_gaussian_model() -> None:
    rng = np.random.default_rng(11)
    steps, dt = 60, 0.1
    # Constant velocity in 2D (4 states), a time-varying turn in F so nothing is stationary,
    # a singular Q (acceleration noise through G) and position-only measurements.
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.x = np.zeros(4)
    kf.P = np.diag([1.0, 1.0, 0.5, 0.5])
    kf.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    kf.R = np.array([[0.04, 0.01], [0.01, 0.09]])
    G = np.array([[dt**2 / 2, 0], [0, dt**2 / 2], [dt, 0], [0, dt]])
    transitions, processes = [], []
    kf.update(rng.normal(size=2))
    covariances = [kf.P.copy()]
    for k in range(steps):
        angle = 0.05 * math.sin(0.3 * k)
        rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
        F = np.eye(4)
        F[:2, 2:] = dt * np.eye(2)
        F[2:, 2:] = rotation
        Q = G @ np.diag([0.2, 0.3]) @ G.T
        kf.predict(F=F, Q=Q)
        kf.update(rng.normal(size=2))
        transitions.append(F)
        processes.append(Q)
        covariances.append(kf.P.copy())
    measured = kf.H.T @ np.linalg.inv(kf.R) @ kf.H
    start = np.linalg.inv(np.diag([1.0, 1.0, 0.5, 0.5])) + measured
    information = bound.information_recursion(
        start, np.array(transitions), np.array(processes), np.broadcast_to(measured, (steps, 4, 4))
    )
    np.testing.assert_allclose(np.linalg.inv(information), np.array(covariances), rtol=0, atol=1e-9)


def test_restart_replaces_the_predicted_information() -> None:
    identity = np.eye(2)
    transitions = np.broadcast_to(identity, (3, 2, 2))
    process = np.broadcast_to(0.1 * identity, (3, 2, 2))
    measured = np.broadcast_to(2 * identity, (3, 2, 2))
    restarts = np.full((3, 2, 2), np.nan)
    restarts[1] = 0.5 * identity
    information = bound.information_recursion(10 * identity, transitions, process, measured, restarts)
    np.testing.assert_allclose(information[2], 2.5 * identity)


def test_beams_far_beyond_max_range_contribute_nothing_and_near_it_what_no_return_says() -> None:
    arena = Arena()
    pose = np.array([[-1.5, -1.5, math.pi / 4]])
    full = Rangefinder(max_range=1.0)
    ranges = arena.cast(pose, full.angles, math.inf)[0]
    inside = [angle for angle, value in zip(full.beam_angles, ranges) if value < full.max_range]
    # The pose really has beams beyond range, and they are over 30 sigma beyond it.
    assert 0 < len(inside) < full.beam_count and ranges[ranges > 1.0].min() > 1.0 + 30 * 0.05
    np.testing.assert_allclose(
        bound.measurement_information(arena, full, pose),
        bound.measurement_information(arena, Rangefinder(beam_angles=tuple(inside), max_range=1.0), pose),
        atol=1e-12,
    )
    # Nothing within 1 cm of a robot whose nearest wall is 1.5 m away (30 sigma): no information to speak of.
    nothing = bound.measurement_information(arena, Rangefinder(max_range=0.01), np.array([[0.0, 0.0, 0.0]]))
    assert np.abs(nothing).max() < 1e-12 * 400
    # One beam whose wall lies one sigma beyond max range: no return is likely (84 %), and it says where the wall is.
    beam = Rangefinder(beam_angles=(0.0,), max_range=1.95)
    at = np.array([[0.0, -1.0, 0.0]])
    _, jacobian, _ = arena.cast_jacobian(at, beam.angles, math.inf)
    information = bound.measurement_information(arena, beam, at)[0]
    expected = GaussianRangeNoise(0.05).censored_information(np.array(2.0), 1.95) * np.outer(
        jacobian[0, 0], jacobian[0, 0]
    )
    np.testing.assert_allclose(information, expected, rtol=1e-12)
    assert 0.1 * 400 < information[0, 0] < 400


def test_more_beams_give_a_tighter_bound() -> None:
    scenario = dataclasses.replace(SCENARIOS["tracking"].with_duration(8.0), ray_caster="analytic")
    recording = scenario.simulate(seed=5)
    prior = scenario.prior(recording)
    three = dataclasses.replace(
        recording, ranges=recording.ranges[:, :3], rangefinder=Rangefinder(beam_angles=DEFAULT_BEAM_ANGLES[:3])
    )
    fewer = bound.trajectory_information(three, prior)
    more = bound.trajectory_information(recording, prior)
    # J(5 beams) - J(3 beams) is positive semi-definite at every step, so the bound is lower.
    assert (np.linalg.eigvalsh(more - fewer) > -1e-6 * np.abs(more).max()).all()
    five_bound = bound.scenario_bound([recording], [prior])
    three_bound = bound.scenario_bound([three], [prior])
    assert (five_bound.position <= three_bound.position + 1e-12).all()
    assert five_bound.position_rms < three_bound.position_rms


def test_bound_starts_at_prior_plus_first_scan_and_averages_over_runs() -> None:
    scenario = dataclasses.replace(SCENARIOS["tracking"].with_duration(2.0), ray_caster="analytic")
    recordings = [scenario.simulate(seed=s) for s in (1, 2)]
    priors = [scenario.prior(r) for r in recordings]
    result = bound.scenario_bound(recordings, priors)
    expected_start = np.mean(
        [
            np.linalg.inv(np.linalg.inv(p.cov) + bound.measurement_information(r.arena, r.rangefinder, r.poses[:1])[0])
            for r, p in zip(recordings, priors)
        ],
        axis=0,
    )
    np.testing.assert_allclose(result.covariance[0], expected_start, rtol=1e-10)
    assert result.runs == 2
    assert result.position_rms == pytest.approx(math.sqrt(np.mean(result.position**2)))
    assert bound.ratio_to_bound(2 * result.position_rms, result) == pytest.approx(2.0)


def test_uniform_prior_uses_moment_matched_information() -> None:
    arena = Arena()
    _, cov = arena.uniform_moments()
    np.testing.assert_allclose(bound.prior_information(UniformPrior(), arena), np.linalg.inv(cov))
    gaussian = GaussianPrior(np.zeros(3), np.diag([0.04, 0.09, 0.01]))
    np.testing.assert_allclose(bound.prior_information(gaussian, arena), np.diag([25.0, 1 / 0.09, 100.0]))


@pytest.mark.parametrize("dof", [1.5, 3.0, 10.0])
def test_student_t_fisher_information_matches_quadrature(dof: float) -> None:
    sigma = 0.05
    noise = StudentTRangeNoise(sigma=sigma, dof=dof)

    def score_squared(z: float) -> float:
        # d/d(location) log t-density = (dof + 1) z / (dof sigma^2 + z^2)
        score = (dof + 1) * z / (dof * sigma**2 + z * z)
        return score * score * stats.t.pdf(z, df=dof, scale=sigma)

    numeric, _ = integrate.quad(score_squared, -np.inf, np.inf)
    assert bound.range_fisher_information(noise) == pytest.approx(numeric, rel=1e-7)
    assert bound.range_fisher_information(GaussianRangeNoise(0.05)) == pytest.approx(400.0)
    mixture = BeamMixtureNoise(z_hit=0.8, z_short=0.1, z_max=0.05, z_rand=0.05, sigma_hit=0.1)
    assert bound.range_fisher_information(mixture) == pytest.approx(0.8 / 0.01)


@pytest.mark.slow
def test_a_particle_filter_does_not_beat_the_bound_where_the_model_is_regular(tmp_path) -> None:
    """Monte Carlo check of the whole bound pipeline (about 30 s on 2 cores).

    In an arena without a cylinder (no silhouettes, so the range model is
    differentiable almost everywhere) the bound says E[per-run MSE] >= the
    bound's mean square. Per-run MSEs are independent across runs, so a
    one-sided t-test at the 1 % level must not find the particle filter below it.
    """
    from filter_zoo.comparisons.scenarios import Scenario, StartDistribution
    from filter_zoo.comparisons.sweeps.runner import run_sweep
    from filter_zoo.comparisons.sweeps.trials import EstimatorConfig
    from filter_zoo.world.controllers import Constant

    scenario = Scenario(
        name="walls-only",
        arena=Arena(cylinders=()),
        controller=Constant(0.2, 0.2 / 0.45),
        duration=30.0,
        start=StartDistribution("fixed", (0.0, -0.45, 0.0)),
        ray_caster="analytic",
    )
    runs = 20
    store = run_sweep([scenario], [EstimatorConfig("pf")], runs, 7, tmp_path, workers=2, progress=False)
    bound_square = store.bound("walls-only").position_rms ** 2
    relative = store.summary()["position_rmse"].to_numpy() ** 2 / bound_square
    assert len(relative) == runs
    result = stats.ttest_1samp(relative, 1.0, alternative="less")
    assert result.pvalue > 0.01, (relative.mean(), result)
