"""The invariant EKF on SE(2): its propagation and update against computations on the group itself.

The references here never use the filter's coordinate maps: poses are 3x3
homogeneous matrices, the exponential and logarithm are scipy's ``expm`` and
``logm``, and every Jacobian is a central finite difference.

* Propagation: the right-invariant error ``xi = log(X X^^-1)`` after one step
  of the motion model is a function of the error before it and of the input
  noise; its numerical Jacobians ``A`` (error) and ``B`` (input) give the
  propagated error covariance ``A P A^T + B M B^T``. ``A`` must be the
  identity at every estimate, and the filter's covariance (mapped to world
  coordinates by the numerical derivative of the pose in ``xi``) must equal it.
* Update: the error-coordinate Jacobian of the ranges, the Kalman gain, the
  retraction ``exp(xi+) X^`` and the Joseph-form covariance, each computed
  independently, give the filter's posterior.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg

from filter_zoo.estimators import registry
from filter_zoo.estimators.gaussian.inekf import InvariantExtendedKalman, retract
from filter_zoo.estimators.models import OdometryMotionModel
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.priors import GaussianPrior
from filter_zoo.world.kinematics import wrap_angle

STEP = 1e-6


def hat(xi: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -xi[2], xi[0]], [xi[2], 0.0, xi[1]], [0.0, 0.0, 0.0]])


def vee(matrix: np.ndarray) -> np.ndarray:
    return np.array([matrix[0, 2], matrix[1, 2], matrix[1, 0]])


def homogeneous(pose: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.array([[c, -s, pose[0]], [s, c, pose[1]], [0.0, 0.0, 1.0]])


def pose_of(matrix: np.ndarray) -> np.ndarray:
    return np.array([matrix[0, 2], matrix[1, 2], np.arctan2(matrix[1, 0], matrix[0, 0])])


def perturbed(pose: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """The pose exp(xi) X, through scipy's matrix exponential."""
    return pose_of(linalg.expm(hat(xi)) @ homogeneous(pose))


def world_jacobian(pose: np.ndarray) -> np.ndarray:
    """d (pose of exp(xi) X) / d xi at xi = 0, numerically (heading differences wrapped)."""
    columns = []
    for axis in range(3):
        delta = np.zeros(3)
        delta[axis] = STEP
        difference = perturbed(pose, delta) - perturbed(pose, -delta)
        difference[2] = wrap_angle(difference[2])
        columns.append(difference / (2 * STEP))
    return np.column_stack(columns)


def error_dynamics_jacobians(model: Model, pose: np.ndarray, u: float, w: float, dt: float):
    """Numerical A = d xi' / d xi and B = d xi' / d (du, dw) of xi' = log(f(exp(xi) X, v + dv) f(X, v)^-1)."""
    motion = model.motion_model
    estimate = homogeneous(np.asarray(motion.propagate(pose, u, w, dt), dtype=float))

    def error(xi: np.ndarray, noise: np.ndarray) -> np.ndarray:
        true = motion.propagate(perturbed(pose, xi), u + noise[0], w + noise[1], dt)
        return vee(np.real(linalg.logm(homogeneous(np.asarray(true, dtype=float)) @ np.linalg.inv(estimate))))

    def derivative(function, size: int) -> np.ndarray:
        columns = []
        for axis in range(size):
            delta = np.zeros(size)
            delta[axis] = STEP
            columns.append((function(delta) - function(-delta)) / (2 * STEP))
        return np.column_stack(columns)

    A = derivative(lambda xi: error(xi, np.zeros(2)), 3)
    B = derivative(lambda noise: error(np.zeros(3), noise), 2)
    return A, B


def test_propagated_covariance_is_that_of_the_numerical_error_dynamics() -> None:
    model = Model()
    pose = np.array([-0.9, 0.4, 2.7])
    world_cov = np.array([[0.010, 0.002, 0.001], [0.002, 0.006, -0.0015], [0.001, -0.0015, 0.004]])
    u, w, dt = 0.25, -0.6, 0.1
    estimator = InvariantExtendedKalman(model, truncate=False)
    estimator.reset(GaussianPrior(pose, world_cov), np.random.default_rng(0))
    estimator.predict(u, w, dt)
    after = estimator.estimate()

    A, B = error_dynamics_jacobians(model, pose, u, w, dt)
    np.testing.assert_allclose(A, np.eye(3), atol=1e-7)  # the error's Jacobian is the identity
    before_map, after_map = world_jacobian(pose), world_jacobian(after.mean)
    error_cov = np.linalg.solve(before_map, np.linalg.solve(before_map, world_cov).T)
    M = model.motion_model.input_covariance(u, w, dt)
    propagated = A @ error_cov @ A.T + B @ M @ B.T
    np.testing.assert_allclose(after.mean, model.motion_model.propagate(pose, u, w, dt), atol=1e-15)
    np.testing.assert_allclose(after.cov, after_map @ propagated @ after_map.T, rtol=1e-6, atol=1e-12)


def test_the_error_jacobian_is_the_identity_at_any_estimate_and_the_ekfs_is_not() -> None:
    model = Model()
    u, w, dt = 0.3, 0.8, 0.1
    ekf_jacobians = []
    for pose in (np.array([-1.0, -1.0, 0.0]), np.array([1.2, 0.7, -2.0]), np.array([0.1, -1.5, 3.1])):
        A, _ = error_dynamics_jacobians(model, pose, u, w, dt)
        np.testing.assert_allclose(A, np.eye(3), atol=1e-7)
        F, _ = model.motion_model.jacobians(pose, u, w, dt)
        ekf_jacobians.append(F)
    assert not np.allclose(ekf_jacobians[0], ekf_jacobians[1])


def test_the_amcl_motion_model_has_the_identity_error_jacobian_too() -> None:
    model = Model(motion=OdometryMotionModel(alpha1=0.05, alpha2=0.05, alpha3=0.05, alpha4=0.05))
    A, _ = error_dynamics_jacobians(model, np.array([0.5, -1.1, 1.0]), 0.2, 0.5, 0.1)
    np.testing.assert_allclose(A, np.eye(3), atol=1e-7)


def test_retract_is_the_group_exponential() -> None:
    rng = np.random.default_rng(4)
    for _ in range(20):
        pose = np.array([*rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi)])
        xi = rng.normal(0.0, 0.3, 3)
        expected = perturbed(pose, xi)
        got = retract(pose, xi)
        np.testing.assert_allclose(got[:2], expected[:2], atol=1e-12)
        assert abs(wrap_angle(got[2] - expected[2])) < 1e-12
    np.testing.assert_allclose(retract(np.array([1.0, 2.0, 0.5]), np.zeros(3)), [1.0, 2.0, 0.5])


def test_one_update_is_the_invariant_update_computed_on_the_group() -> None:
    model = Model()
    pose = np.array([-1.0, 1.0, -0.7])  # four beams on walls, none near a corner or max range
    readings = model.arena.cast(pose[None, :], model.rangefinder.angles, model.rangefinder.max_range)[0]
    readings = readings + 0.05 * np.random.default_rng(1).standard_normal(readings.shape)
    prior_mean = pose + np.array([0.05, -0.04, 0.04])
    world_cov = np.diag([0.08, 0.08, 0.06]) ** 2
    estimator = InvariantExtendedKalman(model, truncate=False, gate_probability=1.0)
    estimator.reset(GaussianPrior(prior_mean, world_cov), np.random.default_rng(0))
    estimator.update(readings)
    kept = estimator.kept_beams
    assert kept.sum() == 4
    after = estimator.estimate()

    angles, max_range = model.rangefinder.angles[kept], model.rangefinder.max_range

    def ranges(xi: np.ndarray) -> np.ndarray:
        return model.arena.cast(perturbed(prior_mean, xi)[None, :], angles, max_range)[0]

    H = np.column_stack([(ranges(STEP * e) - ranges(-STEP * e)) / (2 * STEP) for e in np.eye(3)])
    before_map = world_jacobian(prior_mean)
    P = np.linalg.solve(before_map, np.linalg.solve(before_map, world_cov).T)
    R = model.rangefinder.noise.variance * np.eye(kept.sum())
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    xi = K @ (readings[kept] - ranges(np.zeros(3)))
    posterior = perturbed(prior_mean, xi)
    I_KH = np.eye(3) - K @ H
    error_cov = I_KH @ P @ I_KH.T + K @ R @ K.T
    after_map = world_jacobian(posterior)
    np.testing.assert_allclose(after.mean[:2], posterior[:2], atol=1e-8)
    assert abs(wrap_angle(after.mean[2] - posterior[2])) < 1e-8
    np.testing.assert_allclose(after.cov, after_map @ error_cov @ after_map.T, rtol=1e-5, atol=1e-12)


def test_tracks_like_the_ekf_on_a_run() -> None:
    from filter_zoo.estimators.checks import replay
    from filter_zoo.world.simulation import simulate

    recording = simulate(seed=5, ray_caster="analytic", duration=12.0)
    model = Model(recording.arena, recording.rangefinder, recording.odometry_noise)
    prior = GaussianPrior(recording.poses[0] + np.array([0.08, -0.06, 0.05]), np.diag([0.1, 0.1, 0.1]) ** 2)
    errors = {}
    for name in ("ekf", "inekf"):
        means, _ = replay(registry.make(name, model), recording, prior, np.random.default_rng(0))
        errors[name] = float(np.sqrt(np.mean(np.sum((means[:, :2] - recording.poses[:, :2]) ** 2, axis=1))))
    assert errors["inekf"] <= 1.1 * errors["ekf"], errors
