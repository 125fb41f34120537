"""``inekf``: the invariant extended Kalman filter on SE(2), right-invariant error.

References: A. Barrau and S. Bonnabel, "The invariant extended Kalman filter
as a stable observer", IEEE Transactions on Automatic Control 62(4), 2017;
the SE(2) exponential and adjoint as in J. Sola, J. Deray and D. Atchuthan,
"A micro Lie theory for state estimation in robotics", 2018.


The pose is a group element ``X = (R(theta), p)`` of SE(2). The filter keeps
an estimate ``X^`` and the covariance ``P`` of the **right-invariant error**

    X = exp(xi) X^,   xi = (rho_1, rho_2, phi) ~ N(0, P),

whose exponential is ``exp(xi) = (R(phi), V(phi) rho)`` with
``V(phi) = [[sin phi, cos phi - 1], [1 - cos phi, sin phi]] / phi``. The error
``X X^^-1`` is unchanged when both poses are right-multiplied by the same
element (Barrau and Bonnabel's "right-invariant" error ``X^ X^-1`` is its
inverse; the sign changes no covariance).

Propagation. The unicycle (and amcl's odometry model) moves by a body-frame
increment, ``X_{k+1} = X_k U(v_k)`` with ``U`` the exact arc of the reported
odometry ``v = (u, w)``; the mean follows it exactly,
``X^_{k+1} = motion.propagate(X^_k)``. For such group-affine dynamics the error
obeys ``xi_{k+1} = xi_k + Ad_{X^_{k+1}} n_k`` to first order, with ``n_k`` the
body-frame noise of the increment: the state Jacobian is the identity,
whatever the estimate (the "estimate-independent Jacobian" that the EKF lacks;
the EKF's ``F`` is evaluated at the mean). The noise enters through the motion
model's own input Jacobian ``G = df/dv`` (world coordinates) and input
covariance ``M``, mapped into the error coordinates by
``T(p) = [[1, 0, p_y], [0, 1, -p_x], [0, 0, 1]]`` (a world-frame perturbation
``dx`` of the pose at ``X^`` is the error ``xi = T(p^) dx`` to first order):

    P_{k+1} = P_k + T(p^_{k+1}) G M G^T T(p^_{k+1})^T.

filterpy's ``ExtendedKalmanFilter`` runs it as an error-state filter: its
``x`` is the error (zero between steps), ``F = I`` and ``Q`` as above.

Update. Ranges are not invariant observations (a range to a wall is no
``h(X) = X b`` of a known point ``b``), so the invariant filter's
estimate-independent gain is not available; the standard treatment of a
non-invariant observation (the "imperfect" InEKF) linearises the range
function in the invariant error coordinates:
``h(exp(xi) X^) = h(X^) + H_xi xi + O(|xi|^2)`` with
``H_xi = H T(p^)^-1`` (``H = dh/dx`` the caster's exact world Jacobian,
``T^-1 = [[1, 0, -p_y], [0, 1, p_x], [0, 0, 1]]``). filterpy's Joseph-form
update then gives the error's posterior ``xi+ = K nu`` and ``P+``; the mean
moves on the group, ``X^+ = exp(xi+) X^``, and the error state returns to
zero (``P+`` is not transported through that reset: the first-order InEKF,
as Barrau and Bonnabel do).

Everything else is the EKF's and is done in world coordinates on the moments
``(x^, T^-1 P T^-T)`` (the covariance of the pose error ``dx`` to first
order), which is what :meth:`estimate` returns: the beam selection (usable,
continuous over the belief, censoring near max range, the chi-square gate;
the innovation variance ``H P H^T + R`` is the same in either coordinates),
the belief checks and repair, and truncation to the map.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from filter_zoo.estimators.gaussian.base import GaussianEstimator
from filter_zoo.estimators.gaussian.ekf import ExtendedKalman
from filter_zoo.world.kinematics import wrap_angle


def error_transform(pose: np.ndarray) -> np.ndarray:
    """``T(p)`` (3, 3): a world perturbation ``dx`` of ``pose`` (3,) is the right-invariant error ``T dx`` (first order)."""
    x, y = float(pose[0]), float(pose[1])
    return np.array([[1.0, 0.0, y], [0.0, 1.0, -x], [0.0, 0.0, 1.0]])


def inverse_error_transform(pose: np.ndarray) -> np.ndarray:
    """``T(p)^-1`` (3, 3): the right-invariant error ``xi`` of ``pose`` (3,) as a world perturbation."""
    x, y = float(pose[0]), float(pose[1])
    return np.array([[1.0, 0.0, -y], [0.0, 1.0, x], [0.0, 0.0, 1.0]])


def retract(pose: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """``exp(xi) X`` for a pose ``X`` (3,) and an error ``xi = (rho_1, rho_2, phi)`` (3,): the new pose (3,).

    ``exp(xi) = (R(phi), V(phi) rho)``, so the new pose has heading
    ``theta + phi`` (wrapped) and position ``R(phi) p + V(phi) rho``.
    """
    rho_1, rho_2, phi = (float(value) for value in xi)
    cosine, sine = math.cos(phi), math.sin(phi)
    if abs(phi) < 1e-9:  # V(phi) -> I + phi J / 2
        a, b = 1.0 - phi * phi / 6.0, phi / 2.0
    else:
        a, b = sine / phi, (1.0 - cosine) / phi
    x, y = float(pose[0]), float(pose[1])
    return np.array(
        [
            cosine * x - sine * y + a * rho_1 - b * rho_2,
            sine * x + cosine * y + b * rho_1 + a * rho_2,
            wrap_angle(float(pose[2]) + phi),
        ]
    )


class InvariantExtendedKalman(ExtendedKalman):
    """Right-invariant EKF on SE(2): identity error Jacobian in propagation, ranges linearised in the error."""

    description: ClassVar[str] = (
        "Invariant extended Kalman filter on SE(2) (right-invariant error, filterpy's EKF as the error-state "
        "filter): estimate-independent propagation Jacobian, ranges linearised in the invariant error"
    )

    # The snapshot must copy: _state builds the world covariance, and the pose is the filter's own array.
    _snapshot = GaussianEstimator._snapshot

    def _initialise(self, mean: np.ndarray, cov: np.ndarray) -> None:
        self._identity = np.eye(3)
        super()._initialise(mean, cov)
        # The error-state filter: filterpy's own EKF (linear predict x = F x, here F = I and x = 0).
        self.filter = ExtendedKalmanFilter(dim_x=3, dim_z=self.filter.dim_z)
        self._set_state(mean, cov)

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        inverse = inverse_error_transform(self._pose)
        return self._pose, inverse @ self.filter.P @ inverse.T

    def _set_state(self, mean: np.ndarray, cov: np.ndarray) -> None:
        self._pose = np.array(mean, dtype=float)
        transform = error_transform(self._pose)
        self.filter.x = np.zeros(3)
        self.filter.P = transform @ np.asarray(cov, dtype=float) @ transform.T

    def _propagate(self, u: float, w: float, dt: float, F: np.ndarray, Q: np.ndarray) -> None:
        # Q = G M G^T in world coordinates at the new pose; F (the EKF's) is not needed: the error's is I.
        moved = np.asarray(self.model.motion_model.propagate(self._pose, u, w, dt), dtype=float)
        transform = error_transform(moved)
        self.filter.F = self._identity
        self.filter.Q = transform @ Q @ transform.T
        self.filter.predict()
        self._pose = moved

    def _correct_beams(self, z: np.ndarray, h: np.ndarray, H: np.ndarray, R: np.ndarray) -> None:
        H_xi = H @ inverse_error_transform(self._pose)
        self.filter.update(z, HJacobian=lambda x: H_xi, Hx=lambda x: h, R=R)
        self._pose = retract(self._pose, self.filter.x)
        self.filter.x = np.zeros(3)
