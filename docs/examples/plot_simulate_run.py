"""
Simulate a run and plot it
==========================

The closed-loop simulator: a Braitenberg controller drives the unicycle for 60 s in the assignment's
arena, reading five rangefinder beams from the analytic ray caster. The same seed gives a bit-identical
recording.
"""

import matplotlib.pyplot as plt

from filter_zoo.world import simulate

recording = simulate(duration=60.0, dt=0.1, seed=1, ray_caster="analytic")
print(f"{recording.steps} steps, {int(recording.collisions.sum())} collisions")

fig, ax = plt.subplots(figsize=(5, 5))
ax.plot(recording.poses[:, 0], recording.poses[:, 1], label="true path")
ax.plot(*recording.poses[0, :2], "o", label="start")
ax.set_aspect("equal")
ax.set_xlabel("x (m)")
ax.set_ylabel("y (m)")
ax.legend()
fig.tight_layout()
