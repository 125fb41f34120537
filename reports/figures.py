"""Figure plumbing shared by the whole report: colours, arena drawing, ellipses, saving.

Every figure is drawn with matplotlib's Agg backend (no display needed), saved
as a PNG beside the HTML so it can be reused in other write-ups, and embedded
in the page as a base64 ``data:`` URI so ``index.html`` is self-contained.

Colours: each estimator *family* (the name before any ``:`` or ``[``, e.g.
``pf`` for ``pf[particles=500]``) has one hue for the whole report; variants
of a family (particle counts, ``truncate=False``) get lighter or darker shades
of it, assigned in a fixed order from the labels the report shows, so a label
has the same colour in every figure.
"""

from __future__ import annotations

import base64
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors as mcolors
import matplotlib.patches as mpatches
import matplotlib.pyplot as plt
import matplotlib.ticker as mticker
import numpy as np
from scipy import stats

from filter_zoo.estimators.statistics import nees_band
from filter_zoo.world.files import naming
from filter_zoo.world.maps.protocol import Map

#: Base colour of each built-in estimator family (tab10, colour-blind friendlier order).
FAMILY_COLOURS: dict[str, str] = {
    "pf-seed": "#8c564b",
    "pf": "#1f77b4",
    "amcl": "#17becf",
    "ekf": "#d62728",
    "ukf": "#ff7f0e",
    "ckf": "#9467bd",
    "enkf": "#2ca02c",
    # The EKF's iterated and invariant forms in the EKF's reds, the regularised pf in pf's blue.
    "iekf": "#ff9896",
    "inekf": "#f7b6d2",
    "rpf": "#aec7e8",
    "gsf": "#e377c2",
    "grid": "#7f7f7f",
}
_SPARE_COLOURS = ("#bcbd22", "#393b79", "#637939", "#8c6d31", "#c49c94", "#dbdb8d")
#: Colour of the Cramer-Rao bound in every figure.
BOUND_COLOUR = "#000000"
TRUTH_COLOUR = "#222222"
DPI = 110


def family(label: str) -> str:
    """The estimator family of a label: ``"pf[particles=500]"`` -> ``"pf"``, ``"ekf:truncate=False"`` -> ``"ekf"``."""
    return re.split(r"[\[:]", label, maxsplit=1)[0]


class Palette:
    """A fixed label -> colour map for one report.

    Parameters
    ----------
    labels : iterable of str
        Every estimator label the report shows, in display order.
    """

    def __init__(self, labels: Iterable[str]) -> None:
        self._colours: dict[str, str] = {}
        by_family: dict[str, list[str]] = {}
        for label in dict.fromkeys(labels):
            by_family.setdefault(family(label), []).append(label)
        spare = iter(_SPARE_COLOURS * 4)
        for name, members in by_family.items():
            base = FAMILY_COLOURS.get(name) or next(spare)
            for index, label in enumerate(members):
                self._colours[label] = _shade(base, index, len(members))

    def colour(self, label: str) -> str:
        """Hex colour of ``label`` (a label not given at construction gets its family's base colour)."""
        if label not in self._colours:
            self._colours[label] = FAMILY_COLOURS.get(
                family(label), _SPARE_COLOURS[len(self._colours) % len(_SPARE_COLOURS)]
            )
        return self._colours[label]

    def items(self) -> list[tuple[str, str]]:
        """``(label, colour)`` pairs in construction order (for the HTML legend)."""
        return list(self._colours.items())


def _shade(base: str, index: int, count: int) -> str:
    """Variant ``index`` of ``count`` of a base colour: from darker to lighter, the base itself first."""
    if count == 1 or index == 0:
        return mcolors.to_hex(base)
    rgb = np.array(mcolors.to_rgb(base))
    # Alternate darker / lighter so neighbouring variants stay distinguishable.
    step = (index + 1) // 2 / (count // 2 + 1)
    target = np.zeros(3) if index % 2 else np.ones(3)
    return mcolors.to_hex(rgb + (target - rgb) * 0.75 * step)


@dataclass(frozen=True)
class SavedFigure:
    """A figure written beside the report.

    Attributes
    ----------
    name : str
        File stem (the PNG is ``<name>.png``).
    caption : str
        One or two sentences shown under the image.
    path : pathlib.Path
        The PNG file.
    data_uri : str
        ``data:image/png;base64,...`` for embedding.
    """

    name: str
    caption: str
    path: Path
    data_uri: str


class FigureWriter:
    """Saves figures as PNGs into one directory and keeps them for the HTML.

    Parameters
    ----------
    directory : path-like
        Where the PNG files go (created if needed).
    dpi : int
        Resolution; modest so the self-contained HTML stays a few MB.
    """

    def __init__(self, directory: str | Path, dpi: int = DPI) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.dpi = int(dpi)
        self.saved: list[SavedFigure] = []

    def save(self, figure: plt.Figure, name: str, caption: str) -> SavedFigure:
        """Write ``figure`` to ``<directory>/<name>.png``, close it, and return its record."""
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
            raise ValueError(f"figure name must be a plain file stem, got {name!r}")
        path = self.directory / f"{name}.png"
        try:
            figure.savefig(path, dpi=self.dpi, bbox_inches="tight")
        except OSError as error:  # a full disk names no file: name this one
            raise (naming(error, path) if error.filename is None else error) from None
        finally:
            plt.close(figure)
        encoded = base64.b64encode(path.read_bytes()).decode("ascii")
        saved = SavedFigure(name, caption, path, f"data:image/png;base64,{encoded}")
        self.saved.append(saved)
        return saved


def file_data_uri(path: str | Path, mime: str) -> str:
    """Base64 ``data:`` URI of a file (used for the animated GIF)."""
    return f"data:{mime};base64,{base64.b64encode(Path(path).read_bytes()).decode('ascii')}"


def draw_arena(ax: plt.Axes, arena: Map) -> None:
    """The map on ``ax`` with equal aspect and metre axes.

    The arena: walls and cylinders; a polygon map: its edges and circles; an
    occupancy grid (or a scene file's sliced grid): its non-free cells.
    """
    x_min, x_max, y_min, y_max = arena.bounds
    grid = getattr(arena, "grid", arena)
    if hasattr(grid, "cells"):
        # Occupied black, unknown grey, free left blank, row 0 at the bottom as in the map.
        shade = np.where(grid.cells == 0, np.nan, np.where(grid.cells > 0, 1.0, 0.35))
        ax.imshow(shade, origin="lower", extent=grid.bounds, cmap="Greys", vmin=0, vmax=1, zorder=0)
    elif hasattr(arena, "segments"):
        for x1, y1, x2, y2 in arena.segments:
            ax.plot([x1, x2], [y1, y2], color="black", linewidth=1.5)
    else:
        ax.add_patch(
            mpatches.Rectangle((x_min, y_min), x_max - x_min, y_max - y_min, fill=False, edgecolor="black", linewidth=2)
        )
    for cylinder in getattr(arena, "cylinders", getattr(arena, "circles", ())):
        ax.add_patch(mpatches.Circle((cylinder.x, cylinder.y), cylinder.radius, color="#bbbbbb", zorder=1))
    margin = 0.1 * (x_max - x_min)
    ax.set_xlim(x_min - margin, x_max + margin)
    ax.set_ylim(y_min - margin, y_max + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def ellipse_points(mean: np.ndarray, cov: np.ndarray, probability: float = 0.95, points: int = 60) -> np.ndarray:
    """Boundary of the ``probability`` confidence ellipse of a 2-D Gaussian.

    Parameters
    ----------
    mean : numpy.ndarray, shape (2,)
    cov : numpy.ndarray, shape (2, 2)
    probability : float
        Mass inside the ellipse (chi-square with 2 dof sets its size).

    Returns
    -------
    numpy.ndarray, shape (points, 2)
    """
    radius = np.sqrt(stats.chi2.ppf(probability, df=2))
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    angle = np.linspace(0.0, 2 * np.pi, points)
    circle = np.stack((np.cos(angle), np.sin(angle)), axis=-1)
    return mean + radius * (circle * np.sqrt(np.clip(values, 0.0, None))) @ vectors.T


def draw_ellipse(ax: plt.Axes, mean: np.ndarray, cov: np.ndarray, colour: str, **style) -> None:
    """The 95 % position ellipse of a pose estimate (uses the x-y block of ``cov``)."""
    boundary = ellipse_points(np.asarray(mean)[:2], np.asarray(cov)[:2, :2])
    ax.plot(boundary[:, 0], boundary[:, 1], color=colour, linewidth=1.0, **style)


def new_figure(width: float = 6.4, height: float = 4.0, ncols: int = 1, nrows: int = 1, **kwargs):
    """A figure and its axes with the report's default size (inches per panel)."""
    return plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows), **kwargs)


def plain_log_ticks(axis) -> None:
    """Label a log axis with plain numbers (0.5, 1, 2, 5, ...) instead of ``m x 10^e``."""
    axis.set_major_locator(mticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(mticker.FuncFormatter(lambda value, _: f"{value:g}"))
    axis.set_minor_formatter(mticker.NullFormatter())


def legend_outside(ax: plt.Axes, handles: Sequence | None = None, **kwargs) -> None:
    """A legend to the right of ``ax`` so it never hides data."""
    if handles is None:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", **kwargs)
    else:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", **kwargs)


def finish_axes(ax: plt.Axes, xlabel: str, ylabel: str, title: str) -> None:
    """Label the axes, title them, grid both tick sets lightly and put the legend outside."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    legend_outside(ax)


# --------------------------------------------------------------------------- store-driven figures


def accuracy_cost_figure(
    rows: Sequence[dict],
    bound_rms: float,
    palette: Palette,
    title: str,
    bound_label: str = "Cramer-Rao bound",
) -> plt.Figure:
    """Position RMSE against mean step cost, one scenario.

    Parameters
    ----------
    rows : sequence of dict
        One per estimator label with keys ``label``, ``cost`` (s), ``rmse``,
        ``rmse_low``, ``rmse_high`` (m), ``particles`` (particle count, or None
        for a Gaussian filter) and ``family``.
    bound_rms : float
        Whole-run Cramer-Rao bound on the position RMSE (m); NaN to omit.
    palette : Palette
    title : str
    bound_label : str
        The line's legend: what the bound is here (a reference where it is not a bound).
    """
    figure, ax = new_figure(6.4, 4.4)
    frontiers: dict[str, list[dict]] = {}
    for row in rows:
        colour = palette.colour(row["label"])
        cost_ms = row["cost"] * 1000
        low = max(row["rmse"] - row["rmse_low"], 0.0) if np.isfinite(row["rmse_low"]) else 0.0
        high = max(row["rmse_high"] - row["rmse"], 0.0) if np.isfinite(row["rmse_high"]) else 0.0
        marker = "o" if row["particles"] is not None else "s"
        ax.errorbar(
            [cost_ms],
            [row["rmse"]],
            yerr=[[low], [high]],
            fmt=marker,
            color=colour,
            markersize=7,
            capsize=3,
            label=row["label"],
            zorder=3,
        )
        if row["particles"] is not None:
            frontiers.setdefault(row["family"], []).append(row)
            ax.annotate(
                f"{int(row['particles'])}",
                (cost_ms, row["rmse"]),
                textcoords="offset points",
                xytext=(5, 4),
                fontsize="x-small",
                color=colour,
            )
    for members in frontiers.values():
        if len(members) > 1:
            members = sorted(members, key=lambda member: member["particles"])
            ax.plot(
                [m["cost"] * 1000 for m in members],
                [m["rmse"] for m in members],
                "-",
                color=palette.colour(members[0]["label"]),
                alpha=0.5,
                zorder=2,
            )
    if np.isfinite(bound_rms):
        ax.axhline(bound_rms, color=BOUND_COLOUR, linestyle="--", linewidth=1.2, label=bound_label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    plain_log_ticks(ax.xaxis)
    finish_axes(ax, "mean step cost, predict + update (ms)", "position RMSE (m)", title)
    return figure


def error_over_time_figure(
    times: np.ndarray,
    errors: dict[str, np.ndarray],
    bound: np.ndarray | None,
    palette: Palette,
    title: str,
    kidnap_time: float | None = None,
    quantiles: tuple[float, float] = (0.25, 0.75),
    ylabel: str = "position error (m)",
    bound_label: str = "Cramer-Rao bound (RMSE)",
) -> plt.Figure:
    """Median and inter-quantile band of the position error (or another distance) over time, per curve.

    Parameters
    ----------
    times : numpy.ndarray, shape (T,)
    errors : dict
        ``label -> (runs, T)`` position errors (m).
    bound : numpy.ndarray, shape (T,), or None
        Cramer-Rao bound on the position RMSE (m).
    bound_label : str
        Its legend (a reference where it is not a bound).
    """
    figure, ax = new_figure(7.0, 4.2)
    for label, values in errors.items():
        colour = palette.colour(label)
        median = np.nanmedian(values, axis=0)
        low, high = np.nanquantile(values, quantiles, axis=0)
        ax.plot(times, median, color=colour, linewidth=1.3, label=f"{label} (n = {values.shape[0]})")
        ax.fill_between(times, low, high, color=colour, alpha=0.15, linewidth=0)
    if bound is not None:
        ax.plot(times, bound, color=BOUND_COLOUR, linestyle="--", linewidth=1.2, label=bound_label)
    if kidnap_time is not None:
        ax.axvline(kidnap_time, color="#999999", linestyle=":", label="kidnap")
    ax.set_yscale("log")
    finish_axes(
        ax, "time (s)", ylabel, f"{title}: median and {int(quantiles[0] * 100)}-{int(quantiles[1] * 100)} % band"
    )
    return figure


def trajectory_figure(
    arena: Map,
    true_poses: np.ndarray,
    tracks: dict[str, dict],
    palette: Palette,
    title: str,
) -> plt.Figure:
    """Arena, true path, estimated paths, particle clouds and 95 % ellipses at a few instants.

    Parameters
    ----------
    arena : Map
    true_poses : numpy.ndarray, shape (K+1, 3)
    tracks : dict
        ``label -> {"means": (K+1, 3), "covs": (K+1, 3, 3), "snapshot_steps": (S,),
        "snapshot_poses": (S, N, 3) or empty, "particles": bool}``.
    """
    figure, ax = new_figure(6.0, 5.2)
    draw_arena(ax, arena)
    ax.plot(true_poses[:, 0], true_poses[:, 1], color=TRUTH_COLOUR, linewidth=2.0, label="true path")
    ax.plot(*true_poses[0, :2], "o", color=TRUTH_COLOUR, markersize=6, label="start")
    for label, track in tracks.items():
        colour = palette.colour(label)
        means = track["means"]
        ax.plot(means[:, 0], means[:, 1], color=colour, linewidth=1.0, alpha=0.9, label=label)
        steps = np.asarray(track["snapshot_steps"], dtype=int)
        if track["particles"] and np.size(track["snapshot_poses"]):
            for index in range(len(steps)):
                cloud = track["snapshot_poses"][index]
                cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
                ax.scatter(cloud[:, 0], cloud[:, 1], s=2, color=colour, alpha=0.25, linewidths=0)
        else:
            for step in steps:
                if np.all(np.isfinite(track["covs"][step])) and np.all(np.isfinite(means[step])):
                    draw_ellipse(ax, means[step], track["covs"][step], colour)
    for step in np.asarray(next(iter(tracks.values()))["snapshot_steps"], dtype=int) if tracks else ():
        ax.plot(*true_poses[step, :2], "+", color=TRUTH_COLOUR, markersize=9)
    crop_to_track(ax, arena, true_poses, *(track["means"] for track in tracks.values()))
    ax.set_title(title)
    legend_outside(ax)
    return figure


def nees_figure(
    times: np.ndarray,
    nees: dict[str, np.ndarray],
    palette: Palette,
    title: str,
    dof: int = 3,
    confidence: float = 0.95,
) -> plt.Figure:
    """Run-averaged NEES over time with the chi-square acceptance band of a consistent filter.

    The band is :func:`~filter_zoo.estimators.statistics.nees_band` for the number of runs.

    Parameters
    ----------
    nees : dict
        ``label -> (runs, T)`` NEES values.
    """
    figure, ax = new_figure(7.0, 4.2)
    runs = {values.shape[0] for values in nees.values()}
    for label, values in nees.items():
        ax.plot(times, np.nanmean(values, axis=0), color=palette.colour(label), linewidth=1.1, label=label)
    for count in sorted(runs):
        low, high = nees_band(count, dof, confidence)
        ax.axhspan(
            low, high, color="#2ca02c", alpha=0.12, label=f"{int(confidence * 100)} % chi-square band ({count} runs)"
        )
    ax.axhline(dof, color=BOUND_COLOUR, linestyle=":", linewidth=1.0, label=f"expected value {dof}")
    ax.set_yscale("log")
    finish_axes(ax, "time (s)", "average NEES (dimensionless)", title)
    return figure


def crop_to_track(ax: plt.Axes, arena: Any, *tracks: np.ndarray, margin: float = 2.0) -> None:
    """On a grid map, limit ``ax`` to where the tracks ``(T, >=2)`` went (plus ``margin`` m), inside the map.

    A user's map_server map is mostly space the robot never saw; the arena and
    polygon maps are drawn whole.
    """
    grid = getattr(arena, "grid", arena)
    if not hasattr(grid, "cells"):
        return
    x_min, x_max, y_min, y_max = grid.bounds
    points = np.concatenate([np.asarray(track, dtype=float)[:, :2] for track in tracks]) if tracks else np.zeros((0, 2))
    inside = np.all(np.isfinite(points), axis=1)
    inside &= (points[:, 0] >= x_min) & (points[:, 0] <= x_max) & (points[:, 1] >= y_min) & (points[:, 1] <= y_max)
    if not inside.any():
        return
    low, high = points[inside].min(axis=0) - margin, points[inside].max(axis=0) + margin
    ax.set_xlim(max(low[0], x_min), min(high[0], x_max))
    ax.set_ylim(max(low[1], y_min), min(high[1], y_max))


def map_figure(grid: Any, path: np.ndarray, title: str) -> plt.Figure:
    """A map with a reference path (``(T, >=2)``) over it, cropped to the path: ``map-from-log``'s check."""
    figure, ax = new_figure(6.0, 5.6)
    draw_arena(ax, grid)
    ax.plot(path[:, 0], path[:, 1], color=TRUTH_COLOUR, linewidth=1.0, label="reference path")
    ax.plot(*path[0, :2], "o", color=TRUTH_COLOUR, markersize=5, label="start")
    crop_to_track(ax, grid, path)
    ax.set_title(title)
    legend_outside(ax)
    return figure
