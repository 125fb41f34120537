"""
Plug in your own estimator and run the kit
==========================================

A dead-reckoning estimator written the way a plug-in author would: parameters declared once with
``param``, the four ``_reset`` / ``_predict`` / ``_update`` / ``_estimate`` methods, and a tag saying it
ignores the rangefinder. The conformance kit then runs every check on it, and the plot shows its error
growing beside an EKF's on the same recording.
"""

import dataclasses

import matplotlib.pyplot as plt
import numpy as np

from filter_zoo.estimators import Estimate, Estimator, GaussianPrior, Model, make
from filter_zoo.estimators.checks import check_estimator
from filter_zoo.estimators.parameters import Interval, param
from filter_zoo.estimators.statistics import symmetrise
from filter_zoo.world import simulate
from filter_zoo.world.kinematics import unicycle_jacobians, unicycle_step


class DeadReckoning(Estimator):
    """Dead reckoning: integrate odometry, grow the covariance, ignore the rangefinder."""

    description = "Dead reckoning with linearised covariance growth"

    noise_scale: float = param(
        Interval(float, 0.0, None), default=1.0, doc="Multiplies the assumed odometry covariance."
    )

    @classmethod
    def estimator_tags(cls):
        """The default tags, amended: this estimator ignores the rangefinder by design."""
        return dataclasses.replace(super().estimator_tags(), uses_measurements=False)

    def _reset(self, prior) -> None:
        self._mean, self._cov = prior.moments(self.model.arena)

    def _predict(self, u, w, dt) -> None:
        F, G = unicycle_jacobians(self._mean, u, w, dt)
        M = self.noise_scale * self.model.odometry.covariance(u, w)
        self._mean = unicycle_step(self._mean, u, w, dt)
        self._cov = symmetrise(F @ self._cov @ F.T + G @ M @ G.T)

    def _update(self, ranges: np.ndarray) -> None:
        pass

    def _estimate(self) -> Estimate:
        return Estimate(self._mean.copy(), self._cov.copy())


# %%
# Every check of the kit, on the class (quick replays); a failure would raise ``ConformanceError``
# naming what is wrong and how to fix it.
print(check_estimator(DeadReckoning))

# %%
# The same recording through dead reckoning and an EKF: without its ranges, dead reckoning drifts.
recording = simulate(duration=30.0, dt=0.1, seed=2, ray_caster="analytic")
model = Model(recording.arena, recording.rangefinder, recording.odometry_noise)
prior = GaussianPrior(recording.poses[0], np.diag([0.05, 0.05, 0.02]) ** 2)
fig, ax = plt.subplots(figsize=(7, 3.5))
for estimator in (DeadReckoning(model), make("ekf", model)):
    estimator.reset(prior, np.random.default_rng(0))
    estimator.update(recording.ranges[0])
    means = [estimator.estimate().mean]
    for k in range(recording.steps):
        estimator.predict(*recording.odometry[k], recording.dt)
        estimator.update(recording.ranges[k + 1])
        means.append(estimator.estimate().mean)
    error = np.linalg.norm(np.asarray(means)[:, :2] - recording.poses[:, :2], axis=1)
    ax.plot(np.arange(recording.steps + 1) * recording.dt, error, label=type(estimator).__name__)
ax.set_xlabel("time (s)")
ax.set_ylabel("position error (m)")
ax.legend()
fig.tight_layout()
