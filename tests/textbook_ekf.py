"""An extended Kalman filter written from the README alone, as a newcomer would: no gate, no truncation.

The kit's tests check that the conformance kit tells its author the real
reason it drifts (outlier beams), not an unrelated one.
"""

from __future__ import annotations

import numpy as np

from filter_zoo.estimators import Estimate, Estimator
from filter_zoo.estimators.statistics import symmetrise
from filter_zoo.world.kinematics import unicycle_jacobians, unicycle_step, wrap_angle


class TextbookEKF(Estimator):
    """Textbook EKF: exact unicycle prediction, finite-difference range Jacobian, every finite beam used.

    ``gate`` is the fix the kit suggests: a beam is used only if its squared
    innovation is within ``gate`` times its variance (``inf``: no gate).
    """

    description = "Textbook EKF without a gate (a kit test subject)"

    def __init__(self, model, *, step: float = 1e-4, gate: float = np.inf) -> None:
        super().__init__(model)
        self.step = step
        self.gate = gate

    @classmethod
    def estimator_tags(cls):
        return super().estimator_tags().__class__(family="gaussian", stochastic=False)

    def _reset(self, prior) -> None:
        self._mean, self._cov = (np.array(m, dtype=float) for m in prior.moments(self.model.arena))

    def _predict(self, u, w, dt) -> None:
        F, G = unicycle_jacobians(self._mean, u, w, dt)
        self._mean = unicycle_step(self._mean, u, w, dt)
        self._cov = symmetrise(F @ self._cov @ F.T + G @ self.model.odometry.covariance(u, w) @ G.T)

    def _update(self, ranges) -> None:
        points = self._mean + np.vstack([np.zeros(3), self.step * np.eye(3)])
        expected = self.model.expected_ranges(points)
        with np.errstate(invalid="ignore"):  # inf - inf where a beam sees nothing
            H = (expected[1:] - expected[0]).T / self.step
        used = np.isfinite(ranges) & np.isfinite(expected).all(axis=0)
        if not used.any():
            return
        H, innovation = H[used], ranges[used] - expected[0, used]
        variance = self.model.rangefinder.noise.variance
        passed = innovation**2 <= self.gate * (np.einsum("bi,ij,bj->b", H, self._cov, H) + variance)  # the fix
        if not passed.any():
            return
        H, innovation = H[passed], innovation[passed]
        S = H @ self._cov @ H.T + variance * np.eye(len(innovation))
        K = self._cov @ H.T @ np.linalg.inv(S)
        self._mean = self._mean + K @ innovation
        self._mean[2] = wrap_angle(self._mean[2])
        self._cov = symmetrise((np.eye(3) - K @ H) @ self._cov)

    def _estimate(self) -> Estimate:
        return Estimate(self._mean.copy(), self._cov.copy())
