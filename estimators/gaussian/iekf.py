"""``iekf``: the iterated extended Kalman filter, Gauss-Newton iterations of the EKF's update.

The EKF linearises the range model once, at the predicted mean. The iterated
EKF (A. H. Jazwinski, *Stochastic Processes and Filtering Theory*, 1970;
B. M. Bell and F. W. Cathey, "The iterated Kalman filter update as a
Gauss-Newton method", IEEE Transactions on Automatic Control 38(2), 1993)
relinearises at each new iterate. With the
prior ``N(x0, P0)`` and the beams the update keeps, iterate ``j`` linearises
``h`` at ``x_j`` (``h_j = h(x_j)``, ``H_j = dh/dx (x_j)``) and computes

    K_j     = P0 H_j^T (H_j P0 H_j^T + R)^-1
    x_{j+1} = x0 + K_j (z - h_j - H_j (x0 - x_j))
    P_{j+1} = (I - K_j H_j) P0 (I - K_j H_j)^T + K_j R K_j^T      (Joseph form)

starting from ``x_0 = x0``, so that the first iterate is the EKF's update bit
for bit (it *is* the EKF's update: filterpy's ``ExtendedKalmanFilter.update``
with the same ``z``, ``h``, ``H``, ``R``). Each later iterate is the same
filterpy update from the prior, given ``H_j`` as the Jacobian and the
linearisation about ``x_j`` evaluated at ``x0``, ``h_j + H_j (x0 - x_j)``, as
the prediction: filterpy's ``x0 + K (z - Hx(x0))`` is then the line above.
The posterior is the last iterate and its covariance, which uses the Jacobian
at the point before it (at convergence, the MAP estimate).

Stopping rule: after ``max_iterations`` iterates, or as soon as an iterate
moves less than ``step_tolerance`` prior standard deviations from the one
before (``|x_{j+1} - x_j|`` in the Mahalanobis norm of ``P0``, heading
wrapped), or when an iterate raises the MAP cost
``J(x) = |z - h(x)|^2_R + |x - x0|^2_P0`` above its predecessor's (a
Gauss-Newton step that overshot; the predecessor is kept). The first iterate
(the EKF's) is always accepted.

Everything else is the EKF's (:mod:`filter_zoo.estimators.gaussian.ekf`): the
beams are chosen once, linearised at the predicted mean (usable, continuous
over the belief, not censored near max range, passing the chi-square gate),
and kept through the iterations; an iterate at which a kept beam sees
nothing within max range ends the iterations at the iterate before it.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from filter_zoo.estimators.gaussian.ekf import ExtendedKalman
from filter_zoo.estimators.parameters import Interval, param
from filter_zoo.estimators.priors import Prior
from filter_zoo.world.kinematics import wrap_angle


def mahalanobis_squared(difference: np.ndarray, factor: np.ndarray) -> float:
    """``d^T P^-1 d`` for a pose difference (3,) given ``P``'s lower Cholesky factor (3, 3)."""
    solved = np.linalg.solve(factor, difference)
    return float(solved @ solved)


def pose_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a - b`` for poses (3,), heading wrapped to (-pi, pi]."""
    difference = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    difference[2] = wrap_angle(difference[2])
    return difference


class IteratedExtendedKalman(ExtendedKalman):
    """Iterated EKF: the EKF's update relinearised at each Gauss-Newton iterate (see the module docstring)."""

    description: ClassVar[str] = (
        "Iterated extended Kalman filter (filterpy): Gauss-Newton iterations of the EKF update on the range "
        "model, stopping on a small step, a rising MAP cost or max_iterations"
    )

    max_iterations: int = param(
        Interval(int, 1, 100),
        default=10,
        doc="Most iterates per update; 1 is the EKF.",
    )
    step_tolerance: float = param(
        Interval(float, 0.0, None),
        default=1e-3,
        doc="Stop once an iterate moves less than this many prior standard deviations (Mahalanobis under P0).",
    )

    def _reset(self, prior: Prior) -> None:
        super()._reset(prior)
        self.counters["iterations"] = 0

    def _correct_beams(self, z: np.ndarray, h: np.ndarray, H: np.ndarray, R: np.ndarray) -> None:
        x0, P0 = self.filter.x, self.filter.P  # filterpy replaces these arrays; it never writes into them
        super()._correct_beams(z, h, H, R)  # the first iterate: the EKF's update
        self.counters["iterations"] += 1
        if self.max_iterations == 1:
            return
        kept = self._passed.copy()
        factor = np.linalg.cholesky(P0)
        noise = np.diag(R)
        tolerance = self.step_tolerance**2
        previous, current = (x0, P0), (self.filter.x, self.filter.P)
        previous_cost = np.inf  # the first iterate, the EKF's, is always accepted
        for _ in range(self.max_iterations - 1):
            if mahalanobis_squared(pose_difference(current[0], previous[0]), factor) < tolerance:
                break
            expected, jacobian = self.measurement.expected_and_jacobian(current[0])
            h_j, H_j = np.asarray(expected, dtype=float)[kept], np.asarray(jacobian, dtype=float)[kept]
            if not np.isfinite(h_j).all():
                break
            offset = pose_difference(current[0], x0)
            cost = float(np.sum((z - h_j) ** 2 / noise)) + mahalanobis_squared(offset, factor)
            if cost > previous_cost:
                current = previous
                break
            self.filter.x, self.filter.P = x0, P0
            linearised = h_j - H_j @ offset  # h(x_j) + H_j (x0 - x_j)
            self.filter.update(z, HJacobian=lambda x: H_j, Hx=lambda x: linearised, R=R)
            self.counters["iterations"] += 1
            previous, previous_cost = current, cost
            current = (self.filter.x, self.filter.P)
        self.filter.x, self.filter.P = current
