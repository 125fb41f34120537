"""Figures of the assignment's experiments (figures 1-8, 12-13 and their companions), from stored runs."""

from __future__ import annotations

import numpy as np

from filter_zoo.comparisons.exercises import (
    ASSIGNMENT_THRESHOLD,
    LOOP_STEPS,
    STUCK_DISTANCE,
    STUCK_WINDOW,
    THRESHOLDS,
    ExerciseOne,
    ExerciseThree,
    ExerciseTwo,
    observed_order,
)
from filter_zoo.reports.figures import (
    TRUTH_COLOUR,
    FigureWriter,
    Palette,
    SavedFigure,
    draw_arena,
    legend_outside,
    new_figure,
)

_STEP_STYLES = ("o-", "s-", "^-", ".-")


def exercise_one_figures(result: ExerciseOne, writer: FigureWriter) -> list[SavedFigure]:
    """Figures 1-6 of the assignment, each with the reference path for comparison."""
    panels = [
        ("continuous", "Euler", "exercise1-euler", "Figure 1: Euler integration of theta' = cos(t) for several steps."),
        ("continuous", "RK4", "exercise1-rk4", "Figure 2: RK4 integration of theta' = cos(t) for several steps."),
        (
            "1 Hz loop",
            "Euler",
            "exercise1-loop-euler",
            "Figure 3: Euler with a 1 Hz perception-action loop, w = cos(floor t).",
        ),
        (
            "1 Hz loop",
            "RK4",
            "exercise1-loop-rk4",
            "Figure 4: RK4 with a 1 Hz perception-action loop, w = cos(floor t).",
        ),
        (
            "1 Hz loop",
            "adaptive Euler",
            "exercise1-adaptive-euler",
            "Figure 5: adaptive step doubling on Euler, 1 Hz loop.",
        ),
        ("1 Hz loop", "adaptive RK4", "exercise1-adaptive-rk4", "Figure 6: adaptive step doubling on RK4, 1 Hz loop."),
    ]
    saved = []
    for system, method, name, caption in panels:
        figure, ax = new_figure(5.5, 4.0)
        reference_times, reference_states = result.references[system]
        ax.plot(
            reference_states[:, 0],
            reference_states[:, 1],
            color=TRUTH_COLOUR,
            linewidth=2.5,
            alpha=0.35,
            label="solve_ivp reference",
        )
        # Figures 3-4 show the under-sampling steps; the finer uniform runs are in the table.
        steps = LOOP_STEPS if system == "1 Hz loop" else None
        for style, run in zip(_STEP_STYLES, result.select(system, method, steps)):
            ax.plot(
                run.states[:, 0],
                run.states[:, 1],
                style,
                markersize=3,
                linewidth=1,
                label=f"dt = {run.dt:g} s ({run.evaluations} evaluations)",
            )
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{method}, {system}, {result.duration:g} s")
        legend_outside(ax)
        saved.append(writer.save(figure, name, caption + " The thick grey line is the solve_ivp reference."))
    figure, ax = new_figure(5.5, 4.0)
    for method, marker in (("Euler", "o"), ("RK4", "s")):
        runs = result.select("continuous", method)
        ax.loglog(
            [run.dt for run in runs],
            [max(run.final_error, 1e-16) for run in runs],
            marker + "-",
            label=f"{method} (observed order {observed_order(runs[-2:] if method == 'Euler' else runs[1:3]):.2f})",
        )
    ax.set_xlabel("step dt (s)")
    ax.set_ylabel("final position error (m)")
    ax.set_title("Convergence, continuous system")
    ax.grid(True, which="both", alpha=0.3)
    legend_outside(ax)
    saved.append(
        writer.save(
            figure,
            "exercise1-convergence",
            "Final-position error against step size (log-log); the slope is the observed order.",
        )
    )
    return saved


def exercise_two_figures(result: ExerciseTwo, writer: FigureWriter) -> list[SavedFigure]:
    """Figures 7-8 (paths) and the robustness-vs-noise figure."""
    saved = []
    for index, (name, recording) in enumerate(result.paths.items()):
        figure, ax = new_figure(4.8, 4.4)
        draw_arena(ax, recording.arena)
        ax.plot(recording.poses[:, 0], recording.poses[:, 1], color="#1f77b4", linewidth=1.2, label="path")
        ax.plot(*recording.poses[0, :2], "go", label="start")
        ax.plot(*recording.poses[-1, :2], "rs", label="end")
        hits = np.flatnonzero(recording.collisions)
        if hits.size:
            ax.plot(recording.poses[hits + 1, 0], recording.poses[hits + 1, 1], "kx", markersize=5, label="collision")
        ax.set_title(f"{name} controller, {result.duration:g} s from (0, 0, 0)")
        legend_outside(ax)
        number = 7 + index
        saved.append(
            writer.save(
                figure,
                f"exercise2-{name.lower()}-path",
                f"Figure {number}: path of the robot with the {name} controller.",
            )
        )
    table = result.table()
    metrics = [
        ("time stuck (s)", "time stuck (s)"),
        ("collisions", "collision episodes per run"),
        ("mean |dtheta/dt| (rad/s)", "heading-change rate (rad/s)"),
        ("mean |dw/dt| (rad/s^2)", "command change rate (rad/s²)"),
    ]
    figure, axes = new_figure(3.6, 3.0, ncols=len(metrics))
    for ax, (column, label) in zip(axes, metrics):
        for name, group in table.groupby("controller", sort=False):
            ax.plot(group["range noise sigma (m)"], group[column], "o-", label=name)
        ax.set_xscale("log")
        ax.set_xlabel("range noise sigma (m)")
        ax.set_ylabel(label)
    axes[-1].legend(fontsize="small")
    figure.tight_layout()
    saved.append(
        writer.save(
            figure,
            "exercise2-robustness",
            f"Robustness against sensor noise: means over {int(table['seeds'].iloc[0])} random valid starts per point, "
            f"{result.duration:g} s each. Stuck = moved less than {STUCK_DISTANCE} m in {STUCK_WINDOW:g} s.",
        )
    )
    return saved


def exercise_three_figures(result: ExerciseThree, writer: FigureWriter, palette: Palette) -> list[SavedFigure]:
    """Figure 12 (trajectory with the localisation output), figure 13 (error) and success against particle count.

    Figures 12-13 show the assignment's own filter (the first arm); figure 12
    the run whose final error is the median one.
    """
    from filter_zoo.reports.figures import trajectory_figure

    own = result.arms[0]
    label = own.label
    colour = palette.colour(label)
    trials = [result.trials[own.name, run] for run in range(own.runs)]
    order = np.argsort([trial.position_errors[-1] for trial in trials], kind="stable")
    trial = trials[int(order[(len(order) - 1) // 2])]
    arena = result.scenarios[own.scenario].arena
    track = {
        label: {
            "means": trial.means,
            "covs": trial.extra.get("covs", np.full((len(trial.means), 3, 3), np.nan)),
            "snapshot_steps": trial.extra.get("snapshot_steps", np.zeros(0, dtype=int)),
            "snapshot_poses": trial.extra.get("snapshot_poses", np.zeros((0, 0, 3))),
            "particles": True,
        }
    }
    saved = [
        writer.save(
            trajectory_figure(arena, trial.true_poses, track, palette, f"{label} from (0, 0, 0), run {trial.run}"),
            "exercise3-trajectory",
            "Figure 12: trajectory of the robot with the assignment's particle filter's localisation output and "
            "its particle cloud at a few instants (the run with the median final error).",
        )
    ]
    figure, ax = new_figure(6.4, 3.8)
    for other in trials:
        ax.plot(other.times, other.position_errors, color=colour, alpha=0.25, linewidth=0.7)
    ax.plot(trial.times, trial.position_errors, color=colour, linewidth=1.6, label=f"run {trial.run}")
    for threshold, style in zip(THRESHOLDS, (":", "--")):
        ax.axhline(threshold, color="#999999", linestyle=style, label=f"{threshold:g} m")
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    ax.set_title(f"Localisation error, {len(trials)} runs (thin lines)")
    legend_outside(ax)
    saved.append(
        writer.save(figure, "exercise3-error", "Figure 13: localisation error of the assignment's particle filter.")
    )
    figure, ax = new_figure(6.4, 3.6)
    table = result.table()
    for arm in result.arms:
        if not arm.name.startswith("N = "):
            continue
        converged = table.loc[table["arm"] == arm.name, f"convergence time {ASSIGNMENT_THRESHOLD:g} m (s)"]
        converged = np.asarray(converged, dtype=float)
        share = (converged[None, :] <= (trial.times - trial.times[0])[:, None]).mean(axis=1)
        ax.step(trial.times, share * 100, where="post", label=arm.name)
    ax.set_ylim(-2, 102)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("runs converged (%)")
    ax.set_title(f"Convergence over {own.runs} repeated runs from (0, 0, 0)")
    legend_outside(ax)
    saved.append(
        writer.save(
            figure,
            "exercise3-convergence",
            f"Share of runs whose error has dropped below {ASSIGNMENT_THRESHOLD:g} m for good, by time, per particle "
            "count (0 s: the uniform cloud's mean starts at the arena centre, where the robot is, and never left it).",
        )
    )
    rates = result.rates()
    sweep = rates[rates["arm"].str.startswith("N = ")]
    counts = [int(arm.params["particle_count"]) for arm in result.arms if arm.name in set(sweep["arm"])]
    figure, ax = new_figure(6.0, 3.8)
    for threshold, marker in zip(THRESHOLDS, ("o", "s")):
        rate = sweep[f"rate {threshold:g} m"].to_numpy(float) * 100
        low = sweep[f"Wilson low {threshold:g} m"].to_numpy(float) * 100
        high = sweep[f"Wilson high {threshold:g} m"].to_numpy(float) * 100
        ax.errorbar(
            counts, rate, yerr=[rate - low, high - rate], fmt=marker + "-", capsize=3, label=f"within {threshold:g} m"
        )
    ax.set_xscale("log")
    ax.set_ylim(-2, 102)
    ax.set_xlabel("particles")
    ax.set_ylabel("runs localised (%)")
    ax.set_title(f"Success against particle count ({int(sweep['runs'].iloc[0])} runs each)")
    legend_outside(ax)
    saved.append(
        writer.save(
            figure,
            "exercise3-particle-count",
            "Share of runs localised (error within the threshold over the last 10 % of the run) against the "
            "particle count, with 95 % Wilson intervals; every count on the same recordings.",
        )
    )
    return saved
