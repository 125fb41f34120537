"""Animated GIF of one global-localisation run: the particle cloud collapsing onto the robot.

Left panel: the particle filter's cloud (alpha by weight) with the true pose;
right panel: the Gaussian filters' 95 % position ellipses and means on the
same run. Frames are spaced geometrically in time (the collapse happens in
the first seconds), few and at low resolution so the embedded GIF stays
small.

The particle filter is re-run here on the stored recording because the
results store keeps particle sets at only a handful of instants; the run
follows the :mod:`filter_zoo.world.recording` timeline exactly (reset, update with
``ranges[0]``, then predict with ``odometry[k]`` and update with
``ranges[k + 1]``), so its estimates are the same as the stored trial's when
given the same seed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter

from filter_zoo.reports.figures import TRUTH_COLOUR, Palette, draw_arena, ellipse_points
from filter_zoo.world.recording import Recording

#: Most particles drawn per frame (a random subset, by index, keeps the GIF light).
DRAWN_PARTICLES = 400


def frame_steps(steps: int, frames: int) -> np.ndarray:
    """``frames`` distinct step indices from 0 to ``steps``, dense early (geometric spacing).

    Returns
    -------
    numpy.ndarray of int, shape (<= frames,), strictly increasing, first 0 and last ``steps``.
    """
    if steps < 1 or frames < 2:
        raise ValueError(f"steps and frames must be >= 1 and >= 2, got {steps!r} and {frames!r}")
    chosen = np.unique(np.round(np.geomspace(1, steps + 1, frames) - 1).astype(int))
    return chosen


def particle_frames(
    estimator: Any, prior: Any, recording: Recording, steps: np.ndarray, rng: np.random.Generator
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Run ``estimator`` over ``recording`` and keep ``(poses, weights, mean)`` at ``steps``.

    ``estimator`` must expose :attr:`filter_zoo.estimators.Estimator.particles`.
    """
    keep = set(int(step) for step in steps)
    frames = []

    def snapshot() -> None:
        particles = estimator.particles
        if particles is None:
            raise ValueError(f"estimator {estimator!r} has no particles to animate")
        frames.append((np.array(particles.poses), np.array(particles.weights), np.array(estimator.estimate().mean)))

    estimator.reset(prior, rng)
    estimator.update(recording.ranges[0])
    if 0 in keep:
        snapshot()
    for k in range(int(max(keep))):
        u, w = recording.odometry[k]
        estimator.predict(float(u), float(w), recording.dt)
        estimator.update(recording.ranges[k + 1])
        if k + 1 in keep:
            snapshot()
    return frames


def write_animation(
    path: str | Path,
    recording: Recording,
    particle_label: str,
    particle_frames_: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    steps: np.ndarray,
    gaussian_tracks: Mapping[str, tuple[np.ndarray, np.ndarray]],
    palette: Palette,
    *,
    fps: float = 4.0,
    dpi: int = 75,
    seed: int = 0,
) -> Path:
    """Write the GIF.

    Parameters
    ----------
    path : path-like
        ``.gif`` file to write.
    recording : Recording
        The run (true poses, arena).
    particle_label : str
        Label of the particle filter (legend and colour).
    particle_frames_ : sequence of (poses (N, 3), weights (N,), mean (3,))
        One per entry of ``steps``.
    steps : numpy.ndarray of int
        Recording step of each frame.
    gaussian_tracks : mapping
        ``label -> (means (K+1, 3), covs (K+1, 3, 3))`` of each Gaussian filter on the same run.
    palette : Palette
    fps, dpi : float, int
        Playback speed and resolution.
    seed : int
        Seed of the subset of particles drawn per frame.
    """
    if len(particle_frames_) != len(steps):
        raise ValueError(f"particle_frames_ must have one entry per step ({len(steps)}), got {len(particle_frames_)}")
    path = Path(path)
    figure, (left, right) = plt.subplots(1, 2, figsize=(9.0, 4.4))
    subset_rng = np.random.default_rng(seed)
    for ax in (left, right):
        draw_arena(ax, recording.arena)
    left.set_title(f"{particle_label}: weighted set")
    right.set_title("Gaussian filters: 95 % ellipses")
    particle_colour = palette.colour(particle_label)
    cloud = left.scatter([], [], s=4, color=particle_colour, label="particles")
    (particle_mean,) = left.plot([], [], "x", color=particle_colour, markersize=9, mew=2, label="estimate")
    truths = []
    for ax in (left, right):
        (truth,) = ax.plot([], [], "o", color=TRUTH_COLOUR, markersize=7, label="true pose")
        (path_line,) = ax.plot([], [], "-", color=TRUTH_COLOUR, linewidth=0.8, alpha=0.6)
        truths.append((truth, path_line))
    ellipses = {}
    for label in gaussian_tracks:
        colour = palette.colour(label)
        (outline,) = right.plot([], [], "-", color=colour, linewidth=1.3, label=label)
        (centre,) = right.plot([], [], "x", color=colour, markersize=7, mew=2)
        ellipses[label] = (outline, centre)
    left.legend(loc="upper right", fontsize="x-small")
    right.legend(loc="upper right", fontsize="x-small")
    clock = figure.suptitle("")

    def draw(index: int):
        step = int(steps[index])
        poses, weights, mean = particle_frames_[index]
        drawn = np.sort(subset_rng.choice(len(poses), size=min(len(poses), DRAWN_PARTICLES), replace=False))
        cloud.set_offsets(poses[drawn, :2])
        strength = weights[drawn] / max(float(weights[drawn].max()), 1e-300)
        cloud.set_alpha(np.clip(0.15 + 0.85 * strength, 0.0, 1.0))
        particle_mean.set_data([mean[0]], [mean[1]])
        for truth, path_line in truths:
            truth.set_data([recording.poses[step, 0]], [recording.poses[step, 1]])
            path_line.set_data(recording.poses[: step + 1, 0], recording.poses[: step + 1, 1])
        for label, (means, covs) in gaussian_tracks.items():
            outline, centre = ellipses[label]
            if np.all(np.isfinite(covs[step])) and np.all(np.isfinite(means[step])):
                boundary = ellipse_points(means[step, :2], covs[step, :2, :2])
                outline.set_data(boundary[:, 0], boundary[:, 1])
                centre.set_data([means[step, 0]], [means[step, 1]])
        clock.set_text(f"t = {recording.times[step]:.1f} s")
        return [cloud, particle_mean, clock]

    animation = FuncAnimation(figure, draw, frames=len(steps), blit=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    animation.save(path, writer=PillowWriter(fps=round(fps)), dpi=dpi)
    plt.close(figure)
    return path
