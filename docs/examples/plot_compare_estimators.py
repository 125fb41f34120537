"""
Compare estimators on one recording
===================================

Simulate a 30 s run in the assignment's arena with the analytic ray caster, replay the same recording
through a particle filter and an EKF, and plot each one's position error over time.
"""

import matplotlib.pyplot as plt
import numpy as np

from filter_zoo.estimators import GaussianPrior, Model, make
from filter_zoo.world import simulate

recording = simulate(duration=30.0, dt=0.1, seed=1, ray_caster="analytic")
model = Model(recording.arena, recording.rangefinder, recording.odometry_noise)  # what a filter may know
prior = GaussianPrior(recording.poses[0], np.diag([0.1, 0.1, 0.05]) ** 2)

errors = {}
for name, params in (("pf", {"particle_count": 500}), ("ekf", {})):
    estimator = make(name, model, **params)
    estimator.reset(prior, np.random.default_rng(0))
    estimator.update(recording.ranges[0])
    means = [estimator.estimate().mean]
    for k in range(recording.steps):
        estimator.predict(*recording.odometry[k], recording.dt)
        estimator.update(recording.ranges[k + 1])
        means.append(estimator.estimate().mean)
    errors[name] = np.linalg.norm(np.asarray(means)[:, :2] - recording.poses[:, :2], axis=1)

times = np.arange(recording.steps + 1) * recording.dt
fig, ax = plt.subplots(figsize=(7, 3.5))
for name, error in errors.items():
    ax.plot(times, error, label=f"{name} (RMSE {np.sqrt(np.mean(error**2)):.3f} m)")
ax.set_xlabel("time (s)")
ax.set_ylabel("position error (m)")
ax.legend()
fig.tight_layout()
