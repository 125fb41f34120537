"""Section: one representative run per scenario, and the global-localisation animation.

The animation re-runs the stored trial's particle filter on its stored recording with its
stored seed (the same stream as in the sweep) to draw clouds at more instants than the
trial kept; nothing is simulated.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from filter_zoo.reports import animation
from filter_zoo.reports.figures import trajectory_figure
from filter_zoo.reports.formatting import slug
from filter_zoo.reports.page import Animation, Block, Section
from filter_zoo.reports.report_data import ReportData
from filter_zoo.reports.sections.common import figure_block, per_scenario

ID = "trajectories"
TITLE = "Trajectories"
#: Place on the page (sections are sorted by it).
ORDER = 50


def build(context: ReportData) -> Section:
    """The section: one representative run per scenario, and the global-localisation animation."""
    section = per_scenario(context, ID, TITLE, INTRO, scenario_block)
    animation = _animation_block(context)
    if animation is not None:
        section.blocks.append(animation)
    return section


def scenario_block(context: ReportData, scenario: str) -> Block | None:
    """The representative run of one scenario, drawn (``None`` when no estimator has it)."""
    run = context.representative_run(scenario)
    labels = context.trajectory_labels(scenario)
    tracks = _tracks(context, scenario, run, labels)
    if not tracks:
        return None
    recording = context.recording(scenario, run)
    if recording is None:  # damaged: named among the skipped files
        return None
    figure = trajectory_figure(recording.arena, recording.poses, tracks, context.palette, f"{scenario}, run {run}")
    return figure_block(context, figure, f"trajectory-{slug(scenario)}", f"Trajectories in {scenario}, run {run}.")


def _tracks(context: ReportData, scenario: str, run: int, labels: Sequence[str]) -> dict[str, dict]:
    tracks = {}
    for label in labels:
        if run not in context.ok_runs(scenario, label):
            continue
        trial = context.trial(scenario, label, run)
        steps = np.asarray(trial.snapshot_steps, dtype=int)
        if steps.size == 0:
            from filter_zoo.comparisons.sweeps.trials import snapshot_steps

            steps = snapshot_steps(len(trial.times) - 1, trial.kidnap_step)
        tracks[label] = {
            "means": trial.means,
            "covs": trial.covs,
            "snapshot_steps": steps,
            "snapshot_poses": trial.snapshot_poses,
            "particles": context.draws_cloud(label),
        }
    return tracks


def _animation_block(context: ReportData) -> Block | None:
    from filter_zoo.reports.figures import file_data_uri

    scenario = next((name for name in ("global", "offset-arena") if name in context.scenarios), None)
    if scenario is None:
        return None
    labels = context.trajectory_labels(scenario)
    # The estimator holding a weighted set (particles, a Gaussian sum, a grid: by its representation tag) that
    # localised most often: the clearest cloud to watch collapse.
    particles = [label for label in labels if context.draws_cloud(label)]
    if not particles:
        return None

    def success(label: str) -> float:
        row = context.aggregate_row(scenario, label)
        return -1.0 if row is None else float(row["success_rate"])

    particle = max(particles, key=success)
    run = context.representative_run(scenario)
    try:
        estimator, prior, recording, rng = _rebuild(context, scenario, particle, run)
    except (ImportError, KeyError, ValueError) as error:
        context.notes.append(f"animation skipped: {error}")
        return None
    steps = animation.frame_steps(recording.steps, 16)
    frames = animation.particle_frames(estimator, prior, recording, steps, rng)
    gaussian = {
        label: (context.trial(scenario, label, run).means, context.trial(scenario, label, run).covs)
        for label in labels
        if not context.draws_cloud(label) and run in context.ok_runs(scenario, label)
    }
    path = animation.write_animation(
        context.out / f"animation-{slug(scenario)}.gif", recording, particle, frames, steps, gaussian, context.palette
    )
    caption = (
        f"Global localisation ({scenario}, run {run}): {particle}'s weighted set (particles, a Gaussian sum's "
        f"component means or a grid's cells) collapsing onto the robot (left) and the single-Gaussian filters' "
        f"95 % ellipses (right), {len(steps)} frames spaced "
        f"geometrically in time."
    )
    return Block(
        "Animation: global localisation", animation=Animation(file_data_uri(path, "image/gif"), caption, path.name)
    )


def _rebuild(context: ReportData, scenario: str, label: str, run: int) -> tuple[Any, Any, Any, np.random.Generator]:
    """The estimator, prior, recording and generator of a stored trial, to re-run it (same stream)."""
    from filter_zoo.comparisons.scenarios import scenario_from_dict
    from filter_zoo.comparisons.sweeps.workers import estimator_seed

    scenario_object = scenario_from_dict(context.config["scenarios"][scenario])
    recording = context.recording(scenario, run)
    if recording is None:
        raise ValueError(f"the recording of {scenario!r} run {run} is damaged (see the skipped files)")
    estimator = context.rebuild_estimator(scenario, label)
    rng = np.random.default_rng(estimator_seed(int(context.root_seed), scenario, run, label))
    return estimator, scenario_object.prior(recording), recording, rng


#: The section's opening paragraph (read when the section registry is built).
INTRO = (
    "One representative run per scenario (the run with the median mean log RMSE over estimators): true "
    "path in black, each estimator's mean path, the weighted sets of the estimators that hold one (particles, a "
    "Gaussian sum's component means, a grid's cells; up to 500 points) and 95 % position ellipses of the "
    "single-Gaussian filters at the snapshot instants (crosses on the true path)."
)
